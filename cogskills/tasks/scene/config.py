"""The open-scene runtime's settings: the survey, the flight to the stance and the station kept there."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ...execution._track_features import TrackSelection
from ...execution._track_state import TrackerConfig
from ...validation import ValidationError, check_positive

__all__ = ["SceneConfig"]


@dataclass(frozen=True)
class SceneConfig:
    """Settings of the open-scene runtime (validated on construction).

    Attributes
    ----------
    tracker : TrackerConfig
        The multi-target tracker of the anonymous detections; its tracks live 60 s unseen
        (``max_unseen``): the scene's objects lie still, and the goal leaves the cameras'
        view while the vehicle flies over it.
    selection : TrackSelection
        When a track is taken for the mission's object.
    survey_time : float, default 2.0
        The robot holds station and looks at least this long before it decides, s: ten
        captures of the 5 Hz detector, so that every body in view has its 3-of-5 confirmed
        track and a median extent over several sightings.
    survey_settle : float, default 1.0
        While a tentative track is still in the tracker at ``survey_time`` (a body first seen
        late in the look: it is confirmed or dropped within the tracker's ``confirm_scans``
        scans), the robot looks on, at most this much longer, s: the decision is made on the
        bodies it is about to see, a wall beside the goal among them.
    kp : tuple of 4 float, default (0.4, 0.4, 0.4, 0.6)
        Gains of the vehicle's pose controller on the navigation estimate, 1/s (surge, sway,
        heave, yaw): a time constant of 2.5 s, slower than the vehicle's velocity loop.
    vmax : tuple of 4 float, default (0.2, 0.1, 0.12, 0.2)
        Its saturation per axis (m/s, rad/s), inside the executor's vehicle limits.
    flight_speed : float, default 0.2
        Pace of the stance path's reference along its way, m/s (yaw at ``flight_speed`` rad/s).
    lead : float, default 0.3
        The reference waits while the vehicle lags it by more than this, m.
    arrived, aligned : float, default 0.04, 0.04
        The vehicle is at its stance within these errors (m, rad) ...
    settle : float, default 1.0
        ... for this long, s; then the arm starts.
    patience, close : float, default 60.0, 0.1
        A vehicle that cannot settle goes on after ``patience`` s of flight when within
        ``close`` m of its stance; farther off the run ends ("stance not reached").  Farther
        than ``close`` from its stance horizontally the vehicle also comes no lower than its
        tucked tip (at the slew axis' height) can keep the tip's floor over the other tracks
        from: on a stone's top grasp beside a wall the jaw, swung over the wall's end while the
        vehicle came down short of its stance, caught on the wall's top edge and held the
        vehicle 0.2-0.5 m off its stance.
    stall_time, stall_progress : float, default 8.0, 0.05
        A flight whose progress along its path, distance to the stance and lag behind the
        reference (m or rad, the larger) all came down by less than the progress asked (its
        phase by less than 0.02) over the last ``stall_time`` s, farther than
        ``close`` from the stance, is blocked (a body no track holds, or a wall's end measured
        short): it flies to another candidate stance of the decided grasp that is clear of
        the tracks (hull and arm 0.1 m at least), or keeps to its stance when none is.
        ``stall_progress`` is the progress asked at most (far from the stance).
        The slowest flight measured, the sway saturated against a moderate current, made
        4 cm/s.
    stall_share, stall_floor : float, default 0.25, 0.015
        Near the stance the progress asked over ``stall_time`` is ``stall_share`` of the
        distance to the stance at the window's start, at least ``stall_floor`` m (and at
        most ``stall_progress``: the rule above beyond 0.2 m): a vehicle settling onto its
        stance with a time constant up to 28 s (eleven times the pose controller's 2.5 s) is
        not taken as blocked.  A vehicle held still by a contact gained at most 0.011 m in
        8 s on its navigation estimate (the estimate's jitter), below the 0.025 m asked at
        ``close``.
    arm_gain : float, default 1.0
        Pull of the tip onto its descent pose while the vehicle flies, 1/s.
    hold_ki : tuple of 4 float, default (0.1, 0.1, 0.1, 0.1)
        Integral gains of the station keeping at the stance, 1/s^2 (x, y, z, yaw, world frame):
        in a moderate current the proportional hold saturated at ``vmax`` left the vehicle
        drifting off its stance (the velocity loop's own integral is limited).
    hold_vmax : tuple of 4 float, default (0.3, 0.2, 0.2, 0.3)
        Saturation of the station keeping per axis (surge, sway, heave, yaw rate; m/s, rad/s),
        the executor's vehicle limits; the integral is clamped at it.
    reach_shift_max : float, default 0.1
        While the arm approaches and reaches for a pick-up, the station moves the vehicle
        toward the grasp point by what lies beyond the arm's reach
        (``VehicleGeometry.max_reach``), at most this far, m; frozen once the jaw closes.
        Side stances learned 3-5 cm beyond the teacher's left the arm straight and the jaw
        closing on a stone's near edge.
    transit_margin : float, default 0.3
        While its reference is farther than ``descent_radius`` from the stance (horizontally),
        the flight keeps the hull's bottom at least this far above the tallest track seen
        (the seabed placed by the goal's height), m: the arm in its descent pose hangs some
        0.2 m below the hull and a wall the reference crossed lower caught it.
    descent_radius : float, default 0.5
        Within this horizontal distance of the stance the reference comes down onto it, m
        (the lift fades out over the preceding ``descent_radius``).
    relock_radius : float, default 0.3
        A locked track merged away or dead is followed to the confirmed track within this
        horizontal distance of its last estimate, m (objects lie 0.9 m apart at least).
    successor_radius : float, default 0.4
        A locked track that lives on unseen while a track born after its newest hit is
        confirmed within this horizontal distance of its estimate hands the lock on, m: the
        goal moved while hidden (a push under the arm moves it up to 0.3 m), its detections
        fall outside the gate of a track of objects that lie still, and they start a track of
        their own.  Less than half the objects' least spacing (0.9 m).
    successor_after : float, default 1.0
        The locked track must have been unseen this long before a successor takes the lock,
        s: five captures of the 5 Hz detector, longer than a confirmation takes.
    search_after : float, default 4.0
        With no goal track taken this long after the first observation, s, the vehicle
        searches (:class:`~cogskills.tasks.scene.SceneSearch`): twice ``survey_time``, enough for
        every body in view to be confirmed and classified.
    search_angle : float, default 1.4
        The orbit's turn about the track ahead each way, rad (the search's stage when no track
        ahead is large enough to hide a body): 80 degrees,
        so that the side of a 1.1 m wall comes into view from 1.6 m and a body 0.3 m behind its
        middle is seen past its end.
    search_radius : float, default 1.6
        The orbit's least range from that track, m: the hull's half length (0.75 m) and a
        wall's half length clear of each other.
    search_sweep : float, default 0.8
        The sweep's yaw each way about the start heading, rad: half the cameras'
        horizontal field of view, so that the sweep covers twice the first look.
    search_reached, search_dwell : float, default 0.15, 1.0
        A search way-point is reached within ``search_reached`` (m and rad) and held this
        long, s (five captures of the 5 Hz detector: a new body's track is confirmed, 3 of 5;
        the detections keep coming while the vehicle moves there).
    search_sight : float, default 0.8
        A goal track is taken only while in the cameras' sight: its newest detection captured at
        most this long ago, s (the detector's 0.2 s latency and three periods of its 5 Hz
        captures: two missed in a row).  A track found while the vehicle
        flies on leaves the view (a body nearer than 1.2-1.6 m ahead passes under it) with its
        place still known; the search then looks at it (:meth:`SceneSearch.look_at`) before it
        is taken.
    search_leg_time : float, default 30.0
        A way-point not reached in this long, s, is given up for the next.
    search_time : float, default 75.0
        The whole search's budget, s; then the run ends ("goal not found").
    search_behind : float, default 0.4
        Where the search expects a hidden body: this far behind the occluding track's middle,
        along the track's normal away from the vehicle, m (a body hidden by a wall lies close
        behind it; the vantage points aim their view there).
    search_margin : float, default 0.3
        The line of sight from a vantage to that point passes this far outside the occluder's
        sensed end, m: the hidden body's own half length and the track's extent error.
    search_standoff : float, default 2.0
        A vantage's horizontal distance from that point, m: the cameras (0.55 m ahead of and
        below the hull's centre, pitched 0.2 rad down, 1.2 rad vertical aperture) see the
        seabed from 1.2-1.6 m ahead of the hull's centre on at the scenes' start heights
        (1.2-1.6 m), so a body on the seabed nearer passes under their view.
    search_clearance : float, default 1.0
        A vantage keeps the hull's centre this far from every other track's sensed footprint,
        m (the hull's half width and a margin); a vantage closer is turned farther about the
        hidden point.
    """

    tracker: TrackerConfig = field(default_factory=lambda: TrackerConfig(max_unseen=60.0))
    selection: TrackSelection = field(default_factory=TrackSelection)
    survey_time: float = 2.0
    survey_settle: float = 1.0
    kp: tuple[float, float, float, float] = (0.4, 0.4, 0.4, 0.6)
    vmax: tuple[float, float, float, float] = (0.2, 0.1, 0.12, 0.2)
    flight_speed: float = 0.2
    lead: float = 0.3
    arrived: float = 0.04
    aligned: float = 0.04
    settle: float = 1.0
    patience: float = 60.0
    close: float = 0.1
    stall_time: float = 8.0
    stall_progress: float = 0.05
    stall_share: float = 0.25
    stall_floor: float = 0.015
    arm_gain: float = 1.0
    relock_radius: float = 0.3
    successor_radius: float = 0.4
    successor_after: float = 1.0
    search_after: float = 4.0
    search_angle: float = 1.4
    search_radius: float = 1.6
    search_sweep: float = 0.8
    search_reached: float = 0.15
    search_dwell: float = 1.0
    search_sight: float = 0.8
    search_leg_time: float = 30.0
    search_time: float = 75.0
    search_behind: float = 0.4
    search_margin: float = 0.3
    search_standoff: float = 2.0
    search_clearance: float = 1.0
    hold_ki: tuple[float, float, float, float] = (0.1, 0.1, 0.1, 0.1)
    hold_vmax: tuple[float, float, float, float] = (0.3, 0.2, 0.2, 0.3)
    reach_shift_max: float = 0.1
    transit_margin: float = 0.3
    descent_radius: float = 0.5

    def __post_init__(self) -> None:
        if not isinstance(self.tracker, TrackerConfig):
            raise ValidationError(f"tracker must be a TrackerConfig, got {type(self.tracker).__name__}")
        if not isinstance(self.selection, TrackSelection):
            raise ValidationError(f"selection must be a TrackSelection, got {type(self.selection).__name__}")
        for name in ("kp", "vmax", "hold_ki", "hold_vmax"):
            v = np.asarray(getattr(self, name), float)
            if v.shape != (4,) or not np.all(np.isfinite(v)) or np.any(v <= 0):
                raise ValidationError(f"{name} must be 4 positive numbers (surge, sway, heave, yaw), got {v!r}")
        for name in (
            "survey_time",
            "flight_speed",
            "lead",
            "arrived",
            "aligned",
            "settle",
            "patience",
            "close",
            "stall_time",
            "stall_progress",
            "stall_share",
            "stall_floor",
        ):
            check_positive(name, getattr(self, name))
        if self.stall_floor > self.stall_progress:
            raise ValidationError(
                f"stall_floor ({self.stall_floor:g} m) must be at most stall_progress ({self.stall_progress:g} m)"
            )
        check_positive("arm_gain", self.arm_gain)
        for name in ("relock_radius", "successor_radius", "successor_after"):
            check_positive(name, getattr(self, name))
        for name in (
            "search_after",
            "search_angle",
            "search_radius",
            "search_sweep",
            "search_reached",
            "search_dwell",
            "search_sight",
            "search_leg_time",
            "search_time",
            "search_behind",
            "search_margin",
            "search_standoff",
            "search_clearance",
        ):
            check_positive(name, getattr(self, name))
        check_positive("survey_settle", self.survey_settle, strict=False)
        if self.search_after < self.survey_time + self.survey_settle:
            raise ValidationError(
                f"search_after ({self.search_after:g} s) must be at least survey_time + survey_settle "
                f"({self.survey_time:g} + {self.survey_settle:g} s): the vehicle looks before it searches"
            )
        check_positive("descent_radius", self.descent_radius)
        check_positive("reach_shift_max", self.reach_shift_max, strict=False)
        if not (isinstance(self.transit_margin, (int, float)) and np.isfinite(self.transit_margin)):
            raise ValidationError(f"transit_margin must be a finite number of m, got {self.transit_margin!r}")

    @property
    def gate_time(self) -> float:
        """How long the start gate may look: the first look, the search and a second's slack, s."""
        return self.search_after + self.search_time + 1.0
