"""Run logs exported as MCAP and rosbag2, read back with the same libraries.

The oracle is the log itself: every exported message is decoded with an
independent reader (mcap's reader with the mcap-ros2 decoder; rosbags'
reader with its typestore), and its stamp and values are compared with the
log's arrays, the rotations through an explicit ``Rz Ry Rx`` product.
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory as Ros2DecoderFactory

from cogskills import ValidationError
from cogskills.cli._export import add_commands
from cogskills.execution import RunLog
from cogskills.memory import SkillMemory
from cogskills.reports._export import EXPORT_TOPICS, export_run, read_run_log
from tests.memory._cli import cli, succeeded

PHASES = ("approach", "reach", "manipulation")
VALVE = ("vehicle_x", "vehicle_y", "vehicle_z", "vehicle_yaw", "ee_x", "ee_y", "ee_z", "ee_roll")


def _log(n: int = 60, seed: int = 3) -> RunLog:
    """A run with every channel filled, holes where a real run has them, and varied events."""
    rng = np.random.default_rng(seed)
    log = RunLog(
        {"action": "valve-turn", "grasp": "front", "object": None, "regime": [0.0, 8.5, 0.0], "kind_valve": "pdmp"}
    )
    for k in range(n):
        phase = 0 if k < n // 3 else (1 if k < 2 * n // 3 else 2)
        log.tick(
            t=0.05 * k + (0.0123 if k else 0.0),
            phase=phase,
            phase_filtered=math.nan if k % 7 == 0 else (phase + (k % 11 == 0)) % 3,
            phase_posterior=None if k % 7 == 0 else rng.dirichlet(np.ones(3)),
            vehicle_pose=[*rng.normal(0, 2, 3), *rng.uniform(-3, 3, 3) * [0.3, 0.3, 1]],
            ee_pose=[*rng.normal(0, 2, 3), *rng.uniform(-3, 3, 3) * [1, 0.4, 1]],
            joints=rng.uniform(-1, 1, 4),
            wrench=None if k % 13 == 5 else rng.normal(0, 4, 6),
            distance=math.nan if k % 9 == 4 else rng.uniform(0, 3),
            target=None if k % 4 == 1 else rng.normal(0, 1, 3),
            x=rng.normal(0, 1, 8) if phase > 0 else None,
            cmd_vehicle=rng.normal(0, 0.2, 4),
            cmd_ee=rng.normal(0, 0.1, 4),
            cmd_gripper=None if k < 5 else float(k % 2),
            current=None if k < 3 else rng.normal(0, 5, 3),
        )
    log.event(0.0, "phase", phase="approach")
    log.event(
        0.0,
        "memory",
        requested=["valve-turn", "valve", "front", "approach"],
        key=["valve-turn", "valve", "front", "approach"],
        kind="pdmp",
        fallback=False,
    )
    log.event(1.0123, "phase", phase="reach", filtered="approach")
    log.event(1.5, "influences", phase="reach", m=[0.25, math.nan, 0.75])
    log.event(2.2, "abort", reason="time limit", phase="manipulation")
    log.outcome = {
        "completed": False,
        "reason": "time limit",
        "phase_times": {"approach": 1.0},
        "interpreted": {"object": "valve"},
    }
    return log


def _rot(rpy: np.ndarray) -> np.ndarray:
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    return rz @ ry @ rx


def _quat_rot(q: Any) -> np.ndarray:
    x, y, z, w = q.x, q.y, q.z, q.w
    assert math.isclose(x * x + y * y + z * z + w * w, 1.0, rel_tol=1e-12)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def _ns(t: float) -> int:
    return int(round(t * 1e9))


def _stamp(h: Any) -> int:
    return int(h.stamp.sec) * 1_000_000_000 + int(h.stamp.nanosec)


def _nan_to_none(o: Any) -> Any:
    if isinstance(o, dict):
        return {k: _nan_to_none(v) for k, v in o.items()}
    if isinstance(o, list):
        return [_nan_to_none(v) for v in o]
    return None if isinstance(o, float) and math.isnan(o) else o


def check_against_log(log: RunLog, got: dict[str, list[tuple[int, Any]]], joint_names: list[str]) -> None:
    """``got``: topic to ``[(log_time_ns, decoded message or JSON dict)]`` in file order."""
    a = log.arrays()
    t = a["t"][:, 0]
    described = bool(log.meta.get("robot_description"))
    base, ft = ("vehicle", "tool") if described else ("vehicle", "ft_sensor")

    def rows(name: str) -> np.ndarray:
        return np.flatnonzero(np.all(np.isfinite(a[name]), axis=1))

    expected_counts = {
        "/robot_description": 1 if described else 0,
        "/tf_static": 1 if described else 0,
        "/tf": len(np.union1d(rows("vehicle_pose"), rows("joints" if described else "ee_pose"))),
        "/cogskills/vehicle/pose": len(rows("vehicle_pose")),
        "/cogskills/end_effector/pose": len(rows("ee_pose")),
        "/cogskills/target": len(rows("target")),
        "/cogskills/wrench": len(rows("wrench")),
        "/cogskills/joint_states": len(rows("joints")),
        "/cogskills/distance": len(rows("distance")),
        "/cogskills/cmd/vehicle": len(rows("cmd_vehicle")),
        "/cogskills/cmd/end_effector": len(np.intersect1d(rows("cmd_ee"), rows("ee_pose"))),
        "/cogskills/cmd/gripper": len(rows("cmd_gripper")),
        "/cogskills/phase": len(log),
        "/cogskills/phase_filtered": len(rows("phase_filtered")),
        "/cogskills/phase_posterior": len(rows("phase_posterior")),
        "/cogskills/current": len(rows("current")),
        "/cogskills/context": len(log),
        "/cogskills/events": len(log.events),
        "/cogskills/run": 1,
    }
    assert {k: len(v) for k, v in got.items() if v} == {k: v for k, v in expected_counts.items() if v}

    for topic, name in (("/cogskills/vehicle/pose", "vehicle_pose"), ("/cogskills/end_effector/pose", "ee_pose")):
        for k, (ns, m) in zip(rows(name), got[topic], strict=True):
            assert ns == _stamp(m.header) == _ns(t[k])
            assert m.header.frame_id == "world"
            p = a[name][k]
            assert [m.pose.position.x, m.pose.position.y, m.pose.position.z] == p[:3].tolist()
            np.testing.assert_allclose(_quat_rot(m.pose.orientation), _rot(p[3:6]), atol=1e-12)
    tf_rows = np.union1d(rows("vehicle_pose"), rows("ee_pose")) if not described else []
    for k, (ns, m) in zip(tf_rows, got["/tf"] if not described else [], strict=True):
        assert ns == _ns(t[k])
        by_child = {tr.child_frame_id: tr for tr in m.transforms}
        for child, name in (("vehicle", "vehicle_pose"), ("end_effector", "ee_pose")):
            if not np.all(np.isfinite(a[name][k])):
                assert child not in by_child
                continue
            tr = by_child[child]
            assert tr.header.frame_id == "world" and _stamp(tr.header) == ns
            tv = tr.transform.translation
            assert [tv.x, tv.y, tv.z] == a[name][k, :3].tolist()
            np.testing.assert_allclose(_quat_rot(tr.transform.rotation), _rot(a[name][k, 3:6]), atol=1e-12)
    for k, (ns, m) in zip(rows("target"), got["/cogskills/target"], strict=True):
        assert ns == _stamp(m.header) == _ns(t[k])
        assert [m.point.x, m.point.y, m.point.z] == a["target"][k].tolist()
    for k, (ns, m) in zip(rows("wrench"), got["/cogskills/wrench"], strict=True):
        assert ns == _stamp(m.header) == _ns(t[k]) and m.header.frame_id == ft
        f, tq = m.wrench.force, m.wrench.torque
        assert [f.x, f.y, f.z, tq.x, tq.y, tq.z] == a["wrench"][k].tolist()
    for k, (ns, m) in zip(rows("joints"), got["/cogskills/joint_states"], strict=True):
        assert ns == _stamp(m.header) == _ns(t[k])
        assert list(m.name) == joint_names
        assert list(m.position) == a["joints"][k].tolist()
    for k, (ns, m) in zip(rows("distance"), got["/cogskills/distance"], strict=True):
        assert ns == _ns(t[k]) and m.data == a["distance"][k, 0]
    for k, (ns, m) in zip(rows("cmd_vehicle"), got["/cogskills/cmd/vehicle"], strict=True):
        v, tw = a["cmd_vehicle"][k], m.twist
        assert ns == _stamp(m.header) == _ns(t[k]) and m.header.frame_id == base
        assert [tw.linear.x, tw.linear.y, tw.linear.z, tw.angular.z] == v.tolist()
        assert tw.angular.x == tw.angular.y == 0.0
    for k, (ns, m) in zip(
        np.intersect1d(rows("cmd_ee"), rows("ee_pose")), got["/cogskills/cmd/end_effector"], strict=True
    ):
        v, tw = a["cmd_ee"][k], m.twist
        assert ns == _stamp(m.header) == _ns(t[k]) and m.header.frame_id == "world"
        assert [tw.linear.x, tw.linear.y, tw.linear.z] == v[:3].tolist()
        # the roll rate is about the tool's own x axis, which is the first column of its rotation
        tool_x = _rot(a["ee_pose"][k, 3:6])[:, 0]
        np.testing.assert_allclose([tw.angular.x, tw.angular.y, tw.angular.z], v[3] * tool_x, atol=1e-12)
    for k, (ns, m) in zip(rows("cmd_gripper"), got["/cogskills/cmd/gripper"], strict=True):
        assert ns == _ns(t[k]) and m.data is bool(a["cmd_gripper"][k, 0] == 1.0)
    for k, (ns, m) in enumerate(got["/cogskills/phase"]):
        assert ns == _ns(t[k]) and m.data == PHASES[int(a["phase"][k, 0])]
    for k, (ns, m) in zip(rows("phase_filtered"), got["/cogskills/phase_filtered"], strict=True):
        assert ns == _ns(t[k]) and m.data == PHASES[int(a["phase_filtered"][k, 0])]
    for name, label in (("phase_posterior", "approach,reach,manipulation"), ("current", "force_x,force_y,force_z")):
        for k, (ns, m) in zip(rows(name), got[f"/cogskills/{name}"], strict=True):
            assert ns == _ns(t[k]) and list(m.data) == a[name][k].tolist()
            ((dim,),) = [m.layout.dim]
            assert (dim.label, dim.size, dim.stride, m.layout.data_offset) == (label, 3, 3, 0)
    for k, (ns, ctx) in enumerate(got["/cogskills/context"]):
        assert ns == _ns(t[k])
        assert ctx["phase"] == PHASES[int(a["phase"][k, 0])]
        f = a["phase_filtered"][k, 0]
        assert ctx["phase_filtered"] == (None if math.isnan(f) else PHASES[int(f)])
        post = a["phase_posterior"][k]
        assert ctx["phase_posterior"] == (None if np.isnan(post).any() else dict(zip(PHASES, post.tolist())))
        x = a["x"][k]
        assert ctx["valve_frame"] == (None if np.isnan(x).any() else dict(zip(VALVE, x.tolist())))
    assert [ns for ns, _ in got["/cogskills/events"]] == [_ns(e["t"]) for e in log.events]
    assert [e for _, e in got["/cogskills/events"]] == [_nan_to_none(e) for e in log.events]
    ((ns, run),) = got["/cogskills/run"]
    assert ns == min([_ns(v) for v in t[:1]] + [_ns(e["t"]) for e in log.events], default=0)
    assert run["meta"] == _nan_to_none(log.meta) and run["outcome"] == _nan_to_none(log.outcome)
    for msgs in got.values():  # every topic in time order
        assert [ns for ns, _ in msgs] == sorted(ns for ns, _ in msgs)


def read_mcap(path: Path) -> tuple[dict[str, list[tuple[int, Any]]], Any]:
    got: dict[str, list[tuple[int, Any]]] = {k: [] for k in EXPORT_TOPICS}
    with open(path, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[Ros2DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        for schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=False):
            assert message.publish_time == message.log_time
            assert (channel.message_encoding, schema.encoding) == ("cdr", "ros2msg")
            if EXPORT_TOPICS[channel.topic] == "json":
                assert schema.name == "std_msgs/msg/String"
                decoded = json.loads(decoded.data)
            else:
                assert schema.name == EXPORT_TOPICS[channel.topic]
            got[channel.topic].append((message.log_time, decoded))
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
    counts = {summary.channels[c].topic: n for c, n in summary.statistics.channel_message_counts.items()}
    assert counts == {k: len(v) for k, v in got.items() if v}
    return got, meta


def read_any(path: Path) -> dict[str, list[tuple[int, Any]]]:
    """The export read with rosbags' AnyReader (MCAP file or rosbag2 bag), decoded from the file's own schemas."""
    from rosbags.highlevel import AnyReader

    got: dict[str, list[tuple[int, Any]]] = {k: [] for k in EXPORT_TOPICS}
    with AnyReader([path]) as reader:
        for conn in reader.connections:
            typ = EXPORT_TOPICS[conn.topic]
            assert conn.msgtype == ("std_msgs/msg/String" if typ == "json" else typ)
        for conn, ns, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            got[conn.topic].append((ns, json.loads(msg.data) if EXPORT_TOPICS[conn.topic] == "json" else msg))
    return got


def read_rosbag2(path: Path) -> dict[str, list[tuple[int, Any]]]:
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    got: dict[str, list[tuple[int, Any]]] = {k: [] for k in EXPORT_TOPICS}
    with Reader(path) as reader:
        for conn in reader.connections:
            typ = EXPORT_TOPICS[conn.topic]
            assert conn.msgtype == ("std_msgs/msg/String" if typ == "json" else typ)
        for conn, ns, raw in reader.messages():
            msg = store.deserialize_cdr(raw, conn.msgtype)
            if EXPORT_TOPICS[conn.topic] == "json":
                msg = json.loads(msg.data)
            got[conn.topic].append((ns, msg))
        assert reader.message_count == sum(len(v) for v in got.values())
    return got


@pytest.fixture
def saved_log(tmp_path: Path) -> tuple[RunLog, Path]:
    log = _log()
    log.save(tmp_path / "logs" / "run_a")
    return log, tmp_path / "logs" / "run_a"


def test_mcap_round_trip(saved_log, tmp_path):
    log, stem = saved_log
    res = export_run(stem.with_suffix(".json"), tmp_path / "out" / "run_a.mcap", "mcap")
    assert res.path == tmp_path / "out" / "run_a.mcap" and res.format == "mcap"
    got, meta = read_mcap(res.path)
    check_against_log(log, got, ["joint_1", "joint_2", "joint_3", "joint_4"])
    assert res.messages == {k: len(v) for k, v in got.items() if v}
    assert res.start_ns == 0 and res.end_ns == _ns(float(log.arrays()["t"][-1, 0]))
    assert json.loads(meta["cogskills.run"]["outcome"]) == log.outcome
    assert json.loads(meta["cogskills.run"]["meta"])["regime"] == [0.0, 8.5, 0.0]
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["run_a.mcap"]  # no partial left


def test_rosbag2_round_trip(saved_log, tmp_path):
    log, stem = saved_log
    names = ["slew", "elevation", "elbow", "roll"]
    res = export_run(stem, tmp_path / "bag", "rosbag2", joint_names=names)
    assert (res.path / "metadata.yaml").is_file()
    got = read_rosbag2(res.path)
    check_against_log(log, got, names)
    assert res.total == sum(len(v) for v in got.values())


def test_joint_names_come_from_the_log_meta(tmp_path):
    log = _log(n=8)
    log.meta["joint_names"] = ["a", "b", "c", "d"]
    got, _ = read_mcap(export_run(log, tmp_path / "x.mcap", "mcap").path)
    assert all(list(m.name) == ["a", "b", "c", "d"] for _, m in got["/cogskills/joint_states"])


def test_a_log_without_ticks_exports_its_events(tmp_path):
    """A run aborted before its first tick (target never seen) still carries its events and outcome."""
    log = RunLog({"action": "pick-up"})
    log.event(0.4, "abort", reason="target not seen at the start", phase="approach")
    log.outcome = {"completed": False, "reason": "target not seen at the start"}
    log.save(tmp_path / "empty")
    res = export_run(tmp_path / "empty", tmp_path / "empty.mcap", "mcap")
    got, _ = read_mcap(res.path)
    check_against_log(log, got, [])
    assert res.messages == {"/cogskills/events": 1, "/cogskills/run": 1}
    assert res.start_ns == res.end_ns == 400_000_000


finite = st.floats(-50, 50, allow_nan=False)
maybe = st.one_of(st.none(), finite)


@settings(max_examples=25, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.floats(0, 0.5),
            st.integers(0, 2),
            st.lists(maybe, min_size=6, max_size=6),
            st.lists(maybe, min_size=3, max_size=3),
            st.lists(maybe, min_size=4, max_size=4),
        ),
        min_size=1,
        max_size=12,
    )
)
def test_any_log_round_trips_through_mcap(tmp_path_factory, ticks):
    """Random poses, targets and joints with holes: counts, stamps and values survive."""
    log = RunLog()
    t = 0.0
    for dt, phase, pose, target, joints in ticks:
        t += dt
        nan = [math.nan if v is None else v for v in pose]
        log.tick(
            t=t,
            phase=phase,
            vehicle_pose=nan,
            ee_pose=nan[::-1],
            target=[math.nan if v is None else v for v in target],
            joints=[math.nan if v is None else v for v in joints],
        )
    out = tmp_path_factory.mktemp("h") / "r.mcap"
    got, _ = read_mcap(export_run(log, out, "mcap").path)
    check_against_log(log, got, ["joint_1", "joint_2", "joint_3", "joint_4"])


# ---------------------------------------------------------------- bad input
def _listing(d: Path) -> list[str]:
    return sorted(p.name for p in d.iterdir())


@pytest.mark.parametrize("fmt", ["mcap", "rosbag2"])
def test_existing_out_is_refused_and_replaced_with_force(saved_log, tmp_path, fmt):
    log, stem = saved_log
    out = tmp_path / ("o.mcap" if fmt == "mcap" else "bag")
    export_run(stem, out, fmt)
    before = _listing(out) if out.is_dir() else out.read_bytes()
    with pytest.raises(ValidationError, match="exists; remove it"):
        export_run(stem, out, fmt)
    assert (_listing(out) if out.is_dir() else out.read_bytes()) == before
    short = _log(n=6)
    res = export_run(short, out, fmt, overwrite=True)
    got = read_mcap(out)[0] if fmt == "mcap" else read_rosbag2(out)
    check_against_log(short, got, ["joint_1", "joint_2", "joint_3", "joint_4"])
    assert res.messages["/cogskills/context"] == 6
    assert _listing(tmp_path) == sorted(["logs", out.name])


def test_force_never_replaces_what_is_not_an_export(saved_log, tmp_path):
    _, stem = saved_log
    (tmp_path / "mydir").mkdir()
    (tmp_path / "mydir" / "keep.txt").write_text("precious")
    with pytest.raises(ValidationError, match="is not a rosbag2 bag"):
        export_run(stem, tmp_path / "mydir", "rosbag2", overwrite=True)
    with pytest.raises(ValidationError, match="is a directory"):
        export_run(stem, tmp_path / "mydir", "mcap", overwrite=True)
    assert (tmp_path / "mydir" / "keep.txt").read_text() == "precious"


@pytest.mark.parametrize("fmt", ["mcap", "rosbag2"])
def test_unwritable_out(saved_log, tmp_path, fmt):
    _, stem = saved_log
    (tmp_path / "afile").write_text("x")
    with pytest.raises(ValidationError, match=r"^OUT .*afile.*cannot write there"):
        export_run(stem, tmp_path / "afile" / "run.out", fmt)
    assert (tmp_path / "afile").read_text() == "x"


def test_a_failed_write_leaves_nothing(saved_log, tmp_path, monkeypatch):
    from cogskills.reports import _export

    _, stem = saved_log

    def broken(*args: Any) -> None:
        Path(args[2]).write_bytes(b"half")  # a partial file, then the disk fills up
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(_export, "_write_rosbag2", broken)
    with pytest.raises(OSError, match="writing failed \\(No space left on device\\); nothing was left at OUT"):
        export_run(stem, tmp_path / "out" / "bag", "rosbag2")
    assert not (tmp_path / "out").exists()  # not even the parent folder the export created


def test_unknown_format_and_bad_joint_names(saved_log, tmp_path):
    _, stem = saved_log
    with pytest.raises(ValidationError, match="format 'bag1' is not known; choose one of mcap, rosbag2"):
        export_run(stem, tmp_path / "x", "bag1")
    with pytest.raises(ValidationError, match="joint_names must be 4 distinct names"):
        export_run(stem, tmp_path / "x.mcap", "mcap", joint_names=["a", "b", "c"])
    with pytest.raises(ValidationError, match="joint_names must be 4 distinct names"):
        export_run(stem, tmp_path / "x.mcap", "mcap", joint_names=["a", "a", "c", "d"])
    with pytest.raises(ValidationError, match="joint_names must be 4 non-empty strings"):
        export_run(stem, tmp_path / "x.mcap", "mcap", joint_names="abcd")
    with pytest.raises(ValidationError, match="log must be a RunLog"):
        export_run(42, tmp_path / "x.mcap", "mcap")  # type: ignore[arg-type]
    assert _listing(tmp_path) == ["logs"]


def test_files_that_are_not_run_logs(tmp_path):
    with pytest.raises(ValidationError, match=r"no run log there \(missing nothing\.json, nothing\.npz\)"):
        read_run_log(tmp_path / "nothing")
    (tmp_path / "a.json").write_text("not json at all")
    np.savez(tmp_path / "a.npz", t=np.zeros((1, 1)))
    with pytest.raises(ValidationError, match="a.json is not a run log"):
        read_run_log(tmp_path / "a")
    (tmp_path / "b.json").write_text(json.dumps([1, 2, 3]))
    (tmp_path / "b.npz").write_text("PK not really")
    with pytest.raises(ValidationError, match="b.json is not a run log"):
        read_run_log(tmp_path / "b.npz")
    (tmp_path / "c.json").write_text(json.dumps({"schema_version": 1, "meta": {}, "events": []}))
    (tmp_path / "c.npz").write_text("PK not really")
    with pytest.raises(ValidationError, match="c.npz is not a run log"):
        read_run_log(tmp_path / "c")
    np.savez(tmp_path / "c.npz", wrench=np.zeros((2, 6)))
    with pytest.raises(ValidationError, match="c.npz is not a run log \\(no channel 't'\\)"):
        read_run_log(tmp_path / "c")
    for msg in (str(e) for e in _errors(tmp_path)):
        assert "\n" not in msg


def _errors(tmp_path: Path) -> list[ValidationError]:
    out = []
    for stem in ("nothing", "a", "b", "c"):
        try:
            read_run_log(tmp_path / stem)
        except ValidationError as exc:
            out.append(exc)
    assert len(out) == 4
    return out


def test_damaged_logs(tmp_path):
    log = _log(n=10)
    log._rows["wrench"].pop()
    with pytest.raises(ValidationError, match="channel 'wrench' has 9 rows but 't' has 10"):
        export_run(log, tmp_path / "x.mcap", "mcap")
    log = _log(n=10)
    log._rows["t"][4] = np.array([0.01])
    with pytest.raises(ValidationError, match="channel 't' decreases at tick 4"):
        export_run(log, tmp_path / "x.mcap", "mcap")
    log = _log(n=4)
    log.events.append({"event": "phase"})
    log.save(tmp_path / "ev")
    with pytest.raises(ValidationError, match="event 5 needs a string 'event' and a time"):
        export_run(tmp_path / "ev", tmp_path / "x.mcap", "mcap")
    assert not (tmp_path / "x.mcap").exists()


# ---------------------------------------------------------------- the command
def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="cogskills")
    sub = p.add_subparsers(dest="command")
    add_commands(sub)
    return p


def test_command_in_process(saved_log, tmp_path, capsys):
    log, stem = saved_log
    args = _parser().parse_args(
        ["export", str(stem), str(tmp_path / "r.mcap"), "--joint-names", "slew, elevation,elbow,roll"]
    )
    assert args.func(args) == 0
    got = read_mcap(tmp_path / "r.mcap")[0]
    check_against_log(log, got, ["slew", "elevation", "elbow", "roll"])
    total = sum(len(v) for v in got.values())
    # 17 topics; the last tick is at 2.9623 s
    assert capsys.readouterr().err == f"wrote {tmp_path / 'r.mcap'} (mcap: {total} messages on 17 topics, 3.0 s)\n"
    args = _parser().parse_args(["export", str(stem.with_suffix(".npz")), str(tmp_path / "bag"), "--format", "ROSBAG2"])
    assert args.func(args) == 0
    check_against_log(log, read_rosbag2(tmp_path / "bag"), ["joint_1", "joint_2", "joint_3", "joint_4"])
    for argv, msg in (
        ([str(tmp_path / "bag2")], "--format is missing; give --format mcap or --format rosbag2"),
        ([str(tmp_path / "o"), "--format", "csv"], "format 'csv' is not known"),
        ([str(tmp_path / "r.mcap")], "exists; remove it"),
    ):
        args = _parser().parse_args(["export", str(stem), *argv])
        with pytest.raises(ValidationError, match=msg):
            args.func(args)
    args = _parser().parse_args(["export", str(stem), str(tmp_path / "r.mcap"), "--force"])
    assert args.func(args) == 0


def _installed() -> str | None:
    """The console script, when the command core lists ``export`` among its commands."""
    from cogskills.cli import build_parser

    subs = [a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction)]
    if not subs or "export" not in subs[0].choices:
        return None
    return shutil.which("cogskills", path=str(Path(sys.executable).parent))


def test_installed_command(saved_log, tmp_path):
    exe = _installed()
    if exe is None:
        pytest.skip("the export command is not registered in the cogskills command yet")
    log, stem = saved_log
    run = subprocess.run(
        [exe, "export", str(stem), str(tmp_path / "r.mcap"), "--format", "mcap"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert run.returncode == 0, run.stderr
    check_against_log(log, read_mcap(tmp_path / "r.mcap")[0], ["joint_1", "joint_2", "joint_3", "joint_4"])
    bad = subprocess.run(
        [exe, "export", str(tmp_path / "none"), str(tmp_path / "r2.mcap")], capture_output=True, text=True, timeout=120
    )
    assert bad.returncode == 2
    assert bad.stderr.count("\n") == 1 and "no run log there" in bad.stderr
    bad = subprocess.run(
        [exe, "export", str(stem), str(tmp_path / "r3"), "--format", "bag"], capture_output=True, text=True, timeout=120
    )
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1 and "is not known" in bad.stderr
    assert not (tmp_path / "r2.mcap").exists() and not (tmp_path / "r3").exists()


@pytest.mark.parametrize("fmt", ["mcap", "rosbag2"])
def test_rosbags_any_reader_opens_the_export(saved_log, tmp_path, fmt):
    """rosbags reads an MCAP file only with the ros2 profile; both exports decode from their own schemas."""
    log, stem = saved_log
    res = export_run(stem, tmp_path / ("r.mcap" if fmt == "mcap" else "bag"), fmt)
    check_against_log(log, read_any(res.path), ["joint_1", "joint_2", "joint_3", "joint_4"])


def test_register_reads_its_own_mcap_export(saved_log, tmp_path):
    """`cogskills register run.mcap` (the installed command) stores the exported joints and poses."""
    log, stem = saved_log
    out = tmp_path / "r.mcap"
    assert cli("export", str(stem), str(out)).returncode == 0
    db = f"sqlite:///{tmp_path / 'm.db'}"
    labels = ["--action", "valve-turn", "--object", "valve", "--grasp", "front"]
    got = json.loads(succeeded(cli("register", str(out), *labels, "--db", db, "--json", "--no-progress")))
    assert got["new"] == got["ids"] and len(got["ids"]) == 1, got
    with SkillMemory(db) as mem:
        (demo,) = mem.iter_demonstrations()
    topics = ("/cogskills/end_effector/pose", "/cogskills/joint_states", "/cogskills/vehicle/pose")
    pose, joints = ["x", "y", "z", "roll", "pitch", "yaw"], [f"joint_{i}" for i in range(1, 5)]
    dofs = [f"{tp}/{n}" for tp in topics for n in (pose if "pose" in tp else joints)]
    assert list(demo.dof_names) == dofs
    a = log.arrays()
    # every tick has all three topics: the samples are the log's own, from the first stamp
    np.testing.assert_allclose(demo.t, a["t"][:, 0] - a["t"][0, 0], atol=1e-9)
    np.testing.assert_allclose(demo.x[:, 6:10], a["joints"], atol=1e-12)
    np.testing.assert_allclose(demo.x[:, 10:13], a["vehicle_pose"][:, :3], atol=1e-12)
