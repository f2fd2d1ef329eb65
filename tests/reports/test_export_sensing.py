"""The robot's sensing in an export: LaserScan in the laser's frame, detections and estimate as markers.

Read back with mcap's reader and the mcap-ros2 decoder and with rosbags'
AnyReader; the oracle is the log's own channels, and for the simulated
laser its scanner's ray geometry.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from cogskills import ValidationError
from cogskills.execution import LaserDescription, RunLog
from cogskills.reports._export import export_run
from cogskills.reports._export_sensing import box_scale
from tests.reports.test_export import _log, _ns, _stamp, read_any, read_mcap
from tests.reports.test_export_foxglove import _in_world, _matrix, described_log

LASER = LaserDescription("laser", "vehicle", (0.78, 0.0, -0.42), (0.0, 0.1, 0.0), -0.5, 0.5, 16, 0.0, 5.0)
NEW = ("/cogskills/laser", "/cogskills/detections", "/cogskills/target/estimate")


def sensing_log(n: int = 30, seed: int = 5) -> RunLog:
    """A described log whose ticks carry a scan (some missing), a detection every third tick and the estimate."""
    base = described_log(n)
    base.meta["robot_description"]["laser"] = LASER.to_meta()
    rng = np.random.default_rng(seed)
    a = base.arrays()
    log = RunLog(base.meta)
    log.events, log.outcome = base.events, base.outcome
    for k in range(n):
        row = {c: a[c][k] for c in a}
        t = float(a["t"][k, 0])
        row["laser"] = None if k % 5 == 2 else rng.uniform(0.2, 5.0, 16)
        if k % 3 == 0:
            row["detection"] = [max(t - 0.04, 0.0), *rng.normal(0, 1, 3), *rng.uniform(-1, 1, 3), 0.2, 0.3]
        row["target_rpy"] = None if k % 7 == 3 else rng.uniform(-1, 1, 3)
        row["target_extent"] = [0.25, 0.35] if k > 4 else None
        log.tick(**row)
    log.check()
    return log


def _edges(got):
    """Every frame's parent and transform: /tf_static, then the first /tf message."""
    edges = {}
    for _, msg in got["/tf_static"] + got["/tf"][:1]:
        for tr in msg.transforms:
            edges[tr.child_frame_id] = (tr.header.frame_id, _matrix(tr.transform))
    return edges


@pytest.mark.parametrize("fmt, reader", [("mcap", "mcap_ros2"), ("mcap", "rosbags"), ("rosbag2", "rosbags")])
def test_scans_detections_and_estimate_read_back(tmp_path, fmt, reader):
    log = sensing_log()
    res = export_run(log, tmp_path / ("r.mcap" if fmt == "mcap" else "bag"), fmt)
    got = read_mcap(res.path)[0] if reader == "mcap_ros2" else read_any(res.path)
    a = log.arrays()
    ns = [_ns(t) for t in a["t"][:, 0]]
    # the scans: every tick with one, in the laser's frame, the log's ranges
    ok = np.all(np.isfinite(a["laser"][:, :16]), axis=1)
    scans = got["/cogskills/laser"]
    assert [s for s, _ in scans] == [v for v, o in zip(ns, ok) if o]
    for (stamp, msg), k in zip(scans, np.flatnonzero(ok)):
        assert msg.header.frame_id == "laser" and _stamp(msg.header) == stamp
        np.testing.assert_array_equal(msg.ranges, a["laser"][k, :16].astype(np.float32))
        assert (msg.angle_min, msg.angle_max, msg.range_max) == pytest.approx((-0.5, 0.5, 5.0))
        assert msg.angle_increment == pytest.approx(1.0 / 15)
    # the laser's frame is a fixed child of the vehicle link and reaches world
    edges = _edges(got)
    assert edges["laser"][0] == "vehicle"
    np.testing.assert_allclose(edges["laser"][1][:3, 3], LASER.xyz, atol=1e-12)
    c, s = math.cos(0.1), math.sin(0.1)
    np.testing.assert_allclose(edges["laser"][1][:3, :3], [[c, 0, s], [0, 1, 0], [-s, 0, c]], atol=1e-12)
    world = _in_world(edges, "laser")
    np.testing.assert_allclose(world, _in_world(edges, "vehicle") @ edges["laser"][1], atol=1e-12)
    # the detections: one marker each, stamped at its capture time, a box of its extent
    rows = a["detection"][np.all(np.isfinite(a["detection"][:, :7]), axis=1)]
    markers = [(stamp, m) for stamp, msg in got["/cogskills/detections"] for m in msg.markers]
    assert len(markers) == len(rows) == 10
    assert [m.id for _, m in markers] == list(range(len(rows)))
    for (stamp, m), row, k in zip(markers, rows, np.flatnonzero(np.isfinite(a["detection"][:, 0]))):
        assert stamp == ns[k] and _stamp(m.header) == _ns(row[0]) and m.header.frame_id == "world"
        assert (m.type, m.action, m.ns) == (1, 0, "detections")
        np.testing.assert_allclose([m.pose.position.x, m.pose.position.y, m.pose.position.z], row[1:4])
        np.testing.assert_allclose([m.scale.x, m.scale.y, m.scale.z], [0.3, 0.3, 0.2])
    # the estimate: where the filter has a pose, a box of its mean extent once it has one
    est_ok = np.all(np.isfinite(a["target"]), axis=1) & np.all(np.isfinite(a["target_rpy"]), axis=1)
    est = got["/cogskills/target/estimate"]
    assert [s for s, _ in est] == [v for v, o in zip(ns, est_ok) if o] and len(est) > 5
    for (_, msg), k in zip(est, np.flatnonzero(est_ok)):
        (m,) = msg.markers
        np.testing.assert_allclose([m.pose.position.x, m.pose.position.y, m.pose.position.z], a["target"][k])
        assert m.type == (1 if k > 4 else 2)
        assert m.lifetime.sec == 1


def test_an_older_log_exports_without_the_sensing_topics(tmp_path):
    got, _ = read_mcap(export_run(_log(), tmp_path / "r.mcap", "mcap").path)
    assert all(not got[t] for t in NEW) and got["/cogskills/target"]


def test_a_capture_time_after_its_tick_or_before_0_is_not_a_detection(tmp_path):
    log = RunLog()
    for k, cap in enumerate([0.0, 0.3, -0.1, 0.25]):
        log.tick(t=0.1 * k, phase=0, detection=[cap, 1.0, 2.0, 3.0, 0.0, 0.0, 0.0])
    got, _ = read_mcap(export_run(log, tmp_path / "r.mcap", "mcap").path)
    stamps = [_stamp(m.header) for _, msg in got["/cogskills/detections"] for m in msg.markers]
    assert stamps == [0, _ns(0.25)]


def test_a_laser_without_a_description_is_not_published(tmp_path):
    log = sensing_log(8)
    del log.meta["robot_description"]["laser"]
    got, _ = read_mcap(export_run(log, tmp_path / "r.mcap", "mcap").path)
    assert not got["/cogskills/laser"] and got["/cogskills/detections"]
    assert "laser" not in _edges(got)


@pytest.mark.parametrize(
    "change, match",
    [
        ({"parent": "nowhere"}, "laser.parent 'nowhere' is not a link"),
        ({"frame": "tool"}, "laser.frame 'tool' is already a frame"),
        ({"beams": -1}, "beams must be a whole number"),
        ({"extra": 1}, "laser must be an object with exactly"),
    ],
)
def test_a_bad_laser_description_is_refused_and_nothing_is_written(tmp_path, change, match):
    log = sensing_log(4)
    log.meta["robot_description"]["laser"].update(change)
    with pytest.raises(ValidationError, match=match):
        export_run(log, tmp_path / "r.mcap", "mcap")
    assert not (tmp_path / "r.mcap").exists()


def test_box_scale_reads_the_extent_s_leading_values():
    assert box_scale(np.array([0.2, 0.3, np.nan])) == (0.3, 0.3, 0.2)
    assert box_scale(np.array([0.1, 0.2, 0.3])) == (0.1, 0.2, 0.3)
    assert box_scale(np.array([0.4, np.nan, np.nan])) == (0.4, 0.4, 0.4)
    assert box_scale(np.array([np.nan, 0.2, 0.3])) is None
    assert box_scale(np.array([-0.1, 0.2])) is None


def test_the_simulated_laser_is_described_as_its_scanner_casts_it():
    """Beam i of the scan, rotated into the vehicle, is the scanner's ray i from its mount."""
    from scipy.spatial.transform import Rotation

    from scenarios.iauv import IAUV
    from scenarios.sensors import SensorNoise

    robot = IAUV(tool="vgripper_ft", noise=SensorNoise.none())
    try:
        las = robot.robot_description.laser
        assert las is not None and las.beams == robot.laser.n_beams
        np.testing.assert_allclose(las.xyz, robot.laser.mount)
        angles = las.angle_min + np.arange(las.beams) * (las.angle_max - las.angle_min) / (las.beams - 1)
        rays = Rotation.from_euler("xyz", las.rpy).apply(np.stack([np.cos(angles), np.sin(angles), 0 * angles], 1))
        np.testing.assert_allclose(rays, robot.laser.dirs, atol=1e-12)
        obs = robot.sense()
        assert obs.laser.shape == (las.beams,) and np.all(obs.laser <= las.range_max)
        robot.laser.pitch = 0.2  # a tilted fan is a cone, not a scan: not described
        assert robot.robot_description.laser is None
        assert replace(robot.robot_description, laser=None).to_meta().get("laser") is None
    finally:
        robot.close()
