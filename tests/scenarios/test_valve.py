"""The valve world: friction, limits, success and collision rules, the current estimator."""

from __future__ import annotations

import numpy as np
import pytest

import scenarios
from cogskills.validation import ValidationError
from scenarios.current import CURRENT_LEVELS
from scenarios.estimator import CurrentEstimator
from scenarios.sensors import SensorNoise
from scenarios.valve import QUARTER_TURN, ValveTurning


def _new(obs):
    """The observation reports a new detection."""
    return bool(obs.detections) and obs.detections[-1].new


@pytest.fixture(scope="module")
def world():
    w = ValveTurning(seed=2, noise=SensorNoise.none())
    yield w
    w.close()


def _torque_for(world, tau, seconds=1.0):
    world.reset()
    j = world.valve_joints[world.valve]
    for _ in range(int(seconds / world.pb.step_duration)):
        world.pb.applyExternalTorque(world.panel, j, [tau, 0.0, 0.0], 2)
        world.pb.step()
    return world.valve_angle()


def test_valve_turns_under_enough_torque_only(world):
    assert abs(_torque_for(world, 0.7 * world.friction)) < 1e-3
    assert _torque_for(world, 1.5 * world.friction) > QUARTER_TURN
    assert world.valve_angle(0) == pytest.approx(0.0, abs=1e-6)  # the others stay shut


def test_valve_stops_at_its_limit(world):
    assert _torque_for(world, -3.0 * world.friction) < 0.05  # does not turn the wrong way


def test_hull_contact_with_panel_is_a_collision(world):
    world.reset()
    world.start_attempt()
    o = world.valve_origin
    world.pb.resetBasePositionAndOrientation(world.robot.body, [o[0] - 0.7, o[1], o[2]], [0, 0, 0, 1])
    world.robot.command_vehicle([0.2, 0.0, 0.0, 0.0])
    world.advance(3.0)
    assert world.collision
    assert not world.succeeded()


def test_status_is_json_able(world):
    import json

    world.reset()
    json.dumps(world.status())


def test_bad_options_raise():
    with pytest.raises(ValidationError, match="valve as an index"):
        ValveTurning(valve=7)
    with pytest.raises(ValidationError, match="friction"):
        ValveTurning(friction=-1.0)
    with pytest.raises(ValidationError, match="unknown regime"):
        ValveTurning(current="storm")
    with pytest.raises(ValidationError, match="unknown scenario"):
        scenarios.load("nope", seed=0)


def test_calm_station_keeping_holds_within_5cm():
    from scenarios._pilot import PoseController

    with ValveTurning(seed=4, current="none") as w:  # default (noisy) sensors
        r = w.robot
        ctl = PoseController()
        obs = r.sense()
        hold = np.array([*r.true_pose()[:3], r.true_pose()[5]])
        worst = 0.0
        for _ in range(300):  # 30 s
            r.command_vehicle(ctl(obs.vehicle_pose, hold))
            obs = r.advance(r.control_dt)
            worst = max(worst, float(np.linalg.norm(r.true_pose()[:3] - hold[:3])))
        assert worst < 0.05


@pytest.mark.parametrize("level", ["moderate", "high"])
def test_current_estimate_within_15_percent_of_applied_force(level):
    with ValveTurning(seed=1, current=level, gust_std=0.0) as w:
        est = CurrentEstimator(hold_time=10.0, settle_time=6.0)
        with w.calm_water():
            est.calibrate(w.robot)
        w.reset()
        f = est.estimate(w.robot)
    applied = CURRENT_LEVELS[level]
    assert abs(np.linalg.norm(f) - applied) < 0.15 * applied
    assert f[1] < -0.9 * np.linalg.norm(f)  # pointing downstream (the current flows to -y)


def test_current_estimate_with_gusts_tracks_the_mean_drag():
    """With gusts, compare against the drag the water really exerted during the hold."""
    with ValveTurning(seed=3, current="high") as w:
        est = CurrentEstimator(hold_time=12.0, settle_time=6.0)
        with w.calm_water():
            est.calibrate(w.robot)
        w.reset()
        drags = []
        w.robot.add_force_hook(lambda r: drags.append(r.hydro.last_drag[:2].copy()))
        f = est.estimate(w.robot)
        yaw = w.robot.true_pose()[5]
    n = int(round(12.0 / w.pb.step_duration))
    c, s = np.cos(yaw), np.sin(yaw)
    body = np.mean(drags[-n:], axis=0)  # the water's force on the hull during the averaging
    applied = np.array([c * body[0] - s * body[1], s * body[0] + c * body[1]])
    assert np.linalg.norm(f[:2] - applied) < 0.15 * np.linalg.norm(applied)
    assert abs(np.linalg.norm(applied) - CURRENT_LEVELS["high"]) < 0.3 * CURRENT_LEVELS["high"]


def test_estimator_needs_calibration():
    with ValveTurning(seed=1) as w:
        with pytest.raises(ValidationError, match="not calibrated"):
            CurrentEstimator().estimate(w.robot)
    with pytest.raises(ValidationError, match="hold_time"):
        CurrentEstimator(hold_time=0.0)


def test_snapshot_writes_png(tmp_path):
    with ValveTurning(seed=0) as w:
        out = w.snapshot(tmp_path / "scene.png", width=64, height=48)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_every_registered_scenario_loads_and_steps():
    for name in scenarios.names():
        sc = scenarios.load(name, seed=0)
        try:
            robot = getattr(sc, "robot", sc)
            obs = robot.advance(0.5)
            assert np.all(np.isfinite(obs.vehicle_pose))
        finally:
            sc.close()


def test_target_estimate_degrades_with_viewing_angle_and_range():
    from scenarios.sensors import SensorNoise, target_error_sigma

    nz = SensorNoise()
    assert target_error_sigma(nz, 0.8, 1.0) > target_error_sigma(nz, 0.0, 1.0) > target_error_sigma(nz, 0.0, 0.2)

    # the detector's own error: navigation exact and no slow bias or outliers, so that
    # teleporting the vehicle (a fresh navigation fix) isolates the per-detection error
    exact_nav = (
        SensorNoise()
        .exact_navigation()
        .replace(
            target_bias_std=0.0,
            outlier_rate=0.0,
        )
    )
    with ValveTurning(seed=5, noise=exact_nav) as w:
        r = w.robot
        truth = r.target_pose_true()[0]

        def rms(yaw, dist):
            o = w.valve_origin
            r.pb.resetBasePositionAndOrientation(
                r.body,
                [o[0] - dist * np.cos(yaw), o[1] - dist * np.sin(yaw), o[2]],
                r.pb.getQuaternionFromEuler([0.0, 0.0, yaw]),
            )
            r.pb.resetBaseVelocity(r.body, [0, 0, 0], [0, 0, 0])
            r.navigation.initialise(r.true_pose())
            errs = []
            while len(errs) < 300:
                obs = r.advance(r.control_dt)
                if _new(obs):
                    errs.append(obs.target_pose[:3] - truth)
            return float(np.sqrt(np.mean(np.sum(np.square(errs), axis=1))))

        square, angled, far = rms(0.0, 1.8), rms(np.radians(45), 1.8), rms(0.0, 3.5)
    assert angled > 1.5 * square
    assert far > square
