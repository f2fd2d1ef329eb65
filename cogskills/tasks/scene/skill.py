r"""The open-scene skill: survey, decide, fly to the learned stance, keep station, hand the arm over.

One run of :class:`SceneSkill` (handed to the executor as ``Executor(..., skill=...)``
with a :class:`~cogskills.tasks.scene.SceneRobot` as its robot) is

1. **survey** (the executor's start gate, :meth:`SceneSkill.decide_context`): the
   vehicle holds station and looks for ``SceneConfig.survey_time`` at least, its
   :class:`~cogskills.tasks.scene.SceneRuntime` tracking every detection and
   classifying every confirmed track, until
   :func:`~cogskills.execution.select_track` takes one for the mission's object; that
   track is locked and is the target from then on.  With none taken after
   ``search_after`` the vehicle searches (:class:`~cogskills.tasks.scene.SceneSearch`:
   it looks past the ends of the track ahead that may hide the goal, or yaws on
   station; a goal track found on the way is taken once in clear view), and gives
   up ("goal not found") once the search is spent;
2. **decision**: the grasp of highest posterior (the decider's ``posterior(action,
   object, tracks)``); the executor probes the memory for the decided (action, object,
   grasp), falling back to the nearest cell as it does for every task;
3. **flight** (the start of the approach): the stance model's path from the vehicle's
   navigation estimate to the stance it learned for the grasp, placed on the locked
   track's estimate; a proportional pose controller on the navigation estimate follows
   a reference that moves along the path at ``flight_speed`` and waits for a lagging
   vehicle; the tip meanwhile goes to the learned descent pose (its place in the vehicle
   frame at the end of the demonstrated flights).  The vehicle has arrived when it is
   within ``arrived`` / ``aligned`` of the stance for ``settle`` seconds.  In transit the tip
   rides no lower than the arm's slew axis, and over another track no lower than its top (a
   margin above it); a flight that stalls (:class:`~cogskills.tasks.scene._stall.StallWatch`) gives
   its stance up for another candidate of the grasp clear of the tracks, or keeps to it when
   none is;
4. **the arm**: the pick task's skill (:class:`~cogskills.tasks.pick.PickSkill`) runs
   the approach (its clock restarted), the reach and the manipulation on the executor's
   target, the locked track's detections, while the pose controller keeps station at
   the stance.

The run log gets events ``"scene survey"`` (every confirmed track, its kind and
posterior), ``"scene decision"`` (the acted track, the grasp and its posterior),
``"stance"`` (the stance and its way-points), ``"stance replanned"``, ``"stance blocked"`` and
``"stance reached"``.  In a given context (the object and grasp named by the operator) the
survey and the search run in the gate as well, and the named grasp is taken.
"""

# This module is a little over 600 lines: it is the one skill whose methods share the flight's
# state (the stance, its path, the transit floor, the stalls); the numeric laws it calls live in
# ``_control``, ``_stall``, ``_search`` and ``_stance``.
from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ...data import Context
from ...execution._common import SafetyAbort
from ...execution._config import ExecutorConfig
from ...execution._skill import Command, SkillBase, SkillContext
from ...geometry import rot_z, wrap_angle
from ...validation import ValidationError
from ..pick.skill import PickSkill
from ._control import pose_command, transit_share
from ._decision import VehicleGeometry, _stance_features, better_stance, scene_features, stance_clearance
from ._footprints import check_track, point_segment, segment
from ._models import SceneModels
from ._search import SceneSearch, SeenTrack
from ._stall import LEAST_CLEARANCE, StallWatch, same_stance, unblocked_choice
from ._stance import SYMMETRY, StancePath
from ._survey import SceneRuntime
from ._turned import TurnedTarget, turn_observation, unturn_setpoints
from .config import SceneConfig

__all__ = ["SceneSkill", "pose_command"]

#: the flight re-chooses its stance when a track seen since the last choice leaves the planned
#: one this much (m) less clear than the freest candidate's (the least clearance a stance flown
#: to in place of a blocked one must have, :data:`~cogskills.tasks.scene._stall.LEAST_CLEARANCE`) ...
_REPLAN_GAIN = LEAST_CLEARANCE
#: ... at most this many times in one flight
_MAX_REPLANS = 2
#: a flight gives up at most this many blocked stances
_MAX_BLOCKED = 2
#: the grasp decided at the start gate is revised at most this many times in a flight
_MAX_REVISIONS = 1
#: in the flight the tip in its descent pose keeps this high (m) above the top of a track whose
#: footprint passes within ``_TIP_CLEARANCE`` (m: the jaw's half width, a wall's half thickness
#: and the tracks' error) of it or of the tip where it is: a tip swung across a wall's line by a
#: heading not yet the stance's hung the jaw on the wall's top while the vehicle came down
_TIP_MARGIN = 0.1
_TIP_CLEARANCE = 0.2
#: the vehicle's hull and arm mount, as the stance features measure them
_VEHICLE = VehicleGeometry()


def _beyond_reach(
    pose: NDArray[np.float64], point: NDArray[np.float64], radius: float
) -> tuple[NDArray[np.float64], float]:
    r"""The horizontal unit direction ``u (3,)`` from the arm's slew axis to ``point (3,)``
    (navigation frame; the vehicle's axis when the point lies over the slew axis) and how far
    the point lies along it beyond the sphere of ``radius`` m about the elevation joint
    (negative: inside it); ``pose (6,)`` the vehicle's.

    The elevation joint sits ``shoulder`` out from the slew axis along :math:`\mathbf u`; with
    :math:`d_h, d_z` the point's horizontal and vertical offsets from it the excess is
    :math:`d_h - \sqrt{\max(r^2 - d_z^2, 0)}`.
    """
    r = rot_z(float(pose[5]))
    axis = np.asarray(pose[:3], float) + r @ np.asarray(_VEHICLE.slew_axis, float)
    h = np.r_[(point - axis)[:2], 0.0]
    n = float(np.linalg.norm(h))
    u = h / n if n > 1e-9 else r[:, 0]
    d = point - (axis + _VEHICLE.shoulder * u)
    return u, float(np.hypot(d[0], d[1])) - math.sqrt(max(radius**2 - float(d[2]) ** 2, 0.0))


def _reachable_shift(pose: NDArray[np.float64], point: NDArray[np.float64]) -> NDArray[np.float64]:
    """The horizontal shift (2,) that moves ``point (3,)`` (navigation frame) out from the arm's
    elevation joint until the tip can be held there (``VehicleGeometry.min_reach``), zero when it
    can; ``pose (6,)`` the vehicle's.

    A tip held nearer the elevation joint than the elbow's limit allows (the transit tuck over a
    top grasp's descent pose) drives the elbow and the elevation into their limits, where the
    arm's Cartesian control can no longer bring it down.
    """
    u, excess = _beyond_reach(pose, point, _VEHICLE.min_reach)
    out: NDArray[np.float64] = u[:2] * max(-excess, 0.0)
    return out


def _tuck_shift(pose: NDArray[np.float64], want: NDArray[np.float64], lift: float) -> NDArray[np.float64]:
    """The transit tuck's horizontal shift (2,) for the descent pose ``want (3,)`` (navigation
    frame) lifted by ``lift`` m: what the lifted tip needs (:func:`_reachable_shift`) beyond what
    the descent pose itself needs, so zero once the lift is (at the stance the reach starts from
    the descent pose, where the teacher's began; a top grasp's lies nearer the elevation joint
    than ``VehicleGeometry.min_reach`` and is held there all the same).
    """
    lifted = _reachable_shift(pose, want + np.array([0.0, 0.0, lift]))
    out: NDArray[np.float64] = lifted - _reachable_shift(pose, want)
    return out


def _reach_shift(pose: NDArray[np.float64], point: NDArray[np.float64], cap: float) -> NDArray[np.float64]:
    r"""The horizontal shift (2,) of the vehicle at ``pose (6,)`` that brings ``point (3,)``
    (navigation frame) within ``VehicleGeometry.max_reach`` of the arm's elevation joint, zero
    when it lies within; at most ``cap`` m long.

    With :math:`\mathbf u` the horizontal direction from the slew axis to the point, and
    :math:`d_h, d_z` the point's horizontal and vertical distance from the elevation joint,

    .. math::

        \Delta = \mathbf u \left(d_h - \sqrt{r_{\max}^2 - d_z^2}\right)
        \quad \text{when } d_h^2 + d_z^2 > r_{\max}^2 .

    A side grasp's stance holds the tip within a centimetre of the arm's full stretch; a
    stance a few centimetres farther out (the flights' ends the stance is learned from stop
    short of the teacher's, the goal's estimate drifts) leaves the arm straight and the jaw
    closing on the object's near edge.
    """
    u, excess = _beyond_reach(pose, point, _VEHICLE.max_reach)
    out: NDArray[np.float64] = u[:2] * min(max(excess, 0.0), float(cap))
    return out


class SceneSkill(SkillBase):
    """The open-scene runtime (see the module docstring).

    Parameters
    ----------
    config : ExecutorConfig
    runtime : SceneRuntime
        The run's tracks (shared with the :class:`~cogskills.tasks.scene.SceneRobot`).
    models : SceneModels
        The learned approach (``stance_model``), grasp decision (``decider``) and descent
        poses (``tips``).
    direction : sequence of 2 float, optional
        A push mission's direction (world frame).
    scene : SceneConfig, optional
        The runtime's settings (``runtime.config`` by default).
    outcomes : mapping, optional
        A snapshot of the memory's outcome record, ``{(action, object): {grasp: (successes,
        failures)}}`` (:meth:`cogskills.memory.SkillMemory.outcomes`), read before the run;
        the grasp decision weights each grasp by its cell's expected success (Santos et al.:
        the memory probed with what the robot senses).  None or an empty record leaves the
        decision to the features alone.
    """

    def __init__(
        self,
        config: ExecutorConfig,
        runtime: SceneRuntime,
        models: SceneModels,
        *,
        direction: Sequence[float] | None = None,
        scene: SceneConfig | None = None,
        outcomes: Mapping[tuple[str, str], Mapping[str, tuple[int, int]]] | None = None,
    ) -> None:
        self.cfg = config
        self.outcomes = {} if outcomes is None else {k: dict(v) for k, v in outcomes.items()}
        self.runtime = runtime
        self.scene = runtime.config if scene is None else scene
        self.models = models
        self.direction = None if direction is None else [float(v) for v in direction]
        self.pick = PickSkill(config)
        self.stage = "survey"  # survey, flight, arm
        self.path: StancePath | None = None
        self.features: dict[str, dict[str, float]] = {}
        self.side = 1.0
        self.s = 0.0
        self.settled = 0.0
        self.flight_t0 = 0.0
        self.answer: Any = None
        self.decision: dict[str, Any] | None = None
        self.psi = 0.0  # the stance's heading: the pick skill works in the frame turned by it
        self.stance = np.zeros(4)
        self.correction = np.zeros(4)
        self.replans = 0
        self.revisions = 0
        self._regrasp: str | None = None  # a revised grasp the next command tells the executor
        self.hold_i = np.zeros(4)  # the station's integral action, world frame (x, y, z, yaw), m/s and rad/s
        self.reach_shift = np.zeros(2)  # the station's move toward a grasp point beyond the arm's reach, m
        self.floor: float | None = None  # the transit's lowest centre height (the tallest track's clearance)
        self._seen: set[int] = set()  # the confirmed tracks the stance was last chosen among
        self._measured: set[int] = set()  # the confirmed tracks the last features were measured among
        self.blocked: list[tuple[float, float]] = []  # the stances given up, (frame heading, side)
        self.stall = StallWatch(
            self.scene.stall_time, self.scene.stall_progress, share=self.scene.stall_share, floor=self.scene.stall_floor
        )
        self._turned: SkillContext | None = None
        self._last_reference: tuple[tuple[Any, ...], NDArray[np.float64], NDArray[np.float64]] | None = None
        self.search = SceneSearch(self.scene)

    # ------------------------------------------------------------ the skill protocol
    def memory_kind(self, phase: str) -> str:
        return self.pick.memory_kind(phase)

    def needs_target(self, phase: str) -> bool:
        """New detections are needed once the arm works (the pick skill's rule); not while the
        vehicle surveys or flies (the goal may leave the cameras' view)."""
        if phase == "approach" and self.stage != "arm":
            return False
        return self.pick.needs_target(phase)

    def run_meta(self) -> dict[str, Any]:
        return {"skill": "scene"}

    def decide_context(self, ctx: SkillContext) -> tuple[str, str, Mapping[str, float]] | None:
        """The survey and the grasp decision (the start gate); None while the goal is not found.

        In a given context (``ctx.task`` names the object and the grasp) the survey and the
        search still find the goal track, and the named grasp is taken."""
        track = self._survey(ctx)
        if track is None:
            self._search_tick(ctx)
            return None
        if ctx.task.object and ctx.task.grasp:  # given: the operator named the grasp
            self._decided(ctx, ctx.task.grasp, {ctx.task.grasp: 1.0}, given=True)
            return ctx.task.object, ctx.task.grasp, {ctx.task.grasp: 1.0}
        action, obj = ctx.task.action, self.runtime.goal_object
        self.features = self._scene_features(ctx, track)
        post = self._posterior(action, self.features)
        if not post:
            raise SafetyAbort(f"no grasp known for {action} {obj}")
        grasp = max(post, key=lambda g: post[g])
        self._decided(ctx, grasp, post, given=False)
        return obj, grasp, post

    def _posterior(self, action: str, feats: Mapping[str, Mapping[str, float]]) -> dict[str, float]:
        """:math:`P(G \\mid A, O, f)` for the goal's kind on the per-grasp features ``feats``
        (:meth:`GraspDecider.posterior`), weighted by the outcome record read at the episode's
        start (an empty record leaves it as it is); empty when no grasp is known."""
        obj = self.runtime.goal_object
        record = self.outcomes.get((action, obj)) or None
        post = self.models.decider.posterior(action, obj, dict(feats) or None, outcomes=record)
        return {k: float(v) for k, v in post.items()}

    def gate_velocity(self, ctx: SkillContext) -> NDArray[np.float64] | None:
        """The search's vehicle set-point (4,) while no goal track is locked (None: hold still)."""
        rt = self.runtime
        return None if rt.locked is not None or rt.search_velocity is None else np.asarray(rt.search_velocity, float)

    def _scene_features(self, ctx: SkillContext, track: Any) -> dict[str, dict[str, float]]:
        """Per grasp the freest learned stance's features (:func:`scene_features`) from the tracks;
        the tracks they were measured among are kept (``_measured``: a track confirmed after
        them is new to the stance review, even when confirmed before the flight is planned)."""
        goal_ext = track.extent
        if goal_ext is None or not np.all(np.isfinite(goal_ext)):
            return {}
        v = np.asarray(ctx.obs.vehicle_pose, float)
        self._measured = {int(tr.id) for tr in self.runtime.tracker.confirmed}
        return scene_features(
            ctx.task.action,
            self.runtime.goal_object,
            np.r_[track.pos, track.yaw],
            np.asarray(goal_ext, float),
            self._others(track),
            np.r_[v[:3], v[5]],
            self.models.stance_model,
            direction=self.direction,
        )

    def _others(self, track: Any) -> list[tuple[NDArray[np.float64], NDArray[np.float64]]]:
        """Every other confirmed track with a measured extent: ``(pose4 (4,), extent (2,))``."""
        return [
            (np.r_[tr.pos, tr.yaw], np.asarray(tr.extent, float))
            for tr in self.runtime.tracker.confirmed
            if tr.id != track.id and tr.extent is not None and np.all(np.isfinite(tr.extent))
        ]

    def _checked_others(self, track: Any) -> list[tuple[NDArray[np.float64], NDArray[np.float64]]]:
        """:meth:`_others`, each checked as the stance features take them (:func:`check_track`)."""
        return [check_track(f"track {k}", p, e) for k, (p, e) in enumerate(self._others(track))]

    def _survey(self, ctx: SkillContext) -> Any:
        """Lock the goal track once the survey is long enough and a track qualifies (else None)."""
        t = float(ctx.obs.time)
        if self.runtime.locked is not None:
            return self.runtime.goal()
        if not self.runtime.surveyed(t):
            return None
        track = self.runtime.select()
        if track is None:
            return None
        pose = np.asarray(ctx.obs.vehicle_pose, float)
        here = np.r_[pose[:3], pose[5]]
        if t - float(track.last_seen) > self.scene.search_sight:  # its place known, out of the cameras' sight
            look = self.search.look_at(t, here, track, self.runtime.tracker.confirmed) if self.search.started else None
            if look is not None:
                ctx.log.event(t, "scene look at goal", track=int(track.id), waypoint=look.as_json())
            return None
        if self.search.started:  # found while searching: only once in clear view (a glimpse misleads)
            if not self.search.confirm(t, here, track, self.runtime.tracker.confirmed):
                return None
        shown = self.runtime.goal()
        self.runtime.lock(track)
        if shown is None or shown.id != track.id:
            ctx.target.reset()  # the executor's target followed another track so far
        ctx.log.event(t, "scene survey", tracks=self.runtime.tracks_json(), goal=int(track.id))
        return track

    def _search_tick(self, ctx: SkillContext) -> NDArray[np.float64]:
        """The search's vehicle set-point (4,) while no goal track is taken (zero during the first
        look); it is the runtime's ``search_velocity``.  Raises SafetyAbort ("goal not found")
        once the search is spent."""
        rt, sc = self.runtime, self.scene
        t = float(ctx.obs.time)
        if rt.first_seen is None or t - rt.first_seen < sc.search_after:
            return np.zeros(4)
        pose = np.asarray(ctx.obs.vehicle_pose, float)
        here = np.r_[pose[:3], pose[5]]
        tracks = [SeenTrack.of(tr) for tr in rt.tracker.confirmed]
        if not self.search.started:
            self.search.start(t, here, tracks)
            ctx.log.event(
                t, "scene search", plan=[w.as_json() for w in self.search.plan], stages=list(self.search.stages)
            )
        wp = self.search.target(t, here, tracks)
        if wp is None:
            rt.search_velocity = None
            best = max((rt.posterior(tr).get(rt.goal_object, 0.0) for tr in rt.tracker.confirmed), default=0.0)
            ctx.log.event(t, "scene search end", visited=self.search.visited, tracks=rt.tracks_json())
            raise SafetyAbort(
                f"goal not found: no track taken for the {rt.goal_object} after searching "
                f"{t - float(self.search.t0 or t):.0f} s ({self.search.summary()}; "
                f"best P({rt.goal_object}) {best:.2f} of {len(rt.tracker.confirmed)} confirmed tracks)"
            )
        v = pose_command(pose, wp, sc.kp, sc.vmax)
        rt.search_velocity = v
        return v

    def _decided(self, ctx: SkillContext, grasp: str, post: Mapping[str, float], *, given: bool) -> None:
        tr = self.runtime.goal()
        self.decision = {
            "features": self.features.get(grasp),
            "track": None if tr is None else int(tr.id),
            "track_pos": None if tr is None else [float(v) for v in tr.pos],
            "grasp": grasp,
            "posterior": dict(post),
            "given": given,
        }
        ctx.log.event(float(ctx.obs.time), "scene decision", **self.decision)

    def enter(self, phase: str, ctx: SkillContext) -> None:
        if phase == "approach":
            self.answer = ctx.answer
            if self.stage == "arm":  # a push made again comes round: the arm's approach anew
                self.pick.enter(phase, self._pick_ctx(ctx))
            return
        if phase == "reach":
            # what the reach goes for: the goal's track, or with none live the executor's last
            # estimate of it (the track died and no track of the goal's kind took the lock)
            tr = self.runtime.goal()
            est = ctx.target.pos if tr is None else tr.pos
            ctx.log.event(
                float(ctx.obs.time),
                "acted track",
                track=None if tr is None else int(tr.id),
                pos=None if est is None else [float(v) for v in est],
                locked=self.runtime.locked,
            )
        if phase == "manipulation" and np.any(self.reach_shift):
            ctx.log.event(float(ctx.obs.time), "reach shift", shift=[float(v) for v in self.reach_shift])
        self.pick.enter(phase, self._pick_ctx(ctx))

    def command(self, phase: str, ctx: SkillContext, tp: float) -> Command:
        if phase == "approach" and self.stage == "survey":
            return self._survey_tick(ctx)
        if phase == "approach" and self.stage == "flight":
            cmd = self._flight_tick(ctx)
            if self._regrasp is not None:
                cmd.regrasp, self._regrasp = self._regrasp, None
            return cmd
        cmd = self.pick.command(phase, self._pick_ctx(ctx), tp)
        return self._with_station(cmd, ctx, phase)

    def _pick_ctx(self, ctx: SkillContext) -> SkillContext:
        """What the pick skill sees: this tick's context in the stance frame (``_turned``)."""
        t = self._turned
        if t is None or not isinstance(t.target, TurnedTarget) or t.target._inner is not ctx.target:
            t = self._turned = SkillContext(ctx.obs, ctx.task, self._turned_target(ctx), ctx.log, ctx.redetect)
        if isinstance(t.target, TurnedTarget):  # always: built just above
            t.target.see(ctx.obs)
        t.obs = turn_observation(ctx.obs, self.psi)
        t.task, t.answer = ctx.task, ctx.answer
        t.interpreted, t.filtered_phase, t.phase_confidence = ctx.interpreted, ctx.filtered_phase, ctx.phase_confidence
        return t

    def _turned_target(self, ctx: SkillContext) -> TurnedTarget:
        """The executor's target in the stance frame; a pick-up's heading read on the branch of
        the grasp frame the stance was placed at (:func:`grasp_frame_yaw`)."""
        path = self.path
        if path is None or ctx.task.action == "push":  # a push's grasp point is along its line
            return TurnedTarget(ctx.target, self.psi)
        n = int(SYMMETRY.get(ctx.task.object, 1))
        return TurnedTarget(ctx.target, self.psi, heading=float(path.frame[3]), symmetry=n)

    # ------------------------------------------------------------ the stages
    def _survey_tick(self, ctx: SkillContext) -> Command:
        track = self._survey(ctx)
        if track is not None:  # decided in the start gate (decide_context), given context or not
            self._plan(ctx, track)
            return Command.from_parts({"hand_written": np.zeros(8)})
        return Command.from_parts({"hand_written": np.r_[self._search_tick(ctx), np.zeros(4)]})

    def _plan(self, ctx: SkillContext, track: Any) -> None:
        """The learned approach of the decided cell placed on the goal track: its freest stance
        (the decision's features), else the candidate stance nearest the vehicle."""
        obs, task = ctx.obs, ctx.task
        start = np.asarray([*obs.vehicle_pose[:3], obs.vehicle_pose[5]], float)
        goal = np.r_[np.asarray(track.pos, float), float(track.yaw)]
        sm = self.models.stance_model
        cell = sm.nearest_cell(task.action, task.object, task.grasp)
        if cell is None:
            raise SafetyAbort(f"no approach learned for {task.action}/{task.object}/{task.grasp}")
        if not self.features:
            self.features = self._scene_features(ctx, track)
        f = self.features.get(task.grasp)
        if f is not None:
            frame = goal.copy()
            frame[3] = float(f["heading"])
            path = sm.path(*cell, frame, direction=self.direction, side=float(f["side"]), start_pose4=start)
        else:
            cands = sm.candidates(*cell, goal, direction=self.direction, start_pose4=start)
            path = min(cands, key=lambda p: float(np.linalg.norm(p.stance[:2] - start[:2])))
        self.path, self.side = path, float(path.side)
        # the stance itself: the mean offset and heading learned per cell against the goal
        # frame (the mixture's mean at s = 1 strays from it when it pools many flights); the
        # path is bent onto it over its second half
        try:
            want = self.models.tips.stance_at(cell[0], cell[1], cell[2], goal, float(path.frame[3]), self.side)
        except ValidationError:
            want = np.asarray(path.stance, float)
        corr = want - np.asarray(path.stance, float)
        corr[3] = wrap_angle(float(corr[3]))
        self.correction = corr
        self.stance = np.asarray(path.stance, float) + corr
        self.s, self.settled, self.flight_t0 = 0.0, 0.0, float(obs.time)
        self.stall.start(float(obs.time))
        self.hold_i = np.zeros(4)
        self.reach_shift = np.zeros(2)
        self._seen = set(self._measured)
        self.floor = self._transit_floor(track)
        self.stage = "flight"
        ctx.log.event(
            float(obs.time),
            "stance",
            stance=[float(v) for v in self.stance],
            learned_path_end=[float(v) for v in path.stance],
            cell=list(cell),
            side=self.side,
            duration=float(path.duration),
            goal=[float(v) for v in goal],
            features=f,
            transit_floor=self.floor,
        )

    def _transit_floor(self, track: Any) -> float | None:
        """The lowest height (m, navigation frame) of the vehicle's centre in transit: its hull's
        bottom ``transit_margin`` above the tallest confirmed track (the goal's included), the
        seabed taken at the goal's foot; None without the goal's measured extent."""
        ext = track.extent
        if ext is None or not np.all(np.isfinite(ext)):
            return None
        tallest = max([float(ext[0])] + [float(e[0]) for _, e in self._others(track)])
        seabed = float(track.pos[2]) - float(ext[0]) / 2
        return seabed + tallest + float(self.scene.transit_margin) + _VEHICLE.hull[2] / 2

    def _flight_tick(self, ctx: SkillContext) -> Command:
        """One tick of the flight: the learned approach's velocity at its progress (the model's
        part, body frame) plus the pose controller onto its pose (tracking); the progress runs
        at the demonstrations' pace while the vehicle keeps within ``lead`` of it."""
        path, sc, obs = self.path, self.scene, ctx.obs
        if path is None:  # pragma: no cover - the flight starts with its plan
            raise ValidationError("the flight has no path")
        if self._review_stance(ctx):
            path = self.path
            if path is None:  # pragma: no cover - a review plans anew
                raise ValidationError("the flight has no path")
        pose = np.asarray(obs.vehicle_pose, float)
        here = np.r_[pose[:3], pose[5]]
        ref = self._reference(self.s)[0]
        rate = 0.0
        lag = float(np.linalg.norm(ref[:3] - here[:3]))
        if self.s < 1.0 and lag < sc.lead and abs(wrap_angle(float(ref[3] - here[3]))) < sc.lead:
            rate = 1.0 / max(float(path.duration), self.cfg.dt)
            self.s = min(1.0, self.s + rate * self.cfg.dt)
        ref, vel = self._reference(self.s)
        vel = vel * rate
        ff_xy = rot_z(float(pose[5]))[:2, :2].T @ vel[:2]
        model = np.array([ff_xy[0], ff_xy[1], vel[2], vel[3]])
        # the tip to its descent pose (vehicle frame, the jaw's roll held); over another track's
        # footprint no lower than the track's top and a margin, both where the tip is sent and
        # where it is (it lags its descent pose by up to 0.15 m in a turn)
        t = ctx.task
        tip = np.asarray(self.models.tips.tip_offset(t.action, t.object, t.grasp, self.side), float)
        want = pose[:3] + rot_z(float(pose[5])) @ tip
        floor = max(self._tip_floor(want[:2]), self._tip_floor(np.asarray(obs.ee_pose[:2], float)))
        # off its stance the vehicle comes no lower than its tucked tip can keep that floor from
        zmin = floor - float(_VEHICLE.slew_axis[2])
        if float(np.linalg.norm(self.stance[:2] - pose[:2])) <= sc.close:
            zmin = -math.inf
        if self.s >= 1.0:
            track, raised = self._station(pose, zmin)
        else:
            track = pose_command(pose, ref, sc.kp, sc.vmax)
            raised = np.zeros(4)
            if zmin > float(ref[2]):
                raised = pose_command(pose, np.r_[ref[:2], zmin, ref[3]], sc.kp, sc.vmax) - track
        err = self.stance - here
        dist, dyaw = float(np.linalg.norm(err[:3])), abs(wrap_angle(float(err[3])))
        if self.s >= 1.0 and dist < sc.arrived and dyaw < sc.aligned:
            self.settled += self.cfg.dt
        else:
            self.settled = 0.0
        waited = float(obs.time) - self.flight_t0
        if self.settled >= sc.settle or (waited > sc.patience and self.s >= 1.0 and dist < sc.close):
            return self._arrive(ctx, dist, dyaw, waited)
        if waited > sc.patience:
            raise SafetyAbort(f"stance not reached ({dist:.2f} m off after {sc.patience:g} s, patience)")
        behind = max(lag, abs(wrap_angle(float(ref[3] - here[3]))))  # the reference waits on either
        if dist >= sc.close and self.stall.stalled(float(obs.time), self.s, dist, behind) and self._unblock(ctx, dist):
            return Command.from_parts({"tracking": np.zeros(8)}, gripper=False)
        # in transit the tip keeps no lower than the slew axis, and over tracks its floor
        lift = transit_share(ref, self.stance, sc.descent_radius) * max(float(_VEHICLE.slew_axis[2]) - tip[2], 0.0)
        ee = sc.arm_gain * (want - np.asarray(obs.ee_pose[:3], float))
        lift += max(floor - (float(want[2]) + lift), 0.0)
        # the tuck is a rule, not the learned pose: up by the lift, and out as far as the folded
        # elbow needs to hold the lifted tip; so is the vehicle kept up for it
        out = _tuck_shift(pose, want, lift)
        tuck = np.r_[raised, sc.arm_gain * out[0], sc.arm_gain * out[1], sc.arm_gain * lift, 0.0]
        parts = {"model": np.r_[model, np.zeros(4)], "tracking": np.r_[track, ee, 0.0], "hand_written": tuck}
        return Command.from_parts(parts, gripper=False)

    def _tip_floor(self, xy: NDArray[np.float64]) -> float:
        """The lowest the tip may hang at ``xy (2,)`` in the flight, m (navigation frame): the top
        of every confirmed track but the goal whose footprint (its longer side,
        :func:`~cogskills.tasks.scene._footprints.segment`) passes within ``_TIP_CLEARANCE`` of
        ``xy``, plus ``_TIP_MARGIN``; minus infinity over open seabed.  O(tracks)."""
        goal = self.runtime.goal()
        out = -math.inf
        for pose, ext in self._others(goal) if goal is not None else ():
            if point_segment((float(xy[0]), float(xy[1])), *segment(pose, ext)) < _TIP_CLEARANCE:
                out = max(out, float(pose[2]) + float(ext[0]) / 2 + _TIP_MARGIN)
        return out

    def _review_stance(self, ctx: SkillContext) -> bool:
        """Choose the stance anew when the tracks confirmed since the last choice (bodies out of
        the cameras' view during the survey: a wall between the stance and the goal, beside the
        stance) leave the planned one less clear (:func:`scene_features`' hull and arm
        clearances) by ``_REPLAN_GAIN`` than the freest candidate stance of the decided grasp,
        or stand between the camera and the goal at the planned stance (its ``sight``) while a
        candidate :data:`SIGHT_FREE` m clear sees it; the new flight starts from here.  True
        when it planned anew."""
        ids = {int(tr.id) for tr in self.runtime.tracker.confirmed}
        if ids <= self._seen or self.replans >= _MAX_REPLANS or self.path is None:
            return False
        self._seen |= ids
        track = self.runtime.goal()
        if track is None or track.extent is None or not np.all(np.isfinite(track.extent)):
            return False
        floor = self._transit_floor(track)
        if floor is not None and (self.floor is None or floor > self.floor):
            self.floor = floor
        goal, ext = np.r_[track.pos, track.yaw], np.asarray(track.extent, float)
        others = self._checked_others(track)
        v = np.asarray(ctx.obs.vehicle_pose, float)
        here = _stance_features(
            self.path, goal, float(goal[2] - ext[0] / 2), float(ext[0]), others, np.r_[v[:3], v[5]], _VEHICLE
        )
        feats = self._scene_features(ctx, track)
        if stance_clearance(here) < LEAST_CLEARANCE and self._revise_grasp(ctx, track, feats):
            return True
        best = feats.get(ctx.task.grasp)
        if best is None or same_stance(best["heading"], best["side"], self.blocked):
            return False
        if not better_stance(here, best, _REPLAN_GAIN):
            return False
        self.replans += 1
        ctx.log.event(
            float(ctx.obs.time),
            "stance replanned",
            planned={k: float(here[k]) for k in ("hull_clearance", "arm_clearance")},
            chosen=dict(best),
            tracks=len(ids),
        )
        self.features = feats
        self._plan(ctx, track)
        return True

    def _unblock(self, ctx: SkillContext, dist: float) -> bool:
        """The flight stalled ``dist`` m off its stance: that stance is given up for the freest other
        candidate of the grasp that is clear of the tracks, flown to from here
        (:func:`unblocked_choice`).  True when it planned anew; False (the flight keeps to its
        stance, which is not counted as given up) when no candidate is clear or ``_MAX_BLOCKED``
        stances were given up."""
        t = float(ctx.obs.time)
        self.stall.start(t)
        track = self.runtime.goal()
        if self.path is None or len(self.blocked) >= _MAX_BLOCKED or track is None or track.extent is None:
            return False
        ext = np.asarray(track.extent, float)[:2]
        head, side = float(self.path.frame[3]), float(self.path.side)
        if not np.all(np.isfinite(ext)):
            return False
        task, sm, v = ctx.task, self.models.stance_model, np.asarray(ctx.obs.vehicle_pose, float)
        goal, here = np.r_[track.pos, track.yaw], np.r_[v[:3], v[5]]
        cell = sm.nearest_cell(task.action, task.object, task.grasp)
        paths = [] if cell is None else sm.candidates(*cell, goal, direction=self.direction, start_pose4=here)
        others = self._checked_others(track)
        given_up = [*self.blocked, (head, side)]  # the stance flown to is no candidate either
        f = unblocked_choice(paths, given_up, goal, ext, others, here)
        ctx.log.event(t, "stance blocked", error=dist, stance=[float(x) for x in self.stance], chosen=f)
        if f is None:
            return False
        self.blocked = given_up
        self.features = {**self.features, task.grasp: f}
        self._plan(ctx, track)
        return True

    def _revise_grasp(self, ctx: SkillContext, track: Any, feats: Mapping[str, Mapping[str, float]]) -> bool:
        """The decided grasp given up for another while the flight is young: a track confirmed
        since the decision comes within ``LEAST_CLEARANCE`` of the planned stance's hull or arm
        and no stance of the grasp is that clear (else the stance is chosen anew).  The decision
        (:meth:`GraspDecider.posterior`, the same outcome record) is taken anew on ``feats``, the
        tracks confirmed by now; the grasp of highest posterior is flown to when it differs from
        the decided one and its freest stance is ``LEAST_CLEARANCE`` clear, and the next command
        tells the executor (``Command.regrasp``).  Not in a given context; ``_MAX_REVISIONS``
        times at most.  A stalled flight keeps its grasp: on development seeds a grasp revised
        there (40-70 s into the flight) ran out of the approach's time every time.  True when the
        flight was planned anew."""
        dec, task = self.decision, ctx.task
        if dec is None or dec.get("given") or self.revisions >= _MAX_REVISIONS:
            return False
        same = feats.get(task.grasp)
        if same is not None and stance_clearance(same) >= LEAST_CLEARANCE:
            return False  # a stance of the grasp is clear: the stance is chosen anew instead
        post = self._posterior(task.action, feats)
        new = max(post, key=lambda g: post[g]) if post else None
        if new is None or new == task.grasp or new not in feats or stance_clearance(feats[new]) < LEAST_CLEARANCE:
            return False
        t = float(ctx.obs.time)
        self.revisions += 1
        ctx.log.event(
            t,
            "grasp revised",
            old=task.grasp,
            new=new,
            posterior=post,
            features=dict(feats[new]),
            tracks=len(self._seen),
        )
        self.decision = {
            **dec,
            "grasp": new,
            "posterior": post,
            "features": dict(feats[new]),
            "revised_from": task.grasp,
        }
        ctx.task = Context(task.action, task.object, new, task.phase)
        self.features = {k: dict(v) for k, v in feats.items()}
        self.blocked = []
        self._regrasp = new
        self._plan(ctx, track)
        return True

    def _reference(self, s: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The flight's reference pose (4,) and its derivative per unit progress (4,): the learned
        path with the stance's correction (:meth:`_bent`), lifted to the transit floor while it
        is farther than ``descent_radius`` from the stance (:meth:`_lifted`; its height's
        derivative by central differences).  A tick asks twice for the same progress (before
        and after it advances): the last answer is kept while its inputs stay the same."""
        key = (s, self.path, self.floor, self.correction.tobytes(), self.stance.tobytes())
        last = self._last_reference
        if last is not None and last[0][0] == key[0] and last[0][1] is key[1] and last[0][2:] == key[2:]:
            return last[1].copy(), last[2].copy()
        ref, vel = self._reference_at(s)
        self._last_reference = (key, ref.copy(), vel.copy())
        return ref, vel

    def _reference_at(self, s: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """:meth:`_reference` computed afresh."""
        ref, vel = self._bent(s)
        if self.floor is None:
            return ref, vel
        h = 1e-3
        lo, hi = max(s - h, 0.0), min(s + h, 1.0)
        z_lo, z_hi = self._lifted(self._bent(lo)[0])[2], self._lifted(self._bent(hi)[0])[2]
        ref = self._lifted(ref)
        vel = vel.copy()
        vel[2] = (z_hi - z_lo) / (hi - lo)
        return ref, vel

    def _lifted(self, ref: NDArray[np.float64]) -> NDArray[np.float64]:
        """``ref (4,)`` with its height raised to the transit floor, fully beyond twice
        ``descent_radius`` from the stance (horizontally), not at all within it (smoothstep)."""
        if self.floor is None:
            return ref
        out = ref.copy()
        out[2] += transit_share(ref, self.stance, self.scene.descent_radius) * max(self.floor - float(ref[2]), 0.0)
        return out

    def _bent(self, s: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The learned path's pose (4,) and its derivative per unit progress (4,) plus the
        stance's correction blended in over the second half (minimum jerk)."""
        if self.path is None:  # pragma: no cover - the flight starts with its plan
            raise ValidationError("the flight has no path")
        p, v = self.path.reference(s, return_velocity=True)
        u = min(max(2.0 * s - 1.0, 0.0), 1.0)
        w = u**3 * (10 - 15 * u + 6 * u * u)
        dw = 2.0 * 30 * u * u * (1 - u) ** 2 if 0.0 < u < 1.0 else 0.0
        ref = np.asarray(p, float).reshape(4) + w * self.correction
        ref[3] = wrap_angle(float(ref[3]))
        return ref, np.asarray(v, float).reshape(4) + dw * self.correction

    def _arrive(self, ctx: SkillContext, dist: float, dyaw: float, waited: float) -> Command:
        """At the stance: the arm's approach from here when the memory has the decided cell's
        own; else (its demonstrations came within the reach's distance while the vehicle came
        down: the memory answered with another phase's or another cell's leaf) the reach
        follows at once."""
        t = float(ctx.obs.time)
        ctx.log.event(t, "stance reached", error=dist, yaw_error=dyaw, flight=waited)
        if ctx.target.pos is None:
            raise SafetyAbort("target lost at the stance: no estimate of the goal track")
        self.stage = "arm"
        self.psi = float(self.stance[3]) if self.path is not None else float(ctx.obs.vehicle_pose[5])
        # the arm works on the stance's side: the object may lie near the vehicle's axis (a
        # lateral push's does), where its sensed side flips with the station's drift
        self.pick.side = self.side if self.path is not None else None
        ans = self.answer
        t_ = ctx.task
        own = ans is not None and tuple(ans.key) == (t_.action, t_.object, t_.grasp, "approach")
        if not own:  # another cell's approach would start the reach from that grasp's pose
            ctx.log.event(t, "approach by the flight", leaf=None if ans is None else list(ans.key))
            return Command.from_parts({"tracking": np.zeros(8)}, gripper=False, next_phase="reach")
        ctx.answer = ans
        self.pick.enter("approach", self._pick_ctx(ctx))
        return Command.from_parts({"tracking": np.zeros(8)}, gripper=False, restart_clock=True)

    def _with_station(self, cmd: Command, ctx: SkillContext, phase: str) -> Command:
        """The pick skill's command (turned back from the stance frame) with the vehicle kept at
        its stance (feedback: tracking) and, in a pick-up's approach and reach, moved toward a
        grasp point beyond the arm's reach (:func:`_reach_shift`; hand-written)."""
        parts = {k: unturn_setpoints(v, self.psi) for k, v in cmd.split().items()}
        stance = self.stance if self.path is not None else None
        if stance is not None:
            pose = np.asarray(ctx.obs.vehicle_pose, float)
            if ctx.task.action == "pick-up" and phase in ("approach", "reach"):
                self._update_reach_shift()
            onto, moved = self._station(pose)
            parts["tracking"] = parts["tracking"] + np.r_[onto, np.zeros(4)]
            parts["hand_written"] = parts["hand_written"] + np.r_[moved, np.zeros(4)]
        return Command.from_parts(
            parts,
            gripper=cmd.gripper,
            next_phase=cmd.next_phase,
            done=cmd.done,
            restart_clock=cmd.restart_clock,
        )

    def _update_reach_shift(self) -> None:
        """The station's shift toward the pick skill's grasp point (its newest, stance frame)."""
        g = np.array(self.pick.grasp_target, float)
        g[:2] = rot_z(self.psi)[:2, :2] @ g[:2]  # the stance frame turned back to the navigation frame
        pose6 = np.r_[self.stance[:3], 0.0, 0.0, self.stance[3]]
        self.reach_shift = _reach_shift(pose6, g, self.scene.reach_shift_max)

    def _station(
        self, pose: NDArray[np.float64], zmin: float = -math.inf
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The station keeping (:meth:`_hold`) split: its command onto the learned stance
        (tracking, (4,)) and what the stance's moves add (hand-written, (4,)): the reach shift
        and the height ``zmin`` (m) the vehicle is kept at least at."""
        goal = self.stance.copy()
        goal[:2] = goal[:2] + self.reach_shift
        goal[2] = max(float(goal[2]), float(zmin))
        keep = self._hold(pose, goal)
        if np.array_equal(goal, self.stance):
            return keep, np.zeros(4)
        sc = self.scene
        onto = pose_command(pose, self.stance, sc.kp, np.asarray(sc.hold_vmax, float), bias=self.hold_i)
        out: NDArray[np.float64] = keep - onto
        return onto, out

    def _hold(self, pose: NDArray[np.float64], goal: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
        """The station keeping at ``goal (4,)`` (the stance by default; :meth:`_station` moves
        it): a PI pose controller on the navigation estimate, its proportional part the
        flight's (``kp``), its integral of the world-frame error (``hold_ki``, clamped at
        ``hold_vmax``, anti-windup) what a steady current takes past the velocity loop's own
        integral; saturated at ``hold_vmax``."""
        sc = self.scene
        goal = self.stance if goal is None else goal
        e = np.r_[goal[:3] - pose[:3], wrap_angle(float(goal[3] - pose[5]))]
        lim = np.asarray(sc.hold_vmax, float)
        lim_w = np.r_[min(lim[0], lim[1]), min(lim[0], lim[1]), lim[2], lim[3]]
        self.hold_i = np.clip(self.hold_i + np.asarray(sc.hold_ki, float) * e * self.cfg.dt, -lim_w, lim_w)
        return pose_command(pose, goal, sc.kp, lim, bias=self.hold_i)

    @property
    def flight_done(self) -> bool:
        """True once the vehicle reached its stance."""
        return self.stage == "arm"
