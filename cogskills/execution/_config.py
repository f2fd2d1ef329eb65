"""The executor's settings: safety limits, watchdog, controllers' gains, which skill models to use."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..labels import PHASES
from ..skills import INFLUENCE_MODES
from ..validation import ValidationError, check_array, check_positive

__all__ = ["ExecutorConfig", "VALVE_KINDS"]

#: model kinds the valve skill reproduces: the parametric DMP or one attractor DMP
VALVE_KINDS = ("pdmp", "dmp")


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
        Saturation of the end-effector set-point, m/s and rad/s.
    contact_force : float, default 3.0
        F/T force (N) that ends the valve reach.
    workspace_radius : float, default 4.0
        Abort when the vehicle is farther than this from the target, m.
    target_lost_time : float, default 3.0
        Abort when the target has not been detected for this long, s, in a phase whose
        skill needs it (``Skill.needs_target``), or at the start of a run.
    target_hold_time : float, default 1.0
        With no new detection for this long (s) in a phase whose skill needs the target,
        the robot holds station (zero set-points, the phase clock paused) and looks.
    turn_angle : float, default 88 degrees
        Desired valve angle, rad.
    torque_soft, torque_limit : float, default 5.0, 7.5
        F/T torque (N m) where the turning rate starts to drop and reaches 0.
    max_regrasps : int, default 2
        Re-reaches allowed after the grip slipped or the contact was lost.
    kind_valve : {"pdmp", "dmp"}, default "pdmp"
        Model kind of the valve skill: ``"pdmp"`` (the regime-blended
        :class:`~cogskills.skills.ParametricDMP`) or ``"dmp"`` (one
        :class:`~cogskills.skills.AttractorDMP`, the single-strategy baseline).
    influence : {"inverse_distance", "inverse_square", "paper"} or None, default None
        How the p-DMP weights its regime groups at run time; ``None`` keeps the stored
        model's own setting (``ParametricDMP.influence``).
    use_network : bool, default True
        Interpret each tick with the stored network (logged; drives the object when not given).
    reach_mode : {"guarded", "dmp"}, default "guarded"
        How the valve skill runs its DMPs: ``"guarded"`` (the name kept for compatibility)
        with the general DMP extensions (goal adaptation of the roll, phase stopping), or
        ``"dmp"``, the bare DMPs (the ablation); in both the command is the DMP's own
        output, F/T contact ends the reach and the safety layer applies.
    valve_frame_offset : tuple of 3 float, default (0.0125, 0.0, 0.0)
        Offset (target frame) from the sensed target point to the valve-frame origin, m.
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
    contact_force: float = 3.0
    workspace_radius: float = 4.0
    target_lost_time: float = 3.0
    target_hold_time: float = 1.0
    turn_angle: float = math.radians(88.0)
    torque_soft: float = 5.0
    torque_limit: float = 7.5
    max_regrasps: int = 2
    kind_valve: str = "pdmp"
    influence: str | None = None
    use_network: bool = True
    reach_mode: str = "guarded"
    valve_frame_offset: tuple[float, float, float] = (0.0125, 0.0, 0.0)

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
        for name in (
            "ee_speed_limit",
            "roll_rate_limit",
            "contact_force",
            "workspace_radius",
            "target_lost_time",
            "target_hold_time",
            "turn_angle",
            "torque_limit",
        ):
            check_positive(name, getattr(self, name))
        if not 0 <= self.torque_soft < self.torque_limit:
            raise ValidationError(
                f"Expected 0 <= torque_soft < torque_limit, got {self.torque_soft}, {self.torque_limit}"
            )
        if self.kind_valve == "regime-dmp":
            raise ValidationError(
                "kind_valve must be 'pdmp' or 'dmp'; the regime blend 'regime-dmp' is the p-DMP with "
                "influence='inverse_square': use kind_valve='pdmp', influence='inverse_square'"
            )
        if self.kind_valve not in VALVE_KINDS:
            raise ValidationError(f"kind_valve must be 'pdmp' or 'dmp', got {self.kind_valve!r}")
        if self.influence is not None and self.influence not in INFLUENCE_MODES:
            raise ValidationError(
                f"influence must be None (the stored model's) or one of {', '.join(INFLUENCE_MODES)}, "
                f"got {self.influence!r}"
            )
        if self.reach_mode not in ("guarded", "dmp"):
            raise ValidationError(f"reach_mode must be 'guarded' or 'dmp', got {self.reach_mode!r}")
        return self

    def tick_limit(self, max_time: float) -> int:
        """The run's tick budget: :attr:`max_ticks`, or derived from ``max_time`` (s) when None."""
        if self.max_ticks is not None:
            return int(self.max_ticks)
        return int(math.ceil(2.0 * max_time / self.dt)) + 10
