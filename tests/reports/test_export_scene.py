"""The scene (panel, objects, obstacles) exported as markers, read back with mcap-ros2 and rosbags.

The scene is recorded from dev worlds (valve world seed 3, pick world seed 3)
by the world-side :class:`~scenarios.scene_record.SceneRecorder`, saved beside
a run log as ``STEM.scene.json`` and exported by the installed command.  The
oracle is the worlds' own geometry: the valve panel's URDF numbers (written
out below) and the pick object's specification.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import ConvexHull
from scipy.spatial.transform import Rotation

import scenarios
from cogskills import ValidationError
from cogskills.reports import export_run, export_runs
from cogskills.reports._export_scene import scene_file
from scenarios._pick_world import OBJECT_SPECS
from scenarios.scene_record import SceneRecorder, scene_path
from tests.memory._cli import cli, refused
from tests.reports.test_export import _log, _ns, _stamp, read_any, read_mcap

CUBE, SPHERE, CYLINDER, TRIANGLE_LIST = 1, 2, 3, 11
# valve_panel.urdf: the panel's three boxes (centre, size) and each valve's link origin and visuals
PANEL_BOXES = [((0.025, 0.0, 0.1), (0.05, 1.2, 0.8)), ((0.07, 0.58, -0.3), (0.04, 0.06, 1.6))]
VALVE_ORIGINS = [(0.0, 0.36, 0.15), (0.0, 0.12, 0.15), (0.0, -0.12, 0.15), (0.0, -0.36, 0.15)]
HANDLE = ((-0.1, 0.0, 0.0), (0.025, 0.025, 0.16))  # the red bar, in its valve's link frame
TURN = 0.4  # rad the test turns valve 1 by


@pytest.fixture(scope="module")
def valve_scene(tmp_path_factory) -> Path:
    """A run log and the valve world's scene beside it; valve 1 turned by TURN at 0.2 s."""
    folder = tmp_path_factory.mktemp("valve-scene")
    world = scenarios.load("valve_turning", seed=3, valve=1)
    try:
        rec = SceneRecorder(world.robot)
        world.robot.advance(0.2)
        assert rec.moves == []  # nothing moves by itself
        world.pb.resetJointState(world.panel, world.valve_joints[1], TURN)
        world.robot.advance(0.1)
        _log().save(folder / "run")
        assert rec.save(folder / "run") == scene_path(folder / "run") == scene_file(folder / "run")
    finally:
        world.close()
    return folder / "run"


def _axis_z(q) -> np.ndarray:
    return Rotation.from_quat([q.x, q.y, q.z, q.w]).apply([0.0, 0.0, 1.0])


@pytest.mark.parametrize("fmt", ["mcap", "rosbag2"])
def test_the_valve_panel_as_markers_first_then_the_turned_valve(tmp_path, valve_scene, fmt):
    out = tmp_path / ("run.mcap" if fmt == "mcap" else "bag")
    p = cli("export", str(valve_scene), str(out), "--format", fmt)
    assert p.returncode == 0, p.stderr
    got = read_mcap(out)[0] if fmt == "mcap" else read_any(out)
    scene = got["/cogskills/scene"]
    first_ns = _ns(0.0)  # the log's first tick
    assert [ns for ns, _ in scene] == [first_ns, _ns(0.3)]  # the start, then the move after the turn
    (ns0, start), (ns1, moved) = scene
    markers = start.markers
    assert len(markers) == 15  # the panel's 3 boxes, each valve's stem, bar and disc
    assert all(m.header.frame_id == "world" and _stamp(m.header) == ns0 for m in markers)
    assert all(m.ns == "scene" and m.action == 0 for m in markers)
    assert [m.id for m in markers] == list(range(15))
    assert [m.type for m in markers].count(CUBE) == 3 + 4 and [m.type for m in markers].count(CYLINDER) == 8
    boxes = [m for m in markers if m.type == CUBE and m.text == "panel"]
    assert len(boxes) == 3
    for (centre, size), m in zip(PANEL_BOXES, boxes):
        np.testing.assert_allclose([m.pose.position.x, m.pose.position.y, m.pose.position.z], centre, atol=1e-6)
        np.testing.assert_allclose([m.scale.x, m.scale.y, m.scale.z], size, atol=1e-6)
    bars = [m for m in markers if m.type == CUBE and m.text.startswith("valve")]
    assert [m.text for m in bars] == ["valve0", "valve1", "valve2", "valve3"]
    for origin, m in zip(VALVE_ORIGINS, bars):  # at rest: the link origin plus the bar's offset
        np.testing.assert_allclose(
            [m.pose.position.x, m.pose.position.y, m.pose.position.z], np.add(origin, HANDLE[0]), atol=1e-6
        )
        np.testing.assert_allclose([m.scale.x, m.scale.y, m.scale.z], HANDLE[1], atol=1e-6)
    stems = [m for m in markers if m.type == CYLINDER and abs(m.scale.z - 0.1) < 1e-9]
    assert len(stems) == 4 and all(abs(m.scale.x - 0.024) < 1e-6 for m in stems)
    # the stem's length (a cylinder marker's z axis) points out of the panel, along x (its rpy 0 pi/2 0)
    np.testing.assert_allclose(_axis_z(stems[0].pose.orientation), [1.0, 0.0, 0.0], atol=1e-4)
    # the update: valve 1's three shapes, the bar turned by TURN about the valve's x axis
    assert ns1 == _ns(0.3) and sorted(m.id for m in moved.markers) == [6, 7, 8]
    bar = next(m for m in moved.markers if m.type == CUBE)
    assert bar.text == "valve1" and _stamp(bar.header) == ns1
    rot = Rotation.from_quat(
        [bar.pose.orientation.x, bar.pose.orientation.y, bar.pose.orientation.z, bar.pose.orientation.w]
    )
    np.testing.assert_allclose(rot.as_rotvec(), [TURN, 0.0, 0.0], atol=2e-3)
    np.testing.assert_allclose([bar.pose.position.x, bar.pose.position.y], [-0.1, 0.12], atol=1e-6)


def test_a_pick_world_s_stone_is_a_triangle_list_of_its_hull(tmp_path):
    world = scenarios.load("pick", seed=3, object="stone", grasp="top")
    try:
        rec = SceneRecorder(world.robot)
        stone = next(s for s in rec.shapes if s["type"] == "mesh")
        pos, orn = world.robot.pb.getBasePositionAndOrientation(stone["body"])
        _log().save(tmp_path / "logs" / "run")
        rec.save(tmp_path / "logs" / "run")
    finally:
        world.close()
    (res,) = export_runs(tmp_path / "logs", tmp_path / "out")  # a folder: the scene beside each log
    got, _ = read_mcap(res.path)
    (_, start), *_ = got["/cogskills/scene"]
    types = sorted(m.type for m in start.markers)
    assert types == [CUBE, CUBE, CYLINDER, TRIANGLE_LIST]  # the seabed and the scenery box, the can, the stone
    seabed = max((m for m in start.markers if m.type == CUBE), key=lambda m: m.scale.x)
    assert (seabed.scale.x, seabed.scale.y) == pytest.approx((6.0, 6.0))
    mesh = next(m for m in start.markers if m.type == TRIANGLE_LIST)
    assert len(mesh.points) % 3 == 0 and len(mesh.points) >= 3 * 20
    np.testing.assert_allclose([mesh.pose.position.x, mesh.pose.position.y, mesh.pose.position.z], pos, atol=1e-6)
    pts = np.array([[p.x, p.y, p.z] for p in mesh.points])
    # the stone's own hull (its specification's points): every corner drawn is one of its vertices, and all are drawn
    spec_pts = OBJECT_SPECS["stone"].hull_points()
    corners = spec_pts[ConvexHull(spec_pts).vertices]
    near = np.linalg.norm(pts[:, None, :] - spec_pts[None, :, :], axis=2).min(axis=1)
    assert near.max() < 5e-5  # PyBullet keeps the vertices in single precision
    assert np.linalg.norm(corners[:, None, :] - pts[None, :, :], axis=2).min(axis=1).max() < 5e-5
    tri = pts.reshape(-1, 3, 3)  # wound outward: each facet's normal points away from the hull's centre
    normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    assert np.all(np.einsum("ij,ij->i", normals, tri[:, 0] - pts.mean(axis=0)) > 0)
    assert (mesh.scale.x, mesh.scale.y, mesh.scale.z) == (1.0, 1.0, 1.0)
    assert [mesh.color.r, mesh.color.g, mesh.color.b] == pytest.approx(OBJECT_SPECS["stone"].color[:3], abs=1e-6)


def test_without_a_scene_file_there_is_no_scene_topic_and_a_bad_one_is_refused(tmp_path, valve_scene):
    _log().save(tmp_path / "plain")
    res = export_run(tmp_path / "plain", tmp_path / "plain.mcap", "mcap")
    assert "/cogskills/scene" not in res.messages
    # the scene may also be given explicitly for a log passed as a RunLog
    res = export_run(_log(), tmp_path / "given.mcap", "mcap", scene=scene_file(valve_scene))
    assert res.messages["/cogskills/scene"] == 2
    bad = scene_file(tmp_path / "plain")
    doc = json.loads(scene_file(valve_scene).read_text())
    doc["shapes"][0]["size"] = [0.05, -1.0, 0.8]
    bad.write_text(json.dumps(doc))
    refused(cli("export", str(tmp_path / "plain"), str(tmp_path / "bad.mcap")), "shapes[0].size", "positive")
    assert not (tmp_path / "bad.mcap").exists()
    bad.write_text('{"schema": 2}')
    with pytest.raises(ValidationError, match="not a scene of schema 1"):
        export_run(tmp_path / "plain", tmp_path / "bad.mcap", "mcap")
