"""A MuJoCo simulation that answers the PyBullet calls the I-AUV, the valve and the pick worlds make.

The robot (:class:`~scenarios.iauv.IAUV`: its arm, hydrodynamics, navigation,
F/T sensor, laser and detector) and the valve world's rules talk to their
simulation through a small set of PyBullet calls.  :class:`MujocoClient`
implements exactly that set on a MuJoCo model generated from the same URDF
files (:mod:`scenarios._mjcf`), so the same robot code runs on either
engine, as Santos et al. run one set of skills against the simulator and
the vehicle through one interface.  Each call keeps PyBullet's meaning:

* ``loadURDF`` adds a robot and recompiles the model (the state of the
  robots already loaded is kept); link ``-1`` is a robot's base, link
  ``i`` the child link of its ``i``-th joint;
* ``step`` integrates ``substeps`` MuJoCo steps of ``time_step`` under the
  external forces and torques applied since the previous call (PyBullet's
  zero-order hold), then clears them;
* a velocity motor (``setJointMotorControl*`` in velocity mode) with target
  ``v`` and force limit ``F`` is a constraint, as PyBullet's: the joint's
  motor tendon (:func:`scenarios._mjcf._motor`) gets the dry friction ``F``
  and its reference joint the velocity ``v``, so the joint is held at ``v``
  up to ``F`` (a valve's friction is the motor held at zero);
* a position motor (Bullet's multibody motor: gain ``kp``, force limit ``F``) is
  the same constraint with its target velocity ``kp (q* - q) / dt`` set before
  every integration step, as Bullet sets it; a floating base's ``linearDamping``
  and ``angularDamping`` are Bullet's multibody damping, a force ``-m d (1 + |v|) v``
  and a torque ``-I d (1 + |w|) w`` every integration step; a link's friction
  (``changeDynamics``) becomes Bullet's combined coefficients on explicit contact
  pairs (:mod:`scenarios._mjcf`);
* ``getJointState`` of a fixed joint reads the force and torque sensors at its
  child link's centre of mass, the reaction PyBullet reports (same sign: the
  child's subtree on its parent);
* ``rayTestBatch`` casts against collision shapes only; ``getAABB`` bounds a
  link's boxes and cylinders exactly (PyBullet pads its boxes by a collision margin)
  and a convex hull as PyBullet does (its vertex box padded by :data:`HULL_AABB_MARGIN`).
"""

# This module is over 600 lines: it is one class answering PyBullet's call set, one method per
# call, and a call's translation reads best beside the others it shares the model's indices with.
from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cogskills.validation import ValidationError

from ._mjcf import COLLISION_GROUP, DEFAULT_FRICTION, Friction, PlacedRobot, UrdfRobot, mjcf, parse_urdf

__all__ = ["MujocoClient", "mujoco_available", "write_png"]

_VELOCITY_CONTROL = 0
_POSITION_CONTROL = 2
_WORLD_FRAME = 2
_INERTIA_FROM_FILE = 2
#: PyBullet's padding of a convex hull's bounding box (its collision margin, twice), m (measured)
HULL_AABB_MARGIN = 0.002
_JOINT_TYPE = {"revolute": 0, "continuous": 0, "prismatic": 1, "fixed": 4}


def mujoco_available() -> bool:
    """Whether the ``mujoco`` package can be imported."""
    try:
        import mujoco  # noqa: F401
    except ImportError:
        return False
    return True


def write_png(image: NDArray[np.uint8], path: str | os.PathLike[str]) -> Path:
    """Write an RGB image (height, width, 3) as a PNG at ``path`` (parent folders created)."""
    from PIL import Image  # matplotlib's own dependency

    from cogskills._atomic import atomic_file, is_png_file

    out = Path(path)
    with atomic_file(out, overwrite=True, is_ours=is_png_file, what="a PNG image") as fh:
        Image.fromarray(np.asarray(image, dtype=np.uint8)).save(fh, format="PNG")
    return out


def _xyzw(wxyz: ArrayLike) -> tuple[float, float, float, float]:
    w, x, y, z = np.asarray(wxyz, float).tolist()
    return (x, y, z, w)


def _wxyz(xyzw: ArrayLike) -> NDArray[np.float64]:
    q = np.asarray(xyzw, float)
    return np.array([q[3], q[0], q[1], q[2]])


@dataclass
class _Loaded:
    """One loaded robot and where its parts sit in the compiled model."""

    placed: PlacedRobot
    base: int = -1
    qadr: int = -1  # the free joint's qpos address (-1: fixed base)
    dadr: int = -1  # its dof address
    links: list[int] = field(default_factory=list)  # MuJoCo body of each joint's child link
    joint_q: list[int] = field(default_factory=list)  # qpos address per joint (-1 fixed)
    joint_d: list[int] = field(default_factory=list)  # dof address per joint (-1 fixed)
    tendons: list[int] = field(default_factory=list)  # motor tendon per joint (-1 fixed)
    refs: list[int] = field(default_factory=list)  # dof of the motor's reference joint (-1 fixed)
    sensors: list[int] = field(default_factory=list)  # sensordata address of force then torque (-1)

    @property
    def robot(self) -> UrdfRobot:
        return self.placed.robot


class MujocoClient:
    """One MuJoCo model and its data, behind PyBullet's calls (see the module docstring).

    Parameters
    ----------
    time_step : float
        MuJoCo's integration step, s (PyBullet's internal step, 1/240).
    substeps : int
        Integration steps per :meth:`step` (forces applied before a call act
        over all of them, so the hydrodynamics run at ``1 / (time_step * substeps)`` Hz).
    """

    gui = False

    def __init__(self, *, time_step: float = 1.0 / 240.0, substeps: int = 4) -> None:
        if not time_step > 0 or not math.isfinite(time_step):
            raise ValidationError(f"Expected a positive time_step in seconds, got {time_step!r}")
        if isinstance(substeps, bool) or not isinstance(substeps, int) or substeps < 1:
            raise ValidationError(f"Expected substeps as an integer >= 1, got {substeps!r}")
        try:
            import mujoco
        except ImportError as exc:
            raise ValidationError("engine='mujoco' needs the mujoco package: pip install 'cogskills[mujoco]'") from exc
        self._mj = mujoco
        self.time_step = float(time_step)
        self.substeps = int(substeps)
        self._gravity = (0.0, 0.0, -9.81)
        self._bodies: list[_Loaded] = []
        self.model: Any = None
        self.data: Any = None
        self._scratch: Any = None
        self._xfrc: NDArray[np.float64] = np.zeros((0, 6))
        self._motor_tau: NDArray[np.float64] | None = None
        self._geom_owner: NDArray[np.int64] = np.zeros((0, 2), dtype=np.int64)
        self._ray_groups = np.zeros(6, dtype=np.uint8)
        self._ray_groups[COLLISION_GROUP] = 1
        self._geom_id = np.zeros(1, dtype=np.int32)
        #: Bullet's velocity damping of a floating base: uid -> (linear, angular), 1/s
        self._damping: dict[int, tuple[float, float]] = {}
        #: position motors: (uid, joint) -> (target, position gain, velocity gain)
        self._position: dict[tuple[int, int], tuple[float, float, float]] = {}

    # ------------------------------------------------------------ model
    @property
    def step_duration(self) -> float:
        """Simulated seconds advanced by one :meth:`step`."""
        return self.time_step * self.substeps

    def motor_force(self, force: float) -> float:
        """The ``force=`` of a motor command for a real limit of ``force`` (MuJoCo's limits are real)."""
        return float(force)

    def mjcf(self) -> str:
        """The MJCF text of the world as loaded so far."""
        return mjcf([b.placed for b in self._bodies], time_step=self.time_step, gravity=self._gravity)

    def loadURDF(
        self,
        fileName: str,
        basePosition: Sequence[float] = (0.0, 0.0, 0.0),
        baseOrientation: Sequence[float] = (0.0, 0.0, 0.0, 1.0),
        useFixedBase: bool = False,
        flags: int = 0,
    ) -> int:
        """Add the robot of the URDF file; its unique id (0, 1, ... in load order)."""
        if not flags & _INERTIA_FROM_FILE:
            raise ValidationError("loadURDF flags: the MuJoCo world reads inertia from the file; pass flags=2")
        robot = parse_urdf(Path(fileName).read_text(encoding="utf-8"))
        return self.load_robot(robot, basePosition, baseOrientation, fixed_base=useFixedBase)

    def load_robot(
        self,
        robot: UrdfRobot,
        position: Sequence[float] = (0.0, 0.0, 0.0),
        orientation: Sequence[float] = (0.0, 0.0, 0.0, 1.0),
        *,
        fixed_base: bool = False,
        frictions: Mapping[str, Friction] | None = None,
    ) -> int:
        """Add a parsed robot (or a body described in code) at ``position (3,)``, ``orientation`` (x, y, z, w).

        ``frictions`` gives links (by name) a friction other than PyBullet's default at
        once (as :meth:`changeDynamics` would, without recompiling for each).  Returns
        its unique id, as :meth:`loadURDF`.
        """
        uid = len(self._bodies)
        if uid >= 16:
            raise ValidationError("loadURDF: at most 16 robots in one MuJoCo world (one contact bit each)")
        placed = PlacedRobot(
            prefix=f"b{uid}",
            robot=robot,
            position=(float(position[0]), float(position[1]), float(position[2])),
            quaternion=tuple(float(v) for v in _wxyz(orientation)),  # type: ignore[arg-type]
            fixed_base=bool(fixed_base),
            contact_bit=1 << uid,
            frictions={k: v for k, v in (frictions or {}).items() if v != DEFAULT_FRICTION},
        )
        self._bodies.append(_Loaded(placed))
        self._compile()
        return uid

    def _compile(self) -> None:
        mj = self._mj
        saved: dict[str, tuple[NDArray[np.float64], NDArray[np.float64]]] = {}
        if self.model is not None:
            for j in range(self.model.njnt):
                qa, da = self.model.jnt_qposadr[j], self.model.jnt_dofadr[j]
                nq, nd = (7, 6) if self.model.jnt_type[j] == mj.mjtJoint.mjJNT_FREE else (1, 1)
                saved[mj.mj_id2name(self.model, mj.mjtObj.mjOBJ_JOINT, j)] = (
                    self.data.qpos[qa : qa + nq].copy(),
                    self.data.qvel[da : da + nd].copy(),
                )
            friction = self.model.tendon_frictionloss.copy()
        model = mj.MjModel.from_xml_string(self.mjcf())
        data = mj.MjData(model)
        for name, (q, v) in saved.items():
            j = mj.mj_name2id(model, mj.mjtObj.mjOBJ_JOINT, name)
            data.qpos[model.jnt_qposadr[j] : model.jnt_qposadr[j] + len(q)] = q
            data.qvel[model.jnt_dofadr[j] : model.jnt_dofadr[j] + len(v)] = v
        if saved:
            # the robots loaded earlier come first in the model: their motor tendons keep their indices
            model.tendon_frictionloss[: len(friction)] = friction
        self.model, self.data, self._scratch = model, data, mj.MjData(model)
        self._xfrc = np.zeros((model.nbody, 6))
        self._motor_tau = None
        self._index()
        mj.mj_forward(model, data)

    def _index(self) -> None:
        mj, m = self._mj, self.model
        owner = np.full((m.ngeom, 2), -1, dtype=np.int64)
        for uid, b in enumerate(self._bodies):
            p = b.placed.prefix
            b.base = mj.mj_name2id(m, mj.mjtObj.mjOBJ_BODY, f"{p}/{b.robot.root}")
            owner[m.geom_bodyid == b.base] = (uid, -1)
            if not b.placed.fixed_base:
                j = mj.mj_name2id(m, mj.mjtObj.mjOBJ_JOINT, f"{p}/base")
                b.qadr, b.dadr = int(m.jnt_qposadr[j]), int(m.jnt_dofadr[j])
            b.links, b.joint_q, b.joint_d, b.tendons, b.refs, b.sensors = [], [], [], [], [], []
            for k, jt in enumerate(b.robot.joints):
                body = mj.mj_name2id(m, mj.mjtObj.mjOBJ_BODY, f"{p}/{jt.child}")
                b.links.append(body)
                owner[m.geom_bodyid == body] = (uid, k)
                j = mj.mj_name2id(m, mj.mjtObj.mjOBJ_JOINT, f"{p}/{jt.name}")
                b.joint_q.append(int(m.jnt_qposadr[j]) if j >= 0 else -1)
                b.joint_d.append(int(m.jnt_dofadr[j]) if j >= 0 else -1)
                b.tendons.append(mj.mj_name2id(m, mj.mjtObj.mjOBJ_TENDON, f"{p}/{jt.name}"))
                r = mj.mj_name2id(m, mj.mjtObj.mjOBJ_JOINT, f"{p}/{jt.name}/ref")
                b.refs.append(int(m.jnt_dofadr[r]) if r >= 0 else -1)
                s = mj.mj_name2id(m, mj.mjtObj.mjOBJ_SENSOR, f"{p}/{jt.name}/force")
                b.sensors.append(int(m.sensor_adr[s]) if s >= 0 else -1)
        self._geom_owner = owner

    def _robot(self, uid: int) -> _Loaded:
        if self.model is None:
            raise RuntimeError("this MuJoCo client is closed or empty")
        if not 0 <= int(uid) < len(self._bodies):
            raise ValidationError(f"unknown body id {uid!r}; loaded: 0..{len(self._bodies) - 1}")
        return self._bodies[int(uid)]

    def _link_body(self, uid: int, link: int) -> int:
        b = self._robot(uid)
        return b.base if link < 0 else b.links[link]

    # ------------------------------------------------------------ descriptions
    def getNumJoints(self, bodyUniqueId: int) -> int:
        """Number of joints (links besides the base) of a robot."""
        return len(self._robot(bodyUniqueId).robot.joints)

    def getJointInfo(self, bodyUniqueId: int, jointIndex: int) -> tuple[Any, ...]:
        """PyBullet's joint-information tuple (name and link name as bytes, type 0/1/4, limits ...)."""
        b = self._robot(bodyUniqueId)
        j = b.robot.joints[jointIndex]
        parent = next((k for k, o in enumerate(b.robot.joints) if o.child == j.parent), -1)
        # PyBullet's limits of a joint without any: lower 0, upper -1
        lower, upper = (0.0, -1.0) if j.kind == "fixed" else (j.lower, j.upper)
        return (
            jointIndex,
            j.name.encode(),
            _JOINT_TYPE[j.kind],
            b.joint_q[jointIndex],
            b.joint_d[jointIndex],
            0,
            0.0,
            0.0,
            lower,
            upper,
            j.effort,
            j.velocity,
            j.child.encode(),
            j.axis,
            j.xyz,
            _xyzw(self._mj_quat(j.rpy)),
            parent,
        )

    @staticmethod
    def _mj_quat(rpy: Sequence[float]) -> NDArray[np.float64]:
        from ._mjcf import rpy_to_quat

        return rpy_to_quat(rpy)

    def getDynamicsInfo(self, bodyUniqueId: int, linkIndex: int) -> tuple[Any, ...]:
        """``(mass, lateral friction, local inertia diagonal, inertial position, inertial orientation, ...)``."""
        b = self._robot(bodyUniqueId)
        name = b.robot.root if linkIndex < 0 else b.robot.joints[linkIndex].child
        lk = b.robot.links[name]
        f = b.placed.friction(name)
        return (
            lk.mass,
            f.lateral,
            lk.inertia,
            lk.com,
            (0.0, 0.0, 0.0, 1.0),
            0.0,
            f.rolling,
            f.spinning,
            -1.0,
            -1.0,
            2,
            0.0,
        )

    def changeDynamics(self, bodyUniqueId: int, linkIndex: int, **options: float) -> None:
        """Friction (``lateralFriction``, ``spinningFriction``, ``rollingFriction``) and damping.

        A changed friction recompiles the model (the state is kept): its collision
        shapes then collide through explicit contact pairs with Bullet's combined
        coefficients (:class:`scenarios._mjcf.Friction`).  ``linearDamping`` and
        ``angularDamping`` are Bullet's multibody damping of a floating base (a force
        ``-m d (1 + |v|) v`` and a torque ``-I d (1 + |w|) w`` every step); on any other
        link only zero (MuJoCo's bodies have no damping of their own).
        """
        uid, link = int(bodyUniqueId), int(linkIndex)
        b = self._robot(uid)
        keys = {"lateralFriction": "lateral", "spinningFriction": "spinning", "rollingFriction": "rolling"}
        changed: dict[str, float] = {}
        for key, value in options.items():
            if key in keys:
                changed[keys[key]] = float(value)
            elif key in ("linearDamping", "angularDamping"):
                if float(value) != 0.0 and (link != -1 or b.placed.fixed_base):
                    raise ValidationError(f"changeDynamics {key}: the MuJoCo world damps floating bases only")
                lin, ang = self._damping.get(uid, (0.0, 0.0))
                lin, ang = (float(value), ang) if key == "linearDamping" else (lin, float(value))
                self._damping[uid] = (lin, ang)
                if lin == ang == 0.0:
                    del self._damping[uid]
            else:
                raise ValidationError(f"changeDynamics {key}={value!r} has no MuJoCo translation here")
        if changed:
            name = b.robot.root if link < 0 else b.robot.joints[link].child
            old = b.placed.friction(name)
            new = Friction(**{**{k: getattr(old, k) for k in keys.values()}, **changed})
            if new != old:
                frictions = {**b.placed.frictions, name: new}
                if new == DEFAULT_FRICTION:
                    del frictions[name]
                b.placed = replace(b.placed, frictions=frictions)
                self._compile()

    def enableJointForceTorqueSensor(self, bodyUniqueId: int, jointIndex: int, enableSensor: bool = True) -> None:
        """The sensor of a fixed joint is always on (generated in the MJCF)."""
        if self._robot(bodyUniqueId).sensors[jointIndex] < 0:
            raise ValidationError(f"joint {jointIndex} has no force/torque sensor (fixed joints only)")

    def setGravity(self, x: float, y: float, z: float) -> None:
        """Gravity, m/s², world frame."""
        self._gravity = (float(x), float(y), float(z))
        if self.model is not None:
            self.model.opt.gravity[:] = self._gravity

    @staticmethod
    def getQuaternionFromEuler(euler: Sequence[float]) -> tuple[float, float, float, float]:
        """``(x, y, z, w)`` of roll-pitch-yaw (``Rz Ry Rx``), as PyBullet."""
        from ._mjcf import rpy_to_quat

        return _xyzw(rpy_to_quat(euler))

    # ------------------------------------------------------------ state
    def getBasePositionAndOrientation(self, bodyUniqueId: int) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """Base position and orientation ``(x, y, z, w)`` (the bases' inertial origins are their frames)."""
        b = self._robot(bodyUniqueId)
        d = self.data
        if b.qadr >= 0:
            q = d.qpos[b.qadr : b.qadr + 7]
            return (float(q[0]), float(q[1]), float(q[2])), _xyzw(q[3:7])
        return tuple(float(v) for v in d.xpos[b.base]), _xyzw(d.xquat[b.base])

    def getBaseVelocity(self, bodyUniqueId: int) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """Base linear and angular velocity, world frame."""
        b = self._robot(bodyUniqueId)
        if b.dadr < 0:
            return (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
        v = self.data.qvel[b.dadr : b.dadr + 6]
        rot = self.data.xmat[b.base].reshape(3, 3)
        return tuple(v[:3].tolist()), tuple((rot @ v[3:]).tolist())

    def resetBasePositionAndOrientation(
        self, bodyUniqueId: int, posObj: Sequence[float], ornObj: Sequence[float]
    ) -> None:
        """Teleport a floating base."""
        b = self._robot(bodyUniqueId)
        if b.qadr < 0:  # a fixed base hangs from the world: move where it hangs
            pos = tuple(float(v) for v in posObj)
            quat = tuple(float(v) for v in _wxyz(ornObj))
            b.placed = replace(b.placed, position=pos, quaternion=quat)  # type: ignore[arg-type]
            self.model.body_pos[b.base] = pos
            self.model.body_quat[b.base] = quat
        else:
            self.data.qpos[b.qadr : b.qadr + 3] = posObj
            self.data.qpos[b.qadr + 3 : b.qadr + 7] = _wxyz(ornObj)
        self._teleported()

    def resetBaseVelocity(
        self, objectUniqueId: int, linearVelocity: Sequence[float], angularVelocity: Sequence[float]
    ) -> None:
        """Set a floating base's world linear and angular velocity."""
        b = self._robot(objectUniqueId)
        if b.dadr < 0:
            return
        rot = self.data.xmat[b.base].reshape(3, 3)
        self.data.qvel[b.dadr : b.dadr + 3] = linearVelocity
        self.data.qvel[b.dadr + 3 : b.dadr + 6] = rot.T @ np.asarray(angularVelocity, float)
        self._teleported()

    def resetJointState(
        self, bodyUniqueId: int, jointIndex: int, targetValue: float, targetVelocity: float = 0.0
    ) -> None:
        """Teleport one joint."""
        b = self._robot(bodyUniqueId)
        if b.joint_q[jointIndex] < 0:
            raise ValidationError(f"resetJointState: joint {jointIndex} is fixed")
        self.data.qpos[b.joint_q[jointIndex]] = targetValue
        self.data.qvel[b.joint_d[jointIndex]] = targetVelocity
        self._teleported()

    def _teleported(self) -> None:
        """After a reset of the state: clear everything else MuJoCo keeps (the solver's warm
        start, the time), so that a reset world does not depend on what ran before it, and
        bring every derived quantity to the new state."""
        mj, m, d = self._mj, self.model, self.data
        qpos, qvel = d.qpos.copy(), d.qvel.copy()
        mj.mj_resetData(m, d)
        d.qpos[:], d.qvel[:] = qpos, qvel
        for b in self._bodies:
            for dof in b.refs:
                if dof >= 0:  # a reference joint's angle is no state of the world (its velocity is)
                    d.qpos[m.jnt_qposadr[m.dof_jntid[dof]]] = 0.0
        self._motor_tau = None
        mj.mj_forward(m, d)

    def getJointState(self, bodyUniqueId: int, jointIndex: int) -> tuple[Any, ...]:
        """``(position, velocity, reaction wrench (6,), motor torque)``; the wrench is read at fixed joints."""
        b = self._robot(bodyUniqueId)
        d = self.data
        if b.joint_q[jointIndex] < 0:
            s = b.sensors[jointIndex]
            wrench = (0.0,) * 6 if s < 0 else tuple(float(v) for v in d.sensordata[s : s + 6])
            return 0.0, 0.0, wrench, 0.0
        t = b.tendons[jointIndex]
        torque = float(self._motor_torques()[t]) if t >= 0 else 0.0
        return float(d.qpos[b.joint_q[jointIndex]]), float(d.qvel[b.joint_d[jointIndex]]), (0.0,) * 6, torque

    def _motor_torques(self) -> NDArray[np.float64]:
        """The force each motor's friction constraint applied on its joint in the last step, (ntendon,)."""
        if self._motor_tau is None:
            d = self.data
            tau = np.zeros(self.model.ntendon)
            mask = d.efc_type[: d.nefc] == self._mj.mjtConstraint.mjCNSTR_FRICTION_TENDON
            np.add.at(tau, d.efc_id[: d.nefc][mask], d.efc_force[: d.nefc][mask])
            self._motor_tau = tau
        return self._motor_tau

    def getJointStates(self, bodyUniqueId: int, jointIndices: Sequence[int]) -> list[tuple[Any, ...]]:
        """:meth:`getJointState` of each joint."""
        return [self.getJointState(bodyUniqueId, j) for j in jointIndices]

    def getLinkState(self, bodyUniqueId: int, linkIndex: int, computeForwardKinematics: int = 1) -> tuple[Any, ...]:
        """``(COM position, orientation, local COM, local orientation, frame position, frame orientation)``.

        The links' inertial frames are not rotated in the shipped files, so the COM
        orientation is the link frame's.
        """
        body = self._link_body(bodyUniqueId, linkIndex)
        d = self.data
        quat = _xyzw(d.xquat[body])
        com, local = tuple(d.xipos[body].tolist()), tuple(self.model.body_ipos[body].tolist())
        return com, quat, local, (0.0, 0.0, 0.0, 1.0), tuple(d.xpos[body].tolist()), quat

    def getLinkStates(self, bodyUniqueId: int, linkIndices: Sequence[int]) -> list[tuple[Any, ...]]:
        """:meth:`getLinkState` of each link."""
        return [self.getLinkState(bodyUniqueId, k) for k in linkIndices]

    # ------------------------------------------------------------ control
    def setJointMotorControl2(
        self,
        bodyUniqueId: int,
        jointIndex: int,
        controlMode: int,
        targetVelocity: float = 0.0,
        force: float = 0.0,
        targetPosition: float = 0.0,
        positionGain: float = 0.1,
        velocityGain: float = 1.0,
    ) -> None:
        """A velocity or position motor on one joint (:meth:`setJointMotorControlArray`)."""
        self.setJointMotorControlArray(
            bodyUniqueId,
            [jointIndex],
            controlMode,
            [targetVelocity],
            [force],
            targetPositions=[targetPosition],
            positionGains=[positionGain],
            velocityGains=[velocityGain],
        )

    def setJointMotorControlArray(
        self,
        bodyUniqueId: int,
        jointIndices: Sequence[int],
        controlMode: int,
        targetVelocities: Sequence[float] | None = None,
        forces: Sequence[float] | None = None,
        targetPositions: Sequence[float] | None = None,
        positionGains: Sequence[float] | None = None,
        velocityGains: Sequence[float] | None = None,
    ) -> None:
        """Velocity or position motors on several joints, force-limited (N m or N).

        Velocity mode holds each joint at its target velocity (rad/s or m/s).  Position
        mode is Bullet's multibody motor: at every integration step the joint is held,
        up to the force limit, at the velocity ``kp (target - q) / dt + (1 - kd) v``
        (``kp`` the position gain, default 0.1; ``kd`` the velocity gain, default 1; the
        target velocity zero), recomputed before each of the :meth:`step`'s sub-steps.
        """
        if controlMode not in (_VELOCITY_CONTROL, _POSITION_CONTROL):
            raise ValidationError("the MuJoCo world drives joints in velocity or position mode only")
        uid = int(bodyUniqueId)
        b = self._robot(uid)
        m, d = self.model, self.data
        n = len(jointIndices)
        vels = [0.0] * n if targetVelocities is None else list(targetVelocities)
        limits = [0.0] * n if forces is None else list(forces)
        targets = [0.0] * n if targetPositions is None else list(targetPositions)
        kps = [0.1] * n if positionGains is None else list(positionGains)
        kds = [1.0] * n if velocityGains is None else list(velocityGains)
        for k, j in enumerate(jointIndices):
            if b.tendons[j] < 0:
                raise ValidationError(f"joint {j} is fixed: it takes no motor")
            m.tendon_frictionloss[b.tendons[j]] = abs(float(limits[k]))
            if controlMode == _VELOCITY_CONTROL:
                self._position.pop((uid, int(j)), None)
                d.qvel[b.refs[j]] = float(vels[k])
            else:
                self._position[(uid, int(j))] = (float(targets[k]), float(kps[k]), float(kds[k]))

    def applyExternalForce(
        self, objectUniqueId: int, linkIndex: int, forceObj: Sequence[float], posObj: Sequence[float], flags: int
    ) -> None:
        """A world-frame force at a world point, held over the next :meth:`step`."""
        if flags != _WORLD_FRAME:
            raise ValidationError("applyExternalForce: the MuJoCo world takes world-frame forces (flags=2)")
        body = self._link_body(objectUniqueId, linkIndex)
        fx, fy, fz = (float(v) for v in forceObj)
        com = self.data.xipos[body]
        ax, ay, az = (float(posObj[0]) - com[0], float(posObj[1]) - com[1], float(posObj[2]) - com[2])
        row = self._xfrc[body]
        row[0] += fx
        row[1] += fy
        row[2] += fz
        row[3] += ay * fz - az * fy
        row[4] += az * fx - ax * fz
        row[5] += ax * fy - ay * fx

    def applyExternalTorque(self, objectUniqueId: int, linkIndex: int, torqueObj: Sequence[float], flags: int) -> None:
        """A world-frame torque, held over the next :meth:`step`."""
        if flags != _WORLD_FRAME:
            raise ValidationError("applyExternalTorque: the MuJoCo world takes world-frame torques (flags=2)")
        self._xfrc[self._link_body(objectUniqueId, linkIndex), 3:] += np.asarray(torqueObj, float)

    def step(self) -> None:
        """Integrate ``substeps`` steps under the applied forces, then clear them.

        With position motors or damped bodies each sub-step first sets the motors'
        velocities and the damping of the state it starts from, as Bullet does.
        """
        mj, m, d = self._mj, self.model, self.data
        if self._position or self._damping:
            for _ in range(self.substeps):
                self._substep_forces()
                mj.mj_step(m, d, 1)
        else:
            d.xfrc_applied[:] = self._xfrc
            mj.mj_step(m, d, self.substeps)
        d.xfrc_applied[:] = 0.0
        self._xfrc[:] = 0.0
        # mj_step leaves the frames of the state before its last integration: bring them to the new state
        self._motor_tau = None
        mj.mj_kinematics(m, d)
        mj.mj_comPos(m, d)

    def _substep_forces(self) -> None:
        """The position motors' velocities and the bases' damping for the next integration step."""
        m, d = self.model, self.data
        for (uid, j), (target, kp, kd) in self._position.items():
            b = self._bodies[uid]
            q, v = float(d.qpos[b.joint_q[j]]), float(d.qvel[b.joint_d[j]])
            d.qvel[b.refs[j]] = kp * (target - q) / self.time_step + (1.0 - kd) * v
        d.xfrc_applied[:] = self._xfrc
        for uid, (lin, ang) in self._damping.items():
            b = self._bodies[uid]
            v, w = d.qvel[b.dadr : b.dadr + 3], d.qvel[b.dadr + 3 : b.dadr + 6]  # world linear, body angular
            rot = d.xmat[b.base].reshape(3, 3)
            d.xfrc_applied[b.base, :3] -= m.body_mass[b.base] * lin * (1.0 + np.linalg.norm(v)) * v
            d.xfrc_applied[b.base, 3:] -= rot @ (m.body_inertia[b.base] * w) * ang * (1.0 + np.linalg.norm(w))

    stepSimulation = step

    # ------------------------------------------------------------ queries
    def calculateJacobian(
        self,
        bodyUniqueId: int,
        linkIndex: int,
        localPosition: Sequence[float],
        objPositions: Sequence[float],
        objVelocities: Sequence[float],
        objAccelerations: Sequence[float],
    ) -> tuple[list[list[float]], list[list[float]]]:
        """Linear and angular Jacobians of a point of a link (its COM frame) at the joint positions given.

        Columns as PyBullet's: six for a floating base, then one per movable joint in index order,
        in the base frame.
        """
        mj, m = self._mj, self.model
        b = self._robot(bodyUniqueId)
        s = self._scratch
        s.qpos[:] = self.data.qpos
        movable = [k for k, q in enumerate(b.joint_q) if q >= 0]
        if len(objPositions) != len(movable):
            raise ValidationError(
                f"calculateJacobian: expected {len(movable)} joint positions, got {len(objPositions)}"
            )
        for k, q in zip(movable, objPositions):
            s.qpos[b.joint_q[k]] = q
        mj.mj_kinematics(m, s)
        mj.mj_comPos(m, s)
        body = self._link_body(bodyUniqueId, linkIndex)
        point = s.xipos[body] + s.ximat[body].reshape(3, 3) @ np.asarray(localPosition, float)
        jp, jr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
        mj.mj_jac(m, s, jp, jr, point, body)
        cols = [b.joint_d[k] for k in movable]
        rot = s.xmat[b.base].reshape(3, 3)
        if b.dadr >= 0:
            cols = list(range(b.dadr, b.dadr + 6)) + cols
        return (rot.T @ jp[:, cols]).tolist(), (rot.T @ jr[:, cols]).tolist()

    def getContactPoints(
        self, bodyA: int = -1, bodyB: int = -1, linkIndexA: int = -2, linkIndexB: int = -2
    ) -> list[tuple[Any, ...]]:
        """Contacts of the last step between robot ``bodyA`` (link ``linkIndexA``, -2 any) and ``bodyB``.

        PyBullet's tuple: the contact's position (on A and on B alike), its normal on B pointing
        toward A, and its distance (negative: penetration), m; the normal force is not reported (0).
        """
        d = self.data
        out: list[tuple[Any, ...]] = []
        if d.ncon == 0:
            return out
        contacts = d.contact
        geoms = contacts.geom[: d.ncon]
        # MuJoCo's contact normal points from geom1 to geom2; PyBullet's is on B, pointing toward A
        for first, second, sign in ((0, 1, -1.0), (1, 0, 1.0)):
            a, b = self._geom_owner[geoms[:, first]], self._geom_owner[geoms[:, second]]
            keep = np.ones(len(geoms), dtype=bool)
            for col, own, want in ((0, a, bodyA), (0, b, bodyB), (1, a, linkIndexA), (1, b, linkIndexB)):
                if (col == 0 and want >= 0) or (col == 1 and want != -2):
                    keep &= own[:, col] == want
            if first == 1 and bodyA == bodyB:
                keep &= False  # one body with itself: each contact was taken in the first order
            for k in np.flatnonzero(keep):
                pos = tuple(contacts.pos[k].tolist())
                normal = tuple((sign * contacts.frame[k, :3]).tolist())
                ua, la, ub, lb = int(a[k, 0]), int(a[k, 1]), int(b[k, 0]), int(b[k, 1])
                out.append((0, ua, ub, la, lb, pos, pos, normal, float(contacts.dist[k]), 0.0))
        return out

    def rayTestBatch(
        self, rayFromPositions: Sequence[Sequence[float]], rayToPositions: Sequence[Sequence[float]]
    ) -> list[tuple[Any, ...]]:
        """First collision shape on each segment: ``(body, link, hit fraction, hit position, normal)``.

        As PyBullet's, a ray does not meet a shape it starts inside (MuJoCo's would report
        where it leaves it): the body of such a shape is left out of that ray's cast.
        """
        mj, m, d = self._mj, self.model, self.data
        out: list[tuple[Any, ...]] = []
        normal = np.zeros(3)
        inside: dict[tuple[float, ...], int] = {}
        for start, end in zip(rayFromPositions, rayToPositions):
            p = np.asarray(start, float)
            vec = np.asarray(end, float) - p
            key = tuple(p.tolist())
            if key not in inside:
                inside[key] = self._body_containing(p)
            frac = mj.mj_ray(m, d, p, vec, self._ray_groups, 1, inside[key], self._geom_id, normal)
            if frac < 0 or frac > 1:
                out.append((-1, -1, 1.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)))
                continue
            uid, link = self._geom_owner[int(self._geom_id[0])]
            hit = tuple(float(v) for v in p + frac * vec)
            out.append((int(uid), int(link), float(frac), hit, tuple(float(v) for v in normal)))
        return out

    def _body_containing(self, point: NDArray[np.float64]) -> int:
        """The MuJoCo body of a collision shape that holds ``point (3,)`` (-1: none).

        Boxes, spheres and cylinders exactly, a hull by its vertex box (in its own frame).
        """
        mj, m, d = self._mj, self.model, self.data
        for g in np.flatnonzero(m.geom_group == COLLISION_GROUP):
            local = d.geom_xmat[g].reshape(3, 3).T @ (point - d.geom_xpos[g])
            size, kind = m.geom_size[g], m.geom_type[g]
            if kind == mj.mjtGeom.mjGEOM_BOX:
                held = bool(np.all(np.abs(local) <= size))
            elif kind == mj.mjtGeom.mjGEOM_SPHERE:
                held = bool(local @ local <= size[0] ** 2)
            elif kind == mj.mjtGeom.mjGEOM_CYLINDER:
                held = bool(local[:2] @ local[:2] <= size[0] ** 2 and abs(local[2]) <= size[1])
            elif kind == mj.mjtGeom.mjGEOM_MESH:
                mesh = int(m.geom_dataid[g])
                verts = m.mesh_vert[int(m.mesh_vertadr[mesh]) : int(m.mesh_vertadr[mesh]) + int(m.mesh_vertnum[mesh])]
                held = bool(np.all(local >= verts.min(axis=0)) and np.all(local <= verts.max(axis=0)))
            else:
                held = False
            if held:
                return int(m.geom_bodyid[g])
        return -1

    def getAABB(self, bodyUniqueId: int, linkIndex: int = -1) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """World bounding box of a link's collision shapes.

        A box's or a cylinder's bounds its shape turned; a hull's, as PyBullet's, is the box
        of its vertices in the link frame padded by :data:`HULL_AABB_MARGIN`, turned.
        """
        m, d = self.model, self.data
        body = self._link_body(bodyUniqueId, linkIndex)
        lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)
        for g in np.flatnonzero((m.geom_bodyid == body) & (m.geom_group == COLLISION_GROUP)):
            mesh = int(m.geom_dataid[g]) if m.geom_type[g] == self._mj.mjtGeom.mjGEOM_MESH else -1
            if mesh >= 0:
                corners = self._hull_corners(int(g), mesh, signs) @ d.xmat[body].reshape(3, 3).T + d.xpos[body]
            else:
                centre, half = m.geom_aabb[g, :3], m.geom_aabb[g, 3:]
                corners = (centre + signs * half) @ d.geom_xmat[g].reshape(3, 3).T + d.geom_xpos[g]
            lo, hi = np.minimum(lo, corners.min(axis=0)), np.maximum(hi, corners.max(axis=0))
        if not np.all(np.isfinite(lo)):
            centre = d.xpos[body]
            lo, hi = centre.copy(), centre.copy()
        return tuple(float(v) for v in lo), tuple(float(v) for v in hi)

    # ------------------------------------------------------------ rendering
    def render(
        self,
        *,
        target: Sequence[float] = (0.0, 0.0, 0.0),
        distance: float = 4.0,
        yaw: float = 45.0,
        pitch: float = -20.0,
        width: int = 800,
        height: int = 600,
        fov: float = 50.0,
    ) -> NDArray[np.uint8]:
        """An RGB image (height, width, 3) of the visual shapes, from PyBullet's camera placement.

        ``target``, ``distance``, ``yaw`` and ``pitch`` (m, degrees) place the camera as
        PyBullet's ``computeViewMatrixFromYawPitchRoll`` (z up): it looks along
        ``(-sin yaw cos pitch, cos yaw cos pitch, sin pitch)``, which is MuJoCo's free
        camera at azimuth ``yaw + 90`` and elevation ``pitch``; ``fov`` is the vertical
        field of view, degrees.  MuJoCo's renderer needs an OpenGL context: set
        ``MUJOCO_GL=egl`` (or ``osmesa``) before ``mujoco`` is first imported on a
        machine without a display.
        """
        if width < 8 or height < 8:
            raise ValidationError(f"Expected an image of at least 8 x 8 pixels, got {width} x {height}")
        mj, m = self._mj, self.model
        if m is None:
            raise RuntimeError("this MuJoCo client is closed or empty")
        vis = m.vis.global_
        vis.offwidth, vis.offheight = max(int(vis.offwidth), int(width)), max(int(vis.offheight), int(height))
        vis.fovy = float(fov)
        camera = mj.MjvCamera()
        camera.type = mj.mjtCamera.mjCAMERA_FREE
        camera.lookat[:] = [float(v) for v in target]
        camera.distance, camera.azimuth, camera.elevation = float(distance), float(yaw) + 90.0, float(pitch)
        renderer = mj.Renderer(m, int(height), int(width))
        try:
            renderer.update_scene(self.data, camera)  # the default options draw groups 0-2: visuals only
            image: NDArray[np.uint8] = renderer.render().copy()
        finally:
            renderer.close()
        return image

    def _hull_corners(self, geom: int, mesh: int, signs: NDArray[np.float64]) -> NDArray[np.float64]:
        """Corners (8, 3), link frame, of a hull's vertex box padded by :data:`HULL_AABB_MARGIN`."""
        m, mj = self.model, self._mj
        adr, num = int(m.mesh_vertadr[mesh]), int(m.mesh_vertnum[mesh])
        rot = np.zeros(9)
        mj.mju_quat2Mat(rot, m.geom_quat[geom])
        # MuJoCo keeps a mesh in its own principal frame: back to the link's
        verts = m.mesh_vert[adr : adr + num] @ rot.reshape(3, 3).T + m.geom_pos[geom]
        lo, hi = verts.min(axis=0) - HULL_AABB_MARGIN, verts.max(axis=0) + HULL_AABB_MARGIN
        corners: NDArray[np.float64] = 0.5 * (lo + hi) + signs * 0.5 * (hi - lo)
        return corners

    # ------------------------------------------------------------ life cycle
    def removeBody(self, bodyUniqueId: int) -> None:
        """Robots stay in a compiled MuJoCo model until :meth:`close` (a no-op, as the world closes next)."""

    def close(self) -> None:
        """Release the model and its data (idempotent)."""
        self.model = self.data = self._scratch = None

    def __enter__(self) -> MujocoClient:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
