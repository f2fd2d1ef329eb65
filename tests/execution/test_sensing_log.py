"""The run log keeps what the robot sensed: its laser, its new detections, the filter's pose.

The oracle is the robot double's own record of every observation it
returned: each logged tick must hold that observation's laser and its
newest new detection (NaN when it had none), never anything else.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from cogskills import ValidationError
from cogskills.execution import Detection, Executor, LaserDescription, RobotDescription, RunLog
from cogskills.execution._log import LOG_SCHEMA_VERSION
from cogskills.execution._target import TargetFilter, sensed_channels
from cogskills.testing import KinematicRobot
from scenarios._urdf import ARM_JOINTS, urdf_path

PICK_TARGET = (1.2, 0.0, -0.6)
LASER = LaserDescription("laser", "vehicle", (0.78, 0.0, -0.42), (0.0, 0.0, 0.0), -0.5, 0.5, 16, 0.0, 5.0)


class SensingRobot(KinematicRobot):
    """A kinematic robot with a 16-beam laser and a detector that reports a new detection every other look."""

    def __init__(self, **kw):
        super().__init__(**kw)
        self.seen: dict[float, tuple[np.ndarray, Detection | None]] = {}
        self._looks = 0

    @property
    def robot_description(self) -> RobotDescription:
        path = urdf_path("vgripper_ft")
        return RobotDescription(
            urdf=path.read_text(encoding="utf-8"),
            name=path.name,
            joint_names=tuple(j[0] for j in ARM_JOINTS),
            base_link="vehicle",
            tool_link="tool_tip",
            wrench_link="tool",
            laser=LASER,
        )

    def sense(self):
        obs = super().sense()
        self._looks = getattr(self, "_looks", 0) + 1
        laser = 1.0 + 0.01 * self._looks + np.linspace(0.0, 0.3, 16)
        det = None
        if obs.target_pose is not None:
            new = self._looks % 2 == 0
            det = Detection(
                obs.time - 0.04 if obs.time >= 0.04 else obs.time, obs.target_pose, np.array([0.2, 0.3]), new=new
            )
        if hasattr(self, "seen"):
            self.seen[obs.time] = (laser, det if det is not None and det.new else None)
        return replace(obs, laser=laser, detections=() if det is None else (det,))


@pytest.fixture
def run(memory):
    robot = SensingRobot(target=PICK_TARGET, vehicle=(0.0, 0.0, 0.0, 0.0))
    res = Executor(robot, memory, action="pick-up", object="box", grasp="top").run()
    return robot, res


def test_every_tick_logs_the_observation_s_laser_and_its_new_detection(run):
    robot, res = run
    a = res.log.arrays()
    assert res.log.meta["robot_description"]["laser"] == LASER.to_meta()
    n_det = 0
    for k, t in enumerate(a["t"][:, 0]):
        laser, det = robot.seen[float(t)]
        np.testing.assert_array_equal(a["laser"][k, :16], laser)
        assert np.all(np.isnan(a["laser"][k, 16:]))
        if det is None:
            assert np.all(np.isnan(a["detection"][k]))
        else:
            n_det += 1
            np.testing.assert_array_equal(a["detection"][k, :7], [det.stamp, *det.pose])
            np.testing.assert_array_equal(a["detection"][k, 7:], [0.2, 0.3, math.nan])
    assert n_det >= 10 and n_det < len(a["t"])  # every other look: some ticks hold none
    # the filter's pose beside its position: angles and the mean extent of the accepted detections
    ok = np.all(np.isfinite(a["target"]), axis=1)
    assert ok.any()
    assert np.all(np.isfinite(a["target_rpy"][ok])) and np.all(np.isnan(a["target_rpy"][~ok]))
    np.testing.assert_allclose(a["target_extent"][ok][:, :2], np.tile([0.2, 0.3], (ok.sum(), 1)))


def test_the_sensing_channels_survive_a_save_and_an_older_log_loads_without_them(run, tmp_path):
    _, res = run
    res.log.save(tmp_path / "r")
    back = RunLog.load(tmp_path / "r").arrays()
    for name in ("laser", "detection", "target_rpy", "target_extent"):
        np.testing.assert_array_equal(back[name], res.log.arrays()[name])
    assert res.log.to_json()["schema_version"] == LOG_SCHEMA_VERSION == 3
    # a schema-2 log: its NPZ has no sensing channels
    old = RunLog()
    old.tick(t=0.0, phase=0, target=[1.0, 2.0, 3.0])
    arrays = {k: v for k, v in old.arrays().items() if k not in ("laser", "detection", "target_rpy", "target_extent")}
    np.savez(tmp_path / "old.npz", **arrays)
    doc = old.to_json() | {"schema_version": 2}
    import json

    (tmp_path / "old.json").write_text(json.dumps(doc))
    loaded = RunLog.load(tmp_path / "old").arrays()
    assert loaded["laser"].shape == (1, 32) and np.all(np.isnan(loaded["laser"]))
    assert np.all(np.isnan(loaded["detection"]))


def test_a_scan_longer_than_the_log_keeps_is_not_logged_cut_short():
    from cogskills.testing import KinematicRobot as K

    obs = replace(K(target=PICK_TARGET).sense(), laser=np.ones(40))
    got = sensed_channels(obs, TargetFilter())
    assert got["laser"] is None
    obs = replace(obs, laser=np.ones(8))
    np.testing.assert_array_equal(sensed_channels(obs, TargetFilter())["laser"], np.ones(8))


@pytest.mark.parametrize(
    "field, value, match",
    [
        ("frame", "", "frame must be a non-empty"),
        ("xyz", (0.0, math.nan, 0.0), "xyz must be 3 finite"),
        ("beams", 0, "beams must be a whole number >= 1"),
        ("angle_max", -0.6, "angle_min .* must be below angle_max"),
        ("range_max", 0.0, "0 <= range_min < range_max"),
    ],
)
def test_a_bad_laser_description_names_its_field(field, value, match):
    with pytest.raises(ValidationError, match=match):
        replace(LASER, **{field: value})
