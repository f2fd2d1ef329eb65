"""The pick world on MuJoCo: the same cells, objects, robot and sensors as PyBullet's, from one description."""

from __future__ import annotations

import numpy as np
import pytest

import scenarios
from cogskills.validation import ValidationError
from scenarios._mujoco_client import mujoco_available
from scenarios.pick import OBJECT_SPECS, PickTask
from scenarios.sensors import SensorNoise

pytestmark = pytest.mark.skipif(not mujoco_available(), reason="the mujoco package is not installed")


@pytest.fixture(scope="module")
def stones():
    """The stone/lateral cell of seed 6 on both engines, noise-free sensors."""
    noise = SensorNoise.none()
    mj = scenarios.load("pick", seed=6, engine="mujoco", object="stone", grasp="lateral", noise=noise)
    pb = PickTask(6, object="stone", grasp="lateral", noise=noise)
    yield mj, pb
    mj.close()
    pb.close()


def test_the_mujoco_pick_and_push_worlds_are_pick_tasks():
    from scenarios.mujoco_pick import MujocoPickTask

    for name, action, grasp in (("pick", "pick-up", "top"), ("push", "push", "front")):
        w = scenarios.load(name, seed=1, engine="mujoco", object="vessel", grasp=grasp)
        try:
            assert isinstance(w, MujocoPickTask) and isinstance(w, PickTask)
            assert w.engine == "mujoco" and w.action == action and w.name == name
            assert not w.succeeded() and w.status()["held"] is False
        finally:
            w.close()
    with pytest.raises(ValidationError, match="gui"):
        scenarios.load("pick", seed=1, engine="mujoco", gui=True)
    with pytest.raises(ValidationError, match="grasp"):
        scenarios.load("push", seed=1, engine="mujoco", grasp="top")


def test_the_layout_of_a_seed_is_the_same_in_both_engines(stones):
    mj, pb = stones
    assert mj.seabed_z == pb.seabed_z and mj.side == pb.side and mj.arm_config == pb.arm_config
    np.testing.assert_array_equal(mj.grasp_point, pb.grasp_point)
    for name in OBJECT_SPECS:  # the target settled on the seabed; the distractors where they were put
        (p_mj, yaw_mj), (p_pb, yaw_pb) = mj.world.pose(name), pb.world.pose(name)
        np.testing.assert_allclose(p_mj[:2], p_pb[:2], atol=2e-5)
        assert abs(yaw_mj - yaw_pb) < 1e-4
        # Bullet pads a hull by its 1 mm collision margin: the stone rests that much higher there
        assert abs(p_mj[2] - p_pb[2]) < (1.5e-3 if name == "stone" else 1e-4), name
    np.testing.assert_allclose(mj.grasp_point_world(), pb.grasp_point_world(), atol=1.5e-3)


def test_the_objects_masses_inertias_and_frictions_are_pybullets(stones):
    from scenarios.mujoco_pick import object_inertia

    mj, pb = stones
    for name, spec in OBJECT_SPECS.items():
        got, want = (
            mj.client.getDynamicsInfo(mj.world.body_ids[name], -1),
            pb.client.getDynamicsInfo(pb.world.body_ids[name], -1),
        )
        assert got[1] == pytest.approx(want[1]) == spec.friction  # lateral
        assert got[6] == pytest.approx(want[6]) and got[7] == pytest.approx(want[7])  # rolling, spinning
        if name == mj.object:  # the dynamic target (the distractors are static: no mass)
            assert got[0] == pytest.approx(want[0]) == spec.mass
            np.testing.assert_allclose(got[2], want[2], rtol=1e-6)  # Bullet's are single precision
        np.testing.assert_allclose(object_inertia(spec), pb_inertia(spec), rtol=1e-6)
    for link in mj.finger_links:  # the jaw's rubber pads
        assert mj.client.getDynamicsInfo(mj.robot.body, link)[1] == pb.client.getDynamicsInfo(pb.robot.body, link)[1]


def pb_inertia(spec):
    """The inertia PyBullet gives a dynamic body of ``spec`` (a fresh world of its own)."""
    import pybullet

    from scenarios._pick_world import make_object_body

    c = pybullet.connect(pybullet.DIRECT)
    try:
        body = make_object_body(c, spec, (0.0, 0.0), 0.0, 0.0, static=False)
        return pybullet.getDynamicsInfo(body, -1, physicsClientId=c)[2]
    finally:
        pybullet.disconnect(c)


def test_the_objects_shapes_bound_as_in_pybullet(stones):
    mj, pb = stones
    for name in OBJECT_SPECS:
        lo_mj, hi_mj = (np.asarray(v) for v in mj.client.getAABB(mj.world.body_ids[name]))
        lo_pb, hi_pb = (np.asarray(v) for v in pb.client.getAABB(pb.world.body_ids[name]))
        # a box and a cylinder exactly; the stone's hull within Bullet's margins (about 3 mm)
        tol = 4e-3 if name == "stone" else 1e-4
        np.testing.assert_allclose(hi_mj - lo_mj, hi_pb - lo_pb, atol=tol, err_msg=name)


def test_the_same_sensors_read_the_same_scene(stones):
    mj, pb = stones
    a, b = mj.robot.sense(), pb.robot.sense()
    np.testing.assert_allclose(a.vehicle_pose, b.vehicle_pose, atol=1e-9)
    # the arm held by its motors while the objects settle: MuJoCo's friction constraint gives
    # way by about a milliradian under the arm's weight (PyBullet's motor does not)
    np.testing.assert_allclose(a.joint_positions, b.joint_positions, atol=3e-3)
    np.testing.assert_allclose(a.ee_pose, b.ee_pose, atol=3e-3)
    # the object scanner's fans hit the same object, the stone's hull within Bullet's margin
    hit = np.isfinite(b.laser) & (b.laser < 2.9)
    assert hit.sum() >= 8 and np.array_equal(hit, np.isfinite(a.laser) & (a.laser < 2.9))
    np.testing.assert_allclose(a.laser[hit], b.laser[hit], atol=4e-3)
    np.testing.assert_allclose(a.target_pose, b.target_pose, atol=2e-3)


def test_a_damped_free_body_slows_as_in_pybullet():
    import pybullet

    from scenarios._mujoco_client import MujocoClient
    from scenarios._pick_world import make_object_body
    from scenarios.mujoco_pick import _object_shape, _one_link, object_inertia

    spec = OBJECT_SPECS["box"]
    c = pybullet.connect(pybullet.DIRECT)
    try:
        pybullet.setGravity(0, 0, 0, physicsClientId=c)
        pybullet.setPhysicsEngineParameter(fixedTimeStep=1 / 60, numSubSteps=4, physicsClientId=c)
        b = make_object_body(c, spec, (0, 0), 0.0, 5.0, False)
        pybullet.resetBaseVelocity(b, [1.0, 0, 0], [0, 0, 2.0], physicsClientId=c)
        for _ in range(60):
            pybullet.stepSimulation(physicsClientId=c)
        want = pybullet.getBaseVelocity(b, physicsClientId=c)
    finally:
        pybullet.disconnect(c)
    with MujocoClient() as sim:
        sim.setGravity(0, 0, 0)
        shape, _ = _object_shape(spec, spec.color)
        uid = sim.load_robot(_one_link("box", shape, spec.mass, object_inertia(spec)), (0, 0, 5))
        sim.changeDynamics(uid, -1, linearDamping=0.6, angularDamping=0.6)
        sim.resetBaseVelocity(uid, [1.0, 0, 0], [0, 0, 2.0])
        for _ in range(60):  # 1 s, as PyBullet's 60 steps of 1/60 s
            sim.step()
        got = sim.getBaseVelocity(uid)
    # Bullet's multibody damping, -m d (1 + |v|) v: 1 m/s falls to 0.38 m/s in 1 s (not exp(-0.6))
    assert want[0][0] == pytest.approx(0.377, abs=2e-3)
    assert got[0][0] == pytest.approx(want[0][0], abs=2e-3)
    assert got[1][2] == pytest.approx(want[1][2], abs=5e-3)


def test_the_jaw_closes_and_opens_as_in_pybullet():
    """A position motor of the jaw (Bullet's: gain 0.3, 30 N) moves the fingers as PyBullet's does."""
    openings = {}
    for engine in ("pybullet", "mujoco"):
        w = scenarios.load("pick", seed=2, engine=engine, object="box", grasp="top", noise=SensorNoise.none())
        try:
            w.robot.command_gripper(True)
            trace = [w.robot.arm.jaw_opening() for _ in range(10) if w.robot.advance(0.05) is not None]
            w.robot.command_gripper(False)
            w.robot.advance(0.5)
            openings[engine] = (trace, w.robot.arm.jaw_opening())
        finally:
            w.close()
    (t_pb, open_pb), (t_mj, open_mj) = openings["pybullet"], openings["mujoco"]
    assert t_pb[-1] < 0.01 and open_pb > 0.09  # it closed, then opened
    np.testing.assert_allclose(t_mj, t_pb, atol=3e-3)
    assert open_mj == pytest.approx(open_pb, abs=2e-3)


@pytest.mark.parametrize("seed", [0, 1])
def test_the_scripted_teacher_picks_the_box_in_the_mujoco_world(seed):
    from scenarios.expert_pick import record_pick

    (demo,) = record_pick("box", "top", 1, seed, engine="mujoco")
    assert demo.meta["success"], demo.meta
    assert demo.action == "pick-up" and demo.object == "box" and demo.grasp == "top"


def test_record_pick_refuses_an_unknown_engine_before_any_world():
    from scenarios.expert_pick import record_pick

    with pytest.raises(ValidationError, match="engine"):
        record_pick("box", "top", 1, 0, engine="bullet")


@pytest.fixture(scope="module")
def pick_memory(tmp_path_factory):
    """A memory trained on two of the PyBullet teacher's box/top demonstrations."""
    import trainers
    from cogskills.memory import SkillMemory
    from scenarios.expert_pick import record_pick

    url = f"sqlite:///{tmp_path_factory.mktemp('mjpick') / 'pick.db'}"
    with SkillMemory(url) as m:
        m.register(record_pick("box", "top", 2, seed=41))
        trainers.train(m)
    return url


@pytest.mark.parametrize("engine", ["pybullet", "mujoco"])
def test_a_learned_pick_runs_on_the_robot_protocol_alone_in_either_engine(engine, pick_memory):
    from cogskills.execution import Executor, ExecutorConfig
    from cogskills.memory import SkillMemory
    from tests._robot_proxy import PROTOCOL, ProtocolOnly

    with scenarios.load("pick", seed=53, engine=engine, object="box", grasp="top") as task:
        proxy = ProtocolOnly(task.robot)
        with SkillMemory(pick_memory, create=False) as m:
            res = Executor(proxy, m, action="pick-up", object="box", grasp="top", config=ExecutorConfig(dt=0.05)).run(
                max_time=task.time_limit
            )
        assert proxy.refused == [], proxy.refused
        assert proxy.used <= PROTOCOL and {"sense", "advance", "command_gripper"} <= proxy.used
        assert [a["key"][3] for a in res.answers] == ["approach", "reach", "manipulation"], res.reason
        assert task.succeeded(), task.status()


def test_a_ray_from_inside_a_shape_does_not_meet_it_as_in_pybullet(stones):
    """The vehicle camera of a push cell sits inside the seabed slab: PyBullet's rays pass out of it."""
    for w in stones:
        target = w.world.position()
        start = np.r_[target[:2] - 0.3, w.seabed_z - 0.005]  # 5 mm under the seabed's top
        up = start + np.array([0.0, 0.0, 0.5])
        (inside,) = w.client.rayTestBatch([start.tolist()], [up.tolist()])
        assert inside[0] == -1, (type(w).__name__, inside)  # the seabed it starts in is not met
        (toward,) = w.client.rayTestBatch([start.tolist()], [(target + 0.3 * (target - start)).tolist()])
        assert toward[0] == w.world.target_id, (type(w).__name__, toward)
        above = np.r_[start[:2], w.seabed_z + 0.2]
        (down,) = w.client.rayTestBatch([above.tolist()], [start.tolist()])
        assert down[0] == w.world.seabed_id  # from outside, the seabed is met


def test_the_scripted_teacher_pushes_the_box_in_the_mujoco_world():
    from scenarios.expert_pick import record_pick

    (demo,) = record_pick("box", "front", 1, 3140, action="push", engine="mujoco")
    assert demo.meta["success"], demo.meta
    assert demo.action == "push"
