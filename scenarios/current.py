"""Water current: a steady velocity plus seeded gusts (Ornstein–Uhlenbeck).

The current is uniform in space (the tank of the papers is small compared
with the vehicle's excursions); its drag acts through the vehicle's damping
on the velocity *relative to the water* (see :mod:`scenarios.vehicle`).

Levels follow Carrera et al. (2015, §V): the station-keeping force needed
against a sideways current is about 0 N (none), 4 N (moderate) and 8.5 N
(high).  :meth:`WaterCurrent.from_level` inverts the vehicle's sway damping
to find the water speed that gives that force.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cogskills.labels import REGIMES
from cogskills.validation import ValidationError, check_array

__all__ = ["CURRENT_LEVELS", "SwitchingCurrent", "WaterCurrent", "speed_for_force", "switch_at_reach"]

#: station-keeping force (N) of each current level, sideways to the panel
CURRENT_LEVELS: dict[str, float] = {"none": 0.0, "moderate": 4.0, "high": 8.5}


def speed_for_force(force: float, linear: float, quadratic: float) -> float:
    r"""Water speed whose drag is ``force`` for damping ``linear``, ``quadratic``.

    Solves :math:`d_q c^2 + d_l c = F` for :math:`c \ge 0`.
    """
    if force < 0 or linear < 0 or quadratic < 0:
        raise ValidationError("force and damping coefficients must be >= 0")
    if force == 0:
        return 0.0
    if quadratic == 0:
        return force / linear
    return (-linear + math.sqrt(linear * linear + 4.0 * quadratic * force)) / (2.0 * quadratic)


class WaterCurrent:
    r"""A uniform water velocity: steady vector plus seeded Ornstein–Uhlenbeck gusts.

    .. math::

        c(t) = \bar c + g(t), \qquad
        dg = -g/\tau \, dt + \sigma \sqrt{2/\tau}\, dW

    so each gust component is stationary with standard deviation ``gust_std``
    (relative to ``|c̄|`` when ``relative=True``) and correlation time ``tau``.

    Parameters
    ----------
    velocity : array-like, shape (3,)
        Steady water velocity in the world frame, m/s.
    gust_std : float
        Gust standard deviation (m/s, or a fraction of ``|velocity|`` when
        ``relative``).
    tau : float
        Gust correlation time, s.
    relative : bool
        Interpret ``gust_std`` as a fraction of the steady speed.
    seed : int
        Seed of the gust process (``numpy.random.default_rng``).
    """

    def __init__(
        self,
        velocity: ArrayLike = (0.0, 0.0, 0.0),
        *,
        gust_std: float = 0.0,
        tau: float = 3.0,
        relative: bool = True,
        seed: int = 0,
    ) -> None:
        self._steady = check_array("velocity", velocity, shape=(3,))
        if gust_std < 0 or not math.isfinite(gust_std):
            raise ValidationError(f"Expected gust_std >= 0, got {gust_std!r}")
        if tau <= 0 or not math.isfinite(tau):
            raise ValidationError(f"Expected a positive gust time constant tau in s, got {tau!r}")
        self.gust_std = float(gust_std)
        self.tau = float(tau)
        self.relative = bool(relative)
        self.level: str | None = None
        self._update_sigma()
        self.reset(seed)

    @classmethod
    def from_level(
        cls,
        level: str,
        *,
        direction: Sequence[float] = (0.0, 1.0, 0.0),
        sway_damping: tuple[float, float] | None = None,
        gust_std: float = 0.15,
        tau: float = 3.0,
        seed: int = 0,
    ) -> WaterCurrent:
        """A current of a named level (none / moderate / high) along ``direction``.

        The speed is the one whose drag on the vehicle's sway axis equals
        :data:`CURRENT_LEVELS` ``[level]`` (the station-keeping force of a
        vehicle broadside to the flow).
        """
        REGIMES.check(level)
        d = check_array("direction", direction, shape=(3,))
        norm = float(np.linalg.norm(d))
        if norm == 0:
            raise ValidationError("direction must be a non-zero vector")
        if sway_damping is None:
            from .vehicle import VehicleParams

            p = VehicleParams()
            sway_damping = (float(p.linear_damping[1]), float(p.quadratic_damping[1]))
        speed = speed_for_force(CURRENT_LEVELS[level], *sway_damping)
        cur = cls(d / norm * speed, gust_std=gust_std if speed > 0 else 0.0, tau=tau, seed=seed)
        cur.level = level
        return cur

    def reset(self, seed: int | None = None) -> None:
        """Restart the gust process (from its stationary distribution)."""
        if seed is not None:
            self._seed = int(seed)
        self._rng = np.random.default_rng(self._seed)
        self._gust = self._rng.normal(0.0, self.sigma, 3) if self.sigma > 0 else np.zeros(3)
        self._gust[2] *= 0.2

    @property
    def steady(self) -> NDArray[np.float64]:
        """The steady water velocity (3,), m/s, world frame."""
        return self._steady

    @steady.setter
    def steady(self, velocity: ArrayLike) -> None:
        self._steady = check_array("velocity", velocity, shape=(3,))
        self._update_sigma()

    @property
    def sigma(self) -> float:
        """Gust standard deviation in m/s."""
        return self._sigma

    def _update_sigma(self) -> None:
        self._sigma = self.gust_std * (float(np.linalg.norm(self.steady)) if self.relative else 1.0)

    def velocity(self) -> NDArray[np.float64]:
        """The water velocity now, world frame, shape (3,)."""
        return self.steady + self._gust

    def step(self, dt: float) -> None:
        """Advance the gusts by ``dt`` seconds (exact OU discretisation)."""
        s = self.sigma
        if s == 0:
            return
        a = math.exp(-dt / self.tau)
        noise = self._rng.normal(0.0, s * math.sqrt(1.0 - a * a), 3)
        noise[2] *= 0.2  # vertical gusts are weak in a tank
        self._gust = a * self._gust + noise

    def __repr__(self) -> str:
        return f"WaterCurrent(velocity={self.steady.tolist()}, gust_std={self.gust_std}, tau={self.tau})"


class SwitchingCurrent(WaterCurrent):
    """A levelled current that changes level once during an attempt (:meth:`switch`).

    :meth:`reset` (every world reset) brings the first level back, so the
    estimation before the attempt sees ``before``; :func:`switch_at_reach` switches
    it when the tool nears the valve.

    Parameters
    ----------
    before, after : str
        Levels (none / moderate / high) before and after the switch.
    direction, gust_std, tau, seed :
        As :meth:`WaterCurrent.from_level`.
    """

    def __init__(
        self,
        before: str,
        after: str,
        *,
        direction: Sequence[float] = (0.0, -1.0, 0.0),
        gust_std: float = 0.15,
        tau: float = 3.0,
        seed: int = 0,
    ) -> None:
        self._levels = {
            name: WaterCurrent.from_level(name, direction=direction, gust_std=gust_std, tau=tau)
            for name in (before, after)
        }
        self.before, self.after = before, after
        first = self._levels[before]
        self.switched = False
        self.switch_time: float | None = None
        super().__init__(first.steady, gust_std=gust_std, tau=tau, seed=seed)
        self.level = before

    def _set(self, name: str) -> None:
        lv = self._levels[name]
        self.gust_std = lv.gust_std
        self.steady = lv.steady
        self.level = name

    def reset(self, seed: int | None = None) -> None:
        """Back to the first level; restart the gusts."""
        if hasattr(self, "_levels"):
            self._set(self.before)
            self.switched = False
            self.switch_time = None
        super().reset(seed)

    def switch(self, time: float | None = None) -> None:
        """Change to the second level now (the gusts go on from where they are, rescaled)."""
        if self.switched:
            return
        old = self.sigma
        self._set(self.after)
        self._gust = self._gust * (self.sigma / old) if old > 0 else self._rng.normal(0.0, self.sigma, 3)
        self._gust[2] *= 1.0 if old > 0 else 0.2
        self.switched = True
        self.switch_time = time


def switch_at_reach(world: Any, current: SwitchingCurrent, distance: float = 0.3) -> None:
    """Switch ``current`` when the tool tip first comes within ``distance`` (m) of the valve.

    The world decides (its true tool pose, not the robot's estimate), once per
    attempt: the approach ends about 0.2 m from the valve, so the reach starts
    in the new current.  ``world`` is a valve world (``robot``, ``to_valve_frame``).
    """
    if not distance > 0:
        raise ValidationError(f"Expected a positive distance in m, got {distance!r}")
    robot = world.robot
    to_frame = world.to_valve_frame

    def hook(r: object) -> None:
        if current.switched:
            return
        tip, _ = robot.arm.tip_pose()
        if float(np.linalg.norm(to_frame(tip))) < distance:
            current.switch(float(robot.time))

    robot.add_control_hook(hook)
