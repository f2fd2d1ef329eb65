"""The valve-turning world in MuJoCo: the same world, robot and rules as :class:`~scenarios.valve.ValveTurning`.

``scenarios.load("valve_turning", seed=..., engine="mujoco")`` builds it.  Only
the physics engine changes: the model is generated from the shipped URDF
files (:mod:`scenarios._mjcf`), and :class:`~scenarios._mujoco_client.MujocoClient`
answers the simulation calls of the unchanged robot
(:class:`~scenarios.iauv.IAUV`) and world logic.  What is therefore the same
in both engines, by construction:

* the vehicle's hydrodynamics, buoyancy, thrusters and velocity controller
  (:class:`~scenarios.vehicle.Hydrodynamics`, applied as external forces:
  ``xfrc_applied``), the water current and the robot's believed vehicle model;
* the arm's Cartesian control, the sensors and their noise
  (:class:`~scenarios.sensors.SensorNoise`: navigation filter, encoders, F/T,
  detector, laser), the observations;
* the valve's grip rule, success, collision and status.

What differs is the engine's own physics: rigid-body integration (MuJoCo's
``implicitfast`` at the same 240 Hz), MuJoCo's soft contacts made stiff
(microns of penetration, as PyBullet's rigid ones) with Bullet's contact
friction, and a velocity motor (an arm joint's, or a valve's friction: a
motor held at zero) as a friction-limited tendon to a reference joint
(:mod:`scenarios._mjcf`).  ``docs/engines.md`` gives the measured figures.

MuJoCo's own fluid model is not used: it derives drag and added mass from
the bodies' equivalent ellipsoids, which would give a different vehicle in
each engine, while the project's model keeps the identified damping that the
robot's believed model (:mod:`scenarios.vehicle_model`) is drawn from.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from cogskills.validation import ValidationError

from . import register
from ._mujoco_client import MujocoClient, write_png
from .valve import ValveTurning

__all__ = ["MujocoValveTurning"]


class MujocoValveTurning(ValveTurning):
    """:class:`~scenarios.valve.ValveTurning` simulated by MuJoCo (same parameters, same behaviour).

    Parameters
    ----------
    seed : int
    **options
        As :class:`~scenarios.valve.ValveTurning`; ``gui`` must be False (the
        MuJoCo world is headless).
    """

    engine = "mujoco"
    pb: Any

    def _make_client(self, gui: bool) -> MujocoClient:
        if gui:
            raise ValidationError("gui: the MuJoCo valve world is headless; pass gui=False")
        return MujocoClient()

    def snapshot(self, path: str | os.PathLike[str], **camera: Any) -> Path:
        """PNG of the scene drawn by MuJoCo's renderer, the camera placed as in PyBullet's snapshot.

        Needs an OpenGL context: ``MUJOCO_GL=egl`` (or ``osmesa``) set before ``mujoco``
        is first imported on a machine without a display.
        """
        opts = {"target": (-1.0, 0.1, 0.0), "distance": 3.6, "yaw": -120.0, "pitch": -18.0}
        opts.update(camera)
        return write_png(self.pb.render(**opts), path)


@register("valve_turning", engine="mujoco")
def _make(seed: int, **options: Any) -> MujocoValveTurning:
    return MujocoValveTurning(seed, **options)
