"""The V-gripper on the T-bar in both engines: the same contacts, and where the engines' solvers part.

During the turn the tool of a MuJoCo world leaves the V faster per radian than PyBullet's
(``docs/engines.md``, "Why the tool leaves the V"). These tests pin down what is and is not the
same: both engines see the same contact geometry between the V's plates and the bar, and
PyBullet's arm motors, solved by the world's 30 sequential-impulse iterations, give way under a
load in the stretched arm of the turn, where a converged solve (PyBullet's own with more
iterations, or MuJoCo's) holds them.
"""

from __future__ import annotations

import numpy as np
import pytest

import scenarios
from cogskills.geometry import quat_to_matrix
from scenarios._mujoco_client import mujoco_available
from scenarios.sensors import SensorNoise
from scenarios.valve import ValveTurning

needs_mujoco = pytest.mark.skipif(not mujoco_available(), reason="the mujoco package is not installed")

#: the arm in the turn: upper arm and forearm in line (the elbow near zero), raised 0.36 rad
STRETCHED = (0.0, 0.36, -0.01, 0.2)


class _Seated(Exception):
    """Raised by the control hook once the bar presses on both plates of the V."""


def _tool_bar_contacts(world: ValveTurning) -> list[tuple[np.ndarray, np.ndarray, float]]:
    """Touching contacts of the tool with the target bar: (position, normal) in the tool-tip frame, distance."""
    robot = world.robot
    p_tip, r_tip = robot.arm.tip_pose()
    out = []
    for c in world.pb.getContactPoints(robot.body, world.panel, robot.arm.ft_joint, world.valve_joints[world.valve]):
        if c[8] <= 0.0:
            out.append((r_tip.T @ (np.asarray(c[5]) - p_tip), r_tip.T @ np.asarray(c[7]), float(c[8])))
    return sorted(out, key=lambda k: float(k[0][1]))


def _seated_state(seed: int = 0) -> dict[str, object]:
    """The PyBullet teacher's first state in the turn with the bar touching both plates of the V."""
    from scenarios.expert import ValveExpert

    world = ValveTurning(seed, valve=seed % 4, noise=SensorNoise.none())
    state: dict[str, object] = {}

    def hook(robot):
        if world.engaged and not state:
            contacts = _tool_bar_contacts(world)
            if len(contacts) == 2 and contacts[0][0][1] < 0 < contacts[1][0][1]:
                pos, orn = world.pb.getBasePositionAndOrientation(robot.body)
                joints = world.pb.getJointStates(robot.body, robot.arm.joints)
                state.update(pos=pos, orn=orn, q=[s[0] for s in joints], valve=world.valve_angle(), contacts=contacts)
                raise _Seated

    world.robot.add_control_hook(hook)
    try:
        with pytest.raises(_Seated):
            ValveExpert("auto", seed=0).attempt(world, seed)
    finally:
        world.close()
    return state


@needs_mujoco
def test_the_same_state_gives_the_same_contacts_of_the_v_with_the_bar():
    state = _seated_state(0)
    world = scenarios.load("valve_turning", seed=0, engine="mujoco", valve=0, noise=SensorNoise.none())
    try:
        world.pb.resetBasePositionAndOrientation(world.robot.body, state["pos"], state["orn"])
        for j, q in zip(world.robot.arm.joints, state["q"]):
            world.pb.resetJointState(world.robot.body, j, q)
        world.pb.resetJointState(world.panel, world.valve_joints[world.valve], state["valve"])
        mine = _tool_bar_contacts(world)
    finally:
        world.close()
    theirs = state["contacts"]
    # one contact on each plate, at the plates' lower edge, in both engines (the plates are boxes
    # in both: nothing is convexified or filled)
    assert len(mine) == len(theirs) == 2
    for (p_m, n_m, d_m), (p_p, n_p, d_p) in zip(mine, theirs):
        np.testing.assert_allclose(p_m, p_p, atol=2e-4)  # m
        np.testing.assert_allclose(n_m, n_p, atol=0.01)
        assert d_m == pytest.approx(d_p, abs=5e-5)  # penetration, m (about 0.01 mm in both)


def _motor_give(world, iterations: int | None = None, torque: float = 8.0) -> np.ndarray:
    """Joint motion (4,) in 1 s of the stretched arm's motors held at zero velocity, ``torque`` N m on
    the elevation link about its axis (no gravity, the vehicle at rest)."""
    pb, robot = world.pb, world.robot
    if iterations is not None:
        pb.setPhysicsEngineParameter(numSolverIterations=iterations)
    pb.setGravity(0.0, 0.0, 0.0)
    for j, q in zip(robot.arm.joints, STRETCHED):
        pb.resetJointState(robot.body, j, q, 0.0)
    pb.resetBasePositionAndOrientation(robot.body, [-2.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0])
    pb.resetBaseVelocity(robot.body, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])
    pb.setJointMotorControlArray(
        robot.body, robot.arm.joints, 0, targetVelocities=[0.0] * 4, forces=[pb.motor_force(robot.arm.max_torque)] * 4
    )
    q0 = np.array(robot.arm.joint_state()[0])
    elevation = robot.arm.joints[1]
    axis = np.asarray(pb.getJointInfo(robot.body, elevation)[13], float)
    for _ in range(int(round(1.0 / pb.step_duration))):
        rot = quat_to_matrix(pb.getLinkState(robot.body, elevation)[1])
        pb.applyExternalTorque(robot.body, elevation, (torque * rot @ axis).tolist(), 2)
        pb.step()
    return np.array(robot.arm.joint_state()[0]) - q0


@needs_mujoco
def test_pybullets_arm_motors_give_way_under_load_where_a_converged_solve_holds_them():
    noise = SensorNoise.none()
    pb = ValveTurning(0, noise=noise)
    pb_converged = ValveTurning(0, noise=noise)
    mj = scenarios.load("valve_turning", seed=0, engine="mujoco", noise=noise)
    try:
        give_pb = _motor_give(pb)
        give_converged = _motor_give(pb_converged, iterations=300)
        give_mj = _motor_give(mj)
    finally:
        pb.close()
        pb_converged.close()
        mj.close()
    # measured: PyBullet (30 iterations) 0.023 rad of elevation in 1 s under 8 N m (2.8 mrad/s per
    # N m, the motor behaves as a damper of about 350 N m s/rad); with 300 iterations 0.0007 rad on
    # the elbow and none on the elevation; MuJoCo 0.0001 rad
    assert give_pb[1] > 0.015
    assert np.max(np.abs(give_converged)) < 0.002
    assert np.max(np.abs(give_mj)) < 0.002
