r"""Sensors of the I-AUV and the one noise model that sets every figure.

:class:`SensorNoise` holds every figure (standard deviations in SI units,
rates in Hz, times in s); its sources are listed in ``docs/scenarios.md``.
``SensorNoise.ideal()`` is the privileged mode for unit tests and ablations
only: exact readings, the navigation is the truth and the target is always
detected, at once.

* joint encoders: white noise then quantisation to ``encoder_resolution``
  (:func:`quantise`);
* navigation (DVL, AHRS, depth, USBL and their EKF): :mod:`scenarios.navigation`;
* a laser scanner: a fan of ``n_beams`` rays cast with ``rayTestBatch`` from
  its true mount (a laser measures the real world); its ranges are the
  object features F (Santos et al. 2013, §II);
* the wrist F/T sensor (:class:`ForceTorqueSensor`): tared at reset, a bias
  that drifts as a random walk, white noise and a first-order low-pass;
* the target detector (cameras with a field of view, range, rate, latency,
  occlusion, outliers): ``scenarios._detector``.  Its per-detection
  position error grows with the viewing angle and the range (Carrera et
  al. 2015, §V: detection errors when the vehicle is not perpendicular to
  the panel):

  .. math::

      \sigma(\alpha, r) = \sigma_0 + k_\alpha |\alpha| + k_r r
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, fields, replace
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from ._bullet import BulletClient

__all__ = ["SensorNoise", "LaserScanner", "ForceTorqueSensor", "fuse", "quantise", "target_error_sigma"]


@dataclass(frozen=True)
class SensorNoise:
    r"""Every sensor figure of the simulated I-AUV (SI units; sources in ``docs/scenarios.md``).

    Navigation: ``dvl_std`` (m/s, white, per ping), ``dvl_scale_bias`` (std of
    the scale-factor error drawn per mission), ``dvl_rate`` (Hz); ``gyro_std``
    (rad/s); ``ahrs_attitude_std`` (roll and pitch, rad), ``ahrs_heading_std``
    (white heading noise, rad), ``ahrs_heading_bias`` (std of the initial
    heading bias, rad), ``ahrs_heading_drift`` (random walk of that bias,
    rad/sqrt(s)); ``depth_std`` (m); ``usbl_std`` (m) and ``usbl_rate`` (Hz, 0:
    no USBL); ``nav_prior_position_std`` (m in x and y; the first depth is the pressure sensor's) and ``nav_prior_heading_std``
    (rad) of the seeded error of the navigation filter's starting pose.

    Arm and wrist: ``encoder_std`` (rad), ``encoder_resolution`` (rad per
    count); ``ft_std`` (N and N m), ``ft_bias_drift`` (N/sqrt(s) and N m/sqrt(s)),
    ``ft_time_constant`` (s, first-order low-pass).  Laser: ``laser_std`` (m).

    Detector (the vehicle's camera, ``target_*``, and the camera in hand,
    ``hand_*``): error :math:`\sigma_0 + k_\alpha|\alpha| + k_r r` (m) plus
    ``target_white`` (m); ``target_bias_std`` (m) and ``target_bias_tau`` (s)
    of the slowly varying bias (an Ornstein-Uhlenbeck process per camera);
    ``target_lateral_ratio`` (image-plane error / position error, sets the
    orientation error); ``target_angle_bias_std`` (rad per axis) and
    ``target_angle_bias_tau`` (s) of the slowly varying orientation bias (a
    Gauss-Markov process per camera);
    ``outlier_rate`` (fraction of detections), ``outlier_std`` (m),
    ``outlier_angle_std`` (rad); the target's measured extent (its height and
    its longer horizontal side, from the stereo pair's segmentation), error
    ``extent_sigma0 + extent_k_range * r`` (m) per side, ``outlier_extent_std``
    (log-normal factor of an outlier's extent); ``min_visible`` (fraction of the target's
    sample points in line of sight for a detection); ``detector_rate`` (Hz), ``detector_latency``
    (s), ``detection_timeout`` (s); fields of view ``camera_hfov``,
    ``camera_vfov``, ``hand_fov`` (rad, full apertures) and ranges
    ``camera_range``, ``hand_range`` (m).

    ``privileged``: the navigation estimate is the truth and the target is
    detected exactly at every control period (``ideal()``).
    """

    # navigation
    dvl_std: float = 0.004
    dvl_scale_bias: float = 0.002
    dvl_rate: float = 5.0
    gyro_std: float = 0.002
    ahrs_attitude_std: float = 0.0005
    ahrs_heading_std: float = 0.0035
    ahrs_heading_bias: float = 0.0035
    ahrs_heading_drift: float = 0.0003
    depth_std: float = 0.01
    usbl_std: float = 0.15
    usbl_rate: float = 0.0
    nav_prior_position_std: float = 0.03
    nav_prior_heading_std: float = math.radians(2.0)
    # arm and wrist
    encoder_std: float = 0.0005
    encoder_resolution: float = 2.0 * math.pi / 2**14
    ft_std: float = 0.2
    ft_bias_drift: float = 0.02
    ft_time_constant: float = 0.05
    laser_std: float = 0.01
    # detector
    target_sigma0: float = 0.004
    target_k_angle: float = 0.03
    target_k_range: float = 0.006
    target_white: float = 0.0
    target_lateral_ratio: float = 0.25
    target_bias_std: float = 0.004
    target_bias_tau: float = 10.0
    target_angle_bias_std: float = math.radians(1.5)
    target_angle_bias_tau: float = 20.0
    hand_sigma0: float = 0.006
    hand_k_angle: float = 0.02
    hand_k_range: float = 0.03
    outlier_rate: float = 0.02
    outlier_std: float = 0.25
    outlier_angle_std: float = 0.5
    extent_sigma0: float = 0.005
    extent_k_range: float = 0.01
    outlier_extent_std: float = 0.5
    min_visible: float = 0.3
    detector_rate: float = 5.0
    detector_latency: float = 0.2
    detection_timeout: float = 1.0
    camera_hfov: float = 1.6
    camera_vfov: float = 1.2
    camera_range: float = 4.0
    hand_fov: float = 1.8
    hand_range: float = 1.0
    privileged: bool = False

    def __post_init__(self) -> None:
        from cogskills.validation import ValidationError

        for f in fields(self):
            v = getattr(self, f.name)
            if f.name == "privileged":
                continue
            if not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
                raise ValidationError(f"SensorNoise.{f.name} must be a finite number >= 0, got {v!r}")
        if not self.outlier_rate <= 1.0:
            raise ValidationError(f"SensorNoise.outlier_rate is a fraction in [0, 1], got {self.outlier_rate!r}")
        if not self.privileged and not self.detector_rate > 0:
            raise ValidationError("SensorNoise.detector_rate must be > 0 Hz (the camera must capture)")

    #: the fields that are noise (zeroed by :meth:`ideal`); rates, apertures and ranges are not
    _GEOMETRY = (
        "min_visible",
        "dvl_rate",
        "usbl_rate",
        "detector_rate",
        "detection_timeout",
        "camera_hfov",
        "camera_vfov",
        "camera_range",
        "hand_fov",
        "hand_range",
        "encoder_resolution",
        "ft_time_constant",
        "target_bias_tau",
        "target_angle_bias_tau",
        "privileged",
    )

    @classmethod
    def ideal(cls) -> SensorNoise:
        """Exact sensors, navigation = truth, the target always detected at once (tests, ablations only)."""
        kw: dict[str, Any] = {f.name: 0.0 for f in fields(cls) if f.name not in cls._GEOMETRY}
        kw.update(privileged=True, encoder_resolution=0.0, ft_time_constant=0.0)
        return cls(**kw)

    #: the navigation sensors' noise figures (zeroed by :meth:`exact_navigation`)
    _NAVIGATION = (
        "dvl_std",
        "dvl_scale_bias",
        "gyro_std",
        "ahrs_attitude_std",
        "ahrs_heading_std",
        "ahrs_heading_bias",
        "ahrs_heading_drift",
        "depth_std",
        "nav_prior_position_std",
        "nav_prior_heading_std",
    )

    def exact_navigation(self) -> SensorNoise:
        """These figures with noiseless DVL, gyro, AHRS and depth (tests that isolate another sensor)."""
        return self.replace(**{name: 0.0 for name in self._NAVIGATION})

    @classmethod
    def none(cls) -> SensorNoise:
        """Alias of :meth:`ideal`."""
        return cls.ideal()

    def replace(self, **changes: Any) -> SensorNoise:
        """A copy with some figures changed."""
        return replace(self, **changes)


def quantise(q: NDArray[np.float64], resolution: float) -> NDArray[np.float64]:
    """Round readings to whole counts of ``resolution`` (identity when it is 0)."""
    if resolution <= 0:
        return q
    return np.round(q / resolution) * resolution


class ForceTorqueSensor:
    r"""Wrist F/T: tare, a random-walk bias, white noise and a first-order low-pass.

    The low-pass is the exact discretisation of :math:`\tau \dot y = u - y` for an
    input held over each sample period: :math:`y_{k+1} = y_k + (1 - e^{-\Delta t/\tau})(u_k - y_k)`.

    Parameters
    ----------
    noise : SensorNoise
    rng : numpy.random.Generator
    """

    def __init__(self, noise: SensorNoise, rng: np.random.Generator) -> None:
        self.noise = noise
        self.rng = rng
        self.tare = np.zeros(6)
        self.bias = np.zeros(6)
        self.value: NDArray[np.float64] = np.zeros(6)

    def reset(self, tare: NDArray[np.float64]) -> None:
        """Zero the sensor on the raw reading ``tare (6,)``; the bias and the filter start at zero."""
        self.tare = np.asarray(tare, float).copy()
        self.bias = np.zeros(6)
        self.value = np.zeros(6)

    def update(self, raw: NDArray[np.float64], dt: float) -> NDArray[np.float64]:
        """One sample period of ``dt`` s with the raw joint reaction ``raw (6,)``; the filtered reading."""
        nz, rng = self.noise, self.rng
        if nz.ft_bias_drift:
            self.bias = self.bias + rng.normal(0.0, nz.ft_bias_drift * math.sqrt(dt), 6)
        u: NDArray[np.float64] = np.asarray(raw, float) - self.tare + self.bias
        if nz.ft_std:
            u = u + rng.normal(0.0, nz.ft_std, 6)
        if nz.ft_time_constant > 0:
            self.value = self.value + (1.0 - math.exp(-dt / nz.ft_time_constant)) * (u - self.value)
        else:
            self.value = u
        return self.value


def target_error_sigma(noise: SensorNoise, angle: float, distance: float, *, hand: bool = False) -> float:
    """Standard deviation (m) of the target-position error at a viewing ``angle`` (rad) and ``distance`` (m).

    ``hand=True`` gives the camera in hand (wider field, poorer images: a
    larger base error and a faster growth with range).
    """
    if hand:
        return noise.hand_sigma0 + noise.hand_k_angle * abs(angle) + noise.hand_k_range * max(distance, 0.0)
    return noise.target_sigma0 + noise.target_k_angle * abs(angle) + noise.target_k_range * max(distance, 0.0)


def fuse(sigmas: tuple[float, float]) -> tuple[float, float]:
    """Inverse-variance weights of two independent estimates with standard deviations ``sigmas``."""
    a, b = sigmas
    if a <= 0 or b <= 0:
        return (1.0, 0.0) if a <= b else (0.0, 1.0)
    wa = 1.0 / (a * a)
    wb = 1.0 / (b * b)
    return wa / (wa + wb), wb / (wa + wb)


class LaserScanner:
    """A planar fan of rays fixed to a body link.

    Parameters
    ----------
    client : scenarios._bullet.BulletClient
    body : int
        Body that carries the scanner.
    mount : sequence of 3 float
        Position in the body (base) frame, m.
    n_beams : int
        Number of rays (>= 16).
    fov : float
        Fan aperture in the horizontal plane of the scanner, rad.
    pitch : float
        Tilt of the fan below the body's x axis, rad (positive looks down).
    max_range : float
        Range reported when nothing is hit, m.
    """

    def __init__(
        self,
        client: BulletClient,
        body: int,
        *,
        mount: Sequence[float] = (0.78, 0.0, -0.42),
        n_beams: int = 16,
        fov: float = 1.0,
        pitch: float = 0.0,
        max_range: float = 5.0,
    ) -> None:
        if n_beams < 1:
            raise ValueError("n_beams must be >= 1")
        self.pb = client
        self.body = body
        self.mount = np.asarray(mount, float)
        self.max_range = float(max_range)
        self.fov, self.pitch = float(fov), float(pitch)
        angles = np.linspace(-fov / 2, fov / 2, n_beams)
        cp, sp = math.cos(pitch), math.sin(pitch)
        self.dirs = np.stack([np.cos(angles) * cp, np.sin(angles), -np.ones_like(angles) * sp], axis=1)
        self.n_beams = n_beams

    def scan(self, pos: NDArray[np.float64], rot: NDArray[np.float64]) -> NDArray[np.float64]:
        """Ranges (n_beams,) for the body at world ``pos`` with rotation ``rot``."""
        origin = pos + rot @ self.mount
        ends = origin + (self.dirs @ rot.T) * self.max_range
        starts = np.broadcast_to(origin, ends.shape)
        hits = self.pb.rayTestBatch(starts.tolist(), ends.tolist())
        frac = np.array([h[2] if h[0] != self.body else 1.0 for h in hits])
        ranges: NDArray[np.float64] = frac * self.max_range
        return ranges
