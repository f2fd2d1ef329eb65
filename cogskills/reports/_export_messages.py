"""The message plan of an export: every ROS 2 message of a run log, in file order, one tick at a time.

:func:`messages` yields ``(stamp_ns, topic, payload)``; the frames (``/tf``,
``/tf_static``) come from the log's poses, or from its URDF's tree posed by
the logged joints (:class:`~._robot_model.RobotModel`).  The conventions
are those documented by :func:`~cogskills.reports.export_run`.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from ..labels import Phase
from ._export_scene import SCENE_TOPIC, Scene
from ._export_sensing import Sensing
from ._export_topics import ORDER, STRING
from ._robot_model import RobotModel

if TYPE_CHECKING:
    from ..execution import RunLog

__all__ = ["clean", "messages"]

_PHASES = tuple(p.value for p in Phase)
_VALVE_STATE = ("vehicle_x", "vehicle_y", "vehicle_z", "vehicle_yaw", "ee_x", "ee_y", "ee_z", "ee_roll")
_WORLD, _VEHICLE, _EE, _FT = "world", "vehicle", "end_effector", "ft_sensor"
#: the labels of the plottable arrays' one dimension (the order of their values)
_POSTERIOR_LABEL = "approach,reach,manipulation"
_CURRENT_LABEL = "force_x,force_y,force_z"


def clean(o: Any) -> Any:
    """JSON-able copy with NaN / infinity as None and numpy values as Python ones."""
    if isinstance(o, dict):
        return {str(k): clean(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [clean(v) for v in o]
    if isinstance(o, np.ndarray):
        return clean(o.tolist())
    if isinstance(o, (np.bool_, bool)):
        return bool(o)
    if isinstance(o, (np.integer, int)):
        return int(o)
    if isinstance(o, (np.floating, float)):
        f = float(o)
        return f if math.isfinite(f) else None
    return o


def _matrix_quaternion(m: NDArray[np.float64]) -> NDArray[np.float64]:
    """Quaternion ``(x, y, z, w)`` of a rotation matrix."""
    from scipy.spatial.transform import Rotation

    return np.asarray(Rotation.from_matrix(m).as_quat())


def _quaternions(rpy: NDArray[np.float64]) -> NDArray[np.float64]:
    """``(n, 4)`` quaternions ``(x, y, z, w)`` of Z-Y-X Euler rows ``(roll, pitch, yaw)``."""
    from scipy.spatial.transform import Rotation

    if not len(rpy):
        return np.zeros((0, 4))
    return np.asarray(Rotation.from_euler("xyz", rpy).as_quat())


class _Ticks:
    """The messages of each tick of a log: its arrays, which values are finite, the message types.

    Parameters
    ----------
    log : RunLog
        The checked log.
    store : rosbags typestore
        The ROS 2 message types.
    joint_names : sequence of str
        The names of the logged joints.
    model : RobotModel or None
        The log's checked URDF.
    """

    def __init__(self, log: RunLog, store: Any, joint_names: Sequence[str], model: RobotModel | None) -> None:
        self.T = store.types
        self.model = model
        self.joint_names = joint_names
        self.a = a = log.arrays()
        self.n = n = len(a["t"])
        self.ns = np.round(a["t"][:, 0] * 1e9).astype(np.int64)
        self.poses = {}
        for name in ("vehicle_pose", "ee_pose"):
            ok = self.finite(name)
            q = np.full((n, 4), np.nan)
            q[ok] = _quaternions(a[name][ok, 3:6])
            self.poses[name] = (ok, q)
        finite = self.finite
        self.ok_target, self.ok_wrench, self.ok_joints = finite("target"), finite("wrench"), finite("joints")
        self.ok_dist, self.ok_cv = finite("distance"), finite("cmd_vehicle")
        ok_ce, self.ok_grip = finite("cmd_ee"), finite("cmd_gripper")
        self.ok_post, self.ok_x, self.ok_current = finite("phase_posterior"), finite("x"), finite("current")
        self.base = model.base_link if model is not None else _VEHICLE
        self.wrench_frame = model.wrench_link if model is not None else _FT
        # the end-effector command's roll rate is about the tool's own x axis: in the world, along that axis
        self.tool_x = np.full((n, 3), np.nan)
        ok_ee = self.poses["ee_pose"][0]
        if ok_ee.any():
            from scipy.spatial.transform import Rotation

            self.tool_x[ok_ee] = Rotation.from_quat(self.poses["ee_pose"][1][ok_ee]).apply([1.0, 0.0, 0.0])
        self.ok_ce = ok_ce & ok_ee
        self.empty = np.zeros(0)
        self.sensing = Sensing(self)

    def finite(self, name: str) -> NDArray[np.bool_]:
        """Per tick, whether every value of the channel ``name`` is finite."""
        return np.asarray(np.all(np.isfinite(self.a[name]), axis=1), dtype=np.bool_)

    # ------------------------------------------------------------ message parts
    def numbers(self, values: NDArray[np.float64], label: str) -> Any:
        """A ``Float64MultiArray`` whose one dimension is named ``label``."""
        T = self.T
        size = len(values)
        return T["std_msgs/msg/Float64MultiArray"](
            layout=T["std_msgs/msg/MultiArrayLayout"](
                dim=[T["std_msgs/msg/MultiArrayDimension"](label=label, size=size, stride=size)], data_offset=0
            ),
            data=np.asarray(values, dtype=np.float64),
        )

    def header(self, k: int, frame: str) -> Any:
        """The header of tick ``k`` in ``frame``."""
        sec, nsec = divmod(int(self.ns[k]), 1_000_000_000)
        return self.T["std_msgs/msg/Header"](
            stamp=self.T["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec), frame_id=frame
        )

    def vec3(self, x: Any, y: Any, z: Any) -> Any:
        return self.T["geometry_msgs/msg/Vector3"](x=float(x), y=float(y), z=float(z))

    def quat(self, q: Any) -> Any:
        return self.T["geometry_msgs/msg/Quaternion"](x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3]))

    def pose_msg(self, k: int, name: str) -> Any:
        """The logged pose ``name`` of tick ``k``."""
        p, q = self.a[name][k], self.poses[name][1][k]
        Point = self.T["geometry_msgs/msg/Point"]
        return self.T["geometry_msgs/msg/Pose"](
            position=Point(x=float(p[0]), y=float(p[1]), z=float(p[2])), orientation=self.quat(q)
        )

    def tf(self, k: int, name: str, child: str) -> Any:
        """``world`` -> ``child`` from the logged pose ``name`` of tick ``k``."""
        p, q = self.a[name][k], self.poses[name][1][k]
        return self.T["geometry_msgs/msg/TransformStamped"](
            header=self.header(k, _WORLD),
            child_frame_id=child,
            transform=self.T["geometry_msgs/msg/Transform"](
                translation=self.vec3(p[0], p[1], p[2]), rotation=self.quat(q)
            ),
        )

    def tf_matrix(self, stamp: Any, parent: str, child: str, m: NDArray[np.float64]) -> Any:
        """``parent`` -> ``child`` from the homogeneous transform ``m``."""
        p, q = m[:3, 3], _matrix_quaternion(m[:3, :3])
        return self.T["geometry_msgs/msg/TransformStamped"](
            header=self.T["std_msgs/msg/Header"](stamp=stamp, frame_id=parent),
            child_frame_id=child,
            transform=self.T["geometry_msgs/msg/Transform"](
                translation=self.vec3(p[0], p[1], p[2]), rotation=self.quat(q)
            ),
        )

    def twist(self, v: Sequence[float], angular_axis: int) -> Any:
        """The twist of a command ``(linear x, y, z, rate)``, the rate about ``angular_axis``."""
        ang = [0.0, 0.0, 0.0]
        ang[angular_axis] = float(v[3])
        return self.T["geometry_msgs/msg/Twist"](
            linear=self.vec3(v[0], v[1], v[2]), angular=self.vec3(ang[0], ang[1], ang[2])
        )

    # ------------------------------------------------------------ one tick
    def tick(self, k: int) -> Iterator[tuple[str, Any]]:
        """The messages of tick ``k``, topic by topic."""
        yield from self._frames(k)
        yield from self._state(k)
        yield from self.sensing.tick(k)
        yield from self._commands(k)
        yield from self._phases(k)

    def _frames(self, k: int) -> Iterator[tuple[str, Any]]:
        model, poses = self.model, self.poses
        tfs = []
        if model is None:  # no URDF: the two logged poses as frames of the world
            for name, child in (("vehicle_pose", _VEHICLE), ("ee_pose", _EE)):
                if poses[name][0][k]:
                    tfs.append(self.tf(k, name, child))
        else:  # the URDF's tree: world -> base link, then every moving joint posed by the joint states
            if poses["vehicle_pose"][0][k]:
                tfs.append(self.tf(k, "vehicle_pose", model.base_link))
            if self.ok_joints[k]:
                stamp = self.header(k, "").stamp
                tfs += [self.tf_matrix(stamp, p, c, m) for p, c, m in model.moving_transforms(self.a["joints"][k])]
        if tfs:
            yield "/tf", self.T["tf2_msgs/msg/TFMessage"](transforms=tfs)

    def _state(self, k: int) -> Iterator[tuple[str, Any]]:
        T, a = self.T, self.a
        for name, topic in (("vehicle_pose", "/cogskills/vehicle/pose"), ("ee_pose", "/cogskills/end_effector/pose")):
            if self.poses[name][0][k]:
                yield (
                    topic,
                    T["geometry_msgs/msg/PoseStamped"](header=self.header(k, _WORLD), pose=self.pose_msg(k, name)),
                )
        if self.ok_target[k]:
            p = a["target"][k]
            Point = T["geometry_msgs/msg/Point"]
            yield (
                "/cogskills/target",
                T["geometry_msgs/msg/PointStamped"](
                    header=self.header(k, _WORLD), point=Point(x=float(p[0]), y=float(p[1]), z=float(p[2]))
                ),
            )
        if self.ok_wrench[k]:
            w = a["wrench"][k]
            yield (
                "/cogskills/wrench",
                T["geometry_msgs/msg/WrenchStamped"](
                    header=self.header(k, self.wrench_frame),
                    wrench=T["geometry_msgs/msg/Wrench"](
                        force=self.vec3(w[0], w[1], w[2]), torque=self.vec3(w[3], w[4], w[5])
                    ),
                ),
            )
        if self.ok_joints[k]:
            yield (
                "/cogskills/joint_states",
                T["sensor_msgs/msg/JointState"](
                    header=self.header(k, ""),
                    name=list(self.joint_names),
                    position=a["joints"][k].astype(np.float64),
                    velocity=self.empty,
                    effort=self.empty,
                ),
            )
        if self.ok_dist[k]:
            yield "/cogskills/distance", T["std_msgs/msg/Float64"](data=float(a["distance"][k, 0]))

    def _commands(self, k: int) -> Iterator[tuple[str, Any]]:
        T, a = self.T, self.a
        TwistStamped = T["geometry_msgs/msg/TwistStamped"]
        if self.ok_cv[k]:
            yield (
                "/cogskills/cmd/vehicle",
                TwistStamped(header=self.header(k, self.base), twist=self.twist(a["cmd_vehicle"][k], 2)),
            )
        if self.ok_ce[k]:
            v, w = a["cmd_ee"][k], a["cmd_ee"][k, 3] * self.tool_x[k]
            yield (
                "/cogskills/cmd/end_effector",
                TwistStamped(
                    header=self.header(k, _WORLD),
                    twist=T["geometry_msgs/msg/Twist"](
                        linear=self.vec3(v[0], v[1], v[2]), angular=self.vec3(w[0], w[1], w[2])
                    ),
                ),
            )
        if self.ok_grip[k]:
            yield "/cogskills/cmd/gripper", T["std_msgs/msg/Bool"](data=bool(a["cmd_gripper"][k, 0] > 0.5))

    def _phases(self, k: int) -> Iterator[tuple[str, Any]]:
        a, String = self.a, self.T[STRING]
        f = a["phase_filtered"][k, 0]
        yield "/cogskills/phase", String(data=_PHASES[int(a["phase"][k, 0])])
        if math.isfinite(f) and int(f) in (0, 1, 2):
            yield "/cogskills/phase_filtered", String(data=_PHASES[int(f)])
        if self.ok_post[k]:
            yield "/cogskills/phase_posterior", self.numbers(a["phase_posterior"][k], _POSTERIOR_LABEL)
        if self.ok_current[k]:
            yield "/cogskills/current", self.numbers(a["current"][k], _CURRENT_LABEL)
        yield (
            "/cogskills/context",
            {
                "phase": _PHASES[int(a["phase"][k, 0])],
                "phase_filtered": _PHASES[int(f)] if math.isfinite(f) and int(f) in (0, 1, 2) else None,
                "phase_posterior": (
                    {p: float(v) for p, v in zip(_PHASES, a["phase_posterior"][k])} if self.ok_post[k] else None
                ),
                "valve_frame": {d: float(v) for d, v in zip(_VALVE_STATE, a["x"][k])} if self.ok_x[k] else None,
            },
        )


def _tail(log: RunLog, ticks: _Ticks, scene: Scene | None) -> list[tuple[int, int, int, str, Any]]:
    """The events, the once-only messages and the scene's, sorted by ``(stamp, topic, index)``."""
    T, model, ns = ticks.T, ticks.model, ticks.ns
    # the events and the run message: few, sorted once by (stamp, topic, index)
    tail: list[tuple[int, int, int, str, Any]] = [
        (int(round(float(e["t"]) * 1e9)), ORDER["/cogskills/events"], i, "/cogskills/events", e)
        for i, e in enumerate(log.events)
    ]
    t0 = min([*(int(v) for v in ns[:1]), *(r[0] for r in tail)], default=0)
    doc = log.to_json()
    run = {"schema_version": doc["schema_version"], "meta": doc["meta"], "outcome": doc["outcome"]}
    tail.append((t0, ORDER["/cogskills/run"], 0, "/cogskills/run", run))
    if model is not None:
        tail.append((t0, ORDER["/robot_description"], 0, "/robot_description", T[STRING](data=model.urdf)))
        sec, nsec = divmod(t0, 1_000_000_000)
        stamp0 = T["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec)
        fixed = [ticks.tf_matrix(stamp0, p, c, m) for p, c, m in model.fixed] + ticks.sensing.static(stamp0)
        if fixed:
            static = T["tf2_msgs/msg/TFMessage"](transforms=fixed)
            tail.append((t0, ORDER["/tf_static"], 0, "/tf_static", static))
    if scene is not None:
        for i, (stamp, msg) in enumerate(scene.messages(T, t0)):
            tail.append((stamp, ORDER[SCENE_TOPIC], i, SCENE_TOPIC, msg))
    tail.sort(key=lambda r: r[:3])
    return tail


def messages(
    log: RunLog, store: Any, joint_names: Sequence[str], model: RobotModel | None, scene: Scene | None = None
) -> Iterator[tuple[int, str, Any]]:
    """Every message ``(stamp_ns, topic, payload)`` in file order, built one tick at a time.

    The order is by stamp, then by topic (the order of :data:`EXPORT_TOPICS`),
    then by tick; only the events (sorted once) and the messages of the ticks
    that share one stamp are held at a time, so memory does not grow with the
    length of the log.  Payloads are ROS messages or JSON dicts.
    """
    ticks = _Ticks(log, store, joint_names, model)
    tick, n, ns = ticks.tick, ticks.n, ticks.ns
    tail = _tail(log, ticks, scene)
    j = 0
    k = 0
    while k < n:
        stamp = int(ns[k])
        end = k + 1
        while end < n and int(ns[end]) == stamp:
            end += 1
        while j < len(tail) and tail[j][0] < stamp:
            yield tail[j][0], tail[j][3], clean(tail[j][4])
            j += 1
        same = []
        while j < len(tail) and tail[j][0] == stamp:
            same.append((tail[j][1], tail[j][2], tail[j][3], clean(tail[j][4])))
            j += 1
        if end == k + 1 and not same:
            for topic, msg in tick(k):
                yield stamp, topic, msg
        else:  # ticks (and events) sharing a stamp: topic by topic, each in tick order
            group = sorted(
                [*((ORDER[topic], i, topic, msg) for i in range(k, end) for topic, msg in tick(i)), *same],
                key=lambda r: r[:2],
            )
            for _, _, topic, msg in group:
                yield stamp, topic, msg
        k = end
    for stamp, _, _, topic, payload in tail[j:]:
        yield stamp, topic, clean(payload)
