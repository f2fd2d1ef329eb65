"""The executor's target fusion: Kalman oracle, outlier gate, latency compensation, repeats ignored."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cogskills.execution import Detection, Observation, TargetFilter
from cogskills.validation import ValidationError


def _obs(t, pose, stamp=None, new=None, extent=None):
    dets = ()
    if pose is not None:
        ext = None if extent is None else np.asarray(extent, float)
        dets = (
            Detection(t if stamp is None else stamp, np.asarray(pose, float), ext, None, True if new is None else new),
        )
    z = np.zeros(6)
    return Observation(
        time=t,
        vehicle_pose=z,
        vehicle_velocity=z,
        joint_positions=np.zeros(4),
        joint_velocities=np.zeros(4),
        ee_pose=z,
        wrench=z,
        target_pose=None if pose is None else np.asarray(pose, float),
        detections=dets,
    )


def test_static_target_matches_the_mean_of_the_detections():
    """Oracle: with no process noise, the Kalman estimate of a constant is the running mean
    (weighted by the prior of the first detection, which equals one detection)."""
    rng = np.random.default_rng(0)
    truth = np.array([1.0, -0.5, 0.3, 0.2, 0.0, 1.0])
    f = TargetFilter(position_std=0.02, accel_std=0.0, angle_std=0.05, angle_rate_std=0.0)
    zs = []
    for k in range(40):
        z = truth + np.r_[rng.normal(0, 0.02, 3), rng.normal(0, 0.05, 3)]
        zs.append(z)
        f.update(_obs(0.2 * k, z, stamp=0.2 * k, new=True))
    zs = np.array(zs)
    np.testing.assert_allclose(f.angles, zs[:, 3:].mean(axis=0), atol=1e-9)
    # the velocity prior (0.05 m/s) lets a constant-velocity fit through: close to the mean
    assert np.linalg.norm(f.pos - zs[:, :3].mean(axis=0)) < 0.01
    assert np.linalg.norm(f.pos - truth[:3]) < 0.015
    assert f.n_fused == 40 and f.n_rejected == 0


def test_outliers_are_gated_and_a_moved_target_is_taken_after_three():
    f = TargetFilter(position_std=0.01)
    base = np.array([0.5, 0.0, 0.0, 0.0, 0.0, 0.0])
    for k in range(10):
        f.update(_obs(0.2 * k, base, stamp=0.2 * k, new=True))
    # one gross outlier (0.5 m off) is rejected: the estimate does not move
    assert not f.update(_obs(2.0, base + [0.5, 0, 0, 1.0, 0, 0], stamp=2.0, new=True))
    assert f.n_rejected == 1 and np.linalg.norm(f.pos - base[:3]) < 1e-3
    assert f.last_seen == pytest.approx(1.8)
    # the next good detection is fused again
    assert f.update(_obs(2.2, base, stamp=2.2, new=True))
    # a target that really jumped: after reinit_after rejections the filter restarts on it
    moved = base + [0.4, 0, 0, 0, 0, 0]
    res = [f.update(_obs(2.4 + 0.2 * k, moved, stamp=2.4 + 0.2 * k, new=True)) for k in range(3)]
    assert res == [False, False, True]
    np.testing.assert_allclose(f.pos, moved[:3], atol=1e-9)


def test_repeated_and_stale_detections_are_ignored():
    f = TargetFilter()
    p = np.array([1.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    assert f.update(_obs(0.3, p, stamp=0.1, new=True))
    # the same detection repeated between detections is not fused again
    assert not f.update(_obs(0.4, p + 0.01, stamp=0.1, new=False))
    # an older capture than the state's is not fused either
    assert not f.update(_obs(0.5, p + 0.01, stamp=0.05, new=True))
    assert f.n_fused == 1
    # no detection at all: nothing changes, the estimate is kept
    assert not f.update(_obs(0.6, None))
    np.testing.assert_allclose(f.pos, p[:3])
    assert f.last_seen == 0.1


def test_latency_is_compensated_for_a_moving_target():
    """A target moving at 0.06 m/s, each detection arriving 0.3 s after its capture: the
    estimate is predicted to the present, not left one latency behind."""
    v = np.array([0.06, 0.0, 0.0])
    f = TargetFilter(position_std=0.002, accel_std=0.05)
    lat = 0.3
    for k in range(60):
        t = 0.1 * k
        stamp = t - lat
        if stamp < 0:
            continue
        z = np.r_[v * stamp, 0.0, 0.0, 0.0]
        f.update(_obs(t, z, stamp=stamp, new=True))
    now = 0.1 * 59
    assert np.linalg.norm(f.pos - v * now) < 0.003  # where it is now
    assert np.linalg.norm(f.velocity - v) < 0.005
    assert np.linalg.norm(v * (now - lat) - v * now) > 0.015  # what "no compensation" would be off by


def test_a_robot_without_stamps_has_every_finite_pose_taken_as_new():
    f = TargetFilter()
    for k in range(5):
        assert f.update(_obs(0.1 * (k + 1), [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]))
    assert f.n_fused == 5 and f.last_seen == pytest.approx(0.5)
    assert not f.update(_obs(0.6, [np.nan] * 6))


@settings(max_examples=40, deadline=None)
@given(st.floats(-3.0, 3.0), st.floats(-math.pi, math.pi), st.floats(-0.3, 0.3))
def test_angles_fuse_across_the_wrap(yaw0, yaw_ref, delta):
    """Property: detections either side of ±pi fuse to an angle near them, never near 0 by averaging."""
    f = TargetFilter(angle_rate_std=0.0)
    for k, d in enumerate((delta, -delta, delta, -delta)):
        z = np.r_[0.0, 0.0, 0.0, 0.0, 0.0, math.remainder(yaw_ref + d, 2 * math.pi)]
        f.update(_obs(0.1 * (k + 1), z))
    err = math.remainder(float(f.angles[2]) - yaw_ref, 2 * math.pi)
    assert abs(err) <= abs(delta) + 1e-9
    assert -math.pi <= float(f.angles[2]) <= math.pi


@pytest.mark.parametrize(
    "kw", [{"position_std": 0.0}, {"accel_std": -1.0}, {"gate": float("nan")}, {"reinit_after": 0}, {"angle_std": "x"}]
)
def test_bad_parameters_are_refused_by_name(kw):
    with pytest.raises(ValidationError, match=next(iter(kw))):
        TargetFilter(**kw)


def _held(t, ee, pose=None):
    """An observation with the tool at ``ee`` (x, y, z, roll, pitch, yaw) and maybe a detection."""
    o = _obs(t, pose, stamp=t if pose is not None else None, new=pose is not None)
    return Observation(**{**o.__dict__, "ee_pose": np.asarray(ee, float)})


@settings(max_examples=40, deadline=None)
@given(st.floats(-2, 2), st.floats(-2, 2), st.floats(-math.pi, math.pi), st.floats(-math.pi, math.pi), st.floats(-1, 1))
def test_a_carried_target_moves_with_the_tool(dx, dy, yaw0, yaw1, dz):
    f = TargetFilter()
    target = np.array([1.0, 0.5, -0.2, 0.0, 0.0, 0.3])
    ee0 = np.array([0.9, 0.45, -0.1, 0.0, 0.0, yaw0])
    f.update(_held(0.0, ee0, target))
    f.carry(_held(0.0, ee0))
    assert f.carried
    ee1 = np.array([0.9 + dx, 0.45 + dy, -0.1 + dz, 0.0, 0.0, yaw1])
    # a detection of where the object was is set aside: the tool hides it and holds it
    f.update(_held(1.0, ee1, target))
    # oracle: the tool-to-target offset, fixed in the tool's heading frame
    c0, s0, c1, s1 = math.cos(yaw0), math.sin(yaw0), math.cos(yaw1), math.sin(yaw1)
    r0 = np.array([[c0, -s0, 0], [s0, c0, 0], [0, 0, 1]])
    r1 = np.array([[c1, -s1, 0], [s1, c1, 0], [0, 0, 1]])
    want = ee1[:3] + r1 @ r0.T @ (target[:3] - ee0[:3])
    np.testing.assert_allclose(f.pos, want, atol=1e-9)
    dyaw = math.atan2(math.sin(f.angles[2] - (0.3 + yaw1 - yaw0)), math.cos(f.angles[2] - (0.3 + yaw1 - yaw0)))
    assert abs(dyaw) < 1e-9
    # released, the next detection is fused again from the carried estimate
    f.release()
    assert not f.carried
    moved = np.r_[want + np.array([0.01, 0.0, 0.0]), target[3:]]
    assert f.update(_held(2.0, ee1, moved))
    assert np.linalg.norm(f.pos - moved[:3]) < 0.011


def test_carry_needs_a_detection_first():
    with pytest.raises(ValidationError, match="carry needs a fused detection"):
        TargetFilter().carry(_held(0.0, np.zeros(6)))


def test_the_extent_is_the_mean_of_the_accepted_detections_of_the_track():
    """Oracle: the arithmetic mean of the extents fused; a gated outlier's is left out, and a
    restart (a new track) starts a new mean."""
    rng = np.random.default_rng(3)
    f = TargetFilter(position_std=0.01)
    assert f.extent is None
    base = np.array([0.5, 0.0, 0.0, 0.0, 0.0, 0.0])
    sizes = []
    for k in range(12):
        e = np.array([0.09, 0.18]) + rng.normal(0, 0.005, 2)
        sizes.append(e)
        f.update(_obs(0.2 * k, base, stamp=0.2 * k, new=True, extent=e))
    np.testing.assert_allclose(f.extent, np.mean(sizes, axis=0), atol=1e-12)
    # an outlier 0.5 m off with a wrong size is gated: neither enters
    f.update(_obs(2.4, base + [0.5, 0, 0, 0, 0, 0], stamp=2.4, new=True, extent=[0.3, 0.4]))
    np.testing.assert_allclose(f.extent, np.mean(sizes, axis=0), atol=1e-12)
    # a detection without a size leaves the mean as it is
    f.update(_obs(2.6, base, stamp=2.6, new=True))
    np.testing.assert_allclose(f.extent, np.mean(sizes, axis=0), atol=1e-12)
    # the target moved for good: after the restart the mean is the new track's alone
    moved = base + [0.5, 0, 0, 0, 0, 0]
    for k in range(3):
        f.update(_obs(2.8 + 0.2 * k, moved, stamp=2.8 + 0.2 * k, new=True, extent=[0.05, 0.11]))
    assert f.pos[0] == pytest.approx(1.0, abs=1e-6)
    np.testing.assert_allclose(f.extent, [0.05, 0.11], atol=1e-12)
    f.reset()
    assert f.extent is None


def test_seen_pos_is_the_estimate_at_the_newest_detection_not_predicted_on():
    """Closed form of the constant-velocity prediction: ``pos = seen_pos + velocity (t - stamp)``;
    while the target is hidden ``seen_pos`` stays where it was last seen and ``pos`` moves on."""
    v = np.array([0.03, -0.02, 0.0])
    f = TargetFilter(position_std=0.002, accel_std=0.05)
    assert f.seen_pos is None
    for k in range(40):
        t = 0.1 * k
        f.update(_obs(t, np.r_[v * t, 0.0, 0.0, 0.0], stamp=t, new=True))
    seen = f.seen_pos.copy()
    stamp = f.last_seen
    for k in range(40, 60):  # hidden: no detection for 2 s
        t = 0.1 * k
        f.update(_obs(t, None))
        np.testing.assert_allclose(f.seen_pos, seen)
        np.testing.assert_allclose(f.pos, seen + f.velocity * (t - stamp), atol=1e-12)
    assert np.linalg.norm(f.pos - seen) > 0.05


def test_rest_stops_a_hidden_target_where_it_was_last_seen():
    """A pushed object let go: ``rest`` zeroes the velocity, so the hidden estimate stays at the
    last sighting instead of moving on at the speed it was pushed; a later detection is fused
    (within the gate) and the estimate moves toward it; before the first detection and while
    carried it does nothing."""
    f = TargetFilter(position_std=0.002, accel_std=0.05)
    f.rest()  # nothing to stop yet
    assert f.pos is None
    v = np.array([0.04, 0.0, 0.0])
    for k in range(30):
        t = 0.1 * k
        f.update(_obs(t, np.r_[v * t, 0.0, 0.0, 0.0], stamp=t, new=True))
    seen = f.seen_pos.copy()
    f.rest()
    np.testing.assert_allclose(f.pos, seen)
    np.testing.assert_allclose(f.velocity, 0.0)
    for k in range(30, 50):  # hidden for 2 s: the estimate does not move
        f.update(_obs(0.1 * k, None))
        np.testing.assert_allclose(f.pos, seen, atol=1e-12)
    here = seen + [0.01, 0.0, 0.0]
    assert f.update(_obs(5.0, np.r_[here, 0.0, 0.0, 0.0], stamp=5.0, new=True))
    assert seen[0] < f.pos[0] <= here[0] + 1e-9
    f.carry(_obs(5.1, np.r_[here, 0.0, 0.0, 0.0]))
    before = f.pos.copy()
    f.rest()  # carried: the tool moves it, nothing to stop
    np.testing.assert_allclose(f.pos, before)
