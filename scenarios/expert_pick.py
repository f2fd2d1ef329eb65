r"""A scripted pilot for the pick world: pick-up (top, lateral, front) and push.

The expert drives the I-AUV only through the :class:`cogskills.execution.Robot` protocol
(end-effector velocity commands and the gripper), as the human pilots of Santos et al. (§V)
did with a gamepad, and records each attempt as a labelled :class:`cogskills.data.Demonstration`.

Motion
------
Each segment (approach to a pre-grasp point, reach onto the grasp point,
lift or push) follows a minimum-jerk path between way-points,

.. math::

    p(\tau) = p_0 + (p_1 - p_0)(10\tau^3 - 15\tau^4 + 6\tau^5)
      + b\, \sin(\pi \tau), \qquad \tau = t / T,

tracked with a feed-forward plus proportional law
:math:`v = \dot p + k_p (p - \hat p)` (saturated).  Human-like variability is
seeded: the segment durations :math:`T`, a sideways bow :math:`b` of the
approach path, small pauses (hesitations) and the waiting times before and
after closing the jaw.  The jaw's roll is servoed so that its fingers close
across the object's narrow side.

Labels
------
State ``x`` = the four arm joint angles then the tool tip position, DoFs ``("slew", "elevation", "elbow",
"roll", "ee_x", "ee_y", "ee_z")`` (the first four angular). Per-sample phase from the true
end-effector-to-grasp-point distance (the teacher's knowledge) with thresholds (Santos §IV-A), made monotone in
time: approach while ``d > REACH_DISTANCE``, reach while ``d > MANIPULATION_DISTANCE``, then manipulation, which
also starts where the tool first touches the object. Features: ``theta`` (n, 4), ``laser`` (n, 32), ``distance``
(n, 1), ``current`` (n, 3) zeros (the vehicle is held in still water), and ``object_pose`` (n, 4), the object's
true position and heading, from which the trainers learn the grasp point in the object's frame
(:func:`cogskills.execution.canonical_pick_demo`). The distance ``d`` is the sensed tip to the grasp point
placed on the *detected* object pose, what the executor computes at run time; the pilot itself steers to the
true grasp point (the teacher knows more than the student).

The CLI (``cogskills record pick``) calls :func:`record_pick`.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from cogskills.data import Demonstration
from cogskills.execution import Observation, TargetFilter, sensed_features
from cogskills.geometry import euler_to_matrix, rot_z
from cogskills.labels import PHASES
from cogskills.tasks.pick.state import RECORDED_ANGULAR, RECORDED_DOFS, PickState
from cogskills.validation import ValidationError

from .pick import _SLEW_AXIS, PickTask, _check_action
from .sensors import SensorNoise

logger = logging.getLogger(__name__)

__all__ = [
    "DOF_NAMES",
    "MANIPULATION_DISTANCE",
    "PUSH_ADVANCE",
    "REACH_DISTANCE",
    "PickExpert",
    "phases_from_distance",
    "record_pick",
]

#: distance below which a sample is in the reach phase, m: the valve task's too, and above every
#: pause of the approach at its pre-grasp point (14-17 cm); at 0.15 m the threshold cut through
#: those pauses and the same still tip was labelled approach in one attempt and reach in the next
REACH_DISTANCE = 0.20
#: distance below which a sample is in the manipulation phase, m
MANIPULATION_DISTANCE = 0.025
#: names of the state columns of a recorded demonstration (the pick task's recorded state)
DOF_NAMES = RECORDED_DOFS
_ANGULAR = RECORDED_ANGULAR
#: expert tick (commands and samples), s
TICK = 0.05
#: the elbow limit keeps the tip at least this far from the elevation joint (with margin), m
_MIN_REACH = 0.56
#: roll joint angle (times the side) of the closed jaw in a forward push, rad: the angle the
#: original path drifted to (0.33-0.45); crossing over the object at the start height left it
#: at 0.16-0.26, where stones spun off the jaw (expert success 70 % instead of 100 %)
PUSH_ROLL = 0.4
#: a forward push pauses this far behind the contact before it moves onto it, m: beyond the
#: manipulation threshold, so the pause is the reach's (at 2.5 cm it straddled the threshold)
PUSH_BEHIND = 0.04
#: the object advance a pilot pushes for, m: at least this plus up to the spread (the task asks
#: for :data:`scenarios.pick.PUSH_DISTANCE`; the pilot watches the object, not the tip)
PUSH_ADVANCE = 0.25
PUSH_ADVANCE_SPREAD = 0.04
#: the pilot's push speed (times the style's speed), m/s, its ramp-up, s, and the advance left
#: over which it slows down, m
PUSH_SPEED = 0.06
PUSH_RAMP = 0.6
PUSH_SLOW = 0.04
#: steering onto the object's centre line while pushing: gain, 1/s, and its most, m/s
PUSH_CENTRING = 2.0
PUSH_CENTRING_MAX = 0.04
#: the tip may travel this much further than the push the pilot planned, m, and a push lasts
#: at most this long, s
PUSH_EXTRA_TRAVEL = 0.06
PUSH_TIME_LIMIT = 14.0
#: the pilot's servo (the robot designs its own): roll gain 1/s and clip rad/s, the reach's speed m/s,
#: the settle tolerance m, the reach's settle time s, the range of its tracking gains 1/s
_ROLL_GAIN, _ROLL_SPEED, _REACH_SPEED, _SETTLED, _REACH_SETTLE, _KP_RANGE = 2.0, 0.8, 0.08, 0.005, 2.0, (2.5, 3.5)


def phases_from_distance(
    d: Sequence[float] | NDArray[np.float64],
    reach: float = REACH_DISTANCE,
    manipulation: float = MANIPULATION_DISTANCE,
    *,
    contact: Sequence[bool] | NDArray[np.bool_] | None = None,
) -> NDArray[np.str_]:
    """Phase per sample from the end-effector-to-target distance (and the tool's contact).

    A sample is ``approach`` while ``d > reach``, ``reach`` while
    ``d > manipulation`` and ``manipulation`` below, or from the first sample
    at which the tool touches the object (``contact``: the jaw that meets a
    push's object a few millimetres before the planned contact point is
    manipulating it, whatever the distance says); phases never go back (the
    running maximum of the phase index), so a noisy distance does not flicker
    between phases.

    Parameters
    ----------
    d : array-like, shape (n,)
        Distances, m (NaN counts as far).
    reach, manipulation : float
        Thresholds, m, ``reach > manipulation > 0``.
    contact : array-like of bool, shape (n,), optional
        Whether the tool touches the object at each sample.

    Returns
    -------
    phase : ndarray of str, shape (n,)
    """
    if not (reach > manipulation > 0):
        raise ValidationError(
            f"Expected thresholds reach > manipulation > 0, got reach={reach}, manipulation={manipulation}"
        )
    dist = np.asarray(d, dtype=float)
    if dist.ndim != 1:
        raise ValidationError(f"Expected d with 1 dimension (n,), got shape {dist.shape}")
    dist = np.where(np.isnan(dist), np.inf, dist)
    idx = np.where(dist > reach, 0, np.where(dist > manipulation, 1, 2))
    if contact is not None:
        touch = np.asarray(contact, dtype=bool)
        if touch.shape != dist.shape:
            raise ValidationError(f"Expected contact with shape {dist.shape} like d, got shape {touch.shape}")
        idx = np.where(touch, 2, idx)
    idx = np.maximum.accumulate(idx) if idx.size else idx
    return np.asarray(PHASES.values, dtype=np.str_)[idx]


def _fill_gaps(d: NDArray[np.float64]) -> NDArray[np.float64]:
    """Samples without a detection (NaN) take the last detected value (the first one before it)."""
    d = np.asarray(d, float).copy()
    ok = np.isfinite(d)
    if not ok.any():
        raise ValidationError("the target was never detected during the attempt; no distance to record")
    idx = np.where(ok, np.arange(d.size), 0)
    np.maximum.accumulate(idx, out=idx)
    first = int(np.argmax(ok))
    idx[:first] = first
    return d[idx]


def _min_jerk(tau: float) -> tuple[float, float]:
    tau = min(max(tau, 0.0), 1.0)
    s = tau**3 * (10 - 15 * tau + 6 * tau**2)
    ds = 30 * tau**2 * (1 - tau) ** 2
    return s, ds


@dataclass
class _Style:
    """The seeded, human-like parameters of one attempt."""

    speed: float
    approach_T: float
    reach_T: float
    lift_T: float
    bow: NDArray[np.float64]
    close_wait: float
    hold_wait: float
    hesitations: list[tuple[int, float, float]]  # (segment, at tau, seconds)
    kp: float


class PickExpert:
    """The scripted pilot of one :class:`scenarios.pick.PickTask`.

    Parameters
    ----------
    task : PickTask
        The world to act in (only ``task.robot`` is driven; the task's
        geometry stands for what the pilot sees on the display).
    rng : numpy.random.Generator
        Source of the human-like variability.
    """

    def __init__(self, task: PickTask, rng: np.random.Generator) -> None:
        self.task = task
        self.robot = task.robot
        self.rng = rng
        r = rng
        hes: list[tuple[int, float, float]] = []
        for seg in range(3):
            if r.uniform() < 0.35:
                hes.append((seg, float(r.uniform(0.2, 0.8)), float(r.uniform(0.2, 0.7))))
        self.style = _Style(
            speed=float(r.uniform(0.85, 1.2)),
            approach_T=float(r.uniform(4.0, 5.5)),
            reach_T=float(r.uniform(2.0, 3.0)),
            lift_T=float(r.uniform(2.0, 3.0)),
            bow=r.normal(0.0, 0.03, 3) * np.array([1.0, 1.0, 0.5]),
            close_wait=float(r.uniform(0.6, 1.1)),
            hold_wait=float(r.uniform(0.5, 0.9)),
            hesitations=hes,
            kp=float(r.uniform(*_KP_RANGE)),
        )
        self.samples: list[
            tuple[float, NDArray[np.float64], NDArray[np.float64], float, NDArray[np.float64], float, bool]
        ] = []
        self.sensed: list[dict[str, NDArray[np.float64]]] = []  # the robot's extra features per sample
        # the robot's own fusion of the detections, the filter the executor runs
        self.target = TargetFilter()
        self._fused_at = -math.inf  # robot time of the observation last folded in
        self.obs = self.robot.sense()
        self._record(self.obs)

    # ----------------------------------------------------------- primitives
    def _record(self, obs: Observation) -> None:
        pos, yaw = self.task.world.pose()
        true_d = float(np.linalg.norm(self.task.grasp_point_world() - self.robot.arm.tip_pose()[0]))
        self.samples.append(
            (
                obs.time,
                np.asarray(obs.joint_positions[:4], float).copy(),
                np.concatenate([obs.ee_pose[:3], np.asarray(obs.laser, float)]),
                self._sensed_distance(obs),
                np.append(pos, yaw),
                true_d,
                self.task.tool_touches(),
            )
        )
        # on the fused detections, as the executor reads them (_sensed_distance folded this tick in)
        self.sensed.append(sensed_features(obs, target=self.target.pos, extent=self.target.extent))

    def _sensed_filled(self, name: str) -> NDArray[np.float64]:
        """The recorded sensed feature ``name`` (n, k), each column's gaps (no detection) filled."""
        a = np.vstack([f[name] for f in self.sensed])
        return np.column_stack([_fill_gaps(a[:, k]) for k in range(a.shape[1])])

    def _sensed_distance(self, obs: Observation) -> float:
        """``d``: the sensed tip to the grasp point on the *fused* detections (NaN unseen).

        The grasp point in the object's frame is the teacher's knowledge; the
        object's pose is the robot's :class:`~cogskills.execution.TargetFilter`
        estimate from its detections, the same fusion the executor runs, so the
        recorded feature is the distance the executor computes at run time.
        """
        if obs.time != self._fused_at:  # the monitor and the recorder read the same tick
            self.target.update(obs)
            self._fused_at = obs.time
        pos, angles = self.target.pos, self.target.angles
        if pos is None or angles is None:
            return math.nan
        rot = euler_to_matrix(angles)  # scipy's extrinsic "xyz", without its per-call set-up
        g = self.task.grasp_point_at(np.asarray(pos, float), rot)
        return float(np.linalg.norm(g - np.asarray(obs.ee_pose[:3], float)))

    def _roll_rate(self) -> float:
        """Servo the jaw roll so the fingers close across the object's narrow side."""
        # the tool frame from the observed end-effector pose (roll, pitch, yaw about fixed x, y, z)
        r_tip = euler_to_matrix(self.obs.ee_pose[3:6])
        x_t, y_t = r_tip[:, 0], r_tip[:, 1]
        _, yaw = self.task.world.pose()
        # desired closing axis: the object's y axis (horizontal), made orthogonal to the tool axis
        want = np.array([-math.sin(yaw), math.cos(yaw), 0.0])
        want = want - (want @ x_t) * x_t
        n = np.linalg.norm(want)
        if n < 1e-6:
            return 0.0
        want /= n
        if want @ y_t < 0:  # the jaw is symmetric: either finger on either side
            want = -want
        err = math.atan2(float(np.cross(y_t, want) @ x_t), float(y_t @ want))
        return float(np.clip(_ROLL_GAIN * err, -_ROLL_SPEED, _ROLL_SPEED))

    def _push_roll_rate(self) -> float:
        """Forward push: hold the closed jaw at the roll joint angle ``PUSH_ROLL * side``."""
        err = PUSH_ROLL * self.task.side - float(self.obs.joint_positions[3])
        return float(np.clip(_ROLL_GAIN * err, -_ROLL_SPEED, _ROLL_SPEED))

    def _tick(self, v: NDArray[np.float64], roll: bool | None = None) -> None:
        roll = self.task.action != "push" if roll is None else roll
        if roll:
            w = self._roll_rate()
        elif self.task.action == "push" and self.task.grasp == "front":
            w = self._push_roll_rate()
        else:
            w = 0.0
        self.robot.command_end_effector(np.r_[v, w])
        self.obs = self.robot.advance(TICK)
        self._record(self.obs)

    def _hold(self, seconds: float, roll: bool | None = None) -> None:
        for _ in range(max(1, int(round(seconds / TICK)))):
            self._tick(np.zeros(3), roll)

    def _segment(
        self,
        seg: int,
        p1: NDArray[np.float64],
        T: float,
        bow: NDArray[np.float64] | None = None,
        vmax: float = 0.2,
        settle: float = 0.0,
    ) -> None:
        """Follow a min-jerk path from the current tip to ``p1`` in ``T`` s (plus a bow)."""
        p0 = np.asarray(self.obs.ee_pose[:3], float).copy()
        T = T / self.style.speed
        bow = np.zeros(3) if bow is None else bow
        pauses = [(tau, dur) for s, tau, dur in self.style.hesitations if s == seg]
        t = 0.0
        while t < T:
            for k, (tau_h, dur) in enumerate(pauses):
                if t / T >= tau_h:
                    self._hold(dur)
                    pauses.pop(k)
                    break
            t += TICK
            s, ds = _min_jerk(t / T)
            ref = p0 + (p1 - p0) * s + bow * math.sin(math.pi * min(t / T, 1.0))
            dref = (p1 - p0) * ds / T + bow * math.pi / T * math.cos(math.pi * min(t / T, 1.0))
            v = dref + self.style.kp * (ref - self.obs.ee_pose[:3])
            n = np.linalg.norm(v)
            if n > vmax:
                v *= vmax / n
            self._tick(v)
        # settle on the end point (visual correction)
        t = 0.0
        while t < settle:
            e = p1 - self.obs.ee_pose[:3]
            if np.linalg.norm(e) < _SETTLED:
                break
            self._tick(np.clip(self.style.kp * e, -0.06, 0.06))
            t += TICK

    def _shoulder(self, towards: NDArray[np.float64]) -> NDArray[np.float64]:
        """World position of the elevation joint when the arm points ``towards``."""
        pose = self.obs.vehicle_pose
        yaw = float(pose[5])
        axis = pose[:3] + rot_z(yaw) @ _SLEW_AXIS
        h = np.r_[(towards - axis)[:2], 0.0]
        n = np.linalg.norm(h)
        return np.asarray(axis + (0.10 * h / n if n > 1e-9 else 0.0), dtype=np.float64)

    def _reachable(self, p: NDArray[np.float64]) -> NDArray[np.float64]:
        """Push ``p`` out from the shoulder until the folded elbow can reach it."""
        s = self._shoulder(p)
        d = p - s
        n = float(np.linalg.norm(d))
        if n >= _MIN_REACH:
            return p
        h = np.r_[d[:2], 0.0]
        h /= max(np.linalg.norm(h), 1e-9)
        # move horizontally outwards until |p - s| = _MIN_REACH
        r_need = math.sqrt(max(_MIN_REACH**2 - d[2] ** 2, 0.0))
        return np.asarray(p + h * (r_need - float(np.linalg.norm(d[:2]))), dtype=np.float64)

    def _clear_bow(self, p0: NDArray[np.float64], p1: NDArray[np.float64]) -> NDArray[np.float64]:
        """Extra bow that keeps the path's middle reachable (away from the shoulder)."""
        mid = 0.5 * (p0 + p1)
        return self._reachable(mid + self.style.bow) - mid

    def _target(self) -> NDArray[np.float64]:
        """The grasp point (world): the teacher knows where the object is and where to grasp it."""
        return self.task.grasp_point_world()

    # ------------------------------------------------------------- attempts
    def pick_up(self) -> None:
        """Approach a pre-grasp point, reach the grasp point, close the jaw, lift."""
        st = self.style
        a = self.task.approach
        g = self._target()
        back = 0.14 + float(self.rng.uniform(0.0, 0.03))
        pre = g - a * back
        if self.task.grasp != "top":
            pre = pre + np.array([0.0, 0.0, 0.03])
        self.robot.command_gripper(False)
        p0 = np.asarray(self.obs.ee_pose[:3], float)
        self._segment(0, pre, st.approach_T, bow=self._clear_bow(p0, pre), settle=4.0)
        self._segment(1, self._target(), st.reach_T, vmax=_REACH_SPEED, settle=_REACH_SETTLE)
        self._hold(0.2)
        self.robot.command_gripper(True)
        self._hold(st.close_wait)
        self.target.carry(self.obs)  # the object now moves with the jaw, hidden by it
        lift = 0.22 + float(self.rng.uniform(0.0, 0.04))
        up = self._reachable(self.obs.ee_pose[:3] + np.array([0.0, 0.0, lift]))
        self._segment(2, up, st.lift_T, vmax=0.1, settle=1.0)
        self._hold(st.hold_wait)

    def push(self) -> None:
        """Close the jaw, come down behind the object, push it along the asked direction."""
        st = self.style
        task = self.task
        d = np.r_[task.push_direction, 0.0]
        # the contact point on the object's centre line, behind it along the push
        # (the pilot sees the object; an off-centre push turns it away)
        contact = task.grasp_point_world()
        if task.grasp == "front":
            # come in from the side at the contact height: from above the tip would
            # have to fold closer to the shoulder than the elbow allows
            pre = contact + (np.array([-d[1], d[0], 0.0]) * (task.side * 0.12) + [0.0, 0.0, 0.03]) - d * 0.025
            dist = 0.30 + float(self.rng.uniform(0.0, 0.03))
        else:
            pre = contact + np.array([0.0, 0.0, 0.01]) - d * 0.07
            dist = 0.36 + float(self.rng.uniform(0.0, 0.04))
        advance = PUSH_ADVANCE + float(self.rng.uniform(0.0, PUSH_ADVANCE_SPREAD))
        self.robot.command_gripper(True)
        pre = self._reachable(pre)
        # come down onto ``pre`` from above the object's top (a tall vessel is in the way)
        clear = task.world.seabed_z + task.world.top_height() + 0.06
        high = self._reachable(np.r_[pre[:2], max(pre[2], clear)])
        p0 = np.asarray(self.obs.ee_pose[:3], float)
        if task.grasp == "front":
            # the side to come down on lies beyond the object (the near side is too close to
            # the shoulder): cross over it at the start height, then come down beside it, so
            # the path stays clear of any object whatever its height (a learned path is reused
            # for objects never demonstrated)
            over = self._reachable(np.r_[high[:2], max(p0[2], high[2])])
            self._segment(0, over, st.approach_T, bow=self._clear_bow(p0, over) * np.array([1.0, 1.0, 0.0]), settle=2.0)
            p0 = np.asarray(self.obs.ee_pose[:3], float)
            self._segment(0, high, 0.5 * st.approach_T, vmax=0.1, settle=2.0)
        else:
            self._segment(0, high, st.approach_T, bow=self._clear_bow(p0, high), settle=4.0)
        if high[2] > pre[2] + 0.01:
            self._segment(0, pre, 0.8 * st.reach_T, vmax=0.1, settle=2.0)
        if task.grasp == "front":  # beside the object, then behind it, then push
            self._segment(1, contact - d * PUSH_BEHIND, st.reach_T, vmax=_REACH_SPEED, settle=1.0)
        self._segment(1, contact, st.reach_T, vmax=_REACH_SPEED, settle=1.0)
        self._push_watching(d, advance, travel=dist + PUSH_EXTRA_TRAVEL)
        self._segment(3, self._reachable(self.obs.ee_pose[:3] + np.array([0.0, 0.0, 0.08])), 1.0, vmax=0.1)
        self._hold(st.hold_wait)

    def _push_watching(self, d: NDArray[np.float64], advance: float, travel: float) -> None:
        r"""Push along ``d (3,)`` until the object has advanced ``advance`` m, watching it.

        What a pilot does on the camera: the tip moves along ``d`` at the style's
        speed (ramped up over :data:`PUSH_RAMP` s and down over the last
        :data:`PUSH_SLOW` m of the advance) and is steered across ``d`` onto the
        line through the object's centre,

        .. math::

            v = s(t)\, v_p\, d + k_\perp \big((c - p)\cdot n\big)\, n,

        with :math:`c` the object's true centre, :math:`p` the true tip and
        :math:`n` the horizontal normal of ``d``: a stone that starts to turn on
        the jaw is met at its centre again instead of spinning off it.  The push
        ends when the object has advanced ``advance`` or the commanded advance
        of the tip adds up to ``travel`` (the arm's reach along the line),
        whichever comes first.
        """
        st = self.style
        n = np.array([-d[1], d[0], 0.0])
        start = self.task.world.position().copy()
        z_ref = float(self.robot.arm.tip_pose()[0][2])
        v_push = PUSH_SPEED * st.speed * float(self.rng.uniform(0.9, 1.05))
        t = planned = 0.0
        while t < PUSH_TIME_LIMIT and planned < travel:
            c = self.task.world.position()
            tip = np.asarray(self.robot.arm.tip_pose()[0], float)
            gained = float((c - start) @ d)
            if gained >= advance:
                break
            along = v_push * min(1.0, t / PUSH_RAMP) * min(1.0, max(0.25, (advance - gained) / PUSH_SLOW))
            planned += along * TICK
            lat = float(np.clip(PUSH_CENTRING * float((c - tip) @ n), -PUSH_CENTRING_MAX, PUSH_CENTRING_MAX))
            v = along * d + lat * n + np.array([0.0, 0.0, st.kp * (z_ref - float(tip[2]))])
            self._tick(v)
            t += TICK
        self._hold(0.3)

    def demonstration(self, success: bool, seed: int, *, label_by: str = "truth") -> Demonstration:
        """The recorded attempt as a labelled demonstration.

        ``label_by`` is the distance the phases are labelled by: ``"truth"``
        (the scripted teacher knows where the grasp point is) or ``"sensed"``
        (the robot's fused estimate, the feature ``distance``: what a pilot
        sees on the monitor when a person demonstrates).
        """
        if label_by not in ("truth", "sensed"):
            raise ValidationError(f"label_by must be 'truth' or 'sensed', got {label_by!r}")
        t = np.array([s[0] for s in self.samples])
        theta = np.vstack([s[1] for s in self.samples])
        rest = np.vstack([s[2] for s in self.samples])
        ee, laser = rest[:, :3], rest[:, 3:]
        dist = _fill_gaps(np.array([s[3] for s in self.samples]))
        obj = np.vstack([s[4] for s in self.samples])
        task = self.task
        return Demonstration(
            t - t[0],
            PickState.stack(theta, ee),
            action=task.action,
            object=task.object,
            grasp=task.grasp,
            dof_names=DOF_NAMES,
            angular=_ANGULAR,
            phase=(
                phases_from_distance(np.array([s[5] for s in self.samples]), contact=[s[6] for s in self.samples])
                if label_by == "truth"
                else phases_from_distance(dist)
            ),
            features={
                "theta": theta,
                "laser": laser,
                "distance": dist[:, None],
                "current": np.zeros((t.size, 3)),
                "object_pose": obj,
                # the detected object in the vehicle frame, its measured size, the jaw opening, the F/T load
                "target": self._sensed_filled("target"),
                "extent": self._sensed_filled("extent"),
                "jaw": np.array([f["jaw"] for f in self.sensed]),
                "load": np.array([f["load"] for f in self.sensed]),
            },
            source="expert_pick",
            meta={
                "success": bool(success),
                "seed": int(seed),
                "regime_level": "none",
                "lift": float(task.lifted()),
                "pushed": float(task.pushed()),
                "achieved_grasp": task.achieved_grasp(),
                "vehicle_z": float(task.vehicle_z),
                "side": float(task.side),
            },
        )


def check_recording(attempts: object, seed: object) -> None:
    """Validate a recording's ``attempts`` (a positive integer) and first ``seed`` (an integer)."""
    if isinstance(attempts, bool) or not isinstance(attempts, (int, np.integer)) or attempts < 1:
        raise ValidationError(f"Expected attempts as a positive integer, got {attempts!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise ValidationError(f"Expected seed as an integer, got {seed!r}")


def record_pick(
    object: str,
    grasp: str,
    attempts: int,
    seed: int,
    action: str = "pick-up",
    *,
    gui: bool = False,
    noise: SensorNoise | None = None,
    engine: str = "pybullet",
) -> list[Demonstration]:
    """Run the scripted expert ``attempts`` times and return the labelled demonstrations.

    This is what ``cogskills record pick`` calls.

    Parameters
    ----------
    object : {"box", "stone", "vessel"}
    grasp : {"top", "lateral", "front"}
        For a push: ``front`` (forward) or ``lateral`` (sideways).
    attempts : int
        Number of attempts (>= 1); attempt ``i`` uses world seed ``seed + i``.
    seed : int
        Base seed: the same seed gives the same demonstrations.
    action : {"pick-up", "push"}
    gui : bool
        Show the PyBullet GUI when a display exists.
    noise : SensorNoise, optional
        The robot's sensor figures (the I-AUV's own by default).
    engine : {"pybullet", "mujoco"}
        The world's physics engine (:data:`scenarios.ENGINES`; ``"mujoco"`` needs the
        optional ``mujoco`` package).

    Returns
    -------
    demos : list of Demonstration
        One per attempt, failed ones included, with ``meta["success"]``.
    """
    from . import load

    check_recording(attempts, seed)
    _check_action(action, grasp)
    name = "pick" if action == "pick-up" else "push"
    demos = []
    for i in range(int(attempts)):
        s = int(seed) + i
        with load(name, seed=s, engine=engine, object=object, grasp=grasp, gui=gui, noise=noise) as task:
            expert = PickExpert(task, np.random.default_rng([s, 17]))
            if action == "push":
                expert.push()
            else:
                expert.pick_up()
            ok = task.succeeded()
            demos.append(expert.demonstration(ok, s))
        logger.debug("attempt %d (%s %s %s): success=%s", i, action, object, grasp, ok)
    return demos
