"""Arm kinematics against oracles: finite differences and PyBullet's own forward kinematics."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from scenarios._urdf import TOOLS, iauv_urdf, panel_urdf, urdf_path
from scenarios.arm import tip_in_vehicle
from scenarios.iauv import IAUV
from scenarios.sensors import SensorNoise
from scenarios.vehicle import euler_from_matrix, quat_to_matrix


@pytest.fixture(scope="module")
def robots():
    out = {tool: IAUV(tool=tool, noise=SensorNoise.none(), start_pose=(1.0, -2.0, 0.5, 0.7)) for tool in TOOLS}
    yield out
    for r in out.values():
        r.close()


def test_shipped_urdf_files_equal_the_generator():
    for tool in TOOLS:
        assert urdf_path(tool).read_text() == iauv_urdf(tool)
    assert urdf_path("panel").read_text() == panel_urdf()


joint_angles = st.tuples(st.floats(-1.0, 1.0), st.floats(-0.6, 1.2), st.floats(-1.6, 1.1), st.floats(-3.0, 3.0))


@settings(max_examples=15)
@given(q=joint_angles, tool=st.sampled_from(TOOLS))
def test_forward_kinematics_matches_pybullet(robots, q, tool):
    r = robots[tool]
    r.arm.reset(q)
    p, rot = r.arm.tip_pose()
    pos, orn = r.pb.getBasePositionAndOrientation(r.body)
    rb = quat_to_matrix(orn)
    pv, rv = tip_in_vehicle(q, tool)
    np.testing.assert_allclose(rb.T @ (p - np.asarray(pos)), pv, atol=1e-5)
    np.testing.assert_allclose(rb.T @ rot, rv, atol=1e-5)


@settings(max_examples=15)
@given(q=joint_angles)
def test_world_jacobian_matches_finite_differences(robots, q):
    r = robots["vgripper_ft"]
    r.arm.reset(q)
    jl, ja = r.arm.jacobian(np.asarray(q))
    eps = 1e-3  # PyBullet link poses carry float32-level rounding: keep eps well above it
    for i in range(4):
        qp, qm = np.array(q, float), np.array(q, float)
        qp[i] += eps
        qm[i] -= eps
        r.arm.reset(qp)
        pp, rp = r.arm.tip_pose()
        r.arm.reset(qm)
        pm, rm = r.arm.tip_pose()
        np.testing.assert_allclose((pp - pm) / (2 * eps), jl[:, i], atol=2e-3)
        # angular column: the axis of the rotation rp rm^T
        d = rp @ rm.T
        w = np.array([d[2, 1] - d[1, 2], d[0, 2] - d[2, 0], d[1, 0] - d[0, 1]]) / 2 / (2 * eps)
        np.testing.assert_allclose(w, ja[:, i], atol=2e-3)


def test_euler_round_trip():
    import pybullet

    for rpy in ([0.1, -0.2, 0.3], [-1.0, 0.5, 2.5], [0.0, 0.0, -3.0]):
        m = quat_to_matrix(pybullet.getQuaternionFromEuler(rpy))
        np.testing.assert_allclose(euler_from_matrix(m), rpy, atol=1e-9)


def test_end_effector_velocity_control_tracks_and_compensates_vehicle():
    with IAUV(noise=SensorNoise.none()) as r:
        p0 = r.sense().ee_pose[:3]
        r.command_end_effector([0.0, 0.02, 0.02, 0.0])
        p1 = r.advance(2.0).ee_pose[:3]
        np.testing.assert_allclose(p1 - p0, [0.0, 0.04, 0.04], atol=0.01)
        # the vehicle moves; the commanded (zero) tip velocity holds the tip in the world
        r.command_end_effector([0.0, 0.0, 0.0, 0.0])
        r.command_vehicle([0.08, 0.05, 0.0, 0.0])
        obs = r.advance(3.0)
        moved = np.linalg.norm(obs.vehicle_pose[:2])
        assert moved > 0.15
        # a 10 Hz loop lags the hull's accelerations a little: < 20 % of the motion
        assert np.linalg.norm(obs.ee_pose[:3] - p1) < 0.2 * moved


def test_hold_vehicle_keeps_the_hull_fixed():
    with IAUV(tool="jaw", hold_vehicle=True, noise=SensorNoise.none(), start_pose=(0, 0, 1.0, 0.3)) as r:
        r.command_vehicle([0.3, 0.3, 0.0, 0.2])
        r.command_end_effector([0.02, 0.0, -0.02, 0.0])
        r.command_gripper(True)
        obs = r.advance(3.0)
        np.testing.assert_allclose(obs.vehicle_pose[:3], [0, 0, 1.0], atol=1e-6)
        assert obs.joint_positions.shape == (5,)  # four joints and the jaw opening
        assert obs.joint_positions[4] < 0.03  # the jaw closed


def test_the_robot_describes_itself_with_its_shipped_urdf(robots):
    """The Described capability: the URDF the world loaded, and the links and joints of the observation."""
    from cogskills.execution import Described

    for tool, r in robots.items():
        assert isinstance(r, Described)
        d = r.robot_description
        assert d.urdf == urdf_path(tool).read_text() and d.name == urdf_path(tool).name
        names = [r.pb.getJointInfo(r.body, j)[1].decode() for j in r.arm.joints]
        assert list(d.joint_names) == names == ["slew", "elevation", "elbow", "roll"]
        links = {r.pb.getJointInfo(r.body, j)[12].decode() for j in range(r.pb.getNumJoints(r.body))}
        assert d.base_link == r.pb.getBodyInfo(r.body)[0].decode() == "vehicle"
        assert {d.tool_link, d.wrench_link} <= links
        assert r.pb.getJointInfo(r.body, r.arm.tip_link)[12].decode() == d.tool_link
        assert r.pb.getJointInfo(r.body, r.arm.ft_joint)[12].decode() == d.wrench_link
