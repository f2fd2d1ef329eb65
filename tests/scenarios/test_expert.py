"""The scripted valve expert: labelled demonstrations, determinism, success campaigns."""

from __future__ import annotations

import numpy as np
import pytest

from cogskills.data import Demonstration
from cogskills.validation import ValidationError
from scenarios.expert import (
    DOF_NAMES,
    ValveExpert,
    choose_strategy,
    phase_from_distance,
    record_valve,
    regime_level,
)


@pytest.fixture(scope="module")
def calm_demos():
    return record_valve(2, current="none", seed=11)


def test_demonstration_is_labelled(calm_demos):
    d = calm_demos[0]
    assert isinstance(d, Demonstration)
    assert (d.action, d.object, d.grasp) == ("valve-turn", "valve", "front")
    assert d.dof_names == DOF_NAMES and d.n_dofs == 8
    assert list(d.angular) == [False, False, False, True, False, False, False, True]
    n = d.n_samples
    assert d.features["theta"].shape == (n, 4)
    assert d.features["laser"].shape[0] == n and d.features["laser"].shape[1] >= 16
    assert d.features["distance"].shape == (n, 1)
    assert d.features["current"].shape == (n, 3)
    assert d.regime.shape == (3,)
    assert set(d.phase) == {"approach", "reach", "manipulation"}
    # phases come from the distance thresholds
    np.testing.assert_array_equal(d.phase, phase_from_distance(d.features["distance"][:, 0]))
    assert d.meta["regime_level"] == "none" and d.meta["strategy"] == "perpendicular"
    assert isinstance(d.meta["success"], bool)
    # the vehicle ends in front of the panel and the tip at the valve (valve frame, x into the panel)
    assert -2.0 < d.x[-1, 0] < -0.8
    assert d.features["distance"][:, 0].min() < 0.04


def test_demonstration_round_trips_through_parts(calm_demos):
    d = calm_demos[1]
    back = Demonstration.from_parts(d.labels_json(), d.arrays())
    assert back == d and back.meta["strategy"] == d.meta["strategy"]


def test_same_seed_same_demonstration(calm_demos):
    again = record_valve(1, current="none", seed=11)[0]
    assert again == calm_demos[0]


def test_calm_attempts_succeed_reduced(calm_demos):
    assert all(d.meta["success"] for d in calm_demos)


@pytest.mark.slow
def test_calm_attempts_succeed_at_least_95_percent():
    demos = record_valve(20, current="none", seed=300)
    assert sum(d.meta["success"] for d in demos) >= 19


def test_helpers():
    np.testing.assert_array_equal(
        phase_from_distance(np.array([1.0, 0.2, 0.1, 0.02])), ["approach", "reach", "reach", "manipulation"]
    )
    assert regime_level(np.array([0.0, -8.0, 0.3])) == "high"
    assert regime_level(np.array([0.0, 3.5, 0.0])) == "moderate"
    assert regime_level(np.zeros(3)) == "none"
    assert choose_strategy(np.array([0.0, -8.0, 0.0])) == "angled"
    assert choose_strategy(np.array([3.0, -2.0, 0.0])) == "perpendicular"
    with pytest.raises(ValidationError, match="unknown strategy"):
        ValveExpert("sideways")
    with pytest.raises(ValidationError, match="attempts"):
        record_valve(0)
    with pytest.raises(ValidationError, match="unknown regime"):
        record_valve(1, current="storm")


# ------------------------------------------------------------- the estimator's protocol
def test_begin_valve_attempt_is_the_estimators_protocol():
    """Oracle: the steps written out by hand on a twin world give the same estimate, bit for bit;
    the estimate reaches the executor as the robot's current estimate and the attempt starts."""
    from scenarios.estimator import CALIBRATION_SEED, CurrentEstimator, begin_valve_attempt, detected_valve_rotation
    from scenarios.valve import ValveTurning

    seed = 21
    with ValveTurning(seed, current="high", valve=2) as w, ValveTurning(seed, current="high", valve=2) as twin:
        est = CurrentEstimator()
        force = begin_valve_attempt(w, seed, est)
        # the frame is the one the robot estimated from its detections, not the world's
        assert est.calibration_ is not None and est.target_yaws_
        np.testing.assert_array_equal(est.frame, detected_valve_rotation(est.target_yaws_, 0.0))
        assert not np.array_equal(est.frame, w.valve_rotation)
        obs = w.robot.sense()
        np.testing.assert_array_equal(obs.current, force)
        assert w.attempt_time == 0.0 and w.status()["success"] is False
        # by hand
        hand = CurrentEstimator()
        assert hand.calibration_seed == CALIBRATION_SEED != seed
        twin.reset(CALIBRATION_SEED)  # the robot's own seed, not the attempt's
        with twin.calm_water():
            hand.calibrate(twin.robot)
        twin.reset(seed)
        world_force = hand.estimate_world(twin.robot)
        hand.frame = detected_valve_rotation(hand.target_yaws_, float(twin.robot.sense().vehicle_pose[5]))
        np.testing.assert_array_equal(hand.frame.T @ world_force, force)
        assert force[1] < -6.0  # a strong current pushing to -y in the valve frame
        # a calibrated estimator is reused: no second calibration
        calib = est.calibration_.copy()
        again = begin_valve_attempt(w, seed, est)
        np.testing.assert_array_equal(est.calibration_, calib)
        np.testing.assert_array_equal(again, force)


def test_calm_water_estimate_of_an_attempt_is_small_but_not_zero():
    """The calibration runs with the robot's own seed: an attempt in calm water does not
    repeat its noise, so its estimate is a real measurement error (well under a newton)."""
    from scenarios.estimator import CurrentEstimator, begin_valve_attempt
    from scenarios.valve import ValveTurning

    with ValveTurning(3, current="none", valve=1) as w:
        est = CurrentEstimator()
        force = begin_valve_attempt(w, 3, est)
        assert np.all(np.isfinite(force))
        assert 0.0 < float(np.linalg.norm(force)) < 1.0
        # a second robot with another calibration seed measures another (small) error
        other = begin_valve_attempt(w, 3, CurrentEstimator(calibration_seed=6_001))
        assert not np.array_equal(other, force) and float(np.linalg.norm(other)) < 1.0
    with pytest.raises(ValidationError, match="calibration_seed"):
        CurrentEstimator(calibration_seed=1.5)  # type: ignore[arg-type]


# ------------------------------------------------------------- the frame the recording is in
def test_the_recording_frame_is_where_the_navigation_places_the_valve():
    """The state is recorded in the valve frame carried by the navigation's error: the estimated
    vehicle pose in it is the true pose in the world's valve frame (the error of that attempt's
    navigation is not in the demonstration), though the estimate itself is centimetres off; the
    detected target lies near that frame's origin, as it does near the executor's."""
    from cogskills.tasks.valve.state import ValveState
    from scenarios.estimator import begin_valve_attempt
    from scenarios.expert import navigated_valve_frame
    from scenarios.valve import ValveTurning

    with ValveTurning(31, current="none", valve=1) as w:
        begin_valve_attempt(w, 31)
        for _ in range(3):
            obs = w.robot.advance(w.robot.control_dt)
            true = w.robot.true_pose()
            assert np.linalg.norm(obs.vehicle_pose[:2] - true[:2]) > 0.01  # the navigation is off
            o, R = navigated_valve_frame(w, obs)
            x = ValveState.from_frame(obs.vehicle_pose, obs.ee_pose, o, R)
            np.testing.assert_allclose(x.vehicle, w.to_valve_frame(true[:3]), atol=1e-9)
            assert x.vehicle_yaw == pytest.approx(w.valve_yaw(float(true[5])), abs=1e-9)
            # the tip: the true tip up to the encoders' and the attitude sensor's noise (mm)
            tip = w.to_valve_frame(w.robot.arm.tip_pose()[0])
            assert np.linalg.norm(x.ee - tip) < 0.005
            # the world's frame would have kept the navigation's error
            old = ValveState.from_frame(obs.vehicle_pose, obs.ee_pose, w.valve_origin, w.valve_rotation)
            assert np.linalg.norm(old.vehicle - x.vehicle) > 0.01
            # the detections carry the same error: the target is seen near the frame's origin
            assert obs.target_pose is not None
            seen = R.T @ (obs.target_pose[:3] - o)
            assert np.linalg.norm(seen) < np.linalg.norm(w.to_valve_frame(obs.target_pose[:3]))
