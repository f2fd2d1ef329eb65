r"""ARM5E-like arm on the vehicle's front: joint limits, velocity limits, Cartesian control.

End-effector velocity control (Carrera et al. 2013, §2) maps a Cartesian
set-point to joint velocities through the pseudo-inverse of the Jacobian,
after removing the motion the vehicle itself gives the end effector:

.. math::

    \dot q = J_a^{+} \left( \begin{bmatrix} v^*_{ee} \\ \omega^*_{roll} \end{bmatrix}
      - \begin{bmatrix} v_b + \omega_b \times (p_{ee} - p_b) \\ \hat x_{tool}^\top \omega_b \end{bmatrix}
      \right)

with :math:`J_a` (4, 4) the linear rows and the tool-axis angular row of
PyBullet's ``calculateJacobian`` for the arm joints (PyBullet returns the
arm columns of a floating-base Jacobian in the base frame; they are rotated
to the world frame here).  A damped pseudo-inverse keeps :math:`\dot q`
bounded near singularities, and the result is scaled uniformly into the
joint velocity limits and zeroed where it would push through a joint limit.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

if TYPE_CHECKING:
    from ._bullet import BulletClient

from cogskills.geometry import quat_to_matrix, rot_z
from cogskills.validation import check_array

from ._urdf import ARM_JOINTS, V_TIP

__all__ = ["Arm", "READY_POSE", "tip_in_vehicle"]

#: a folded-forward configuration from which the valve panel is reachable
READY_POSE = np.array([0.0, 0.7, -0.9, 0.0])

_VELOCITY_CONTROL = 0  # pybullet.VELOCITY_CONTROL
#: arm geometry (m), as in scenarios._urdf: mount on the hull, slew link, upper arm, forearm, wrist + tool tip
_MOUNT = np.array([0.80, 0.0, -0.30])
_SEGMENTS = (0.10, 0.35, 0.30, 0.06 + V_TIP)


def _ry_neg(a: float) -> NDArray[np.float64]:
    """Rotation by ``a`` about -y (the elevation and elbow axes: positive raises)."""
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0.0, -s], [0.0, 1.0, 0.0], [s, 0.0, c]])


def _rx(a: float) -> NDArray[np.float64]:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def tip_in_vehicle(q: ArrayLike, tool: str = "vgripper_ft") -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Forward kinematics: tool-tip position (3,) and rotation (3, 3) in the vehicle frame.

    Used to plan a stand-off pose (where the hull must be for the arm, at
    ``q``, to put the tip at a point); checked against PyBullet in the tests.
    """
    q = np.asarray(q, float)
    r = rot_z(float(q[0]))
    p = _MOUNT + r @ np.array([_SEGMENTS[0], 0.0, 0.0])
    r = r @ _ry_neg(q[1])
    p = p + r @ np.array([_SEGMENTS[1], 0.0, 0.0])
    r = r @ _ry_neg(q[2])
    p = p + r @ np.array([_SEGMENTS[2], 0.0, 0.0])
    r = r @ _rx(q[3])
    tip = _SEGMENTS[3] if tool == "vgripper_ft" else 0.06 + 0.10
    p = p + r @ np.array([tip, 0.0, 0.0])
    return p, r


_POSITION_CONTROL = 2  # pybullet.POSITION_CONTROL


class Arm:
    """The four arm joints (slew, elevation, elbow, roll) and the tool of one I-AUV body.

    Parameters
    ----------
    client : scenarios._bullet.BulletClient
    body : int
        The vehicle multibody loaded from ``scenarios._urdf.urdf_path``.
    tool : str
        ``"vgripper_ft"`` or ``"jaw"``.
    max_torque : float
        Motor torque limit of each arm joint, N m.
    damping : float
        Damping of the pseudo-inverse (:math:`\\lambda` in
        :math:`J^\\top (J J^\\top + \\lambda^2 I)^{-1}`).
    """

    def __init__(
        self, client: BulletClient, body: int, tool: str, *, max_torque: float = 60.0, damping: float = 0.02
    ) -> None:
        self.pb = client
        self.body = body
        self.tool = tool
        names = {client.getJointInfo(body, i)[1].decode(): i for i in range(client.getNumJoints(body))}
        self.joint_names = tuple(j[0] for j in ARM_JOINTS)
        self.joints = [names[n] for n in self.joint_names]
        self.lower = np.array([j[2] for j in ARM_JOINTS])
        self.upper = np.array([j[3] for j in ARM_JOINTS])
        self.max_velocity = np.array([j[4] for j in ARM_JOINTS])
        self.ft_joint = names["ft_sensor"]
        self.tip_link = names["tool_tip_joint"]
        self.jaw_joints = [names[n] for n in ("jaw_left", "jaw_right") if n in names]
        #: every movable joint in index order (what calculateJacobian expects)
        self.movable = [i for i in range(client.getNumJoints(body)) if client.getJointInfo(body, i)[2] != 4]
        self._arm_cols = [self.movable.index(j) for j in self.joints]
        self.max_torque = float(max_torque)
        self.damping = float(damping)
        self.jaw_closed = False
        client.enableJointForceTorqueSensor(body, self.ft_joint, True)
        self.command = np.zeros(4)

    # ------------------------------------------------------------------ state
    def joint_state(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """True positions and velocities of the four arm joints."""
        st = self.pb.getJointStates(self.body, self.joints)
        return np.array([s[0] for s in st]), np.array([s[1] for s in st])

    def jaw_opening(self) -> float:
        """Distance between the jaw fingers' inner faces, m (0 without a jaw)."""
        if not self.jaw_joints:
            return 0.0
        return float(sum(s[0] for s in self.pb.getJointStates(self.body, self.jaw_joints)))

    def tip_pose(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """World position (3,) and rotation matrix (3, 3) of the tool tip."""
        ls = self.pb.getLinkState(self.body, self.tip_link, computeForwardKinematics=1)
        return np.asarray(ls[4]), quat_to_matrix(ls[5])

    def wrench(self) -> NDArray[np.float64]:
        """Raw reaction wrench ``(Fx, Fy, Fz, Mx, My, Mz)`` at the wrist sensor joint."""
        return np.asarray(self.pb.getJointState(self.body, self.ft_joint)[2], float)

    def reset(self, q: ArrayLike = READY_POSE) -> None:
        """Teleport the joints to ``q (4,)`` at rest and open the jaw."""
        q = check_array("q", q, shape=(4,))
        for j, v in zip(self.joints, np.clip(q, self.lower, self.upper)):
            self.pb.resetJointState(self.body, j, float(v), 0.0)
        for j in self.jaw_joints:
            self.pb.resetJointState(self.body, j, 0.05, 0.0)
        self.command = np.zeros(4)
        self.jaw_closed = False
        self.apply()

    # --------------------------------------------------------------- control
    def set_joint_velocity(self, qdot: ArrayLike) -> None:
        """Joint velocity set-point (4,), clipped to limits (applied by :meth:`apply`)."""
        qdot = check_array("arm velocity", qdot, shape=(4,))
        scale = np.max(np.abs(qdot) / self.max_velocity)
        if scale > 1.0:
            qdot = qdot / scale
        self.command = qdot

    def jacobian(self, q: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """World-frame linear and angular Jacobians of the tip, each (3, 4) over the arm joints."""
        n = len(self.movable)
        qs = [0.0] * n
        for col, v in zip(self._arm_cols, q):
            qs[col] = float(v)
        for j, c in zip(self.jaw_joints, [self.movable.index(j) for j in self.jaw_joints]):
            qs[c] = float(self.pb.getJointState(self.body, j)[0])
        lin, ang = self.pb.calculateJacobian(self.body, self.tip_link, [0.0, 0.0, 0.0], qs, [0.0] * n, [0.0] * n)
        lin, ang = np.asarray(lin), np.asarray(ang)
        off = lin.shape[1] - n  # 6 base columns for a floating base
        cols = [off + c for c in self._arm_cols]
        _, orn = self.pb.getBasePositionAndOrientation(self.body)
        r = quat_to_matrix(orn) if off else np.eye(3)
        return r @ lin[:, cols], r @ ang[:, cols]

    def ee_velocity_to_joints(
        self, v_ee: NDArray[np.float64], w_roll: float, base_motion: bool = True
    ) -> NDArray[np.float64]:
        """Joint velocities (4,) for a world tip velocity ``v_ee (3,)`` and roll rate."""
        q, _ = self.joint_state()
        jl, ja = self.jacobian(q)
        p_tip, r_tip = self.tip_pose()
        target = np.concatenate([v_ee, [w_roll]])
        if base_motion:
            pb_, _ = self.pb.getBasePositionAndOrientation(self.body)
            vb, wb = self.pb.getBaseVelocity(self.body)
            wb = np.asarray(wb)
            carried = np.asarray(vb) + np.cross(wb, p_tip - np.asarray(pb_))
            target = target - np.concatenate([carried, [r_tip[:, 0] @ wb]])
        j = np.vstack([jl, r_tip[:, 0] @ ja])
        lam2 = self.damping**2
        qdot: NDArray[np.float64] = j.T @ np.linalg.solve(j @ j.T + lam2 * np.eye(4), target)
        # do not push through joint limits
        at_low = (q <= self.lower + 0.02) & (qdot < 0)
        at_high = (q >= self.upper - 0.02) & (qdot > 0)
        qdot[at_low | at_high] = 0.0
        return qdot

    def set_jaw(self, closed: bool) -> None:
        """Close or open the jaw (no-op for the passive V-gripper)."""
        self.jaw_closed = bool(closed)

    def apply(self) -> None:
        """Send the motor commands for the next physics steps."""
        q = np.array([s[0] for s in self.pb.getJointStates(self.body, self.joints)])
        qdot = self.command.copy()
        qdot[((q <= self.lower) & (qdot < 0)) | ((q >= self.upper) & (qdot > 0))] = 0.0
        self.pb.setJointMotorControlArray(
            self.body,
            self.joints,
            _VELOCITY_CONTROL,
            targetVelocities=qdot.tolist(),
            forces=[self.pb.motor_force(self.max_torque)] * 4,
        )
        if self.jaw_joints:
            target = 0.0 if self.jaw_closed else 0.05
            self.pb.setJointMotorControlArray(
                self.body,
                self.jaw_joints,
                _POSITION_CONTROL,
                targetPositions=[target] * 2,
                forces=[self.pb.motor_force(30.0)] * 2,
                positionGains=[0.3, 0.3],
            )
