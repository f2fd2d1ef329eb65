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

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from cogskills.execution.robot import Detection
from cogskills.geometry import matrix_to_euler

from ._detector import _MIN_EXTENT, Camera, CameraDetection, TargetDetector, _Sighting
from .sensors import SensorNoise

__all__ = ["SceneDetector", "WatchedBody", "occlusion_rays", "sample_points", "visible_extent"]

#: sample-point grid per body (along x, y, z of its frame)
_GRID = (4, 4, 3)
#: fraction of the half-extents the grid spans (a cylinder's points within that fraction of its radius)
_GRID_SCALE = 0.9
#: a hull's points lie within this fraction of its ellipsoid (its lumps reach 8 % in and out)
_HULL_SCALE = 0.8
#: rays per ``rayTestBatch`` call (PyBullet's ``MAX_RAY_INTERSECTION_BATCH_SIZE``)
_MAX_BATCH = 16384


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
    z = points[:, 2]
    height = float(z.max() - z.min())
    xy = points[:, :2] - points[:, :2].mean(axis=0)
    if len(points) < 2:
        return np.array([height, 0.0])
    # the principal axis of the 2 x 2 scatter in closed form (its larger eigenvector: what an SVD
    # of the points gives, at a fraction of the cost; every capture of every body comes here)
    sxx, syy, sxy = float(xy[:, 0] @ xy[:, 0]), float(xy[:, 1] @ xy[:, 1]), float(xy[:, 0] @ xy[:, 1])
    a = 0.5 * math.atan2(2.0 * sxy, sxx - syy)
    along = xy @ np.array([math.cos(a), math.sin(a)])
    return np.array([height, float(along.max() - along.min())])


def occlusion_rays(
    origin: NDArray[np.float64], pts: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The occlusion rays from ``origin (3,)`` to each of ``pts (k, 3)``: their ends ``(k, 3)``, 5 cm
    past the points (a ray meets the surface before its target point), and the points' distances ``(k,)``, m."""
    d = pts - origin
    dist = np.linalg.norm(d, axis=1)
    ends = origin + d * ((dist + 0.05) / np.maximum(dist, 1e-9))[:, None]
    return ends, dist


class _BodyDetector(TargetDetector):
    """The single-target model on one body, its extent from the seen surface points.

    The body's occlusion rays may be cast beforehand, with every other body's in one batch
    (:meth:`SceneDetector.capture` hands them in, per camera, through :meth:`take_cast`);
    without them :meth:`_line_of_sight` casts its own.  A static body (mass 0: PyBullet never
    moves it) has its pose and true extent read once.
    """

    def __init__(self, client: Any, noise: SensorNoise, rng: np.random.Generator, cameras: tuple[Camera, ...]) -> None:
        super().__init__(client, noise, rng, cameras)
        self._hits: list[NDArray[np.float64]] = []
        self._cast: dict[str, tuple[bool, NDArray[np.float64]]] = {}
        self._camera: str | None = None
        self.static = False
        self._static_pose: tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]] | None = None
        self._static_extent: NDArray[np.float64] | None = None

    def watch(self, body: WatchedBody) -> None:
        """Track ``body`` (its sample points from :func:`sample_points`)."""
        self.set_target(body.body, -1, np.zeros(3), sample_points(body), None, float(max(body.size)))
        self.static = float(self.pb.getDynamicsInfo(body.body, -1)[0]) == 0.0
        self._static_pose = self._static_extent = None

    def target_pose(self) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """The body's true position (3,), rotation (3, 3) and sample points in the world (k, 3)."""
        if self._static_pose is not None:
            return self._static_pose
        pos, orn = self.pb.getBasePositionAndOrientation(self.body)
        p = np.asarray(pos, float)
        rot = np.asarray(self.pb.getMatrixFromQuaternion(orn), float).reshape(3, 3)
        out = (p, rot, p + self.points @ rot.T)  # the points as TargetDetector.capture places them
        if self.static:
            self._static_pose = out
        return out

    def true_extent(self) -> NDArray[np.float64] | None:
        if not self.static:
            return super().true_extent()
        if self._static_extent is None:
            self._static_extent = super().true_extent()
        return None if self._static_extent is None else self._static_extent.copy()

    def take_cast(self, camera: str, hits: Sequence[Any], dist: NDArray[np.float64]) -> None:
        """The rays' results for ``camera`` at the coming capture (``hits`` as ``rayTestBatch``
        returns them, ``dist (k,)`` the sample points' distances)."""
        self._cast[camera] = self._read_hits(hits, dist)

    def capture(
        self,
        t: float,
        truth: dict[str, tuple[NDArray[np.float64], NDArray[np.float64]]],
        estimate: dict[str, tuple[NDArray[np.float64], NDArray[np.float64]]],
        target: tuple[NDArray[np.float64], NDArray[np.float64]],
    ) -> CameraDetection | None:
        self._hits = []
        try:
            return super().capture(t, truth, estimate, target)
        finally:
            self._cast.clear()

    def _sight(
        self,
        cam: Camera,
        truth: dict[str, tuple[NDArray[np.float64], NDArray[np.float64]]],
        estimate: dict[str, tuple[NDArray[np.float64], NDArray[np.float64]]],
        target: tuple[NDArray[np.float64], NDArray[np.float64]],
        pts: NDArray[np.float64],
    ) -> _Sighting | None:
        self._camera = cam.name  # whose rays _line_of_sight reads
        return super()._sight(cam, truth, estimate, target, pts)

    def _read_hits(self, hits: Sequence[Any], dist: NDArray[np.float64]) -> tuple[bool, NDArray[np.float64]]:
        """Visibility and the surface points the rays met on the body ``(m, 3)`` (self-occluded ones too).

        A point is seen when its ray first meets the body no nearer than ``0.5 size + 2 cm`` short
        of it, occluded when the ray first meets another body short of it (1 cm slack); the body is
        visible with at least one seen point and a fraction ``min_visible`` of the seen or occluded.
        """
        ids_, _, frac, met_, _ = zip(*hits)
        ids = np.array(ids_)
        hit_d = np.array(frac) * (dist + 0.05)
        mine = ids == self.body
        n_seen = int(np.count_nonzero(mine & (hit_d >= dist - (0.5 * self.size + 0.02))))
        n_occ = int(np.count_nonzero(~mine & (ids >= 0) & (hit_d < dist + 0.01)))
        visible = n_seen >= 1 and n_seen >= self.noise.min_visible * (n_seen + n_occ)
        met = np.array(met_, dtype=np.float64)[mine]
        return visible, met

    def _line_of_sight(self, origin: NDArray[np.float64], pts: NDArray[np.float64]) -> bool:
        cast = self._cast.pop(self._camera, None) if self._camera is not None else None
        if cast is None:
            ends, dist = occlusion_rays(origin, pts)
            cast = self._read_hits(self.pb.rayTestBatch([origin.tolist()] * len(pts), ends.tolist()), dist)
        visible, met = cast
        if visible:
            self._hits.append(met)
        return visible

    def _fuse(self, t: float, seen: list[_Sighting], true_ext: NDArray[np.float64]) -> CameraDetection:
        ext = visible_extent(np.concatenate(self._hits) if self._hits else np.zeros((0, 3)))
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
        self.cameras = tuple(cameras)
        self._detectors = []
        for k, w in enumerate(self.bodies):
            det = _BodyDetector(client, noise, np.random.default_rng([int(seed), 61, k]), self.cameras)
            det.watch(w)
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
        :meth:`TargetDetector.capture`); returns how many were seen.

        The occlusion rays of every due body in a camera's field of view are cast in one
        ``rayTestBatch`` (each ray's first hit does not depend on the others in the batch);
        each body then draws its noise from its own stream as it would alone.
        """
        due = [(det, det.target_pose()) for det in self._detectors if det.due(t)]
        if not due:
            return 0
        self._cast_rays(due, truth)
        n = 0
        for det, (pos, rot, _) in due:
            n += det.capture(t, truth, estimate, (pos, rot)) is not None
        return n

    def _cast_rays(
        self,
        due: list[tuple[_BodyDetector, tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]]],
        truth: dict[str, tuple[NDArray[np.float64], NDArray[np.float64]]],
    ) -> None:
        """Cast, in one batch, the rays of each due body from each camera that has it in view
        (the camera's true pose and the view test as :meth:`TargetDetector._sight` takes them)."""
        frm: list[list[float]] = []
        to: list[list[float]] = []
        runs: list[tuple[_BodyDetector, str, NDArray[np.float64]]] = []
        for cam in self.cameras:
            m, rm = np.asarray(cam.mount, float), np.asarray(cam.rotation, float)
            p_par, r_par = truth[cam.parent]
            p_c, r_c = p_par + r_par @ m, r_par @ rm
            origin = p_c.tolist()
            for det, (p_t, _, pts) in due:
                if not det._in_view(cam, r_c.T @ (p_t - p_c)):
                    continue
                e, dist = occlusion_rays(p_c, pts)
                frm += [origin] * len(e)
                to += e.tolist()
                runs.append((det, cam.name, dist))
        if not runs:
            return
        hits: list[Any] = []
        for i in range(0, len(frm), _MAX_BATCH):  # PyBullet's limit per call
            hits.extend(self.pb.rayTestBatch(frm[i : i + _MAX_BATCH], to[i : i + _MAX_BATCH]))
        i = 0
        for det, camera, dist in runs:
            det.take_cast(camera, hits[i : i + len(dist)], dist)
            i += len(dist)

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
