"""The vehicle's pose controller on its navigation estimate (the flight, the station, the search)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from ...geometry import rot_z, wrap_angle

__all__ = ["pose_command", "transit_share"]


def pose_command(
    pose: NDArray[np.float64],
    target: NDArray[np.float64],
    kp: Sequence[float] | NDArray[np.float64],
    vmax: Sequence[float] | NDArray[np.float64],
    bias: NDArray[np.float64] | None = None,
) -> NDArray[np.float64]:
    """Body velocity (4,) ``(surge, sway, heave, yaw rate)`` toward ``target (4,)`` from the
    navigation ``pose (6,)``: the world error turned into the body frame, times ``kp``, plus
    ``bias (4,)`` (a world-frame velocity ``(x, y, z, yaw)``, turned likewise: the station's
    integral action), saturated at ``vmax`` per axis."""
    p, t = np.asarray(pose, float), np.asarray(target, float)
    r = rot_z(float(p[5]))[:2, :2].T
    e_xy = r @ (t[:2] - p[:2])
    e = np.array([e_xy[0], e_xy[1], t[2] - p[2], wrap_angle(float(t[3] - p[5]))])
    v = np.asarray(kp, float) * e
    if bias is not None:
        b = np.asarray(bias, float)
        v = v + np.r_[r @ b[:2], b[2], b[3]]
    out: NDArray[np.float64] = np.clip(v, -np.asarray(vmax, float), np.asarray(vmax, float))
    return out


def transit_share(ref: NDArray[np.float64], stance: NDArray[np.float64], radius: float) -> float:
    """How much of the transit (1) rather than the descent (0) the reference pose ``ref (4,)``
    is in: 1 beyond twice ``radius`` (m) from the ``stance (4,)`` horizontally, 0 within
    ``radius``, a smoothstep between."""
    u = min(max((float(np.linalg.norm(np.asarray(ref)[:2] - np.asarray(stance)[:2])) - radius) / radius, 0.0), 1.0)
    return u * u * (3.0 - 2.0 * u)
