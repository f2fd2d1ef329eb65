r"""The Girona-500-like vehicle: hydrodynamics, thrusters and the velocity controller.

Model (body frame, PyBullet axes x forward, y port, z up; Fossen's notation)
-----------------------------------------------------------------------------
Per hydrodynamic step (60 Hz; PyBullet integrates at 240 Hz under a
zero-order hold of these forces):

.. math::

    \nu_r = \nu - \begin{bmatrix} R^\top c \\ 0 \end{bmatrix}, \qquad
    \tau_{hydro} = -D_l \nu_r - D_q |\nu_r| \odot \nu_r

    f_B = m g\,\hat z \text{ at } r_B = p_{com} + R\,[0, 0, h_B]^\top

so the vehicle is neutrally buoyant and a centre of buoyancy ``h_B`` above
the centre of mass (of hull and arm together: the arm is treated as
neutrally buoyant with the hull) rights roll and pitch.  Thrusters (Girona 500 layout:
two surge thrusters off the centre line that also give yaw, two heave, one
sway) produce :math:`\tau = B f`, :math:`f` saturated per thruster.

The 4-DoF controller (surge, sway, heave, yaw rate) is a PID on the body
velocity error plus the damping model as feed-forward:

.. math::

    \tau_{cmd} = D_l v^* + D_q |v^*| v^* + K_p e + K_i \textstyle\int e + K_d \dot e,
    \qquad f = \operatorname{sat}(B^+ \tau_{cmd})

References: Carrera et al. (2013, §2; 2015, §IV): Girona 500 with five
thrusters controlling four DoF; sway has the least authority.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

if TYPE_CHECKING:
    from ._bullet import BulletClient

from cogskills.geometry import matrix_to_euler, quat_to_matrix
from cogskills.validation import ValidationError, check_array

__all__ = [
    "VehicleParams",
    "THRUSTER_NAMES",
    "allocation_matrix",
    "allocate",
    "Hydrodynamics",
    "VelocityController",
    "quat_to_matrix",
    "euler_from_matrix",
]

_WORLD_FRAME = 2  # pybullet.WORLD_FRAME
RHO_WATER = 1000.0
GRAVITY = 9.81

THRUSTER_NAMES = ("surge_port", "surge_starboard", "heave_bow", "heave_stern", "sway")


def _arr(*v: float) -> NDArray[np.float64]:
    return np.array(v, dtype=float)


@dataclass(frozen=True)
class VehicleParams:
    """Physical parameters of the vehicle (SI units, body frame).

    Quadratic damping is :math:`\\tfrac12 \\rho C_d A`: frontal area 1.0 m²
    (Cd 0.8), side area 1.5 m² (Cd 0.9), top area 1.5 m² (Cd 1.0).  The
    thrust limits make sway the weakest axis (9 N against 2 x 25 N in surge),
    as the paper observes of the Girona 500.
    """

    mass: float = 140.0
    size: tuple[float, float, float] = (1.5, 1.0, 1.0)
    cob_height: float = 0.08
    linear_damping: NDArray[np.float64] = field(default_factory=lambda: _arr(20, 30, 30, 30, 40, 30))
    quadratic_damping: NDArray[np.float64] = field(
        default_factory=lambda: _arr(
            0.5 * RHO_WATER * 0.8 * 1.0, 0.5 * RHO_WATER * 0.9 * 1.5, 0.5 * RHO_WATER * 1.0 * 1.5, 20, 30, 30
        )
    )
    #: thruster positions (5, 3) in the body frame, m
    thruster_positions: NDArray[np.float64] = field(
        default_factory=lambda: np.array(
            [[-0.6, 0.35, 0.0], [-0.6, -0.35, 0.0], [0.5, 0.0, 0.0], [-0.5, 0.0, 0.0], [0.0, 0.0, 0.0]]
        )
    )
    #: thrust directions (5, 3), unit vectors
    thruster_directions: NDArray[np.float64] = field(
        default_factory=lambda: np.array([[1.0, 0, 0], [1.0, 0, 0], [0, 0, 1.0], [0, 0, 1.0], [0, 1.0, 0]])
    )
    #: saturation of each thruster, N (symmetric)
    thruster_max: NDArray[np.float64] = field(default_factory=lambda: _arr(25, 25, 25, 25, 9.0))


def allocation_matrix(params: VehicleParams) -> NDArray[np.float64]:
    """Map thrusts ``f (5,)`` to the controlled wrench ``(X, Y, Z, N)``, shape (4, 5)."""
    pos, dirs = params.thruster_positions, params.thruster_directions
    torque = np.cross(pos, dirs)  # (5, 3)
    return np.vstack([dirs[:, 0], dirs[:, 1], dirs[:, 2], torque[:, 2]])


def full_wrench_matrix(params: VehicleParams) -> NDArray[np.float64]:
    """Map thrusts to the full body wrench ``(X, Y, Z, K, M, N)``, shape (6, 5)."""
    pos, dirs = params.thruster_positions, params.thruster_directions
    return np.vstack([dirs.T, np.cross(pos, dirs).T])


def allocate(tau: ArrayLike, b_pinv: NDArray[np.float64], f_max: NDArray[np.float64]) -> NDArray[np.float64]:
    """Thrusts for the wrench ``tau (4,)``: :math:`\\operatorname{clip}(B^+\\tau, \\pm f_{max})`."""
    thrusts: NDArray[np.float64] = np.clip(b_pinv @ np.asarray(tau, float), -f_max, f_max)
    return thrusts


#: ``(roll, pitch, yaw)`` (ZYX convention, as PyBullet's) of a rotation matrix
euler_from_matrix = matrix_to_euler


class Hydrodynamics:
    """Per-step buoyancy, damping, current drag and thrust on a PyBullet body.

    Parameters
    ----------
    client : scenarios._bullet.BulletClient
    body : int
        The vehicle multibody (its base is the hull).
    params : VehicleParams
    total_mass : float
        Mass of the whole multibody (hull + arm), so buoyancy balances weight.
    """

    def __init__(self, client: BulletClient, body: int, params: VehicleParams, total_mass: float) -> None:
        self.pb = client
        self.body = body
        self.p = params
        self.buoyancy = total_mass * GRAVITY
        self.dl = np.asarray(params.linear_damping, float)
        self.dq = np.asarray(params.quadratic_damping, float)
        self.w6 = full_wrench_matrix(params)
        n = client.getNumJoints(body)
        self.links = list(range(n))
        masses = np.array([client.getDynamicsInfo(body, i)[0] for i in range(-1, n)])
        self.mass_fractions = masses / masses.sum()
        self._thrust = np.zeros(len(THRUSTER_NAMES))
        self._thrust_wrench = np.zeros(6)
        self.last_drag = np.zeros(6)
        self.com_offset = np.zeros(3)  # system centre of mass in the hull frame
        self._zero3 = np.zeros(3)

    @property
    def thrust(self) -> NDArray[np.float64]:
        """Thrust of each thruster (5,), N (after saturation)."""
        return self._thrust

    @thrust.setter
    def thrust(self, f: NDArray[np.float64]) -> None:
        self._thrust = np.asarray(f, float)
        self._thrust_wrench = self.w6 @ self._thrust

    def update_com(self) -> None:
        """Recompute the system centre of mass (hull + arm) in the hull frame.

        Called at the control rate: the arm moves slowly compared with the
        hydrodynamics step, so the buoyancy point is refreshed there.
        """
        pos, orn = self.pb.getBasePositionAndOrientation(self.body)
        link_pos = np.array([pos] + [s[0] for s in self.pb.getLinkStates(self.body, self.links)])
        com = self.mass_fractions @ link_pos
        self.com_offset = quat_to_matrix(orn).T @ (com - np.asarray(pos))

    def apply(self, water_velocity: NDArray[np.float64]) -> None:
        """Compute and apply every hydrodynamic and thrust force for the next step."""
        pb, body = self.pb, self.body
        pos, orn = pb.getBasePositionAndOrientation(body)
        lin, ang = pb.getBaseVelocity(body)
        r = quat_to_matrix(orn)
        rt = r.T
        nu = np.empty(6)
        nu[:3] = rt @ (np.asarray(lin) - water_velocity)
        nu[3:] = rt @ np.asarray(ang)
        drag = -self.dl * nu - self.dq * np.abs(nu) * nu
        self.last_drag = drag
        wrench = drag + self._thrust_wrench
        force_w = r @ wrench[:3]
        b = self.buoyancy
        force_w[2] += b
        # buoyancy acts h_B above the centre of mass of the whole system (hull + arm),
        # so the arm is neutrally buoyant with the hull and roll/pitch self-right
        r_cob = r @ self.com_offset + r[:, 2] * self.p.cob_height
        torque_w = r @ wrench[3:]
        torque_w[0] += r_cob[1] * b  # r_cob x (0, 0, b)
        torque_w[1] -= r_cob[0] * b
        pb.applyExternalForce(body, -1, force_w.tolist(), pos, _WORLD_FRAME)
        pb.applyExternalTorque(body, -1, torque_w.tolist(), _WORLD_FRAME)


class VelocityController:
    """4-DoF body-velocity controller: PID plus damping feed-forward, then allocation.

    Parameters
    ----------
    params : VehicleParams
    kp, ki, kd : array-like, shape (4,)
        Gains on the (surge, sway, heave, yaw-rate) velocity errors.
    """

    def __init__(
        self,
        params: VehicleParams,
        kp: ArrayLike = (300.0, 300.0, 300.0, 120.0),
        ki: ArrayLike = (60.0, 60.0, 60.0, 20.0),
        kd: ArrayLike = (0.0, 0.0, 0.0, 0.0),
        i_limit: ArrayLike = (40.0, 14.0, 40.0, 15.0),
    ) -> None:
        self.p = params
        self.kp = check_array("kp", kp, shape=(4,))
        self.ki = check_array("ki", ki, shape=(4,))
        self.kd = check_array("kd", kd, shape=(4,))
        self.i_limit = check_array("i_limit", i_limit, shape=(4,))
        self.b = allocation_matrix(params)
        self.b_pinv = cast("NDArray[np.float64]", np.linalg.pinv(self.b))
        self.f_max = np.asarray(params.thruster_max, float)
        idx = [0, 1, 2, 5]
        self.dl = np.asarray(params.linear_damping, float)[idx]
        self.dq = np.asarray(params.quadratic_damping, float)[idx]
        self.reset()

    def reset(self) -> None:
        """Clear the integral and derivative memory."""
        self.integral = np.zeros(4)
        self.prev_error: NDArray[np.float64] | None = None
        self.tau = np.zeros(4)

    def update(self, setpoint: NDArray[np.float64], velocity: NDArray[np.float64], dt: float) -> NDArray[np.float64]:
        """Thrusts ``(5,)`` for the set-point and measured ``(u, v, w, r)`` velocity."""
        if dt <= 0:
            raise ValidationError(f"Expected a positive controller dt, got {dt!r}")
        e = setpoint - velocity
        self.integral = np.clip(self.integral + self.ki * e * dt, -self.i_limit, self.i_limit)
        de = np.zeros(4) if self.prev_error is None else (e - self.prev_error) / dt
        self.prev_error = e
        ff = self.dl * setpoint + self.dq * np.abs(setpoint) * setpoint
        self.tau = ff + self.kp * e + self.integral + self.kd * de
        return allocate(self.tau, self.b_pinv, self.f_max)
