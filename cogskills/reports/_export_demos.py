"""Demonstrations in the field's format: one MCAP file per demonstration, for Foxglove and ROS 2.

The demonstrations of a skill memory (as ``cogskills register`` stored them)
or of an NPZ file (:func:`cogskills.io.save_npz`'s layout) become one MCAP
file each, with standard ROS 2 messages (:data:`DEMO_TOPICS`): the state
stream as poses and joint states, all of it as numbers, the sensed
features, the phase labels and the task labels.  :func:`export_demos`
documents the topics and conventions.
"""

from __future__ import annotations

import os
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from ..validation import ValidationError
from ._export_messages import clean as _clean
from ._export_topics import JSON, RunExport
from ._export_topics import Counts as _Counts
from ._export_writers import check_out as _check_out
from ._export_writers import check_out_folder as _check_out_folder
from ._export_writers import staged_mcaps as _staged_mcaps
from ._export_writers import typestore as _typestore
from ._export_writers import write_mcap as _write_mcap
from ._export_writers import writing as _writing

if TYPE_CHECKING:
    from ..data import Demonstration

__all__ = ["DEMO_TOPICS", "export_demos"]

#: topic to message type of a demonstration's export (``"json"``: JSON text in a ``std_msgs/msg/String``)
DEMO_TOPICS: dict[str, str] = {
    "/cogskills/demo": JSON,
    "/cogskills/demo/vehicle/pose": "geometry_msgs/msg/PoseStamped",
    "/cogskills/demo/end_effector/pose": "geometry_msgs/msg/PoseStamped",
    "/cogskills/demo/joint_states": "sensor_msgs/msg/JointState",
    "/cogskills/demo/state": "std_msgs/msg/Float64MultiArray",
    "/cogskills/demo/features": "std_msgs/msg/Float64MultiArray",
    "/cogskills/demo/phase": "std_msgs/msg/String",
}
_ORDER = {t: i for i, t in enumerate(DEMO_TOPICS)}
#: the frame a task's recorded state is in, by action (the valve task's is the valve frame)
STATE_FRAMES: dict[str, str] = {"valve-turn": "valve"}
_POSE_PARTS = ("x", "y", "z", "roll", "pitch", "yaw")
_SQLITE_MAGIC = b"SQLite format 3\x00"


# ---------------------------------------------------------------- the sources
def _source_kind(source: str) -> str:
    """``"npz"`` or the memory URL of ``source``; refuses anything else."""
    if source.lower().endswith(".npz"):
        if not Path(source).is_file():
            raise ValidationError(f"--demos {source}: no such NPZ file; give a file written by cogskills.io.save_npz")
        return "npz"
    if "://" in source:
        return source
    p = Path(source)
    if p.is_file():
        with open(p, "rb") as fh:
            if fh.read(16) == _SQLITE_MAGIC:
                return f"sqlite:///{p.resolve()}"
    raise ValidationError(
        f"--demos {source}: not an NPZ file of demonstrations nor a skill memory; "
        f"give a .npz file, a SQLite memory file or a database URL (sqlite:///memory.db)"
    )


def _demos(source: str) -> tuple[list[str], Iterator[Demonstration], Any]:
    """The output names, the demonstrations of ``source`` (lazily, from a memory) and the memory to close."""
    kind = _source_kind(source)
    if kind == "npz":
        from ..io import load

        demos = load(source, format="npz")
        stem = Path(source).stem
        names = [stem] if len(demos) == 1 else [f"{stem}_{i}" for i in range(len(demos))]
        return names, iter(demos), None
    from ..memory import SkillMemory

    mem = SkillMemory(kind, create=False, readonly=True)
    ids = [s.id for s in mem.list_demonstrations()]
    if not ids:
        mem.close()
        raise ValidationError(
            f"--demos {source}: the memory holds no demonstration; store some with `cogskills register`"
        )

    def each() -> Iterator[Demonstration]:
        for sid in ids:  # one at a time: memory holds one demonstration's arrays
            yield from mem.iter_demonstrations(ids=[sid])

    return [f"demo_{sid}" for sid in ids], each(), mem


#: the output names, the demonstrations and the memory to close of a ``--demos`` source (the LeRobot export's too)
demos_of = _demos


# ---------------------------------------------------------------- the messages
class _Demo:
    """The messages of one demonstration (see :func:`export_demos`)."""

    def __init__(self, demo: Demonstration, store: Any) -> None:
        self.T = store.types
        self.d = demo
        self.ns = np.round((demo.t - demo.t[0]) * 1e9).astype(np.int64)
        self.names = list(demo.dof_names)
        self.frame = str(demo.meta.get("frame") or STATE_FRAMES.get(demo.action, "world"))
        col = {n: i for i, n in enumerate(self.names)}
        self.poses = {}
        for prefix, topic in (("vehicle", "/cogskills/demo/vehicle/pose"), ("ee", "/cogskills/demo/end_effector/pose")):
            idx = [col.get(f"{prefix}_{p}") for p in _POSE_PARTS]
            if all(i is not None for i in idx[:3]):
                self.poses[topic] = idx
        in_pose = {i for idx in self.poses.values() for i in idx if i is not None}
        self.joints = [i for i, a in enumerate(demo.angular) if a and i not in in_pose]
        feats = sorted(demo.features.items())
        self.features = np.hstack([np.asarray(v, float).reshape(len(demo.t), -1) for _, v in feats]) if feats else None
        self.feature_label = ",".join(
            f"{k}[{j}]" for k, v in feats for j in range(np.asarray(v).reshape(len(demo.t), -1).shape[1])
        )

    def header(self, i: int, frame: str) -> Any:
        sec, nsec = divmod(int(self.ns[i]), 1_000_000_000)
        return self.T["std_msgs/msg/Header"](
            stamp=self.T["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec), frame_id=frame
        )

    def numbers(self, values: NDArray[np.float64], label: str) -> Any:
        T = self.T
        return T["std_msgs/msg/Float64MultiArray"](
            layout=T["std_msgs/msg/MultiArrayLayout"](
                dim=[T["std_msgs/msg/MultiArrayDimension"](label=label, size=len(values), stride=len(values))],
                data_offset=0,
            ),
            data=np.asarray(values, dtype=np.float64),
        )

    def pose(self, i: int, idx: Sequence[int | None]) -> Any:
        from scipy.spatial.transform import Rotation

        T, x = self.T, self.d.x[i]
        v = [0.0 if j is None else float(x[j]) for j in idx]
        q = Rotation.from_euler("xyz", v[3:]).as_quat()
        return T["geometry_msgs/msg/PoseStamped"](
            header=self.header(i, self.frame),
            pose=T["geometry_msgs/msg/Pose"](
                position=T["geometry_msgs/msg/Point"](x=v[0], y=v[1], z=v[2]),
                orientation=T["geometry_msgs/msg/Quaternion"](x=q[0], y=q[1], z=q[2], w=q[3]),
            ),
        )

    def labels(self) -> dict[str, Any]:
        d = self.d
        return {
            "action": d.action,
            "object": d.object,
            "grasp": d.grasp,
            "regime": None if d.regime is None else d.regime,
            "dof_names": self.names,
            "angular": [bool(a) for a in d.angular],
            "frame": self.frame,
            "n_samples": int(d.n_samples),
            "source": d.source,
            "content_hash": d.content_hash(),
            "meta": dict(d.meta),
        }

    def messages(self) -> Iterator[tuple[int, str, Any]]:
        """Every message ``(stamp_ns, topic, payload)`` by stamp, then topic."""
        T, d = self.T, self.d
        yield int(self.ns[0]), "/cogskills/demo", _clean(self.labels())
        empty = np.zeros(0)
        label = ",".join(self.names)
        for i in range(d.n_samples):
            ns = int(self.ns[i])
            for topic, idx in self.poses.items():
                yield ns, topic, self.pose(i, idx)
            if self.joints:
                yield (
                    ns,
                    "/cogskills/demo/joint_states",
                    T["sensor_msgs/msg/JointState"](
                        header=self.header(i, ""),
                        name=[self.names[j] for j in self.joints],
                        position=d.x[i, self.joints].astype(np.float64),
                        velocity=empty,
                        effort=empty,
                    ),
                )
            yield ns, "/cogskills/demo/state", self.numbers(d.x[i], label)
            if self.features is not None and np.all(np.isfinite(self.features[i])):
                yield ns, "/cogskills/demo/features", self.numbers(self.features[i], self.feature_label)
            if d.phase is not None:
                yield ns, "/cogskills/demo/phase", T["std_msgs/msg/String"](data=str(d.phase[i]))


# long only by its docstring: the table of topics and the conventions
def export_demos(
    source: str | os.PathLike[str], out: str | os.PathLike[str], *, overwrite: bool = False
) -> list[RunExport]:
    """Write every demonstration of a skill memory or an NPZ file as one MCAP file, all or nothing.

    Parameters
    ----------
    source : str or path-like
        A skill memory (a database URL such as ``sqlite:///memory.db``, or
        the path of a SQLite memory file), opened read-only; or an ``.npz``
        file of demonstrations (:func:`cogskills.io.save_npz`'s layout,
        carrying its labels).
    out : str or path-like
        The folder to write into, created when missing: ``OUT/demo_ID.mcap``
        per stored demonstration (its memory id), ``OUT/STEM.mcap`` for an
        NPZ file.
    overwrite : bool
        Replace existing files of those names that cogskills wrote; other
        files in ``out`` are kept.

    Returns
    -------
    list of RunExport
        One per demonstration, in the memory's id order.

    Raises
    ------
    ValidationError
        Naming ``--demos`` or ``OUT`` and the fix: a source that is neither,
        a memory without demonstrations, a file whose demonstrations do not
        load, or a destination that may not be written.  Every destination
        is checked before the first file is written, and the files are built
        in a private folder beside ``out`` and moved in together, so nothing
        is left on error.
    OSError
        When writing fails part way (a full disk); nothing is left.

    Notes
    -----
    The topics:

    | topic | message type | from the demonstration |
    | --- | --- | --- |
    | `/cogskills/demo` | JSON | its labels (action, object, grasp, regime), DoF names, frame, source, content hash, meta; once |
    | `/cogskills/demo/vehicle/pose` | `geometry_msgs/msg/PoseStamped` | `vehicle_x`, `vehicle_y`, `vehicle_z` (and `vehicle_roll`, `vehicle_pitch`, `vehicle_yaw` when held) |
    | `/cogskills/demo/end_effector/pose` | `geometry_msgs/msg/PoseStamped` | `ee_x`, `ee_y`, `ee_z` (and `ee_roll`, `ee_pitch`, `ee_yaw` when held) |
    | `/cogskills/demo/joint_states` | `sensor_msgs/msg/JointState` | the angular DoFs that are not pose angles (the pick's arm joints), by their DoF names |
    | `/cogskills/demo/state` | `std_msgs/msg/Float64MultiArray` | the whole state row; its `layout.dim[0].label` names the DoFs in order |
    | `/cogskills/demo/features` | `std_msgs/msg/Float64MultiArray` | the sensed features side by side, by name (`laser[0]`, ...), where all are finite |
    | `/cogskills/demo/phase` | `std_msgs/msg/String` | the phase label of each sample |

    A topic whose DoFs the demonstration does not hold is left out.  The
    poses are in the frame of the task's recorded state: the demonstration's
    ``meta["frame"]`` when it names one, else the valve frame (`valve`) for
    ``valve-turn`` (Carrera et al.: the state is recorded in the valve's
    frame) and `world` otherwise; angles a pose's DoFs do not hold are 0,
    and the rotation is `Rz(yaw) Ry(pitch) Rx(roll)`.  Stamps are the time
    from the demonstration's first sample, `round((t - t[0]) * 1e9)` ns.
    Each file has the `ros2` profile, CDR messages with their `ros2msg`
    schemas, and the labels also as its metadata record `cogskills.demo`.
    """
    dest = _check_out_folder(out, "demonstrations export")
    names, demos, mem = _demos(os.fspath(source))
    try:
        return _write_all(names, demos, dest, out, overwrite)
    finally:
        if mem is not None:
            mem.close()


def _write_all(
    names: list[str], demos: Iterator[Demonstration], dest: Path, out: Any, overwrite: bool
) -> list[RunExport]:
    """Write ``demos`` as ``dest/NAME.mcap``, every destination checked first, moved in together."""
    targets = [dest / f"{n}.mcap" for n in names]
    for target in targets:  # before any work
        _check_out(target, "mcap", overwrite)
    store = _typestore()
    done: list[RunExport] = []
    with _staged_mcaps(dest, overwrite) as work:
        for demo, target in zip(demos, targets):
            counts = _Counts()
            one = _Demo(demo, store)
            with _writing(out, target.name):
                _write_mcap(
                    one.messages(),
                    store,
                    work / target.name,
                    _clean({"labels": one.labels()}),
                    counts,
                    topics=DEMO_TOPICS,
                    record="cogskills.demo",
                )
            done.append(counts.result(target, "mcap", _ORDER))
    return done
