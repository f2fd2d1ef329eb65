r"""What a track is: range-invariant features, the object evidence they give, the goal's track.

A :class:`~cogskills.execution.Track` of the
:class:`~cogskills.execution.MultiTargetTracker` is anonymous: the robot tells
its tracks apart by what it measures of them, never by the scene's truth.

* :func:`track_features`: the features of one track that do not depend on how
  far the robot is from it: the median measured size (``"extent"``, height and
  longer horizontal side, m: the detector measures it in metres), the height of
  the track above the seabed when the robot knows the seabed's height from its
  own sensing (``"seabed_height"``) and the height of its top (``"top_height"``),
  the logarithms of the measured size (``"log_extent"``: the kinds' sizes differ by
  factors, and a Gaussian over the logarithms is one over the ratio height /
  side too), and the laser profile divided by the range to the track
  (``"laser_per_range"``), the scan's shape with its scale taken out;
* :func:`track_evidence`: of those, the ones the interpretation network's object
  variable reads (an evidence of the network of the same name and size, with
  ``object`` among its parents, e.g. the campaign networks' ``"extent"``, whose
  likelihood is Gaussian given the object): the evidence dict
  :meth:`~cogskills.interpretation.InterpretationNetwork.query` takes;
* :func:`select_track`: given each track's object posterior, the track of the
  mission's goal object: the one of highest :math:`P(o_{goal} \mid e_{track})`
  among those where the goal object is clearly the most probable
  (:class:`TrackSelection`), or none.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..validation import ValidationError
from ._track_state import Track
from .robot import Observation

__all__ = ["LOG_EXTENT_FLOOR", "TRACK_FEATURES", "TrackSelection", "select_track", "track_evidence", "track_features"]

#: the features :func:`track_features` may return
TRACK_FEATURES = ("extent", "log_extent", "seabed_height", "top_height", "laser_per_range")
#: the smallest measured size whose logarithm ``"log_extent"`` takes, m (the detector's floor is 5 mm)
LOG_EXTENT_FLOOR = 1e-3


def track_features(track: Track, obs: Observation, *, seabed_z: float | None = None) -> dict[str, NDArray[np.float64]]:
    """The range-invariant classification features of one track.

    Parameters
    ----------
    track : Track
        A track of the :class:`~cogskills.execution.MultiTargetTracker`.
    obs : Observation
        This tick's observation (the vehicle's navigation estimate and the laser).
    seabed_z : float, optional
        The seabed's height below the track (world frame, m) as the robot senses it (e.g. its
        depth minus a DVL altitude); without it ``"seabed_height"`` is left out.

    Returns
    -------
    dict of str to ndarray
        ``"extent"`` (2,): the track's median measured height and longer horizontal side, m
        (NaN when its detections measured none); ``"log_extent"`` (2,): their natural
        logarithms (each size floored at :data:`LOG_EXTENT_FLOOR`; NaN likewise);
        ``"seabed_height"`` (1,): the track's height above the seabed, m, and
        ``"top_height"`` (1,): that of its top, the height plus half the measured height
        (NaN without a measured extent), m (both only with ``seabed_z``); ``"laser_per_range"`` (b,):
        the laser's ranges over the distance from the vehicle to the track (only when
        ``obs`` carries a finite scan and the track is not at the vehicle).

    Examples
    --------
    >>> import numpy as np
    >>> from cogskills.execution import Detection, MultiTargetTracker, Observation, track_features
    >>> z = np.zeros(6)
    >>> det = Detection(0.0, np.array([2.0, 0, -4.8, 0, 0, 0]), extent=np.array([0.2, 0.3]))
    >>> obs = Observation(0.1, z, z, z[:4], z[:4], z, z, laser=np.full(4, 1.0), detections=(det,))
    >>> tracker = MultiTargetTracker()
    >>> _ = tracker.update(obs)
    >>> f = track_features(tracker.tracks[0], obs, seabed_z=-4.9)
    >>> f["extent"], np.round(f["seabed_height"], 3), np.round(f["laser_per_range"][:2], 3)
    (array([0.2, 0.3]), array([0.1]), array([0.192, 0.192]))
    >>> np.round(f["log_extent"], 3), np.round(f["top_height"], 3)
    (array([-1.609, -1.204]), array([0.2]))
    """
    out: dict[str, NDArray[np.float64]] = {}
    ext = track.extent
    e = np.full(2, np.nan) if ext is None else np.asarray(ext, float).reshape(-1)
    out["extent"] = e.copy() if e.shape == (2,) else np.full(2, np.nan)
    out["log_extent"] = np.log(np.maximum(out["extent"], LOG_EXTENT_FLOOR))
    pos = track.pos
    if seabed_z is not None:
        sz = float(seabed_z)
        if not math.isfinite(sz):
            raise ValidationError(f"seabed_z must be finite (the seabed's height, m) or None, got {seabed_z!r}")
        out["seabed_height"] = np.array([pos[2] - sz])
        out["top_height"] = out["seabed_height"] + out["extent"][0] / 2
    if obs.laser is not None:
        scan = np.asarray(obs.laser, float).reshape(-1)
        r = float(np.linalg.norm(pos - np.asarray(obs.vehicle_pose, float)[:3]))
        if scan.size and np.all(np.isfinite(scan)) and r > 0.0:
            out["laser_per_range"] = scan / r
    return out


def track_evidence(
    track: Track,
    network: Any,
    obs: Observation,
    *,
    seabed_z: float | None = None,
    given: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """The evidence a track gives the network's object variable, as a query's evidence dict.

    Parameters
    ----------
    track : Track
    network : InterpretationNetwork
        A fitted network (its ``likelihoods_``: each evidence's parents and size).
    obs : Observation
        This tick's observation.
    seabed_z : float, optional
        As for :func:`track_features`.
    given : mapping, optional
        Further evidence to add (e.g. ``{"action": "pick"}``).

    Returns
    -------
    dict
        ``given`` plus every feature of :func:`track_features` that the network has as an
        evidence of the same size with ``object`` among its parents, when finite (a feature
        missing is marginalised).

    Examples
    --------
    >>> # the object posterior of a track, for select_track:
    >>> # lambda tr: net.query(track_evidence(tr, net, obs, given={"action": "pick"})).posteriors["object"]
    """
    liks = getattr(network, "likelihoods_", None)
    if liks is None:
        raise ValidationError("network must be a fitted InterpretationNetwork (it has no likelihoods_); fit it first")
    ev: dict[str, Any] = dict(given or {})
    for name, v in track_features(track, obs, seabed_z=seabed_z).items():
        g = liks.get(name)
        if g is not None and "object" in g.parents and v.size == g.dim and np.all(np.isfinite(v)):
            ev[name] = v
    return ev


@dataclass(frozen=True)
class TrackSelection:
    """When a track is taken for the goal object (validated on construction).

    Attributes
    ----------
    min_probability : float, default 0.9
        :math:`P(o_{goal} \\mid e_{track})` a track needs (``ExecutorConfig.object_confidence``).
    margin : float, default 0.2
        Lead of the goal object over the track's most probable other object
        (``ExecutorConfig.reprobe_margin``); it binds when ``min_probability`` is below
        ``(1 + margin) / 2``.
    confirmed_only : bool, default True
        Only confirmed tracks are candidates (a tentative one may be an outlier).
    """

    min_probability: float = 0.9
    margin: float = 0.2
    confirmed_only: bool = True

    def __post_init__(self) -> None:
        p = self.min_probability
        if isinstance(p, bool) or not isinstance(p, (int, float)) or not 0.0 < p <= 1.0:
            raise ValidationError(f"min_probability must be in (0, 1], e.g. 0.9, got {p!r}")
        m = self.margin
        if isinstance(m, bool) or not isinstance(m, (int, float)) or not 0.0 <= m < 1.0:
            raise ValidationError(f"margin must be in [0, 1), e.g. 0.2, got {m!r}")
        if not isinstance(self.confirmed_only, bool):
            raise ValidationError(f"confirmed_only must be True or False, got {self.confirmed_only!r}")


def select_track(
    tracks: Iterable[Track],
    posterior_fn: Callable[[Track], Mapping[str, float]],
    goal_object: str,
    config: TrackSelection | None = None,
) -> Track | None:
    """The track of the goal object: the candidate of highest P(goal), or None.

    Parameters
    ----------
    tracks : iterable of Track
        The tracker's tracks.
    posterior_fn : callable Track -> mapping of str to float
        Each track's object posterior (e.g. the network queried with :func:`track_evidence`).
    goal_object : str
        The mission's object.
    config : TrackSelection, optional
        The thresholds (the defaults when None).

    Returns
    -------
    Track or None
        Among the candidates (confirmed ones only, unless ``config.confirmed_only`` is
        False) whose P(goal) is at least ``min_probability`` and leads every other object
        of its posterior by ``margin``, the one of highest P(goal) (the older track on a
        tie); None when no track qualifies.  O(number of tracks) calls of ``posterior_fn``.

    Examples
    --------
    >>> import numpy as np
    >>> from cogskills.execution import Detection, MultiTargetTracker, Observation, select_track
    >>> z = np.zeros(6)
    >>> tracker = MultiTargetTracker()
    >>> for k in range(3):
    ...     dets = (Detection(k, np.array([1.0, 0, -5, 0, 0, 0])), Detection(k, np.array([0, 2.0, -5, 0, 0, 0])))
    ...     _ = tracker.update(Observation(k, z, z, z[:4], z[:4], z, z, detections=dets))
    >>> post = {1: {"box": 0.3, "stone": 0.7}, 2: {"box": 0.95, "stone": 0.05}}
    >>> select_track(tracker.tracks, lambda tr: post[tr.id], "box").id
    2
    >>> select_track(tracker.tracks, lambda tr: post[tr.id], "vessel") is None
    True
    """
    cfg = TrackSelection() if config is None else config
    if not isinstance(cfg, TrackSelection):
        raise ValidationError(f"config must be a TrackSelection, got {type(cfg).__name__}")
    best: tuple[float, int, Track] | None = None
    for tr in tracks:
        if cfg.confirmed_only and not tr.confirmed:
            continue
        post = posterior_fn(tr)
        p = float(post.get(goal_object, 0.0))
        rival = max((float(v) for k, v in post.items() if k != goal_object), default=0.0)
        if not (p >= cfg.min_probability and p - rival >= cfg.margin):
            continue
        if best is None or p > best[0] or (p == best[0] and tr.id < best[1]):
            best = (p, tr.id, tr)
    return None if best is None else best[2]
