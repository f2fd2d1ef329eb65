"""Closed forms of the pick layout against PyBullet, and the phase labelling as a property."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from scenarios.expert_pick import MANIPULATION_DISTANCE, REACH_DISTANCE, phases_from_distance
from scenarios.pick import CONTACT_HEIGHT, PUSH_CLEARANCE, PickTask, arm_tip, push_contact_offset


@pytest.fixture(scope="module")
def task():
    with PickTask(0, object="box", grasp="top") as t:
        yield t


def test_arm_tip_matches_pybullet_forward_kinematics(task, rng):
    """Oracle: PyBullet's link state of the tool tip for random joint angles."""
    robot = task.robot
    arm = robot.arm
    x, y, z, yaw = robot.start_pose
    assert yaw == 0.0
    for _ in range(25):
        q = rng.uniform(arm.lower * 0.9, arm.upper * 0.9)
        for j, v in zip(arm.joints, q):
            task.client.resetJointState(robot.body, j, float(v), 0.0)
        tip, _ = arm.tip_pose()
        want = arm_tip(q[0], q[1], q[1] + q[2]) + np.array([x, y, z])
        np.testing.assert_allclose(tip, want, atol=1e-6)


@pytest.mark.parametrize("grasp", ["top", "front", "lateral"])
def test_layout_puts_the_grasp_point_at_the_nominal_tip(grasp):
    with PickTask(2, object="stone", grasp=grasp) as t:
        gp = t.grasp_point_world()
        veh = np.array(t.robot.start_pose[:3])
        # the grasp point is where the arm meets it in the asked configuration (± jitter);
        # the configuration is the grasp's nominal one changed by the seeded layout
        from scenarios.pick import _GRASP_CONFIG, ELEVATION_SPREAD, LATERAL_SLEW, SLEW_SPREAD

        e, p = _GRASP_CONFIG[grasp]
        slew = t.side * LATERAL_SLEW if grasp == "lateral" else 0.0
        s_, e_, p_ = t.arm_config
        assert abs(s_ - slew) <= SLEW_SPREAD and abs(e_ - e) <= ELEVATION_SPREAD and p_ == p
        nominal = arm_tip(*t.arm_config) + veh
        assert np.linalg.norm(gp[:2] - nominal[:2]) < 0.045
        assert abs(gp[2] - nominal[2]) < 0.01


@given(st.lists(st.one_of(st.floats(0.0, 2.0), st.just(float("nan"))), min_size=1, max_size=60))
def test_phases_are_monotone_and_follow_the_thresholds(d):
    ph = phases_from_distance(d)
    order = {"approach": 0, "reach": 1, "manipulation": 2}
    idx = np.array([order[p] for p in ph])
    assert np.all(np.diff(idx) >= 0)
    arr = np.where(np.isnan(d), np.inf, d)
    raw = np.where(arr > REACH_DISTANCE, 0, np.where(arr > MANIPULATION_DISTANCE, 1, 2))
    # the label is the furthest phase reached so far, never less than the sample's own
    np.testing.assert_array_equal(idx, np.maximum.accumulate(raw))
    assert np.all(idx >= raw)


def test_the_detector_is_given_the_object_not_the_grasp_point():
    with PickTask(4, object="box", grasp="top") as t:
        pos, _ = t.robot.target_pose_true()
        np.testing.assert_allclose(pos, t.world.position(), atol=1e-9)
        assert np.linalg.norm(t.grasp_point_world() - pos) > 0.01


def test_layouts_give_nothing_away_through_the_vehicle_depth():
    """The vehicle's depth ranges of the cells overlap: it does not tell object or grasp apart."""
    from scenarios.pick import SEABED_DEPTH_SPREAD

    depth: dict[tuple[str, str], list[float]] = {}
    height: dict[tuple[str, str], list[float]] = {}
    for obj in ("box", "vessel"):
        for grasp in ("top", "lateral"):
            for seed in range(4):
                with PickTask(seed, object=obj, grasp=grasp) as t:
                    depth.setdefault((obj, grasp), []).append(float(t.robot.start_pose[2]))
                    height.setdefault((obj, grasp), []).append(float(t.robot.start_pose[2] - t.seabed_z))
                    assert abs(t.seabed_z) <= SEABED_DEPTH_SPREAD
                    assert t.vehicle_z - t.seabed_z == pytest.approx(t.robot.start_pose[2] - t.seabed_z)
    lo = max(min(v) for v in depth.values())
    hi = min(max(v) for v in depth.values())
    assert lo < hi, f"the cells' vehicle depths do not overlap: {depth}"
    # the height over the seabed is the grasp's (the standoff is not seeded yet), the depth is not
    for (obj, grasp), v in height.items():
        assert np.ptp(depth[(obj, grasp)]) > np.ptp(v) + 0.1, (obj, grasp, v)


@given(
    st.floats(-np.pi, np.pi),
    st.floats(-np.pi, np.pi),
    st.tuples(st.floats(0.05, 0.4), st.floats(0.05, 0.4), st.floats(0.05, 0.4)),
)
def test_push_contact_is_on_the_pushed_line_before_the_face(psi, heading, size):
    """Oracle: the footprint's corners.  The contact lies on the line through the centre along
    the push, the clearance before the farthest corner behind the centre, at the contact height."""
    n = np.array([np.cos(heading), np.sin(heading)])
    c = push_contact_offset(n, psi, size)
    sx, sy, sz = size
    rot = np.array([[np.cos(psi), -np.sin(psi)], [np.sin(psi), np.cos(psi)]])
    corners = np.array([[a * sx / 2, b * sy / 2] for a in (-1, 1) for b in (-1, 1)]) @ rot.T
    behind = float(np.max(-(corners @ n)))  # how far the footprint reaches behind the centre
    assert abs(float(c[0] * n[1] - c[1] * n[0])) < 1e-12  # on the pushed line
    assert float(c[:2] @ n) == pytest.approx(-(behind + PUSH_CLEARANCE), abs=1e-12)
    assert c[2] == pytest.approx(CONTACT_HEIGHT - sz / 2)


def test_a_push_grasp_point_follows_the_pushed_line_as_the_object_turns():
    with PickTask(5, object="box", grasp="front", action="push") as t:
        pos, rot = t.robot.target_pose_true()
        g0 = t.grasp_point_world()
        np.testing.assert_allclose(g0, pos + rot @ t.grasp_point, atol=1e-4)  # as laid out (the object settles)
        turn = np.array([[np.cos(0.4), -np.sin(0.4), 0.0], [np.sin(0.4), np.cos(0.4), 0.0], [0.0, 0.0, 1.0]])
        g = t.grasp_point_at(pos, turn @ rot)
        d = np.r_[t.push_direction, 0.0]
        off = g - pos
        assert np.linalg.norm(off[:2] - (off[:2] @ d[:2]) * d[:2]) < 1e-9  # still on the pushed line
        assert np.linalg.norm((rot @ t.grasp_point)[:2] - ((rot @ t.grasp_point)[:2] @ d[:2]) * d[:2]) < 1e-4
