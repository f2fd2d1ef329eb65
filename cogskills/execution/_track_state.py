"""The state of the open scene's tracks: the tracker's settings and one track.

:class:`TrackerConfig` holds the settings of the
:class:`~cogskills.execution.MultiTargetTracker` (its noise model, gates, M of N
birth, death and extent window); :class:`Track` one tracked object's filtered
(x, y, z, yaw), its hits and the median of its measured sizes.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.stats import chi2

from ..validation import ValidationError, check_positive
from .robot import Detection

__all__ = ["Track", "TrackerConfig"]

#: the tracked components of a detection's (x, y, z, roll, pitch, yaw) pose and covariance
_AXES = np.array([0, 1, 2, 5])
#: the statuses a track moves through
TENTATIVE, CONFIRMED = "tentative", "confirmed"


def _check_int(name: str, value: object, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
        raise ValidationError(f"{name} must be an int >= {low}, got {value!r}")
    return int(value)


@dataclass(frozen=True)
class TrackerConfig:
    """Settings of the :class:`MultiTargetTracker` (validated on construction).

    Attributes
    ----------
    position_std : float, default 0.05
        Standard deviation of one detection's position error per axis, m, used when the
        detection carries no covariance (the :class:`~cogskills.execution.TargetFilter`'s).
    yaw_std : float, default 0.2
        Standard deviation of one detection's yaw error, rad, likewise: a camera's orientation
        error grows as the object shrinks, :math:`\\sqrt 2 \\rho (\\sigma + |b|) / size`
        (docs/scenarios.md), 0.15 rad for a 10 cm object seen with a 4 cm position error
        (ρ = 0.25); at 0.05 true detections fell outside the gate (docs/tracks.md, "Measured").
    process_std : float, default 0.005
        Density of the tracks' position random walk, m s^-1/2: a still object's estimate
        stays open to a slow drift (0.5 cm after 1 s).
    yaw_rate_std : float, default 0.05
        Density of the yaw's random walk, rad s^-1/2.
    gate_probability : float, default 0.999
        Probability mass of the chi-square gate (4 degrees of freedom): a detection of the
        track itself falls outside it once in a thousand.
    confirm_hits, confirm_scans : int, default 3, 5
        A tentative track is confirmed with ``confirm_hits`` hits in its first
        ``confirm_scans`` scans (M of N), and deleted once it can no longer reach them.
    max_unseen : float, default 2.0
        A track without a hit for longer than this is deleted, s (ten detections of a
        5 Hz detector).
    extent_window : int, default 15
        Newest measured extents per track the median is taken over.
    merge_probability : float, default 0.99
        Probability mass of the chi-square gate (4 degrees of freedom) within which two
        tracks not hit in one scan lately are merged; below ``gate_probability``.
    """

    position_std: float = 0.05
    yaw_std: float = 0.2
    process_std: float = 0.005
    yaw_rate_std: float = 0.05
    gate_probability: float = 0.999
    confirm_hits: int = 3
    confirm_scans: int = 5
    max_unseen: float = 2.0
    extent_window: int = 15
    merge_probability: float = 0.99

    def __post_init__(self) -> None:
        for name in ("position_std", "yaw_std", "max_unseen"):
            check_positive(name, getattr(self, name))
        for name in ("process_std", "yaw_rate_std"):
            check_positive(name, getattr(self, name), strict=False)
        for name, example in (("gate_probability", 0.999), ("merge_probability", 0.99)):
            p = getattr(self, name)
            if isinstance(p, bool) or not isinstance(p, (int, float)) or not 0.0 < p < 1.0:
                raise ValidationError(f"{name} must be in (0, 1), e.g. {example}, got {p!r}")
        if self.merge_probability >= self.gate_probability:
            raise ValidationError(
                f"merge_probability must be below gate_probability ({self.gate_probability}), got "
                f"{self.merge_probability}; else a detection just gated out is merged back"
            )
        hits = _check_int("confirm_hits", self.confirm_hits, 1)
        scans = _check_int("confirm_scans", self.confirm_scans, 1)
        if scans < hits:
            raise ValidationError(
                f"confirm_scans must be >= confirm_hits ({hits}), got {scans}; a track needs room for its hits"
            )
        _check_int("extent_window", self.extent_window, 1)

    @property
    def gate(self) -> float:
        """The gate on the squared Mahalanobis distance: the ``gate_probability`` quantile of
        :math:`\\chi^2_4` (18.47 for 0.999)."""
        return float(chi2.ppf(self.gate_probability, df=len(_AXES)))

    @property
    def merge_gate(self) -> float:
        """The merge gate on the squared Mahalanobis distance between two tracks: the
        ``merge_probability`` quantile of :math:`\\chi^2_4` (13.28 for 0.99)."""
        return float(chi2.ppf(self.merge_probability, df=len(_AXES)))

    def measurement_cov(self, det: Detection) -> NDArray[np.float64]:
        """The (4, 4) covariance of ``det``'s (x, y, z, yaw): its own when it has a finite,
        symmetric positive definite (6, 6) one, else the configured standard deviations."""
        cov = det.covariance
        if cov is not None:
            c = np.asarray(cov, float)
            if c.shape == (6, 6) and np.all(np.isfinite(c)):
                r: NDArray[np.float64] = c[np.ix_(_AXES, _AXES)]
                r = 0.5 * (r + r.T)
                try:
                    np.linalg.cholesky(r)
                    return r
                except np.linalg.LinAlgError:
                    pass
        return np.diag([self.position_std**2] * 3 + [self.yaw_std**2])

    def process_cov(self) -> NDArray[np.float64]:
        """The (4, 4) process noise covariance per second."""
        return np.diag([self.process_std**2] * 3 + [self.yaw_rate_std**2])


class Track:
    """One tracked object: its filtered state, its hits and its measured size.

    Owned by a :class:`MultiTargetTracker`, which updates it; read its properties.

    Attributes
    ----------
    id : int
        Identity, unique within the tracker (increasing from 1 in birth order).
    status : str
        ``"tentative"`` until confirmed (M of N hits), then ``"confirmed"``.
    born : float
        Capture time of the detection the track was born from, s.
    last_seen : float
        Capture time of its newest hit, s.
    hits, scans : int
        Detections fused, and scans since its birth (the birth's included).
    """

    __slots__ = ("id", "status", "born", "last_seen", "hits", "scans", "_x", "_P", "_extents", "_apart")

    def __init__(
        self, track_id: int, z: NDArray[np.float64], R: NDArray[np.float64], stamp: float, window: int
    ) -> None:
        self.id = track_id
        self.status = TENTATIVE
        self.born = self.last_seen = stamp
        self.hits = self.scans = 1
        self._x = np.array(z, float)  # (4,): x, y, z, yaw at last_seen
        self._P = np.array(R, float)  # (4, 4)
        self._extents: deque[NDArray[np.float64]] = deque(maxlen=window)
        self._apart: dict[int, int] = {}  # live track id -> the last scan both were hit in

    @property
    def confirmed(self) -> bool:
        """True once the track has its M of N hits."""
        return self.status == CONFIRMED

    @property
    def state(self) -> NDArray[np.float64]:
        """Filtered (x, y, z, yaw), shape (4,), m and rad (a copy)."""
        return self._x.copy()

    @property
    def pos(self) -> NDArray[np.float64]:
        """Filtered position, shape (3,), m (world frame)."""
        return self._x[:3].copy()

    @property
    def yaw(self) -> float:
        """Filtered yaw, rad, in [-pi, pi]."""
        return float(self._x[3])

    @property
    def covariance(self) -> NDArray[np.float64]:
        """Covariance (4, 4) of :attr:`state` at :attr:`last_seen`."""
        return self._P.copy()

    def position_std_now(self, t: float, config: TrackerConfig) -> NDArray[np.float64]:
        """Standard deviation (3,) of the position at time ``t`` (the random walk's growth since
        :attr:`last_seen` added), m.  O(1)."""
        dt = max(float(t) - self.last_seen, 0.0)
        out: NDArray[np.float64] = np.sqrt(np.diag(self._P)[:3] + config.process_std**2 * dt)
        return out

    @property
    def extent(self) -> NDArray[np.float64] | None:
        """Median of the newest measured extents of its hits (e.g. height and longer side, m),
        None when none was measured.  O(K) for K = ``extent_window``."""
        if not self._extents:
            return None
        out: NDArray[np.float64] = np.median(np.stack(self._extents), axis=0)
        return out

    @property
    def n_extents(self) -> int:
        """Measured extents the median is taken over."""
        return len(self._extents)

    def _fold_extent(self, ext: object) -> None:
        if ext is None:
            return
        e = np.asarray(ext, float).reshape(-1)
        if e.size == 0 or not np.all(np.isfinite(e)):
            return
        if self._extents and self._extents[0].shape != e.shape:
            self._extents.clear()  # another kind of measurement: start again
        self._extents.append(e)

    def __repr__(self) -> str:
        x, y, z, yaw = self._x
        return f"Track(id={self.id}, {self.status}, pos=({x:.3f}, {y:.3f}, {z:.3f}), yaw={yaw:.3f}, hits={self.hits})"
