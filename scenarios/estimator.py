r"""The current estimator of Carrera et al. (2015, §IV-B.1).

The vehicle has no current sensor.  Once, in calm water, it keeps a static
pose in front of a landmark (the panel) for a while and stores the mean
thrust it needed; before each attempt it keeps the same pose for the same
time.  The calibration belongs to the robot, as on a real vehicle at the
start of a mission: it runs once, with the robot's own seed
(:data:`CALIBRATION_SEED`, never an episode's), so its sensor noise and
thrust ripple differ from every attempt's and the calm-water estimate of an
attempt is small but not exactly zero.  The difference of mean thrust is the force of the current:

.. math::

    \hat F_c = -\big(\overline{R\,B f}_{now} - \overline{R\,B f}_{calm}\big)

(thrust ``f`` (5,), allocation ``B``, hull rotation ``R``; the force the
water exerts on the vehicle, in the world frame or a task frame).

:func:`begin_valve_attempt` is the whole protocol before one attempt of the
valve world (calibration in calm water once per estimator, the resets, the
valve frame) ending with the estimate published as the robot's current
estimate, the one way the regime reaches the executor.

:class:`OnlineCurrentEstimator` follows the current during the attempt with the
same principle on a running window: a disturbance observer on the vehicle's own
model.  With body velocity :math:`\nu` (the DVL), the vehicle's damping
:math:`D(\nu)\nu` and mass :math:`M`, the force of the current on the hull is

.. math::

    F_c \approx M\dot\nu + D(\nu)\nu - (R\,B f - \overline{R\,B f}_{calm})

(at rest it is the thrust comparison above); a first-order filter with time
constant ``tau`` averages it, so the estimate and the p-DMP's parameter change
smoothly.  It uses what the robot has: its thrust commands, its DVL and
heading, its own model (:class:`~scenarios.vehicle_model.VehicleModel`: the mass,
added mass and damping the robot believes, not the simulator's) and the calm-water
calibration.

The frame of the estimate is the one the robot *estimated*: the valve frame built,
as the valve skill builds it, from the detections of the target fused over the
station keeping (their median heading), never the world's valve frame.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cogskills.validation import ValidationError, check_array

from ._pilot import PoseController
from .vehicle import full_wrench_matrix
from .vehicle_model import VehicleModel

if TYPE_CHECKING:
    from .valve import ValveTurning

__all__ = [
    "CALIBRATION_SEED",
    "CurrentEstimator",
    "OnlineCurrentEstimator",
    "begin_valve_attempt",
    "detected_valve_rotation",
]

#: the robot's own seed for its calm-water calibration (outside the development seeds
#: 0-999 and the evaluation seeds from 10 000, so no attempt shares its noise)
CALIBRATION_SEED = 5_000


class CurrentEstimator:
    """Station-keeping thrust comparison.

    Parameters
    ----------
    hold_time : float
        Seconds of station keeping averaged, s.
    settle_time : float
        Seconds of station keeping before averaging starts, s.
    frame : array-like, shape (3, 3), optional
        Rotation of the frame the estimate is expressed in (world by default).
    calibration_seed : int, default CALIBRATION_SEED
        Seed of the world during the calm-water calibration (:func:`begin_valve_attempt`):
        the robot's own, not an attempt's.
    """

    def __init__(
        self,
        hold_time: float = 12.0,
        settle_time: float = 4.0,
        frame: ArrayLike | None = None,
        calibration_seed: int = CALIBRATION_SEED,
    ) -> None:
        if not hold_time > 0 or settle_time < 0:
            raise ValidationError(f"Expected hold_time > 0 and settle_time >= 0 s, got {hold_time!r}, {settle_time!r}")
        if isinstance(calibration_seed, bool) or not isinstance(calibration_seed, (int, np.integer)):
            raise ValidationError(f"Expected calibration_seed as an integer, got {calibration_seed!r}")
        self.calibration_seed = int(calibration_seed)
        self.hold_time = float(hold_time)
        self.settle_time = float(settle_time)
        self.frame = np.eye(3) if frame is None else check_array("frame", frame, shape=(3, 3))
        self.calibration_: NDArray[np.float64] | None = None
        #: headings (rad) of the target detections that arrived during the last station keeping
        self.target_yaws_: list[float] = []
        self._pose = PoseController()

    def _mean_thrust(self, robot: Any, pose: ArrayLike | None) -> NDArray[np.float64]:
        w6 = full_wrench_matrix(robot.params)
        obs = robot.sense()
        target = np.array([*obs.vehicle_pose[:3], obs.vehicle_pose[5]]) if pose is None else np.asarray(pose, float)
        robot.command_arm(np.zeros(4))
        acc = np.zeros(3)
        n = 0
        self.target_yaws_ = _new_yaws(obs, [])
        t_end = robot.time + self.settle_time + self.hold_time
        t_avg = robot.time + self.settle_time
        while robot.time < t_end - 1e-9:
            robot.command_vehicle(self._pose(obs.vehicle_pose, target))
            obs = robot.advance(robot.control_dt)
            self.target_yaws_ = _new_yaws(obs, self.target_yaws_)
            if robot.time > t_avg:
                yaw = obs.vehicle_pose[5]
                c, s = math.cos(yaw), math.sin(yaw)
                f = w6[:3] @ robot.hydro.thrust
                acc += (c * f[0] - s * f[1], s * f[0] + c * f[1], f[2])
                n += 1
        robot.command_vehicle(np.zeros(4))
        return acc / max(n, 1)

    def calibrate(self, robot: Any, pose: ArrayLike | None = None) -> CurrentEstimator:
        """Station keeping in calm water (the caller makes the water calm); store the mean thrust."""
        self.calibration_ = self._mean_thrust(robot, pose)
        return self

    def estimate(self, robot: Any, pose: ArrayLike | None = None) -> NDArray[np.float64]:
        """The current's force on the vehicle (3,), N, in :attr:`frame`."""
        return self.frame.T @ self.estimate_world(robot, pose)

    def estimate_world(self, robot: Any, pose: ArrayLike | None = None) -> NDArray[np.float64]:
        """The current's force on the vehicle (3,), N, in the world (navigation) frame; the
        detections that arrive meanwhile are kept in :attr:`target_yaws_`."""
        if self.calibration_ is None:
            raise ValidationError("the current estimator is not calibrated; call calibrate() in calm water first")
        now = self._mean_thrust(robot, pose)
        out: NDArray[np.float64] = -(now - self.calibration_)
        return out


def _new_yaws(obs: Any, yaws: list[float]) -> list[float]:
    """``yaws`` with the heading of each new detection ``obs`` reports appended."""
    for d in getattr(obs, "detections", ()) or ():
        if d.new:
            yaws.append(float(d.pose[5]))
    return yaws


def detected_valve_rotation(yaws: ArrayLike, fallback_yaw: float) -> NDArray[np.float64]:
    """The valve frame's rotation (3, 3) the robot estimates from detected target headings.

    The valve skill builds its frame as a rotation about z by the target's detected
    heading; here the headings of the detections seen during the station keeping are
    fused by their median about their circular mean (robust to the detector's
    outliers).  Without a detection the frame is the robot's own heading
    ``fallback_yaw`` (rad, navigation).

    Parameters
    ----------
    yaws : array-like, shape (n,)
        Detected target headings, rad (world frame as the robot estimates it).
    fallback_yaw : float
        Heading used when ``yaws`` is empty, rad.

    Returns
    -------
    rotation : ndarray, shape (3, 3)
    """
    a = np.asarray(yaws, float).ravel()
    if a.size == 0:
        yaw = float(fallback_yaw)
    else:
        ref = math.atan2(float(np.sin(a).mean()), float(np.cos(a).mean()))
        dev = np.angle(np.exp(1j * (a - ref)))
        yaw = ref + float(np.median(dev))
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def begin_valve_attempt(
    world: ValveTurning, seed: int, estimator: CurrentEstimator | None = None
) -> NDArray[np.float64]:
    """Estimate the current before a valve attempt and start the attempt.

    The protocol of Carrera et al. (the estimator above), done the same way by
    the scripted pilot and by the autonomous campaigns:

    1. once per estimator (one robot): reset the world with the estimator's own
       ``calibration_seed`` and calibrate in calm water (the world's current
       switched off);
    2. reset the world with ``seed`` and estimate the current by station keeping;
    3. express the estimate in the valve frame the robot estimated from the detections
       that arrived meanwhile (:func:`detected_valve_rotation`: the world's valve frame is
       never read);
    4. publish the estimate as the robot's current estimate
       (``world.robot.set_current_estimate``, read by the executor through
       ``Observation.current``) and start the attempt's clock.

    Parameters
    ----------
    world : ValveTurning
    seed : int
        World seed of the attempt (the calibration uses the estimator's own seed).
    estimator : CurrentEstimator, optional
        A calibrated estimator is reused as it is; a new one is calibrated here.

    Returns
    -------
    force : ndarray, shape (3,)
        The estimated force of the current on the vehicle, N, in the estimated valve frame
        (kept as ``estimator.frame``).
    """
    est = CurrentEstimator() if estimator is None else estimator
    robot = world.robot
    if est.calibration_ is None:
        world.reset(est.calibration_seed)
        with world.calm_water():
            est.calibrate(robot)
    world.reset(seed)
    force_world = est.estimate_world(robot)
    est.frame = detected_valve_rotation(est.target_yaws_, float(robot.sense().vehicle_pose[5]))
    force: NDArray[np.float64] = est.frame.T @ force_world
    robot.set_current_estimate(force)
    world.start_attempt()
    return force


class OnlineCurrentEstimator:
    """The current's force followed during an attempt (a disturbance observer, see the module).

    Attach it to the robot after :func:`begin_valve_attempt`: every control period it
    hands the robot its estimate (``robot.set_current_estimate``, valve frame, N), starting from the estimate in
    hand.

    Parameters
    ----------
    estimator : CurrentEstimator
        A calibrated estimator (its calm-water thrust and its frame are used).
    tau : float, default 3.0
        Time constant of the running average, s.
    model : VehicleModel, optional
        The vehicle model the observer runs on; by default the robot's own
        (``robot.model``, see :class:`~scenarios.vehicle_model.VehicleModel`), never the
        simulator's parameters.
    """

    def __init__(self, estimator: CurrentEstimator, tau: float = 3.0, model: VehicleModel | None = None) -> None:
        if estimator.calibration_ is None:
            raise ValidationError(
                "the online current estimator needs a calibrated CurrentEstimator; calibrate it first"
            )
        if not (tau > 0 and math.isfinite(tau)):
            raise ValidationError(f"Expected a positive time constant tau in s, got {tau!r}")
        self.base = estimator
        self.tau = float(tau)
        self.model = model
        self.force_: NDArray[np.float64] | None = None  # world frame, N
        self._v_prev: NDArray[np.float64] | None = None
        self._active = False

    def attach(self, robot: Any) -> OnlineCurrentEstimator:
        """Start following the current on ``robot`` (from its current estimate, if any)."""
        est = robot.current_estimate
        self.force_ = None if est is None else self.base.frame @ np.asarray(est, float)
        self._v_prev = None
        model = self.model if self.model is not None else robot.model
        self._w6 = full_wrench_matrix(robot.params)  # the thrusters' geometry (the robot's drawings)
        self._dl = np.asarray(model.linear_damping, float)
        self._dq = np.asarray(model.quadratic_damping, float)
        self._mass = model.mass + np.asarray(model.added_mass, float)
        if not self._active:
            robot.add_control_hook(self._update)
            self._active = True
        return self

    def observe(self, robot: Any) -> NDArray[np.float64]:
        """The force of the current (3,), N, world frame, before the running average.

        The inertial term uses the derivative of the filtered DVL velocity (the DVL
        holds its reading between pings: its raw difference is a train of spikes).
        """
        dt = float(robot.control_dt)
        nu = np.asarray(robot.nav_sensors.last_velocity, float)[:3]  # DVL, body frame
        a = 1.0 - math.exp(-dt / self.tau)
        if self._v_prev is None:
            self._v_prev = nu.copy()
        v_new = self._v_prev + a * (nu - self._v_prev)
        acc = (v_new - self._v_prev) / dt
        self._v_prev = v_new
        yaw = float(robot.navigation.pose()[5])
        c, s = math.cos(yaw), math.sin(yaw)
        body = self._mass * acc + self._dl * nu + self._dq * np.abs(nu) * nu - self._w6[:3] @ robot.hydro.thrust
        world = np.array([c * body[0] - s * body[1], s * body[0] + c * body[1], body[2]])
        calm = self.base.calibration_ if self.base.calibration_ is not None else np.zeros(3)
        out: NDArray[np.float64] = world + calm
        return out

    def _update(self, robot: Any) -> None:
        f = self.observe(robot)
        if self.force_ is None:
            self.force_ = f
        else:
            a = 1.0 - math.exp(-float(robot.control_dt) / self.tau)
            self.force_ = self.force_ + a * (f - self.force_)
        robot.set_current_estimate(self.base.frame.T @ self.force_)
