"""The valve task's state: the 8 DoF in the valve frame (Carrera et al. 2015).

``x = (vehicle x, y, z, vehicle yaw, tool x, y, z, tool roll)``: the vehicle's
position and heading and the tool tip's position and roll, all in the valve
frame (origin on the valve's axis, x axis along it, into the panel).  The
teacher records the navigation's estimates in the valve frame where that
navigation places the valve (the true valve moved by the navigation's error, which
the detections carry too), the executor in the frame it builds from the
*estimated* target pose; both with :meth:`ValveState.from_frame`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ...execution._frames import tool_roll
from ...geometry import euler_to_matrix, wrap_angle, yaw_of

__all__ = [
    "ANGULAR",
    "DOF_NAMES",
    "EE",
    "EE_LATERAL",
    "EE_ROLL",
    "EE_X",
    "N_DOFS",
    "VEHICLE",
    "VEHICLE_YAW",
    "ValveState",
]

#: names of the 8 DoF, in order
DOF_NAMES = ("vehicle_x", "vehicle_y", "vehicle_z", "vehicle_yaw", "ee_x", "ee_y", "ee_z", "ee_roll")
#: the angular DoFs (vehicle yaw, tool roll)
ANGULAR = (False, False, False, True, False, False, False, True)
N_DOFS = len(DOF_NAMES)
#: the vehicle's position (x, y, z), m
VEHICLE = slice(0, 3)
#: the vehicle's yaw in the valve frame, rad
VEHICLE_YAW = 3
#: the tool tip's position (x, y, z), m
EE = slice(4, 7)
#: the tool tip's depth along the valve axis (toward the panel), m
EE_X = 4
#: the tool tip's lateral position (y, z) in the panel's plane, m
EE_LATERAL = slice(5, 7)
#: the tool's roll about the valve axis (0 = along a closed bar), rad
EE_ROLL = 7


@dataclass(frozen=True)
class ValveState:
    """The 8 DoF of the valve task, named.

    Attributes
    ----------
    vehicle : ndarray, shape (3,)
        Vehicle position in the valve frame, m.
    vehicle_yaw : float
        Vehicle heading in the valve frame, rad (wrapped).
    ee : ndarray, shape (3,)
        Tool tip position in the valve frame, m.
    ee_roll : float
        Tool roll about the valve axis, rad.
    """

    vehicle: NDArray[np.float64]
    vehicle_yaw: float
    ee: NDArray[np.float64]
    ee_roll: float

    @classmethod
    def from_frame(
        cls, vehicle_pose: ArrayLike, ee_pose: ArrayLike, origin: ArrayLike, rotation: ArrayLike
    ) -> ValveState:
        """The state of a robot at ``vehicle_pose`` (6,) and ``ee_pose`` (6,) (world: x, y, z, roll,
        pitch, yaw) in the valve frame of ``origin`` (3,) and ``rotation`` (3, 3)."""
        R = np.asarray(rotation, float)
        o = np.asarray(origin, float)
        vp = np.asarray(vehicle_pose, float)
        ep = np.asarray(ee_pose, float)
        return cls(
            vehicle=R.T @ (vp[:3] - o),
            vehicle_yaw=float(wrap_angle(vp[5] - yaw_of(R))),
            ee=R.T @ (ep[:3] - o),
            ee_roll=tool_roll(euler_to_matrix(ep[3:]), R),
        )

    @classmethod
    def from_array(cls, x: ArrayLike) -> ValveState:
        """The state of an array ``x`` (8,) in :data:`DOF_NAMES` order."""
        a = np.asarray(x, float)
        return cls(a[VEHICLE].copy(), float(a[VEHICLE_YAW]), a[EE].copy(), float(a[EE_ROLL]))

    def as_array(self) -> NDArray[np.float64]:
        """The state as an array (8,) in :data:`DOF_NAMES` order."""
        return np.array([*self.vehicle, self.vehicle_yaw, *self.ee, self.ee_roll])
