"""What an export holds: its formats, its topics and their message types, what was written.

Shared by the message plan (:mod:`._export_messages`), the writers
(:mod:`._export_writers`) and :func:`~cogskills.reports.export_run`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

__all__ = ["EXPORT_FORMATS", "EXPORT_TOPICS", "JSON", "ORDER", "STRING", "Counts", "RunExport"]

#: the formats :func:`export_run` writes
EXPORT_FORMATS = ("mcap", "rosbag2")

JSON = "json"
STRING = "std_msgs/msg/String"

#: topic to message type (``"json"``: JSON text in a ``std_msgs/msg/String``)
EXPORT_TOPICS: dict[str, str] = {
    "/robot_description": "std_msgs/msg/String",
    "/tf_static": "tf2_msgs/msg/TFMessage",
    "/tf": "tf2_msgs/msg/TFMessage",
    "/cogskills/scene": "visualization_msgs/msg/MarkerArray",
    "/cogskills/vehicle/pose": "geometry_msgs/msg/PoseStamped",
    "/cogskills/end_effector/pose": "geometry_msgs/msg/PoseStamped",
    "/cogskills/target": "geometry_msgs/msg/PointStamped",
    "/cogskills/wrench": "geometry_msgs/msg/WrenchStamped",
    "/cogskills/joint_states": "sensor_msgs/msg/JointState",
    "/cogskills/distance": "std_msgs/msg/Float64",
    "/cogskills/laser": "sensor_msgs/msg/LaserScan",
    "/cogskills/detections": "visualization_msgs/msg/MarkerArray",
    "/cogskills/target/estimate": "visualization_msgs/msg/MarkerArray",
    "/cogskills/cmd/vehicle": "geometry_msgs/msg/TwistStamped",
    "/cogskills/cmd/end_effector": "geometry_msgs/msg/TwistStamped",
    "/cogskills/cmd/gripper": "std_msgs/msg/Bool",
    "/cogskills/phase": "std_msgs/msg/String",
    "/cogskills/phase_filtered": "std_msgs/msg/String",
    "/cogskills/phase_posterior": "std_msgs/msg/Float64MultiArray",
    "/cogskills/current": "std_msgs/msg/Float64MultiArray",
    "/cogskills/context": JSON,
    "/cogskills/events": JSON,
    "/cogskills/run": JSON,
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


ORDER = {t: i for i, t in enumerate(EXPORT_TOPICS)}


@dataclass
class Counts:
    """Messages written per topic and the first and last stamp, kept while the messages stream."""

    messages: dict[str, int] = field(default_factory=dict)
    start_ns: int | None = None
    end_ns: int | None = None

    def result(self, path: Path, fmt: str, order: Mapping[str, int] = ORDER) -> RunExport:
        """What was written at ``path``, the topics in ``order`` (default that of :data:`EXPORT_TOPICS`)."""
        return RunExport(
            path=path,
            format=fmt,
            messages=dict(sorted(self.messages.items(), key=lambda kv: order[kv[0]])),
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
