"""The executor's settings: safety limits, watchdog, controllers' gains, which skill models to use."""

from __future__ import annotations

import dataclasses
import inspect
import math
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, TypeVar

import numpy as np

from ..labels import PHASES
from ..validation import ValidationError, check_array, check_positive

__all__ = ["ExecutorConfig", "VALVE_KINDS"]

#: model kinds the valve skill reproduces: the parametric DMP or one attractor DMP
#: (kept here for ``cogskills.execution.VALVE_KINDS``; the valve task's own copy is the same tuple)
VALVE_KINDS = ("pdmp", "dmp")
#: the valve task's name (its key in ``ExecutorConfig.tasks``)
_VALVE_TASK = "valve-turn"
#: the valve task's settings ExecutorConfig once held (accepted as keywords, deprecated)
_VALVE_KEYWORDS = frozenset(
    (
        "contact_force",
        "turn_angle",
        "torque_soft",
        "torque_limit",
        "max_regrasps",
        "slip_torque",
        "kind_valve",
        "influence",
        "reach_mode",
        "valve_frame_offset",
    )
)

_T = TypeVar("_T")


@dataclass
class ExecutorConfig:
    """Tunable limits of the executor (the safety rules, the watchdog and the controllers' gains).

    Attributes
    ----------
    dt : float, default 0.1
        Control tick, s (robot time).
    phase_time_limit : dict of str to float, default {"approach": 60, "reach": 45, "manipulation": 45}
        Seconds allowed per phase before the run aborts.
    max_ticks : int or None, default None
        Watchdog: most control ticks in one run, however the robot's clock moves.  ``None``
        gives ``ceil(2 * max_time / dt) + 10``, twice what the run's time limit needs when the
        clock advances by ``dt`` per tick, so it ends only a run whose clock creeps.
    wall_time_limit : float, default 1800.0
        Watchdog: most wall-clock seconds (``time.monotonic``) of one run, whatever the
        robot's clock says.  30 min is 12 times the 150 s the default phase limits allow
        (a real robot runs in real time, a simulated one faster).
    vehicle_speed_limit : tuple of 4 float, default (0.3, 0.2, 0.2, 0.3)
        Saturation of (surge, sway, heave, yaw rate) set-points, m/s and rad/s.
    ee_speed_limit, roll_rate_limit : float, default 0.2, 0.8
        Saturation of the end-effector set-point, m/s and rad/s: the roll at two thirds of
        the wrist roll joint's 1.2 rad/s limit (the arm's other joints are limited to 0.6 rad/s,
        at the arm's reach about 0.4 m/s: the tool's speed is held at half of that).
    workspace_radius : float, default 4.0
        Abort when the vehicle is farther than this from the target, m.
    target_lost_time : float, default 3.0
        Abort when the target has not been detected for this long, s, in a phase whose
        skill needs it (``Skill.needs_target``), or at the start of a run.
    target_hold_time : float, default 1.0
        With no new detection for this long (s) in a phase whose skill needs the target,
        the robot holds station (zero set-points, the phase clock paused) and looks.
    use_network : bool, default True
        Interpret each tick with the stored network (logged; drives the object when not given).
    object_confidence : float, default 0.9
        Posterior the inferred object needs before the chain starts (and before a phase
        whose skill is probed with it starts); below it the robot holds station and looks.
    grasp_confidence : float, default 0.8
        Posterior ``p(g | a, o, e)`` the decided grasp needs before the chain starts.
    phase_confidence : float, default 0.5
        Posterior the filtered phase needs for the phase the chain is entering (or the one
        it leaves) before the switch; below it the robot holds and looks.
    phase_look_time : float, default 1.0
        Seconds it looks for the phase at most: the chain's switches are sensed events
        (the grasp point reached, F/T contact), which win over a filter that lags (the
        hold is logged as "context unresolved").
    look_time : float, default 6.0
        Seconds of holding station and looking (the robot is asked for a new detection
        every ``look_time / 3``) before a run aborts with reason "ambiguous context".
    reprobe_margin : float, default 0.2
        Posterior lead a rival object needs over the current estimate before the
        memory is probed again (the hysteresis margin); the rival also needs
        ``object_confidence`` itself.
    reprobe_dwell : float, default 0.5
        Seconds the lead must last (the hysteresis dwell).
    object_change : float, default 1e-4
        Per-tick probability the phase filter gives a change of the object (an object
        swapped while the robot works: :class:`~cogskills.interpretation.PhaseFilter`'s
        ``change``), so that evidence gathered before a swap cannot outweigh the evidence
        after it for more than a few ticks (the log odds against the new object stay below
        about log(K / object_change)).  0 keeps the object static: a box seen for a second,
        then a stone, is then named after the frames pooled (the vessel), and a short
        flicker of evidence can hold the run looking.  Chosen on development seeds
        (docs/autonomy.md, "Context"): in the simulated pick world the arm enters the
        laser's fans late in the approach, where a nonzero change re-probes the memory more
        often (26 re-probes in 75 episodes against 2) with the same successes for 1e-5 to 1e-3.
    tasks : mapping of str to a task's settings, default {}
        Each task's own settings by task name (``cogskills.tasks.Task.name``), e.g.
        ``{"valve-turn": ValveConfig(kind_valve="dmp")}``; a task without an entry runs
        with its defaults.  The skill factory of a task receives this config and its own
        settings (:meth:`task_settings`).

    Notes
    -----
    The valve task's settings (``contact_force``, ``turn_angle``, ``torque_soft``,
    ``torque_limit``, ``max_regrasps``, ``slip_torque``, ``kind_valve``, ``influence``,
    ``reach_mode``, ``valve_frame_offset``) live in
    ``cogskills.tasks.valve.ValveConfig``.  They are still accepted as keywords
    (with a DeprecationWarning: they are folded into ``tasks["valve-turn"]`` as a mapping,
    validated by ``ValveConfig`` when the valve skill is built).
    """

    dt: float = 0.1
    phase_time_limit: dict[str, float] = field(
        default_factory=lambda: {"approach": 60.0, "reach": 45.0, "manipulation": 45.0}
    )
    max_ticks: int | None = None
    wall_time_limit: float = 1800.0
    vehicle_speed_limit: tuple[float, float, float, float] = (0.3, 0.2, 0.2, 0.3)
    ee_speed_limit: float = 0.2
    roll_rate_limit: float = 0.8
    workspace_radius: float = 4.0
    target_lost_time: float = 3.0
    target_hold_time: float = 1.0
    use_network: bool = True
    object_confidence: float = 0.9
    grasp_confidence: float = 0.8
    phase_confidence: float = 0.5
    phase_look_time: float = 1.0
    look_time: float = 6.0
    reprobe_margin: float = 0.2
    reprobe_dwell: float = 0.5
    object_change: float = 1e-4
    tasks: Mapping[str, Any] = field(default_factory=dict)

    def check(self) -> ExecutorConfig:
        """Validate every field (raises ValidationError naming it); returns self."""
        check_positive("dt", self.dt)
        for p in PHASES:
            if p not in self.phase_time_limit:
                raise ValidationError(f"phase_time_limit lacks phase {p!r}; give a limit in s for each phase")
            check_positive(f"phase_time_limit[{p!r}]", self.phase_time_limit[p])
        if self.max_ticks is not None and (
            isinstance(self.max_ticks, bool) or not isinstance(self.max_ticks, (int, np.integer)) or self.max_ticks < 1
        ):
            raise ValidationError(
                f"max_ticks must be an int >= 1 or None (derived from the time limit), got {self.max_ticks!r}"
            )
        check_positive("wall_time_limit", self.wall_time_limit)
        v = check_array("vehicle_speed_limit", self.vehicle_speed_limit, shape=(4,))
        if np.any(v <= 0):
            raise ValidationError("vehicle_speed_limit must be positive on every axis")
        for name in ("ee_speed_limit", "roll_rate_limit", "workspace_radius", "target_lost_time", "target_hold_time"):
            check_positive(name, getattr(self, name))
        for name in ("object_confidence", "grasp_confidence", "phase_confidence"):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or not 0.0 <= float(v) <= 1.0:
                raise ValidationError(f"{name} must be a probability in [0, 1], got {v!r}")
        check_positive("look_time", self.look_time)
        check_positive("phase_look_time", self.phase_look_time, strict=False)
        if not isinstance(self.reprobe_margin, (int, float)) or not 0.0 <= float(self.reprobe_margin) < 1.0:
            raise ValidationError(f"reprobe_margin must be in [0, 1), got {self.reprobe_margin!r}")
        check_positive("reprobe_dwell", self.reprobe_dwell, strict=False)
        if not isinstance(self.object_change, (int, float)) or not 0.0 <= float(self.object_change) < 1.0:
            raise ValidationError(f"object_change must be a probability in [0, 1), got {self.object_change!r}")
        if not isinstance(self.tasks, Mapping) or not all(isinstance(k, str) for k in self.tasks):
            raise ValidationError(
                f"tasks must map task names to their settings (e.g. {{'valve-turn': ValveConfig(...)}}), "
                f"got {self.tasks!r}"
            )
        return self

    def task_settings(self, name: str, cls: type[_T]) -> _T:
        """The settings of task ``name`` in :attr:`tasks`, or ``cls()`` (the defaults) without an entry.

        An entry is an instance of ``cls`` or a mapping of its fields (``cls(**entry)``,
        validated by ``cls``).
        """
        cfg = self.tasks.get(name)
        if cfg is None:
            return cls()
        if isinstance(cfg, Mapping):
            try:
                return cls(**cfg)
            except TypeError as exc:
                raise ValidationError(f"tasks[{name!r}]: {exc}; give the fields of {cls.__name__}") from None
        if not isinstance(cfg, cls):
            raise ValidationError(f"tasks[{name!r}] must be a {cls.__name__}, got {type(cfg).__name__}")
        return cfg

    def tick_limit(self, max_time: float) -> int:
        """The run's tick budget: :attr:`max_ticks`, or derived from ``max_time`` (s) when None."""
        if self.max_ticks is not None:
            return int(self.max_ticks)
        return int(math.ceil(2.0 * max_time / self.dt)) + 10


_dataclass_init = ExecutorConfig.__init__


def _init(self: ExecutorConfig, *args: Any, **kwargs: Any) -> None:
    """The dataclass's constructor, also taking the valve task's settings as keywords (deprecated)."""
    legacy = {k: kwargs.pop(k) for k in list(kwargs) if k in _VALVE_KEYWORDS}
    _dataclass_init(self, *args, **kwargs)
    if legacy:
        warnings.warn(
            f"ExecutorConfig({', '.join(f'{k}=...' for k in legacy)}): the valve task's settings moved to "
            f"cogskills.tasks.valve.ValveConfig; pass tasks={{'valve-turn': ValveConfig(...)}}",
            DeprecationWarning,
            stacklevel=2,
        )
        base = self.tasks.get(_VALVE_TASK)
        if base is not None and not isinstance(base, Mapping):
            base = {f.name: getattr(base, f.name) for f in dataclasses.fields(base)}
        self.tasks = {**self.tasks, _VALVE_TASK: {**(base or {}), **legacy}}


_init.__signature__ = inspect.signature(_dataclass_init)  # type: ignore[attr-defined]
_init.__doc__ = _dataclass_init.__doc__
ExecutorConfig.__init__ = _init  # type: ignore[method-assign]
