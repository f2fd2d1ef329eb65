"""The valve task's settings: contact, turn, torque limits, regrasps, which model runs the DMP phases."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from ...execution._config import VALVE_KINDS
from ...skills import INFLUENCE_MODES
from ...validation import ValidationError, check_array, check_positive

__all__ = ["TURN_ANGLE", "VALVE_KINDS", "ValveConfig"]

#: the mission's turn, rad: the operator asks for a quarter turn, stopped 2 degrees short of the
#: valve's end stop at 90 degrees.  A mission parameter, named once: the robot's skill turns to it
#: (``ValveConfig.turn_angle``) and the scripted teacher of the demonstrations reads the same value.
TURN_ANGLE = math.radians(88.0)


@dataclass(frozen=True)
class ValveConfig:
    """Settings of the valve task (validated on construction).

    Attributes
    ----------
    contact_force : float, default 2.0
        F/T force (N) that ends the valve reach when the stored skill has no fitted one.  The
        skill fitted from demonstrations carries its own
        (:func:`~cogskills.tasks.valve.switches.fit_contact_force`, in the leaf's metrics) and
        uses it; this fallback serves skills stored before the switches were fitted (a warning
        is logged and a "switch fallback" event recorded).  2.0 N is the sensed force's
        pre-contact median plus ten of its robust deviations (about 0.36 N and 0.16 N in the
        recordings of development seed 700): far above the sensor's noise, below the
        first-contact level of all but the gentlest demonstrated contacts.
    reach_distance : float or None, default None
        Sensed distance to the valve (m) below which the approach hands over to the reach, when
        the stored skill has no fitted one
        (:func:`~cogskills.tasks.valve.switches.fit_reach_distance`).  None: without a fitted
        distance the approach ends on the DMP's own timing or the filtered phase only.
    turn_rate : float, default 0.24
        The turning controller's top roll rate, rad/s, when the stored skill has no fitted
        one (:func:`~cogskills.tasks.valve.switches.fit_turn_rate`, the demonstrations' rate):
        a fifth of the wrist roll joint's 1.2 rad/s limit.
    turn_angle : float, default :data:`TURN_ANGLE` (88 degrees)
        Desired valve angle, rad: the mission's quarter turn, the one value the robot shares
        with the teacher of its demonstrations.
    torque_soft, torque_limit : float, default 5.0, 7.5
        F/T torque (N m) where the turning rate starts to drop and reaches 0.
    max_regrasps : int, default 2
        Re-reaches allowed after the grip slipped or the contact was lost.
    slip_torque : float, default 0.5
        Torque about the tool's axis (N m, running mean over about 0.5 s; positive as the
        valve resists the turn) that the F/T sensor feels while the grip turns the valve.
        A roll the vision calls a slip (the tool ``slip_margin`` past the sensed bar) is one
        only when the tool has also rolled that far since it last felt this much: the bar's
        track lags a turning bar (by up to 0.45 rad on development seeds), while the
        panel's valves resist a turn with 1-2 N m.  0 judges a slip by vision alone.
    slip_margin : float, default 0.305
        A grip has slipped when the tool rolled this much more than the bar was seen to
        turn, and this much since it last felt the valve's resistance, rad: half the
        V-gripper's half opening angle (0.61 rad), the roll error its seat centres the bar
        through with margin.
    turn_ratio : float, default 1.0
        The valve's turn per radian of the tool's roll while the grip holds, when the stored
        skill has no fitted one (:func:`~cogskills.tasks.valve.switches.fit_turn_ratio`, the
        demonstrations' ratio of the valve's turn to the tool's roll over the turn): 1 is a
        rigid grip.
    bar_weight : float, default 0.0
        Weight of the sensed bar angle in the valve's estimated angle that ends the turn
        (:meth:`~cogskills.tasks.valve.ValveSkill.turn_estimate`); the rest goes to the
        valve's angle at the grasp (the sensed bar averaged while it stood still) plus the
        encoder-measured roll since the grasp times the turn ratio.  The least-variance
        weight of the two references' measured errors (development seeds 702-719 calm and
        700-704 high current, 163 turns from a first grasp: the sensed bar at the turn's end
        2.4-2.5 degrees standard deviation, the grasp's angle plus the encoders' turn
        1.2-1.3, correlated 0.2-0.4) is 0.11-0.12, near 0: the sensed bar then only checks
        the grip (the slip logic).  1 judges the end on the
        sensed bar alone (the ablation).  A turn after a regrasp is judged on the sensed bar
        alone whatever the weight: the bar may have turned in the slip, and the window it stood
        still in before the new grasp is short (on development seed 709 its mean read 7.6
        degrees high and the valve stopped at 81).
    kind_valve : {"pdmp", "dmp"}, default "pdmp"
        Model kind of the valve skill: ``"pdmp"`` (the regime-blended
        :class:`~cogskills.skills.ParametricDMP`) or ``"dmp"`` (one
        :class:`~cogskills.skills.AttractorDMP`, the single-strategy baseline).
    influence : {"inverse_distance", "inverse_square", "paper"} or None, default None
        How the p-DMP weights its regime groups at run time; ``None`` keeps the stored
        model's own setting (``ParametricDMP.influence``).
    reach_mode : {"guarded", "dmp"}, default "guarded"
        How the valve skill runs its DMPs: ``"guarded"`` (the name kept for compatibility)
        with the general DMP extensions (goal adaptation of the roll, phase stopping), or
        ``"dmp"``, the bare DMPs (the ablation); in both the command is the DMP's own
        output, F/T contact ends the reach and the safety layer applies.
    valve_frame_offset : tuple of 3 float, default (0.0125, 0.0, 0.0)
        Offset (target frame) from the sensed target point to the valve-frame origin, m: the
        fallback for skills trained before the trainer fitted it from the demonstrations
        (:class:`~cogskills.tasks.valve.metrics.ValveFrameFit`, stored with each valve DMP,
        which the skill uses when present); the value is the bar's half-thickness, the
        offset for a detector that measures the bar's face.
    """

    contact_force: float = 2.0
    reach_distance: float | None = None
    turn_rate: float = 0.24
    turn_angle: float = TURN_ANGLE
    torque_soft: float = 5.0
    torque_limit: float = 7.5
    max_regrasps: int = 2
    slip_torque: float = 0.5
    slip_margin: float = 0.305
    turn_ratio: float = 1.0
    bar_weight: float = 0.0
    kind_valve: str = "pdmp"
    influence: str | None = None
    reach_mode: str = "guarded"
    valve_frame_offset: tuple[float, float, float] = (0.0125, 0.0, 0.0)

    def __post_init__(self) -> None:
        for name in ("contact_force", "turn_rate", "turn_angle", "torque_limit", "slip_margin", "turn_ratio"):
            check_positive(name, getattr(self, name))
        check_positive("slip_torque", self.slip_torque, strict=False)
        if not (isinstance(self.bar_weight, (int, float)) and 0.0 <= self.bar_weight <= 1.0):
            raise ValidationError(
                f"bar_weight must be a number in [0, 1] (1: the sensed bar alone), got {self.bar_weight!r}"
            )
        if self.reach_distance is not None:
            check_positive("reach_distance", self.reach_distance)
        if not 0 <= self.torque_soft < self.torque_limit:
            raise ValidationError(
                f"Expected 0 <= torque_soft < torque_limit, got {self.torque_soft}, {self.torque_limit}"
            )
        if isinstance(self.max_regrasps, bool) or not isinstance(self.max_regrasps, (int, np.integer)):
            raise ValidationError(f"max_regrasps must be an int >= 0, got {self.max_regrasps!r}")
        if self.max_regrasps < 0:
            raise ValidationError(f"max_regrasps must be an int >= 0, got {self.max_regrasps!r}")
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
        check_array("valve_frame_offset", self.valve_frame_offset, shape=(3,))

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        """The names of the settings (the keywords ``ExecutorConfig`` once took for them)."""
        return tuple(f.name for f in fields(cls))
