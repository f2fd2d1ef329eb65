"""The pick skill's learned path in its start-goal frame, and the lift's learned roll."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cogskills.execution import ExecutorConfig
from cogskills.tasks.pick.skill import FRAME_MIN, ROLL_GAIN, ROLL_RATE, PickSkill

N = 201
DURATION = 3.0
GRASP = np.array([0.6, 0.1, -0.4])


def _path(scale=1.0):
    """A learned path (N, 3) relative to the grasp point: down and in along a bent curve,
    ending 4 cm above the grasp point (as the demonstrated reaches do)."""
    s = np.linspace(0.0, 1.0, N)[:, None]
    b = s**3 * (10 - 15 * s + 6 * s * s)
    start, end = np.array([0.3, 0.0, 0.45]), np.array([0.01, 0.0, 0.04])
    bend = np.array([0.0, 0.08, 0.0]) * np.sin(math.pi * s)  # a detour across the start-goal line
    return scale * (start + (end - start) * b + bend)


def _skill(phase, p0, ref=None, side=1.0):
    sk = PickSkill(ExecutorConfig(dt=0.05))
    sk.ref = _path() if ref is None else ref
    sk.duration = DURATION
    sk.grasp_target = GRASP.copy()
    sk.mirror = np.array([1.0, side, 1.0])
    sk.p0 = np.asarray(p0, float)
    sk.phase = phase
    return sk


def _start(sk):
    """Where the demonstrations started, placed on the grasp point."""
    return sk.grasp_target + sk.mirror * sk.ref[0]


_offsets = st.tuples(*[st.floats(-0.15, 0.15)] * 3)


@settings(max_examples=40, deadline=None)
@given(_offsets, st.sampled_from(["approach", "reach", "manipulation"]), st.sampled_from([1.0, -1.0]))
def test_the_path_starts_on_the_tip_and_ends_on_its_goal(off, phase, side):
    sk = _skill(phase, np.zeros(3), side=side)
    sk.p0 = _start(sk) + np.asarray(off)
    p_start = sk._ref_parts(0.0)[0]
    p_end = sk._ref_parts(DURATION)[0]
    np.testing.assert_allclose(p_start, sk.p0, atol=1e-12)
    # the reach ends on the grasp point itself; the other phases where the learned path ends
    goal = GRASP if phase == "reach" else GRASP + sk.mirror * sk.ref[-1]
    np.testing.assert_allclose(p_end, goal, atol=1e-12)


@settings(max_examples=40, deadline=None)
@given(_offsets, st.floats(0.02, 0.97), st.sampled_from([1.0, -1.0]))
def test_the_paths_velocity_is_the_models_and_the_start_goal_adaptation(off, s, side):
    sk = _skill("approach", np.zeros(3), side=side)
    sk.p0 = _start(sk) + np.asarray(off)
    # inside one sample interval of the path, where the played path is linear in time
    i = int(s * (N - 1))
    t0 = (i + 0.25) / (N - 1) * DURATION
    h = 0.25 / (N - 1) * DURATION
    p, v_model, v_coupling, v_blend = sk._ref_parts(t0)
    dp = (sk._ref_parts(t0 + h)[0] - p) / h
    np.testing.assert_allclose(v_model + v_coupling, dp, atol=1e-9)
    np.testing.assert_array_equal(v_blend, np.zeros(3))
    # the model's part is the learned path's own velocity, wherever the tip started
    want = sk.mirror * (sk.ref[i + 1] - sk.ref[i]) * (N - 1) / DURATION
    np.testing.assert_allclose(v_model, want, atol=1e-12)


def test_a_tip_where_the_demonstrations_started_plays_the_learned_path():
    sk = _skill("approach", np.zeros(3), side=-1.0)
    sk.p0 = _start(sk)
    for tp in np.linspace(0.0, DURATION, 17):
        p, _, v_coupling, _ = sk._ref_parts(float(tp))
        s = tp / DURATION
        want = GRASP + sk.mirror * np.array([np.interp(s * (N - 1), np.arange(N), sk.ref[:, k]) for k in range(3)])
        np.testing.assert_allclose(p, want, atol=1e-12)
        np.testing.assert_allclose(v_coupling, 0.0, atol=1e-12)


def test_the_start_offset_rides_on_the_paths_progress():
    """The adaptation moves only while the learned path does: at a still stretch it is still."""
    ref = _path()
    ref[80:120] = ref[80]  # the demonstrations paused here
    sk = _skill("approach", np.zeros(3), ref=ref)
    sk.p0 = _start(sk) + np.array([0.1, -0.05, 0.08])
    _, v_model, v_coupling, _ = sk._ref_parts(100.3 / (N - 1) * DURATION)
    assert np.all(v_model == 0.0) and np.all(v_coupling == 0.0)
    _, v_model, v_coupling, _ = sk._ref_parts(40.3 / (N - 1) * DURATION)
    assert np.linalg.norm(v_model) > 0.05 and np.linalg.norm(v_coupling) > 0.01
    # directions across the demonstrated start-goal line keep the learned detour as it was
    sk.p0 = _start(sk)
    base = sk._ref_parts(1.5)[0]
    d = sk.mirror * (ref[0] - ref[-1])
    sk.p0 = _start(sk) + 0.1 * d / np.linalg.norm(d)  # further out along that line only
    moved = sk._ref_parts(1.5)[0] - base
    across = np.cross(d, moved)
    assert np.linalg.norm(across) < 1e-9 * np.linalg.norm(d)


def test_a_path_without_extent_falls_back_to_the_hand_written_blend():
    ref = np.repeat(np.array([[0.0, 0.0, 0.5 * FRAME_MIN]]), N, axis=0)
    ref[:, 0] += np.linspace(0.0, 0.5 * FRAME_MIN, N)
    sk = _skill("approach", GRASP + np.array([0.1, 0.0, 0.1]), ref=ref)
    p0, _, v_coupling, v_blend = sk._ref_parts(0.0)
    np.testing.assert_allclose(p0, sk.p0, atol=1e-12)
    _, _, v_coupling, v_blend = sk._ref_parts(1.5)
    assert np.all(v_coupling == 0.0) and np.linalg.norm(v_blend) > 0.01


# --------------------------------------------------------------------------- the lift's roll
def _ctx(joint, target_yaw):
    # the tool's x axis vertical (pitched down): its roll turns the jaw about the vertical
    ee_pose = np.array([0.0, 0.0, 0.0, 0.0, math.pi / 2, 0.0])
    obs = SimpleNamespace(joint_positions=np.array([0.0, 0.0, 0.0, joint]), ee_pose=ee_pose)
    return SimpleNamespace(obs=obs, target=SimpleNamespace(angles=np.array([0.0, 0.0, target_yaw])))


@pytest.mark.parametrize("side", [1.0, -1.0])
def test_the_lift_turns_the_jaw_along_the_learned_roll_from_where_it_is(side):
    sk = _skill("manipulation", GRASP, side=side)
    sk.roll_ref = np.linspace(0.05, 0.35, N)  # the demonstrations turned the jaw 0.3 rad in the lift
    sk.roll0 = 0.2
    rate = side * 0.3 / DURATION
    for yaw in (0.0, 1.0):  # whatever the sensed heading: the jaw holds the object
        got = sk._lift_roll_rate(_ctx(0.2 + rate * 1.5, yaw), 1.5)
        assert set(got) == {"model", "tracking"}
        assert got["model"] == pytest.approx(rate)
        assert got["tracking"] == pytest.approx(0.0, abs=1e-9)
    # behind the learned course: the servo pulls onto it
    got = sk._lift_roll_rate(_ctx(0.2, 0.0), 1.5)
    assert got["tracking"] == pytest.approx(float(np.clip(ROLL_GAIN * rate * 1.5, -ROLL_RATE, ROLL_RATE)))


def test_a_lift_without_the_learned_roll_servoes_across_the_object():
    sk = _skill("manipulation", GRASP)
    sk.roll_ref = None
    got = sk._lift_roll_rate(_ctx(0.0, 0.5), 1.0)
    assert set(got) == {"hand_written"} and abs(got["hand_written"]) > 0.1


def test_the_approachs_roll_start_offset_is_the_couplings():
    sk = _skill("approach", np.zeros(3))
    sk.p0 = _start(sk) + np.array([0.05, 0.0, 0.0])
    sk.roll_ref = np.linspace(0.0, 0.2, N)
    sk.roll0 = -0.3  # far from the learned course's start
    got = sk._pick_roll_rate(_ctx(-0.3, 0.0), 1.5)
    assert set(got) == {"model", "coupling", "tracking"}
    assert got["model"] == pytest.approx(0.2 / DURATION)
    assert abs(got["coupling"]) > 0.05


# --------------------------------------------------------------------------- the path's time scaling
def test_a_start_far_off_stretches_the_path_to_the_speed_limit_and_no_further():
    from cogskills.tasks.pick._path import PlacedPath

    ref, mirror = _path(), np.ones(3)
    learned = float(np.linalg.norm(np.diff(ref, axis=0), axis=1).max()) * (N - 1) / DURATION
    goal = GRASP + ref[-1]
    same = PlacedPath.place(ref, mirror, GRASP + ref[0], goal, DURATION)
    assert same.stretch(0.5 * learned) == 1.0  # as fast as it was learned: played in its time
    near = PlacedPath.place(ref, mirror, GRASP + ref[0] + 0.01, goal, DURATION)
    assert 1.0 < near.stretch(0.5 * learned) < 1.05  # 1 cm off: a little faster than learned
    assert near.stretch(1.1 * learned) == 1.0  # but under the limit
    far = PlacedPath.place(ref, mirror, GRASP + ref[0] + np.array([0.0, 0.5, 0.3]), goal, DURATION)
    k = far.stretch(learned)
    assert k > 1.5
    slow = PlacedPath(far.rel, far.goal, far.offset, far.direction, k * DURATION)
    ts = (np.arange(N - 1) + 0.5) / (N - 1) * slow.duration
    top = max(float(np.linalg.norm(sum(slow.point(t)[1:]))) for t in ts)
    assert top == pytest.approx(learned, rel=1e-9)
    # a limit above the played path's speed leaves it as it is
    assert far.stretch(10.0) == 1.0
