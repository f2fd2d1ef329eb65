"""The valve robot on its own estimates: its vehicle model, its navigation prior, its valve frame,
the detector's orientation bias and the valve frame fitted from demonstrations."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from cogskills.data import Demonstration
from cogskills.execution import ExecutorConfig
from cogskills.tasks.valve import VALVE_FRAME_KEY, ValveConfig, ValveFrameFit, ValveSkill, fit_valve_frame
from cogskills.validation import ValidationError
from scenarios.estimator import CurrentEstimator, OnlineCurrentEstimator, begin_valve_attempt, detected_valve_rotation
from scenarios.iauv import IAUV
from scenarios.sensors import SensorNoise
from scenarios.valve import ValveTurning
from scenarios.vehicle import VehicleParams
from scenarios.vehicle_model import MODEL_ERROR, VehicleModel, model_rng

MASS = 150.0


def _factors(seed: int) -> np.ndarray:
    model, factors = VehicleModel.nominal(VehicleParams(), MASS).perturbed(model_rng(seed))
    return np.concatenate([factors[k] for k in ("mass", "added_mass", "linear_damping", "quadratic_damping")])


# ---------------------------------------------------------------------- the robot's vehicle model
def test_model_error_is_between_10_and_20_percent_with_both_signs():
    f = np.concatenate([_factors(s) for s in range(20)])
    err = np.abs(f - 1.0)
    assert err.min() >= MODEL_ERROR[0] - 1e-12 and err.max() <= MODEL_ERROR[1] + 1e-12
    assert err.min() < 0.12 and err.max() > 0.18  # the range is used, not one value
    assert 0.3 < np.mean(f > 1.0) < 0.7  # too heavy as often as too light


def test_model_is_seeded_same_seed_same_model_other_seed_other_model():
    nominal = VehicleModel.nominal(VehicleParams(), MASS)
    a = VehicleModel.believed(VehicleParams(), MASS, 7)
    b = VehicleModel.believed(VehicleParams(), MASS, 7)
    c = VehicleModel.believed(VehicleParams(), MASS, 8)
    assert a.mass == b.mass and np.array_equal(a.quadratic_damping, b.quadratic_damping)
    assert a.mass != c.mass and not np.allclose(a.linear_damping, c.linear_damping)
    ratio = a.linear_damping / nominal.linear_damping
    assert np.all(np.abs(ratio - 1.0) >= 0.1 - 1e-12)
    assert np.all(a.added_mass == 0.0)  # the simulated hull has none: zero scaled is zero


def test_model_validates_its_fields():
    with pytest.raises(ValidationError, match="mass"):
        VehicleModel(0.0, np.zeros(3), np.ones(3), np.ones(3))
    with pytest.raises(ValidationError, match="linear_damping"):
        VehicleModel(1.0, np.zeros(3), -np.ones(3), np.ones(3))
    with pytest.raises(ValidationError, match="error range"):
        VehicleModel.nominal(VehicleParams(), MASS).perturbed(model_rng(0), (0.3, 0.2))


def test_the_robot_and_its_observer_run_on_the_believed_model_not_the_simulator():
    with ValveTurning(seed=5, current="none") as w:
        r = w.robot
        assert np.array_equal(r.model.as_array(), VehicleModel.believed(r.params, r.total_mass, 5).as_array())
        assert abs(r.model.mass / r.total_mass - 1.0) >= 0.1 - 1e-12
        est = CurrentEstimator()
        est.calibration_ = np.zeros(3)
        obs = OnlineCurrentEstimator(est).attach(r)
        assert np.allclose(obs._mass, r.model.mass)  # the model's mass on every axis
        assert np.allclose(obs._dl, r.model.linear_damping)
        assert not np.allclose(obs._dl, np.asarray(r.params.linear_damping)[:3])
        w.reset(6)
        assert not np.allclose(r.model.as_array(), VehicleModel.believed(r.params, r.total_mass, 5).as_array())


# ---------------------------------------------------------------------- the navigation prior
def _start_error(seed: int, noise: SensorNoise | None = None) -> np.ndarray:
    r = IAUV(seed=seed, noise=noise, hold_vehicle=True)
    try:
        return r.navigation.pose() - r.true_pose()
    finally:
        r.close()


def test_navigation_starts_off_the_true_pose_by_a_seeded_error():
    a, b, c = _start_error(3), _start_error(3), _start_error(4)
    assert np.array_equal(a, b)
    assert not np.allclose(a[:3], c[:3])
    assert 0.001 < np.linalg.norm(a[:3]) < 0.2  # centimetres, not zero
    errs = np.array([_start_error(s)[:3] for s in range(8)])
    assert 0.015 < errs.std() < 0.06  # about the 3 cm per axis of the figures
    assert np.allclose(_start_error(3, SensorNoise.ideal())[:3], 0.0)


def test_the_filter_corrects_the_prior_with_what_it_senses():
    """The first depth is the pressure sensor's; the AHRS heading removes the heading error; x, y stay (no USBL)."""
    nz = SensorNoise().exact_navigation().replace(nav_prior_position_std=0.03, nav_prior_heading_std=0.05)
    r = IAUV(seed=2, noise=nz, hold_vehicle=True)
    try:
        e0 = r.navigation.pose() - r.true_pose()
        r.advance(3.0)
        e1 = r.navigation.pose() - r.true_pose()
    finally:
        r.close()
    assert abs(e0[5]) > 0.005 and abs(e1[5]) < 0.1 * abs(e0[5])
    assert e0[2] == 0.0 and abs(e1[2]) < 1e-3  # the first depth is the pressure sensor's
    assert np.allclose(e1[:2], e0[:2], atol=1e-3)  # unobservable without a position fix


# ---------------------------------------------------------------------- the estimated valve frame
def test_detected_rotation_is_the_robust_fusion_of_the_headings():
    yaws = [0.05, 0.06, 0.04, 0.05, 2.0]  # one outlier
    r = detected_valve_rotation(yaws, fallback_yaw=1.0)
    assert math.atan2(r[1, 0], r[0, 0]) == pytest.approx(0.05, abs=1e-9)
    r = detected_valve_rotation([], fallback_yaw=0.3)
    assert math.atan2(r[1, 0], r[0, 0]) == pytest.approx(0.3)
    r = detected_valve_rotation([math.pi - 0.01, -math.pi + 0.03], fallback_yaw=0.0)  # across the wrap
    assert abs(math.atan2(r[1, 0], r[0, 0])) == pytest.approx(math.pi - 0.01, abs=0.02)


def _attempt(angle_bias_std: float) -> tuple[np.ndarray, float, list[float]]:
    nz = SensorNoise().replace(target_angle_bias_std=angle_bias_std, target_angle_bias_tau=1e6, outlier_rate=0.0)
    with ValveTurning(seed=1, current="high", gust_std=0.0, noise=nz) as w:
        est = CurrentEstimator(hold_time=8.0, settle_time=4.0)
        force = begin_valve_attempt(w, 1, est)
        assert np.allclose(w.valve_rotation, np.eye(3))  # the world's valve frame is never turned
        return force, math.atan2(est.frame[1, 0], est.frame[0, 0]), est.target_yaws_


def test_the_current_estimate_follows_the_estimated_valve_frame_not_the_true_one():
    """The same world twice, once with detections turned by a strong orientation bias (a stream of
    its own: nothing else of the world changes): the estimated frame turns with the detections and
    the same force of the current is expressed in it."""
    f0, d0, _ = _attempt(0.0)
    f1, d1, yaws = _attempt(0.15)
    assert yaws and d1 == pytest.approx(float(np.median(yaws)), abs=1e-9)
    assert abs(d1 - d0) > 0.05  # the bias of this seed turns the estimated frame
    assert np.linalg.norm(f1) == pytest.approx(np.linalg.norm(f0), rel=1e-6)
    turned = math.atan2(f1[1], f1[0]) - math.atan2(f0[1], f0[0])
    assert turned == pytest.approx(-(d1 - d0), abs=1e-6)  # the force seen from the turned frame


# ---------------------------------------------------------------------- the orientation bias
def _yaw_errors(seed: int, seconds: float = 40.0) -> np.ndarray:
    """Detected bar headings (the true one is 0) with every other error switched off."""
    nz = (
        SensorNoise()
        .exact_navigation()
        .replace(
            target_sigma0=0.0,
            target_k_angle=0.0,
            target_k_range=0.0,
            target_bias_std=0.0,
            outlier_rate=0.0,
        )
    )
    with ValveTurning(seed=seed, noise=nz) as w:
        r = w.robot
        out = []
        for _ in range(int(seconds / r.control_dt)):
            obs = r.advance(r.control_dt)
            if obs.detections and obs.detections[-1].new:
                out.append(float(obs.detections[-1].pose[5]))
    return np.array(out)


def test_detected_orientation_has_a_slowly_varying_nonzero_bias():
    e = _yaw_errors(3)
    assert len(e) > 100
    assert np.abs(e).mean() > math.radians(0.1)  # a bias, not the truth
    assert np.abs(e).max() < math.radians(8.0)
    d = e - e.mean()
    lag1 = float(d[:-1] @ d[1:] / (d @ d))
    assert lag1 > 0.9  # 0.2 s apart against a 20 s time constant: nearly the same error
    assert np.array_equal(e, _yaw_errors(3)) and not np.allclose(e[:20], _yaw_errors(4)[:20])


def test_the_orientation_bias_is_noise_the_ideal_sensors_do_not_have():
    assert SensorNoise.ideal().target_angle_bias_std == 0.0
    assert SensorNoise().target_angle_bias_std == pytest.approx(math.radians(1.5))


# ---------------------------------------------------------------------- the fitted valve frame
def _demo(in_valve, in_target) -> Demonstration:
    t = np.linspace(0.0, 1.0, 5)
    meta = {"success": True}
    if in_valve is not None:
        meta.update(contact_in_valve=list(in_valve), contact_in_target=list(in_target))
    return Demonstration(t, np.zeros((5, 8)), action="valve-turn", object="valve", grasp="front", meta=meta)


def test_the_offset_of_synthetic_demonstrations_is_recovered():
    rng = np.random.default_rng(0)
    known = np.array([0.0125, -0.004, 0.002])
    demos = []
    for _ in range(15):
        in_valve = np.array([-0.02, 0.0, 0.0]) + rng.normal(0.0, 0.005, 3)
        demos.append(_demo(in_valve, in_valve + known + rng.normal(0.0, 0.001, 3)))
    demos.append(_demo(np.zeros(3), np.array([0.3, 0.2, -0.2])))  # an outlier's detection
    demos.append(_demo(None, None))  # an older recording without its contact
    fit = fit_valve_frame(demos)
    assert fit is not None and fit.n_contacts == 16
    assert np.allclose(fit.offset, known, atol=0.0015)
    assert fit.contact_depth == pytest.approx(-0.02, abs=0.004)
    assert fit_valve_frame([_demo(None, None)]) is None
    assert ValveFrameFit.from_json(fit.to_json()) == fit


def test_the_skill_uses_the_fitted_offset_and_falls_back_to_the_configured_one():
    skill = ValveSkill(ExecutorConfig())
    ctx = SimpleNamespace(answer=None)
    assert np.allclose(skill.frame_offset(ctx), ValveConfig().valve_frame_offset)
    assert skill.bar_face(ctx) == pytest.approx(-ValveConfig().valve_frame_offset[0])
    fit = ValveFrameFit((0.001, -0.002, 0.003), -0.026, 12)
    ctx = SimpleNamespace(answer=SimpleNamespace(metrics={"n_demos": 3, VALVE_FRAME_KEY: fit.to_json()}))
    assert np.allclose(skill.frame_offset(ctx), (0.001, -0.002, 0.003))
    assert skill.bar_face(ctx) == pytest.approx(-0.026)
    # the turn has no model: the frame read with the reach's answer stays
    assert np.allclose(skill.frame_offset(SimpleNamespace(answer=None)), (0.001, -0.002, 0.003))
    with pytest.raises(ValidationError, match="offset"):
        ValveFrameFit.from_json({"offset": [0.0, 0.0], "contact_depth": 0.0, "n_contacts": 1})
