r"""The narrow interface between the executor and a task skill.

A skill turns what the executor knows at one tick into set-points.  It never
sees the executor: each call receives a :class:`SkillContext` (the sensed
state, the smoothed target, the inferred context, the memory's answer for the
phase, the run log) and returns a :class:`Command`.  The executor keeps the
phase chain, the safety layer, the watchdog and the log; the skill keeps its
own controller state.

Per phase of T(a, o, g) = approach → reach → manipulation (Santos et al.,
eq. 11) the executor

1. asks :meth:`Skill.memory_kind` which model kind the phase needs, probes the
   memory for it and puts the answer in :attr:`SkillContext.answer`,
2. calls :meth:`Skill.enter` once,
3. calls :meth:`Skill.command` every tick until the command names the next
   phase or ends the task,
4. logs :meth:`Skill.task_state` (the skill's task-frame state, if it has one)
   beside the sensed values.

Two optional methods a skill may add: ``needs_target(phase) -> bool`` (new
detections are needed in that phase: without one for
``ExecutorConfig.target_hold_time`` the robot holds station and looks, and the
run aborts after ``target_lost_time``; every phase by default) and
``distance(ctx) -> float | None`` (the distance ``d`` the interpretation
network reads, e.g. to a grasp point the skill computed; None keeps the
robot's ``Observation.distance``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from ..data import Context
from ..geometry import wrap_angle
from ._log import RunLog
from ._probe import ProbeAnswer
from ._target import TargetFilter
from .robot import Observation

__all__ = ["Command", "Skill", "SkillContext", "TargetTrack"]


@dataclass
class Command:
    """What a skill asks for at one tick (``None`` leaves a channel alone).

    Attributes
    ----------
    vehicle : ndarray, shape (4,) or None
        Body velocity set-point ``(surge, sway, heave, yaw rate)``.
    ee : ndarray, shape (4,) or None
        End-effector velocity ``(vx, vy, vz, roll rate)``, world frame.
    gripper : bool or None
        Close (True) or open (False) the tool.
    next_phase : str or None
        Move to this phase after this tick.
    done : bool
        The task is over after this tick.
    restart_clock : bool
        Restart the phase clock now (the phase's time starts when the skill says, e.g.
        once the jaw has closed).
    model : tuple of (ndarray or None, ndarray or None), or None
        The learned model's own set-points ``(vehicle, ee)`` this tick, before the skill
        or the safety layer changed anything (None: the command does not come from a
        model); the executor logs the learned share from it.
    """

    vehicle: NDArray[np.float64] | None = None
    ee: NDArray[np.float64] | None = None
    gripper: bool | None = None
    next_phase: str | None = None
    done: bool = False
    restart_clock: bool = False
    model: tuple[NDArray[np.float64] | None, NDArray[np.float64] | None] | None = None


class TargetTrack:
    """Exponential smoothing of the sensed target pose, with the time it was last seen.

    Parameters
    ----------
    alpha : float, default 0.2
        Weight of a new detection.

    Attributes
    ----------
    pos : ndarray, shape (3,) or None
        Smoothed target position (None until the target is first seen).
    angles : ndarray, shape (3,) or None
        Smoothed roll, pitch, yaw (wrapped differences).
    last_seen : float
        Robot time of the last detection, s (``-inf`` before the first).
    """

    def __init__(self, alpha: float = 0.2) -> None:
        self.alpha = alpha
        self.pos: NDArray[np.float64] | None = None
        self.angles: NDArray[np.float64] | None = None
        self.last_seen = -math.inf

    def update(self, obs: Observation) -> None:
        """Fold in the target pose of ``obs`` when it has a finite one."""
        tp = obs.target_pose
        if tp is None or not np.all(np.isfinite(tp)):
            return
        if self.pos is None or self.angles is None:
            self.pos, self.angles = np.array(tp[:3], float), np.array(tp[3:], float)
        else:
            self.pos = (1 - self.alpha) * self.pos + self.alpha * tp[:3]
            self.angles = self.angles + self.alpha * wrap_angle(tp[3:] - self.angles)
        self.last_seen = obs.time


@dataclass
class SkillContext:
    """What a skill sees: filled by the executor, read by the skill.

    Attributes
    ----------
    obs : Observation
        This tick's sensed state.
    task : Context
        The operator's task: action, object (``""`` when it is to be inferred), grasp; the
        phase field is the phase being run.
    target : TargetFilter or TargetTrack
        The fused target estimate (the skill reads it, the executor updates it).
    interpreted : mapping of str to str
        This tick's MAP estimate of the interpretation network (empty without one).
    filtered_phase : str or None
        The network's filtered phase (None without a network).
    phase_confidence : float
        Posterior of :attr:`filtered_phase`.
    answer : ProbeAnswer or None
        The memory's answer for the phase being run (None when the skill needs no model there).
    log : RunLog
        The run's log (events only; the executor writes the ticks).
    redetect : callable returning bool
        Asks the robot for a new detection of the target; False when the robot cannot.
    """

    obs: Observation
    task: Context
    target: TargetFilter | TargetTrack
    log: RunLog
    redetect: Callable[[], bool]
    interpreted: Mapping[str, str] = field(default_factory=dict)
    filtered_phase: str | None = None
    phase_confidence: float = 0.0
    answer: ProbeAnswer | None = None

    @property
    def regime(self) -> NDArray[np.float64] | None:
        """The regime parameter: the robot's current estimate (``obs.current``, N), or None."""
        return self.obs.current


@runtime_checkable
class Skill(Protocol):
    """A task skill the executor runs (chosen by action from the skill registry)."""

    def memory_kind(self, phase: str) -> str | None:
        """Model kind the skill needs from the memory in ``phase`` (None: no model)."""
        ...

    def enter(self, phase: str, ctx: SkillContext) -> None:
        """Start ``phase``; ``ctx.answer`` holds the memory's answer for it."""
        ...

    def command(self, phase: str, ctx: SkillContext, tp: float) -> Command:
        """Set-points for this tick, ``tp`` seconds into the phase."""
        ...

    def task_state(self, ctx: SkillContext) -> NDArray[np.float64] | None:
        """The skill's task-frame state (logged as channel ``x``), or None."""
        ...
