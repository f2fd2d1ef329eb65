"""What the simulated I-AUV senses: encoders, F/T, the detector, and that an Observation holds no truth."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cogskills.geometry import euler_to_matrix
from cogskills.validation import ValidationError
from scenarios._urdf import VALVE_BAR
from scenarios.iauv import IAUV
from scenarios.sensors import ForceTorqueSensor, SensorNoise, quantise
from scenarios.valve import ValveTurning

IDEAL = SensorNoise.ideal()


def _new(obs):
    """The observation reports a new detection."""
    return bool(obs.detections) and obs.detections[-1].new


# ---------------------------------------------------------------- the noise model
def test_ideal_is_privileged_and_none_is_its_alias():
    assert IDEAL.privileged and IDEAL == SensorNoise.none()
    assert IDEAL.dvl_std == IDEAL.target_sigma0 == IDEAL.outlier_rate == IDEAL.detector_latency == 0.0
    assert not SensorNoise().privileged


@pytest.mark.parametrize("field", ["dvl_std", "ft_time_constant", "detector_latency"])
def test_bad_figures_are_refused_naming_the_field(field):
    with pytest.raises(ValidationError, match=f"SensorNoise.{field}"):
        SensorNoise(**{field: -1.0})
    with pytest.raises(ValidationError, match="outlier_rate"):
        SensorNoise(outlier_rate=1.5)


# ---------------------------------------------------------------- encoders
@settings(max_examples=50)
@given(q=st.floats(-3.2, 3.2), bits=st.integers(8, 18))
def test_quantisation_rounds_to_the_nearest_count(q, bits):
    res = 2 * math.pi / 2**bits
    out = float(quantise(np.array([q]), res)[0])
    assert abs(out - q) <= res / 2 + 1e-12
    assert abs(out / res - round(out / res)) < 1e-9


def test_encoder_readings_are_whole_counts_with_the_configured_noise():
    nz = IDEAL.replace(encoder_std=0.002, encoder_resolution=2 * math.pi / 2**12)
    with IAUV(noise=nz, seed=1) as r:
        q_true = r.arm.joint_state()[0]
        reads = np.array([r.sense().joint_positions for _ in range(400)])
    counts = reads / nz.encoder_resolution
    np.testing.assert_allclose(counts, np.round(counts), atol=1e-9)
    # quantisation adds res^2 / 12 to the noise variance
    expected = math.sqrt(nz.encoder_std**2 + nz.encoder_resolution**2 / 12)
    assert reads.std(axis=0).mean() == pytest.approx(expected, rel=0.15)
    assert np.abs(reads.mean(axis=0) - q_true).max() < 4 * expected / math.sqrt(400) + nz.encoder_resolution / 2


# ---------------------------------------------------------------- F/T
def test_ft_low_pass_step_response_is_the_first_order_closed_form():
    tau, dt = 0.05, 0.1 / 6
    ft = ForceTorqueSensor(IDEAL.replace(ft_time_constant=tau), np.random.default_rng(0))
    ft.reset(np.zeros(6))
    u = np.array([5.0, -2.0, 1.0, 0.1, 0.0, -0.3])
    for k in range(1, 30):
        y = ft.update(u, dt)
        np.testing.assert_allclose(y, u * (1.0 - math.exp(-k * dt / tau)), rtol=1e-12)


def test_ft_bias_drifts_as_a_random_walk_and_the_tare_is_removed():
    nz = IDEAL.replace(ft_bias_drift=0.05)
    ends = []
    for s in range(300):
        ft = ForceTorqueSensor(nz, np.random.default_rng(s))
        ft.reset(np.full(6, 3.0))
        for _ in range(100):
            y = ft.update(np.full(6, 3.0), 0.1)
        ends.append(y)
    ends = np.array(ends)
    assert np.abs(ends.mean(axis=0)).max() < 4 * 0.05 * math.sqrt(10.0) / math.sqrt(300)
    assert ends.var(axis=0).mean() == pytest.approx(0.05**2 * 10.0, rel=0.2)


# ---------------------------------------------------------------- the detector
def _valve(noise: SensorNoise, seed: int = 2) -> ValveTurning:
    return ValveTurning(seed=seed, noise=noise)


def _place(w: ValveTurning, x: float, y: float, yaw: float, z: float | None = None) -> None:
    r = w.robot
    o = w.valve_origin
    r.pb.resetBasePositionAndOrientation(
        r.body, [o[0] + x, o[1] + y, o[2] if z is None else z], r.pb.getQuaternionFromEuler([0.0, 0.0, yaw])
    )
    r.pb.resetBaseVelocity(r.body, [0, 0, 0], [0, 0, 0])
    r.controller.reset()
    r.advance(2.0)  # settle, then a fresh navigation fix where the vehicle now is
    r.navigation.initialise(r.true_pose())


def _detections(w: ValveTurning, duration: float):
    r = w.robot
    out = []
    for _ in range(int(round(duration / r.control_dt))):
        obs = r.advance(r.control_dt)
        out.append(obs)
    return out


def test_detector_rate_latency_and_stamps():
    nz = SensorNoise().replace(outlier_rate=0.0)
    with _valve(nz) as w:
        obs = w.robot.reset(2)
        # at the start the camera has been running: the capture one latency ago has arrived
        assert obs.target_pose is not None and obs.detections[-1].new
        assert obs.detections[-1].stamp == pytest.approx(-nz.detector_latency)
        assert not w.robot.sense().detections[-1].new
        seq = _detections(w, 20.0)
    new = [o for o in seq if _new(o)]
    assert len(new) == pytest.approx(nz.detector_rate * 20.0, abs=2)
    for o in new:
        # a detection is reported at the first control period after capture + latency
        lag = o.time - o.detections[-1].stamp
        assert nz.detector_latency - 1e-9 <= lag < nz.detector_latency + w.robot.control_dt + 1e-9
    # between detections the last one is repeated unchanged
    for a, b in zip(seq, seq[1:]):
        if b.target_pose is not None and not b.detections[-1].new:
            np.testing.assert_array_equal(a.target_pose, b.target_pose)
            assert a.detections[-1].stamp == b.detections[-1].stamp


def test_field_of_view_and_range_and_the_timeout():
    nz = SensorNoise().replace(hand_range=0.3)  # the vehicle's camera alone (the hand's is near the tip)
    with _valve(nz) as w:
        _place(w, -1.8, 0.0, 0.0)
        assert any(o.target_pose is not None for o in _detections(w, 1.0))
        # turned away by more than half the field of view: no detection, None after the timeout
        _place(w, -1.8, 0.0, nz.camera_hfov / 2 + 0.25)
        seq = _detections(w, nz.detection_timeout + 1.0)
        assert not any(_new(o) for o in seq[3:])  # after those still in flight
        assert seq[-1].target_pose is None and math.isnan(seq[-1].distance)
        assert not seq[-1].detections
        # beyond the camera's range
        _place(w, -(nz.camera_range + 1.3), 0.0, 0.0)  # the camera is 0.77 m ahead of the centre
        assert not any(_new(o) for o in _detections(w, 2.0)[3:])
        # back in range and in view
        _place(w, -2.5, 0.0, 0.0)
        assert any(_new(o) for o in _detections(w, 1.0))


def test_occlusion_by_another_body():
    with _valve(SensorNoise().replace(hand_range=0.3)) as w:
        _place(w, -2.0, 0.0, 0.0)
        assert any(_new(o) for o in _detections(w, 1.0))
        pb = w.pb
        # a plate between the vehicle's camera and the valve
        mid = w.valve_origin + np.array([-0.5, 0.0, 0.0])
        shape = pb.createCollisionShape(3, halfExtents=[0.01, 0.3, 0.3])  # GEOM_BOX
        pb.createMultiBody(0.0, shape, -1, mid.tolist())
        seq = _detections(w, 2.0)
        assert not any(_new(o) for o in seq[5:])


def test_error_grows_with_range_and_outliers_come_at_their_rate():
    nz = (
        SensorNoise()
        .exact_navigation()
        .replace(
            target_bias_std=0.0,
            outlier_rate=0.1,
            outlier_std=0.5,
            hand_range=0.3,
        )
    )  # the vehicle's camera alone
    with _valve(nz) as w:
        truth = w.robot.target_pose_true()[0]
        res = {}
        for dist in (1.5, 3.5):
            _place(w, -dist, 0.0, 0.0)
            errs = [np.linalg.norm(o.target_pose[:3] - truth) for o in _detections(w, 60.0) if _new(o)]
            res[dist] = np.array(errs)
    for dist, e in res.items():
        out = e > 0.1  # gross errors: the inliers' sigma is a few centimetres at most
        assert out.mean() == pytest.approx(nz.outlier_rate, abs=0.06)
        res[dist] = e[~out]
    mount = np.array([0.77, 0.15, 0.10])  # the vehicle's camera on the bow, to port and up
    for dist, e in res.items():  # |error| of an isotropic Gaussian: RMS = sqrt(3) sigma(alpha, r)
        los = np.array([dist, 0.0, 0.0]) - mount
        r_cam = float(np.linalg.norm(los))
        alpha = math.acos(los[0] / r_cam)  # from the panel's normal
        sigma = nz.target_sigma0 + nz.target_k_angle * alpha + nz.target_k_range * r_cam
        assert np.sqrt(np.mean(e**2)) == pytest.approx(math.sqrt(3) * sigma, rel=0.2)
    assert np.sqrt(np.mean(res[3.5] ** 2)) > 1.2 * np.sqrt(np.mean(res[1.5] ** 2))


def test_extent_error_is_the_configured_law_and_outliers_scale_it():
    """Each measured side is the true bounding box's plus N(0, sigma_e(r)), sigma_e = sigma_e0 +
    k_e r at the vehicle camera's range r; an outlier's is scaled by a log-normal factor."""
    nz = SensorNoise().exact_navigation().replace(outlier_rate=0.2, outlier_std=0.5, hand_range=0.3)
    with _valve(nz) as w:
        truth = w.robot.detector.true_extent()
        _place(w, -2.0, 0.0, 0.0)
        dets = [o for o in _detections(w, 60.0) if _new(o)]
        pose = w.robot.target_pose_true()[0]
    assert truth[0] > 0.0 and truth[1] > 0.0
    far = np.array([np.linalg.norm(o.target_pose[:3] - pose) > 0.1 for o in dets])  # the outliers
    ext = np.array([o.detections[-1].extent for o in dets])
    r_cam = float(np.linalg.norm(np.array([2.0, 0.0, 0.0]) - [0.77, 0.15, 0.10]))
    sigma = nz.extent_sigma0 + nz.extent_k_range * r_cam
    err = ext[~far] - truth
    np.testing.assert_allclose(np.sqrt(np.mean(err**2, axis=0)), sigma, rtol=0.2)
    np.testing.assert_allclose(err.mean(axis=0), 0.0, atol=3 * sigma / math.sqrt(len(err)))
    # log-normal factor with std 0.5: far more spread than the inliers
    assert np.std(np.log(ext[far] / truth), axis=0).min() > 0.3


def test_bar_angle_error_is_consistent_with_the_detection():
    nz = SensorNoise().replace(outlier_rate=0.0)
    with _valve(nz) as w:
        _place(w, -1.5, 0.0, 0.0)
        w.pb.resetJointState(w.panel, w.valve_joints[w.valve], 0.4)
        rolls = np.array([o.target_pose[3] for o in _detections(w, 30.0) if _new(o)])
    err = rolls - 0.4
    sigma = nz.target_sigma0 + nz.target_k_range * 1.5 + nz.target_bias_std * math.sqrt(3)
    bound = 3 * math.sqrt(2) * nz.target_lateral_ratio * sigma / VALVE_BAR[0]
    assert 0.0 < np.sqrt(np.mean(err**2)) < bound


# ---------------------------------------------------------------- no truth in an Observation
def test_observation_holds_estimates_not_truth():
    nz = SensorNoise()
    with ValveTurning(seed=3, current="moderate", noise=nz) as w:
        r = w.robot
        r.command_vehicle(np.array([0.1, 0.0, 0.0, 0.02]))
        errs_ee, errs_nav, nav_err = [], [], []
        for _ in range(300):  # 30 s of motion
            obs = r.advance(r.control_dt)
            p_tip, r_tip = r.arm.tip_pose()
            errs_ee.append(np.linalg.norm(obs.ee_pose[:3] - p_tip))
            errs_nav.append(np.linalg.norm(obs.vehicle_pose[:3] - r.true_pose()[:3]))
            nav_err.append(obs.vehicle_pose[:3] - r.true_pose()[:3])
            if obs.target_pose is not None:
                assert obs.distance == pytest.approx(np.linalg.norm(obs.target_pose[:3] - obs.ee_pose[:3]))
            # the tool pose is FK of the reported encoders composed with the reported navigation
            from scenarios.arm import tip_in_vehicle

            pv, _ = tip_in_vehicle(obs.joint_positions[:4])
            np.testing.assert_allclose(
                obs.ee_pose[:3], obs.vehicle_pose[:3] + euler_to_matrix(obs.vehicle_pose[3:]) @ pv, atol=1e-9
            )
        truth = r.target_pose_true()[0]
        assert obs.target_pose is not None and np.linalg.norm(obs.target_pose[:3] - truth) > 0.0
    errs_ee, errs_nav = np.array(errs_ee), np.array(errs_nav)
    assert errs_ee.min() > 0.0 and errs_nav[-1] > 0.0
    # consistent with the figures: dead reckoning over 30 s and 3 m stays within a few centimetres
    assert errs_nav.max() < 0.1 and errs_ee.max() < 0.12
    # drift grows away from the prior's error (the filter starts a few centimetres off, seeded)
    drift = np.linalg.norm(np.array(nav_err) - nav_err[0], axis=1)
    assert drift[-50:].mean() > drift[:50].mean()


def test_privileged_mode_gives_the_truth():
    with ValveTurning(seed=1, noise=IDEAL) as w:
        r = w.robot
        obs = r.advance(1.0)
        np.testing.assert_allclose(obs.vehicle_pose, r.true_pose(), atol=1e-12)
        p_tip, _ = r.arm.tip_pose()
        np.testing.assert_allclose(obs.ee_pose[:3], p_tip, atol=2e-5)
        np.testing.assert_allclose(obs.target_pose[:3], r.target_pose_true()[0], atol=1e-12)
        np.testing.assert_array_equal(obs.detections[-1].extent, r.detector.true_extent())
