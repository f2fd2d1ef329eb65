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
    slip_torque : float, default 0.5
        Torque about the tool's axis (N m, running mean over about 0.5 s; positive as the
        valve resists the turn) that the F/T sensor feels while the grip turns the valve.
        A roll the vision calls a slip (the tool 0.3 rad past the sensed bar) is one only
        when the tool has also rolled that far since it last felt this much: the bar's
        track lags a turning bar (by up to 0.45 rad on development seeds), while the
        panel's valves resist a turn with 1-2 N m.  0 judges a slip by vision alone.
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
    object_change : float, default 0.0
        Per-tick probability the phase filter gives a change of the object (an object
        swapped while the robot works: :class:`~cogskills.interpretation.PhaseFilter`'s
        ``change``), so that evidence gathered before a swap cannot outweigh the evidence
        after it for more than a few ticks.  0 (the default) keeps the object static: in
        the simulated pick world the arm enters the laser's fans late in the approach, and
        with 1e-4 the object flickered there and re-planned the approach four times
        (development seed 7).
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
    slip_torque: float = 0.5
    kind_valve: str = "pdmp"
    influence: str | None = None
    use_network: bool = True
    reach_mode: str = "guarded"
    valve_frame_offset: tuple[float, float, float] = (0.0125, 0.0, 0.0)
    object_confidence: float = 0.9
    grasp_confidence: float = 0.8
    phase_confidence: float = 0.5
    phase_look_time: float = 1.0
    look_time: float = 6.0
    reprobe_margin: float = 0.2
    reprobe_dwell: float = 0.5
    object_change: float = 0.0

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
        check_positive("slip_torque", self.slip_torque, strict=False)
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
        if self.reach_mode not in ("guarded", "dmp"):
            raise ValidationError(f"reach_mode must be 'guarded' or 'dmp', got {self.reach_mode!r}")
        return self

    def tick_limit(self, max_time: float) -> int:
        """The run's tick budget: :attr:`max_ticks`, or derived from ``max_time`` (s) when None."""
        if self.max_ticks is not None:
            return int(self.max_ticks)
        return int(math.ceil(2.0 * max_time / self.dt)) + 10
