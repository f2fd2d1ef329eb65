"""Demonstrations exported as MCAP, one file each, by the installed ``cogskills export --demos``.

Read back with mcap's reader and the mcap-ros2 decoder and with rosbags'
AnyReader; the oracle is the demonstration itself (its state, phase and
labels), rotations through an explicit ``Rz Ry Rx`` product.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory as Ros2DecoderFactory

from cogskills import Demonstration, ValidationError
from cogskills.io import save_npz
from cogskills.memory import SkillMemory
from cogskills.reports import DEMO_TOPICS, export_demos
from cogskills.testing import pick_demo, valve_demo
from tests.memory._cli import cli, refused
from tests.reports.test_export import _ns, _parser, _quat_rot, _rot, _stamp


def read_demo(path: Path) -> tuple[dict[str, list[tuple[int, Any]]], dict[str, Any]]:
    got: dict[str, list[tuple[int, Any]]] = {k: [] for k in DEMO_TOPICS}
    with open(path, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[Ros2DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        for schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=False):
            if DEMO_TOPICS[channel.topic] == "json":
                decoded = json.loads(decoded.data)
            else:
                assert schema.name == DEMO_TOPICS[channel.topic]
            got[channel.topic].append((message.log_time, decoded))
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
    return got, meta


def check_demo(demo: Demonstration, got: dict[str, list[tuple[int, Any]]]) -> None:
    ns = [_ns(t - demo.t[0]) for t in demo.t]
    col = {n: i for i, n in enumerate(demo.dof_names)}
    (labels,) = [m for _, m in got["/cogskills/demo"]]
    assert (labels["action"], labels["object"], labels["grasp"]) == (demo.action, demo.object, demo.grasp)
    assert labels["dof_names"] == list(demo.dof_names) and labels["content_hash"] == demo.content_hash()
    state = got["/cogskills/demo/state"]
    assert [s for s, _ in state] == ns
    for (_, msg), row in zip(state, demo.x):
        np.testing.assert_array_equal(msg.data, row)
        assert msg.layout.dim[0].label == ",".join(demo.dof_names)
    assert [m.data for _, m in got["/cogskills/demo/phase"]] == [str(p) for p in demo.phase]
    frame = "valve" if demo.action == "valve-turn" else "world"
    for prefix, topic in (("vehicle", "/cogskills/demo/vehicle/pose"), ("ee", "/cogskills/demo/end_effector/pose")):
        if f"{prefix}_x" not in col:
            assert not got[topic]
            continue
        assert [s for s, _ in got[topic]] == ns
        for (stamp, msg), row in zip(got[topic], demo.x):
            assert msg.header.frame_id == frame and _stamp(msg.header) == stamp
            p = msg.pose.position
            np.testing.assert_allclose([p.x, p.y, p.z], [row[col[f"{prefix}_{a}"]] for a in "xyz"])
            rpy = [row[col[f"{prefix}_{a}"]] if f"{prefix}_{a}" in col else 0.0 for a in ("roll", "pitch", "yaw")]
            np.testing.assert_allclose(_quat_rot(msg.pose.orientation), _rot(np.array(rpy)), atol=1e-12)
    joints = [n for n, a in zip(demo.dof_names, demo.angular) if a and not n.startswith(("vehicle_", "ee_"))]
    assert len(got["/cogskills/demo/joint_states"]) == (len(ns) if joints else 0)
    for (_, msg), row in zip(got["/cogskills/demo/joint_states"], demo.x):
        assert list(msg.name) == joints
        np.testing.assert_array_equal(msg.position, [row[col[j]] for j in joints])


@pytest.fixture
def demos() -> list[Demonstration]:
    rng = np.random.default_rng(4)
    return [pick_demo(rng), valve_demo(rng)]


def test_a_memory_s_demonstrations_one_mcap_each_with_the_installed_command(tmp_path, demos):
    url = f"sqlite:///{tmp_path / 'm.db'}"
    with SkillMemory(url) as mem:
        ids = mem.register(demos).ids
    out = tmp_path / "out"
    p = cli("export", "--demos", url, str(out))
    assert p.returncode == 0, p.stderr
    assert p.stderr.splitlines()[-1] == f"wrote 2 MCAP files to {out}"
    assert sorted(x.name for x in out.iterdir()) == sorted(f"demo_{i}.mcap" for i in ids)
    for i, demo in zip(ids, demos):
        got, meta = read_demo(out / f"demo_{i}.mcap")
        check_demo(demo, got)
        assert json.loads(meta["cogskills.demo"]["labels"])["action"] == demo.action
    # the memory file's path works as well; an existing export is replaced only with --force
    refused(cli("export", "--demos", str(tmp_path / "m.db"), str(out)), "OUT", "exists")
    assert [r.path.name for r in export_demos(tmp_path / "m.db", out, overwrite=True)] == [
        f"demo_{i}.mcap" for i in ids
    ]


def test_an_npz_file_s_demonstration_reads_back_with_rosbags(tmp_path, demos):
    from rosbags.highlevel import AnyReader

    save_npz(tmp_path / "v.npz", demos[1])
    (res,) = export_demos(tmp_path / "v.npz", tmp_path / "out")
    assert res.path == tmp_path / "out" / "v.mcap"
    check_demo(demos[1], read_demo(res.path)[0])
    with AnyReader([res.path]) as reader:
        counts: dict[str, int] = {}
        for conn, _, raw in reader.messages():
            reader.deserialize(raw, conn.msgtype)
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
    assert counts == res.messages and counts["/cogskills/demo/state"] == demos[1].n_samples


def test_bad_demo_sources_exit_2_with_one_line(tmp_path, demos):
    out = tmp_path / "out"
    (tmp_path / "notes.txt").write_text("x")
    refused(cli("export", "--demos", str(tmp_path / "notes.txt"), str(out)), "--demos", "nor a skill memory")
    with SkillMemory(f"sqlite:///{tmp_path / 'empty.db'}"):
        pass
    save_npz(tmp_path / "v.npz", demos[1])
    (tmp_path / "file").write_text("x")
    v = str(tmp_path / "v.npz")
    for argv, msg in (  # the same command in process (the console script adds only the one-line exit 2)
        (["--demos", str(tmp_path / "none.npz"), str(out)], "--demos .* no such NPZ file"),
        (["--demos", str(tmp_path / "empty.db"), str(out)], "holds no demonstration"),
        (["--demos", v], "--demos takes one OUT"),
        (["--demos", v, str(out), "--format", "rosbag2"], "writes MCAP files"),
        (["--demos", v, str(tmp_path / "file")], "OUT .* is a file"),
        ([], "RUN_LOG and OUT are required"),
    ):
        args = _parser().parse_args(["export", *argv])
        with pytest.raises(ValidationError, match=msg):
            args.func(args)
    assert not out.exists()
