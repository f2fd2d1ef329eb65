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

Four more members complete the interface; :class:`SkillBase` gives each its
default, so a skill derived from it writes only what it changes:

* ``needs_target(phase) -> bool``: new detections are needed in that phase
  (without one for ``ExecutorConfig.target_hold_time`` the robot holds station
  and looks, and the run aborts after ``target_lost_time``); True in every
  phase by default;
* ``distance(ctx) -> float | None``: the distance ``d`` the interpretation
  network reads, e.g. to a grasp point the skill computed; None (the default)
  keeps the robot's ``Observation.distance``;
* ``phase_rate``: the pace of the skill's canonical system this tick (phase
  stopping), logged as channel ``phase_rate``; None (the default) logs NaN;
* ``run_meta() -> dict``: what the run log's header records of the skill's
  settings (the valve skill: its model kind); empty by default;
* ``decide_context(ctx) -> (object, grasp, posterior) | None``: a skill that finds its
  object and decides its grasp from its own sensing (an open scene's survey) is asked
  at the start gate, in place of the interpretation network, every tick while the robot
  holds station and looks; None means "not yet" (the gate aborts after ``look_time``).
  Without the member (:class:`SkillBase`'s default returns None and is not asked) the
  network decides.

The executor reads them through :func:`needs_target`, :func:`distance_of`,
:func:`phase_rate`, :func:`run_meta_of` and :func:`context_decider`, which give the same defaults for a skill that does not
derive from :class:`SkillBase` and lacks a member.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from ..data import Context
from ..memory import QueryResult
from ..validation import ValidationError
from ._log import SKILL_PARTS, RunLog, stack_setpoints
from ._target import TargetFilter
from .robot import Observation

__all__ = ["Command", "Skill", "SkillBase", "SkillContext"]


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
    regrasp : str or None
        The skill that decides its own context revised its grasp (an open scene's flight,
        on tracks confirmed since the decision): the task takes this grasp from this tick on
        and the memory is probed for the phase anew (event ``context change``).
    parts : mapping of str to ndarray (8,), or None
        The command split into named additive parts (``model``, ``coupling``,
        ``tracking``, ``hand_written``: :data:`~cogskills.execution.SKILL_PARTS`),
        each the vehicle and end-effector set-points side by side (a part left out
        is zero); they sum to ``(vehicle, ee)`` (a channel that is None counts as
        zeros).  Build such a command with :meth:`from_parts`.  The executor logs
        them and adds ``safety`` (what its safety layer changed).
    model : tuple of (ndarray or None, ndarray or None), or None
        The learned model's own set-points ``(vehicle, ee)`` (the older way to say
        where the command comes from, for a skill without ``parts``: the executor then
        splits the command into ``model`` and ``hand_written``, the rest).  None
        without ``parts``: the whole command is ``hand_written``.  With ``parts``,
        :meth:`learned` gives the model's set-points (``model`` plus ``coupling``).
    """

    vehicle: NDArray[np.float64] | None = None
    ee: NDArray[np.float64] | None = None
    gripper: bool | None = None
    next_phase: str | None = None
    done: bool = False
    restart_clock: bool = False
    regrasp: str | None = None
    model: tuple[NDArray[np.float64] | None, NDArray[np.float64] | None] | None = None
    parts: Mapping[str, NDArray[np.float64]] | None = None

    @classmethod
    def from_parts(
        cls,
        parts: Mapping[str, NDArray[np.float64]],
        *,
        vehicle: bool = True,
        ee: bool = True,
        **fields: Any,
    ) -> Command:
        """The command whose set-points are the sum of ``parts`` (name to (8,), of ``SKILL_PARTS``).

        ``vehicle`` / ``ee`` False leave that channel alone (None; its parts must then be zero
        there).  ``fields`` are the other attributes (``gripper``, ``next_phase``, ...).
        """
        unknown = sorted(set(parts) - set(SKILL_PARTS))
        if unknown:
            raise ValidationError(f"unknown command parts {unknown}; a skill fills {', '.join(SKILL_PARTS)}")
        split = {k: np.asarray(v, float).reshape(8) for k, v in parts.items()}
        for sent, block, name in ((vehicle, slice(0, 4), "vehicle"), (ee, slice(4, 8), "ee")):
            if not sent and any(np.any(v[block] != 0.0) for v in split.values()):
                raise ValidationError(
                    f"a command part moves the {name} channel the command leaves alone ({name}=False)"
                )
        total = np.sum(list(split.values()), axis=0) if split else np.zeros(8)
        return cls(
            vehicle=total[:4].copy() if vehicle else None,
            ee=total[4:].copy() if ee else None,
            parts=split,
            **fields,
        )

    def split(self) -> dict[str, NDArray[np.float64]]:
        """The asked command's parts (name to (8,), every one of ``SKILL_PARTS``), summing to it.

        From :attr:`parts`; else ``model`` and ``hand_written`` (the rest) from :attr:`model`;
        else all ``hand_written``.
        """
        asked = stack_setpoints(self.vehicle, self.ee)
        out = {k: np.zeros(8) for k in SKILL_PARTS}
        if self.parts is not None:
            for k, v in self.parts.items():
                out[k] = np.asarray(v, float).reshape(8)
            return out
        if self.model is not None:
            out["model"] = stack_setpoints(*self.model)
        out["hand_written"] = asked - out["model"]
        return out

    def learned(self) -> tuple[NDArray[np.float64], NDArray[np.float64]] | None:
        """The model's set-points ``(vehicle (4,), ee (4,))``: ``model`` plus ``coupling`` (None: none)."""
        if self.parts is None:
            if self.model is None:
                return None
            m = stack_setpoints(*self.model)
            return m[:4], m[4:]
        split = self.split()
        m = split["model"] + split["coupling"]
        return m[:4], m[4:]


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
    target : TargetFilter
        The fused target estimate (the skill reads it, the executor updates it).
    interpreted : mapping of str to str
        This tick's MAP estimate of the interpretation network (empty without one).
    filtered_phase : str or None
        The network's filtered phase (None without a network).
    phase_confidence : float
        Posterior of :attr:`filtered_phase`.
    answer : QueryResult or None
        The memory's answer for the phase being run (None when the skill needs no model there).
    log : RunLog
        The run's log (events only; the executor writes the ticks).
    redetect : callable returning bool
        Asks the robot for a new detection of the target; False when the robot cannot.
    """

    obs: Observation
    task: Context
    target: TargetFilter
    log: RunLog
    redetect: Callable[[], bool]
    interpreted: Mapping[str, str] = field(default_factory=dict)
    filtered_phase: str | None = None
    phase_confidence: float = 0.0
    answer: QueryResult | None = None

    @property
    def regime(self) -> NDArray[np.float64] | None:
        """The regime parameter: the robot's current estimate (``obs.current``, N), or None."""
        return self.obs.current


@runtime_checkable
class Skill(Protocol):
    """A task skill the executor runs (chosen by action from the skill registry).

    The four methods below are required; ``needs_target``, ``distance``,
    ``phase_rate`` and ``run_meta`` (see the module) are optional, each declared
    as a protocol of its own and read through a typed helper, with the
    defaults of :class:`SkillBase` (from which the built-in skills derive).
    """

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


class SkillBase:
    """The defaults of a :class:`Skill`'s optional members; derive a skill from it."""

    @property
    def phase_rate(self) -> float | None:
        """Pace of the skill's canonical system this tick (logged); None: no such pace."""
        return None

    def needs_target(self, phase: str) -> bool:
        """Whether new detections are needed in ``phase`` (every phase by default)."""
        return True

    def distance(self, ctx: SkillContext) -> float | None:
        """The distance ``d`` the interpretation network reads (None: the robot's own)."""
        return None

    def task_state(self, ctx: SkillContext) -> NDArray[np.float64] | None:
        """The skill's task-frame state (logged as channel ``x``); None by default."""
        return None

    def run_meta(self) -> dict[str, Any]:
        """What the run log's header records of the skill's settings (none by default)."""
        return {}

    def decide_context(self, ctx: SkillContext) -> tuple[str, str, Mapping[str, float]] | None:
        """The skill's own object, grasp and grasp posterior (None: the network decides).

        The executor's start gate asks it each tick until it returns them.  A skill that has
        its own also in a given context (the operator named the object and the grasp,
        ``ctx.task``) returns those once it has found its target there.
        """
        return None

    def gate_velocity(self, ctx: SkillContext) -> NDArray[np.float64] | None:
        """The vehicle's body velocity set-point (4,) while the executor looks at its start gate
        (e.g. an open scene's search turning the cameras over the scene); None holds still.

        The executor saturates it like any set-point, and a fault still ends with zero set-points.
        """
        return None


@runtime_checkable
class _TargetNeeding(Protocol):
    def needs_target(self, phase: str) -> bool: ...


@runtime_checkable
class _Measuring(Protocol):
    def distance(self, ctx: SkillContext) -> float | None: ...


@runtime_checkable
class _Paced(Protocol):
    @property
    def phase_rate(self) -> float | None: ...


def check_skill(skill: object, what: str) -> Skill:
    """``skill`` when it implements :class:`Skill`; else a ValidationError naming ``what``."""
    if not isinstance(skill, Skill):
        raise ValidationError(
            f"{what} does not implement cogskills.execution.Skill (memory_kind, enter, command, "
            f"task_state), got {type(skill).__name__}"
        )
    return skill


def needs_target(skill: Skill, phase: str) -> bool:
    """``skill.needs_target(phase)``, True for a skill without the member (:class:`SkillBase`)."""
    return bool(skill.needs_target(phase)) if isinstance(skill, _TargetNeeding) else True


def distance_of(skill: Skill) -> Callable[[SkillContext], float | None] | None:
    """``skill.distance``; None for a skill without its own (none, or :class:`SkillBase`'s
    default): the executor then reads the robot's ``Observation.distance``."""
    if not isinstance(skill, _Measuring) or type(skill).distance is SkillBase.distance:
        return None
    return skill.distance


@runtime_checkable
class _Described(Protocol):
    def run_meta(self) -> dict[str, Any]: ...


def run_meta_of(skill: Skill) -> dict[str, Any]:
    """``skill.run_meta()``, empty for a skill without the member (:class:`SkillBase`)."""
    return dict(skill.run_meta()) if isinstance(skill, _Described) else {}


@runtime_checkable
class _Deciding(Protocol):
    def decide_context(self, ctx: SkillContext) -> tuple[str, str, Mapping[str, float]] | None: ...


@runtime_checkable
class _Gating(Protocol):
    def gate_velocity(self, ctx: SkillContext) -> NDArray[np.float64] | None: ...


def gate_mover(skill: Skill) -> Callable[[SkillContext], NDArray[np.float64] | None] | None:
    """``skill.gate_velocity``; None for a skill without its own (the gate holds still)."""
    if not isinstance(skill, _Gating) or type(skill).gate_velocity is SkillBase.gate_velocity:
        return None
    return skill.gate_velocity


def context_decider(
    skill: Skill,
) -> Callable[[SkillContext], tuple[str, str, Mapping[str, float]] | None] | None:
    """``skill.decide_context``; None for a skill without its own (none, or :class:`SkillBase`'s
    default): the executor's start gate then asks the interpretation network."""
    if not isinstance(skill, _Deciding) or type(skill).decide_context is SkillBase.decide_context:
        return None
    return skill.decide_context


def phase_rate(skill: Skill) -> float | None:
    """``skill.phase_rate``, None for a skill without the member (:class:`SkillBase`)."""
    return skill.phase_rate if isinstance(skill, _Paced) else None
