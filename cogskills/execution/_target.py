r"""Fusion of target detections over time: a Kalman filter with an innovation gate.

A camera-based detector reports the target a few times a second, late (its
latency), with an error that grows with range and viewing angle, a slowly
varying bias and now and then an outlier.  Between detections a robot may
repeat the last one unchanged.  :class:`TargetFilter` fuses only the new
detections (:class:`~cogskills.execution.Detection` with ``new`` set, from
``Observation.detections``), each at its capture time (``Detection.stamp``),
so the latency is compensated:

* **position**: per axis a constant-velocity Kalman filter
  (state :math:`(p, \dot p)`, white-acceleration process noise of density
  :math:`q_a`, Bar-Shalom, Li and Kirubarajan, *Estimation with Applications
  to Tracking and Navigation*, Wiley 2001, §6.3.2).  The estimate is predicted
  from the newest capture time to the present, so a target that moves (a
  pushed object) is not seen where it was one latency ago;
* **angles** (roll, pitch, yaw): per angle a random-walk Kalman filter on
  wrapped innovations;
* **outliers**: a detection whose position innovation has a squared
  Mahalanobis distance :math:`y^\top S^{-1} y` above the gate (default the
  0.999 quantile of :math:`\chi^2_3`, 16.27) is rejected, its angles too.
  After ``reinit_after`` rejections in a row the filter restarts on the
  newest detection: the target really moved, or the track had locked onto an
  outlier.

A robot that reports no detections gets each finite target pose treated as a
new detection captured at the observation's time.

Once the robot holds the target in its gripper, or pushes it with its tool,
the target moves with the tool and the tool hides it from the camera:
:meth:`TargetFilter.carry` attaches the estimate to the end-effector (the
offset and relative heading at that moment kept fixed, the detections set
aside) until :meth:`TargetFilter.release`.

A detector that also measures the target's size (``Detection.extent``,
e.g. height and longer side) has it averaged over the accepted detections of
the current track (:attr:`TargetFilter.extent`): the object's size is static, a
gated outlier does not enter it, and a restart begins a new mean.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..geometry import wrap_angle
from ..validation import ValidationError
from .robot import Detection, Observation

__all__ = ["TargetFilter", "sensed_channels"]

#: 0.999 quantile of the chi-square distribution with 3 degrees of freedom
CHI2_3_999 = 16.266


class TargetFilter:
    """Fused target pose from time-stamped detections, with outlier rejection.

    Parameters
    ----------
    position_std : float, default 0.05
        Standard deviation of one detection's position error per axis, m.
    accel_std : float, default 0.01
        Density of the target's white acceleration, m s^-2 / sqrt(Hz)
        (0 for a target known to be static).
    angle_std : float, default 0.05
        Standard deviation of one detection's angle error, rad.
    angle_rate_std : float, default 0.1
        Density of the angles' random walk, rad s^-1 / sqrt(Hz) (a valve bar turns).
    gate : float, default 16.266
        Squared Mahalanobis distance above which a detection is rejected.
    reinit_after : int, default 3
        Rejections in a row after which the filter restarts on the newest detection.

    Attributes
    ----------
    pos : ndarray, shape (3,) or None
        Fused target position at the present (the time of the last :meth:`update`), m.
    angles : ndarray, shape (3,) or None
        Fused roll, pitch, yaw, rad.
    velocity : ndarray, shape (3,) or None
        Estimated target velocity, m/s.
    last_seen : float
        Capture time of the newest accepted detection, s (``-inf`` before the first).
    n_fused, n_rejected : int
        Detections accepted and rejected so far.
    """

    def __init__(
        self,
        position_std: float = 0.05,
        accel_std: float = 0.01,
        angle_std: float = 0.05,
        angle_rate_std: float = 0.1,
        gate: float = CHI2_3_999,
        reinit_after: int = 3,
    ) -> None:
        for name, v in (("position_std", position_std), ("angle_std", angle_std), ("gate", gate)):
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValidationError(f"Expected {name} > 0, got {v!r}")
        for name, v in (("accel_std", accel_std), ("angle_rate_std", angle_rate_std)):
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValidationError(f"Expected {name} >= 0, got {v!r}")
        if isinstance(reinit_after, bool) or not isinstance(reinit_after, int) or reinit_after < 1:
            raise ValidationError(f"Expected reinit_after as an integer >= 1, got {reinit_after!r}")
        self.position_std = float(position_std)
        self.accel_std = float(accel_std)
        self.angle_std = float(angle_std)
        self.angle_rate_std = float(angle_rate_std)
        self.gate = float(gate)
        self.reinit_after = reinit_after
        self.reset()

    def reset(self) -> None:
        """Forget every detection."""
        self._x: NDArray[np.float64] | None = None  # (3, 2): position and velocity per axis
        self._P = np.zeros((3, 2, 2))  # covariance per axis
        self._a: NDArray[np.float64] | None = None  # (3,) angles
        self._Pa = np.zeros(3)
        self._stamp = -math.inf  # capture time of the state
        self._now = -math.inf
        self._rejected = 0
        self.last_seen = -math.inf
        self.n_fused = 0
        self.n_rejected = 0
        self.pos: NDArray[np.float64] | None = None
        self.velocity: NDArray[np.float64] | None = None
        self.angles: NDArray[np.float64] | None = None
        self._carry: tuple[NDArray[np.float64], float] | None = None  # offset in the tool's yaw frame
        self._ext_sum: NDArray[np.float64] | None = None  # sum of the track's accepted extents
        self._ext_n = 0

    @property
    def extent(self) -> NDArray[np.float64] | None:
        """Mean measured extent of the accepted detections of this track (None before the
        first one, or when the robot reports none).  O(1)."""
        if self._ext_sum is None or self._ext_n == 0:
            return None
        out: NDArray[np.float64] = self._ext_sum / self._ext_n
        return out

    @property
    def carried(self) -> bool:
        """True while the estimate moves with the end-effector (:meth:`carry`)."""
        return self._carry is not None

    def carry(self, obs: Observation) -> None:
        """Attach the estimate to the end-effector of ``obs`` (grasped or pushed target).

        From now on :meth:`update` places the target at the tool pose of each
        observation composed with the tool-to-target offset and heading
        difference of this moment; new detections are set aside.  Needs an
        estimate (a detection fused before).  O(1).
        """
        if self.pos is None or self.angles is None:
            raise ValidationError("TargetFilter.carry needs a fused detection first; call update() with one")
        ee = np.asarray(obs.ee_pose, float)
        yaw = float(ee[5])
        c, s = math.cos(-yaw), math.sin(-yaw)
        d = self.pos - ee[:3]
        local = np.array([c * d[0] - s * d[1], s * d[0] + c * d[1], d[2]])
        self._carry = (local, float(wrap_angle(self.angles[2] - yaw)))

    def release(self) -> None:
        """Detach the estimate from the end-effector; detections are fused again from here.  O(1)."""
        if self._carry is not None and self.pos is not None and self.angles is not None:
            self._start(np.r_[self.pos, self.angles], self._now)
            self.last_seen = self._now
        self._carry = None

    def rest(self) -> None:
        """The target is known to be at rest from now (a pushed object let go): its velocity
        is set to zero, without uncertainty, and its position kept where it was last seen.

        A constant-velocity filter otherwise carries a hidden object on at the speed it was
        last seen to move (the jaw that pushed it hides it).  Detections fused later start
        the velocity afresh (the white acceleration).  No effect before the first detection
        or while carried.  O(1)."""
        if self._x is None or self._carry is not None:
            return
        self._x[:, 1] = 0.0
        self._P[:, 0, 1] = self._P[:, 1, 0] = self._P[:, 1, 1] = 0.0
        self.pos = np.array(self._x[:, 0])
        self.velocity = np.zeros(3)

    # ------------------------------------------------------------ the model
    def _predicted(self, x: NDArray[np.float64], dt: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """State (3, 2) and covariance (3, 2, 2) ``dt`` seconds after the state's stamp."""
        F = np.array([[1.0, dt], [0.0, 1.0]])
        q = self.accel_std**2
        Q = q * np.array([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]])
        return x @ F.T, F @ self._P @ F.T + Q

    def _start(self, z: NDArray[np.float64], stamp: float) -> None:
        r = self.position_std**2
        self._x = np.column_stack([z[:3], np.zeros(3)])
        self._P = np.tile(np.diag([r, 0.05**2]), (3, 1, 1))
        self._a = np.array(z[3:], float)
        self._Pa = np.full(3, self.angle_std**2)
        self._stamp = stamp
        self._rejected = 0

    def _fuse(self, z: NDArray[np.float64], stamp: float) -> bool:
        """Fold one detection captured at ``stamp`` in; False when the gate rejects it."""
        if self._x is None or self._a is None:
            self._start(z, stamp)
            return True
        dt = max(stamp - self._stamp, 0.0)
        x, P = self._predicted(self._x, dt)
        r = self.position_std**2
        y = z[:3] - x[:, 0]
        S = P[:, 0, 0] + r
        d2 = float(np.sum(y * y / S))
        if d2 > self.gate:
            self._rejected += 1
            if self._rejected >= self.reinit_after:
                self._start(z, stamp)
                self._ext_sum, self._ext_n = None, 0  # a new track: its own mean size
                return True
            return False
        K = P[:, :, 0] / S[:, None]  # (3, 2)
        x = x + K * y[:, None]
        P = P - K[:, :, None] * P[:, 0, :][:, None, :]
        self._x, self._P = x, 0.5 * (P + np.transpose(P, (0, 2, 1)))
        Pa = self._Pa + self.angle_rate_std**2 * dt
        ya = wrap_angle(z[3:] - self._a)
        ka = Pa / (Pa + self.angle_std**2)
        self._a = np.asarray(wrap_angle(self._a + ka * ya), float)
        self._Pa = (1 - ka) * Pa
        self._stamp = stamp
        self._rejected = 0
        return True

    # ------------------------------------------------------------ the interface
    def update(self, obs: Observation) -> bool:
        """Fold in the detection ``obs`` carries, if it is new; returns True when one was fused.

        The estimate (``pos``, ``velocity``, ``angles``) is then
        predicted to ``obs.time``.
        """
        if self._carry is not None and self.angles is not None:
            local, dyaw = self._carry
            ee = np.asarray(obs.ee_pose, float)
            yaw = float(ee[5])
            c, s = math.cos(yaw), math.sin(yaw)
            self.pos = ee[:3] + np.array([c * local[0] - s * local[1], s * local[0] + c * local[1], local[2]])
            self.velocity = np.zeros(3)
            self.angles = np.array([self.angles[0], self.angles[1], wrap_angle(yaw + dyaw)], float)
            self._now = float(obs.time)
            return False
        fused = False
        for det in _detections(obs):
            pose = det.pose
            if np.shape(pose) != (6,) or not np.all(np.isfinite(pose)):
                continue
            stamp = float(det.stamp)
            if det.new and math.isfinite(stamp) and stamp > self._stamp:
                ok = self._fuse(np.asarray(pose, float), stamp)
                if ok:
                    self.n_fused += 1
                    self.last_seen = stamp
                    fused = True
                    self._fold_extent(det.extent)
                else:
                    self.n_rejected += 1
        self._now = float(obs.time)
        if self._x is not None and self._a is not None:
            x, _ = self._predicted(self._x, max(self._now - self._stamp, 0.0))
            self.pos = np.array(x[:, 0])
            self.velocity = np.array(x[:, 1])
            self.angles = np.array(self._a)
        return fused

    def _fold_extent(self, ext: Any) -> None:
        """Add one accepted detection's measured extent to the track's mean (ignored when absent)."""
        if ext is None:
            return
        e = np.asarray(ext, float).reshape(-1)
        if e.size == 0 or not np.all(np.isfinite(e)):
            return
        if self._ext_sum is None or self._ext_sum.shape != e.shape:
            self._ext_sum, self._ext_n = np.zeros_like(e), 0
        self._ext_sum = self._ext_sum + e
        self._ext_n += 1

    @property
    def seen_pos(self) -> NDArray[np.float64] | None:
        """Fused position at the capture time of the newest accepted detection, m: the
        estimate without the prediction to the present (None before the first detection;
        the carried position while carried).  For a target at rest, the velocity the
        filter holds is noise, and extrapolating it moves a hidden object.  O(1)."""
        if self._carry is not None or self._x is None:
            return None if self.pos is None else np.array(self.pos)
        return np.array(self._x[:, 0])

    def position_std_now(self) -> NDArray[np.float64]:
        """Standard deviation (3,) of the fused position at the present, m (inf before the first detection)."""
        if self._x is None:
            return np.full(3, math.inf)
        _, P = self._predicted(self._x, max(self._now - self._stamp, 0.0))
        return np.sqrt(P[:, 0, 0])


def _detections(obs: Observation) -> tuple[Detection, ...]:
    """The detections ``obs`` reports; without any, its finite target pose as a new one
    captured at the observation's time (a robot that reports no detections)."""
    if obs.detections:
        return obs.detections
    tp = obs.target_pose
    if tp is None:
        return ()
    return (Detection(float(obs.time), tp),)


def sensed_channels(obs: Observation, target: TargetFilter) -> dict[str, Any]:
    """The run log's sensing channels of one tick: what ``obs`` reported and the filter's estimate.

    Parameters
    ----------
    obs : Observation
        The tick's observation, as the robot returned it.
    target : TargetFilter
        The filter after it was updated with ``obs``.

    Returns
    -------
    dict of str to ndarray or None
        ``current`` (the robot's current estimate), ``laser`` (the ranges, None when absent or longer than the log keeps),
        ``detection`` (capture time, pose, extent of the newest new detection
        with a finite pose, None without one), ``target_rpy`` and
        ``target_extent`` (None when unknown).
    """
    from ._log import DETECTION_WIDTH, LASER_BEAMS

    laser = None if obs.laser is None else np.asarray(obs.laser, float).reshape(-1)
    if laser is not None and laser.size > LASER_BEAMS:
        laser = None
    row = None
    for det in reversed(_detections(obs)):
        pose = np.asarray(det.pose, float)
        if det.new and pose.shape == (6,) and np.all(np.isfinite(pose)) and math.isfinite(float(det.stamp)):
            row = np.full(DETECTION_WIDTH, np.nan)
            row[0], row[1:7] = float(det.stamp), pose
            if det.extent is not None:
                size = np.asarray(det.extent, float).reshape(-1)[: DETECTION_WIDTH - 7]
                row[7 : 7 + size.size] = size
            break
    ext = target.extent
    return {
        "current": obs.current,
        "laser": laser,
        "detection": row,
        "target_rpy": None if target.angles is None or target.pos is None else target.angles,
        "target_extent": None if ext is None or target.pos is None else ext[:3],
    }
