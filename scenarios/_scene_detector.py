"""Detections of every visible body of an open scene, without identities.

:class:`SceneDetector` watches a set of bodies (objects and obstacles) with the
robot's cameras.  Per body it runs the single-target model of
:class:`scenarios._detector.TargetDetector` (field of view, range, rate,
latency, occlusion by ray casts, range- and angle-dependent error, slowly
varying bias, outliers), each body with a random stream of its own, so adding
or removing a body shifts no other body's draws.  Two things differ:

* the extent (height, longer horizontal side) is measured from the *visible*
  part: the points where the occlusion rays meet the body's surface (the seen
  sample points), not its true bounding box; a body half hidden behind a rock
  measures smaller;
* what reaches the robot carries no identity: :meth:`SceneDetector.poll`
  returns the detections sorted by their measured distance from the camera's
  estimated position, with a ``new`` flag per detection (True the first time
  it is reported) and nothing that says which body it came from.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from cogskills.execution.robot import Detection
from cogskills.geometry import matrix_to_euler

from ._detector import _MIN_EXTENT, Camera, CameraDetection, TargetDetector, _Sighting
from .sensors import SensorNoise

__all__ = ["SceneDetector", "WatchedBody", "sample_points", "visible_extent"]

#: sample-point grid per body (along x, y, z of its frame)
_GRID = (4, 4, 3)
#: fraction of the half-extents the grid spans (a cylinder's points within that fraction of its radius)
_GRID_SCALE = 0.9
#: a hull's points lie within this fraction of its ellipsoid (its lumps reach 8 % in and out)
_HULL_SCALE = 0.8


@dataclass(frozen=True)
class WatchedBody:
    """A body the scene's cameras may see: its PyBullet id, ``shape`` (``box``, ``cylinder``,
    ``hull``), ``size (3,)`` of its frame's box (m) and the height ``base`` of its frame's origin
    above its lowest point (m)."""

    body: int
    shape: str
    size: tuple[float, float, float]
    base: float


def sample_points(watched: WatchedBody) -> NDArray[np.float64]:
    """Occlusion-ray targets (k, 3) inside ``watched``, its frame: a grid over its box, each point
    pulled inside the shape (a cylinder's radius, a hull's inscribed ellipsoid) so that the rays
    meet the surface near its outline."""
    sx, sy, sz = watched.size
    half = np.array([sx, sy, sz]) / 2
    zc = sz / 2 - watched.base  # the box's centre above the frame's origin
    axes = [np.linspace(-_GRID_SCALE * h, _GRID_SCALE * h, n) for h, n in zip(half, _GRID)]
    gx, gy, gz = np.meshgrid(*axes, indexing="ij")
    local = np.stack([gx.ravel(), gy.ravel(), gz.ravel()], axis=1)
    if watched.shape == "cylinder":
        r = np.linalg.norm(local[:, :2] / half[:2], axis=1)
        local[:, :2] *= np.minimum(1.0, _GRID_SCALE / np.maximum(r, 1e-9))[:, None]
    elif watched.shape == "hull":
        r = np.linalg.norm(local / half, axis=1)
        local *= np.minimum(1.0, _HULL_SCALE / np.maximum(r, 1e-9))[:, None]
    pts: NDArray[np.float64] = local + np.array([0.0, 0.0, zc])
    return pts


def visible_extent(points: NDArray[np.float64]) -> NDArray[np.float64] | None:
    """Height and longer horizontal side (2,) of the seen surface ``points (k, 3)``, m (None: none).

    The height is the vertical spread; the side the spread along the points' principal
    horizontal axis.
    """
    if len(points) == 0:
        return None
    height = float(np.ptp(points[:, 2]))
    xy = points[:, :2] - points[:, :2].mean(axis=0)
    if len(points) < 2:
        return np.array([height, 0.0])
    _, _, vt = np.linalg.svd(xy, full_matrices=False)
    along = xy @ vt[0]
    return np.array([height, float(np.ptp(along))])


class _BodyDetector(TargetDetector):
    """The single-target model on one body, its extent from the seen surface points."""

    def capture(
        self,
        t: float,
        truth: dict[str, tuple[NDArray[np.float64], NDArray[np.float64]]],
        estimate: dict[str, tuple[NDArray[np.float64], NDArray[np.float64]]],
        target: tuple[NDArray[np.float64], NDArray[np.float64]],
    ) -> CameraDetection | None:
        self._hits: list[NDArray[np.float64]] = []
        return super().capture(t, truth, estimate, target)

    def _line_of_sight(self, origin: NDArray[np.float64], pts: NDArray[np.float64]) -> bool:
        d = pts - origin
        dist = np.linalg.norm(d, axis=1)
        ends = origin + d * ((dist + 0.05) / np.maximum(dist, 1e-9))[:, None]
        hits = self.pb.rayTestBatch([origin.tolist()] * len(pts), ends.tolist())
        tol = 0.5 * self.size + 0.02
        n_seen = n_occ = 0
        seen: list[NDArray[np.float64]] = []
        for h, di in zip(hits, dist):
            if h[0] < 0:
                continue
            hit_d = h[2] * (di + 0.05)
            if h[0] == self.body:
                seen.append(np.asarray(h[3], float))
                if hit_d >= di - tol:
                    n_seen += 1
            elif hit_d < di + 0.01:
                n_occ += 1
        visible = n_seen >= 1 and n_seen >= self.noise.min_visible * (n_seen + n_occ)
        if visible:
            self._hits.extend(seen)
        return visible

    def _fuse(self, t: float, seen: list[_Sighting], true_ext: NDArray[np.float64]) -> CameraDetection:
        ext = visible_extent(np.array(self._hits).reshape(-1, 3))
        return super()._fuse(t, seen, true_ext if ext is None else np.maximum(ext, _MIN_EXTENT))


class SceneDetector:
    """Anonymous detections of a set of bodies by a robot's cameras (see the module docstring).

    Parameters
    ----------
    client : scenarios._bullet.BulletClient
    noise : SensorNoise
    seed : int
        Body ``k``'s stream is ``numpy.random.default_rng([seed, 61, k])``.
    cameras : tuple of Camera
    bodies : sequence of WatchedBody
    """

    def __init__(
        self, client: Any, noise: SensorNoise, seed: int, cameras: tuple[Camera, ...], bodies: Sequence[WatchedBody]
    ) -> None:
        self.pb = client
        self.noise = noise
        self.bodies = tuple(bodies)
        self._detectors = []
        for k, w in enumerate(self.bodies):
            det = _BodyDetector(client, noise, np.random.default_rng([int(seed), 61, k]), cameras)
            det.set_target(w.body, -1, np.zeros(3), sample_points(w), None, float(max(w.size)))
            self._detectors.append(det)
        self._reported = [-1] * len(self.bodies)

    def due(self, t: float) -> bool:
        """Is a capture due at ``t`` for any body?"""
        return any(d.due(t) for d in self._detectors)

    def request(self) -> None:
        """Capture every body again at the next control period."""
        for d in self._detectors:
            d.request()

    def scheduled(self, t: float) -> None:
        """Take the next captures at ``t``."""
        for d in self._detectors:
            d.scheduled(t)

    def capture(
        self,
        t: float,
        truth: dict[str, tuple[NDArray[np.float64], NDArray[np.float64]]],
        estimate: dict[str, tuple[NDArray[np.float64], NDArray[np.float64]]],
    ) -> int:
        """Capture every due body at ``t`` (``truth`` / ``estimate`` as for
        :meth:`TargetDetector.capture`); returns how many were seen."""
        n = 0
        for w, det in zip(self.bodies, self._detectors):
            if not det.due(t):
                continue
            pos, orn = self.pb.getBasePositionAndOrientation(w.body)
            rot = np.asarray(self.pb.getMatrixFromQuaternion(orn), float).reshape(3, 3)
            n += det.capture(t, truth, estimate, (np.asarray(pos, float), rot)) is not None
        return n

    def poll(self, t: float, origin: NDArray[np.float64]) -> list[tuple[CameraDetection, bool]]:
        """Every detection arrived by ``t`` and not timed out, with its ``new`` flag, sorted by
        distance from ``origin (3,)`` (the robot's estimate of its position): no body order."""
        out = []
        for k, det in enumerate(self._detectors):
            cd = det.poll(t)
            if cd is None:
                continue
            out.append((cd, cd.ident != self._reported[k]))
            self._reported[k] = cd.ident
        out.sort(key=lambda item: (float(np.linalg.norm(item[0].pose[:3] - origin)), item[0].stamp))
        return out

    def truth(self, t: float, origin: NDArray[np.float64]) -> tuple[Detection, ...]:
        """Every body's true pose and extent at ``t``, nearest ``origin (3,)`` first: the
        privileged mode's detections (unit tests and ablations only)."""
        out = []
        for w, det in zip(self.bodies, self._detectors):
            p, orn = self.pb.getBasePositionAndOrientation(w.body)
            rot = np.asarray(self.pb.getMatrixFromQuaternion(orn), float).reshape(3, 3)
            pose = np.array([*p, *matrix_to_euler(rot)])
            pose.setflags(write=False)
            out.append(Detection(t, pose, det.true_extent()))
        out.sort(key=lambda d: float(np.linalg.norm(d.pose[:3] - origin)))
        return tuple(out)
