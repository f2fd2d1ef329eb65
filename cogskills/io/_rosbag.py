"""ROS 2 and ROS 1 bags through :mod:`rosbags` (no ROS install needed).

Supported topics: ``sensor_msgs/msg/JointState`` (one DoF per joint name,
the ``position`` field) and ``geometry_msgs/msg/PoseStamped`` (DoFs ``x, y,
z`` in m and ``roll, pitch, yaw`` in rad, from the quaternion, angular).
Times are the header stamps (the bag's receive time when a stamp is zero),
relative to the first sample; they must be strictly increasing on every
topic (a bag whose stamps repeat or go back is refused, not re-sorted).  With several topics, the DoFs of the later
topics (names prefixed ``<topic>/``) are linearly interpolated onto the
time stamps of the first topic, within the time span all topics cover.
"""

from __future__ import annotations

import sqlite3
import struct
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from ..data import Demonstration
from ..validation import ValidationError, format_number
from ._common import MAX_COLUMNS, Budget, Labels, build, file_errors, resolve_max_bytes

__all__ = ["load_rosbag", "JOINT_STATE", "POSE_STAMPED"]

JOINT_STATE = "sensor_msgs/msg/JointState"
POSE_STAMPED = "geometry_msgs/msg/PoseStamped"
_SUPPORTED = (JOINT_STATE, POSE_STAMPED)
_BLOCK_ROWS = 4096


def _stamp_ns(msg: Any, bag_ns: int) -> int:
    st = msg.header.stamp
    ns = int(st.sec) * 1_000_000_000 + int(st.nanosec)
    return ns if ns else int(bag_ns)


class _Topic(NamedTuple):
    """One topic's samples: stamps (ns, int64), values, DoF names, angular flags."""

    topic: str
    ns: NDArray[np.int64]
    x: NDArray[np.float64]
    names: list[str]
    angular: list[bool]


def _check_order(topic: str, ns: NDArray[np.int64]) -> None:
    """Refuse stamps that repeat or go back (as a CSV with such times is refused)."""
    bad = np.diff(ns) <= 0
    if bad.any():
        i = int(np.argmax(bad))
        rel = [format_number((int(ns[j]) - int(ns[0])) / 1e9) for j in (i, i + 1)]
        raise ValidationError(
            f"header stamps on {topic} must be strictly increasing; message {i + 1} is stamped "
            f"{rel[1]} s after the first, following message {i} at {rel[0]} s (re-record the bag "
            f"with ordered stamps, or reorder and deduplicate its messages)"
        )


def _read_topic(reader: Any, conns: list[Any], msgtype: str, budget: Budget) -> _Topic:
    stamps: list[int] = []
    rows: list[list[float]] = []
    blocks: list[NDArray[np.float64]] = []
    names: list[str] | None = None
    topic = conns[0].topic

    def flush() -> None:
        block = np.asarray(rows, float)
        budget.take(block.nbytes + 8 * len(rows), f"{len(stamps)} messages on {topic}")
        blocks.append(block)
        rows.clear()

    for conn, bag_ns, raw in reader.messages(connections=conns):
        msg = reader.deserialize(raw, conn.msgtype)
        stamps.append(_stamp_ns(msg, bag_ns))
        if msgtype == JOINT_STATE:
            width = len(msg.name) or len(msg.position)
            if width > MAX_COLUMNS:
                raise ValidationError(
                    f"JointState on {conn.topic} has {width} joints; at most {MAX_COLUMNS} are supported"
                )
            these = [str(n) for n in msg.name] or [f"q{i}" for i in range(width)]
            if names is None:
                names = these
            elif these != names:
                raise ValidationError(
                    f"JointState on {conn.topic} changes its joint names ({names} then {these}); "
                    f"record a fixed joint list"
                )
            pos = np.asarray(msg.position)
            if pos.dtype.kind not in "iuf":
                raise ValidationError(f"JointState.position on {conn.topic} must hold numbers, got {pos.dtype}")
            if pos.shape != (len(names),):
                raise ValidationError(
                    f"Expected JointState.position with {len(names)} elements on {conn.topic}, got {pos.size}"
                )
            rows.append(pos.astype(float).tolist())
        else:
            p, q = msg.pose.position, msg.pose.orientation
            quat = np.array([q.x, q.y, q.z, q.w], float)
            if not np.all(np.isfinite(quat)) or np.linalg.norm(quat) == 0:
                raise ValidationError(
                    f"PoseStamped on {conn.topic} has an invalid quaternion "
                    f"({', '.join(format_number(v) for v in quat)}); record unit quaternions"
                )
            rpy = Rotation.from_quat(quat).as_euler("xyz")
            rows.append([float(p.x), float(p.y), float(p.z), *(float(v) for v in rpy)])
            names = ["x", "y", "z", "roll", "pitch", "yaw"]
        if len(rows) == _BLOCK_ROWS:
            flush()
    if rows:
        flush()
    if not blocks:
        raise ValidationError(f"topic {topic} holds no messages")
    ns = np.asarray(stamps, np.int64)
    _check_order(topic, ns)
    ang = [False] * len(names or []) if msgtype == JOINT_STATE else [False] * 3 + [True] * 3
    return _Topic(topic, ns, np.concatenate(blocks), list(names or []), ang)


# long by its docstring; the code reads one bag's topics in one pass
def load_rosbag(
    path: str | Path, labels: Labels, topics: Sequence[str] | None = None, *, max_bytes: int | None = None
) -> list[Demonstration]:
    """One demonstration from a ROS 2 bag directory or a ROS 1 ``.bag`` file.

    Parameters
    ----------
    path : path
        The bag.
    labels : Labels
        Task labels (bags carry none).
    topics : sequence of str, optional
        Topics to read; by default every JointState and PoseStamped topic.
    max_bytes : int, optional
        Limit on the decoded samples; see :func:`~cogskills.io.load`.

    Returns
    -------
    list of Demonstration
        One demonstration; its times are the first topic's stamps, from 0.
    """
    from rosbags.highlevel import AnyReader, AnyReaderError
    from rosbags.typesys import Stores, get_typestore

    path = Path(path)
    budget = Budget(resolve_max_bytes(max_bytes))
    extra: tuple[type[BaseException], ...] = (
        AnyReaderError,
        sqlite3.DatabaseError,
        struct.error,
        EOFError,
        ValueError,
        KeyError,
        IndexError,
        AssertionError,
    )
    try:
        from rosbags.rosbag1 import ReaderError as R1Error
        from rosbags.rosbag2 import ReaderError as R2Error

        extra += (R1Error, R2Error)
    except ImportError:  # pragma: no cover
        pass
    with file_errors(path, *extra):
        if not path.exists():
            raise ValidationError("no such bag file or directory")
        if path.is_file() and path.stat().st_size == 0:
            raise ValidationError("the bag file is empty")
        with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as reader:
            by_topic: dict[str, list[Any]] = {}
            for c in reader.connections:
                if c.msgtype in _SUPPORTED and (topics is None or c.topic in topics):
                    by_topic.setdefault(c.topic, []).append(c)
            if topics is not None:
                missing = [tp for tp in topics if tp not in by_topic]
                if missing:
                    have = sorted({c.topic for c in reader.connections})
                    raise ValidationError(f"topics {missing} not in the bag (or unsupported); it has {have}")
            if not by_topic:
                have = sorted(f"{c.topic} ({c.msgtype})" for c in reader.connections)
                raise ValidationError(f"no JointState or PoseStamped topic in the bag; it has {have or 'no topics'}")
            parts = [_read_topic(reader, conns, conns[0].msgtype, budget) for _, conns in sorted(by_topic.items())]
        # seconds from the earliest stamp, subtracted in integer ns: no rounding of epoch times
        ns0 = min(int(p.ns[0]) for p in parts)
        if len(parts) == 1:
            t = (parts[0].ns - ns0) / 1e9
            x, names, ang = parts[0].x, parts[0].names, parts[0].angular
        else:
            t0 = max(int(p.ns[0]) for p in parts)
            t1 = min(int(p.ns[-1]) for p in parts)
            base = parts[0].ns
            keep = (base >= t0) & (base <= t1)
            if keep.sum() < 2:
                raise ValidationError(
                    f"topics {[p.topic for p in parts]} overlap in fewer than 2 samples; "
                    f"choose one with topics=[...] (--topic)"
                )
            t = (base[keep] - ns0) / 1e9
            cols, names, ang = [], [], []
            for p in parts:
                tt = (p.ns - ns0) / 1e9
                for j in range(p.x.shape[1]):
                    col = np.unwrap(p.x[:, j]) if p.angular[j] else p.x[:, j]
                    cols.append(np.interp(t, tt, col))
                names += [f"{p.topic}/{n}" for n in p.names]
                ang += p.angular
            x = np.column_stack(cols)
        return [build(t - t[0], x, source=str(path), labels=labels, dof_names=names, angular=ang)]
