r"""The pick-up / push skill: GMR tip path per phase, re-targeted on the sensed grasp point.

Grasp point: the detector reports the object (its centre and heading); the
skill learned where on the object to grasp (``grasp_in_object`` in the GMM
skill's metrics: the demonstrations' grasp point in the object's
gravity-aligned frame, canonical side) and places it on the fused detection
(:func:`~cogskills.execution.grasp_point`).  A skill without that
metric takes the detected target for the grasp point itself.  A leaf the memory
answers for another object (its fallback) has its grasp point carried over by
the two objects' measured sizes (:func:`~cogskills.execution.carry_grasp_over`:
a top grasp keeps its depth below the top, a side pick-up its place as a fraction
of the object's height, a push its height over the seabed; a side grasp or a push
keeps its distance from the face).

Pick-up: the GMR mean tip path of each phase (relative to the grasp point,
mirrored to the task's side) is replayed in ``duration_mean`` seconds from
the current tip to the phase's goal, in the frame of its start and goal
(:class:`~cogskills.tasks.pick.PlacedPath`: the demonstrated path spatially
scaled as a DMP's, so it starts on the tip; the approach and the lift end where
the learned path ends relative to the grasp point, the reach on the grasp point
itself).  The jaw's roll in the approach and the reach follows the GMR of
``theta[3]`` (the demonstrated roll joint) the same way: its course, ending at the
roll that closes the jaw across the sensed object's narrow side, its start's offset
carried by the tip path's progress.  In the lift the closed jaw plays the learned
roll's course from where it is.

Push (``docs/autonomy.md``, "pick skill: push"): the reach and the push run
along the asked direction, as demonstrated, and the push is closed on the
tracked target.

* *Line*: the asked direction :math:`n` (forward or to the side) is the line
  the teacher pushed along, and the grasp point of a push was learned in that
  line's frame (:func:`~cogskills.execution.push_heading`); it is placed on the
  line along :math:`n` through the sensed object's centre, behind the face to
  push, whatever heading the detector gives the object.  Like a pick-up's, the
  push's reach places its goal on each new detection of the still object.
* *Centre line*: during the push the path shifts across :math:`n` toward the
  sensed centre (the across offset integrated at ``PUSH_CENTRE_GAIN``, at most
  ``PUSH_CENTRE_MAX``), so the jaw keeps meeting an object that slides aside.
* *Roll*: a push servoes the roll joint on the GMR of ``theta[3]`` (the
  demonstrated roll, θ_i = f(t) of Santos eq. 2, mirrored to the side); the
  jaw's roll changes how it meets a round stone.
* *Distance*: the demonstrated push length :math:`D` is the GMR path's
  largest advance along :math:`n`, reached where the path first comes within
  ``PUSH_END_TOL`` of it.  When the path reaches that point the
  phase clock holds and the jaw keeps pushing along :math:`n` at the
  demonstrated mean speed until the sensed target has advanced as far as the
  demonstrations moved the object (``push_advance`` in the leaf's metrics;
  without it :math:`D - g`, :math:`g` the tip's free travel before the target
  was seen to move), or the push has been extended by :math:`D/2`, or the arm
  stalls (the tip lags the set-point by more than 5 cm).  Then the clock
  resumes (the demonstrated rise).
* *Seen, not predicted*: the advance is judged on the fused position at the
  newest detection (``seen_pos``), not on the estimate predicted to the present:
  the jaw hides a pushed object, and the filter's velocity would carry the
  prediction on past where the object stopped.  When the push ends the target is
  put at rest (:meth:`~cogskills.execution.TargetFilter.rest`).
* *Again*: a push that stops short of its goal (stalled or at its extension limit)
  with the object, where it was last seen, short (advanced less than any of its
  demonstrations moved it, ``push_advance_min``; without it, short of the goal: the
  object slid off the jaw, or the arm ran out of reach) is made again, at most
  ``PUSH_AGAIN`` times: after the rise the tip lifts straight up to ``PUSH_CLEAR``
  over the object's sensed top, the chain goes back to the approach, and the learned
  approach, reach and push run on the object where it was last seen (the reach
  follows new detections), on the first push's side.  That approach needs no fresh
  detection: the arm coming round passes between the object and the cameras.  The
  advance counts from where the object lay when the first push began.
"""

# Over 600 lines: the push's closed loop (_PushState) and the skill's command construction with
# its split into parts are read together; they stay in one module.
from __future__ import annotations

import math
from enum import Enum

import numpy as np
from numpy.typing import NDArray

from ...execution._config import ExecutorConfig
from ...execution._frames import PICK_DOFS, carry_grasp_over, grasp_point, jaw_roll_error, pick_side
from ...execution._skill import Command, SkillBase, SkillContext
from ...execution._target import TargetFilter
from ...geometry import rot_z
from ...skills import GMMSkill
from ...validation import ValidationError
from ._path import FRAME_MIN, PlacedPath
from .config import PickConfig
from .metrics import PickMetrics

__all__ = [
    "DEFAULT_DURATION",
    "FRAME_MIN",
    "PATH_GAIN",
    "PUSH_AGAIN",
    "PUSH_CENTRE_GAIN",
    "PUSH_CENTRE_MAX",
    "PUSH_END_TOL",
    "PUSH_MAX_EXTENSION",
    "PUSH_MOVED",
    "PUSH_STALL",
    "REACH_SPEED",
    "REACH_SETTLE",
    "ROLL_GAIN",
    "ROLL_RATE",
    "SETTLE",
    "SETTLED",
    "PickSkill",
    "Round",
]

#: sensed target displacement that counts as "the object started to move", m
PUSH_MOVED = 0.01
#: the demonstrated push ends where its path first comes this close to its largest advance, m
#: (a pilot's tip creeps on by millimetres while it stops and rises): the settle tolerance of a
#: phase's end (``PickConfig.settled``)
PUSH_END_TOL = PickConfig.settled
#: the push is extended by at most this fraction of the demonstrated push length
PUSH_MAX_EXTENSION = 0.5
#: the push extension stops when the tip lags its set-point by more than this, m
PUSH_STALL = 0.05
#: goal adaptation of the push: the path's lateral offset follows the sensed object so that its
#: centre stays on the line the tip pushes along (gain 1/s, largest offset m)
PUSH_CENTRE_GAIN = 0.8
PUSH_CENTRE_MAX = 0.05
#: a push that ends short of what its demonstrations did is made again from the approach, at
#: most this often (the default of ``PickConfig.push_again``)
PUSH_AGAIN = PickConfig.push_again
#: a push made again first lifts the tip straight up to this height (m) over the object's sensed
#: top before the learned approach is played: the approach path placed from the push's end, at the
#: object's side, dragged the object back (push 1026, a development seed: 0.16 m to 0.08 m)
PUSH_CLEAR = 0.15
#: ... the lift's speed, m/s
PUSH_CLEAR_SPEED = 0.05
#: the GMR path is tracked with its velocity plus this pull onto the path (1/s; ``PickConfig.path_gain``)
PATH_GAIN = PickConfig.path_gain
#: the reach's speed limit (m/s): the tool nears the object slower than the safety limit
#: (``PickConfig.reach_speed``)
REACH_SPEED = PickConfig.reach_speed
#: the roll DoF's goal follows the sensed target: gain (1/s: a third of the detections' 5 Hz
#: rate, the loop never outruns its measurement) and rate limit (rad/s: three quarters of the
#: wrist's limit ``ExecutorConfig.roll_rate_limit``, the rest left to the safety layer) of the pull
ROLL_GAIN = 5.0 / 3.0
ROLL_RATE = 0.75 * ExecutorConfig.roll_rate_limit
#: a phase ends when its path is played and the tip is this close to its end (m), or after
#: this long settling (s; the reach, then the other phases)
#: (the defaults of ``PickConfig.settled``, ``reach_settle`` and ``settle``)
SETTLED = PickConfig.settled
REACH_SETTLE = PickConfig.reach_settle
SETTLE = PickConfig.settle
#: a leaf stored without its demonstrated duration (a hand-built memory) replays its path in this long, s
DEFAULT_DURATION = 3.0


class Round(Enum):
    """Which round of the task the chain is in (a push made again comes round from the approach)."""

    #: the run's first round: its pushes start afresh
    FIRST = "first"
    #: the chain went back to the approach to push again
    AGAIN = "again"


def _last_seen(ctx: SkillContext) -> float:
    """Robot time of the target's newest detection, s (``-inf`` for a tracker without one)."""
    return float(getattr(ctx.target, "last_seen", -math.inf))


def _seen(ctx: SkillContext) -> NDArray[np.float64]:
    """Where the target was last seen (the fused position at its newest detection), else (a
    tracker without it) its fused position at the present; the target must be sensed.

    A push judges the object's advance on this, not on the estimate predicted to the present:
    while the jaw hides a pushed object the filter's velocity carries the prediction on past
    where the object stopped (push 1026, a development seed: the prediction 0.20 m along
    the pushed line, the object 0.16 m)."""
    pos = getattr(ctx.target, "seen_pos", None)
    if pos is None:
        pos = ctx.target.pos
    if pos is None:
        raise ValidationError("the pick skill needs a sensed target")
    return np.asarray(pos, float)


class _PushState:
    """Book-keeping of one closed-loop push (manipulation phase of a push)."""

    def __init__(
        self,
        tip: NDArray[np.float64],
        target: NDArray[np.float64],
        axis: NDArray[np.float64],
        length: float,
        s_end: float,
        speed: float,
        advance: float | None = None,
        origin: NDArray[np.float64] | None = None,
        least: float | None = None,
    ) -> None:
        self.tip0 = np.array(tip, float)
        # the advance counts from where the object lay when the first push began
        self.target0 = np.array(target if origin is None else origin, float)
        self.axis = np.array(axis, float)  # the asked direction n, horizontal unit vector
        self.length = float(length)  # demonstrated push length D, m
        self.s_end = float(s_end)  # phase fraction where the demonstrated push ends
        self.speed = float(speed)  # demonstrated mean push speed, m/s
        self.advance = None if advance is None else float(advance)  # demonstrated object advance, m
        self.least = None if least is None else float(least)  # the least advance a demonstration made, m
        self.gap: float | None = None  # free travel before the target moved, m
        self.extension = 0.0  # extra push along the axis, m
        self.lateral = np.zeros(3)  # goal adaptation: the path's shift across the axis, m
        self.finished = False  # the push part is over (the rise follows)
        self.side = 1.0  # the side it runs on (pick_side): a push made again keeps it
        self.stop_reason = ""

    def moved(self, target: NDArray[np.float64]) -> float:
        """Sensed target displacement along the push axis, m (what the push is for)."""
        return float((np.asarray(target, float) - self.target0) @ self.axis)

    def travelled(self, tip: NDArray[np.float64]) -> float:
        """Tip travel along the push axis, m."""
        return float((np.asarray(tip, float) - self.tip0) @ self.axis)

    def centre(self, tip: NDArray[np.float64], target: NDArray[np.float64], dt: float) -> NDArray[np.float64]:
        """Shift the path across the axis toward the sensed object's centre line; the shift (3,).

        The horizontal part of tip-to-object across the push axis is integrated
        at ``PUSH_CENTRE_GAIN`` (at most ``PUSH_CENTRE_MAX``): a tip that meets
        a round object off its centre line would push it aside and slide off.
        """
        d = np.asarray(target, float) - np.asarray(tip, float)
        d[2] = 0.0
        across = d - float(d @ self.axis) * self.axis
        self.lateral = self.lateral + PUSH_CENTRE_GAIN * dt * across
        n = float(np.linalg.norm(self.lateral))
        if n > PUSH_CENTRE_MAX:
            self.lateral *= PUSH_CENTRE_MAX / n
        out: NDArray[np.float64] = self.lateral
        return out

    def goal(self) -> float:
        """Target advance along the push axis that ends the push: the demonstrated object
        advance when the skill learned it, else ``D - gap`` (``D`` before contact is seen),
        ``D`` the demonstrated tip advance along that axis."""
        if self.advance is not None:
            return self.advance
        return self.length - (self.gap if self.gap is not None else 0.0)

    def observe(self, tip: NDArray[np.float64], target: NDArray[np.float64]) -> None:
        """Note the free travel when the target first moves."""
        if self.gap is None and self.moved(target) >= PUSH_MOVED:
            self.gap = max(0.0, self.travelled(tip) - self.moved(target))

    def short(self, target: NDArray[np.float64]) -> bool:
        """The push has ended with the sensed object short: it advanced less than any
        demonstration moved it (``least``; without it, less than the goal)."""
        return self.finished and self.moved(target) < (self.goal() if self.least is None else self.least)

    def should_extend(
        self, tip: NDArray[np.float64], target: NDArray[np.float64], setpoint: NDArray[np.float64]
    ) -> bool:
        """The stopping rule, asked once the demonstrated push is played: push on?"""
        if self.finished:
            return False
        if self.moved(target) >= self.goal():
            self.stop_reason = "distance"
        elif self.extension >= PUSH_MAX_EXTENSION * self.length:
            self.stop_reason = "extension limit"
        elif self.extension > 0 and float(np.linalg.norm(np.asarray(setpoint) - tip)) > PUSH_STALL:
            self.stop_reason = "stalled"
        else:
            return True
        self.finished = True
        return False


class PickSkill(SkillBase):
    """Pick-up / push: GMR tip path per phase, re-targeted on the sensed grasp point.

    Every phase needs the memory's ``"gmm"`` skill of its leaf (a
    :class:`~cogskills.skills.GMMSkill` over the phase's normalised time with the
    tip path relative to the grasp point among its outputs); its metrics give the
    demonstrated duration.

    Parameters
    ----------
    config : ExecutorConfig
        The executor's settings (the control tick, the speed limit, the target hold time).
    pick : PickConfig, optional
        The task's settings; by default ``config.tasks["pick"]`` (or the defaults).
    side : {1.0, -1.0}, optional
        The side a lateral grasp or a push runs on (``pick_side``'s
        sign), fixed by the caller (an open scene's stance, chosen for the asked direction);
        None (the default) takes it from where the object lies in the vehicle frame at each
        phase's entry, as the fixed-pose world lays it out.  Settable between runs.
    """

    def __init__(self, config: ExecutorConfig, pick: PickConfig | None = None, *, side: float | None = None) -> None:
        if side is not None and side not in (1.0, -1.0):
            raise ValidationError(f"side must be 1.0, -1.0 or None, got {side!r}")
        self.cfg = config
        self.pick = pick if pick is not None else config.task_settings("pick", PickConfig)
        self.side = None if side is None else float(side)
        self.ref: NDArray[np.float64] = np.zeros((2, 3))
        self.duration = 1.0  # of the phase's learned path, s
        self.grasp_target = np.zeros(3)  # the grasp point (or the push's start) the path ends at
        self.mirror = np.ones(3)  # per-axis sign that mirrors the canonical path to the object's side
        self.p0 = np.zeros(3)
        self.wait = 0.0
        self.settle = 0.0
        self.phase = ""  # the phase being run (the reach pins its path's end on the grasp point)
        self.clock = 0.0
        self.push: _PushState | None = None
        self.roll_ref: NDArray[np.float64] | None = None
        self.roll0 = 0.0  # the roll joint at the phase's entry (the learned roll path starts there), rad
        self.offset: NDArray[np.float64] | None = None  # learned grasp point, object frame
        self._seen_at = -math.inf  # capture time of the detection the goal was last placed on
        self._first: _PushState | None = None  # the run's first push (its origin and goal carry over)
        self._pushes = 0  # pushes made in this run
        self.round = Round.FIRST
        self._again = False  # the approach running is a push's made again
        self.clear_z: float | None = None  # the height the tip lifts to before that approach, m

    # ------------------------------------------------------------ the skill protocol
    @property
    def phase_rate(self) -> None:
        """None: the GMR path has no canonical system to slow down (nothing logged)."""
        return None

    def memory_kind(self, phase: str) -> str:
        """The leaf's GMM skill in every phase."""
        return "gmm"

    def task_state(self, ctx: SkillContext) -> None:
        """No task-frame state: the pick skill works on the tip path in the world."""
        return None

    def needs_target(self, phase: str) -> bool:
        """New detections are needed in the approach only: the reach places its goal on those
        that come, and the manipulation runs on the fused estimate (the jaw may hide the object).

        The approach of a push made again needs none either: it starts on the object at rest
        where it was last seen, and the arm coming round from the push passes between it and
        the cameras."""
        return phase == "approach" and not self._again

    # ------------------------------------------------------------ the grasp point
    @staticmethod
    def _offset(answer: object) -> NDArray[np.float64] | None:
        """The learned grasp point in the object's frame (canonical side), if the skill has one."""
        off = PickMetrics.of(answer).grasp_in_object
        return None if off is None else np.asarray(off, float)

    def _grasp_point(self, ctx: SkillContext, at_rest: bool = False) -> NDArray[np.float64]:
        """Where to grasp: the learned offset on the fused detection, or the detection itself.

        ``at_rest``: the object lies still (a pick-up before the jaw closes), so its fused
        position at the newest detection is taken, not predicted on to the present."""
        pos, angles = ctx.target.pos, ctx.target.angles
        seen = getattr(ctx.target, "seen_pos", None) if at_rest else None
        if seen is not None:
            pos = seen
        if pos is None:
            raise ValidationError("the pick skill needs a sensed target")
        if self.offset is None or angles is None:
            return np.array(pos, float)
        if ctx.task.action == "push":  # learned in the frame of the line the teacher pushed along
            n = self._nominal(ctx)
            yaw = math.atan2(float(n[1]), float(n[0]))
        else:
            yaw = float(angles[2])
        return grasp_point(np.asarray(pos, float), yaw, self.offset, float(self.mirror[1]))

    def distance(self, ctx: SkillContext) -> float | None:
        """``d`` the network reads: the tip to the grasp point on the fused detection (None: the robot's own)."""
        if self.offset is None or ctx.target.pos is None:
            return None
        return float(np.linalg.norm(self._grasp_point(ctx) - np.asarray(ctx.obs.ee_pose[:3], float)))

    # ------------------------------------------------------------ push geometry
    def _nominal(self, ctx: SkillContext) -> NDArray[np.float64]:
        """Asked push direction (world, horizontal): forward, or to the task's side."""
        local = np.array([1.0, 0.0, 0.0]) if ctx.task.grasp == "front" else np.array([0.0, self.mirror[1], 0.0])
        out: NDArray[np.float64] = rot_z(float(ctx.obs.vehicle_pose[5])) @ local
        return out

    @staticmethod
    def _push_advance(answer: object, name: str = "push_advance") -> float | None:
        """The push's demonstrated effect: the object's mean (``push_advance``) or least
        (``push_advance_min``) advance along the pushed line, m."""
        metrics = PickMetrics.of(answer)
        adv: float | None = metrics.push_advance_min if name == "push_advance_min" else metrics.push_advance
        return adv

    @staticmethod
    def _skill(ctx: SkillContext) -> GMMSkill:
        ans = ctx.answer
        if ans is None:
            raise ValidationError("the pick skill needs the leaf's GMM skill from the memory in every phase")
        if not isinstance(ans.model, GMMSkill):
            raise ValidationError(
                f"the memory's {ans.kind!r} skill {ans.skill_id} at {'/'.join(ans.key)} is a "
                f"{type(ans.model).__name__}, not a GMMSkill; re-train the pick skills"
            )
        return ans.model

    def enter(self, phase: str, ctx: SkillContext) -> None:
        """Sample the phase's GMR tip path and re-target it on the sensed grasp point."""
        obs = ctx.obs
        skill = self._skill(ctx)
        outs = list(skill.outputs_)
        missing = [n for n in PICK_DOFS if n not in outs]
        if missing:
            raise ValidationError(
                f"the pick skill's GMM lacks outputs {missing}; re-train it on canonical "
                f"pick demonstrations (cogskills.execution.canonical_pick_demo)"
            )
        idx = [outs.index(n) for n in PICK_DOFS]
        s = np.linspace(0.0, 1.0, 201)[:, None]
        pred = np.asarray(skill.predict(s))
        self.ref = pred[:, idx]
        # the demonstrated roll joint angle (canonical side), held by a push
        self.roll_ref = pred[:, outs.index("theta[3]")] if "theta[3]" in outs else None
        answer = ctx.answer
        metrics = PickMetrics.of(answer)
        self.duration = float(metrics.duration_mean if metrics.duration_mean is not None else DEFAULT_DURATION)
        is_push = ctx.task.action == "push"
        target = ctx.target.pos
        if target is None:
            raise ValidationError("the pick skill needs a sensed target at phase entry")
        self.offset = self._offset(answer)
        ext = getattr(ctx.target, "extent", None)
        leaf_ext = metrics.object_extent
        if (
            self.offset is not None
            and answer is not None
            and answer.key.object != ctx.task.object
            and ext is not None
            and leaf_ext is not None
        ):
            learned = self.offset
            self.offset = carry_grasp_over(
                learned, ctx.task.grasp, np.asarray(leaf_ext, float), np.asarray(ext, float), ctx.task.action
            )
            ctx.log.event(
                obs.time,
                "grasp point carried over",
                phase=phase,
                learned_on=answer.key.object,
                learned=[float(v) for v in learned],
                carried=[float(v) for v in self.offset],
                extent=[float(v) for v in ext],
                leaf_extent=[float(v) for v in leaf_ext],
            )
        if phase == "approach":
            self._again = self.round is Round.AGAIN
            if not self._again:  # a new run: its pushes start afresh
                self._first, self._pushes = None, 0
            self.round = Round.FIRST
        if is_push and self._first is not None:
            side = self._first.side  # a push made again runs on the first one's side
        elif self.side is not None:  # the caller's: where pick_side mirrors, its side
            side = pick_side(ctx.task.grasp, ctx.task.action, self.side)
        else:
            yaw = float(obs.vehicle_pose[5])
            y_rel = float((rot_z(yaw).T @ (np.asarray(target, float) - obs.vehicle_pose[:3]))[1])
            side = pick_side(ctx.task.grasp, ctx.task.action, y_rel)
        self.mirror = np.array([1.0, side, 1.0])
        if phase != "manipulation" or not is_push:
            self.grasp_target = self._grasp_point(ctx)
            ctx.log.event(
                obs.time,
                "grasp point",
                phase=phase,
                point=[float(v) for v in self.grasp_target],
                learned=self.offset is not None,
            )
        self.p0 = np.array(obs.ee_pose[:3], float)
        self.roll0 = float(obs.joint_positions[3]) if obs.joint_positions.size >= 4 else 0.0
        self.phase = phase  # the reach ends its path on the grasp point and follows new detections
        if not (is_push and phase == "manipulation"):
            # a start far off the demonstrated one: the path is played slower, never faster than
            # it was learned or the phase's speed limit (a push starts on its path: unchanged)
            vmax = self.pick.reach_speed if phase == "reach" else self.cfg.ee_speed_limit
            stretch = self._placed().stretch(vmax)
            if stretch > 1.0:
                ctx.log.event(obs.time, "path stretched", phase=phase, factor=stretch)
            self.duration *= stretch
        self._seen_at = _last_seen(ctx)
        self.wait = 1.0 if (phase == "manipulation" and not is_push) else 0.0
        self.settle = 0.0
        self.clock = 0.0
        self.push = None
        self.clear_z = self._clear_height(ctx, target) if (phase == "approach" and self._again) else None
        if is_push and phase == "manipulation":
            self._start_push(ctx, _seen(ctx), metrics)

    @staticmethod
    def _clear_height(ctx: SkillContext, target: NDArray[np.float64]) -> float:
        """The height the tip lifts to before a push made again comes round, m: ``PUSH_CLEAR``
        over the object's top (its sensed centre and mean measured height), never below the tip."""
        tip_z = float(ctx.obs.ee_pose[2])
        ext = getattr(ctx.target, "extent", None)
        height = float(np.asarray(ext, float).reshape(-1)[0]) if ext is not None and np.size(ext) else math.nan
        if not math.isfinite(height):
            height = 0.0
        return max(tip_z, float(target[2]) + 0.5 * height + PUSH_CLEAR)

    def _start_push(self, ctx: SkillContext, target: NDArray[np.float64], metrics: PickMetrics) -> None:
        """The push's closed loop from here: the demonstrated push's length, end and speed, its goal."""
        nominal = self._nominal(ctx)
        self.grasp_target = self.p0 - self.mirror * self.ref[0]  # the path starts at the contact, here
        adv = (self.mirror * (self.ref - self.ref[0])) @ nominal
        i_end = int(np.argmax(adv >= float(adv.max()) - PUSH_END_TOL))
        length = float(adv[i_end])
        s_end = i_end / (self.ref.shape[0] - 1)
        speed = length / max(s_end * self.duration, self.cfg.dt)
        advance = metrics.push_advance
        first = self._first
        origin = None if first is None else first.target0
        least = metrics.push_advance_min
        self.push = _PushState(self.p0, target, nominal, length, s_end, speed, advance, origin, least)
        self.push.side = float(self.mirror[1])
        if first is None:
            self._first = self.push
        else:
            self.push.gap = first.gap  # the goal of a push made again is the first one's
        self._pushes += 1
        ctx.log.event(ctx.obs.time, "push", length=length, speed=speed, advance=advance, attempt=self._pushes)

    def _ref(self, tp: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The played path's point (3,) and velocity (3,) ``tp`` seconds in (see :meth:`_ref_parts`)."""
        p, v_model, v_coupling, v_blend = self._ref_parts(tp)
        return p, v_model + v_coupling + v_blend

    def _goal(self) -> NDArray[np.float64]:
        """Where the played path ends (3,): the reach on the grasp point itself (``d = 0``),
        every other phase where the learned path ends relative to it."""
        if self.phase == "reach":
            return np.array(self.grasp_target, float)
        out: NDArray[np.float64] = self.grasp_target + self.mirror * self.ref[-1]
        return out

    def _placed(self) -> PlacedPath:
        """The phase's learned path placed from the tip at entry to :meth:`_goal` (the goal
        follows the grasp point, so it is placed anew each tick)."""
        return PlacedPath.place(self.ref, self.mirror, self.p0, self._goal(), self.duration)

    def _ref_parts(self, tp: float) -> tuple[NDArray[np.float64], ...]:
        """The played path ``tp`` seconds in: its point (3,), the GMR path's own velocity (3,),
        its start-goal adaptation's (3,, ``coupling``) and the velocity of the hand-written
        blend that stands in for it on a path without extent (3,).

        The GMR mean path (mirrored, placed on the grasp point) is played from where the tip
        started to the phase's goal in its start-goal frame (:class:`PlacedPath`, a DMP's
        spatial scaling); the reach's goal is the grasp point itself."""
        path = self._placed()
        p, v_model, v_adapt = path.point(tp)
        zero = np.zeros(3)
        return (p, v_model, v_adapt, zero) if path.framed else (p, v_model, zero, v_adapt)

    def _push_again(self, ctx: SkillContext, ps: _PushState) -> bool:
        """Make the ended push again?  Once it stopped short of its goal (stalled, or at its
        extension limit), the object is short where it was last seen, and pushes are left; logged.

        The last sighting is enough: the jaw that pushed the object hides it, and the push
        made again comes round onto where it was seen.  A push that stopped on reaching its
        goal is over (the estimate then settling a few millimetres short is not a shortfall)."""
        if ctx.target.pos is None or self._pushes > self.pick.push_again or ps.stop_reason == "distance":
            return False
        here = _seen(ctx)
        if not ps.short(here):
            return False
        ctx.log.event(
            ctx.obs.time, "push again", reason=ps.stop_reason, moved=ps.moved(here), goal=ps.goal(), least=ps.least
        )
        return True

    def _push_roll_rate(self, ctx: SkillContext, t_path: float) -> float:
        """A push servoes the jaw onto the demonstrated roll joint angle (GMR of theta[3] over s,
        mirrored to the side), rad/s: feedback onto the model's roll (tracking).

        The GMR roll's own rate is not added: on development seeds 700-709 (push box front)
        that feed-forward turned the jaw sooner and one push of ten fell short (0.18 m against
        0.33 m)."""
        obs = ctx.obs
        if self.roll_ref is None or obs.joint_positions.size < 4:
            return 0.0
        n = self.roll_ref.shape[0] - 1
        s = min(max(t_path / self.duration, 0.0), 1.0)
        want = self.mirror[1] * float(np.interp(s * n, np.arange(n + 1), self.roll_ref))
        return float(np.clip(ROLL_GAIN * (want - float(obs.joint_positions[3])), -ROLL_RATE, ROLL_RATE))

    def _pick_roll_rate(self, ctx: SkillContext, tp: float) -> dict[str, float]:
        r"""The pick-up's approach and reach turn the jaw along the learned roll (GMR of theta[3]).

        The path is placed like the tip's: it ends at the roll that closes the jaw across the
        sensed object's narrow side, :math:`\phi_g` (the roll joint now plus
        :func:`~cogskills.execution.jaw_roll_error` of the detected heading: the goal on the
        perceived object), runs the demonstrated roll's course :math:`\rho(s)` (mirrored to the
        side, relative to its end) and starts at the joint's angle at the phase's entry
        :math:`\phi_0`, the start's offset carried by the tip path's progress
        :math:`\lambda(s)` (:meth:`PlacedPath.progress`, the phase the roll shares with the tip):

        .. math::

            \phi(s) = \phi_g + \rho(s) + (\phi_0 - \phi_g - \rho(0))\, \lambda(s).

        Returns the rates (rad/s) by part: ``model`` the learned course's own, ``coupling`` the
        start-goal adaptation (``hand_written`` on a tip path without extent, see
        :class:`PlacedPath`), ``tracking`` the servo onto :math:`\phi`; a skill without the
        learned roll servoes across the object (all hand-written)."""
        obs = ctx.obs
        if self.roll_ref is None or obs.joint_positions.size < 4:
            return {"hand_written": self._roll_rate(ctx)}
        angles = ctx.target.angles
        yaw = 0.0 if angles is None else float(angles[2])
        joint = float(obs.joint_positions[3])
        goal = joint + jaw_roll_error(obs.ee_pose[3:], yaw)
        ref = self.mirror[1] * (self.roll_ref - self.roll_ref[-1])  # the learned course, ending at 0
        n = ref.shape[0] - 1
        s = min(max(tp / self.duration, 0.0), 1.0)
        i = min(int(s * n), n - 1)
        rate = float(ref[i + 1] - ref[i]) * n / self.duration if s < 1.0 else 0.0
        off = self.roll0 - goal - float(ref[0])
        path = self._placed()
        lam, dlam = path.progress(tp)
        want = goal + float(np.interp(s * n, np.arange(n + 1), ref)) + off * lam
        servo = float(np.clip(ROLL_GAIN * (want - joint), -ROLL_RATE, ROLL_RATE))
        adapt = "coupling" if path.framed else "hand_written"
        return {"model": rate, adapt: off * dlam, "tracking": servo}

    def _lift_roll_rate(self, ctx: SkillContext, tp: float) -> dict[str, float]:
        r"""The lift turns the closed jaw along the learned roll (GMR of theta[3]) from where it is.

        The demonstrated roll's course (mirrored to the side) is played from the joint's angle
        :math:`\phi_0` when the jaw has closed, :math:`\phi(s) = \phi_0 + \rho(s) - \rho(0)`:
        the jaw holds the object, so the course is the demonstrations' and its start the
        joint's.  Returns the rates (rad/s) by part: ``model`` the course's own, ``tracking``
        the servo onto :math:`\phi`; a skill without the learned roll servoes across the
        object it holds (hand-written)."""
        obs = ctx.obs
        if self.roll_ref is None or obs.joint_positions.size < 4:
            return {"hand_written": self._roll_rate(ctx)}
        ref = self.mirror[1] * (self.roll_ref - self.roll_ref[0])
        n = ref.shape[0] - 1
        s = min(max(tp / self.duration, 0.0), 1.0)
        i = min(int(s * n), n - 1)
        rate = float(ref[i + 1] - ref[i]) * n / self.duration if s < 1.0 else 0.0
        want = self.roll0 + float(np.interp(s * n, np.arange(n + 1), ref))
        servo = float(np.clip(ROLL_GAIN * (want - float(obs.joint_positions[3])), -ROLL_RATE, ROLL_RATE))
        return {"model": rate, "tracking": servo}

    def _roll_rate(self, ctx: SkillContext) -> float:
        """Turn the jaw so it closes across the target's narrow side (sensed target yaw)."""
        angles = ctx.target.angles
        yaw = 0.0 if angles is None else float(angles[2])
        err = jaw_roll_error(ctx.obs.ee_pose[3:], yaw)
        return float(np.clip(ROLL_GAIN * err, -ROLL_RATE, ROLL_RATE))

    def _push_setpoint(self, ctx: SkillContext, ps: _PushState) -> tuple[NDArray[np.float64], ...]:
        """The closed-loop push this tick: the played path's point (3,), its GMR velocity (3,),
        its start-goal adaptation (3,) and blend velocity (3,), the push's own offset of the set-point from that path (3,: the
        extension along the axis and the centre-line shift) and its own feed-forward (3,: the
        extension speed)."""
        obs = ctx.obs
        tip = np.asarray(obs.ee_pose[:3], float)
        tgt = np.asarray(ctx.target.pos, float)
        seen = _seen(ctx)  # the advance is judged where the object was seen
        ps.observe(tip, seen)
        shift = ps.centre(tip, tgt, self.cfg.dt) if not ps.finished else ps.lateral
        hold = self.clock >= ps.s_end * self.duration and not ps.finished
        zero = np.zeros(3)
        if hold:
            p = self._ref_parts(ps.s_end * self.duration)[0]
            offset = ps.axis * ps.extension + shift
            if ps.should_extend(tip, seen, p + offset):
                ps.extension += ps.speed * self.cfg.dt
                return p, zero, zero, zero, offset + ps.axis * ps.speed * self.cfg.dt, ps.axis * ps.speed
            if isinstance(ctx.target, TargetFilter):  # the jaw lets the object go: it lies where last seen
                ctx.target.rest()
            ctx.log.event(
                obs.time,
                "push end",
                reason=ps.stop_reason,
                moved=ps.moved(seen),
                goal=ps.goal(),
                extension=ps.extension,
            )
        p, v_model, v_coupling, v_blend = self._ref_parts(self.clock)
        self.clock += self.cfg.dt
        return p, v_model, v_coupling, v_blend, ps.axis * ps.extension + shift, zero

    def _clear(self, ctx: SkillContext, grip: bool, clear_z: float) -> Command:
        """The lift that starts a push made again (hand-written): the tip straight up to
        ``clear_z`` (m); there the phase clock restarts and the learned approach is placed from
        where the tip is."""
        tip = np.asarray(ctx.obs.ee_pose[:3], float)
        if tip[2] >= clear_z - self.pick.settled:
            self.clear_z = None
            self.p0 = tip.copy()
            return Command.from_parts({"hand_written": np.zeros(8)}, vehicle=False, gripper=grip, restart_clock=True)
        up = np.zeros(8)
        up[6] = PUSH_CLEAR_SPEED
        return Command.from_parts({"hand_written": up}, vehicle=False, gripper=grip)

    def command(self, phase: str, ctx: SkillContext, tp: float) -> Command:
        """Track the re-targeted tip path; close the jaw, hold the roll, end the phase at the path's end.

        The end-effector command is split into its parts (:attr:`Command.parts`): ``model``
        the GMR path's own velocity and the learned roll's rate, ``coupling`` the start-goal
        adaptation of the learned path and roll (:class:`~cogskills.tasks.pick.PlacedPath`),
        ``tracking`` the pull ``path_gain * (p - tip)`` onto the played path and the servoes
        onto the learned roll, ``hand_written`` a push's extension and centre-line shift
        (their feed-forward and ``path_gain`` times their offset of the set-point), the
        minimum-jerk blend on a path without extent and the roll servo across the object of a
        skill without the learned roll.  Nothing moves while the jaw closes.  The skill's
        speed limit scales every part's linear velocity alike."""
        obs = ctx.obs
        act = ctx.task.action
        grip = True if (act == "push" or phase == "manipulation") else False
        if self.wait > 0:
            self.wait -= self.cfg.dt
            self.p0 = np.array(obs.ee_pose[:3], float)
            if self.wait <= 0 and isinstance(ctx.target, TargetFilter):
                ctx.target.carry(obs)  # the jaw holds the object: it moves with the tool from here
            # the lift starts when the jaw has closed: the phase clock restarts; the model's path
            # (and the learned roll's course) starts here, the tip on its first point, at rest
            self.roll0 = float(obs.joint_positions[3]) if obs.joint_positions.size >= 4 else 0.0
            return Command.from_parts({"hand_written": np.zeros(8)}, vehicle=False, gripper=grip, restart_clock=True)
        if self.clear_z is not None:
            return self._clear(ctx, grip, self.clear_z)
        kp = self.pick.path_gain
        seen = _last_seen(ctx)
        if self.phase == "reach" and seen > self._seen_at:
            # a new detection of the still object (nearer, so better): the reach's goal follows it
            self.grasp_target = self._grasp_point(ctx, at_rest=True)
            self._seen_at = seen
        tip = np.asarray(obs.ee_pose[:3], float)
        zero = np.zeros(3)
        if self.push is not None:
            p, v_model, v_coupling, v_blend, offset, v_own = self._push_setpoint(ctx, self.push)
            t_path = self.clock
        else:
            p, v_model, v_coupling, v_blend = self._ref_parts(tp)
            offset, v_own, t_path = zero, zero, tp
        lin = {
            "model": v_model,
            "coupling": v_coupling,
            "tracking": kp * (p - tip),
            "hand_written": v_blend + v_own + kp * offset,
        }
        vmax = self.pick.reach_speed if phase == "reach" else self.cfg.ee_speed_limit
        n = float(np.linalg.norm(sum(lin.values())))
        scale = vmax / n if n > vmax else 1.0  # the skill's speed limit slows every part alike
        roll = {"model": 0.0, "coupling": 0.0, "tracking": 0.0, "hand_written": 0.0}
        if act == "push":
            roll["tracking"] = self._push_roll_rate(ctx, t_path)
        elif phase in ("approach", "reach"):
            roll.update(self._pick_roll_rate(ctx, tp))
        else:  # the lift: the closed jaw turns as the demonstrations' did, from where it is
            roll.update(self._lift_roll_rate(ctx, tp))
        parts = {k: np.array([0.0, 0.0, 0.0, 0.0, *(scale * lin[k]), roll[k]]) for k in lin}
        cmd = Command.from_parts(parts, vehicle=False, gripper=grip)
        err = float(np.linalg.norm(p + offset - tip))
        if t_path >= self.duration:
            self.settle += self.cfg.dt
            if err < self.pick.settled or self.settle > (
                self.pick.reach_settle if phase == "reach" else self.pick.settle
            ):
                if phase == "manipulation" and self.push is not None and self._push_again(ctx, self.push):
                    cmd.next_phase = "approach"  # come round again onto the object where it now lies
                    self.round = Round.AGAIN
                elif phase == "manipulation":
                    cmd.done = True
                else:
                    cmd.next_phase = "reach" if phase == "approach" else "manipulation"
        return cmd
