"""The open scenes on MuJoCo: the same layout, bodies, robot and rules as PyBullet's, from one description."""

from __future__ import annotations

import numpy as np
import pytest

import scenarios
from cogskills.validation import ValidationError
from scenarios._mujoco_client import mujoco_available
from scenarios.pick_scene import PickScene
from scenarios.sensors import SensorNoise

pytestmark = pytest.mark.skipif(not mujoco_available(), reason="the mujoco package is not installed")

#: a development scene with three objects and four obstacles (two rocks, two walls)
SEED = 100


@pytest.fixture(scope="module")
def scenes():
    """Scene ``SEED`` (pick-up) on both engines, noise-free sensors."""
    noise = SensorNoise.none()
    mj = scenarios.load("pick_scene", seed=SEED, engine="mujoco", noise=noise)
    pb = PickScene(SEED, action="pick-up", noise=noise)
    yield mj, pb
    mj.close()
    pb.close()


def test_the_mujoco_open_scenes_are_pick_scenes():
    from scenarios.mujoco_scene import MujocoPickScene

    assert scenarios.engines("pick_scene") == scenarios.engines("push_scene") == ("pybullet", "mujoco")
    with scenarios.load("push_scene", seed=SEED, engine="mujoco") as push:
        assert isinstance(push, MujocoPickScene) and isinstance(push, PickScene)
        assert push.action == "push" and push.name == "push_scene" and push.mission.direction is not None
    with pytest.raises(ValidationError, match="gui"):
        scenarios.load("pick_scene", seed=SEED, engine="mujoco", gui=True)


def test_the_layout_and_the_mission_are_the_same_in_both_engines(scenes):
    mj, pb = scenes
    assert mj.layout == pb.layout and mj.mission == pb.mission
    d_mj, d_pb = mj.teacher_decision(), pb.teacher_decision()
    assert d_mj.chosen == d_pb.chosen is not None and d_mj.admissible == d_pb.admissible
    np.testing.assert_array_equal(d_mj.stance.xy, d_pb.stance.xy)
    assert len(mj.layout.objects) == 3 and len(mj.layout.obstacles) == 4
    assert (mj.seabed_id, mj.object_ids, mj.obstacle_ids, mj.robot.body) == (
        pb.seabed_id,
        pb.object_ids,
        pb.obstacle_ids,
        pb.robot.body,
    )
    np.testing.assert_allclose(mj.robot.true_pose(), pb.robot.true_pose(), atol=1e-9)


def test_the_bodies_masses_and_places_are_pybullets(scenes):
    mj, pb = scenes
    for body in (*pb.object_ids, *pb.obstacle_ids):
        m_mj, f_mj = mj.client.getDynamicsInfo(body, -1)[:2]
        m_pb, f_pb = pb.client.getDynamicsInfo(body, -1)[:2]
        assert m_mj == pytest.approx(m_pb, abs=1e-12) and f_mj == pytest.approx(f_pb, abs=1e-12)
    for body in pb.obstacle_ids:  # static scenery: where the layout puts it, mass 0
        assert mj.client.getDynamicsInfo(body, -1)[0] == 0.0
        p_mj, _ = mj.client.getBasePositionAndOrientation(body)
        p_pb, _ = pb.client.getBasePositionAndOrientation(body)
        np.testing.assert_allclose(p_mj, p_pb, atol=1e-9)
    for k in range(len(pb.object_ids)):  # settled on the seabed: the same place, heading within 1 mrad
        (p_mj, _), (p_pb, _) = mj._rest[k], pb._rest[k]
        np.testing.assert_allclose(p_mj[:2], p_pb[:2], atol=5e-4)
        # Bullet keeps a 1 mm collision margin around a hull: the stone rests that much higher
        assert abs(p_mj[2] - p_pb[2]) < (1.5e-3 if pb.layout.objects[k].kind == "stone" else 2e-4)
        assert abs(mj.disturbance(k)) < 1e-6
    assert [o.spec.mass for o in mj.layout.objects] == [mj.client.getDynamicsInfo(b, -1)[0] for b in mj.object_ids]


def test_the_bodies_bound_as_in_pybullet(scenes):
    mj, pb = scenes
    for body in (*pb.object_ids, *pb.obstacle_ids):
        lo_mj, hi_mj = (np.asarray(v) for v in mj.client.getAABB(body))
        lo_pb, hi_pb = (np.asarray(v) for v in pb.client.getAABB(body))
        # PyBullet pads a box's bounds by its collision margin (about 2 mm); a hull's the same in both
        np.testing.assert_allclose(hi_mj - lo_mj, hi_pb - lo_pb, atol=5e-3)
        np.testing.assert_allclose((hi_mj + lo_mj) / 2, (hi_pb + lo_pb) / 2, atol=1.5e-3)
    lo, hi = mj.client.getAABB(mj.seabed_id)
    assert hi[2] == pytest.approx(mj.layout.seabed_z, abs=1e-6) and hi[0] - lo[0] == pytest.approx(8.0)


def test_the_robot_senses_the_same_scene(scenes):
    mj, pb = scenes
    o_mj, o_pb = mj.robot.sense(), pb.robot.sense()
    assert len(o_mj.detections) == len(o_pb.detections) > 0
    for d_mj, d_pb in zip(o_mj.detections, o_pb.detections):
        np.testing.assert_allclose(d_mj.pose[:3], d_pb.pose[:3], atol=3e-3)
    np.testing.assert_allclose(o_mj.vehicle_pose, o_pb.vehicle_pose, atol=1e-9)
    s_mj, s_pb = mj.status(), pb.status()
    assert s_mj.keys() == s_pb.keys() and s_mj["success"] is s_pb["success"] is False
    assert s_mj["held"] is s_pb["held"] is False and s_mj["failure"] is s_pb["failure"] is None


def test_the_teacher_picks_up_the_goal_in_a_mujoco_scene():
    from scenarios.expert_scene import record_scene

    (demo,) = record_scene("pick-up", 1, seed=104, engine="mujoco")
    assert demo.meta["success"] is True and demo.meta["wrong_object"] is None
    assert demo.meta["lift"] >= 0.10 and demo.meta["flight_end"] is not None


def test_record_scene_refuses_an_unknown_engine_and_action_before_any_scene():
    from scenarios.expert_scene import record_scene

    with pytest.raises(ValidationError, match="engine"):
        record_scene("pick-up", 1, seed=0, engine="ode")
    with pytest.raises(ValidationError, match="action"):
        record_scene("turn", 1, seed=0)
