"""The navigation filter against closed forms and long-run statistics (no PyBullet: synthetic truth)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from scenarios.navigation import NavigationFilter, NavigationSensors
from scenarios.sensors import SensorNoise

DT = 0.1  # control period of the valve world, s
QUIET = SensorNoise.ideal().replace(privileged=False)


def _filter(nz: SensorNoise) -> NavigationFilter:
    return NavigationFilter(
        dvl_std=nz.dvl_std,
        gyro_std=nz.gyro_std,
        heading_std=nz.ahrs_heading_std,
        depth_std=nz.depth_std,
        usbl_std=nz.usbl_std,
        dvl_period=1.0 / nz.dvl_rate,
    )


def _run(
    nz: SensorNoise, seed: int, duration: float, velocity=(0.0, 0.0, 0.0), yaw: float = 0.0, record=()
) -> tuple[dict[float, np.ndarray], NavigationFilter, NavigationSensors]:
    """Dead-reckon a vehicle moving at a constant body ``velocity`` with heading ``yaw``."""
    rng = np.random.default_rng(seed)
    sensors = NavigationSensors(nz, rng)
    nav = _filter(nz)
    pos = np.zeros(3)
    rpy = np.array([0.0, 0.0, yaw])
    nav.initialise(np.array([*pos, 0.0, 0.0, yaw + sensors.heading_bias]))  # heading from the AHRS
    v = np.asarray(velocity, float)
    c, s = math.cos(yaw), math.sin(yaw)
    v_world = np.array([c * v[0] - s * v[1], s * v[0] + c * v[1], v[2]])
    out: dict[float, np.ndarray] = {}
    marks = {int(round(t / DT)): t for t in record}
    for k in range(1, int(round(duration / DT)) + 1):
        pos = pos + v_world * DT
        nav.step(sensors.read(k * DT, DT, pos, rpy, v, np.zeros(3)), DT)
        if k in marks:
            out[marks[k]] = nav.pose() - np.array([*pos, *rpy])
    return out, nav, sensors


def test_covariance_of_dead_reckoning_is_the_random_walk_closed_form():
    nz = QUIET.replace(dvl_std=0.004, dvl_rate=5.0)
    _, nav, _ = _run(nz, 0, 60.0)
    expected = nz.dvl_std**2 * (1.0 / nz.dvl_rate) * 60.0  # sigma^2 * ping period * T
    assert nav.P[0, 0] == pytest.approx(expected, rel=0.02)
    assert nav.P[1, 1] == pytest.approx(expected, rel=0.02)


def test_drift_grows_like_a_random_walk():
    nz = QUIET.replace(dvl_std=0.004, dvl_rate=5.0)
    errs = np.array(
        [[e[15.0][:2], e[60.0][:2]] for e in (_run(nz, s, 60.0, record=(15.0, 60.0))[0] for s in range(100))]
    )
    var15, var60 = errs[:, 0].var(axis=0).mean(), errs[:, 1].var(axis=0).mean()
    closed = nz.dvl_std**2 * (1.0 / nz.dvl_rate)
    assert var60 == pytest.approx(closed * 60.0, rel=0.25)
    assert 2.8 < var60 / var15 < 5.5  # linear growth of the variance: 4 in theory


def test_a_usbl_fix_bounds_the_drift():
    free = QUIET.replace(dvl_std=0.01, dvl_rate=5.0)
    fixed = free.replace(usbl_std=0.05, usbl_rate=1.0)
    e_free = np.array([_run(free, s, 100.0, record=(100.0,))[0][100.0][:2] for s in range(25)])
    runs = [_run(fixed, s, 100.0, record=(100.0,)) for s in range(25)]
    e_fix = np.array([r[0][100.0][:2] for r in runs])
    rms_free = float(np.sqrt(np.mean(e_free**2)))
    rms_fix = float(np.sqrt(np.mean(e_fix**2)))
    assert rms_fix < 0.5 * rms_free
    assert rms_fix < fixed.usbl_std  # better than one fix: the filter averages fixes and DVL
    # a steady state: the covariance no longer grows
    p50 = _run(fixed, 0, 50.0)[1].P[0, 0]
    p100 = runs[0][1].P[0, 0]
    assert p100 == pytest.approx(p50, rel=0.05)


def test_dvl_scale_bias_drifts_in_proportion_to_distance_travelled():
    nz = QUIET.replace(dvl_scale_bias=0.01)
    rec, _, sensors = _run(nz, 3, 20.0, velocity=(0.5, 0.0, 0.0), record=(10.0, 20.0))
    scale_err = sensors.scale - 1.0
    assert scale_err != 0.0
    # the error grows by scale error * distance (5 m between the two instants)
    assert rec[20.0][0] - rec[10.0][0] == pytest.approx(scale_err * 0.5 * 10.0, rel=0.01)


def test_heading_bias_passes_through_and_rotates_the_dead_reckoning():
    nz = QUIET.replace(ahrs_heading_bias=0.02, ahrs_heading_std=0.001, gyro_std=0.0005)
    rec, nav, sensors = _run(nz, 5, 30.0, velocity=(0.3, 0.0, 0.0), record=(30.0,))
    assert rec[30.0][5] == pytest.approx(sensors.heading_bias, abs=3e-3)
    # cross-track error of a heading error psi over the distance d: d * sin(psi)
    assert rec[30.0][1] == pytest.approx(9.0 * math.sin(sensors.heading_bias), rel=0.2, abs=3e-3)


def test_heading_bias_drifts_as_a_random_walk():
    nz = QUIET.replace(ahrs_heading_drift=0.001)
    biases = []
    for s in range(300):
        sensors = NavigationSensors(nz, np.random.default_rng(s))
        for k in range(1, 201):
            sensors.read(k * DT, DT, np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3))
        biases.append(sensors.heading_bias)
    assert np.var(biases) == pytest.approx(0.001**2 * 20.0, rel=0.25)


def test_depth_updates_keep_z_at_the_depth_sensor_accuracy():
    nz = QUIET.replace(dvl_std=0.01, depth_std=0.01)
    errs = np.array([_run(nz, s, 60.0, record=(60.0,))[0][60.0] for s in range(30)])
    horizontal = float(np.sqrt(np.mean(errs[:, :2] ** 2)))
    vertical = float(np.sqrt(np.mean(errs[:, 2] ** 2)))
    assert vertical < 0.01 < horizontal


def test_yaw_jacobian_matches_finite_differences():
    yaw0 = 0.7

    def step(yaw: float) -> np.ndarray:
        n = _filter(QUIET)
        n.initialise(np.array([0.0, 0.0, 0.0, 0.05, -0.03, yaw]))
        n.velocity = np.array([0.4, -0.2, 0.1])
        n.predict(0.1)
        return n.x[:3]

    eps = 1e-6
    numeric = (step(yaw0 + eps) - step(yaw0 - eps)) / (2 * eps)
    n = _filter(QUIET)
    n.initialise(np.array([0.0, 0.0, 0.0, 0.05, -0.03, yaw0]))
    n.velocity = np.array([0.4, -0.2, 0.1])
    n.P = np.diag([0.0, 0.0, 0.0, 1.0])
    n.q_v = n.q_r = 0.0
    n.predict(0.1)
    # with P = e4 e4^T, F P F^T = F[:, 3] F[:, 3]^T: the position rows of column 3 are the Jacobian
    np.testing.assert_allclose(n.P[:3, 3], numeric, atol=1e-8)
