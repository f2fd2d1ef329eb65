r"""The target detector: underwater cameras with a field of view, a range, a rate, latency and occlusion.

A camera *sees* the target when the target's centre is inside its field of
view and range and enough of a few sample points of the target are in
line of sight: a ray is cast (``rayTestBatch``, no rendering) from the
camera's true mount to each point; a point is *seen* when the first body
the ray meets is the target itself near that point, *occluded* when it is
something else (the arm, the gripper, another object), and *self-occluded*
when it is the target's own nearer side.  The target is detected when at
least one point is seen and the seen points are at least a fraction
``min_visible`` of those seen or occluded.

Each detection of one camera has a position error drawn afresh,
:math:`\sigma(\alpha, r)\,n` with :math:`\sigma = \sigma_0 + k_\alpha|\alpha| + k_r r`,
plus a slowly varying bias (an Ornstein-Uhlenbeck process per camera, time
constant ``target_bias_tau``) and, for a fraction ``outlier_rate`` of the
detections, a gross error.  :math:`\alpha` is the angle between the line of
sight and the target's normal when the target has one (a panel), else the
angle off the optical axis (flat-port refraction and lens distortion grow
with it).  The orientation error is the one a pose fitted to two points
``size`` apart would have when their image-plane error is a fraction
``target_lateral_ratio`` of the position error (a stereo camera's range
error dominates its lateral one),
:math:`\sqrt 2\,\rho\,(\sigma + |b|) / \mathrm{size}` rad per axis, so a valve's bar
angle carries an error consistent with the detection's; on top of it each camera's
orientation has a slowly varying bias of its own, a first-order Gauss-Markov
(Ornstein-Uhlenbeck) process per axis with stationary deviation
``target_angle_bias_std`` and time constant ``target_angle_bias_tau`` (a camera's
calibration and the refraction of its port do not average out over detections),
drawn from a stream of its own so the other draws stay as they were.

The measurement is made relative to the camera and placed in the world with
the robot's own estimate of the camera's pose (the navigation estimate, and
for the camera in hand the forward kinematics of the encoders): navigation
error enters the detected pose.  The two cameras' positions are fused by
inverse variance when both see the target (the orientation is the better
camera's).  The stereo pair's segmentation also measures the target's
extent, its height and its longer horizontal side (of its bounding box in the
world), each with an error :math:`\sigma_e = \sigma_{e0} + k_e r` (the blob's edges
are worse than its centroid); an outlier's extent is scaled by a log-normal
factor (another blob).  A detection becomes available ``detector_latency`` seconds after
its capture; the world does no smoothing.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from cogskills.geometry import matrix_to_euler

from .sensors import SensorNoise

__all__ = ["Camera", "CameraDetection", "TargetDetector", "default_cameras"]


@dataclass(frozen=True)
class Camera:
    """A camera rigidly mounted on the hull (``parent="base"``) or on the tool tip (``"tip"``).

    ``rotation`` maps camera axes to the parent's; the camera's x axis is its
    optical axis.  ``hand`` selects the ``hand_*`` figures of :class:`SensorNoise`.
    """

    name: str
    parent: str
    mount: tuple[float, float, float]
    rotation: tuple[tuple[float, float, float], ...]
    hand: bool = False


@dataclass(frozen=True)
class CameraDetection:
    """One detection: capture time ``stamp`` (s), ``pose (6,)`` (position, roll, pitch, yaw) in the
    robot's world estimate, the cameras that saw it, whether it was an outlier (simulation
    bookkeeping), its number and the measured ``extent (2,)`` (height, longer horizontal side), m.
    The robot reports it as a :class:`cogskills.execution.Detection` (without the bookkeeping)."""

    stamp: float
    pose: NDArray[np.float64]
    cameras: tuple[str, ...]
    outlier: bool
    ident: int
    extent: NDArray[np.float64] | None = None


#: smallest extent a detection reports, m (a blob is at least a few pixels)
_MIN_EXTENT = 0.005

#: one camera's sighting: (position sigma m, world position (3,), world rotation (3, 3), camera name, range m)
_Sighting = tuple[float, NDArray[np.float64], NDArray[np.float64], str, float]


def _rot_y(a: float) -> tuple[tuple[float, float, float], ...]:
    c, s = math.cos(a), math.sin(a)
    return ((c, 0.0, s), (0.0, 1.0, 0.0), (-s, 0.0, c))


def _small_rotation(v: NDArray[np.float64]) -> NDArray[np.float64]:
    """Rotation matrix of the rotation vector ``v`` (Rodrigues)."""
    th = float(np.linalg.norm(v))
    if th < 1e-12:
        return np.eye(3)
    k = v / th
    kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    out: NDArray[np.float64] = np.eye(3) + math.sin(th) * kx + (1.0 - math.cos(th)) * (kx @ kx)
    return out


class TargetDetector:
    """Detections of one target by a robot's cameras (see the module docstring).

    Parameters
    ----------
    client : scenarios._bullet.BulletClient
    noise : SensorNoise
    rng : numpy.random.Generator
    cameras : sequence of Camera
    """

    def __init__(self, client: Any, noise: SensorNoise, rng: np.random.Generator, cameras: tuple[Camera, ...]) -> None:
        self.pb = client
        self.noise = noise
        self.rng = rng
        self.cameras = tuple(cameras)
        self._mounts = {c.name: (np.asarray(c.mount, float), np.asarray(c.rotation, float)) for c in self.cameras}
        self.body: int | None = None
        self.link = -1
        self.offset = np.zeros(3)
        self.points = np.zeros((1, 3))
        self.normal: NDArray[np.float64] | None = None
        self.size = 0.1
        # the extent's errors have a stream of their own (spawned: the robot's stream is not
        # advanced), so adding the measurement left every other sensor's draws as they were
        self._extent_rng = rng.spawn(1)[0]
        # the orientation bias likewise (the second child of the robot's stream)
        self._angle_rng = rng.spawn(1)[0]
        self.reset()

    def reset(self) -> None:
        """Forget every detection; the cameras' biases restart from their stationary law."""
        nz = self.noise
        self.bias = {
            c.name: self.rng.normal(0.0, nz.target_bias_std, 3) if nz.target_bias_std else np.zeros(3)
            for c in self.cameras
        }
        self.angle_bias = {
            c.name: self._angle_rng.normal(0.0, nz.target_angle_bias_std, 3)
            if nz.target_angle_bias_std
            else np.zeros(3)
            for c in self.cameras
        }
        self._pending: deque[tuple[float, CameraDetection]] = deque()
        self.current: CameraDetection | None = None
        self.arrived_at = -math.inf
        self._last_capture: float | None = None
        self._next_capture = 0.0
        self._count = 0
        self.force = True

    def set_target(
        self,
        body: int | None,
        link: int,
        offset: NDArray[np.float64],
        points: NDArray[np.float64] | None,
        normal: NDArray[np.float64] | None,
        size: float | None,
    ) -> None:
        """Track ``body``'s ``link`` (``offset`` in its frame); sample ``points (k, 3)`` in the target frame."""
        self.body = body
        self.link = int(link)
        self.offset = np.asarray(offset, float)
        self.normal = None if normal is None else np.asarray(normal, float) / np.linalg.norm(normal)
        if body is not None and (points is None or size is None):
            lo, hi = self.pb.getAABB(body, self.link)
            half = 0.5 * (np.asarray(hi) - np.asarray(lo))
            if points is None:
                axes = np.diag(0.35 * half)
                points = np.vstack([np.zeros(3), axes, -axes])
            if size is None:
                size = float(2.0 * np.max(half))
        self.points = np.zeros((1, 3)) if points is None else np.atleast_2d(np.asarray(points, float))
        self.size = max(float(size or 0.1), 1e-3)
        self._pending.clear()
        self.current = None
        self.arrived_at = -math.inf
        self.force = True

    def request(self) -> None:
        """Capture again at the next control period (the current detection stays until the new one arrives)."""
        self.force = True

    def scheduled(self, t: float) -> None:
        """Take the next capture at time ``t`` (no request pending)."""
        self.force = False
        self._next_capture = float(t)

    def true_extent(self) -> NDArray[np.float64] | None:
        """The target's exact extent (2,): height and longer horizontal side of its world
        bounding box, m (the world's truth; None without a target)."""
        if self.body is None:
            return None
        lo, hi = self.pb.getAABB(self.body, self.link)
        side = np.asarray(hi, float) - np.asarray(lo, float)
        return np.array([side[2], max(side[0], side[1])])

    # ------------------------------------------------------------------ capture
    def due(self, t: float) -> bool:
        """Is a capture due at time ``t`` (the camera's rate, or a request)?"""
        return self.body is not None and (self.force or t >= self._next_capture - 1e-9)

    def capture(
        self,
        t: float,
        truth: dict[str, tuple[NDArray[np.float64], NDArray[np.float64]]],
        estimate: dict[str, tuple[NDArray[np.float64], NDArray[np.float64]]],
        target: tuple[NDArray[np.float64], NDArray[np.float64]],
    ) -> CameraDetection | None:
        """Capture at ``t``: ``truth`` / ``estimate`` map a parent (``"base"``, ``"tip"``) to its true /
        estimated world pose (position, rotation); ``target`` is the true target pose.  Queues and
        returns the detection, or None when no camera sees the target."""
        true_ext = self.true_extent()
        if true_ext is None:
            return None
        self._advance_clock(t)
        p_t, r_t = target
        pts = p_t + self.points @ r_t.T
        seen: list[_Sighting] = []
        for cam in self.cameras:
            sighting = self._sight(cam, truth, estimate, target, pts)
            if sighting is not None:
                seen.append(sighting)
        if not seen:
            return None
        return self._fuse(t, seen, true_ext)

    def _advance_clock(self, t: float) -> None:
        """Schedule the next capture after one at ``t`` and let each camera's bias drift since the last."""
        nz, rng = self.noise, self.rng
        self.force = False
        self._next_capture = t + 1.0 / nz.detector_rate
        dt_bias = 0.0 if self._last_capture is None else t - self._last_capture
        self._last_capture = t
        if nz.target_bias_std and dt_bias > 0:
            a = math.exp(-dt_bias / nz.target_bias_tau) if nz.target_bias_tau > 0 else 0.0
            for k in self.bias:
                self.bias[k] = a * self.bias[k] + nz.target_bias_std * math.sqrt(1 - a * a) * rng.normal(0.0, 1.0, 3)
        if nz.target_angle_bias_std and dt_bias > 0:
            a = math.exp(-dt_bias / nz.target_angle_bias_tau) if nz.target_angle_bias_tau > 0 else 0.0
            s_drive = nz.target_angle_bias_std * math.sqrt(1 - a * a)
            for k in self.angle_bias:
                self.angle_bias[k] = a * self.angle_bias[k] + s_drive * self._angle_rng.normal(0.0, 1.0, 3)

    def _sight(
        self,
        cam: Camera,
        truth: dict[str, tuple[NDArray[np.float64], NDArray[np.float64]]],
        estimate: dict[str, tuple[NDArray[np.float64], NDArray[np.float64]]],
        target: tuple[NDArray[np.float64], NDArray[np.float64]],
        pts: NDArray[np.float64],
    ) -> _Sighting | None:
        """What ``cam`` measures of the target (``truth`` / ``estimate`` as for :meth:`capture`), or None
        when it does not see it: ``(sigma, world position, world rotation, camera, range)``."""
        nz, rng = self.noise, self.rng
        p_t, r_t = target
        m, rm = self._mounts[cam.name]
        p_par, r_par = truth[cam.parent]
        p_c, r_c = p_par + r_par @ m, r_par @ rm
        rel = r_c.T @ (p_t - p_c)
        if not self._in_view(cam, rel) or not self._line_of_sight(p_c, pts):
            return None
        r = float(np.linalg.norm(rel))
        if self.normal is not None:
            los = (p_t - p_c) / max(r, 1e-9)
            alpha = math.acos(float(np.clip(los @ (r_t @ self.normal), -1.0, 1.0)))
        else:
            alpha = math.acos(float(np.clip(rel[0] / max(r, 1e-9), -1.0, 1.0)))
        if cam.hand:
            sigma = nz.hand_sigma0 + nz.hand_k_angle * alpha + nz.hand_k_range * r
        else:
            sigma = nz.target_sigma0 + nz.target_k_angle * alpha + nz.target_k_range * r
        err = sigma * rng.normal(0.0, 1.0, 3) + self.bias[cam.name]
        if nz.target_white:
            err = err + rng.normal(0.0, nz.target_white, 3)
        rel_p = rel + r_c.T @ err
        s_ang = (
            math.sqrt(2.0) * nz.target_lateral_ratio * (sigma + float(np.linalg.norm(self.bias[cam.name]))) / self.size
        )
        white = rng.normal(0.0, s_ang, 3) if s_ang > 0 else np.zeros(3)
        rel_r = r_c.T @ r_t @ _small_rotation(white + self.angle_bias[cam.name])
        pe, re = estimate[cam.parent]
        pc_e, rc_e = pe + re @ m, re @ rm
        return (max(sigma, 1e-9), pc_e + rc_e @ rel_p, rc_e @ rel_r, cam.name, r)

    def _fuse(self, t: float, seen: list[_Sighting], true_ext: NDArray[np.float64]) -> CameraDetection:
        """The detection captured at ``t`` from the cameras' sightings ``seen``, queued for its arrival."""
        nz, rng = self.noise, self.rng
        w = np.array([1.0 / s[0] ** 2 for s in seen])
        pos = sum(wi * s[1] for wi, s in zip(w, seen)) / w.sum()
        best = min(seen, key=lambda s: s[0])
        rot = best[2]
        ext = true_ext + (nz.extent_sigma0 + nz.extent_k_range * best[4]) * self._extent_rng.normal(0.0, 1.0, 2)
        outlier = bool(nz.outlier_rate and rng.uniform() < nz.outlier_rate)
        if outlier:
            pos = pos + rng.normal(0.0, nz.outlier_std, 3)
            rot = rot @ _small_rotation(rng.normal(0.0, nz.outlier_angle_std, 3))
            ext = ext * np.exp(self._extent_rng.normal(0.0, nz.outlier_extent_std, 2))
        self._count += 1
        pose = np.array([*pos, *matrix_to_euler(rot)])
        extent = np.maximum(ext, _MIN_EXTENT)
        pose.setflags(write=False)
        extent.setflags(write=False)
        det = CameraDetection(t, pose, tuple(s[3] for s in seen), outlier, self._count, extent)
        self._pending.append((t + nz.detector_latency, det))
        return det

    def _in_view(self, cam: Camera, rel: NDArray[np.float64]) -> bool:
        nz = self.noise
        r = float(np.linalg.norm(rel))
        if rel[0] <= 0 or r > (nz.hand_range if cam.hand else nz.camera_range):
            return False
        if cam.hand:
            return math.acos(min(1.0, rel[0] / max(r, 1e-9))) <= nz.hand_fov / 2
        return (
            abs(math.atan2(rel[1], rel[0])) <= nz.camera_hfov / 2
            and abs(math.atan2(rel[2], rel[0])) <= nz.camera_vfov / 2
        )

    def _line_of_sight(self, origin: NDArray[np.float64], pts: NDArray[np.float64]) -> bool:
        d = pts - origin
        dist = np.linalg.norm(d, axis=1)
        ends = origin + d * ((dist + 0.05) / np.maximum(dist, 1e-9))[:, None]
        hits = self.pb.rayTestBatch([origin.tolist()] * len(pts), ends.tolist())
        tol = 0.5 * self.size + 0.02
        n_seen = n_occ = 0
        for h, di in zip(hits, dist):
            if h[0] < 0:
                continue  # nothing met: the point was not on a surface in this direction
            hit_d = h[2] * (di + 0.05)
            if h[0] == self.body and (self.link < 0 or h[1] == self.link):
                if hit_d >= di - tol:
                    n_seen += 1  # else the target's own nearer side: self-occluded
            elif hit_d < di + 0.01:
                n_occ += 1
        return n_seen >= 1 and n_seen >= self.noise.min_visible * (n_seen + n_occ)

    # ------------------------------------------------------------------ output
    def poll(self, t: float) -> CameraDetection | None:
        """The newest detection arrived by ``t``, or None (none yet, or none for ``detection_timeout``)."""
        while self._pending and self._pending[0][0] <= t + 1e-9:
            arrival, self.current = self._pending.popleft()
            self.arrived_at = arrival
        if self.current is None or t - self.arrived_at > self.noise.detection_timeout + 1e-9:
            return None
        return self.current


def default_cameras(tool: str) -> tuple[Camera, ...]:
    """The cameras of the I-AUV for a tool.

    The V-gripper configuration looks forward (the valve panel) and has a
    camera in hand on the gripper, tilted down to its seat; the jaw
    configuration looks ahead from under the bow, slightly down, at the
    seabed in front of the vehicle (no
    camera in hand).
    """
    if tool == "vgripper_ft":
        return (
            Camera("vehicle", "base", (0.77, 0.15, 0.10), _rot_y(0.0)),
            Camera("hand", "tip", (-0.042, 0.0, 0.06), _rot_y(0.5), hand=True),
        )
    return (Camera("vehicle", "base", (0.55, 0.0, -0.55), _rot_y(0.2)),)
