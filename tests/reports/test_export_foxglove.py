"""What Foxglove needs to draw a run: the URDF, joint names from it, the tree of frames.

The exports are read back with mcap's reader and the mcap-ros2 decoder, and
with rosbags; the oracle for the transforms is PyBullet's own forward
kinematics of the shipped URDF.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory as Ros2DecoderFactory

from cogskills import ValidationError
from cogskills.execution import RobotDescription, RunLog
from cogskills.reports._export import export_run
from scenarios._urdf import ARM_JOINTS, urdf_path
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
