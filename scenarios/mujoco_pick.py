"""The pick and push worlds in MuJoCo: the same cells, robot and rules as :class:`~scenarios.pick.PickTask`.

``scenarios.load("pick", seed=..., engine="mujoco", object=..., grasp=...)``
builds a fixed-pose pick cell (box, stone or vessel; top, lateral or front
grasp; the jaw), ``scenarios.load("push", ..., engine="mujoco")`` a push.
Only the physics engine changes: the held I-AUV with the jaw is generated
from the shipped URDF (:mod:`scenarios._mjcf`); the seabed and the objects
from the same :class:`~scenarios.pick.ObjectSpec` descriptions the PyBullet
world builds its bodies from (the same shapes, the stone's same hull
vertices, masses, the inertias PyBullet computes for them, frictions and
damping); and :class:`~scenarios._mujoco_client.MujocoClient` answers the
simulation calls of the unchanged robot and task.  What is therefore the
same in both engines, by construction:

* the layout of a seed (the object's position and heading, the seabed's depth,
  the side), the distractors, the grasp and push geometry, success and status;
* the robot (:class:`~scenarios.iauv.IAUV`), its arm and jaw control, every
  sensor and its noise (:class:`~scenarios.sensors.SensorNoise`: the object
  scanner's laser fans, the detector, the F/T, the encoders, navigation);
* the target's buoyancy ``rho V g`` at its centre every physics step and its
  velocity damping (Bullet's multibody rule, applied as a force).

What differs is the engine's own physics: MuJoCo's stiff soft contacts, and
the contact friction of Bullet's rule (the product of the two bodies'
coefficients; the jaw's rubber pads and the target's own) carried by explicit
contact pairs; ``docs/engines.md`` gives the measured figures.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cogskills.validation import ValidationError

from . import register
from ._mjcf import Friction, Shape, UrdfLink, UrdfRobot
from ._mujoco_client import MujocoClient, write_png
from ._pick_world import (
    OBJECT_DAMPING,
    OBJECT_ROLLING_FRICTION,
    OBJECT_SPINNING_FRICTION,
    SEABED_COLOR,
    SEABED_FRICTION,
    SEABED_HALF_SIZE,
    ObjectSpec,
    PickWorld,
)
from .pick import PickTask

__all__ = ["MujocoPickTask", "MujocoPickWorld", "object_body", "object_inertia", "seabed_body"]

#: what Bullet adds to each extent of a convex hull's vertex box before it takes the box's
#: inertia, m (its bounding box's padding and its 1 mm collision margin twice; measured)
HULL_INERTIA_PAD = 0.006


def object_inertia(spec: ObjectSpec) -> tuple[float, float, float]:
    """Principal inertia (3,) of an object about its centre, kg m², as PyBullet computes it.

    A box's and a cylinder's (about its z axis) are exact; a hull's is the box of
    its vertices' bounding box, each extent widened by :data:`HULL_INERTIA_PAD`
    (Bullet's rule for a convex hull).
    """
    m = spec.mass
    sx, sy, sz = spec.size
    if spec.shape == "cylinder":
        r = sx / 2
        side = m * (3 * r * r + sz * sz) / 12
        return side, side, m * r * r / 2
    if spec.shape == "hull":
        pts = spec.hull_points()
        sx, sy, sz = (float(v) for v in pts.max(axis=0) - pts.min(axis=0) + HULL_INERTIA_PAD)
    return m * (sy * sy + sz * sz) / 12, m * (sx * sx + sz * sz) / 12, m * (sx * sx + sy * sy) / 12


def _object_shape(spec: ObjectSpec, rgba: Sequence[float]) -> tuple[Shape, float]:
    """The object's shape and the height of its centre above its lowest point, m."""
    sx, sy, sz = spec.size
    color = (float(rgba[0]), float(rgba[1]), float(rgba[2]), float(rgba[3]))
    zero = (0.0, 0.0, 0.0)
    if spec.shape == "box":
        return Shape("box", (sx / 2, sy / 2, sz / 2), zero, zero, color), sz / 2
    if spec.shape == "cylinder":
        return Shape("cylinder", (sx / 2, sz / 2), zero, zero, color), sz / 2
    pts = spec.hull_points()
    vertices = tuple((float(p[0]), float(p[1]), float(p[2])) for p in pts)
    return Shape("mesh", (), zero, zero, color, vertices=vertices), -float(pts[:, 2].min())


def _one_link(name: str, shape: Shape, mass: float, inertia: tuple[float, float, float]) -> UrdfRobot:
    link = UrdfLink(name, mass=mass, inertia=inertia, visuals=[shape], collisions=[shape])
    return UrdfRobot(name, name, {name: link}, [])


def seabed_body(sim: MujocoClient, half_size: Sequence[float], xy: ArrayLike, seabed_z: float, friction: float) -> int:
    """A static seabed slab of ``half_size`` (3,) on ``sim``, centred under ``xy`` (2,), its top at
    ``seabed_z`` (m), with the lateral ``friction``: the MuJoCo counterpart of the PyBullet worlds'
    seabed box."""
    hx, hy, hz = (float(v) for v in half_size)
    xy = np.asarray(xy, float)
    shape = Shape("box", (hx, hy, hz), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), SEABED_COLOR)
    robot = _one_link("seabed", shape, 0.0, (0.0, 0.0, 0.0))
    position = (float(xy[0]), float(xy[1]), float(seabed_z) - hz)
    return int(sim.load_robot(robot, position, fixed_base=True, frictions={"seabed": Friction(float(friction))}))


def object_body(
    sim: MujocoClient, spec: ObjectSpec, xy: ArrayLike, yaw: float, seabed_z: float, static: bool = False
) -> int:
    """A body of ``spec`` on ``sim`` resting on the seabed at ``seabed_z`` (m) at ``xy`` (2,), turned
    by ``yaw`` (rad): PyBullet's shape, inertia, frictions and damping
    (:func:`scenarios._pick_world.make_object_body`'s counterpart); ``static``: fixed scenery.
    A dynamic body starts 2 mm above the seabed and settles, as in PyBullet."""
    xy = np.asarray(xy, float)
    shape, z0 = _object_shape(spec, spec.color)
    mass, inertia = (0.0, (0.0, 0.0, 0.0)) if static else (spec.mass, object_inertia(spec))
    robot = _one_link(spec.name, shape, mass, inertia)
    position = (float(xy[0]), float(xy[1]), float(seabed_z) + z0 + (0.0 if static else 0.002))
    orientation = (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))
    friction = Friction(spec.friction, OBJECT_SPINNING_FRICTION, OBJECT_ROLLING_FRICTION)
    uid = int(sim.load_robot(robot, position, orientation, fixed_base=static, frictions={spec.name: friction}))
    if not static:
        sim.changeDynamics(uid, -1, linearDamping=OBJECT_DAMPING, angularDamping=OBJECT_DAMPING)
    return uid


class MujocoPickWorld(PickWorld):
    """:class:`~scenarios.pick.PickWorld` on a :class:`~scenarios._mujoco_client.MujocoClient`.

    Parameters
    ----------
    sim : MujocoClient
        The simulation every body goes to.
    *args, **kwargs
        As :class:`~scenarios.pick.PickWorld` after its ``client``.
    """

    sim: MujocoClient

    def __init__(self, sim: MujocoClient, *args: Any, **kwargs: Any) -> None:
        self.sim = sim
        super().__init__(-1, *args, **kwargs)

    # ---------------------------------------------------------------- bodies
    def _make_seabed(self, centre: NDArray[np.float64]) -> int:
        return seabed_body(self.sim, SEABED_HALF_SIZE, centre, self.seabed_z, SEABED_FRICTION)

    def _make_body(self, spec: ObjectSpec, xy: NDArray[np.float64], yaw: float, static: bool = False) -> int:
        return object_body(self.sim, spec, xy, yaw, self.seabed_z, static)

    def apply_hydrostatics(self) -> None:
        """Buoyancy ``rho V g`` upwards at the target's centre; call before every step."""
        for body, lift in self._buoyancy:
            pos, _ = self.sim.getBasePositionAndOrientation(body)
            self.sim.applyExternalForce(body, -1, lift, pos, 2)

    def settle(self, steps: int = 120) -> None:
        """Let the objects come to rest on the seabed; record their start positions."""
        for _ in range(steps):
            self.apply_hydrostatics()
            self.sim.step()
        self._start_poses = {}
        for name, body in self.body_ids.items():
            self.start_positions[name] = self.position(name)
            self._start_poses[name] = self.sim.getBasePositionAndOrientation(body)

    def reset(self) -> None:
        """Put the target back where it came to rest, at rest (the distractors never move)."""
        pos, orn = self._start_poses[self.target]
        self.sim.resetBasePositionAndOrientation(self.target_id, pos, orn)
        self.sim.resetBaseVelocity(self.target_id, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])

    # ---------------------------------------------------------------- state
    def position(self, name: str | None = None) -> NDArray[np.float64]:
        pos, _ = self.sim.getBasePositionAndOrientation(self.body_ids[name or self.target])
        return np.asarray(pos, dtype=float)

    def pose(self, name: str | None = None) -> tuple[NDArray[np.float64], float]:
        pos, (x, y, z, w) = self.sim.getBasePositionAndOrientation(self.body_ids[name or self.target])
        yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
        return np.asarray(pos, dtype=float), float(yaw)

    def lowest_point(self, name: str | None = None) -> float:
        lo, _ = self.sim.getAABB(self.body_ids[name or self.target])
        return float(lo[2] - self.seabed_z)

    def top_height(self, name: str | None = None) -> float:
        _, hi = self.sim.getAABB(self.body_ids[name or self.target])
        return float(hi[2] - self.seabed_z)

    def touching(self, body: int, link: int) -> bool:
        return len(self.sim.getContactPoints(self.target_id, body, -1, link)) > 0


class MujocoPickTask(PickTask):
    """:class:`~scenarios.pick.PickTask` simulated by MuJoCo (same parameters, same behaviour).

    Parameters
    ----------
    seed : int
    **options
        As :class:`~scenarios.pick.PickTask`; ``gui`` must be False (the MuJoCo
        world is headless).
    """

    engine = "mujoco"
    client: Any

    def _make_client(self, gui: bool) -> MujocoClient:
        if gui:
            raise ValidationError("gui: the MuJoCo pick world is headless; pass gui=False")
        return MujocoClient()

    def _make_world(self, obj_xy: NDArray[np.float64], rng: np.random.Generator, yaw: float) -> PickWorld:
        return MujocoPickWorld(self.client, self.object, obj_xy, self.seabed_z, rng, yaw=yaw, yaw_jitter=0.0)

    def snapshot(self, path: str | os.PathLike[str], **camera: Any) -> Path:
        """PNG of the scene drawn by MuJoCo's renderer, the camera placed as in PyBullet's snapshot.

        Needs an OpenGL context: ``MUJOCO_GL=egl`` (or ``osmesa``) set before ``mujoco``
        is first imported on a machine without a display.
        """
        camera.setdefault("target", tuple(self.world.position()))
        camera.setdefault("distance", 2.2)
        camera.setdefault("yaw", 50.0)
        camera.setdefault("pitch", -25.0)
        return write_png(self.client.render(**camera), path)


@register("pick", engine="mujoco")
def make_pick(seed: int, *, object: str = "box", grasp: str = "top", gui: bool = False, **options: Any) -> PickTask:
    """Scenario ``pick`` on MuJoCo (see :class:`~scenarios.pick.PickTask`)."""
    return MujocoPickTask(seed, object=object, grasp=grasp, action="pick-up", gui=gui, **options)


@register("push", engine="mujoco")
def make_push(seed: int, *, object: str = "box", grasp: str = "front", gui: bool = False, **options: Any) -> PickTask:
    """Scenario ``push`` on MuJoCo (see :class:`~scenarios.pick.PickTask`)."""
    return MujocoPickTask(seed, object=object, grasp=grasp, action="push", gui=gui, **options)
