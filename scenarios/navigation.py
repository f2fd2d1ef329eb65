r"""Navigation of the I-AUV: simulated DVL, AHRS, depth sensor, USBL and the EKF that fuses them.

The vehicle knows its pose the way a Girona-500-class I-AUV does (Ribas et
al., "Girona 500 AUV: from survey to intervention", IEEE/ASME Trans.
Mechatronics 17(1), 2012, DOI 10.1109/TMECH.2011.2174065: a DVL, an AHRS, a
pressure sensor and a USBL fused by an EKF):

* the **DVL** measures the body velocity with white noise and a scale-factor
  error drawn once per mission, at its ping rate;
* the **AHRS** gives roll and pitch with white noise, the body rates with
  white noise, and a heading whose bias drifts as a random walk;
* the **depth sensor** measures z with white noise;
* **USBL** fixes (optional, low rate) measure the position with white noise.

The filter starts from a prior that is off the true pose by a seeded error
(``nav_prior_position_std`` in x and y, ``nav_prior_heading_std``; 3 cm and 2
degrees by default, the fix a vehicle has when it starts its intervention; its first
depth is the pressure sensor's).  The AHRS heading corrects its part within a few updates; the
horizontal error stays until a USBL fix arrives (none by default): it is an offset
of the whole navigation frame, and the detections, placed in the world with the
same estimate, carry it too.

The filter (:class:`NavigationFilter`) is an extended Kalman filter on the
state :math:`x = (p_x, p_y, p_z, \psi)`, with roll and pitch taken from the
AHRS as inputs.  Prediction dead-reckons with the DVL velocity and the gyro
rates,

.. math::

    p_{k+1} = p_k + R(\phi, \theta, \psi_k)\, v_{DVL}\, \Delta t, \qquad
    \psi_{k+1} = \psi_k + \dot\psi(\phi, \theta, \omega)\, \Delta t,

with Jacobian :math:`F = I + \partial (R v \Delta t)/\partial \psi` in the
position rows; the AHRS heading, the depth and USBL fixes are linear
updates.  Without USBL the heading bias and the DVL errors are unobservable:
the position error grows as a random walk plus terms proportional to the
distance travelled (the dead-reckoning drift of a real vehicle); a USBL fix
bounds it.

The filter is written here (about a hundred lines of NumPy) rather than
taken from ``filterpy``: a four-state filter with one nonlinear column in
its Jacobian is shorter to state than to configure, it runs inside the
control loop at every control period (so its cost matters), and it keeps
the project free of an unmaintained dependency.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from cogskills.geometry import euler_to_matrix, wrap_angle

from .sensors import SensorNoise

__all__ = ["NavigationFilter", "NavigationSensors", "NavigationReading"]


@dataclass(frozen=True)
class NavigationReading:
    """One sample of the navigation sensors (``None`` where a sensor gave nothing this period).

    Attributes
    ----------
    velocity : ndarray, shape (3,) or None
        DVL body velocity (m/s), when a ping arrived.
    rates : ndarray, shape (3,)
        Gyro body rates ``(p, q, r)`` (rad/s).
    attitude : ndarray, shape (3,)
        AHRS ``(roll, pitch, heading)`` (rad).
    depth : float
        Pressure-sensor z (m, world frame, up positive).
    usbl : ndarray, shape (3,) or None
        USBL position fix (m), when one arrived.
    """

    velocity: NDArray[np.float64] | None
    rates: NDArray[np.float64]
    attitude: NDArray[np.float64]
    depth: float
    usbl: NDArray[np.float64] | None


class _Schedule:
    """Fires once each time the clock passes a multiple of ``1 / rate`` (never when rate <= 0)."""

    def __init__(self, rate: float) -> None:
        self.rate = float(rate)
        self.count = 0

    def due(self, t: float) -> bool:
        if self.rate <= 0:
            return False
        n = int(math.floor(t * self.rate + 1e-9))
        if n > self.count:
            self.count = n
            return True
        return False


class NavigationSensors:
    """The simulated DVL, AHRS, depth sensor and USBL of one vehicle (seeded).

    Parameters
    ----------
    noise : scenarios.sensors.SensorNoise
        Every figure (``dvl_*``, ``gyro_std``, ``ahrs_*``, ``depth_std``, ``usbl_*``).
    rng : numpy.random.Generator
        The noise source.
    """

    def __init__(self, noise: SensorNoise, rng: np.random.Generator) -> None:
        self.noise = noise
        self.rng = rng
        nz = noise
        self.scale = 1.0 + float(rng.normal(0.0, nz.dvl_scale_bias)) if nz.dvl_scale_bias else 1.0
        self.heading_bias = float(rng.normal(0.0, nz.ahrs_heading_bias)) if nz.ahrs_heading_bias else 0.0
        self._dvl = _Schedule(nz.dvl_rate)
        self._usbl = _Schedule(nz.usbl_rate)
        self.last_velocity = np.zeros(3)

    def read(
        self,
        t: float,
        dt: float,
        pos: NDArray[np.float64],
        rpy: NDArray[np.float64],
        v_body: NDArray[np.float64],
        w_body: NDArray[np.float64],
    ) -> NavigationReading:
        """Sample every sensor at time ``t`` for the true state (world ``pos``, ``rpy``; body ``v``, ``w``).

        ``dt`` is the time since the previous call (it advances the heading-bias random walk).
        """
        nz, rng = self.noise, self.rng
        if nz.ahrs_heading_drift:
            self.heading_bias += float(rng.normal(0.0, nz.ahrs_heading_drift * math.sqrt(dt)))
        vel = None
        if self._dvl.due(t):
            vel = self.scale * v_body + (rng.normal(0.0, nz.dvl_std, 3) if nz.dvl_std else 0.0)
            self.last_velocity = vel
        rates = w_body + (rng.normal(0.0, nz.gyro_std, 3) if nz.gyro_std else 0.0)
        att = rpy.copy()
        if nz.ahrs_attitude_std:
            att[:2] = att[:2] + rng.normal(0.0, nz.ahrs_attitude_std, 2)
        att[2] = (
            att[2] + self.heading_bias + (float(rng.normal(0.0, nz.ahrs_heading_std)) if nz.ahrs_heading_std else 0.0)
        )
        depth = float(pos[2]) + (float(rng.normal(0.0, nz.depth_std)) if nz.depth_std else 0.0)
        usbl = None
        if self._usbl.due(t):
            usbl = pos + (rng.normal(0.0, nz.usbl_std, 3) if nz.usbl_std else 0.0)
        return NavigationReading(vel, rates, att, depth, usbl)


class NavigationFilter:
    """EKF on ``(x, y, z, yaw)`` fed by DVL, gyro, AHRS, depth and USBL readings.

    Parameters
    ----------
    dvl_std, gyro_std, heading_std, depth_std, usbl_std : float
        Measurement standard deviations the filter assumes (m/s, rad/s, rad, m, m);
        zeros are floored at 1e-6 so the filter stays well posed.
    dvl_period : float
        Seconds between DVL pings (the velocity is held between them).

    Attributes
    ----------
    x : ndarray, shape (4,)
        State ``(x, y, z, yaw)``.
    P : ndarray, shape (4, 4)
        Its covariance.
    attitude : ndarray, shape (2,)
        The latest AHRS roll and pitch.
    """

    def __init__(
        self,
        *,
        dvl_std: float,
        gyro_std: float,
        heading_std: float,
        depth_std: float,
        usbl_std: float,
        dvl_period: float,
    ) -> None:
        self.q_v = max(float(dvl_std), 1e-6) ** 2 * max(float(dvl_period), 1e-6)
        self.q_r = max(float(gyro_std), 1e-6) ** 2
        self.r_heading = max(float(heading_std), 1e-6) ** 2
        self.r_depth = max(float(depth_std), 1e-6) ** 2
        self.r_usbl = max(float(usbl_std), 1e-6) ** 2
        self.x = np.zeros(4)
        self.P = np.eye(4) * 1e-8
        self.attitude = np.zeros(2)
        self.velocity = np.zeros(3)
        self.rates = np.zeros(3)

    def initialise(self, pose: NDArray[np.float64], std: float = 0.0, heading_std: float = 0.0) -> None:
        """Start from the prior ``pose (x, y, z, roll, pitch, yaw)``: a position with ``std`` m
        uncertainty per axis and a heading with ``heading_std`` rad on top of the AHRS's own."""
        self.x = np.array([pose[0], pose[1], pose[2], pose[5]], float)
        self.attitude = np.array(pose[3:5], float)
        self.P = np.diag([std**2 + 1e-8] * 3 + [heading_std**2 + self.r_heading])
        self.velocity = np.zeros(3)
        self.rates = np.zeros(3)

    def predict(self, dt: float) -> None:
        """Dead-reckon ``dt`` seconds with the held DVL velocity and gyro rates."""
        roll, pitch = self.attitude
        r = euler_to_matrix((roll, pitch, self.x[3]))
        step = r @ self.velocity * dt
        self.x[:3] += step
        cr, sr = math.cos(roll), math.sin(roll)
        cp = max(math.cos(pitch), 1e-3)
        yaw_rate = (sr * self.rates[1] + cr * self.rates[2]) / cp
        self.x[3] = float(wrap_angle(self.x[3] + yaw_rate * dt))
        # F = I except d(R v dt)/d yaw = Rz'(yaw) Ry Rx v dt: the step turned by +90 degrees about z
        p = self.P
        fcol = np.array([-step[1], step[0], 0.0])
        p[:3, :] += np.outer(fcol, p[3, :])
        p[:, :3] += np.outer(p[:, 3], fcol)
        p[:3, :3] += (r * (self.q_v * dt)) @ r.T  # white velocity error integrated over dt
        p[3, 3] += self.q_r * dt * dt

    def _update_scalar(self, i: int, z: float, r: float, angle: bool = False) -> None:
        """Update with a direct measurement ``z`` of state ``i`` (variance ``r``)."""
        innov = z - self.x[i]
        if angle:
            innov = float(wrap_angle(innov))
        ph = self.P[:, i].copy()
        k = ph / (ph[i] + r)
        self.x += k * innov
        self.x[3] = float(wrap_angle(self.x[3]))
        self.P -= np.outer(k, ph)
        self.P = 0.5 * (self.P + self.P.T)

    def _update_position(self, z: NDArray[np.float64], r: float) -> None:
        h = _H_POS
        ph = self.P[:, :3]
        s = self.P[:3, :3] + np.eye(3) * r
        k = np.linalg.solve(s, ph.T).T
        self.x = self.x + k @ (z - self.x[:3])
        self.x[3] = float(wrap_angle(self.x[3]))
        ikh = np.eye(4) - k @ h
        self.P = ikh @ self.P @ ikh.T + (k * r) @ k.T  # Joseph form

    def step(self, reading: NavigationReading, dt: float) -> None:
        """Fuse ``reading`` over the last ``dt`` s: predict with it (DVL held between pings), then
        update with the AHRS heading, the depth and a USBL fix when present."""
        self.attitude = reading.attitude[:2].copy()
        self.rates = reading.rates
        if reading.velocity is not None:
            self.velocity = reading.velocity
        self.predict(dt)
        self._update_scalar(3, float(reading.attitude[2]), self.r_heading, angle=True)
        self._update_scalar(2, reading.depth, self.r_depth)
        if reading.usbl is not None:
            self._update_position(reading.usbl, self.r_usbl)

    def pose(self) -> NDArray[np.float64]:
        """Estimate ``(x, y, z, roll, pitch, yaw)``."""
        return np.array([self.x[0], self.x[1], self.x[2], self.attitude[0], self.attitude[1], self.x[3]])


_H_POS = np.hstack([np.eye(3), np.zeros((3, 1))])
