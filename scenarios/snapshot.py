"""Render the valve scene (``cogskills snapshot valve OUT.png [--seed N]``) and the open pick scenes headless.

The expert's vehicle is placed at its stand-off in front of the panel with
the arm reaching for the valve, then TinyRenderer draws the scene (the
picture in the README is made this way).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .expert import ValveExpert
from .valve import ValveTurning


def render(path: str | Path, seed: int = 0, width: int = 960, height: int = 600) -> Path:
    """Write the PNG and return its path."""
    with ValveTurning(seed, current="none") as world:
        robot = world.robot
        q = ValveExpert.arm_pose("perpendicular", 0.0)
        goal = ValveExpert.standoff(world, world.valve_origin, 0.0, q, np.zeros(3))
        robot.pb.resetBasePositionAndOrientation(
            robot.body, goal[:3].tolist(), robot.pb.getQuaternionFromEuler([0.0, 0.0, float(goal[3])])
        )
        robot.arm.reset(q)
        return world.snapshot(
            path, width=width, height=height, target=(-0.9, 0.05, -0.05), distance=3.1, yaw=-50.0, pitch=-24.0
        )


def render_open_scene(
    path: str | Path, seed: int, *, at_stance: bool = False, width: int = 960, height: int = 600, **camera: float
) -> Path:
    """Write a PNG of the open pick scene of ``seed`` with three objects (the pictures in
    docs/scenarios.md are made this way).

    With ``at_stance`` the vehicle is put where the teacher's grasp rule would hover for its
    chosen grasp, the arm in that grasp's configuration, and the camera looks at the goal;
    otherwise the vehicle is at its start and the camera looks over the objects.
    """
    from ._scene_rule import teacher_grasp
    from .pick import _GRASP_CONFIG
    from .pick_scene import PickScene

    with PickScene(seed, objects=3) as scene:
        lay = scene.layout
        stance = teacher_grasp(lay).stance
        if at_stance and stance is not None:
            elev, pitch = _GRASP_CONFIG[stance.grasp]
            slew = math.remainder(math.atan2(stance.approach[1], stance.approach[0]) - stance.yaw, 2 * math.pi)
            robot = scene.robot
            z = lay.seabed_z + stance.clearance + 0.5  # the hull's centre, 0.5 m above its bottom
            quat = robot.pb.getQuaternionFromEuler([0.0, 0.0, stance.yaw])
            robot.pb.resetBasePositionAndOrientation(robot.body, [float(stance.xy[0]), float(stance.xy[1]), z], quat)
            robot.arm.reset(np.array([slew if stance.grasp == "lateral" else 0.0, elev, pitch - elev, 0.0]))
            centre = np.asarray(lay.goal_object.xy, float)
        else:
            centre = np.mean([o.xy for o in lay.objects], axis=0)
        opts: dict[str, float | tuple[float, float, float]] = {"distance": 4.8, "yaw": 210.0, "pitch": -50.0}
        opts.update(camera)
        opts["target"] = (float(centre[0]), float(centre[1]), lay.seabed_z + 0.2)
        return scene.snapshot(path, width=width, height=height, **opts)
