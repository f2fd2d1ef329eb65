r"""The valve-turning world: a vertical panel with four T-bar valves (Carrera et al. 2015 and 2013).

Each valve is a revolute joint about the panel normal with Coulomb-like
friction (a velocity motor held at zero whose force limit is the friction
torque) and limits from closed (0, bar vertical) to a quarter turn.  Success
is a quarter turn of the target valve within the time limit with no contact
between the vehicle's hull and the panel.

The passive V-gripper's grip on the T-bar is modelled, not simulated
contact by contact: the gripper *engages* the bar when its tip is pressed
against the bar (F/T contact) with the bar inside the V (across-bar offset
below ``engage_offset``, roll misalignment below ``engage_angle``, tool axis
within ``engage_tilt`` of the normal).  While engaged, a torsional coupling

.. math::

    \tau = \operatorname{clip}\big(k_c\,(\varphi_{tool} - \varphi_0 - \theta), \pm\tau_{grip}\big)

turns the valve (angle :math:`\theta`) and acts back on the tool; the grip
slips (disengages) when the tip leaves the bar by more than ``slip_offset``
or the coupling twists past ``slip_angle``.  Collisions of the tool with the
bar are PyBullet contacts (they load the F/T sensor).
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cogskills.execution.robot import Observation
from cogskills.geometry import wrap_angle
from cogskills.labels import REGIMES
from cogskills.validation import ValidationError, check_array

from . import register
from ._base import Scenario
from ._bullet import BulletClient
from ._urdf import VALVE_BAR, VALVE_LAYOUT, VALVE_STEM, urdf_path
from .current import WaterCurrent
from .iauv import IAUV
from .sensors import SensorNoise

__all__ = ["ValveTurning", "QUARTER_TURN", "wrap_angle"]

#: valve angle counted as a quarter turn (rad): 90 degrees less a 5 degree tolerance
QUARTER_TURN = math.radians(85.0)
_VELOCITY_CONTROL = 0


def _wrap_half(a: float) -> float:
    """Wrap to [-pi/2, pi/2) (a T-bar looks the same turned by pi)."""
    return (a + math.pi / 2) % math.pi - math.pi / 2


class ValveTurning(Scenario):
    """Valve panel, the I-AUV with the V-gripper, a water current.

    Parameters
    ----------
    seed : int
        Seeds the start pose, the sensors and the current's gusts.
    current : str or WaterCurrent or array-like (3,)
        A level (``"none"``, ``"moderate"``, ``"high"``), a current object,
        or a steady water velocity (m/s, world frame).
    current_direction : array-like, shape (3,)
        Direction of a levelled current (default: along the panel, to the
        vehicle's right when it faces the panel).
    gust_std : float
        Relative gust strength of a levelled current.
    valve : int
        Index (0-3, left to right seen from the vehicle) of the target valve.
    friction : float
        Friction torque of each valve, N m.
    time_limit : float
        Seconds allowed for a quarter turn.
    start_distance : float
        Nominal distance of the vehicle's centre from the panel at the start, m.
    noise : SensorNoise, optional
    gui : bool
    """

    name = "valve_turning"
    robot: IAUV

    def __init__(
        self,
        seed: int = 0,
        *,
        current: Any = "none",
        current_direction: Sequence[float] = (0.0, -1.0, 0.0),
        gust_std: float = 0.15,
        valve: int = 1,
        friction: float = 1.5,
        time_limit: float = 90.0,
        start_distance: float = 2.4,
        noise: SensorNoise | None = None,
        gui: bool = False,
        engage_offset: float = 0.02,
        engage_angle: float = math.radians(15.0),
        engage_tilt: float = math.radians(35.0),
        slip_offset: float = 0.035,
        slip_angle: float = math.radians(25.0),
        grip_torque: float = 8.0,
    ) -> None:
        if not isinstance(valve, (int, np.integer)) or not 0 <= int(valve) < len(VALVE_LAYOUT):
            raise ValidationError(f"Expected valve as an index 0..{len(VALVE_LAYOUT) - 1}, got {valve!r}")
        if friction < 0 or not math.isfinite(friction):
            raise ValidationError(f"Expected friction >= 0 N m, got {friction!r}")
        if not time_limit > 0:
            raise ValidationError(f"Expected a positive time_limit in s, got {time_limit!r}")
        self.seed = int(seed)
        self.valve = int(valve)
        self.friction = float(friction)
        self.time_limit = float(time_limit)
        self.start_distance = float(start_distance)
        self.engage_offset, self.engage_angle, self.engage_tilt = engage_offset, engage_angle, engage_tilt
        self.slip_offset, self.slip_angle, self.grip_torque = slip_offset, slip_angle, grip_torque
        self.coupling_stiffness = 40.0
        self.current = self._make_current(current, current_direction, gust_std)
        self.pb = self._make_client(gui)
        self.panel = self.pb.loadURDF(str(urdf_path("panel")), [0.0, 0.0, 0.0], useFixedBase=True, flags=2)
        names = {self.pb.getJointInfo(self.panel, i)[1].decode(): i for i in range(self.pb.getNumJoints(self.panel))}
        self.valve_joints = [names[f"valve{i}_joint"] for i in range(len(VALVE_LAYOUT))]
        y, z = VALVE_LAYOUT[self.valve]
        #: valve frame: origin at the T-bar centre, axes of the panel (x into it, z up)
        self.valve_origin = np.array([-VALVE_STEM, y, z])
        self.valve_rotation = np.eye(3)
        self.robot = IAUV(
            self.pb,
            tool="vgripper_ft",
            current=self.current,
            seed=self.seed,
            noise=noise,
            start_pose=self._start_pose(self.seed),
        )
        # the detector looks for the bar: three points on its face turned to the vehicle, the
        # panel normal (x, into the panel) for the viewing angle, the bar's length for its angle
        bar_l, bar_t = VALVE_BAR
        face = -bar_t / 2
        self.robot.set_target(
            self.panel,
            self.valve_joints[self.valve],
            offset=(-VALVE_STEM, 0, 0),
            points=[(face, 0.0, 0.0), (face, 0.0, 0.35 * bar_l), (face, 0.0, -0.35 * bar_l)],
            normal=(1.0, 0.0, 0.0),
            size=bar_l,
        )
        self.robot.add_control_hook(self._on_control)
        self.robot.add_force_hook(self._on_force)
        self.reset(self.seed)

    # ------------------------------------------------------------ set-up
    def _make_client(self, gui: bool) -> Any:
        """The simulation this world lives in: PyBullet (another engine's world overrides this)."""
        return BulletClient(gui=gui)

    @staticmethod
    def _make_current(current: Any, direction: Sequence[float], gust_std: float) -> WaterCurrent:
        if isinstance(current, WaterCurrent):
            return current
        if isinstance(current, str):
            REGIMES.check(current)
            return WaterCurrent.from_level(current, direction=direction, gust_std=gust_std)
        v = check_array("current", current, shape=(3,))
        return WaterCurrent(v, gust_std=gust_std)

    def _start_pose(self, seed: int) -> NDArray[np.float64]:
        rng = np.random.default_rng([seed, 1])
        o = self.valve_origin
        return np.array(
            [
                o[0] - self.start_distance + rng.uniform(-0.2, 0.2),
                o[1] + rng.uniform(-0.3, 0.3),
                o[2] + rng.uniform(-0.1, 0.1),
                rng.uniform(-0.15, 0.15),
            ]
        )

    def reset(self, seed: int | None = None) -> Observation:
        """Valves closed, the vehicle at a seeded start pose, sensors re-seeded."""
        if seed is not None:
            self.seed = int(seed)
        for j in self.valve_joints:
            self.pb.resetJointState(self.panel, j, 0.0, 0.0)
            self.pb.setJointMotorControl2(
                self.panel, j, _VELOCITY_CONTROL, targetVelocity=0.0, force=self.pb.motor_force(self.friction)
            )
        self.robot.start_pose = self._start_pose(self.seed)
        self.engaged = False
        self.collision = False
        self.max_angle = 0.0
        self.success_time: float | None = None
        self._phi0 = 0.0
        self._torque = 0.0
        self.engagements = 0
        self.t0 = 0.0
        return self.robot.reset(self.seed)

    def start_attempt(self) -> None:
        """Start the attempt's clock now (after the current estimation, say)."""
        self.t0 = self.robot.time
        self.collision = False
        self.success_time = None
        self.max_angle = self.valve_angle()

    @property
    def attempt_time(self) -> float:
        """Seconds since :meth:`start_attempt`."""
        return self.robot.time - self.t0

    @contextmanager
    def calm_water(self) -> Iterator[None]:
        """Switch the current off inside the block (the estimator's calibration)."""
        saved = self.robot.current
        self.robot.current = WaterCurrent()
        try:
            yield
        finally:
            self.robot.current = saved

    # ------------------------------------------------------------ geometry
    def valve_angle(self, valve: int | None = None) -> float:
        """Angle of a valve (the target by default), rad."""
        j = self.valve_joints[self.valve if valve is None else valve]
        return float(self.pb.getJointState(self.panel, j)[0])

    def to_valve_frame(self, point: ArrayLike) -> NDArray[np.float64]:
        """World point (3,) in the valve frame."""
        local: NDArray[np.float64] = self.valve_rotation.T @ (np.asarray(point, float) - self.valve_origin)
        return local

    def valve_yaw(self, yaw: float) -> float:
        """A world yaw angle in the valve frame."""
        return float(wrap_angle(yaw - math.atan2(self.valve_rotation[1, 0], self.valve_rotation[0, 0])))

    def tool_roll(self, r_tip: NDArray[np.float64]) -> float:
        """Angle of the tool's z axis about the valve axis (0 = along a closed bar), rad."""
        z = self.valve_rotation.T @ r_tip[:, 2]
        return math.atan2(-z[1], z[2])

    def _grip_geometry(self) -> tuple[float, float, float, float, float]:
        """(across-bar offset, along-bar offset, depth behind the bar face, misalignment, tilt)."""
        p_tip, r_tip = self.robot.arm.tip_pose()
        p = self.to_valve_frame(p_tip)
        th = self.valve_angle()
        bar = np.array([-math.sin(th), math.cos(th)])  # bar direction in the panel (y, z) plane
        across = float(abs(p[1] * bar[1] - p[2] * bar[0]))
        along = float(abs(p[1:] @ bar))
        depth = float(p[0])  # 0: the bar is seated in the V (the tip is the seat)
        mis = _wrap_half(self.tool_roll(r_tip) - th)
        tilt = math.acos(float(np.clip((self.valve_rotation.T @ r_tip[:, 0])[0], -1, 1)))
        return across, along, depth, mis, tilt

    # ------------------------------------------------------------ world logic
    def _on_control(self, robot: IAUV) -> None:
        if robot.contacts(self.panel) > 0:
            self.collision = True
        across, along, depth, mis, tilt = self._grip_geometry()
        touching = (
            len(self.pb.getContactPoints(robot.body, self.panel, robot.arm.ft_joint, self.valve_joints[self.valve])) > 0
        )
        if not self.engaged:
            if (
                touching
                and across < self.engage_offset
                and along < 0.06
                and abs(mis) < self.engage_angle
                and tilt < self.engage_tilt
                and depth > -0.04
            ):
                self.engaged = True
                self.engagements += 1
                self._phi0 = self.tool_roll(robot.arm.tip_pose()[1]) - self.valve_angle()
        else:
            twist = wrap_angle(self.tool_roll(robot.arm.tip_pose()[1]) - self._phi0 - self.valve_angle())
            if across > self.slip_offset or along > 0.08 or depth < -0.055 or abs(twist) > self.slip_angle:
                self.engaged = False
        th = self.valve_angle()
        self.max_angle = max(self.max_angle, th)
        if (
            self.success_time is None
            and th >= QUARTER_TURN
            and not self.collision
            and robot.time - self.t0 <= self.time_limit
        ):
            self.success_time = robot.time

    def _on_force(self, robot: IAUV) -> None:
        if not self.engaged:
            self._torque = 0.0
            return
        r_tip = robot.arm.tip_pose()[1]
        twist = float(wrap_angle(self.tool_roll(r_tip) - self._phi0 - self.valve_angle()))
        tau = float(np.clip(self.coupling_stiffness * twist, -self.grip_torque, self.grip_torque))
        self._torque = tau
        axis = self.valve_rotation[:, 0]
        # tool roll and valve angle both grow with a rotation about the valve frame's +x
        self.pb.applyExternalTorque(self.panel, self.valve_joints[self.valve], (axis * tau).tolist(), 2)
        self.pb.applyExternalTorque(robot.body, robot.arm.ft_joint, (-axis * tau).tolist(), 2)

    # ------------------------------------------------------------ outcome
    def succeeded(self) -> bool:
        """A quarter turn within the time limit and no hull–panel collision."""
        return self.success_time is not None and not self.collision

    def status(self) -> dict[str, Any]:
        """Progress of the attempt (JSON-able)."""
        return {
            "success": self.succeeded(),
            "valve_angle": self.valve_angle(),
            "max_angle": self.max_angle,
            "collision": self.collision,
            "engaged": self.engaged,
            "engagements": self.engagements,
            "time": self.attempt_time,
            "success_time": None if self.success_time is None else self.success_time - self.t0,
            "timed_out": self.attempt_time > self.time_limit and self.success_time is None,
        }

    def snapshot(self, path: str | os.PathLike[str], **camera: Any) -> Path:
        """PNG of the scene; the camera looks at the panel and the vehicle by default."""
        opts = {"target": (-1.0, 0.1, 0.0), "distance": 3.6, "yaw": -120.0, "pitch": -18.0}
        opts.update(camera)
        return super().snapshot(path, **opts)

    def close(self) -> None:
        """Release the simulation."""
        self.robot.close()
        self.pb.close()


@register("valve_turning")
def _make(seed: int, **options: Any) -> ValveTurning:
    return ValveTurning(seed, **options)
