"""The open pick and push scenes in MuJoCo: the same scene, robot and rules as :class:`~scenarios.pick_scene.PickScene`.

``scenarios.load("pick_scene", seed=..., engine="mujoco")`` (or ``"push_scene"``)
builds an open scene.  Only the physics engine changes: :class:`MujocoPickScene`
is :class:`~scenarios.pick_scene.PickScene` with another body factory, so
what follows is the same code on both engines, by construction:

* the layout of a seed (``scenarios._scene_layout.draw_layout``: the objects,
  the obstacles, the seabed's depth, the mission, the vehicle's start) and the
  scene's own settling of the objects;
* the bodies' descriptions: the objects and the obstacles (rocks, wall
  segments; static bodies) from the same :class:`~scenarios.pick.ObjectSpec`
  (the same shapes, a hull's same vertices, masses, the inertias PyBullet
  computes for them, frictions and damping: :func:`scenarios.mujoco_pick.object_inertia`),
  the seabed slab of the same size and friction;
* the unheld I-AUV with the jaw (:class:`~scenarios.iauv.IAUV`, generated from
  the shipped URDF), the water current, every sensor and its noise, the scene
  detector over the watched bodies and the laser;
* the objects' buoyancy, the monitors (another object touched or moved, an
  obstacle touched), success, :meth:`~scenarios.pick_scene.PickScene.status`
  and the teacher's grasp rule.

What differs is the engine's own physics (MuJoCo's stiff soft contacts with
Bullet's contact friction; ``docs/engines.md``) and the renderer of
:meth:`MujocoPickScene.snapshot`.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import pybullet as pb

from cogskills.validation import ValidationError

from . import register
from ._mujoco_client import MujocoClient, write_png
from ._pick_world import ObjectSpec
from .mujoco_pick import object_body, seabed_body
from .pick_scene import SCENE_SEABED_FRICTION, SCENE_SEABED_HALF_SIZE, PickScene

__all__ = ["MujocoPickScene", "SceneMujocoClient"]


class SceneMujocoClient(MujocoClient):
    """:class:`~scenarios._mujoco_client.MujocoClient` with the quaternion call the scene detector makes.

    Parameters
    ----------
    **options
        As :class:`~scenarios._mujoco_client.MujocoClient`.
    """

    @staticmethod
    def getMatrixFromQuaternion(quaternion: Sequence[float]) -> tuple[float, ...]:
        """The row-major rotation matrix (9,) of ``(x, y, z, w)``, PyBullet's own arithmetic."""
        return tuple(pb.getMatrixFromQuaternion(list(quaternion)))


class MujocoPickScene(PickScene):
    """:class:`~scenarios.pick_scene.PickScene` simulated by MuJoCo (same parameters, same behaviour).

    Parameters
    ----------
    seed : int
    **options
        As :class:`~scenarios.pick_scene.PickScene`; ``gui`` must be False (the MuJoCo
        scene is headless).
    """

    engine = "mujoco"
    client: Any

    def _make_client(self, gui: bool) -> SceneMujocoClient:
        if gui:
            raise ValidationError("gui: the MuJoCo open scene is headless; pass gui=False")
        return SceneMujocoClient()

    def _make_seabed(self) -> int:
        return seabed_body(self.client, SCENE_SEABED_HALF_SIZE, (0.0, 0.0), self.layout.seabed_z, SCENE_SEABED_FRICTION)

    def _make_body(self, spec: ObjectSpec, xy: Sequence[float], yaw: float, static: bool) -> int:
        return object_body(self.client, spec, xy, yaw, self.layout.seabed_z, static)

    def _render(self, path: str | os.PathLike[str], camera: dict[str, Any]) -> Path:
        """PNG drawn by MuJoCo's renderer, the camera placed as in PyBullet's snapshot.

        Needs an OpenGL context: ``MUJOCO_GL=egl`` (or ``osmesa``) set before ``mujoco``
        is first imported on a machine without a display.
        """
        return write_png(self.client.render(**camera), path)


@register("pick_scene", engine="mujoco")
def make_pick_scene(seed: int, **options: Any) -> MujocoPickScene:
    """Scenario ``pick_scene`` on MuJoCo (see :class:`~scenarios.pick_scene.PickScene`)."""
    return MujocoPickScene(seed, action="pick-up", **options)


@register("push_scene", engine="mujoco")
def make_push_scene(seed: int, **options: Any) -> MujocoPickScene:
    """Scenario ``push_scene`` on MuJoCo (see :class:`~scenarios.pick_scene.PickScene`)."""
    return MujocoPickScene(seed, action="push", **options)
