"""Run logs in the field's formats: MCAP for Foxglove and PlotJuggler, rosbag2 for ROS 2.

A saved :class:`~cogskills.execution.RunLog` (``STEM.npz`` + ``STEM.json``)
becomes one MCAP file or one rosbag2 bag whose topics carry standard ROS 2
messages (:data:`EXPORT_TOPICS`), so the tools people already use open a run
without cogskills.  :func:`export_run` documents the topics and conventions.
"""

from __future__ import annotations

import json
import math
import os
import sqlite3
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from ..validation import ValidationError
from ._robot_model import RobotModel, robot_model

if TYPE_CHECKING:
    from ..execution import RunLog

__all__ = ["EXPORT_FORMATS", "EXPORT_TOPICS", "RunExport", "export_run", "export_runs", "read_run_log"]

#: the formats :func:`export_run` writes
EXPORT_FORMATS = ("mcap", "rosbag2")

_PHASES = ("approach", "reach", "manipulation")
_VALVE_STATE = ("vehicle_x", "vehicle_y", "vehicle_z", "vehicle_yaw", "ee_x", "ee_y", "ee_z", "ee_roll")
_WORLD, _VEHICLE, _EE, _FT = "world", "vehicle", "end_effector", "ft_sensor"
_JSON = "json"
#: the labels of the plottable arrays' one dimension (the order of their values)
_POSTERIOR_LABEL = "approach,reach,manipulation"
_CURRENT_LABEL = "force_x,force_y,force_z"
_STRING = "std_msgs/msg/String"

#: topic to message type (``"json"``: JSON text in a ``std_msgs/msg/String``)
EXPORT_TOPICS: dict[str, str] = {
    "/robot_description": "std_msgs/msg/String",
    "/tf_static": "tf2_msgs/msg/TFMessage",
    "/tf": "tf2_msgs/msg/TFMessage",
    "/cogskills/vehicle/pose": "geometry_msgs/msg/PoseStamped",
    "/cogskills/end_effector/pose": "geometry_msgs/msg/PoseStamped",
    "/cogskills/target": "geometry_msgs/msg/PointStamped",
    "/cogskills/wrench": "geometry_msgs/msg/WrenchStamped",
    "/cogskills/joint_states": "sensor_msgs/msg/JointState",
    "/cogskills/distance": "std_msgs/msg/Float64",
    "/cogskills/cmd/vehicle": "geometry_msgs/msg/TwistStamped",
    "/cogskills/cmd/end_effector": "geometry_msgs/msg/TwistStamped",
    "/cogskills/cmd/gripper": "std_msgs/msg/Bool",
    "/cogskills/phase": "std_msgs/msg/String",
    "/cogskills/phase_filtered": "std_msgs/msg/String",
    "/cogskills/phase_posterior": "std_msgs/msg/Float64MultiArray",
    "/cogskills/current": "std_msgs/msg/Float64MultiArray",
    "/cogskills/context": _JSON,
    "/cogskills/events": _JSON,
    "/cogskills/run": _JSON,
}


@dataclass(frozen=True)
class RunExport:
    """What :func:`export_run` wrote.

    Attributes
    ----------
    path : pathlib.Path
        The MCAP file or the rosbag2 directory.
    format : str
        ``"mcap"`` or ``"rosbag2"``.
    messages : dict of str to int
        Messages written per topic (topics without messages are left out).
    start_ns, end_ns : int
        First and last stamp, ns (both 0 for an empty export).
    """

    path: Path
    format: str
    messages: dict[str, int] = field(default_factory=dict)
    start_ns: int = 0
    end_ns: int = 0

    @property
    def total(self) -> int:
        """Messages written on all topics."""
        return sum(self.messages.values())


# ---------------------------------------------------------------- reading the log
def _stem(path: str | os.PathLike[str]) -> Path:
    p = Path(path)
    return p.with_suffix("") if p.suffix in (".npz", ".json") else p


def read_run_log(path: str | os.PathLike[str]) -> RunLog:
    """Load and check a saved run log.

    Parameters
    ----------
    path : str or path-like
        The log's stem (the path without ``.npz``/``.json``) or one of its
        two files.

    Returns
    -------
    log : RunLog
        The log, with every channel as long as ``t`` and valid times.

    Raises
    ------
    ValidationError
        When either file is missing or is not part of a run log, the log
        is inconsistent (channels of different lengths, times that are not
        finite, negative or decreasing, malformed events), or a file is over
        one of the limits of :meth:`RunLog.load <cogskills.execution.RunLog.load>`
        (sizes, nesting, number lengths, times).
    """
    from ..execution import RunLog

    stem = _stem(path)
    js, npz = stem.with_suffix(".json"), stem.with_suffix(".npz")
    missing = [p.name for p in (js, npz) if not p.is_file()]
    if missing:
        raise ValidationError(
            f"RUN_LOG {path}: no run log there (missing {', '.join(missing)}); "
            f"give the stem of a log written by `cogskills run --logs DIR`"
        )
    try:
        return RunLog.load(stem)
    except ValidationError as exc:
        raise ValidationError(f"RUN_LOG {exc}") from None


def _check_log(log: RunLog, name: str) -> None:
    log.check(name)


# ---------------------------------------------------------------- message plan
def _clean(o: Any) -> Any:
    """JSON-able copy with NaN / infinity as None and numpy values as Python ones."""
    if isinstance(o, dict):
        return {str(k): _clean(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_clean(v) for v in o]
    if isinstance(o, np.ndarray):
        return _clean(o.tolist())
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


_ORDER = {t: i for i, t in enumerate(EXPORT_TOPICS)}


@dataclass
class _Counts:
    """Messages written per topic and the first and last stamp, kept while the messages stream."""

    messages: dict[str, int] = field(default_factory=dict)
    start_ns: int | None = None
    end_ns: int | None = None

    def result(self, path: Path, fmt: str) -> RunExport:
        """What was written at ``path``, the topics in the order of :data:`EXPORT_TOPICS`."""
        return RunExport(
            path=path,
            format=fmt,
            messages=dict(sorted(self.messages.items(), key=lambda kv: _ORDER[kv[0]])),
            start_ns=self.start_ns or 0,
            end_ns=self.end_ns or 0,
        )

    def add(self, topic: str, ns: int) -> int:
        """Count one message; returns its sequence number on its topic."""
        seq = self.messages.get(topic, 0)
        self.messages[topic] = seq + 1
        self.start_ns = ns if self.start_ns is None else min(self.start_ns, ns)
        self.end_ns = ns if self.end_ns is None else max(self.end_ns, ns)
        return seq


def _messages(
    log: RunLog, store: Any, joint_names: Sequence[str], model: RobotModel | None
) -> Iterator[tuple[int, str, Any]]:
    """Every message ``(stamp_ns, topic, payload)`` in file order, built one tick at a time.

    The order is by stamp, then by topic (the order of :data:`EXPORT_TOPICS`),
    then by tick; only the events (sorted once) and the messages of the ticks
    that share one stamp are held at a time, so memory does not grow with the
    length of the log.  Payloads are ROS messages or JSON dicts.
    """
    T = store.types
    Time, Header = T["builtin_interfaces/msg/Time"], T["std_msgs/msg/Header"]
    Point, Quat, Vec3 = T["geometry_msgs/msg/Point"], T["geometry_msgs/msg/Quaternion"], T["geometry_msgs/msg/Vector3"]
    Pose, PoseStamped = T["geometry_msgs/msg/Pose"], T["geometry_msgs/msg/PoseStamped"]
    Transform, TransformStamped = T["geometry_msgs/msg/Transform"], T["geometry_msgs/msg/TransformStamped"]
    TFMessage, PointStamped = T["tf2_msgs/msg/TFMessage"], T["geometry_msgs/msg/PointStamped"]
    Wrench, WrenchStamped = T["geometry_msgs/msg/Wrench"], T["geometry_msgs/msg/WrenchStamped"]
    Twist, TwistStamped = T["geometry_msgs/msg/Twist"], T["geometry_msgs/msg/TwistStamped"]
    JointState, Float64, Bool = T["sensor_msgs/msg/JointState"], T["std_msgs/msg/Float64"], T["std_msgs/msg/Bool"]
    String, Float64MultiArray = T[_STRING], T["std_msgs/msg/Float64MultiArray"]
    Layout, Dim = T["std_msgs/msg/MultiArrayLayout"], T["std_msgs/msg/MultiArrayDimension"]

    def numbers(values: NDArray[np.float64], label: str) -> Any:
        size = len(values)
        return Float64MultiArray(
            layout=Layout(dim=[Dim(label=label, size=size, stride=size)], data_offset=0),
            data=np.asarray(values, dtype=np.float64),
        )

    a = log.arrays()
    n = len(a["t"])
    ns = np.round(a["t"][:, 0] * 1e9).astype(np.int64)

    def header(k: int, frame: str) -> Any:
        sec, nsec = divmod(int(ns[k]), 1_000_000_000)
        return Header(stamp=Time(sec=sec, nanosec=nsec), frame_id=frame)

    def finite(name: str) -> NDArray[np.bool_]:
        return np.asarray(np.all(np.isfinite(a[name]), axis=1), dtype=np.bool_)

    poses = {}
    for name in ("vehicle_pose", "ee_pose"):
        ok = finite(name)
        q = np.full((n, 4), np.nan)
        q[ok] = _quaternions(a[name][ok, 3:6])
        poses[name] = (ok, q)
    ok_target, ok_wrench, ok_joints = finite("target"), finite("wrench"), finite("joints")
    ok_dist, ok_cv, ok_ce, ok_grip = finite("distance"), finite("cmd_vehicle"), finite("cmd_ee"), finite("cmd_gripper")
    ok_post, ok_x, ok_current = finite("phase_posterior"), finite("x"), finite("current")

    def pose_msg(k: int, name: str) -> Any:
        p, q = a[name][k], poses[name][1][k]
        return Pose(
            position=Point(x=float(p[0]), y=float(p[1]), z=float(p[2])),
            orientation=Quat(x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3])),
        )

    def tf(k: int, name: str, child: str) -> Any:
        p, q = a[name][k], poses[name][1][k]
        return TransformStamped(
            header=header(k, _WORLD),
            child_frame_id=child,
            transform=Transform(
                translation=Vec3(x=float(p[0]), y=float(p[1]), z=float(p[2])),
                rotation=Quat(x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3])),
            ),
        )

    def tf_matrix(stamp: Any, parent: str, child: str, m: NDArray[np.float64]) -> Any:
        p, q = m[:3, 3], _matrix_quaternion(m[:3, :3])
        return TransformStamped(
            header=Header(stamp=stamp, frame_id=parent),
            child_frame_id=child,
            transform=Transform(
                translation=Vec3(x=float(p[0]), y=float(p[1]), z=float(p[2])),
                rotation=Quat(x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3])),
            ),
        )

    base = model.base_link if model is not None else _VEHICLE
    wrench_frame = model.wrench_link if model is not None else _FT
    # the end-effector command's roll rate is about the tool's own x axis: in the world, along that axis
    tool_x = np.full((n, 3), np.nan)
    ok_ee = poses["ee_pose"][0]
    if ok_ee.any():
        from scipy.spatial.transform import Rotation

        tool_x[ok_ee] = Rotation.from_quat(poses["ee_pose"][1][ok_ee]).apply([1.0, 0.0, 0.0])
    ok_ce = ok_ce & ok_ee

    def twist(v: Sequence[float], angular_axis: int) -> Any:
        ang = [0.0, 0.0, 0.0]
        ang[angular_axis] = float(v[3])
        return Twist(
            linear=Vec3(x=float(v[0]), y=float(v[1]), z=float(v[2])), angular=Vec3(x=ang[0], y=ang[1], z=ang[2])
        )

    empty = np.zeros(0)

    def tick(k: int) -> Iterator[tuple[str, Any]]:
        """The messages of tick ``k``, topic by topic."""
        tfs = []
        if model is None:  # no URDF: the two logged poses as frames of the world
            for name, child in (("vehicle_pose", _VEHICLE), ("ee_pose", _EE)):
                if poses[name][0][k]:
                    tfs.append(tf(k, name, child))
        else:  # the URDF's tree: world -> base link, then every moving joint posed by the joint states
            if poses["vehicle_pose"][0][k]:
                tfs.append(tf(k, "vehicle_pose", model.base_link))
            if ok_joints[k]:
                stamp = header(k, "").stamp
                tfs += [tf_matrix(stamp, p, c, m) for p, c, m in model.moving_transforms(a["joints"][k])]
        if tfs:
            yield "/tf", TFMessage(transforms=tfs)
        for name, topic in (("vehicle_pose", "/cogskills/vehicle/pose"), ("ee_pose", "/cogskills/end_effector/pose")):
            if poses[name][0][k]:
                yield topic, PoseStamped(header=header(k, _WORLD), pose=pose_msg(k, name))
        if ok_target[k]:
            p = a["target"][k]
            yield (
                "/cogskills/target",
                PointStamped(header=header(k, _WORLD), point=Point(x=float(p[0]), y=float(p[1]), z=float(p[2]))),
            )
        if ok_wrench[k]:
            w = a["wrench"][k]
            yield (
                "/cogskills/wrench",
                WrenchStamped(
                    header=header(k, wrench_frame),
                    wrench=Wrench(
                        force=Vec3(x=float(w[0]), y=float(w[1]), z=float(w[2])),
                        torque=Vec3(x=float(w[3]), y=float(w[4]), z=float(w[5])),
                    ),
                ),
            )
        if ok_joints[k]:
            yield (
                "/cogskills/joint_states",
                JointState(
                    header=header(k, ""),
                    name=list(joint_names),
                    position=a["joints"][k].astype(np.float64),
                    velocity=empty,
                    effort=empty,
                ),
            )
        if ok_dist[k]:
            yield "/cogskills/distance", Float64(data=float(a["distance"][k, 0]))
        if ok_cv[k]:
            yield (
                "/cogskills/cmd/vehicle",
                TwistStamped(header=header(k, base), twist=twist(a["cmd_vehicle"][k], 2)),
            )
        if ok_ce[k]:
            v, w = a["cmd_ee"][k], a["cmd_ee"][k, 3] * tool_x[k]
            yield (
                "/cogskills/cmd/end_effector",
                TwistStamped(
                    header=header(k, _WORLD),
                    twist=Twist(
                        linear=Vec3(x=float(v[0]), y=float(v[1]), z=float(v[2])),
                        angular=Vec3(x=float(w[0]), y=float(w[1]), z=float(w[2])),
                    ),
                ),
            )
        if ok_grip[k]:
            yield "/cogskills/cmd/gripper", Bool(data=bool(a["cmd_gripper"][k, 0] > 0.5))
        f = a["phase_filtered"][k, 0]
        yield "/cogskills/phase", String(data=_PHASES[int(a["phase"][k, 0])])
        if math.isfinite(f) and int(f) in (0, 1, 2):
            yield "/cogskills/phase_filtered", String(data=_PHASES[int(f)])
        if ok_post[k]:
            yield "/cogskills/phase_posterior", numbers(a["phase_posterior"][k], _POSTERIOR_LABEL)
        if ok_current[k]:
            yield "/cogskills/current", numbers(a["current"][k], _CURRENT_LABEL)
        yield (
            "/cogskills/context",
            {
                "phase": _PHASES[int(a["phase"][k, 0])],
                "phase_filtered": _PHASES[int(f)] if math.isfinite(f) and int(f) in (0, 1, 2) else None,
                "phase_posterior": (
                    {p: float(v) for p, v in zip(_PHASES, a["phase_posterior"][k])} if ok_post[k] else None
                ),
                "valve_frame": {d: float(v) for d, v in zip(_VALVE_STATE, a["x"][k])} if ok_x[k] else None,
            },
        )

    # the events and the run message: few, sorted once by (stamp, topic, index)
    tail: list[tuple[int, int, int, str, Any]] = [
        (int(round(float(e["t"]) * 1e9)), _ORDER["/cogskills/events"], i, "/cogskills/events", e)
        for i, e in enumerate(log.events)
    ]
    t0 = min([*(int(v) for v in ns[:1]), *(r[0] for r in tail)], default=0)
    doc = log.to_json()
    run = {"schema_version": doc["schema_version"], "meta": doc["meta"], "outcome": doc["outcome"]}
    tail.append((t0, _ORDER["/cogskills/run"], 0, "/cogskills/run", run))
    if model is not None:
        tail.append((t0, _ORDER["/robot_description"], 0, "/robot_description", T[_STRING](data=model.urdf)))
        if model.fixed:
            sec, nsec = divmod(t0, 1_000_000_000)
            stamp0 = Time(sec=sec, nanosec=nsec)
            static = TFMessage(transforms=[tf_matrix(stamp0, p, c, m) for p, c, m in model.fixed])
            tail.append((t0, _ORDER["/tf_static"], 0, "/tf_static", static))
    tail.sort(key=lambda r: r[:3])
    j = 0
    k = 0
    while k < n:
        stamp = int(ns[k])
        end = k + 1
        while end < n and int(ns[end]) == stamp:
            end += 1
        while j < len(tail) and tail[j][0] < stamp:
            yield tail[j][0], tail[j][3], _clean(tail[j][4])
            j += 1
        same = []
        while j < len(tail) and tail[j][0] == stamp:
            same.append((tail[j][1], tail[j][2], tail[j][3], _clean(tail[j][4])))
            j += 1
        if end == k + 1 and not same:
            for topic, msg in tick(k):
                yield stamp, topic, msg
        else:  # ticks (and events) sharing a stamp: topic by topic, each in tick order
            group = sorted(
                [*((_ORDER[topic], i, topic, msg) for i in range(k, end) for topic, msg in tick(i)), *same],
                key=lambda r: r[:2],
            )
            for _, _, topic, msg in group:
                yield stamp, topic, msg
        k = end
    for stamp, _, _, topic, payload in tail[j:]:
        yield stamp, topic, _clean(payload)


#: topics a late subscriber must still get (ROS 2 publishes them transient-local)
_LATCHED = ("/robot_description", "/tf_static")


def _latched_qos() -> list[Any]:
    """The offered QoS of a latched topic: reliable, transient local, keep last 1."""
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

    zero = QosTime(0, 0)
    return [
        Qos(
            QosHistory.KEEP_LAST,
            1,
            QosReliability.RELIABLE,
            QosDurability.TRANSIENT_LOCAL,
            zero,
            zero,
            QosLiveliness.AUTOMATIC,
            zero,
            False,
        )
    ]


def _typestore() -> Any:
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


# ---------------------------------------------------------------- writers
def _write_mcap(
    messages: Iterable[tuple[int, str, Any]], store: Any, path: Path, run_doc: dict[str, Any], counts: _Counts
) -> None:
    from mcap.writer import CompressionType, Writer
    from rosbags.rosbag2.metadata import dump_qos_v8

    from .. import __version__

    String = store.types["std_msgs/msg/String"]
    with open(path, "wb") as fh:
        w = Writer(fh, compression=CompressionType.ZSTD)
        w.start(profile="ros2", library=f"cogskills {__version__}")
        schemas: dict[str, int] = {}
        channels: dict[str, int] = {}
        for ns, topic, msg in messages:
            typ = EXPORT_TOPICS[topic]
            wire = _STRING if typ == _JSON else typ
            if topic not in channels:  # registered with the topic's first message
                if wire not in schemas:
                    msgdef, _ = store.generate_msgdef(wire, ros_version=2)
                    schemas[wire] = w.register_schema(name=wire, encoding="ros2msg", data=msgdef.encode())
                qos = {"offered_qos_profiles": dump_qos_v8(_latched_qos())} if topic in _LATCHED else {}
                channels[topic] = w.register_channel(
                    topic=topic, message_encoding="cdr", schema_id=schemas[wire], metadata=qos
                )
            if typ == _JSON:
                msg = String(data=json.dumps(msg, allow_nan=False))
            data = bytes(store.serialize_cdr(msg, wire))
            seq = counts.add(topic, ns)
            w.add_message(channel_id=channels[topic], log_time=ns, publish_time=ns, data=data, sequence=seq)
        w.add_metadata(name="cogskills.run", data={k: json.dumps(v, allow_nan=False) for k, v in run_doc.items()})
        w.finish()  # type: ignore[no-untyped-call]


def _write_rosbag2(messages: Iterable[tuple[int, str, Any]], store: Any, path: Path, counts: _Counts) -> None:
    from rosbags.rosbag2 import StoragePlugin, Writer

    from .. import __version__

    String = store.types[_STRING]
    with Writer(path, version=8, storage_plugin=StoragePlugin.SQLITE3) as w:
        w.set_custom_data(_BAG_MARK, f"cogskills {__version__}")
        conns = {}
        for ns, topic, msg in messages:
            typ = EXPORT_TOPICS[topic]
            wire = _STRING if typ == _JSON else typ
            if topic not in conns:  # added with the topic's first message
                qos = _latched_qos() if topic in _LATCHED else []
                conns[topic] = w.add_connection(topic, wire, typestore=store, offered_qos_profiles=qos)
            if typ == _JSON:
                msg = String(data=json.dumps(msg, allow_nan=False))
            w.write(conns[topic], ns, store.serialize_cdr(msg, wire))
            counts.add(topic, ns)


def _is_our_mcap(path: Path) -> bool:
    """An MCAP file that cogskills wrote (its header names the library) and that reads."""
    from mcap.reader import make_reader

    if not path.is_file() or path.is_symlink():
        return False
    try:
        with open(path, "rb") as fh:
            return str(make_reader(fh).get_header().library).startswith("cogskills")
    except Exception:  # anything that does not read as MCAP is not ours
        return False


def _is_our_bag(path: Path) -> bool:
    """A rosbag2 bag that cogskills wrote: its metadata names cogskills and it holds only the bag's files."""
    from ruamel.yaml import YAML

    meta = path / "metadata.yaml"
    if not path.is_dir() or path.is_symlink() or not meta.is_file() or meta.is_symlink():
        return False
    try:
        info = YAML(typ="safe", pure=True).load(meta.read_text(encoding="utf-8"))["rosbag2_bagfile_information"]
        files = {str(f) for f in info["relative_file_paths"]}
        ours = str((info.get("custom_data") or {}).get(_BAG_MARK, "")).startswith("cogskills")
    except Exception:  # metadata that does not parse as a bag's is not ours
        return False
    allowed = {"metadata.yaml"} | {f + sfx for f in files for sfx in ("", "-wal", "-shm", "-journal")}
    return ours and all(p.name in allowed and p.is_file() and not p.is_symlink() for p in path.iterdir())


_BAG_MARK = "cogskills.writer"


def _check_out(out: Path, fmt: str, overwrite: bool) -> None:
    """Refuse, before any work, an ``out`` that may not be replaced or whose nearest folder cannot be written."""
    if out.is_symlink():
        raise ValidationError(f"OUT {out} is a symbolic link; give the path of the file itself")
    if out.exists():
        if not overwrite:
            raise ValidationError(f"OUT {out} exists; remove it, choose another path or pass overwrite=True (--force)")
        if fmt == "mcap" and out.is_dir():
            raise ValidationError(f"OUT {out} is a directory; an MCAP export is one file, give a file path")
        ours = _is_our_mcap(out) if fmt == "mcap" else _is_our_bag(out)
        if not ours:
            what = "an MCAP file cogskills wrote" if fmt == "mcap" else "a rosbag2 bag cogskills wrote"
            raise ValidationError(f"OUT {out} exists and is not {what}; not replacing it (remove it yourself)")
    parent = out.absolute().parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir() or not os.access(parent, os.W_OK | os.X_OK):
        raise ValidationError(
            f"OUT {out}: cannot write there ({parent} is not a writable folder); choose a writable path"
        )


def _place(out: Path, fmt: str, overwrite: bool, write: Callable[[Path], None]) -> None:
    """Write the export beside ``out`` and move it into place (see `cogskills._atomic`)."""
    from .._atomic import atomic_path, staged_dir

    _check_out(out, fmt, overwrite)

    def failed(exc: OSError | sqlite3.Error) -> OSError:
        # a full disk, a failing device: not the input's fault (exit 1)
        text = str(exc).strip()
        reason = getattr(exc, "strerror", None) or (text.splitlines()[0] if text else type(exc).__name__)
        return OSError(
            f"OUT {out}: writing failed ({reason}); nothing was left at OUT; free some space or choose another path"
        )

    if fmt == "mcap":
        with atomic_path(
            out, overwrite=overwrite, is_ours=_is_our_mcap, flag="OUT", what="an MCAP file cogskills wrote"
        ) as part:
            try:
                write(part)
            except (OSError, sqlite3.Error) as exc:
                raise failed(exc) from exc
    else:
        with staged_dir(
            out,
            overwrite=overwrite,
            is_ours=_is_our_bag,
            flag="OUT",
            what="a rosbag2 bag cogskills wrote",
            create=False,
        ) as part:
            try:
                write(part)
            except (OSError, sqlite3.Error) as exc:
                raise failed(exc) from exc


def export_run(
    log: RunLog | str | os.PathLike[str],
    out: str | os.PathLike[str],
    format: str,
    *,
    joint_names: Sequence[str] | None = None,
    overwrite: bool = False,
) -> RunExport:
    """Write a run log as an MCAP file or a rosbag2 bag.

    Parameters
    ----------
    log : RunLog or str or path-like
        The log, or the stem (or one file) of a saved log, read with
        :func:`read_run_log`.
    out : str or path-like
        The MCAP file (conventionally ``*.mcap``) or the rosbag2 directory
        to create; missing parent directories are created.
    format : str
        The output format, ``"mcap"`` or ``"rosbag2"`` (case-insensitive);
        required, there is no default (``cogskills export`` takes ``mcap``
        when OUT ends in ``.mcap``).
    joint_names : sequence of 4 str, optional
        Names of the four logged arm joints in ``sensor_msgs/JointState``;
        default the log's ``meta["joint_names"]`` when it has them, else
        its URDF's (``meta["robot_description"]``), else ``joint_1`` ...
        ``joint_4``.  A log with a URDF takes only the URDF's names.
    overwrite : bool
        Replace an existing ``out`` when it is what this function writes:
        an MCAP file whose header names cogskills, or a rosbag2 bag whose
        metadata names cogskills and that holds only the bag's files.
        Without it an existing ``out`` is an error, and anything else
        (another file or folder, a symbolic link) is never replaced.

    Returns
    -------
    RunExport
        The path written and the messages per topic.

    Raises
    ------
    ValidationError
        For an unknown format, a file that is not a run log or is over a
        limit (see docs/limits.md), bad joint names, a robot description
        that is refused (see below), or an ``out`` that
        exists or cannot be written; ``out`` is checked first, before the
        log is read.  Nothing is left at ``out`` on error.
    OSError
        When writing fails part way (a full disk): not the input's fault.
        Nothing is left at ``out``.

    Notes
    -----
    The topics and what they carry:

    | topic | message type | from the log |
    | --- | --- | --- |
    | `/robot_description` | `std_msgs/msg/String` | the URDF the world used, once, first |
    | `/tf_static` | `tf2_msgs/msg/TFMessage` | the URDF's fixed joints (wrist sensor, tool tip), once |
    | `/tf` | `tf2_msgs/msg/TFMessage` | `world` → base link (`vehicle_pose`), then every moving joint (`joints`) |
    | `/cogskills/vehicle/pose` | `geometry_msgs/msg/PoseStamped` | `vehicle_pose`, frame `world` |
    | `/cogskills/end_effector/pose` | `geometry_msgs/msg/PoseStamped` | `ee_pose`, frame `world` |
    | `/cogskills/target` | `geometry_msgs/msg/PointStamped` | `target`, frame `world` |
    | `/cogskills/wrench` | `geometry_msgs/msg/WrenchStamped` | `wrench`, frame of the sensor's link (`tool`) (N, N m) |
    | `/cogskills/joint_states` | `sensor_msgs/msg/JointState` | `joints` (positions, rad) |
    | `/cogskills/distance` | `std_msgs/msg/Float64` | `distance` to the target, m |
    | `/cogskills/cmd/vehicle` | `geometry_msgs/msg/TwistStamped` | `cmd_vehicle`, frame of the base link (`vehicle`) |
    | `/cogskills/cmd/end_effector` | `geometry_msgs/msg/TwistStamped` | `cmd_ee`, frame `world` |
    | `/cogskills/cmd/gripper` | `std_msgs/msg/Bool` | `cmd_gripper` (closed) |
    | `/cogskills/phase` | `std_msgs/msg/String` | the executed phase (`approach`, `reach`, `manipulation`) |
    | `/cogskills/phase_filtered` | `std_msgs/msg/String` | the network's filtered phase, when it has one |
    | `/cogskills/phase_posterior` | `std_msgs/msg/Float64MultiArray` | `phase_posterior`: approach, reach, manipulation |
    | `/cogskills/current` | `std_msgs/msg/Float64MultiArray` | `current`: the water-current force estimate (N) |
    | `/cogskills/context` | JSON | executed and filtered phase, phase posterior, valve-frame state |
    | `/cogskills/events` | JSON | every event: memory answers, phase changes, aborts... |
    | `/cogskills/run` | JSON | the run's meta and outcome, once |

    The URDF is the one the executor stored in the log's meta data when its
    robot has the :class:`~cogskills.execution.Described` capability (the
    simulated I-AUV has); it is checked before anything is written: its
    text must hash to the stored SHA-256, hold no DOCTYPE, entity or
    include, parse as one tree of links rooted at the vehicle's link, and
    name the logged joints and the links of the poses and the wrench.  A
    log without one exports without `/robot_description` and `/tf_static`,
    its `/tf` is the star `world` → `vehicle`, `world` → `end_effector`, and
    its wrench is in frame `ft_sensor`.

    The frames are the URDF's links.  `/tf` carries, each tick, `world` →
    base link from the vehicle pose and one transform per moving joint
    (parent link → child link) posed by the logged joint positions with
    `yourdfpy`; moving joints the log does not hold (the jaw's fingers)
    are at 0.  `/tf_static` carries every fixed joint once, at the first
    stamp.  Both it and `/robot_description` are offered transient local
    (latched, as ROS 2 publishes them), so a late subscriber still gets them.

    The two arrays are plottable value by value (`.data[0]` ... in
    Foxglove and PlotJuggler); their one `layout.dim` names the values in
    order (`approach,reach,manipulation`; `force_x,force_y,force_z`).  The
    current estimate is in the frame the robot reports it in (the valve
    world's: the valve frame), so it is numbers, not a vector of a frame.

    Poses are `(x, y, z, roll, pitch, yaw)` in the Z-Y-X convention (the
    rotation `Rz(yaw) Ry(pitch) Rx(roll)`), written as quaternions
    `(x, y, z, w)`.  The vehicle command `(surge, sway, heave, yaw rate)`
    is the twist's linear x, y, z and angular z, in the base link's frame;
    the end-effector command `(vx, vy, vz, roll rate)` is a twist in
    `world`: its linear part the commanded tool-tip velocity, its angular
    part the roll rate times the tool's own x axis (from `ee_pose`), so a
    tick without the end-effector pose publishes no such command.  A tick
    whose values for a topic are not all finite (a target not seen, a
    channel the run did not fill) publishes nothing on that topic.  Stamps
    are the robot's time, `round(t * 1e9)` ns, both in the headers and as
    the log (receive) time; events keep their own time, and the run message
    has the first stamp.

    The MCAP file has the `ros2` profile (what ROS 2's own MCAP storage
    writes, so `ros2 bag play`, `rosbags` and `cogskills register` read it):
    every channel is CDR-encoded with its `ros2msg` schema (the ROS 2 Jazzy
    definitions), the JSON topics are `std_msgs/msg/String` holding JSON
    text, and the meta and outcome are also the metadata record
    `cogskills.run`.  The rosbag2 bag is format version 8 with SQLite
    storage (as written by ROS 2 Iron and later), the same messages, and
    its metadata's `custom_data` names the writer (`cogskills.writer`).
    NaN becomes `null`
    in JSON.  The messages are built one tick at a time and streamed to
    the writer, so memory does not grow with the length of the log.
    Writing is atomic: the export is built beside `out` and moved into
    place only when complete (see the file-writing rule in the reliability
    page of the user guide).
    """
    fmt = str(format).strip().lower()
    if fmt not in EXPORT_FORMATS:
        raise ValidationError(f"format {format!r} is not known; choose one of {', '.join(EXPORT_FORMATS)}")
    from ..execution import RunLog

    _check_out(Path(out), fmt, overwrite)  # before any work
    if isinstance(log, RunLog):
        _check_log(log, "given")
        the_log = log
    elif isinstance(log, (str, os.PathLike)):
        the_log = read_run_log(log)
    else:
        raise ValidationError(f"log must be a RunLog or the path of a saved one, got {type(log).__name__}")
    names, model = _checked(the_log, joint_names, None if isinstance(log, RunLog) else log)
    store = _typestore()
    counts = _Counts()
    path = Path(out)

    _place(path, fmt, overwrite, lambda p: _write(fmt, the_log, names, model, store, p, counts))
    return counts.result(path, fmt)


def _names_and_model(log: RunLog, joint_names: Sequence[str] | None) -> tuple[list[str], RobotModel | None]:
    """The joint names of the export and the log's checked URDF (None without one)."""
    width = log.arrays()["joints"].shape[1]
    model = robot_model(log.meta, width)
    names = joint_names if joint_names is not None else log.meta.get("joint_names")
    if names is None:
        names = list(model.joint_names) if model is not None else [f"joint_{i + 1}" for i in range(width)]
    if not isinstance(names, (list, tuple)) or not all(isinstance(s, str) and s.strip() for s in names):
        raise ValidationError(f"joint_names must be {width} non-empty strings, got {names!r}")
    names = [s.strip() for s in names]
    if len(names) != width or len(set(names)) != width:
        raise ValidationError(
            f"joint_names must be {width} distinct names (one per logged joint), got {len(names)}: {', '.join(names)}"
        )
    if model is not None and names != list(model.joint_names):
        raise ValidationError(
            f"joint_names {', '.join(names)} are not the joints the log's URDF names for its positions "
            f"({', '.join(model.joint_names)}); leave them out, the log has them"
        )
    return names, model


def _checked(
    log: RunLog, joint_names: Sequence[str] | None, where: str | os.PathLike[str] | None
) -> tuple[list[str], RobotModel | None]:
    """:func:`_names_and_model`, a refused robot description naming the log it is in."""
    try:
        return _names_and_model(log, joint_names)
    except ValidationError as exc:
        if where is None or not str(exc).startswith("meta."):
            raise
        raise ValidationError(f"RUN_LOG {_stem(where)}: {exc}") from None


def _write(
    fmt: str, log: RunLog, names: list[str], model: RobotModel | None, store: Any, path: Path, counts: _Counts
) -> None:
    """Stream the log's messages into ``path`` (counted afresh in ``counts``)."""
    counts.messages.clear()
    counts.start_ns = counts.end_ns = None
    messages = _messages(log, store, names, model)
    if fmt == "mcap":
        _write_mcap(messages, store, path, _clean({"meta": log.meta, "outcome": log.outcome}), counts)
    else:
        _write_rosbag2(messages, store, path, counts)


def _run_logs(folder: Path) -> list[Path]:
    """The stems of the run logs in ``folder`` (each ``STEM.json`` beside its ``STEM.npz``), by name."""
    return sorted(
        p.with_suffix("")
        for p in folder.iterdir()
        if p.suffix == ".json" and p.is_file() and not p.is_symlink() and p.with_suffix(".npz").is_file()
    )


def export_runs(
    logs: str | os.PathLike[str],
    out: str | os.PathLike[str],
    format: str = "mcap",
    *,
    overwrite: bool = False,
) -> list[RunExport]:
    """Write every run log of a folder as one MCAP file each, ``OUT/STEM.mcap``, all or nothing.

    Parameters
    ----------
    logs : str or path-like
        A folder of run logs (``STEM.npz`` + ``STEM.json`` pairs, as
        ``cogskills run --logs DIR`` and the campaigns keep them); other
        files in it are left alone.
    out : str or path-like
        The folder to write the MCAP files into; created when missing.
    format : str
        ``"mcap"``, the only format of a folder export (a rosbag2 bag is a
        folder per log: export those one by one with :func:`export_run`).
    overwrite : bool
        Replace existing ``OUT/STEM.mcap`` files that cogskills wrote
        (as in :func:`export_run`); other files in ``out`` are kept.

    Returns
    -------
    list of RunExport
        One per log, in the order of the stems' names.

    Raises
    ------
    ValidationError
        When ``logs`` is not a folder or holds no run log, a log is refused
        (as by :func:`export_run`), or a destination may not be written.
        Every log and every destination is checked before the first file
        is written, and the files are built in a private folder beside
        ``out`` and moved in together, so nothing is left on error.
    OSError
        When writing fails part way (a full disk); nothing is left.

    Notes
    -----
    Each log is read twice (checked, then written), so memory holds one
    log at a time whatever the folder's size.
    """
    from .._atomic import staged_dir

    fmt = str(format).strip().lower()
    if fmt != "mcap":
        raise ValidationError(
            f"format {format!r}: a folder of run logs exports as MCAP files (one per log); "
            f"give --format mcap, or export each log to a rosbag2 bag by its stem"
        )
    folder, dest = Path(logs), Path(out)
    if not folder.is_dir():
        raise ValidationError(f"RUN_LOG {logs}: not a folder of run logs; give a folder or the stem of one log")
    stems = _run_logs(folder)
    if not stems:
        raise ValidationError(
            f"RUN_LOG {logs}: no run log in this folder (no STEM.json beside its STEM.npz); "
            f"give the folder `cogskills run --logs DIR` wrote"
        )
    if dest.exists() and not dest.is_dir():
        raise ValidationError(f"OUT {out} is a file; a folder of run logs exports into a folder, give a folder path")
    if dest.is_symlink():
        raise ValidationError(f"OUT {out} is a symbolic link; give the path of the folder itself")
    targets = [dest / f"{stem.name}.mcap" for stem in stems]
    for target in targets:  # before any work
        _check_out(target, fmt, overwrite)
    for stem in stems:  # every log checked before the first is written
        _checked(read_run_log(stem), None, stem)
    store = _typestore()
    done: list[RunExport] = []
    with staged_dir(
        dest,
        overwrite=overwrite,
        is_ours=_is_our_mcap,
        merge=True,
        flag="OUT",
        what="an MCAP file cogskills wrote",
    ) as work:
        for stem, target in zip(stems, targets):
            log = read_run_log(stem)
            names, model = _checked(log, None, stem)
            counts = _Counts()
            try:
                _write(fmt, log, names, model, store, work / target.name, counts)
            except (OSError, sqlite3.Error) as exc:
                reason = getattr(exc, "strerror", None) or type(exc).__name__
                raise OSError(
                    f"OUT {out}: writing {target.name} failed ({reason}); nothing was left at OUT; "
                    f"free some space or choose another path"
                ) from exc
            done.append(counts.result(target, fmt))
    return done
