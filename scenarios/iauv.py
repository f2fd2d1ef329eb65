"""The simulated I-AUV (vehicle + arm + tool + sensors) behind the :class:`~cogskills.execution.Robot` protocol.

Timing: PyBullet integrates at 240 Hz; hydrodynamics, current and thrust
forces are recomputed at 60 Hz (held over four physics sub-steps); the
controllers (vehicle velocity PID, arm Jacobian mapping) run at 10 Hz by
default (``control_rate``), a pilot's and a DMP's update rate, which keeps
per-step Python work small enough for a real-time factor well above 20.  :meth:`IAUV.advance`
rounds a duration to whole control periods.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cogskills.execution.robot import Detection, LaserDescription, Observation, RobotDescription
from cogskills.geometry import euler_to_matrix
from cogskills.validation import ValidationError, check_array

from ._bullet import BulletClient
from ._detector import CameraDetection, TargetDetector, default_cameras
from ._scene_detector import SceneDetector, WatchedBody
from ._urdf import ARM_JOINTS, TOOLS, urdf_path
from .arm import READY_POSE, Arm, tip_in_vehicle
from .current import WaterCurrent
from .navigation import NavigationFilter, NavigationSensors
from .sensors import ForceTorqueSensor, LaserScanner, SensorNoise, quantise
from .vehicle import Hydrodynamics, VehicleParams, VelocityController, euler_from_matrix, quat_to_matrix
from .vehicle_model import VehicleModel

__all__ = ["IAUV", "TOOLS"]

log = logging.getLogger(__name__)

_FLAGS = 2  # pybullet.URDF_USE_INERTIA_FROM_FILE


class IAUV:
    """Girona-500-like vehicle with an ARM5E-like arm in a PyBullet world.

    Parameters
    ----------
    client : BulletClient, optional
        The simulation to live in; a new DIRECT one (owned, closed by
        :meth:`close`) when omitted.
    tool : {"vgripper_ft", "jaw"}
        Passive V-gripper with camera in hand and F/T sensor (valve task), or
        the jaw gripper (pick task).
    hold_vehicle : bool
        Hold the vehicle at ``start_pose`` (fixed base; thrusters idle), as
        for the pick task of Santos et al.
    start_pose : array-like, shape (4,)
        Initial ``(x, y, z, yaw)`` in the world frame.
    current : WaterCurrent, optional
        The water current (still water by default).
    seed : int
        Seed of every noise source (``numpy.random.default_rng``).
    noise : SensorNoise, optional
        Every sensor figure; ``SensorNoise.ideal()`` for exact readings (tests
        and ablations only).
    arm_pose : array-like, shape (4,)
        Initial arm joint angles.
    laser_pitch : float
        Downward tilt of the laser fan (rad).
    control_rate : float
        Controller frequency, Hz (divides 60 Hz).
    params : VehicleParams, optional
    gui : bool
        Ask for the GUI (only when ``client`` is omitted and a display exists).
    """

    def __init__(
        self,
        client: BulletClient | None = None,
        *,
        tool: str = "vgripper_ft",
        hold_vehicle: bool = False,
        start_pose: ArrayLike = (0.0, 0.0, 0.0, 0.0),
        current: WaterCurrent | None = None,
        seed: int = 0,
        noise: SensorNoise | None = None,
        arm_pose: ArrayLike = READY_POSE,
        laser_pitch: float = 0.0,
        control_rate: float = 10.0,
        params: VehicleParams | None = None,
        gui: bool = False,
    ) -> None:
        if tool not in TOOLS:
            raise ValidationError(f"unknown tool {tool!r}; expected one of {', '.join(TOOLS)}")
        self.start_pose = check_array("start_pose", start_pose, shape=(4,))
        if not control_rate > 0:
            raise ValidationError(f"Expected a positive control_rate in Hz, got {control_rate!r}")
        self._own_client = client is None
        self.pb = client if client is not None else BulletClient(gui=gui)
        hydro_rate = 1.0 / self.pb.step_duration
        ratio = hydro_rate / float(control_rate)
        if abs(ratio - round(ratio)) > 1e-6 or round(ratio) < 1:
            if self._own_client:
                self.pb.close()
            raise ValidationError(
                f"control_rate must divide the hydrodynamics rate {hydro_rate:g} Hz, got {control_rate!r}"
            )
        self.hydro_per_control = int(round(ratio))
        self.control_dt = self.hydro_per_control * self.pb.step_duration
        self.tool = tool
        self.hold_vehicle = bool(hold_vehicle)
        self.params = params or VehicleParams()
        self.noise = noise or SensorNoise()
        self.current = current or WaterCurrent()
        self.seed = int(seed)
        self.arm_pose0 = check_array("arm_pose", arm_pose, shape=(4,))
        self.pb.setGravity(0.0, 0.0, -9.81)
        x, y, z, yaw = self.start_pose
        self.body = self.pb.loadURDF(
            str(urdf_path(tool)),
            [x, y, z],
            self.pb.getQuaternionFromEuler([0.0, 0.0, yaw]),
            useFixedBase=self.hold_vehicle,
            flags=_FLAGS,
        )
        for link in range(-1, self.pb.getNumJoints(self.body)):
            self.pb.changeDynamics(self.body, link, linearDamping=0.0, angularDamping=0.0)
        total = sum(self.pb.getDynamicsInfo(self.body, i)[0] for i in range(-1, self.pb.getNumJoints(self.body)))
        self.total_mass = float(total)
        self.hydro = Hydrodynamics(self.pb, self.body, self.params, self.total_mass)
        self.controller = VelocityController(self.params)
        self.arm = Arm(self.pb, self.body, tool)
        self.laser = LaserScanner(self.pb, self.body, pitch=laser_pitch)
        self._target: tuple[int, int, NDArray[np.float64], Any, Any, Any] | None = None
        self.cameras = default_cameras(tool)
        self._watched: tuple[WatchedBody, ...] = ()
        self.scene_detector: SceneDetector | None = None
        self._hooks: list[Callable[[IAUV], None]] = []
        self._force_hooks: list[Callable[[IAUV], None]] = []
        self._current_estimate: NDArray[np.float64] | None = None
        self.thrusters_enabled = True
        self._closed = False
        self.reset(seed)

    # ------------------------------------------------------------ world hooks
    def add_control_hook(self, fn: Callable[[IAUV], None]) -> None:
        """Call ``fn(robot)`` after every control period (task logic of a world)."""
        self._hooks.append(fn)

    def add_force_hook(self, fn: Callable[[IAUV], None]) -> None:
        """Call ``fn(robot)`` before every hydrodynamic step (60 Hz), e.g. to apply
        buoyancy or drag to world objects; forces applied there act over the
        step's physics sub-steps (``robot.pb.step_duration`` seconds)."""
        self._force_hooks.append(fn)

    def set_target(
        self,
        body: int | None,
        link: int = -1,
        offset: Sequence[float] = (0.0, 0.0, 0.0),
        *,
        points: ArrayLike | None = None,
        normal: Sequence[float] | None = None,
        size: float | None = None,
    ) -> None:
        """Track ``body``'s ``link`` (``offset`` in its frame) as the target of the detector; None clears it.

        At the start of an episode (time 0) the camera is taken to have been running: the
        detection captured one latency earlier is already there, if the target was in view.

        Parameters
        ----------
        points : array-like, shape (k, 3), optional
            Points of the target (its frame) the cameras must see (occlusion
            rays); by default its centre and six points at 35 % of its
            bounding box's half-extents.
        normal : sequence of 3 float, optional
            The target's normal (its frame), for a planar target: the viewing
            angle of the error model is measured from it; without one, from
            the camera's optical axis.
        size : float, optional
            The target's extent (m) that sets its orientation error; by
            default its bounding box's largest dimension.
        """
        if body is None:
            self._target = None
        else:
            pts = None if points is None else check_array("points", points, ndim=2)
            self._target = (int(body), int(link), np.asarray(offset, float), pts, normal, size)
        self._apply_target()
        self._prime()

    def _apply_target(self) -> None:
        t = self._target
        if t is None:
            self.detector.set_target(None, -1, np.zeros(3), None, None, 0.1)
        else:
            self.detector.set_target(t[0], t[1], t[2], t[3], None if t[4] is None else np.asarray(t[4], float), t[5])
        self._reported = -1

    def watch(self, bodies: Sequence[WatchedBody]) -> None:
        """Report every one of ``bodies`` the cameras see in ``Observation.detections``, without
        identities, nearest first (``scenarios._scene_detector``; empty: stop watching).  Body
        ``k``'s noise has its own stream (``[seed, 61, k]``): no other draw changes."""
        self._watched = tuple(bodies)
        self._make_scene_detector()

    def _make_scene_detector(self) -> None:
        if not self._watched:
            self.scene_detector = None
            return
        self.scene_detector = SceneDetector(self.pb, self.noise, self.seed, self.cameras, self._watched)
        if self._time == 0.0:
            # as for the target: the cameras ran before the episode began
            self._capture_scene(-self.noise.detector_latency)
            self.scene_detector.scheduled(0.0)

    def redetect(self) -> None:
        """Look at the target again: a capture at the next control period, reported once it arrives.

        The detection in hand stays until the new one arrives (``Detection.new``).
        """
        self.detector.request()

    def set_current_estimate(self, force: NDArray[np.float64] | None) -> None:
        """The water-current estimate (N, shape (3,)) an estimator computed, or None: reported
        as ``Observation.current`` from the next observation on (the
        :class:`~cogskills.execution.CurrentInput` port)."""
        self._current_estimate = None if force is None else np.asarray(force, float)

    @property
    def current_estimate(self) -> NDArray[np.float64] | None:
        """The estimate last set with :meth:`set_current_estimate` (None after a reset)."""
        return self._current_estimate

    @property
    def robot_description(self) -> RobotDescription:
        """The shipped URDF this robot loaded (the :class:`~cogskills.execution.Described` capability).

        The vehicle pose is link ``vehicle``'s, the end-effector pose link
        ``tool_tip``'s, the wrench is read at the fixed joint ``ft_sensor``
        (frame of its child link ``tool``), and the logged joints are the
        four arm joints (``slew``, ``elevation``, ``elbow``, ``roll``).
        """
        path = urdf_path(self.tool)
        return RobotDescription(
            urdf=path.read_text(encoding="utf-8"),
            name=path.name,
            joint_names=tuple(j[0] for j in ARM_JOINTS),
            base_link="vehicle",
            tool_link="tool_tip",
            wrench_link="tool",
            laser=self._laser_description(),
        )

    def _laser_description(self) -> LaserDescription | None:
        """The laser's mount on link ``vehicle`` and its fan; None for a tilted fan.

        Untilted, the scanner's beams are unit rays in the vehicle's x-y plane
        from its mount, a ``sensor_msgs/LaserScan``; tilted, its rays form a
        cone, which a scan cannot describe, so the robot does not describe it.
        """
        las = self.laser
        if las.pitch != 0.0:
            return None
        half = las.fov / 2
        return LaserDescription(
            frame="laser",
            parent="vehicle",
            xyz=(float(las.mount[0]), float(las.mount[1]), float(las.mount[2])),
            rpy=(0.0, 0.0, 0.0),
            angle_min=-half,
            angle_max=half if las.n_beams > 1 else -half,
            beams=las.n_beams,
            range_min=0.0,
            range_max=las.max_range,
        )

    # --------------------------------------------------------------- protocol
    def reset(self, seed: int | None = None) -> Observation:
        """Back to the start pose at rest, controllers cleared, noise re-seeded."""
        if seed is not None:
            self.seed = int(seed)
        # two streams: what the sensors sample each control period, and the read-out noise of
        # sense(), so that reading more or less often changes nothing the control loop samples
        self._rng = np.random.default_rng(self.seed)
        self._read_rng = np.random.default_rng([self.seed, 2])
        self.current.reset(self.seed + 7919)
        nz = self.noise
        self.nav_sensors = NavigationSensors(nz, self._rng)
        self.navigation = NavigationFilter(
            dvl_std=nz.dvl_std,
            gyro_std=nz.gyro_std,
            heading_std=nz.ahrs_heading_std,
            depth_std=nz.depth_std,
            usbl_std=nz.usbl_std,
            dvl_period=1.0 / nz.dvl_rate if nz.dvl_rate > 0 else self.control_dt,
        )
        self.ft = ForceTorqueSensor(nz, self._rng)
        self.detector = TargetDetector(self.pb, nz, self._rng, self.cameras)
        self._dvl_meas = np.zeros(4)
        x, y, z, yaw = self.start_pose
        self.pb.resetBasePositionAndOrientation(self.body, [x, y, z], self.pb.getQuaternionFromEuler([0, 0, yaw]))
        self.pb.resetBaseVelocity(self.body, [0, 0, 0], [0, 0, 0])
        self.arm.reset(self.arm_pose0)
        self.controller.reset()
        self.vehicle_setpoint = np.zeros(4)
        self._ee_command: NDArray[np.float64] | None = None
        self.hydro.thrust = np.zeros(5)
        self._time = 0.0
        self._current_estimate = None
        self.ft.reset(self._tare())
        #: the vehicle model the robot believes in this world (its estimators run on it)
        self.model = VehicleModel.believed(self.params, self.total_mass, self.seed)
        self.navigation.initialise(*self._navigation_prior())
        self._apply_target()
        self._prime()
        if self._watched:
            self._make_scene_detector()
        return self.sense()

    def _navigation_prior(self) -> tuple[NDArray[np.float64], float, float]:
        """The filter's start: the true pose, the AHRS heading bias and a seeded prior error.

        The error (``nav_prior_position_std`` m in x and y, ``nav_prior_heading_std`` rad) has a
        stream of its own (``[seed, 32]``), so it shifts no other draw; the filter is told
        those standard deviations.  Returns the pose (6,) and the two figures.
        """
        nz = self.noise
        start = self.true_pose()
        start[5] += self.nav_sensors.heading_bias
        prior = np.random.default_rng([self.seed, 32])
        if nz.nav_prior_position_std:
            # horizontal only: the filter takes its first depth from the pressure sensor, as a
            # vehicle's navigation does at the surface or at a known depth
            start[:2] += prior.normal(0.0, nz.nav_prior_position_std, 3)[:2]
        if nz.nav_prior_heading_std:
            start[5] += float(prior.normal(0.0, nz.nav_prior_heading_std))
        return start, nz.nav_prior_position_std, nz.nav_prior_heading_std

    def _prime(self) -> None:
        # the camera ran before the episode began, with the vehicle at rest at its start pose:
        # the detection captured one latency before the start has just arrived
        if self._target is not None and self._time == 0.0:
            self._capture(-self.noise.detector_latency)
            self.detector.scheduled(0.0)

    def _tare(self) -> NDArray[np.float64]:
        # settle a few steps with the hull held by its buoyancy, read the sensor,
        # then put every state back: the reading becomes the sensor's zero
        if not self.hold_vehicle:
            self.hydro.update_com()
        for _ in range(3):
            if not self.hold_vehicle:
                self.hydro.apply(np.zeros(3))
            self.pb.step()
        bias = self.arm.wrench()
        x, y, z, yaw = self.start_pose
        self.pb.resetBasePositionAndOrientation(self.body, [x, y, z], self.pb.getQuaternionFromEuler([0, 0, yaw]))
        self.pb.resetBaseVelocity(self.body, [0, 0, 0], [0, 0, 0])
        self.arm.reset(self.arm_pose0)
        return bias

    @property
    def time(self) -> float:
        """Simulated time since the last reset, s."""
        return self._time

    def command_vehicle(self, velocity: ArrayLike) -> None:
        """Body velocity set-point ``(surge, sway, heave, yaw rate)`` (m/s, rad/s)."""
        self.vehicle_setpoint = check_array("vehicle velocity", velocity, shape=(4,))

    def set_thrusters(self, enabled: bool) -> None:
        """Switch the vehicle's thrusters (and its velocity controller) on or off."""
        self.thrusters_enabled = bool(enabled)
        if not enabled:
            self.hydro.thrust = np.zeros(5)
            self.controller.reset()

    def command_arm(self, velocity: ArrayLike) -> None:
        """Joint velocity set-point (4,) for slew, elevation, elbow, roll (rad/s)."""
        self._ee_command = None
        self.arm.set_joint_velocity(velocity)

    def command_end_effector(self, velocity: ArrayLike) -> None:
        """World-frame tool velocity ``(vx, vy, vz, wroll)`` or a (6,) twist.

        Re-mapped to joint velocities at every control period, with the
        vehicle's own motion subtracted (arm velocity = end-effector velocity
        minus vehicle velocity).
        """
        v = check_array("end-effector velocity", velocity)
        if v.shape == (6,):
            _, r_tip = self.arm.tip_pose()
            v = np.concatenate([v[:3], [float(r_tip[:, 0] @ v[3:])]])
        if v.shape != (4,):
            raise ValidationError(
                f"Expected end-effector velocity with 4 elements (vx, vy, vz, wroll) or 6, got {v.size}"
            )
        self._ee_command = v

    def command_gripper(self, closed: bool) -> None:
        """Close or open the jaw; the passive V-gripper ignores it."""
        self.arm.set_jaw(bool(closed))

    def advance(self, duration: float) -> Observation:
        """Simulate ``duration`` seconds (whole control periods, at least one)."""
        if not (duration >= 0) or not math.isfinite(duration):
            raise ValidationError(f"Expected a non-negative finite duration in s, got {duration!r}")
        n = max(1, int(round(duration / self.control_dt)))
        for _ in range(n):
            self._control_step()
        return self.sense()

    def _control_step(self) -> None:
        pb = self.pb
        if not self.hold_vehicle and self.thrusters_enabled:
            # the velocity loop runs on the DVL (held between pings) and the gyro
            self.hydro.thrust = self.controller.update(self.vehicle_setpoint, self._dvl_meas, self.control_dt)
        if self._ee_command is not None:
            qdot = self.arm.ee_velocity_to_joints(
                self._ee_command[:3], float(self._ee_command[3]), base_motion=not self.hold_vehicle
            )
            self.arm.set_joint_velocity(qdot)
        self.arm.apply()
        if not self.hold_vehicle:
            self.hydro.update_com()
        dt = pb.step_duration
        for _ in range(self.hydro_per_control):
            self.current.step(dt)
            if not self.hold_vehicle:
                self.hydro.apply(self.current.velocity())
            for hook in self._force_hooks:
                hook(self)
            pb.step()
            self._time += dt
        self._update_sensors()
        for hook in self._hooks:
            hook(self)

    # ----------------------------------------------------------------- sensing
    def _true_base(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        pos, orn = self.pb.getBasePositionAndOrientation(self.body)
        return np.asarray(pos), quat_to_matrix(orn)

    def _update_sensors(self) -> None:
        """One control period of the navigation sensors and filter, the F/T and the camera."""
        dt = self.control_dt
        pos, r = self._true_base()
        lin, ang = self.pb.getBaseVelocity(self.body)
        v, w = r.T @ np.asarray(lin), r.T @ np.asarray(ang)
        reading = self.nav_sensors.read(self._time, dt, pos, np.array(euler_from_matrix(r)), v, w)
        self.navigation.step(reading, dt)
        dvl = self.nav_sensors.last_velocity
        self._dvl_meas = np.array([dvl[0], dvl[1], dvl[2], reading.rates[2]])
        self.ft.update(self.arm.wrench(), dt)
        if self.detector.due(self._time):
            self._capture()
        if self.scene_detector is not None and self.scene_detector.due(self._time):
            self._capture_scene()

    def _nav_pose(self) -> NDArray[np.float64]:
        if self.noise.privileged:
            return self.true_pose()
        return self.navigation.pose()

    def _encoders(self, rng: np.random.Generator) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        nz = self.noise
        q, qd = self.arm.joint_state()
        if nz.encoder_std:
            q = q + rng.normal(0.0, nz.encoder_std, q.shape)
            qd = qd + rng.normal(0.0, nz.encoder_std, qd.shape)
        return quantise(q, nz.encoder_resolution), qd

    def _estimated_tip(
        self, nav: NDArray[np.float64], q: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Tool tip from the encoders' forward kinematics composed with the navigation estimate."""
        p_v, r_v = tip_in_vehicle(q[:4], self.tool)
        r_nav = euler_to_matrix(nav[3:])
        return nav[:3] + r_nav @ p_v, r_nav @ r_v

    def _capture(self, stamp: float | None = None) -> CameraDetection | None:
        tgt = self.target_pose_true()
        if tgt is None:
            return None
        truth, est = self._frames()
        return self.detector.capture(self._time if stamp is None else stamp, truth, est, tgt)

    def _frames(self) -> tuple[dict[str, Any], dict[str, Any]]:
        """The camera parents' true and estimated world poses (``"base"``, ``"tip"``): (position, rotation)."""
        pos, r = self._true_base()
        p_tip, r_tip = self.arm.tip_pose()
        nav = self._nav_pose()
        q, _ = self._encoders(self._rng)
        pe, re = self._estimated_tip(nav, q)
        truth = {"base": (pos, r), "tip": (p_tip, r_tip)}
        return truth, {"base": (nav[:3], euler_to_matrix(nav[3:])), "tip": (pe, re)}

    def _capture_scene(self, stamp: float | None = None) -> None:
        if self.scene_detector is not None:
            self.scene_detector.capture(self._time if stamp is None else stamp, *self._frames())

    def _scene_detections(self, pose: NDArray[np.float64]) -> tuple[Detection, ...]:
        """What the cameras report of the watched bodies (no identity), nearest first."""
        if self.scene_detector is None:
            return ()
        if self.noise.privileged:
            return self.scene_detector.truth(self._time, pose[:3])
        polled = self.scene_detector.poll(self._time, pose[:3])
        return tuple(Detection(cd.stamp, cd.pose, cd.extent, None, new) for cd, new in polled)

    def true_pose(self) -> NDArray[np.float64]:
        """Exact vehicle pose ``(x, y, z, roll, pitch, yaw)`` (the world's truth, not a sensor)."""
        pos, orn = self.pb.getBasePositionAndOrientation(self.body)
        return np.array([*pos, *euler_from_matrix(quat_to_matrix(orn))])

    def target_pose_true(self) -> tuple[NDArray[np.float64], NDArray[np.float64]] | None:
        """Exact target position (3,) and rotation (3, 3), or None without a target (the world's truth)."""
        if self._target is None:
            return None
        body, link, off = self._target[:3]
        if link < 0:
            pos, orn = self.pb.getBasePositionAndOrientation(body)
        else:
            ls = self.pb.getLinkState(body, link, computeForwardKinematics=1)
            pos, orn = ls[4], ls[5]
        r = quat_to_matrix(orn)
        return np.asarray(pos) + r @ off, r

    def sense(self) -> Observation:
        """Read every sensor once: what the robot knows, never the world's truth.

        ``vehicle_pose`` is the navigation filter's estimate, ``vehicle_velocity`` the DVL
        (linear) and gyro (angular) readings, ``ee_pose`` the encoders' forward kinematics
        composed with the navigation estimate, ``target_pose`` the newest detection that
        has arrived (also in ``detections``: its capture time ``stamp``, ``new`` True the
        first time it is reported, ``extent`` its measured height and longer horizontal
        side), then every body :meth:`watch` lets the cameras report, and ``distance`` the
        distance between the two estimates.
        """
        nz = self.noise
        pose = self._nav_pose()
        if nz.privileged:
            pos, r = self._true_base()
            lin, ang = self.pb.getBaseVelocity(self.body)
            vel = np.concatenate([r.T @ np.asarray(lin), r.T @ np.asarray(ang)])
        else:
            vel = np.concatenate([self.nav_sensors.last_velocity, self.navigation.rates])
        q, qd = self._encoders(self._read_rng)
        p_ee, r_ee = self._estimated_tip(pose, q)
        ee = np.concatenate([p_ee, euler_from_matrix(r_ee)])
        if self.arm.jaw_joints:
            q = np.append(q, self.arm.jaw_opening())
            qd = np.append(qd, 0.0)
        wrench = (self.arm.wrench() - self.ft.tare) if nz.privileged else self.ft.value.copy()
        pos, r = self._true_base()
        laser = self.laser.scan(pos, r)  # a real laser: rays from its true mount
        if nz.laser_std:
            laser = np.clip(laser + self._read_rng.normal(0, nz.laser_std, laser.shape), 0.0, self.laser.max_range)
        extras: dict[str, Any] = {"thrust": self.hydro.thrust.copy(), "wrench_command": self.controller.tau.copy()}
        target_pose = None
        detection: Detection | None = None
        distance = float("nan")
        if nz.privileged:
            tgt = self.target_pose_true()
            if tgt is not None:
                target_pose = np.concatenate([tgt[0], euler_from_matrix(tgt[1])])
                detection = Detection(self._time, target_pose, self.detector.true_extent())
        else:
            det = self.detector.poll(self._time)
            if det is not None:
                target_pose = np.array(det.pose)
                detection = Detection(det.stamp, target_pose, det.extent, None, det.ident != self._reported)
                self._reported = det.ident
        if target_pose is not None:
            distance = float(np.linalg.norm(target_pose[:3] - ee[:3]))
            target_pose.setflags(write=False)
        arrays = [pose, vel, q, qd, ee, wrench, laser]
        for a in arrays:
            a.setflags(write=False)
        return Observation(
            time=self._time,
            vehicle_pose=pose,
            vehicle_velocity=vel,
            joint_positions=q,
            joint_velocities=qd,
            ee_pose=ee,
            wrench=wrench,
            laser=laser,
            target_pose=target_pose,
            distance=distance,
            current=None if self._current_estimate is None else np.array(self._current_estimate, float),
            detections=(() if detection is None else (detection,)) + self._scene_detections(pose),
            extras=extras,
        )

    def contacts(self, other: int, link: int | None = None) -> int:
        """Number of contact points between the vehicle hull (or ``link``) and body ``other``."""
        if link is None:
            return len(self.pb.getContactPoints(self.body, other, -1))
        return len(self.pb.getContactPoints(self.body, other, link))

    def close(self) -> None:
        """Release the simulation client (when this robot created it)."""
        if self._closed:
            return
        self._closed = True
        if self._own_client:
            self.pb.close()
        else:
            try:
                self.pb.removeBody(self.body)
            except Exception:  # pragma: no cover - client already closed
                pass

    def __enter__(self) -> IAUV:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
