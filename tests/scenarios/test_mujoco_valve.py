"""The valve world on MuJoCo: one description with PyBullet's, the same robot, the registry's engines."""

from __future__ import annotations

import numpy as np
import pytest

import scenarios
from cogskills.validation import ValidationError
from scenarios._mujoco_client import mujoco_available
from scenarios.sensors import SensorNoise
from scenarios.valve import QUARTER_TURN, ValveTurning

needs_mujoco = pytest.mark.skipif(not mujoco_available(), reason="the mujoco package is not installed")


# ------------------------------------------------------------------ registry (no engine needed)
def test_an_unknown_engine_is_refused_naming_the_field():
    with pytest.raises(ValidationError, match="engine") as err:
        scenarios.load("valve_turning", seed=0, engine="bullet")
    assert "pybullet" in str(err.value) and "mujoco" in str(err.value)


def test_a_scenario_without_the_engine_is_refused(monkeypatch):
    scenarios.names()  # the shipped scenarios registered first
    monkeypatch.setitem(scenarios._REGISTRY, ("bullet_only", "pybullet"), lambda seed, **options: None)
    with pytest.raises(ValidationError, match="engine: scenario 'bullet_only' has no 'mujoco' world"):
        scenarios.load("bullet_only", seed=0, engine="mujoco")
    assert scenarios.engines("bullet_only") == ("pybullet",)
    assert scenarios.engines("valve_turning") == ("pybullet", "mujoco")
    assert scenarios.engines("pick") == scenarios.engines("push") == ("pybullet", "mujoco")
    assert scenarios.engines("pick_scene") == scenarios.engines("push_scene") == ("pybullet", "mujoco")
    assert "valve_turning" in scenarios.names() and len(set(scenarios.names())) == len(scenarios.names())


def test_without_the_mujoco_package_the_engine_says_how_to_install_it(monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "mujoco", None)  # an import of it now fails
    assert not mujoco_available()
    with pytest.raises(ValidationError, match=r"pip install 'cogskills\[mujoco\]'"):
        scenarios.load("valve_turning", seed=0, engine="mujoco")


def test_register_refuses_an_unknown_engine():
    with pytest.raises(ValidationError, match="engine"):
        scenarios.register("x", engine="ode")


# ------------------------------------------------------------------ the MuJoCo world
@pytest.fixture(scope="module")
def worlds():
    if not mujoco_available():
        pytest.skip("the mujoco package is not installed")
    noise = SensorNoise.none()
    mj = scenarios.load("valve_turning", seed=4, engine="mujoco", noise=noise)
    pb = ValveTurning(seed=4, noise=noise)
    yield mj, pb
    mj.close()
    pb.close()


@needs_mujoco
def test_the_default_engine_is_pybullet_and_the_mujoco_world_is_a_valve_world():
    from scenarios.mujoco_valve import MujocoValveTurning

    w = scenarios.load("valve_turning", seed=1, engine="mujoco")
    try:
        assert isinstance(w, MujocoValveTurning) and isinstance(w, ValveTurning)
        assert w.engine == "mujoco" and w.name == "valve_turning"
    finally:
        w.close()
    with pytest.raises(ValidationError, match="gui"):
        scenarios.load("valve_turning", seed=1, engine="mujoco", gui=True)


@needs_mujoco
def test_the_generated_mjcf_compiles_to_the_loaded_model(worlds):
    import mujoco

    mj, _ = worlds
    text = mj.pb.mjcf()
    model = mujoco.MjModel.from_xml_string(text)
    assert model.nbody == mj.pb.model.nbody and model.nv == mj.pb.model.nv
    names = {mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b) for b in range(model.nbody)}
    assert {"b0/panel", "b0/valve1", "b1/vehicle", "b1/tool", "b1/tool_tip"} <= names
    assert model.sensor_type.tolist().count(mujoco.mjtSensor.mjSENS_FORCE) == 2  # ft_sensor, tool_tip_joint


def _boxes_pybullet(world, body, link):
    """(size x, y, z, position x, y, z in the link frame) of each collision box of a link, sorted."""
    com = np.asarray(world.pb.getDynamicsInfo(body, link)[3])
    out = [
        (*shape[3], *(np.asarray(shape[5]) + com))
        for shape in world.pb.getCollisionShapeData(body, link)
        if shape[2] == 3  # pybullet.GEOM_BOX
    ]
    return sorted(tuple(float(v) for v in b) for b in out)


def _boxes_mujoco(world, body, link):
    import mujoco

    m = world.pb.model
    mj_body = world.pb._bodies[body].base if link < 0 else world.pb._bodies[body].links[link]
    geoms = np.flatnonzero(
        (m.geom_bodyid == mj_body) & (m.geom_group == 3) & (m.geom_type == mujoco.mjtGeom.mjGEOM_BOX)
    )
    return sorted(tuple(float(v) for v in (*(2 * m.geom_size[g]), *m.geom_pos[g])) for g in geoms)


@needs_mujoco
def test_masses_joints_and_shapes_equal_the_pybullet_worlds(worlds):
    mj, pb = worlds
    for body_mj, body_pb in ((mj.robot.body, pb.robot.body), (mj.panel, pb.panel)):
        n = pb.pb.getNumJoints(body_pb)
        assert mj.pb.getNumJoints(body_mj) == n
        for link in range(-1, n):
            assert mj.pb.getDynamicsInfo(body_mj, link)[0] == pytest.approx(pb.pb.getDynamicsInfo(body_pb, link)[0])
        for j in range(n):
            a, b = mj.pb.getJointInfo(body_mj, j), pb.pb.getJointInfo(body_pb, j)
            assert a[1] == b[1] and a[2] == b[2] and a[12] == b[12]  # name, type, child link
            assert a[8:10] == pytest.approx(b[8:10])  # limits
    # the compiled model's masses are the files' (MuJoCo's own body table, not the parsed text)
    robot_mass = sum(pb.pb.getDynamicsInfo(pb.robot.body, k)[0] for k in range(-1, pb.pb.getNumJoints(pb.robot.body)))
    base = mj.pb._bodies[mj.robot.body].base
    assert float(mj.pb.model.body_subtreemass[base]) == pytest.approx(robot_mass)
    assert mj.robot.total_mass == pytest.approx(pb.robot.total_mass)
    # every collision box (the hull, the arm's links, the V's plates, the panel, the bars), from
    # each engine's own shape data: full sizes and positions in the link frame
    for body_mj, body_pb in ((mj.robot.body, pb.robot.body), (mj.panel, pb.panel)):
        for link in range(-1, pb.pb.getNumJoints(body_pb)):
            boxes_m, boxes_p = _boxes_mujoco(mj, body_mj, link), _boxes_pybullet(pb, body_pb, link)
            assert len(boxes_m) == len(boxes_p) >= 1 or (link >= 0 and not boxes_p)
            np.testing.assert_allclose(np.reshape(boxes_m, (-1, 6)), np.reshape(boxes_p, (-1, 6)), atol=1e-6)
    for (bm, lm), (bp, lp) in (((mj.robot.body, -1), (pb.robot.body, -1)), ((mj.panel, 2), (pb.panel, 2))):
        lo_m, hi_m = mj.pb.getAABB(bm, lm)
        lo_p, hi_p = pb.pb.getAABB(bp, lp)
        # PyBullet pads its boxes by a collision margin (a few mm); the shapes are the same
        assert np.asarray(hi_m) - np.asarray(lo_m) == pytest.approx(np.asarray(hi_p) - np.asarray(lo_p), abs=0.01)


@needs_mujoco
def test_the_same_state_gives_the_same_frames_and_wrist_reading(worlds):
    mj, pb = worlds
    mj.reset(4)
    pb.reset(4)
    np.testing.assert_allclose(mj.robot.true_pose(), pb.robot.true_pose(), atol=1e-9)
    p_m, r_m = mj.robot.arm.tip_pose()
    p_p, r_p = pb.robot.arm.tip_pose()
    np.testing.assert_allclose(p_m, p_p, atol=1e-6)
    np.testing.assert_allclose(r_m, r_p, atol=1e-6)
    for k in range(4):
        np.testing.assert_allclose(
            mj.pb.getLinkState(mj.panel, mj.valve_joints[k])[4], pb.pb.getLinkState(pb.panel, pb.valve_joints[k])[4]
        )
    jl_m, ja_m = mj.robot.arm.jacobian(mj.robot.arm.joint_state()[0])
    jl_p, ja_p = pb.robot.arm.jacobian(pb.robot.arm.joint_state()[0])
    np.testing.assert_allclose(jl_m, jl_p, atol=1e-6)
    np.testing.assert_allclose(ja_m, ja_p, atol=1e-6)
    # the F/T sensor's zero (the tool's weight on the wrist at the start pose), same sign and point
    np.testing.assert_allclose(mj.robot.ft.tare, pb.robot.ft.tare, atol=0.02)
    assert np.linalg.norm(mj.robot.ft.tare[:3]) > 0.5  # the tool weighs 0.9 N: the sensor reads it


@needs_mujoco
def test_a_velocity_motor_holds_its_target_as_pybullets(worlds):
    mj, pb = worlds
    out = []
    for w in (mj, pb):
        w.reset(4)
        q0 = w.robot.arm.joint_state()[0]
        w.robot.command_arm([0.05, 0.0, 0.0, 0.1])
        w.advance(2.0)
        out.append(w.robot.arm.joint_state()[0] - q0)
    np.testing.assert_allclose(out[0], [0.1, 0.0, 0.0, 0.2], atol=3e-3)  # gravity does not make the arm sag
    np.testing.assert_allclose(out[0], out[1], atol=3e-3)


def _torque_for(world, tau, seconds=1.0):
    world.reset()
    j = world.valve_joints[world.valve]
    for _ in range(int(seconds / world.pb.step_duration)):
        world.pb.applyExternalTorque(world.panel, j, [tau, 0.0, 0.0], 2)
        world.pb.step()
    return world.valve_angle()


@needs_mujoco
def test_the_valve_turns_under_enough_torque_only(worlds):
    mj, _ = worlds
    assert abs(_torque_for(mj, 0.7 * mj.friction)) < 1e-3
    assert _torque_for(mj, 1.5 * mj.friction) > QUARTER_TURN
    assert mj.valve_angle(0) == pytest.approx(0.0, abs=1e-6)  # the others stay shut
    assert _torque_for(mj, -3.0 * mj.friction) < 0.05  # its limit: it does not turn the wrong way


@needs_mujoco
def test_hull_contact_with_the_panel_is_a_collision(worlds):
    mj, _ = worlds
    mj.reset()
    mj.start_attempt()
    o = mj.valve_origin
    mj.pb.resetBasePositionAndOrientation(mj.robot.body, [o[0] - 0.7, o[1], o[2]], [0, 0, 0, 1])
    assert not mj.collision
    mj.robot.command_vehicle([0.2, 0.0, 0.0, 0.0])
    mj.advance(3.0)
    assert mj.collision and not mj.succeeded()


def _episode(world, seed):
    obs = [world.reset(seed)]
    world.robot.command_vehicle([0.1, 0.02, 0.0, 0.05])
    world.robot.command_end_effector([0.02, 0.0, 0.01, 0.1])
    return obs + [world.advance(0.5) for _ in range(6)]


_FIELDS = ("vehicle_pose", "vehicle_velocity", "joint_positions", "ee_pose", "wrench", "laser", "target_pose")


@needs_mujoco
def test_a_fixed_seed_gives_identical_observations_twice():
    runs = []
    for _ in range(2):
        w = scenarios.load("valve_turning", seed=11, engine="mujoco", current="moderate")
        try:
            runs.append(_episode(w, 11))
        finally:
            w.close()
    for a, b in zip(*runs):
        for f in _FIELDS:
            np.testing.assert_array_equal(getattr(a, f), getattr(b, f))
    assert not np.array_equal(runs[0][0].vehicle_pose, runs[0][-1].vehicle_pose)  # the robot did move


@needs_mujoco
def test_a_reset_does_not_depend_on_the_episodes_before_it():
    fresh = scenarios.load("valve_turning", seed=11, engine="mujoco", current="moderate")
    used = scenarios.load("valve_turning", seed=3, engine="mujoco", current="moderate")
    try:
        used.robot.command_vehicle([0.2, -0.05, 0.02, -0.1])
        used.advance(2.0)
        runs = [_episode(fresh, 11), _episode(used, 11)]
    finally:
        fresh.close()
        used.close()
    for a, b in zip(*runs):
        for f in _FIELDS:
            # equal to round-off (measured: 1e-17 m in the pose, 6e-14 N in the wrench)
            np.testing.assert_allclose(getattr(a, f), getattr(b, f), rtol=0, atol=1e-9)


@needs_mujoco
@pytest.mark.parametrize("seed", [1, 2])
def test_the_scripted_teacher_turns_the_valve_in_the_mujoco_world(seed):
    from scenarios.expert import ValveExpert

    w = scenarios.load("valve_turning", seed=seed, engine="mujoco", valve=seed % 4)
    try:
        demo = ValveExpert("auto", seed=0).attempt(w, seed)
        status = w.status()
    finally:
        w.close()
    assert status["success"], status
    assert status["max_angle"] >= QUARTER_TURN and not status["collision"]
    assert demo.meta["success"]


@needs_mujoco
def test_the_gymnasium_environment_passes_the_engine_to_the_world():
    gym = pytest.importorskip("gymnasium")
    import scenarios.envs  # noqa: F401  (registers the environments)
    from scenarios.mujoco_valve import MujocoValveTurning

    env = gym.make("cogskills/ValveTurning-v0", engine="mujoco")
    try:
        obs, _ = env.reset(seed=5)
        assert isinstance(env.unwrapped.scenario, MujocoValveTurning)
        _, _, terminated, _, info = env.step(env.action_space.sample())
        assert not terminated and not info["success"]
    finally:
        env.close()
