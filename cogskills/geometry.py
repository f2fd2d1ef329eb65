r"""Angles and rotations shared by the executor, the trainers and the simulated worlds.

Conventions
-----------
* Angles are in radians; :func:`wrap_angle` maps them into :math:`[-\pi, \pi)`.
* Poses carry ``(roll, pitch, yaw)`` in the Z-Y-X (yaw-pitch-roll) convention of
  PyBullet and of the navigation filters: the rotation is
  :math:`R = R_z(\psi)\, R_y(\theta)\, R_x(\phi)`, the same matrix as SciPy's
  ``Rotation.from_euler("xyz", [roll, pitch, yaw])`` (extrinsic x, y, z).
* Quaternions are ``(x, y, z, w)``, scalar last (PyBullet's and SciPy's order).

Every function here runs inside control loops (per tick, per physics step), so
they are written with :mod:`math` on plain floats and build their ``(3, 3)``
matrices directly; the tests hold them to
:class:`scipy.spatial.transform.Rotation` as the oracle.  Code that is not in a
loop (batch conversions of whole recordings) should call SciPy's ``Rotation``
directly.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import overload

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "TWO_PI",
    "euler_to_matrix",
    "matrix_to_euler",
    "quat_to_matrix",
    "rot_z",
    "wrap_angle",
    "yaw_of",
]

#: :math:`2\pi`
TWO_PI = 2.0 * math.pi


@overload
def wrap_angle(a: float) -> float: ...


@overload
def wrap_angle(a: NDArray[np.float64]) -> NDArray[np.float64]: ...


def wrap_angle(a: float | ArrayLike) -> float | NDArray[np.float64]:
    r"""Wrap angles into :math:`[-\pi, \pi)`.

    Parameters
    ----------
    a : float or array-like
        Angles, rad.

    Returns
    -------
    float or ndarray
        A Python float for a Python (or NumPy scalar) float, else an array of
        ``a``'s shape: :math:`((a + \pi) \bmod 2\pi) - \pi`.

    Examples
    --------
    >>> from cogskills.geometry import wrap_angle
    >>> round(wrap_angle(3 * math.pi / 2), 12)
    -1.570796326795
    >>> wrap_angle(np.array([0.0, 2 * np.pi])).tolist()
    [0.0, 0.0]
    """
    if isinstance(a, float):  # hot path: plain floats (np.float64 is a float too)
        return (a + math.pi) % TWO_PI - math.pi
    out: NDArray[np.float64] = np.remainder(np.asarray(a, float) + math.pi, TWO_PI) - math.pi
    return out


def rot_z(yaw: float) -> NDArray[np.float64]:
    """Rotation ``(3, 3)`` by ``yaw`` (rad) about the z axis.

    Examples
    --------
    >>> from cogskills.geometry import rot_z
    >>> (rot_z(math.pi / 2) @ [1.0, 0.0, 0.0]).round(12).tolist()
    [0.0, 1.0, 0.0]
    """
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def euler_to_matrix(rpy: Sequence[float] | NDArray[np.float64]) -> NDArray[np.float64]:
    r"""Rotation ``(3, 3)`` of ``(roll, pitch, yaw)`` angles: :math:`R_z(\psi) R_y(\theta) R_x(\phi)`.

    Parameters
    ----------
    rpy : array-like, shape (3,)
        Roll, pitch and yaw, rad (Z-Y-X convention, the sensors' and PyBullet's).

    Returns
    -------
    ndarray, shape (3, 3)
    """
    r, p, y = (float(v) for v in rpy)
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def matrix_to_euler(r: ArrayLike) -> tuple[float, float, float]:
    """``(roll, pitch, yaw)`` of a rotation matrix, the inverse of :func:`euler_to_matrix`.

    Parameters
    ----------
    r : array-like, shape (3, 3)
        A rotation matrix.

    Returns
    -------
    roll, yaw : float
        In :math:`[-\\pi, \\pi]`, rad.
    pitch : float
        In :math:`[-\\pi/2, \\pi/2]`, rad (at :math:`\\pm\\pi/2` roll and yaw are not unique).
    """
    m = np.asarray(r, float)
    pitch = math.asin(max(-1.0, min(1.0, -m[2, 0])))
    roll = math.atan2(m[2, 1], m[2, 2])
    yaw = math.atan2(m[1, 0], m[0, 0])
    return roll, pitch, yaw


def yaw_of(r: ArrayLike) -> float:
    """Heading (rad) of a rotation matrix: the angle of its x axis about z."""
    m = np.asarray(r, float)
    return math.atan2(m[1, 0], m[0, 0])


def quat_to_matrix(q: Sequence[float] | NDArray[np.float64]) -> NDArray[np.float64]:
    """Rotation matrix ``(3, 3)`` of a unit quaternion ``(x, y, z, w)``.

    Parameters
    ----------
    q : array-like, shape (4,)
        Scalar last, as PyBullet returns orientations.

    Returns
    -------
    ndarray, shape (3, 3)
    """
    x, y, z, w = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )
