"""What Foxglove needs to draw a run: the URDF, joint names from it, the tree of frames.

The exports are read back with mcap's reader and the mcap-ros2 decoder, and
with rosbags; the oracle for the transforms is PyBullet's own forward
kinematics of the shipped URDF.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory as Ros2DecoderFactory

from cogskills import ValidationError
from cogskills.execution import RobotDescription, RunLog
from cogskills.reports._export import export_run
from scenarios._urdf import ARM_JOINTS, urdf_path
from tests.memory._cli import cli, refused
from tests.reports.test_export import _log, check_against_log, read_any, read_mcap

ARM = [j[0] for j in ARM_JOINTS]


def description(tool: str = "vgripper_ft") -> RobotDescription:
    path = urdf_path(tool)
    return RobotDescription(
        urdf=path.read_text(encoding="utf-8"),
        name=path.name,
        joint_names=tuple(ARM),
        base_link="vehicle",
        tool_link="tool_tip",
        wrench_link="tool",
    )


def described_log(n: int = 40, tool: str = "vgripper_ft") -> RunLog:
    log = _log(n)
    d = description(tool)
    log.meta["robot_description"] = d.to_meta()
    log.meta["joint_names"] = list(d.joint_names)
    return log


def in_file_order(path: Path) -> list[tuple[str, int, Any]]:
    with open(path, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[Ros2DecoderFactory()])
        return [(c.topic, m.log_time, d) for _, c, m, d in reader.iter_decoded_messages(log_time_order=False)]


# ---------------------------------------------------------------- /robot_description
@pytest.mark.parametrize("tool", ["vgripper_ft", "jaw"])
def test_the_urdf_is_the_first_message_and_names_the_joints(tmp_path, tool):
    log = described_log(tool=tool)
    res = export_run(log, tmp_path / "r.mcap", "mcap")
    msgs = in_file_order(res.path)
    topic, ns, first = msgs[0]
    assert topic == "/robot_description" and first.data == urdf_path(tool).read_text()
    assert ns == 0 and [m[0] for m in msgs].count("/robot_description") == 1
    joints = [d for tp, _, d in msgs if tp == "/cogskills/joint_states"]
    assert joints and all(list(m.name) == ARM for m in joints)
    got, _ = read_mcap(res.path)
    check_against_log(log, got, ARM)
    bag = read_any(export_run(log, tmp_path / "bag", "rosbag2").path)
    assert [m.data for _, m in bag["/robot_description"]] == [first.data]


def test_the_joint_names_of_a_described_log_are_the_urdf_s(tmp_path):
    log = described_log()
    del log.meta["joint_names"]  # the description alone names them
    got, _ = read_mcap(export_run(log, tmp_path / "a.mcap", "mcap").path)
    assert all(list(m.name) == ARM for _, m in got["/cogskills/joint_states"])
    with pytest.raises(ValidationError, match="are not the joints the log's URDF names"):
        export_run(log, tmp_path / "b.mcap", "mcap", joint_names=["a", "b", "c", "d"])
    assert not (tmp_path / "b.mcap").exists()


def _broken(field: str, value: Any) -> RunLog:
    log = described_log(n=4)
    desc = dict(log.meta["robot_description"])
    if field == "urdf" and isinstance(value, str):  # a changed text with its own hash: the text is checked
        import hashlib

        desc["sha256"] = hashlib.sha256(value.encode()).hexdigest()
    desc[field] = value
    log.meta["robot_description"] = desc
    return log


URDF = urdf_path("vgripper_ft").read_text()


@pytest.mark.parametrize(
    ("field", "value", "match"),
    [
        ("sha256", "0" * 64, "does not hash to the stored sha256"),
        ("urdf", URDF.replace("<robot", '<!DOCTYPE r [<!ENTITY x SYSTEM "/etc/passwd">]><robot', 1), "DOCTYPE"),
        ("urdf", URDF[:-20], "not well-formed XML"),
        ("urdf", URDF.replace("</robot>", '<link name="loose"/></robot>'), "not one tree of links"),
        ("urdf", 3, "urdf must be the URDF text"),
        ("tool_link", "end_effector", "tool_link 'end_effector' is not a link of the URDF"),
        ("base_link", "tool", "is not the URDF's root link"),
        ("joint_names", ["slew", "elevation", "elbow", "ft_sensor"], "must be distinct moving joints"),
        ("joint_names", ["slew"], "must be 4 joint names"),
    ],
)
def test_a_bad_description_is_refused_and_nothing_is_written(tmp_path, field, value, match):
    log = _broken(field, value)
    with pytest.raises(ValidationError, match=f"meta.robot_description: .*{match}"):
        export_run(log, tmp_path / "x.mcap", "mcap")
    assert list(tmp_path.iterdir()) == []


def test_a_description_that_is_not_an_object(tmp_path):
    log = described_log(n=3)
    log.meta["robot_description"] = "girona500_vgripper_ft.urdf"
    with pytest.raises(ValidationError, match="must be an object"):
        export_run(log, tmp_path / "x.mcap", "mcap")
    log.meta["robot_description"] = {"urdf": URDF}
    with pytest.raises(ValidationError, match="missing base_link, tool_link, wrench_link, joint_names"):
        export_run(log, tmp_path / "x.mcap", "mcap")


def test_a_log_without_a_description_still_exports(tmp_path):
    got, _ = read_mcap(export_run(_log(10), tmp_path / "x.mcap", "mcap").path)
    assert got["/robot_description"] == []
    assert all(list(m.name) == ["joint_1", "joint_2", "joint_3", "joint_4"] for _, m in got["/cogskills/joint_states"])


# ---------------------------------------------------------------- /tf and /tf_static
def _matrix(tr: Any) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    q, p = tr.rotation, tr.translation
    m = np.eye(4)
    m[:3, :3] = Rotation.from_quat([q.x, q.y, q.z, q.w]).as_matrix()
    m[:3, 3] = [p.x, p.y, p.z]
    return m


def _in_world(edges: dict[str, tuple[str, np.ndarray]], frame: str) -> np.ndarray:
    """The pose of ``frame`` in ``world`` through the tree ``child -> (parent, transform)``."""
    m, seen = np.eye(4), set()
    while frame != "world":
        assert frame in edges, f"frame {frame} does not reach world"
        assert frame not in seen
        seen.add(frame)
        parent, tr = edges[frame]
        m = tr @ m
        frame = parent
    return m


@pytest.fixture(scope="module")
def iauvs():
    from scenarios.iauv import IAUV
    from scenarios.sensors import SensorNoise

    out = {tool: IAUV(tool=tool, noise=SensorNoise.none()) for tool in ("vgripper_ft", "jaw")}
    yield out
    for r in out.values():
        r.close()


@pytest.mark.parametrize("tool", ["vgripper_ft", "jaw"])
@pytest.mark.parametrize("reader", ["mcap_ros2", "rosbags"])
def test_the_tree_is_the_urdf_s_and_poses_every_link_as_pybullet_does(iauvs, tmp_path, tool, reader):
    """Every URDF link reaches world through /tf and /tf_static, where PyBullet's forward kinematics puts it."""
    r = iauvs[tool]
    pb, body = r.pb, r.body
    rng = np.random.default_rng(7)
    names = {pb.getJointInfo(body, j)[12].decode(): j for j in range(pb.getNumJoints(body))}
    fingers = [j for j in range(pb.getNumJoints(body)) if pb.getJointInfo(body, j)[1].decode().startswith("jaw")]
    log, truth = RunLog({"robot_description": description(tool).to_meta()}), []
    for k in range(5):
        pose = np.array([*rng.normal(0, 2, 3), *rng.uniform(-0.4, 0.4, 2), rng.uniform(-3, 3)])
        q = rng.uniform(-0.8, 0.8, 4)
        pb.resetBasePositionAndOrientation(body, pose[:3], pb.getQuaternionFromEuler(pose[3:]))
        r.arm.reset(q)
        for j in fingers:  # the fingers the log does not hold: at 0, as exported
            pb.resetJointState(body, j, 0.0)
        links = {"vehicle": np.eye(4)}
        p, o = pb.getBasePositionAndOrientation(body)
        links["vehicle"][:3, :3] = np.reshape(pb.getMatrixFromQuaternion(o), (3, 3))
        links["vehicle"][:3, 3] = p
        for name, j in names.items():
            st = pb.getLinkState(body, j, computeForwardKinematics=1)
            links[name] = np.eye(4)
            links[name][:3, :3] = np.reshape(pb.getMatrixFromQuaternion(st[5]), (3, 3))
            links[name][:3, 3] = st[4]
        truth.append(links)
        log.tick(t=0.1 * k + 0.5, phase=0, vehicle_pose=pose, joints=q, ee_pose=[math.nan] * 6)
    path = export_run(
        log, tmp_path / ("r.mcap" if reader == "mcap_ros2" else "bag"), "mcap" if reader == "mcap_ros2" else "rosbag2"
    ).path
    got = read_mcap(path)[0] if reader == "mcap_ros2" else read_any(path)
    ((ns0, static),) = got["/tf_static"]
    assert ns0 == 500_000_000 and all(_stamp(tr.header) == ns0 for tr in static.transforms)
    fixed = {tr.child_frame_id: (tr.header.frame_id, _matrix(tr.transform)) for tr in static.transforms}
    urdf_links = set(truth[0])
    assert len(got["/tf"]) == 5
    for k, (ns, msg) in enumerate(got["/tf"]):
        assert ns == _ns(0.1 * k + 0.5) and all(_stamp(tr.header) == ns for tr in msg.transforms)
        moving = {tr.child_frame_id: (tr.header.frame_id, _matrix(tr.transform)) for tr in msg.transforms}
        assert not set(moving) & set(fixed)
        edges = {**fixed, **moving}
        assert set(edges) == urdf_links  # every link once, as a child; no frame that is not a link
        assert {p for p, _ in edges.values()} <= urdf_links | {"world"}
        for link, want in truth[k].items():
            np.testing.assert_allclose(_in_world(edges, link), want, atol=1e-6, err_msg=link)


def _ns(t: float) -> int:
    return int(round(t * 1e9))


def _stamp(h: Any) -> int:
    return int(h.stamp.sec) * 1_000_000_000 + int(h.stamp.nanosec)


def test_latched_topics_offer_transient_local(tmp_path):
    """/robot_description and /tf_static reach a late subscriber after `ros2 bag play` (the ROS 2 convention)."""
    from rosbags.highlevel import AnyReader
    from rosbags.interfaces import QosDurability

    log = described_log(n=3)
    for name, fmt in (("r.mcap", "mcap"), ("bag", "rosbag2")):
        with AnyReader([export_run(log, tmp_path / name, fmt).path]) as reader:
            qos = {c.topic: [q.durability for q in c.ext.offered_qos_profiles] for c in reader.connections}
        assert qos["/robot_description"] == qos["/tf_static"] == [QosDurability.TRANSIENT_LOCAL]
        assert qos["/tf"] == []


# ---------------------------------------------------------------- plottable numbers, folders
def test_the_executor_logs_the_current_estimate(tmp_path):
    """The robot's current estimate is a channel of the log (NaN where the robot had none)."""
    log = RunLog()
    log.tick(t=0.0, phase=0, current=[1.0, -2.0, 0.5])
    log.tick(t=0.1, phase=0)
    log.save(tmp_path / "r")
    np.testing.assert_array_equal(RunLog.load(tmp_path / "r").arrays()["current"], [[1.0, -2.0, 0.5], [np.nan] * 3])


def _folder(tmp_path: Path, n: int = 3) -> tuple[Path, list[RunLog]]:
    runs = tmp_path / "runs"
    logs = [described_log(n=8 + i) if i % 2 == 0 else _log(6 + i) for i in range(n)]
    for i, log in enumerate(logs):
        log.save(runs / f"ep{i}")
    (runs / "runs.json").write_text("{}")  # a campaign's own files are left alone
    (runs / "notes.txt").write_text("x")
    return runs, logs


def test_a_folder_of_logs_exports_one_mcap_file_each_with_the_installed_command(tmp_path):
    runs, logs = _folder(tmp_path)
    out = tmp_path / "out"
    p = cli("export", str(runs), str(out))
    assert p.returncode == 0, p.stderr
    assert sorted(x.name for x in out.iterdir()) == ["ep0.mcap", "ep1.mcap", "ep2.mcap"]
    assert p.stderr.splitlines()[-1] == f"wrote 3 MCAP files to {out}"
    for i, log in enumerate(logs):
        got, _ = read_mcap(out / f"ep{i}.mcap")
        check_against_log(log, got, ARM if i % 2 == 0 else ["joint_1", "joint_2", "joint_3", "joint_4"])
    before = {x.name: x.read_bytes() for x in out.iterdir()}
    refused(cli("export", str(runs), str(out)), "ep0.mcap exists")
    assert {x.name: x.read_bytes() for x in out.iterdir()} == before
    assert cli("export", str(runs), str(out), "--force").returncode == 0


def test_a_folder_export_is_all_or_nothing(tmp_path):
    runs, _ = _folder(tmp_path)
    log = described_log(n=3)
    log.meta["robot_description"]["sha256"] = "0" * 64
    log.save(runs / "ep9")  # the last one is refused: no file of the others is left either
    out = tmp_path / "out"
    refused(cli("export", str(runs), str(out)), "RUN_LOG", "does not hash to the stored sha256")
    assert not out.exists() and sorted(x.name for x in tmp_path.iterdir()) == ["runs"]
    refused(cli("export", str(runs), str(out), "--format", "rosbag2"), "exports as MCAP files")
    empty = tmp_path / "empty"
    empty.mkdir()
    refused(cli("export", str(empty), str(out)), "no run log in this folder")
    (tmp_path / "file").write_text("x")
    refused(cli("export", str(runs), str(tmp_path / "file")), "OUT", "is a file")
    assert not out.exists()


# ---------------------------------------------------------------- the layout and the picture
DOCS = Path(__file__).resolve().parents[2] / "docs"


def _resolve(path: str) -> str:
    """The ROS type a Foxglove message path ends on (``/topic.field[i].field``); fails on a missing field."""
    import re

    from rosbags.typesys import Stores, get_typestore

    from cogskills.reports import EXPORT_TOPICS

    fields = get_typestore(Stores.ROS2_JAZZY).fielddefs
    topic = max((t for t in EXPORT_TOPICS if path == t or path.startswith(t + ".")), key=len)
    typ = "std_msgs/msg/String" if EXPORT_TOPICS[topic] == "json" else EXPORT_TOPICS[topic]
    for part in path[len(topic) + 1 :].split(".") if path != topic else []:
        name, index = re.fullmatch(r"(\w+)(\[\d+\])?", part).groups()
        kind, detail = dict(fields[typ][1])[name]
        if index:  # an element of a sequence
            assert kind.name in ("SEQUENCE", "ARRAY"), path
            kind, detail = detail[0]
        typ = detail if kind.name == "NAME" else detail[0]
    return typ


def test_the_foxglove_layout_opens_the_export():
    """Every panel of the layout is placed, and every topic and field it names is one the export writes."""
    import json

    layout = json.loads((DOCS / "foxglove_layout.json").read_text())
    config = layout["configById"]

    def placed(node: Any) -> list[str]:
        return [node] if isinstance(node, str) else placed(node["first"]) + placed(node["second"])

    assert sorted(placed(layout["layout"])) == sorted(config)
    kinds = {k.split("!")[0] for k in config}
    assert {"3D", "Plot", "StateTransitions"} <= kinds
    paths = [p["value"] for c in config.values() for p in c.get("paths", [])]
    paths += [c["topicPath"] for c in config.values() if "topicPath" in c]
    assert any("phase_posterior" in p for p in paths) and any("current" in p for p in paths)
    for p in paths:
        assert _resolve(p) in ("float64", "string"), p
    three_d = config["3D!cogskills"]
    for topic in three_d["topics"]:
        _resolve(topic)
    assert three_d["followTf"] == "vehicle"
    (urdf,) = [v for v in three_d["layers"].values() if v["layerId"] == "foxglove.Urdf"]
    assert (urdf["sourceType"], urdf["topic"]) == ("topic", "/robot_description")
    states = config["StateTransitions!phase"]["paths"]
    assert [s["value"] for s in states] == ["/cogskills/phase.data", "/cogskills/phase_filtered.data"]


def test_the_view_script_draws_the_robot_where_the_tree_puts_it(tmp_path):
    """docs/foxglove_view.py reads only the MCAP: PyBullet posed by it agrees with the tf tree."""
    import subprocess
    import sys

    log = described_log(n=40)
    mcap = export_run(log, tmp_path / "r.mcap", "mcap").path
    out = tmp_path / "img" / "view.png"
    p = subprocess.run(
        [sys.executable, str(DOCS / "foxglove_view.py"), str(mcap), str(out), "--size", "160x100"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert p.returncode == 0, p.stderr
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    line = p.stderr.strip().splitlines()[-1]
    assert "7 frames" in line, line
    err = float(line.split("within ")[1].split(" m")[0])
    assert err < 1e-6, line
