"""Open pick and push scenes: a free-floating I-AUV, one to three objects, obstacles, a mission.

Unlike the pick world (:mod:`scenarios.pick`, the papers' set-up), nothing is
laid out for the answer: one to three objects of distinct kinds (box, stone,
vessel) lie on the seabed at seeded positions and headings in a work area a
few metres across (``scenarios._scene_layout``), with seeded rocks and wall
segments beside some of them; the vehicle starts 1.5-3 m from the goal object
and is not held: it keeps station on its thrusters from its own navigation
estimate, in an optional water current (as in the valve world).  The mission
names the goal's kind only (:attr:`PickScene.mission`): pick up the box, or
push the vessel along a direction.

The cameras report every object and obstacle they see as anonymous
detections (``scenarios._scene_detector``); which detection is the goal,
where and how to take it, is the robot's to find.  The scripted teacher's
grasp rule over the true scene is ``scenarios._scene_rule.teacher_grasp``
(:meth:`PickScene.teacher_decision`).

Success
-------
* pick-up: the goal's lowest point lifted at least
  :data:`~scenarios.pick.LIFT_HEIGHT` above the seabed and held by both jaw
  fingers, with any grasp;
* push: the goal's centre moved at least :data:`~scenarios.pick.PUSH_DISTANCE`
  along the asked direction;
* either fails for good ("wrong object") once the robot touches another object
  or another object is moved (2 cm) or lifted (2 cm).

Scenarios ``pick_scene`` and ``push_scene`` are registered with
:func:`scenarios.register` (PyBullet; ``scenarios.mujoco_scene`` builds the same
scene from the same layout on MuJoCo).
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pybullet as pb
from numpy.typing import NDArray

from cogskills.execution.robot import Observation
from cogskills.labels import REGIMES
from cogskills.validation import ValidationError

from . import register
from ._base import Scenario
from ._bullet import BulletClient, snapshot
from ._pick_world import (
    GRAVITY,
    LIFT_HEIGHT,
    SEABED_COLOR,
    WATER_DENSITY,
    ObjectSpec,
    make_object_body,
)
from ._scene_detector import WatchedBody
from ._scene_layout import SceneLayout, SceneMission, draw_layout
from ._scene_rule import GraspDecision, teacher_grasp
from .current import WaterCurrent
from .iauv import IAUV
from .pick import CONTROL_RATE, FINGER_FRICTION, PUSH_DISTANCE
from .sensors import SensorNoise

__all__ = [
    "DISTURBED",
    "SCENE_SEABED_FRICTION",
    "SCENE_SEABED_HALF_SIZE",
    "PickScene",
    "SceneMission",
    "scene_scenario",
]

#: displacement or lift of another object counted as disturbing it, m
DISTURBED = 0.02


def scene_scenario(action: str) -> str:
    """The registered scenario of an open scene whose mission is ``action``: ``"pick_scene"``
    for ``"pick-up"``, ``"push_scene"`` for ``"push"`` (another action: a ValidationError)."""
    if action not in ("pick-up", "push"):
        raise ValidationError(f"action: an open scene's action is 'pick-up' or 'push', got {action!r}")
    return "pick_scene" if action == "pick-up" else "push_scene"


#: half extents of an open scene's seabed slab (centred under the work area), m; its friction
SCENE_SEABED_HALF_SIZE = (4.0, 4.0, 0.05)
SCENE_SEABED_FRICTION = 0.6
#: PyBullet's WORLD_FRAME flag of an external force (both engines' clients take it)
_WORLD_FRAME = 2


def _base_height(spec: ObjectSpec) -> float:
    """Height of a body's frame origin above its lowest point, m."""
    if spec.shape == "hull":
        return -float(spec.hull_points()[:, 2].min())
    return spec.size[2] / 2


class PickScene(Scenario):
    """One attempt in an open scene (see the module docstring).

    Parameters
    ----------
    seed : int
        Seeds the layout, the mission, the vehicle's start, the current and every sensor.
    objects : int, optional
        How many objects (1-3); seeded when None.
    action : {"pick-up", "push"}
    current : str or WaterCurrent
        ``"none"`` or ``"moderate"`` (a level along ``current_direction``), or a current.
    current_direction : sequence of 3 float, optional
        Direction of a levelled current; a seeded horizontal one by default.
    noise : SensorNoise, optional
        Sensor noise (the I-AUV's own figures by default, navigation prior error included).
    time_limit : float
        Seconds an attempt may last.
    gui : bool

    Attributes
    ----------
    layout : SceneLayout
        The true scene (the teacher's knowledge).
    mission : SceneMission
        What the robot is asked (``action``, ``object`` kind, ``direction`` of a push).
    robot : scenarios.iauv.IAUV
    object_ids, obstacle_ids : tuple of int
        The simulation's bodies, in the layout's order (the obstacles static).
    """

    robot: IAUV

    def __init__(
        self,
        seed: int,
        *,
        objects: int | None = None,
        action: str = "pick-up",
        current: str | WaterCurrent = "none",
        current_direction: Sequence[float] | None = None,
        noise: SensorNoise | None = None,
        time_limit: float = 120.0,
        gui: bool = False,
    ) -> None:
        if not time_limit > 0:
            raise ValidationError(f"Expected a positive time_limit in s, got {time_limit!r}")
        self.seed = int(seed)
        self.layout: SceneLayout = draw_layout(self.seed, objects=objects, action=action)
        self.mission: SceneMission = self.layout.mission
        self.action = action
        self.name = scene_scenario(action)
        self.time_limit = float(time_limit)
        self.current = self._make_current(current, current_direction)
        self.client = self._make_client(gui)
        try:
            self._build(noise)
        except Exception:
            self.client.close()
            raise
        self.reset()

    # ------------------------------------------------------------ set-up
    def _make_current(self, current: str | WaterCurrent, direction: Sequence[float] | None) -> WaterCurrent:
        if isinstance(current, WaterCurrent):
            return current
        if not isinstance(current, str):
            raise ValidationError(f"current must be 'none', 'moderate' or a WaterCurrent, got {current!r}")
        REGIMES.check(current)
        if current not in ("none", "moderate"):
            raise ValidationError(f"an open scene's current is 'none' or 'moderate', got {current!r}")
        if direction is None:
            a = float(np.random.default_rng([self.seed, 46]).uniform(-math.pi, math.pi))
            direction = (math.cos(a), math.sin(a), 0.0)
        return WaterCurrent.from_level(current, direction=direction)

    def _make_client(self, gui: bool) -> Any:
        """The simulation this scene lives in: PyBullet (another engine's scene overrides this)."""
        return BulletClient(gui=gui)

    def _make_seabed(self) -> int:
        """The seabed: a static slab :data:`SCENE_SEABED_HALF_SIZE` whose top is at the layout's depth.

        Another engine's scene overrides this (and :meth:`_make_body`) with its own bodies.
        """
        c, half = self.client.id, list(SCENE_SEABED_HALF_SIZE)
        col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=half, physicsClientId=c)
        vis = pb.createVisualShape(pb.GEOM_BOX, halfExtents=half, rgbaColor=list(SEABED_COLOR), physicsClientId=c)
        z = self.layout.seabed_z - SCENE_SEABED_HALF_SIZE[2]
        body = pb.createMultiBody(0.0, col, vis, basePosition=[0, 0, z], physicsClientId=c)
        pb.changeDynamics(body, -1, lateralFriction=SCENE_SEABED_FRICTION, physicsClientId=c)
        return int(body)

    def _make_body(self, spec: ObjectSpec, xy: Sequence[float], yaw: float, static: bool) -> int:
        """A body of ``spec`` resting on the seabed at ``xy (2,)``, turned by ``yaw`` (rad); static: scenery."""
        return make_object_body(self.client.id, spec, xy, yaw, self.layout.seabed_z, static=static)

    def _build(self, noise: SensorNoise | None) -> None:
        lay = self.layout
        self.seabed_id = self._make_seabed()
        self.object_ids = tuple(self._make_body(o.spec, o.xy, o.yaw, static=False) for o in lay.objects)
        self.obstacle_ids = tuple(self._make_body(ob.spec, ob.xy, ob.yaw, static=True) for ob in lay.obstacles)
        self.goal_id = self.object_ids[lay.goal]
        self._buoyancy = [
            (body, [0.0, 0.0, WATER_DENSITY * o.spec.volume * GRAVITY]) for body, o in zip(self.object_ids, lay.objects)
        ]
        self.client.setGravity(0.0, 0.0, -GRAVITY)
        for _ in range(120):  # the objects come to rest on the seabed
            self._apply_hydrostatics()
            self.client.step()
        self._rest = [self.client.getBasePositionAndOrientation(b) for b in self.object_ids]
        self.robot = IAUV(
            self.client,
            tool="jaw",
            hold_vehicle=False,
            start_pose=lay.start_pose,
            current=self.current,
            seed=self.seed,
            noise=noise,
            control_rate=CONTROL_RATE,
        )
        self.finger_links = tuple(self.robot.arm.jaw_joints)
        for link in self.finger_links:
            self.client.changeDynamics(self.robot.body, link, lateralFriction=FINGER_FRICTION)
        self.robot.add_force_hook(lambda _robot: self._apply_hydrostatics())
        self.robot.add_control_hook(self._monitor)
        specs = [o.spec for o in lay.objects] + [ob.spec for ob in lay.obstacles]
        self.robot.watch(
            [
                WatchedBody(body, s.shape, s.size, _base_height(s))
                for body, s in zip((*self.object_ids, *self.obstacle_ids), specs)
            ]
        )

    def _apply_hydrostatics(self) -> None:
        """Buoyancy ``rho V g`` upwards at each object's centre; before every step."""
        for body, lift in self._buoyancy:
            pos, _ = self.client.getBasePositionAndOrientation(body)
            self.client.applyExternalForce(body, -1, lift, pos, _WORLD_FRAME)

    def reset(self, seed: int | None = None) -> Observation:
        """Objects back at rest, the robot at its start; the first observation.

        The layout stays the one of the scene's seed; ``seed`` re-seeds the sensors.
        """
        for body, (pos, orn) in zip(self.object_ids, self._rest):
            self.client.resetBasePositionAndOrientation(body, pos, orn)
            self.client.resetBaseVelocity(body, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])
        self.wrong_object: str | None = None
        self.obstacle_contact = False
        obs = self.robot.reset(seed)
        # the robot's tare stepped the physics: put the objects back once more
        for body, (pos, orn) in zip(self.object_ids, self._rest):
            self.client.resetBasePositionAndOrientation(body, pos, orn)
            self.client.resetBaseVelocity(body, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])
        return obs

    # ------------------------------------------------------------ monitors
    def _monitor(self, robot: IAUV) -> None:
        """After every control period: contacts and disturbance of the other objects."""
        for k, body in enumerate(self.object_ids):
            if body == self.goal_id or self.wrong_object is not None:
                continue
            touched = len(self.client.getContactPoints(robot.body, body)) > 0
            if touched or self.disturbance(k) >= DISTURBED:
                self.wrong_object = self.layout.objects[k].kind
        if self.obstacle_contact:
            return  # once touched, the flag stays
        for body in self.obstacle_ids:
            if self.client.getContactPoints(robot.body, body):
                self.obstacle_contact = True
                return

    def disturbance(self, k: int) -> float:
        """How far object ``k`` moved horizontally or rose since the start (the larger), m."""
        pos, _ = self.client.getBasePositionAndOrientation(self.object_ids[k])
        rest = self._rest[k][0]
        moved = math.hypot(pos[0] - rest[0], pos[1] - rest[1])
        return max(moved, pos[2] - rest[2])

    def lifted(self) -> float:
        """Lift of the goal's lowest point above the seabed, m."""
        lo, _ = self.client.getAABB(self.goal_id)
        return float(lo[2] - self.layout.seabed_z)

    def held(self) -> bool:
        """True when the goal touches every jaw finger."""
        return all(
            len(self.client.getContactPoints(self.goal_id, self.robot.body, -1, link)) > 0 for link in self.finger_links
        )

    def pushed(self) -> float:
        """Displacement of the goal along the mission's direction, m (0 for a pick-up)."""
        if self.mission.direction is None:
            return 0.0
        pos, _ = self.client.getBasePositionAndOrientation(self.goal_id)
        rest = self._rest[self.layout.goal][0]
        d = np.asarray(self.mission.direction, float)
        return float(np.array([pos[0] - rest[0], pos[1] - rest[1]]) @ d)

    def succeeded(self) -> bool:
        """The mission's goal reached and no other object touched or moved."""
        if self.wrong_object is not None:
            return False
        if self.action == "push":
            return self.pushed() >= PUSH_DISTANCE
        return self.lifted() >= LIFT_HEIGHT and self.held()

    def failure(self) -> str | None:
        """Why the attempt has failed for good (``"wrong object"``), or None."""
        return None if self.wrong_object is None else "wrong object"

    def status(self) -> dict[str, Any]:
        """Progress of the attempt (JSON-able)."""
        return {
            "success": self.succeeded(),
            "action": self.action,
            "object": self.mission.object,
            "failure": self.failure(),
            "wrong_object": self.wrong_object,
            "obstacle_contact": self.obstacle_contact,
            "lift": self.lifted(),
            "held": self.held(),
            "pushed": self.pushed(),
            "time": self.robot.time,
        }

    # ------------------------------------------------------------ teacher
    def teacher_decision(self) -> GraspDecision:
        """The scripted teacher's grasp rule over the true scene (privileged; never the robot's)."""
        return teacher_grasp(self.layout)

    def goal_pose_true(self) -> tuple[NDArray[np.float64], float]:
        """The goal's true centre (3,) and heading, rad (privileged)."""
        pos, orn = self.client.getBasePositionAndOrientation(self.goal_id)
        return np.asarray(pos, float), float(pb.getEulerFromQuaternion(orn)[2])

    # ------------------------------------------------------------ output
    def snapshot(self, path: str | os.PathLike[str], **camera: Any) -> Path:
        """Headless PNG (the engine's renderer: ``_render``); the camera looks over the goal and the vehicle by default."""
        goal = np.asarray(self.layout.goal_object.xy)
        start = np.asarray(self.layout.start_pose[:2])
        mid = (goal + start) / 2
        camera.setdefault("target", (float(mid[0]), float(mid[1]), self.layout.seabed_z + 0.3))
        camera.setdefault("distance", 4.5)
        camera.setdefault("yaw", 30.0)
        camera.setdefault("pitch", -35.0)
        return self._render(path, camera)

    def _render(self, path: str | os.PathLike[str], camera: dict[str, Any]) -> Path:
        """Draw the scene from ``camera`` into a PNG at ``path`` (PyBullet's TinyRenderer here)."""
        return snapshot(self.client, path, **camera)

    def close(self) -> None:
        """Release the simulation (idempotent)."""
        if getattr(self, "_closed", False):
            return
        self._closed = True
        self.robot.close()
        self.client.close()


@register("pick_scene")
def make_pick_scene(seed: int, **options: Any) -> PickScene:
    """Scenario ``pick_scene``: pick up the object the mission names (see :class:`PickScene`)."""
    return PickScene(seed, action="pick-up", **options)


@register("push_scene")
def make_push_scene(seed: int, **options: Any) -> PickScene:
    """Scenario ``push_scene``: push the named object 0.2 m along the mission's direction."""
    return PickScene(seed, action="push", **options)
