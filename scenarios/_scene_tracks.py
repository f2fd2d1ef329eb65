"""Labelled recordings of the robot's tracks in the open scenes, and the kind classifier fitted on them.

The robot's :class:`~cogskills.execution.MultiTargetTracker` is fed the robot's
own anonymous detections (``Observation.detections``) every tick while the
vehicle moves as the scripted teacher flies it: from its start to the stance
of the teacher's grasp (:meth:`scenarios.expert_scene.SceneExpert.fly_to_stance`),
or, in a scene whose rule admits no grasp, keeping station at its start on its
own navigation estimate for :data:`HOVER_TIME`.  Each confirmed track is
labelled every tick with the true body it corresponds to, as the teacher labels
its demonstrations: the nearest body's centre within :data:`LABEL_RADIUS`
horizontally, taken into the navigation frame by the rigid map from the true
vehicle pose to its estimate (``"none"`` when no body is that close).  The
truth gives the labels only; the features are the robot's
(:func:`~cogskills.execution.track_features`).

:func:`fit_track_classifier` fits a :class:`~cogskills.execution.TrackClassifier`
on such a recording, rocks and walls two components of the kind ``"obstacle"``;
:func:`track_predictions` classifies a recording's tracks, each from its whole
history, for :func:`~cogskills.execution.track_confusion`.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from cogskills.execution import (
    OBSTACLE_LABELS,
    MultiTargetTracker,
    Observation,
    TrackClassifier,
    TrackerConfig,
    track_features,
)
from cogskills.validation import ValidationError

from ._pilot import PoseController
from .expert_pick import TICK
from .expert_scene import ASSOCIATION_RADIUS, SceneExpert, _NavFrame
from .pick_scene import PickScene, scene_scenario
from .sensors import SensorNoise

__all__ = [
    "HOVER_TIME",
    "LABEL_RADIUS",
    "RECORDED_FEATURES",
    "TrackRecording",
    "fit_track_classifier",
    "record_scene_tracks",
    "record_tracks",
    "track_predictions",
]

#: a track is labelled with the true body whose centre lies this close horizontally, m (the teacher's)
LABEL_RADIUS = ASSOCIATION_RADIUS
#: how long the vehicle keeps station at its start in a scene without a grasp, s
HOVER_TIME = 12.0
#: the features every recording holds (those that need no seabed height)
RECORDED_FEATURES = ("extent", "log_extent")
#: the label of a track no true body lies near
NO_BODY = "none"


@dataclass(frozen=True)
class TrackRecording:
    """The robot's confirmed tracks, one row per track per tick, with their true labels.

    Attributes
    ----------
    features : dict of str to ndarray (n, size)
        Each of :data:`RECORDED_FEATURES`, the tick's :func:`track_features`.
    labels : tuple of str, length n
        The nearest true body's kind (``box``, ``stone``, ``vessel``, ``rock``, ``wall``)
        or ``"none"``.
    seed, track : ndarray (n,) of int
        The scene's seed and the track's id in it.
    time, range : ndarray (n,)
        The tick's time, s, and the track's distance from the vehicle's estimate, m.
    n_extents : ndarray (n,) of int
        Measured extents the track's median is taken over.
    """

    features: dict[str, NDArray[np.float64]]
    labels: tuple[str, ...]
    seed: NDArray[np.int64]
    track: NDArray[np.int64]
    time: NDArray[np.float64]
    range: NDArray[np.float64]
    n_extents: NDArray[np.int64]

    def __len__(self) -> int:
        return len(self.labels)

    @property
    def kinds(self) -> tuple[str, ...]:
        """The labels as the classifier's kinds (rocks and walls ``"obstacle"``)."""
        return tuple("obstacle" if v in OBSTACLE_LABELS else v for v in self.labels)

    def matrix(self, names: Sequence[str]) -> NDArray[np.float64]:
        """The named features side by side, shape (n, d)."""
        missing = [n for n in names if n not in self.features]
        if missing:
            raise ValidationError(f"names {missing} are not recorded; choose among {tuple(self.features)}")
        return np.hstack([self.features[n] for n in names])

    def select(self, mask: NDArray[np.bool_]) -> TrackRecording:
        """The rows where ``mask (n,)`` holds."""
        m = np.asarray(mask, bool)
        if m.shape != (len(self),):
            raise ValidationError(f"mask must have shape ({len(self)},), got {m.shape}")
        return TrackRecording(
            {k: v[m] for k, v in self.features.items()},
            tuple(v for v, k in zip(self.labels, m) if k),
            self.seed[m],
            self.track[m],
            self.time[m],
            self.range[m],
            self.n_extents[m],
        )

    def histories(self) -> dict[tuple[int, int], NDArray[np.int64]]:
        """Each track's rows in time order, keyed by (seed, track id)."""
        out: dict[tuple[int, int], list[int]] = {}
        for i, key in enumerate(zip(self.seed.tolist(), self.track.tolist())):
            out.setdefault(key, []).append(i)
        return {k: np.array(v, dtype=np.int64) for k, v in out.items()}

    def track_labels(self) -> dict[tuple[int, int], str]:
        """Each track's label: the most frequent of its rows' (the first on a tie)."""
        out = {}
        for key, rows in self.histories().items():
            labs = [self.labels[i] for i in rows]
            out[key] = max(dict.fromkeys(labs), key=labs.count)
        return out

    @staticmethod
    def concatenate(parts: Iterable[TrackRecording]) -> TrackRecording:
        """The recordings one after the other."""
        ps = list(parts)
        if not ps:
            return _empty()
        return TrackRecording(
            {k: np.vstack([p.features[k] for p in ps]) for k in ps[0].features},
            tuple(v for p in ps for v in p.labels),
            np.concatenate([p.seed for p in ps]),
            np.concatenate([p.track for p in ps]),
            np.concatenate([p.time for p in ps]),
            np.concatenate([p.range for p in ps]),
            np.concatenate([p.n_extents for p in ps]),
        )


def _empty() -> TrackRecording:
    i, f = np.zeros(0, dtype=np.int64), np.zeros(0)
    return TrackRecording({k: np.zeros((0, 2)) for k in RECORDED_FEATURES}, (), i, i.copy(), f, f.copy(), i.copy())


class _Enough(Exception):
    """The recording's time is up (ends the teacher's flight early)."""


class _Recorder:
    """Feeds the tracker every raw observation and writes one labelled row per confirmed track."""

    def __init__(self, scene: PickScene, config: TrackerConfig | None, duration: float | None) -> None:
        self.scene, self.tracker, self.frame = scene, MultiTargetTracker(config), _NavFrame()
        self.until = math.inf if duration is None else scene.robot.time + duration
        lay = scene.layout
        self.bodies = [(o.kind, b) for o, b in zip(lay.objects, scene.object_ids)]
        self.bodies += [(ob.kind, b) for ob, b in zip(lay.obstacles, scene.obstacle_ids)]
        self.rows: list[tuple[dict[str, NDArray[np.float64]], str, int, float, float, int]] = []

    def __call__(self, obs: Observation) -> Observation:
        if obs.time > self.until:
            raise _Enough
        confirmed = self.tracker.update(obs)
        if not confirmed:
            return obs
        # the labels only: the true bodies in the navigation frame (the teacher's map)
        self.frame.update(obs.vehicle_pose, self.scene.robot.true_pose())
        client = self.scene.client
        xy = np.array(
            [self.frame.point(np.asarray(client.getBasePositionAndOrientation(b)[0]))[:2] for _, b in self.bodies]
        )
        vehicle = np.asarray(obs.vehicle_pose, float)[:3]
        for tr in confirmed:
            pos = tr.pos
            d = np.hypot(*(xy - pos[:2]).T) if len(xy) else np.zeros(0)
            k = int(np.argmin(d)) if len(d) else -1
            label = self.bodies[k][0] if k >= 0 and d[k] <= LABEL_RADIUS else NO_BODY
            feats = track_features(tr, obs)
            rng = float(np.linalg.norm(pos - vehicle))
            self.rows.append(({n: feats[n] for n in RECORDED_FEATURES}, label, tr.id, obs.time, rng, tr.n_extents))
        return obs

    def recording(self) -> TrackRecording:
        if not self.rows:
            return _empty()
        n = len(self.rows)
        return TrackRecording(
            {k: np.vstack([r[0][k] for r in self.rows]) for k in RECORDED_FEATURES},
            tuple(r[1] for r in self.rows),
            np.full(n, self.scene.seed, dtype=np.int64),
            np.array([r[2] for r in self.rows], dtype=np.int64),
            np.array([r[3] for r in self.rows], float),
            np.array([r[4] for r in self.rows], float),
            np.array([r[5] for r in self.rows], dtype=np.int64),
        )


def _hover(scene: PickScene, record: _Recorder, duration: float) -> None:
    """Keep station at the start on the robot's own navigation estimate."""
    ctl = PoseController()
    obs = record(scene.robot.sense())
    hold = np.r_[obs.vehicle_pose[:3], obs.vehicle_pose[5]]
    try:
        for _ in range(int(math.ceil(duration / TICK))):
            scene.robot.command_vehicle(ctl(obs.vehicle_pose, hold))
            obs = record(scene.robot.advance(TICK))
    except _Enough:
        pass


def record_scene_tracks(
    seed: int,
    *,
    action: str = "pick-up",
    hover: float = HOVER_TIME,
    duration: float | None = None,
    noise: SensorNoise | None = None,
    tracker: TrackerConfig | None = None,
    engine: str = "pybullet",
) -> TrackRecording:
    """The labelled tracks of one open scene (see the module docstring).

    Parameters
    ----------
    seed : int
        The scene's seed (it seeds the teacher's pace too, as :func:`~scenarios.expert_scene.teach_scene`).
    action : {"pick-up", "push"}
        The mission, which decides the teacher's stance.
    hover : float
        Seconds of station keeping in a scene whose rule admits no grasp.
    duration : float, optional
        Seconds after which the recording stops (the flight cut short); the whole flight
        (or ``hover``) when None.
    noise : SensorNoise, optional
    tracker : TrackerConfig, optional
    engine : {"pybullet", "mujoco"}, default="pybullet"
        The scene's physics engine (:data:`scenarios.ENGINES`).

    Returns
    -------
    TrackRecording
    """
    from . import load

    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise ValidationError(f"seed must be an int, got {seed!r}")
    if not (isinstance(hover, (int, float)) and math.isfinite(hover) and hover > 0):
        raise ValidationError(f"hover must be a positive number of seconds, e.g. {HOVER_TIME}, got {hover!r}")
    if duration is not None and not (
        isinstance(duration, (int, float)) and not isinstance(duration, bool) and duration > 0
    ):
        raise ValidationError(f"duration must be a positive number of seconds or None, got {duration!r}")
    with load(scene_scenario(action), seed=int(seed), engine=engine, noise=noise) as scene:
        rec = _Recorder(scene, tracker, None if duration is None else float(duration))
        decision = scene.teacher_decision()
        if decision.chosen is None:
            _hover(scene, rec, float(hover))
        else:
            expert = SceneExpert(scene, np.random.default_rng([int(seed), 17]), decision)
            view = expert.station._view
            expert.station._view = lambda obs: view(rec(obs))  # type: ignore[method-assign]
            try:
                expert.fly_to_stance()
            except _Enough:
                pass
        return rec.recording()


def record_tracks(seeds: Iterable[int], **options: Any) -> TrackRecording:
    """:func:`record_scene_tracks` over ``seeds``, concatenated (``options`` passed on)."""
    return TrackRecording.concatenate(record_scene_tracks(int(s), **options) for s in seeds)


def fit_track_classifier(
    seeds: Iterable[int] | TrackRecording,
    *,
    features: Sequence[str] = ("log_extent",),
    record_options: Mapping[str, Any] | None = None,
    **params: Any,
) -> TrackClassifier:
    """A :class:`~cogskills.execution.TrackClassifier` fitted on the labelled tracks of ``seeds``.

    Parameters
    ----------
    seeds : iterable of int, or TrackRecording
        Development scenes to record (or a recording made already).
    features : sequence of str
        Of :data:`RECORDED_FEATURES`.
    record_options : mapping, optional
        Passed to :func:`record_scene_tracks`.
    **params
        The classifier's other parameters; ``hidden`` defaults to ``"fit"``: the detector
        measures a body's visible part, so each component learns its share of partly hidden
        views (:class:`~cogskills.execution.TrackClassifier`).

    Returns
    -------
    TrackClassifier
        Fitted on every row with a true body (one component per label; rocks and walls
        the obstacle's two).
    """
    rec = seeds if isinstance(seeds, TrackRecording) else record_tracks(seeds, **dict(record_options or {}))
    keep = np.array([v != NO_BODY for v in rec.labels], bool)
    if not keep.any():
        raise ValidationError("seeds gave no track near a true body; record more scenes")
    rec = rec.select(keep)
    sizes = [rec.features[n].shape[1] for n in features if n in rec.features]
    params.setdefault("hidden", "fit")
    return TrackClassifier(features=features, **params).fit(rec.matrix(features), rec.labels, sizes=sizes)


def track_predictions(
    classifier: TrackClassifier, recording: TrackRecording, *, fused: bool = True
) -> tuple[list[str], list[str]]:
    """True and predicted kinds of each labelled track of ``recording`` at its last tick.

    Parameters
    ----------
    classifier : TrackClassifier
    recording : TrackRecording
    fused : bool
        True: the posterior of the track's whole history; False: of its last row alone.

    Returns
    -------
    true, predicted : list of str
        One per track with a true body, in (seed, track id) order.
    """
    x = recording.matrix(classifier.features)
    labels, hist = recording.track_labels(), recording.histories()
    true, pred = [], []
    for key in sorted(labels):
        if labels[key] == NO_BODY:
            continue
        rows = hist[key] if fused else hist[key][-1:]
        true.append("obstacle" if labels[key] in OBSTACLE_LABELS else labels[key])
        pred.append(classifier.predict(x[rows]))
    return true, pred
