r"""The open scene as the robot senses it: tracks of the anonymous detections, their kinds, the goal.

:class:`SceneRuntime` folds every observation's detections into a
:class:`~cogskills.execution.MultiTargetTracker`, asks a classifier for each
confirmed track's kind (a :class:`~cogskills.execution.TrackClassifier`, each
track's posterior fused over the features of its sightings by a
:class:`~cogskills.execution.TrackKindBelief`; or any ``posterior(features) ->
{kind: p}`` over the objects and ``"obstacle"``, from
:func:`~cogskills.execution.track_features`) and
names the goal track: the one :func:`~cogskills.execution.select_track` takes
for the mission's object, locked once the skill decides.  The lock follows the goal: to the
track nearest its last estimate when its track is merged away or dies, and to the track that
continues it when the goal moved while hidden (pushed under the arm, it reappears outside its
track's gate and starts a track of its own).

:class:`SceneRobot` is the thin robot the executor is handed: the
:class:`~cogskills.execution.Robot` it wraps, with each observation's target
(``target_pose``, its detection with extent and capture time, ``distance``)
replaced by the goal track's detection of that observation, when the tracker
assigned it one.  Before the lock the goal is the confirmed track of highest
P(goal); the other detections are kept out of the executor's target filter.
Everything comes from the wrapped robot's own observations.

While the goal is not found the runtime holds the search's set-point
(``SceneRuntime.search_velocity``, set by the skill's search); the skill hands it to
the executor as its start gate's vehicle set-point (``SceneSkill.gate_velocity``), so
that looking, for a vehicle in an open scene, turns and moves its cameras over the
scene.  The robot passes every set-point unchanged.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ...execution._track_classifier import TrackClassifier, TrackKindBelief
from ...execution._track_features import select_track, track_features
from ...execution._track_state import Track
from ...execution._tracks import MultiTargetTracker
from ...execution.robot import Detection, Observation, Redetecting, Robot
from ...validation import ValidationError
from .config import SceneConfig

__all__ = ["Classifier", "SceneRuntime", "SceneRobot"]

#: a track's kind posterior from its features (the objects and ``"obstacle"``)
Classifier = Callable[[Mapping[str, NDArray[np.float64]]], Mapping[str, float]]


class SceneRuntime:
    """Tracks, kinds and the goal track of one run (see the module docstring).

    Parameters
    ----------
    goal_object : str
        The mission's object kind.
    classify : callable
        ``classify(features) -> {kind: p}`` (:data:`Classifier`).
    config : SceneConfig, optional
    """

    def __init__(
        self, goal_object: str, classify: Classifier | TrackClassifier, config: SceneConfig | None = None
    ) -> None:
        self.belief: TrackKindBelief | None = None
        if isinstance(classify, TrackClassifier):  # each track's kind fused over its history
            self.belief = TrackKindBelief(classify)
        elif not callable(classify):
            raise ValidationError(
                "classify must be a TrackClassifier or callable: classify(features) -> {kind: probability}"
            )
        self.goal_object = str(goal_object)
        self.classify = classify
        self.config = SceneConfig() if config is None else config
        self.tracker = MultiTargetTracker(self.config.tracker)
        self.locked: int | None = None
        self.first_seen: float | None = None  # time of the first observation
        self.obs: Observation | None = None
        self._post: dict[int, dict[str, float]] = {}
        self._last: NDArray[np.float64] | None = None  # the locked track's newest estimate
        self.relocks: list[dict[str, Any]] = []
        #: body velocity (surge, sway, heave, yaw rate) (4,) the search asks of the start gate
        self.search_velocity: NDArray[np.float64] | None = None

    # ------------------------------------------------------------ each observation
    def observe(self, obs: Observation) -> Observation:
        """Fold ``obs`` in; the observation with the goal track's detection as its target."""
        if self.first_seen is None:
            self.first_seen = float(obs.time)
        self.tracker.update(obs)
        self.obs = obs
        self._post = {}
        if self.belief is not None:  # a new sighting adds its features to the track's history
            hit = {tid for tid in self.tracker.assignment if tid is not None}
            for tr in self.tracker.confirmed:
                if tr.id in hit:
                    self.belief.update(tr.id, track_features(tr, obs))
            self.belief.keep([tr.id for tr in self.tracker.tracks])
        if self.locked is not None:
            self._keep_lock(float(obs.time))
        return self.present(obs)

    def _keep_lock(self, t: float) -> None:
        """Follow the locked object when its track is merged into another or dies and is born
        again (the confirmed track nearest its last estimate, within ``relock_radius``, whose
        most probable kind is the goal's: a wall beside a stone whose track died is no
        continuation of it), or when it moved while hidden (:meth:`_successor`).  Each
        hand-over is logged in :attr:`relocks` with its ``reason``.  O(m) per observation."""
        tr = self.tracker.get(self.locked) if self.locked is not None else None
        if tr is not None:
            nxt = self._successor(tr, t)
            if nxt is None:
                self._last = np.asarray(tr.pos, float)
                return
            d = float(np.linalg.norm(nxt.pos[:2] - tr.pos[:2]))
            self.relocks.append({"t": t, "from": int(tr.id), "to": int(nxt.id), "distance": d, "reason": "moved"})
            self.tracker.drop(tr.id)  # the object is where its successor is
            self.locked = int(nxt.id)
            self._last = np.asarray(nxt.pos, float)
            return
        if self._last is None:
            return
        near = [(float(np.linalg.norm(c.pos[:2] - self._last[:2])), c) for c in self.tracker.confirmed]
        near = [(d, c) for d, c in near if d <= self.config.relock_radius and self._of_goal_kind(c)]
        if near:
            d, c = min(near, key=lambda dc: dc[0])
            self.relocks.append({"t": t, "from": self.locked, "to": int(c.id), "distance": d, "reason": "lost"})
            self.locked = int(c.id)
            self._last = np.asarray(c.pos, float)

    def _successor(self, tr: Track, t: float) -> Track | None:
        """The track continuing the locked ``tr`` after the goal moved while hidden (None: none).

        The tracker's tracks are of objects that lie still (a random walk of a few mm per
        second).  A goal pushed while the arm hid it reappears up to 0.3 m on, outside its
        track's gate, and its detections start a track of their own, while the locked one
        lives on unseen at the old place (``max_unseen``).  A confirmed track born after
        ``tr``'s newest hit, within ``successor_radius`` of it (horizontally), continues it
        once ``tr`` has been unseen ``successor_after``; the nearest such whose most probable
        kind is the goal's.  A body first seen that near the goal after the goal was hidden (a
        wall beside it, out of the cameras' view until the vehicle came round) is of another
        kind and keeps no claim on the lock; the objects lie 0.9 m apart at least."""
        cfg = self.config
        if t - tr.last_seen < cfg.successor_after:
            return None
        best: tuple[float, Track] | None = None
        for c in self.tracker.confirmed:
            if c.id == tr.id or c.born <= tr.last_seen:
                continue
            d = float(np.linalg.norm(c.pos[:2] - tr.pos[:2]))
            if d > cfg.successor_radius or (best is not None and d >= best[0]):
                continue
            if self._of_goal_kind(c):
                best = (d, c)
        return None if best is None else best[1]

    def _of_goal_kind(self, track: Track) -> bool:
        """Whether ``track``'s most probable kind is the goal's (True with no classifier's answer)."""
        post = self.posterior(track)
        return not post or max(post, key=post.__getitem__) == self.goal_object

    def posterior(self, track: Track) -> dict[str, float]:
        """The kind posterior of ``track`` at the newest observation (cached per observation)."""
        p = self._post.get(track.id)
        if p is None:
            if self.obs is None:
                raise ValidationError("no observation yet: call observe first")
            if self.belief is not None:
                raw: Mapping[str, float] = self.belief.posterior(track.id)
            else:
                raw = self.classify(track_features(track, self.obs))  # type: ignore[operator]
            p = self._post[track.id] = {k: float(v) for k, v in raw.items()}
        return p

    def goal(self) -> Track | None:
        """The locked track while it lives; before the lock, the confirmed track of highest P(goal)."""
        if self.locked is not None:
            return self.tracker.get(self.locked)
        best = None
        for tr in self.tracker.confirmed:
            p = self.posterior(tr).get(self.goal_object, 0.0)
            if best is None or p > best[0]:
                best = (p, tr)
        return None if best is None else best[1]

    def select(self) -> Track | None:
        """The track :func:`~cogskills.execution.select_track` takes for the goal (None: none yet)."""
        return select_track(self.tracker.confirmed, self.posterior, self.goal_object, self.config.selection)

    def lock(self, track: Track) -> None:
        """Act on ``track`` from now on."""
        self.locked = int(track.id)
        self._last = np.asarray(track.pos, float)
        self.search_velocity = None

    def surveyed(self, t: float) -> bool:
        """True once the robot has looked for ``survey_time`` and no tentative track is left, or
        for ``survey_time + survey_settle`` whatever is left (:class:`SceneConfig`).  O(tracks)."""
        if self.first_seen is None:
            return False
        looked, cfg = t - self.first_seen, self.config
        if looked < cfg.survey_time:
            return False
        return looked >= cfg.survey_time + cfg.survey_settle or not any(not tr.confirmed for tr in self.tracker.tracks)

    def tracks_json(self) -> list[dict[str, Any]]:
        """Every confirmed track: id, position (3,), extent, most probable kind and posterior."""
        out = []
        for tr in self.tracker.confirmed:
            post = self.posterior(tr)
            ext = tr.extent
            out.append(
                {
                    "id": int(tr.id),
                    "pos": [float(v) for v in tr.pos],
                    "yaw": float(tr.yaw),
                    "extent": None if ext is None else [float(v) for v in ext],
                    "kind": max(post, key=lambda k: post[k]),
                    "posterior": post,
                }
            )
        return out

    # ------------------------------------------------------------ the executor's target
    def present(self, obs: Observation) -> Observation:
        """``obs`` with the goal track's detection of it as the target (none: no target)."""
        goal = self.goal()
        dets = obs.detections
        mine: tuple[Detection, ...] = ()
        if goal is not None and len(self.tracker.assignment) == len(dets):
            mine = tuple(d for d, tid in zip(dets, self.tracker.assignment) if tid == goal.id)
        if not mine:
            return replace(obs, target_pose=None, detections=(), distance=float("nan"))
        det = mine[-1]
        pose = np.array(det.pose, float)
        pose.setflags(write=False)
        dist = float(np.linalg.norm(pose[:3] - np.asarray(obs.ee_pose[:3], float)))
        return replace(obs, target_pose=pose, detections=(det,), distance=dist)


class SceneRobot:
    """The robot the executor is handed in an open scene (see the module docstring).

    Parameters
    ----------
    robot : Robot
        The robot's own interface (e.g. :func:`~cogskills.execution.robot_view` of the world's).
    runtime : SceneRuntime
    """

    def __init__(self, robot: Robot, runtime: SceneRuntime) -> None:
        self._robot, self.runtime = robot, runtime

    def reset(self, seed: int | None = None) -> Observation:
        return self.runtime.observe(self._robot.reset(seed))

    def sense(self) -> Observation:
        return self.runtime.observe(self._robot.sense())

    def advance(self, duration: float) -> Observation:
        return self.runtime.observe(self._robot.advance(duration))

    def command_vehicle(self, velocity: NDArray[np.float64]) -> None:
        self._robot.command_vehicle(velocity)

    def command_arm(self, velocity: NDArray[np.float64]) -> None:
        self._robot.command_arm(velocity)

    def command_end_effector(self, velocity: NDArray[np.float64]) -> None:
        self._robot.command_end_effector(velocity)

    def command_gripper(self, closed: bool) -> None:
        self._robot.command_gripper(closed)

    def redetect(self) -> None:
        """Ask the wrapped robot's perception for new detections (nothing when it cannot)."""
        if isinstance(self._robot, Redetecting):
            self._robot.redetect()

    @property
    def robot_description(self) -> Any:
        """The wrapped robot's model (AttributeError when it has none)."""
        return self._robot.robot_description  # type: ignore[attr-defined]

    @property
    def time(self) -> float:
        return float(self._robot.time)

    def close(self) -> None:
        self._robot.close()
