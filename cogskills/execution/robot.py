"""The small robot interface the executor talks to.

The executor never imports PyBullet: any robot (the simulated I-AUV of
:mod:`scenarios`, a ROS bridge, a test double) that implements
:class:`Robot` can run learned skills.

Frames: vehicle velocities are in the body frame (surge, sway, heave, yaw
rate); poses are ``(x, y, z, roll, pitch, yaw)`` in the world (navigation)
frame unless a field says otherwise.
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from ..validation import ValidationError

__all__ = [
    "CurrentInput",
    "Described",
    "Detection",
    "LaserDescription",
    "Observation",
    "Redetecting",
    "Robot",
    "RobotDescription",
    "RobotView",
    "robot_view",
]


@dataclass(frozen=True)
class Detection:
    """One detection of the target, as the perception reports it.

    Attributes
    ----------
    stamp : float
        Capture time, s (robot time); earlier than the observation's time by the
        detector's latency.
    pose : ndarray, shape (6,)
        Detected pose ``(x, y, z, roll, pitch, yaw)``, world frame.
    extent : ndarray or None
        Measured size of the target (e.g. its height and longer horizontal side, m),
        None when the detector does not measure it.
    covariance : ndarray, shape (6, 6), or None
        The detector's error covariance of ``pose``, None when it gives none.
    new : bool, default True
        True the first time this detection is reported; a robot that repeats its
        newest detection between two captures reports it with False, and the
        :class:`~cogskills.execution.TargetFilter` fuses it once.
    """

    stamp: float
    pose: NDArray[np.float64]
    extent: NDArray[np.float64] | None = None
    covariance: NDArray[np.float64] | None = None
    new: bool = True


@dataclass(frozen=True)
class Observation:
    """What the robot senses at one instant (all arrays read-only copies).

    Attributes
    ----------
    time : float
        Robot time in seconds.
    vehicle_pose : ndarray, shape (6,)
        Navigation estimate ``(x, y, z, roll, pitch, yaw)``.
    vehicle_velocity : ndarray, shape (6,)
        Body-frame velocity ``(u, v, w, p, q, r)``.
    joint_positions, joint_velocities : ndarray, shape (m,)
        Arm encoders (the jaw, if any, last).
    ee_pose : ndarray, shape (6,)
        End-effector pose ``(x, y, z, roll, pitch, yaw)``.
    wrench : ndarray, shape (6,)
        Wrist force/torque reading (N, N m); zeros without a sensor.
    laser : ndarray, shape (b,) or None
        Laser ranges (m), the object features F.
    target_pose : ndarray, shape (6,) or None
        Estimated target pose, None when the target is not seen.
    detections : tuple of Detection
        The detections this observation reports (the newest last), with their capture
        times and measured sizes; empty from a robot that reports none, whose finite
        ``target_pose`` then counts as a new detection captured at ``time``.
    distance : float
        Estimated end-effector-to-target distance d (m); NaN when unknown.
    current : ndarray, shape (3,) or None
        Estimated water-current force (N), when an estimate exists.  This is the one way
        the regime reaches the executor: the p-DMP blends its groups for it and the
        interpretation network reads it as evidence.
    extras : mapping
        Free-form data a robot reports for people and tools (thrust, task progress...);
        the executor reads none of it.
    """

    time: float
    vehicle_pose: NDArray[np.float64]
    vehicle_velocity: NDArray[np.float64]
    joint_positions: NDArray[np.float64]
    joint_velocities: NDArray[np.float64]
    ee_pose: NDArray[np.float64]
    wrench: NDArray[np.float64]
    laser: NDArray[np.float64] | None = None
    target_pose: NDArray[np.float64] | None = None
    distance: float = float("nan")
    current: NDArray[np.float64] | None = None
    detections: tuple[Detection, ...] = ()
    extras: Mapping[str, Any] = field(default_factory=dict)


@runtime_checkable
class Robot(Protocol):
    """What a robot provides to the executor.

    A simulated robot advances its physics inside :meth:`advance`; a real one
    waits for wall-clock time there.

    Time: :meth:`advance` must return an observation whose ``time`` is finite and
    later than the previous one; the executor aborts the run otherwise (its
    watchdog also bounds the ticks and the wall-clock time of a run).

    Optional capability, declared by implementing :class:`Redetecting` as well:
    ``redetect()`` asks the perception for a new detection of the target (the
    simulated I-AUV draws a new systematic error); the valve skill asks for it
    before a re-grasp, and a robot without it keeps its track.

    Input port, declared by implementing :class:`CurrentInput` as well:
    ``set_current_estimate(force)`` hands the robot the water-current estimate
    (N, shape (3,), or None) that an estimator outside it computed; the robot
    reports it from then on as ``Observation.current`` (the output).  A robot
    that estimates the current itself, or knows none, does without it.

    Optional capability, declared by implementing :class:`Described` as well:
    ``robot_description`` is the robot's URDF and the names of the frames and
    joints the observation refers to; the executor stores it in the run log's
    meta data (``meta["robot_description"]``, ``meta["joint_names"]``), and
    ``cogskills export`` publishes it on ``/robot_description`` and builds
    ``/tf`` from it, and from its :class:`LaserDescription` (when it has one)
    the laser's frame and its scans.  A robot without it is logged without a
    model.
    """

    def reset(self, seed: int | None = None) -> Observation:
        """Put the robot (and its world) in its initial state; return the first observation."""
        ...

    def sense(self) -> Observation:
        """Read every sensor once."""
        ...

    def command_vehicle(self, velocity: NDArray[np.float64]) -> None:
        """Body velocity set-point ``(surge, sway, heave, yaw rate)``, shape (4,)."""
        ...

    def command_arm(self, velocity: NDArray[np.float64]) -> None:
        """Joint velocity set-point, shape (m,) (the jaw, if any, excluded)."""
        ...

    def command_end_effector(self, velocity: NDArray[np.float64]) -> None:
        """Cartesian end-effector velocity ``(vx, vy, vz, wroll)`` or (6,), world frame.

        The robot maps it to joint velocities (pseudo-inverse Jacobian),
        subtracting the vehicle's own motion.
        """
        ...

    def command_gripper(self, closed: bool) -> None:
        """Open or close the tool (no-op for a passive gripper)."""
        ...

    def advance(self, duration: float) -> Observation:
        """Let ``duration`` seconds pass under the current commands; return the new observation."""
        ...

    @property
    def time(self) -> float:
        """Robot time in seconds."""
        ...

    def close(self) -> None:
        """Release resources (simulation client, connections)."""
        ...


@runtime_checkable
class Redetecting(Protocol):
    """A robot whose perception can be asked for a new detection of the target."""

    def redetect(self) -> None:
        """Drop the current target detection and detect the target again."""
        ...


@runtime_checkable
class CurrentInput(Protocol):
    """A robot that is handed its water-current estimate from outside (an estimator's port)."""

    def set_current_estimate(self, force: NDArray[np.float64] | None) -> None:
        """The current estimate ``force`` (N, shape (3,)), or None: no estimate; reported
        as ``Observation.current`` from the next observation on."""
        ...


@dataclass(frozen=True)
class LaserDescription:
    """Where the robot's laser is and how its fan of beams is laid out (``Observation.laser``).

    The beams lie in the x-y plane of the laser's own frame ``frame``, a fixed
    child of the URDF link ``parent``, at the angles ``angle_min`` ...
    ``angle_max`` from its x axis (counter-clockwise about z, evenly spaced),
    in the order of ``Observation.laser``; the ranges are measured from the
    frame's origin, as ``sensor_msgs/LaserScan`` lays out a scan.

    Attributes
    ----------
    frame : str
        Name of the laser's frame (not a link of the URDF).
    parent : str
        The URDF link the laser is fixed to.
    xyz : tuple of 3 float
        Origin of ``frame`` in ``parent``, m.
    rpy : tuple of 3 float
        Orientation of ``frame`` in ``parent``, ``(roll, pitch, yaw)``, rad (Z-Y-X).
    angle_min, angle_max : float
        Angles of the first and the last beam, rad, ``angle_min < angle_max``
        (equal for one beam).
    beams : int
        Number of beams (the length of ``Observation.laser``), >= 1.
    range_min, range_max : float
        Shortest and longest range the laser reports, m; ``range_max`` is also
        what a beam that hits nothing reads.

    Raises
    ------
    ValidationError
        Naming the field, for an empty name, a non-finite number, angles out
        of order, or ranges not ``0 <= range_min < range_max``.
    """

    frame: str
    parent: str
    xyz: tuple[float, float, float]
    rpy: tuple[float, float, float]
    angle_min: float
    angle_max: float
    beams: int
    range_min: float
    range_max: float

    def __post_init__(self) -> None:
        for name in ("frame", "parent"):
            v = getattr(self, name)
            if not isinstance(v, str) or not v.strip():
                raise ValidationError(f"LaserDescription.{name} must be a non-empty frame name, got {v!r}")
        for name in ("xyz", "rpy"):
            try:
                v = np.asarray(getattr(self, name), dtype=float)
            except (TypeError, ValueError):
                v = np.zeros(0)
            if v.shape != (3,) or not np.all(np.isfinite(v)):
                raise ValidationError(f"LaserDescription.{name} must be 3 finite numbers, got {getattr(self, name)!r}")
            object.__setattr__(self, name, tuple(float(x) for x in v))
        b = self.beams
        if isinstance(b, bool) or not isinstance(b, (int, np.integer)) or b < 1:
            raise ValidationError(f"LaserDescription.beams must be a whole number >= 1, got {b!r}")
        object.__setattr__(self, "beams", int(b))
        nums = {k: getattr(self, k) for k in ("angle_min", "angle_max", "range_min", "range_max")}
        for name, v in nums.items():
            if isinstance(v, bool) or not isinstance(v, (int, float, np.floating)) or not np.isfinite(v):
                raise ValidationError(f"LaserDescription.{name} must be a finite number, got {v!r}")
            object.__setattr__(self, name, float(v))
        if not (self.angle_min < self.angle_max or (self.beams == 1 and self.angle_min == self.angle_max)):
            raise ValidationError(
                f"LaserDescription.angle_min ({self.angle_min:g}) must be below angle_max ({self.angle_max:g}); "
                f"give the first beam's angle first"
            )
        if not 0.0 <= self.range_min < self.range_max:
            raise ValidationError(
                f"LaserDescription.range_min and range_max must satisfy 0 <= range_min < range_max, "
                f"got {self.range_min:g} and {self.range_max:g}"
            )

    def to_meta(self) -> dict[str, Any]:
        """The JSON object stored as ``meta["robot_description"]["laser"]``."""
        return {
            "frame": self.frame,
            "parent": self.parent,
            "xyz": list(self.xyz),
            "rpy": list(self.rpy),
            "angle_min": self.angle_min,
            "angle_max": self.angle_max,
            "beams": self.beams,
            "range_min": self.range_min,
            "range_max": self.range_max,
        }


@dataclass(frozen=True)
class RobotDescription:
    """The robot's model, as a run log keeps it: its URDF and what the observation's fields are in it.

    Attributes
    ----------
    urdf : str
        The URDF text the world loaded.
    name : str
        Where it came from (the shipped file's name), for people; not read back.
    joint_names : tuple of str
        The URDF joints of ``Observation.joint_positions[:4]`` (the logged arm joints), in order.
    base_link : str
        The link whose pose is ``Observation.vehicle_pose``.
    tool_link : str
        The link whose pose is ``Observation.ee_pose``.
    wrench_link : str
        The link whose frame ``Observation.wrench`` is expressed in (the F/T sensor's).
    laser : LaserDescription or None
        Where ``Observation.laser`` is measured from and how its beams are laid
        out; None when the robot does not say (its ranges are then logged but
        not exported as a scan).
    """

    urdf: str
    name: str
    joint_names: tuple[str, ...]
    base_link: str
    tool_link: str
    wrench_link: str
    laser: LaserDescription | None = None

    @property
    def sha256(self) -> str:
        """SHA-256 of the URDF text (UTF-8), hex."""
        return hashlib.sha256(self.urdf.encode("utf-8")).hexdigest()

    def to_meta(self) -> dict[str, Any]:
        """The JSON object stored as a run log's ``meta["robot_description"]`` (``laser`` only when known)."""
        out: dict[str, Any] = {
            "name": self.name,
            "sha256": self.sha256,
            "base_link": self.base_link,
            "tool_link": self.tool_link,
            "wrench_link": self.wrench_link,
            "joint_names": list(self.joint_names),
            "urdf": self.urdf,
        }
        if self.laser is not None:
            out["laser"] = self.laser.to_meta()
        return out


@runtime_checkable
class Described(Protocol):
    """A robot that says what it is: its URDF and the frames its observations are in."""

    @property
    def robot_description(self) -> RobotDescription:
        """The robot's model (the same for the whole run)."""
        ...


class RobotView:
    """A robot as the executor is handed it: the :class:`Robot` protocol and nothing else.

    Every call goes to the wrapped robot; no other of its attributes (a simulated
    robot's truth, its world, its estimator's port) can be reached through the
    view, and its observations arrive without ``Observation.extras`` (data for
    people and tools, which the executor reads none of).  Build it with
    :func:`robot_view`, which also lets through the optional capabilities the
    wrapped robot declares (:class:`Redetecting`, :class:`Described`).

    Parameters
    ----------
    robot : Robot
        The robot viewed.
    """

    __slots__ = ("_inner",)

    def __init__(self, robot: Robot) -> None:
        if not isinstance(robot, Robot):
            raise ValidationError(
                f"robot must implement cogskills.execution.Robot (sense, advance, command_*), "
                f"got {type(robot).__name__}"
            )
        self._inner = robot

    @staticmethod
    def _seen(obs: Observation) -> Observation:
        return obs if not obs.extras else replace(obs, extras={})

    def reset(self, seed: int | None = None) -> Observation:
        """The robot's :meth:`Robot.reset`."""
        return self._seen(self._inner.reset(seed))

    def sense(self) -> Observation:
        """The robot's :meth:`Robot.sense`."""
        return self._seen(self._inner.sense())

    def command_vehicle(self, velocity: NDArray[np.float64]) -> None:
        """The robot's :meth:`Robot.command_vehicle`."""
        self._inner.command_vehicle(velocity)

    def command_arm(self, velocity: NDArray[np.float64]) -> None:
        """The robot's :meth:`Robot.command_arm`."""
        self._inner.command_arm(velocity)

    def command_end_effector(self, velocity: NDArray[np.float64]) -> None:
        """The robot's :meth:`Robot.command_end_effector`."""
        self._inner.command_end_effector(velocity)

    def command_gripper(self, closed: bool) -> None:
        """The robot's :meth:`Robot.command_gripper`."""
        self._inner.command_gripper(closed)

    def advance(self, duration: float) -> Observation:
        """The robot's :meth:`Robot.advance`."""
        return self._seen(self._inner.advance(duration))

    @property
    def time(self) -> float:
        """The robot's time, s."""
        return self._inner.time

    def close(self) -> None:
        """The robot's :meth:`Robot.close`."""
        self._inner.close()


class _RedetectingView(RobotView):
    __slots__ = ()

    def redetect(self) -> None:
        """The robot's :meth:`Redetecting.redetect`."""
        self._inner.redetect()  # type: ignore[attr-defined]


class _DescribedView(RobotView):
    __slots__ = ()

    @property
    def robot_description(self) -> RobotDescription:
        """The robot's :attr:`Described.robot_description`."""
        return self._inner.robot_description  # type: ignore[attr-defined,no-any-return]


class _DescribedRedetectingView(_DescribedView):
    __slots__ = ()

    def redetect(self) -> None:
        """The robot's :meth:`Redetecting.redetect`."""
        self._inner.redetect()  # type: ignore[attr-defined]


def robot_view(robot: Robot) -> RobotView:
    """The :class:`RobotView` of ``robot`` with the capabilities it declares.

    The view implements :class:`Redetecting` when ``robot`` does and
    :class:`Described` when ``robot`` does, nothing else (not
    :class:`CurrentInput`: the current estimate is handed to the robot by an
    estimator outside the executor).

    Parameters
    ----------
    robot : Robot

    Returns
    -------
    RobotView

    Examples
    --------
    >>> from cogskills.execution import Redetecting, Robot, robot_view
    >>> from cogskills.testing import KinematicRobot
    >>> view = robot_view(KinematicRobot(target=(0.6, 0.0, -0.4)))
    >>> isinstance(view, Robot), isinstance(view, Redetecting), hasattr(view, "target")
    (True, False, False)
    """
    redetects, described = isinstance(robot, Redetecting), isinstance(robot, Described)
    if redetects and described:
        return _DescribedRedetectingView(robot)
    if described:
        return _DescribedView(robot)
    return _RedetectingView(robot) if redetects else RobotView(robot)
