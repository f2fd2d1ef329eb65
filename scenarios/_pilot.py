"""Small outer-loop controllers the scripted pilot and the current estimator use."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cogskills.geometry import wrap_angle

__all__ = ["PoseController", "joint_velocity_toward"]


class PoseController:
    """World pose ``(x, y, z, yaw)`` error to a body-velocity set-point (surge, sway, heave, yaw rate).

    A proportional law, saturated per axis; the integral action lives in the
    vehicle's velocity PID, which makes the pair a PI position controller.
    """

    def __init__(self, kp: ArrayLike = (0.35, 0.35, 0.4, 0.6), vmax: ArrayLike = (0.25, 0.12, 0.15, 0.2)) -> None:
        self.kp = np.asarray(kp, float)
        self.vmax = np.asarray(vmax, float)
        self._kp = [float(v) for v in self.kp]
        self._vmax = [float(v) for v in self.vmax]

    def __call__(
        self, pose: NDArray[np.float64], target: Sequence[float] | NDArray[np.float64], scale: float = 1.0
    ) -> NDArray[np.float64]:
        """``pose`` is the (6,) navigation pose, ``target`` (4,) ``(x, y, z, yaw)``."""
        tx, ty, tz, tyaw = (float(v) for v in target)
        yaw = float(pose[5])
        c, s = math.cos(yaw), math.sin(yaw)
        ex, ey = tx - float(pose[0]), ty - float(pose[1])
        e = (c * ex + s * ey, -s * ex + c * ey, tz - float(pose[2]), wrap_angle(tyaw - yaw))
        out = np.empty(4)
        for i in range(4):  # plain floats: this runs at every control step
            vm = self._vmax[i] * scale
            out[i] = min(vm, max(-vm, self._kp[i] * e[i]))
        return out


def joint_velocity_toward(
    q: NDArray[np.float64], target: ArrayLike, gain: float = 1.0, vmax: float = 0.3
) -> NDArray[np.float64]:
    """Proportional joint-space velocity toward ``target``, saturated at ``vmax`` rad/s."""
    qdot: NDArray[np.float64] = np.clip(gain * (np.asarray(target, float) - q), -vmax, vmax)
    return qdot
