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
import zipfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from ..validation import ValidationError

if TYPE_CHECKING:
    from ..execution import RunLog

__all__ = ["EXPORT_FORMATS", "EXPORT_TOPICS", "RunExport", "export_run", "read_run_log"]

#: the formats :func:`export_run` writes
EXPORT_FORMATS = ("mcap", "rosbag2")

_PHASES = ("approach", "reach", "manipulation")
_VALVE_STATE = ("vehicle_x", "vehicle_y", "vehicle_z", "vehicle_yaw", "ee_x", "ee_y", "ee_z", "ee_roll")
_WORLD, _VEHICLE, _EE, _FT = "world", "vehicle", "end_effector", "ft_sensor"
_JSON = "json"

#: topic to message type (``"json"`` for the JSON topics; std_msgs/msg/String in rosbag2)
EXPORT_TOPICS: dict[str, str] = {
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
    "/cogskills/context": _JSON,
    "/cogskills/events": _JSON,
    "/cogskills/run": _JSON,
}

_JSON_SCHEMAS: dict[str, dict[str, Any]] = {
    "/cogskills/context": {
        "title": "cogskills.Context",
        "description": "The executed phase, the network's filtered phase and its posterior at one tick.",
        "type": "object",
        "properties": {
            "phase": {"type": "string", "enum": list(_PHASES)},
            "phase_filtered": {"type": ["string", "null"], "enum": [*_PHASES, None]},
            "phase_posterior": {
                "type": ["object", "null"],
                "properties": {p: {"type": "number"} for p in _PHASES},
            },
            "valve_frame": {
                "type": ["object", "null"],
                "description": "the 8 DoF of the valve task in the valve frame (m, rad)",
                "properties": {k: {"type": "number"} for k in _VALVE_STATE},
            },
        },
        "required": ["phase"],
    },
    "/cogskills/events": {
        "title": "cogskills.Event",
        "description": "An executor event: memory answer, phase change, abort, re-grasp...",
        "type": "object",
        "properties": {"t": {"type": "number"}, "event": {"type": "string"}},
        "required": ["t", "event"],
    },
    "/cogskills/run": {
        "title": "cogskills.Run",
        "description": "The run's meta data (task, regime, options) and its outcome.",
        "type": "object",
        "properties": {
            "schema_version": {"type": "integer"},
            "meta": {"type": "object"},
            "outcome": {"type": "object"},
        },
        "required": ["meta", "outcome"],
    },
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
        When either file is missing or is not part of a run log, or the log
        is inconsistent (channels of different lengths, times that are not
        finite, negative or decreasing, malformed events).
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
        doc = json.loads(js.read_text())
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise ValidationError(
            f"RUN_LOG {js} is not a run log ({type(exc).__name__}: "
            f"{str(exc).splitlines()[0] if str(exc) else 'unreadable'})"
        ) from None
    if not (
        isinstance(doc, dict)
        and "schema_version" in doc
        and isinstance(doc.get("meta"), dict)
        and isinstance(doc.get("events"), list)
    ):
        raise ValidationError(
            f"RUN_LOG {js} is not a run log (expected an object with schema_version, meta and events)"
        )
    try:
        with np.load(npz, allow_pickle=False) as z:
            names = set(z.files)
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise ValidationError(
            f"RUN_LOG {npz} is not a run log ({type(exc).__name__}: "
            f"{str(exc).splitlines()[0] if str(exc) else 'unreadable'})"
        ) from None
    if "t" not in names:
        raise ValidationError(f"RUN_LOG {npz} is not a run log (no channel 't')")
    log = RunLog.load(stem)
    _check_log(log, str(stem))
    return log


def _check_log(log: RunLog, name: str) -> None:
    a = log.arrays()
    n = len(a["t"])
    for k, v in a.items():
        if v.ndim != 2 or len(v) != n:
            raise ValidationError(
                f"run log {name}: channel {k!r} has {len(v)} rows but 't' has {n}; the log is damaged, save it again"
            )
    t = a["t"][:, 0]
    if n and not np.all(np.isfinite(t)):
        raise ValidationError(f"run log {name}: channel 't' holds NaN or infinite times")
    if n and t[0] < 0:
        raise ValidationError(f"run log {name}: channel 't' starts at {t[0]:g} s; times must be >= 0")
    if n > 1 and np.any(np.diff(t) < 0):
        back = int(np.argmax(np.diff(t) < 0)) + 1
        raise ValidationError(f"run log {name}: channel 't' decreases at tick {back}; times must not go back")
    ph = a["phase"][:, 0]
    if n and not np.all(np.isin(ph, (0, 1, 2))):
        raise ValidationError(f"run log {name}: channel 'phase' must hold 0, 1 or 2 at every tick")
    for i, e in enumerate(log.events):
        if not (
            isinstance(e, dict)
            and isinstance(e.get("event"), str)
            and isinstance(e.get("t"), (int, float))
            and math.isfinite(e["t"])
            and e["t"] >= 0
        ):
            raise ValidationError(f"run log {name}: event {i} needs a string 'event' and a time 't' >= 0")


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


def _quaternions(rpy: NDArray[np.float64]) -> NDArray[np.float64]:
    """``(n, 4)`` quaternions ``(x, y, z, w)`` of Z-Y-X Euler rows ``(roll, pitch, yaw)``."""
    from scipy.spatial.transform import Rotation

    if not len(rpy):
        return np.zeros((0, 4))
    return np.asarray(Rotation.from_euler("xyz", rpy).as_quat())


@dataclass
class _Plan:
    """Messages per topic: ``(stamp_ns, payload)`` with payload a ROS message or a JSON dict."""

    topics: dict[str, list[tuple[int, Any]]]

    def ordered(self) -> list[tuple[int, int, str, Any]]:
        rows = [(ns, k, topic, msg) for topic, msgs in self.topics.items() for k, (ns, msg) in enumerate(msgs)]
        order = {t: i for i, t in enumerate(EXPORT_TOPICS)}
        rows.sort(key=lambda r: (r[0], order[r[2]], r[1]))
        return rows


def _plan(log: RunLog, store: Any, joint_names: Sequence[str]) -> _Plan:
    T = store.types
    Time, Header = T["builtin_interfaces/msg/Time"], T["std_msgs/msg/Header"]
    Point, Quat, Vec3 = T["geometry_msgs/msg/Point"], T["geometry_msgs/msg/Quaternion"], T["geometry_msgs/msg/Vector3"]
    Pose, PoseStamped = T["geometry_msgs/msg/Pose"], T["geometry_msgs/msg/PoseStamped"]
    Transform, TransformStamped = T["geometry_msgs/msg/Transform"], T["geometry_msgs/msg/TransformStamped"]
    TFMessage, PointStamped = T["tf2_msgs/msg/TFMessage"], T["geometry_msgs/msg/PointStamped"]
    Wrench, WrenchStamped = T["geometry_msgs/msg/Wrench"], T["geometry_msgs/msg/WrenchStamped"]
    Twist, TwistStamped = T["geometry_msgs/msg/Twist"], T["geometry_msgs/msg/TwistStamped"]
    JointState, Float64, Bool = T["sensor_msgs/msg/JointState"], T["std_msgs/msg/Float64"], T["std_msgs/msg/Bool"]

    a = log.arrays()
    n = len(a["t"])
    ns = np.round(a["t"][:, 0] * 1e9).astype(np.int64)
    topics: dict[str, list[tuple[int, Any]]] = {k: [] for k in EXPORT_TOPICS}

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
    ok_post, ok_x = finite("phase_posterior"), finite("x")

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

    def twist(v: Sequence[float], angular_axis: int) -> Any:
        ang = [0.0, 0.0, 0.0]
        ang[angular_axis] = float(v[3])
        return Twist(
            linear=Vec3(x=float(v[0]), y=float(v[1]), z=float(v[2])), angular=Vec3(x=ang[0], y=ang[1], z=ang[2])
        )

    empty = np.zeros(0)
    for k in range(n):
        s = int(ns[k])
        tfs = []
        for name, child, topic in (
            ("vehicle_pose", _VEHICLE, "/cogskills/vehicle/pose"),
            ("ee_pose", _EE, "/cogskills/end_effector/pose"),
        ):
            if poses[name][0][k]:
                topics[topic].append((s, PoseStamped(header=header(k, _WORLD), pose=pose_msg(k, name))))
                tfs.append(tf(k, name, child))
        if tfs:
            topics["/tf"].append((s, TFMessage(transforms=tfs)))
        if ok_target[k]:
            p = a["target"][k]
            topics["/cogskills/target"].append(
                (s, PointStamped(header=header(k, _WORLD), point=Point(x=float(p[0]), y=float(p[1]), z=float(p[2]))))
            )
        if ok_wrench[k]:
            w = a["wrench"][k]
            topics["/cogskills/wrench"].append(
                (
                    s,
                    WrenchStamped(
                        header=header(k, _FT),
                        wrench=Wrench(
                            force=Vec3(x=float(w[0]), y=float(w[1]), z=float(w[2])),
                            torque=Vec3(x=float(w[3]), y=float(w[4]), z=float(w[5])),
                        ),
                    ),
                )
            )
        if ok_joints[k]:
            topics["/cogskills/joint_states"].append(
                (
                    s,
                    JointState(
                        header=header(k, ""),
                        name=list(joint_names),
                        position=a["joints"][k].astype(np.float64),
                        velocity=empty,
                        effort=empty,
                    ),
                )
            )
        if ok_dist[k]:
            topics["/cogskills/distance"].append((s, Float64(data=float(a["distance"][k, 0]))))
        if ok_cv[k]:
            topics["/cogskills/cmd/vehicle"].append(
                (s, TwistStamped(header=header(k, _VEHICLE), twist=twist(a["cmd_vehicle"][k], 2)))
            )
        if ok_ce[k]:
            topics["/cogskills/cmd/end_effector"].append(
                (s, TwistStamped(header=header(k, _WORLD), twist=twist(a["cmd_ee"][k], 0)))
            )
        if ok_grip[k]:
            topics["/cogskills/cmd/gripper"].append((s, Bool(data=bool(a["cmd_gripper"][k, 0] > 0.5))))
        f = a["phase_filtered"][k, 0]
        ctx: dict[str, Any] = {
            "phase": _PHASES[int(a["phase"][k, 0])],
            "phase_filtered": _PHASES[int(f)] if math.isfinite(f) and int(f) in (0, 1, 2) else None,
            "phase_posterior": (
                {p: float(v) for p, v in zip(_PHASES, a["phase_posterior"][k])} if ok_post[k] else None
            ),
            "valve_frame": {d: float(v) for d, v in zip(_VALVE_STATE, a["x"][k])} if ok_x[k] else None,
        }
        topics["/cogskills/context"].append((s, ctx))
    for e in log.events:
        topics["/cogskills/events"].append((int(round(float(e["t"]) * 1e9)), _clean(e)))
    t0 = min([*(int(v) for v in ns[:1]), *(v for v, _ in topics["/cogskills/events"])], default=0)
    doc = log.to_json()
    topics["/cogskills/run"].append(
        (t0, _clean({"schema_version": doc["schema_version"], "meta": doc["meta"], "outcome": doc["outcome"]}))
    )
    return _Plan(topics)


def _typestore() -> Any:
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


# ---------------------------------------------------------------- writers
def _write_mcap(plan: _Plan, store: Any, path: Path, run_doc: dict[str, Any]) -> None:
    from mcap.writer import CompressionType, Writer

    from .. import __version__

    with open(path, "wb") as fh:
        w = Writer(fh, compression=CompressionType.ZSTD)
        w.start(profile="", library=f"cogskills {__version__}")
        schemas: dict[str, int] = {}
        channels: dict[str, int] = {}
        for topic, msgs in plan.topics.items():
            if not msgs:
                continue
            typ = EXPORT_TOPICS[topic]
            if typ == _JSON:
                schema = _JSON_SCHEMAS[topic]
                sid = w.register_schema(name=schema["title"], encoding="jsonschema", data=json.dumps(schema).encode())
                channels[topic] = w.register_channel(topic=topic, message_encoding="json", schema_id=sid)
            else:
                if typ not in schemas:
                    msgdef, _ = store.generate_msgdef(typ, ros_version=2)
                    schemas[typ] = w.register_schema(name=typ, encoding="ros2msg", data=msgdef.encode())
                channels[topic] = w.register_channel(topic=topic, message_encoding="cdr", schema_id=schemas[typ])
        for ns, seq, topic, msg in plan.ordered():
            typ = EXPORT_TOPICS[topic]
            data = json.dumps(msg, allow_nan=False).encode() if typ == _JSON else bytes(store.serialize_cdr(msg, typ))
            w.add_message(channel_id=channels[topic], log_time=ns, publish_time=ns, data=data, sequence=seq)
        w.add_metadata(name="cogskills.run", data={k: json.dumps(v, allow_nan=False) for k, v in run_doc.items()})
        w.finish()  # type: ignore[no-untyped-call]


def _write_rosbag2(plan: _Plan, store: Any, path: Path) -> None:
    from rosbags.rosbag2 import StoragePlugin, Writer

    from .. import __version__

    String = store.types["std_msgs/msg/String"]
    with Writer(path, version=8, storage_plugin=StoragePlugin.SQLITE3) as w:
        w.set_custom_data(_BAG_MARK, f"cogskills {__version__}")
        conns = {}
        for topic, msgs in plan.topics.items():
            if msgs:
                typ = EXPORT_TOPICS[topic]
                conns[topic] = w.add_connection(topic, "std_msgs/msg/String" if typ == _JSON else typ, typestore=store)
        for ns, _, topic, msg in plan.ordered():
            typ = EXPORT_TOPICS[topic]
            if typ == _JSON:
                raw = store.serialize_cdr(String(data=json.dumps(msg, allow_nan=False)), "std_msgs/msg/String")
            else:
                raw = store.serialize_cdr(msg, typ)
            w.write(conns[topic], ns, raw)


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


def _place(out: Path, fmt: str, overwrite: bool, write: Callable[[Path], None]) -> None:
    """Write the export beside ``out`` and move it into place (see `cogskills._atomic`)."""
    from .._atomic import atomic_path, staged_dir

    def failed(exc: OSError) -> ValidationError:
        return ValidationError(
            f"OUT {out}: writing failed ({exc.strerror or exc}); choose a writable path with free space"
        )

    if fmt == "mcap":
        with atomic_path(
            out, overwrite=overwrite, is_ours=_is_our_mcap, flag="OUT", what="an MCAP file cogskills wrote"
        ) as part:
            try:
                write(part)
            except OSError as exc:
                raise failed(exc) from None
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
            except OSError as exc:
                raise failed(exc) from None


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
    format : {"mcap", "rosbag2"}
        The output format.
    joint_names : sequence of 4 str, optional
        Names of the four logged arm joints in ``sensor_msgs/JointState``;
        default the log's ``meta["joint_names"]`` when it has them, else
        ``joint_1`` ... ``joint_4``.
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
        For an unknown format, a file that is not a run log, bad joint
        names, or an ``out`` that exists or cannot be written.  Nothing is
        left at ``out`` on error.

    Notes
    -----
    The topics and what they carry:

    | topic | message type | from the log |
    | --- | --- | --- |
    | `/tf` | `tf2_msgs/msg/TFMessage` | `world` → `vehicle` and `world` → `end_effector` |
    | `/cogskills/vehicle/pose` | `geometry_msgs/msg/PoseStamped` | `vehicle_pose`, frame `world` |
    | `/cogskills/end_effector/pose` | `geometry_msgs/msg/PoseStamped` | `ee_pose`, frame `world` |
    | `/cogskills/target` | `geometry_msgs/msg/PointStamped` | `target`, frame `world` |
    | `/cogskills/wrench` | `geometry_msgs/msg/WrenchStamped` | `wrench`, frame `ft_sensor` (N, N m) |
    | `/cogskills/joint_states` | `sensor_msgs/msg/JointState` | `joints` (positions, rad) |
    | `/cogskills/distance` | `std_msgs/msg/Float64` | `distance` to the target, m |
    | `/cogskills/cmd/vehicle` | `geometry_msgs/msg/TwistStamped` | `cmd_vehicle`, frame `vehicle` |
    | `/cogskills/cmd/end_effector` | `geometry_msgs/msg/TwistStamped` | `cmd_ee`, frame `world` |
    | `/cogskills/cmd/gripper` | `std_msgs/msg/Bool` | `cmd_gripper` (closed) |
    | `/cogskills/context` | JSON | executed and filtered phase, phase posterior, valve-frame state |
    | `/cogskills/events` | JSON | every event: memory answers, phase changes, aborts... |
    | `/cogskills/run` | JSON | the run's meta and outcome, once |

    Poses are `(x, y, z, roll, pitch, yaw)` in the Z-Y-X convention (the
    rotation `Rz(yaw) Ry(pitch) Rx(roll)`), written as quaternions
    `(x, y, z, w)`.  The vehicle command `(surge, sway, heave, yaw rate)`
    is the twist's linear x, y, z and angular z; the end-effector command
    `(vx, vy, vz, roll rate)` its linear x, y, z and angular x.  A tick
    whose values for a topic are not all finite (a target not seen, a
    channel the run did not fill) publishes nothing on that topic.  Stamps
    are the robot's time, `round(t * 1e9)` ns, both in the headers and as
    the log (receive) time; events keep their own time, and the run message
    has the first stamp.

    In MCAP the ROS messages are CDR-encoded with their `ros2msg` schemas
    (the ROS 2 Jazzy definitions) and the JSON topics use the `json`
    encoding with a JSON Schema, which Foxglove's plot and raw-message
    panels read field by field; the meta and outcome are also the metadata
    record `cogskills.run`.  The rosbag2 bag is format version 8 with
    SQLite storage (as written by ROS 2 Iron and later); its JSON topics are
    `std_msgs/msg/String` holding the same JSON text, and its metadata's
    `custom_data` names the writer (`cogskills.writer`).  NaN becomes `null`
    in JSON.  Writing is atomic: the export is built beside `out` and
    moved into place only when complete (see the file-writing rule in
    the reliability page of the user guide).
    """
    fmt = str(format).strip().lower()
    if fmt not in EXPORT_FORMATS:
        raise ValidationError(f"format {format!r} is not known; choose one of {', '.join(EXPORT_FORMATS)}")
    from ..execution import RunLog

    if isinstance(log, RunLog):
        _check_log(log, "given")
        the_log = log
    elif isinstance(log, (str, os.PathLike)):
        the_log = read_run_log(log)
    else:
        raise ValidationError(f"log must be a RunLog or the path of a saved one, got {type(log).__name__}")
    width = the_log.arrays()["joints"].shape[1]
    names = joint_names if joint_names is not None else the_log.meta.get("joint_names")
    if names is None:
        names = [f"joint_{i + 1}" for i in range(width)]
    if isinstance(names, str) or not all(isinstance(s, str) and s.strip() for s in names):
        raise ValidationError(f"joint_names must be {width} non-empty strings, got {names!r}")
    names = [s.strip() for s in names]
    if len(names) != width or len(set(names)) != width:
        raise ValidationError(
            f"joint_names must be {width} distinct names (one per logged joint), got {len(names)}: {', '.join(names)}"
        )
    store = _typestore()
    plan = _plan(the_log, store, names)
    path = Path(out)
    if fmt == "mcap":
        doc = {"meta": the_log.meta, "outcome": the_log.outcome}
        _place(path, fmt, overwrite, lambda p: _write_mcap(plan, store, p, _clean(doc)))
    else:
        _place(path, fmt, overwrite, lambda p: _write_rosbag2(plan, store, p))
    counts = {t: len(m) for t, m in plan.topics.items() if m}
    stamps = [ns for msgs in plan.topics.values() for ns, _ in msgs]
    return RunExport(
        path=path,
        format=fmt,
        messages=counts,
        start_ns=min(stamps) if stamps else 0,
        end_ns=max(stamps) if stamps else 0,
    )
