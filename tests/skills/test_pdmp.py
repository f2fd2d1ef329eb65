"""ParametricDMP: influences (eq. 9), time advance (eq. 11), blending (eq. 12), edge cases."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cogskills import Demonstration, ModelData
from cogskills._serial import model_from_data
from cogskills.geometry import wrap_angle
from cogskills.skills import AttractorDMP, ParametricDMP
from cogskills.skills._pdmp import influence_weights
from cogskills.validation import ValidationError

KP = {"kp_min": 20.0, "kp_max": 100.0}


def minjerk(n: int) -> np.ndarray:
    s = np.linspace(0.0, 1.0, n)
    return 10 * s**3 - 15 * s**4 + 6 * s**5


def demo(t, x, regime=None, **kw) -> Demonstration:
    x = np.asarray(x, float)
    if x.ndim == 1:
        x = x[:, None]
    kw.setdefault("dof_names", [f"q{i}" for i in range(x.shape[1])])
    return Demonstration(t, x, action="valve-turn", object="valve", grasp="front", regime=regime, **kw)


def regime_demos(rng, regimes, per=2, T=4.0, n=201, tilt=0.6):
    """Per regime a different strategy: the path bends more with the y current."""
    out = []
    s = np.linspace(0, 1, n)
    for r in regimes:
        r = np.asarray(r, float)
        for _ in range(per):
            t = np.linspace(0, T * (1 + 0.05 * r[0]) * rng.uniform(0.97, 1.03), n)
            bend = tilt * r[1] / 8.0
            x = np.column_stack([minjerk(n) * 2.0, np.sin(np.pi * s) * bend + 0.01 * rng.normal()])
            out.append(demo(t, x, regime=r + 0.05 * rng.normal(size=r.size)))
    return out


# ------------------------------------------------------------------- influences
def test_one_group_has_all_the_influence():
    assert np.array_equal(influence_weights([3.0]), [1.0])
    assert np.array_equal(influence_weights([0.0], "paper"), [1.0])


@pytest.mark.parametrize("mode", ["inverse_distance", "paper"])
def test_exact_match_and_equal_distances(mode):
    m = influence_weights([0.0, 2.0], mode)
    assert np.array_equal(m, [1.0, 0.0])
    for J in range(2, 6):
        assert np.allclose(influence_weights(np.full(J, 1.5), mode), 1.0 / J)
        assert np.allclose(influence_weights(np.zeros(J), mode), 1.0 / J)  # all at the query
    m3 = influence_weights([0.0, 1.0, 3.0], mode)
    assert np.isclose(m3.sum(), 1.0) and np.all(np.isfinite(m3))
    if mode == "inverse_distance":
        assert np.array_equal(m3, [1.0, 0.0, 0.0])
    else:  # eq. 9 divided by J - 1
        d = np.array([0.0, 1.0, 3.0])
        assert np.allclose(m3, (1 - d / d.sum()) / 2)


def test_two_groups_match_eq9_as_printed():
    d = np.array([1.0, 3.0])
    eq9 = 1 - d / d.sum()
    assert np.allclose(influence_weights(d), eq9)
    assert np.allclose(influence_weights(d, "paper"), eq9)


def test_eq9_as_printed_does_not_sum_to_one_for_three_groups():
    d = np.array([1.0, 2.0, 4.0])
    assert np.isclose((1 - d / d.sum()).sum(), 2.0)  # J - 1: why we normalise
    assert np.isclose(influence_weights(d, "paper").sum(), 1.0)


@settings(max_examples=40)
@given(
    st.integers(1, 5),
    st.lists(st.floats(0.0, 1e3), min_size=5, max_size=5),
    st.sampled_from(["inverse_distance", "paper"]),
)
def test_property_influences_sum_to_one(J, ds, mode):
    m = influence_weights(np.asarray(ds[:J]), mode)
    assert m.shape == (J,)
    assert np.all(m >= 0) and np.all(np.isfinite(m))
    assert math.isclose(m.sum(), 1.0, rel_tol=1e-12)
    # the nearest group never has less influence than a farther one
    assert m[int(np.argmin(ds[:J]))] >= m.max() - 1e-12


@pytest.mark.parametrize("mode", ["inverse_distance", "paper"])
def test_influences_move_continuously(mode):
    rng = np.random.default_rng(0)
    P = rng.normal(size=(4, 3)) * 4
    model = ParametricDMP(influence=mode)
    model.params_ = P
    model.dmps_ = [None] * 4  # only the blending is exercised
    # a path through two group parameters (exact matches on the way)
    path = np.concatenate([np.linspace(P[0], P[1], 2001), np.linspace(P[1], P[2] + 1, 2001)])
    M = np.array([model.influences(q) for q in path])
    assert np.allclose(M.sum(axis=1), 1.0)
    step = np.abs(np.diff(M, axis=0)).max()
    assert step < 0.02
    assert np.allclose(M[2000], np.eye(4)[1] if mode == "inverse_distance" else M[2000])


def test_bad_influence_inputs():
    with pytest.raises(ValidationError, match="distances must be >= 0"):
        influence_weights([1.0, -1.0])
    with pytest.raises(ValidationError, match="influence must be 'inverse_distance' or 'paper'"):
        influence_weights([1.0, 2.0], "softmax")
    with pytest.raises(ValidationError, match="distances needs at least 1 samples"):
        influence_weights([])
    with pytest.raises(ValidationError, match="distances contains NaN"):
        influence_weights([np.nan, 1.0])


# ------------------------------------------------------------------- grouping
def test_automatic_grouping_and_explicit_labels():
    rng = np.random.default_rng(1)
    demos = regime_demos(rng, [(0, 0, 0), (0, 8, 0)])
    m = ParametricDMP(dmp=AttractorDMP(**KP)).fit(demos)
    assert m.groups_ == ("g0", "g1")
    assert np.allclose(m.params_, [[0, 0, 0], [0, 8, 0]], atol=0.2)
    one = ParametricDMP(dmp=AttractorDMP(**KP), group_radius=100.0).fit(demos)
    assert len(one.groups_) == 1
    lab = ParametricDMP(dmp=AttractorDMP(**KP)).fit(demos, groups=["calm", "calm", "high", "high"])
    assert lab.groups_ == ("calm", "high")
    assert np.allclose(lab.params_, m.params_)


def test_one_group_equals_its_attractor_dmp():
    rng = np.random.default_rng(2)
    demos = regime_demos(rng, [(0, 4, 0)], per=3)
    p = ParametricDMP(dmp=AttractorDMP(**KP)).fit(demos)
    a = AttractorDMP(**KP).fit(demos)
    x0 = np.array([0.1, -0.1])
    for q in ([0, 4, 0], [5, -3, 2]):
        assert np.allclose(p.influences(q), [1.0])
        assert np.allclose(p.rollout(x0, q), a.rollout(x0), rtol=0, atol=1e-12)


def test_exact_match_reproduces_that_group():
    rng = np.random.default_rng(3)
    demos = regime_demos(rng, [(0, 0, 0), (0, 4, 0), (0, 8, 0)])
    p = ParametricDMP(dmp=AttractorDMP(**KP)).fit(demos)
    for j in range(3):
        q = p.params_[j]
        assert np.allclose(p.influences(q), np.eye(3)[j])
        assert np.allclose(p.time_advance(q)[j], 1.0)
        x0 = p.dmps_[j].start_
        assert np.allclose(p.rollout(x0, q), p.dmps_[j].rollout(x0), rtol=0, atol=1e-12)


def test_blend_lies_between_the_strategies_and_time_advances_together():
    rng = np.random.default_rng(4)
    demos = regime_demos(rng, [(0, 0, 0), (8, 8, 0)])
    p = ParametricDMP(dmp=AttractorDMP(**KP)).fit(demos)
    q = p.params_.mean(axis=0)
    m = p.influences(q)
    assert np.allclose(m, [0.5, 0.5])
    n = p.time_advance(q)
    ubar = p.blended_duration(q)
    assert np.isclose(ubar, m @ p.durations_)
    assert np.allclose(n, p.durations_ / ubar)  # eq. 11
    y = p.rollout(p.dmps_[0].start_, q, dt=0.01)
    assert y.shape[0] == int(math.floor(ubar / 0.01 + 1e-9)) + 1
    y0 = p.dmps_[0].rollout(p.dmps_[0].start_, duration=ubar, dt=0.01)
    y1 = p.dmps_[1].rollout(p.dmps_[0].start_, duration=ubar, dt=0.01)
    k = min(len(y), len(y0), len(y1))
    mid = k // 2
    lo, hi = sorted([y0[mid, 1], y1[mid, 1]])
    assert lo < y[mid, 1] < hi  # the bend is in between the two strategies
    # a stiffness-weighted mix: near the plain average of the two reproductions
    spread = np.abs(y0[:k] - y1[:k]).max()
    assert np.abs(y[:k] - 0.5 * (y0[:k] + y1[:k])).max() < 0.25 * spread


def test_time_scaled_blending_keeps_a_common_path():
    # two groups doing the same path at different speeds (10 s and 20 s):
    # with n_j^2 on stiffness and n_j on damping the blend follows the path
    n = 301
    path = np.column_stack([minjerk(n), 0.5 * np.sin(np.pi * minjerk(n))])
    demos = [demo(np.linspace(0, T, n), path, regime=[r]) for T, r in ((10.0, 0.0), (20.0, 8.0))]
    p = ParametricDMP(dmp=AttractorDMP(kp_min=2.0, kp_max=10.0)).fit(demos)
    y = p.rollout(path[0], [4.0], dt=0.01)
    assert np.isclose(p.blended_duration([4.0]), 15.0)
    ref = np.column_stack([np.interp(np.linspace(0, 1, len(y)), np.linspace(0, 1, n), path[:, j]) for j in range(2)])
    assert np.abs(y - ref).max() < 0.005


def test_equal_distances_blend_uniformly_and_finite():
    rng = np.random.default_rng(5)
    demos = regime_demos(rng, [(0, 0, 0), (0, 8, 0), (8, 0, 0)], per=1)
    p = ParametricDMP(dmp=AttractorDMP(**KP)).fit(demos)
    c = p.params_.mean(axis=0)
    # a point equidistant from the three group parameters (circumcentre in their plane)
    A = 2 * (p.params_[1:] - p.params_[0])
    b = (p.params_[1:] ** 2).sum(1) - (p.params_[0] ** 2).sum()
    nrm = np.cross(p.params_[1] - p.params_[0], p.params_[2] - p.params_[0])
    q = np.linalg.solve(np.vstack([A, nrm]), np.r_[b, nrm @ c])
    assert np.allclose(p.influences(q), 1 / 3)
    assert np.all(np.isfinite(p.rollout(np.zeros(2), q)))


@pytest.mark.parametrize("J", [1, 2, 3, 4, 5])
def test_any_number_of_groups(J):
    rng = np.random.default_rng(10 + J)
    regimes = [(0.0, 2.0 * j, 0.0) for j in range(J)]
    p = ParametricDMP(dmp=AttractorDMP(n_gaussians=8, **KP)).fit(regime_demos(rng, regimes, per=1))
    assert len(p.groups_) == J
    for q in rng.normal(scale=5, size=(5, 3)):
        m = p.influences(q)
        assert np.isclose(m.sum(), 1.0) and np.all(m >= 0)
        y = p.rollout(np.zeros(2), q, dt=0.02)
        assert np.all(np.isfinite(y))


def test_groups_with_different_gaussian_counts_blend():
    rng = np.random.default_rng(6)
    demos = regime_demos(rng, [(0, 0, 0), (0, 8, 0)])
    p = ParametricDMP(dmp=AttractorDMP(**KP)).fit(demos)
    p2 = ParametricDMP(dmp=AttractorDMP(n_gaussians=9, **KP)).fit(demos[2:])
    p.dmps_[1] = p2.dmps_[0]
    p._set_groups(p.groups_, p.params_, p.dmps_)
    y = p.rollout(np.zeros(2), [0, 4, 0], dt=0.01)
    assert np.all(np.isfinite(y)) and np.linalg.norm(y[-1] - [2.0, 0.0]) < 0.05
    p.reset([0, 4, 0])
    x, xd = np.zeros(2), np.zeros(2)
    for k in range(1, 50):
        x, xd = p.step(x, xd, 0.01)
        assert np.allclose(x, y[k], atol=1e-10)


def test_angles_of_groups_on_other_branches_do_not_spin():
    n = 201
    t = np.linspace(0, 10, n)
    a0 = math.radians(170) + minjerk(n) * math.radians(20)
    demos = [
        demo(t, wrap_angle(a0), regime=[0.0], angular=[True], dof_names=["yaw"]),
        demo(t, wrap_angle(a0 + math.radians(10)) - 2 * np.pi, regime=[8.0], angular=[True], dof_names=["yaw"]),
    ]
    p = ParametricDMP(dmp=AttractorDMP(kp_min=2.0, kp_max=10.0)).fit(demos)
    y = p.rollout([math.radians(175)], [4.0], dt=0.05)
    u = np.unwrap(y[:, 0])
    assert u.min() > math.radians(165) and u.max() < math.radians(205)
    assert abs(wrap_angle(y[-1, 0] - math.radians(195))) < math.radians(1.5)


# ---------------------------------------------------------- closed loop, data
def test_step_loop_equals_rollout():
    rng = np.random.default_rng(7)
    p = ParametricDMP(dmp=AttractorDMP(**KP)).fit(regime_demos(rng, [(0, 0, 0), (0, 8, 0)]))
    q = [0.0, 3.0, 0.0]
    x0 = np.array([0.05, 0.02])
    y = p.rollout(x0, q, dt=0.01)
    p.reset(q)
    x, xd = x0.copy(), np.zeros(2)
    for k in range(1, len(y)):
        x, xd = p.step(x, xd, 0.01)
        assert np.allclose(x, y[k], rtol=0, atol=1e-10)


def test_round_trip_gives_identical_rollouts():
    rng = np.random.default_rng(8)
    p = ParametricDMP(dmp=AttractorDMP(n_gaussians=10, **KP), influence="paper").fit(
        regime_demos(rng, [(0, 0, 0), (0, 4, 0), (0, 8, 0)])
    )
    data = p.to_data()
    assert data.kind == "pdmp" and data.schema_version == 1
    back = model_from_data(ModelData.from_npz_bytes(data.to_npz_bytes()))
    assert isinstance(back, ParametricDMP) and back.groups_ == p.groups_
    for q in ([0, 1, 0], [1, 7, -1]):
        assert np.array_equal(p.rollout(np.zeros(2), q), back.rollout(np.zeros(2), q))
        assert np.array_equal(p.influences(q), back.influences(q))


# ------------------------------------------------------------------- validation
def test_bad_fit_inputs():
    rng = np.random.default_rng(9)
    demos = regime_demos(rng, [(0, 0, 0), (0, 8, 0)])
    bare = demo(demos[0].t, demos[0].x)
    with pytest.raises(ValidationError, match=r"demos\[1\] has no regime vector"):
        ParametricDMP().fit([demos[0], bare])
    short = demo(demos[0].t, demos[0].x, regime=[1.0, 2.0])
    with pytest.raises(ValidationError, match=r"Expected demos\[1\].regime with 3 elements"):
        ParametricDMP().fit([demos[0], short])
    with pytest.raises(ValidationError, match="Expected groups with 4 elements"):
        ParametricDMP().fit(demos, groups=["a", "b"])
    with pytest.raises(ValidationError, match="groups labels must stay distinct as strings"):
        ParametricDMP().fit(demos, groups=[1, 1, "1", "1"])
    with pytest.raises(ValidationError, match="influence must be 'inverse_distance' or 'paper'"):
        ParametricDMP(influence="nearest").fit(demos)
    with pytest.raises(ValidationError, match="group_radius must be finite and > 0"):
        ParametricDMP(group_radius=0.0).fit(demos)
    with pytest.raises(ValidationError, match="demos is empty"):
        ParametricDMP().fit([])
    with pytest.raises(ValidationError, match="kp_max"):
        ParametricDMP(dmp=AttractorDMP(kp_min=5.0, kp_max=1.0)).fit(demos)


def test_bad_reproduction_inputs():
    p = ParametricDMP()
    with pytest.raises(ValidationError, match="not fitted; call fit"):
        p.influences([0, 0, 0])
    rng = np.random.default_rng(10)
    p.fit(regime_demos(rng, [(0, 0, 0), (0, 8, 0)]))
    with pytest.raises(ValidationError, match="call reset\\(q\\) with the regime parameter before step"):
        p.step(np.zeros(2), np.zeros(2), 0.01)
    with pytest.raises(ValidationError, match="Expected q with 3 elements"):
        p.reset([0.0, 1.0])
    with pytest.raises(ValidationError, match="q contains NaN"):
        p.influences([np.nan, 0, 0])
    with pytest.raises(ValidationError, match="Expected x0 with 2 elements"):
        p.rollout([0.0], [0, 0, 0])
    with pytest.raises(ValidationError, match="duration must be finite and > 0"):
        p.rollout([0.0, 0.0], [0, 0, 0], duration=0.0)
    p.reset([0, 0, 0])
    with pytest.raises(ValidationError, match="Expected x with 2 elements"):
        p.step(np.zeros(3), np.zeros(2), 0.01)
    p.step(np.zeros(2), np.zeros(2), 0.01)
    with pytest.raises(ValidationError, match="x or xd contains NaN"):
        p.step(np.array([0.0, np.inf]), np.zeros(2), 0.01)


def test_bad_model_data():
    rng = np.random.default_rng(11)
    p = ParametricDMP().fit(regime_demos(rng, [(0, 0, 0), (0, 8, 0)]))
    d = p.to_data()
    with pytest.raises(ValidationError, match="expected model data of kind 'pdmp', got 'dmp'"):
        ParametricDMP.from_data(ModelData("dmp", 1, d.params, d.arrays))
    with pytest.raises(ValidationError, match="newer than"):
        ParametricDMP.from_data(ModelData("pdmp", 7, d.params, d.arrays))
    arrays = {k: v for k, v in d.arrays.items() if k != "params"}
    with pytest.raises(ValidationError, match="'pdmp' model data is incomplete or malformed"):
        ParametricDMP.from_data(ModelData("pdmp", 1, d.params, arrays))


def test_set_parameter_keeps_the_phase_and_switches_strategy():
    rng = np.random.default_rng(12)
    p = ParametricDMP(dmp=AttractorDMP(**KP)).fit(regime_demos(rng, [(0, 0, 0), (0, 8, 0)]))
    q0, q1 = p.params_[0], p.params_[1]
    p.reset(q0)
    x, xd = np.zeros(2), np.zeros(2)
    for _ in range(100):
        x, xd = p.step(x, xd, 0.01)
    phase = p._engine.time * p._engine.rate
    p.set_parameter(q1)
    assert np.isclose(p._engine.time * p._engine.rate, phase)
    x2, xd2 = p.step(x, xd, 0.01)
    assert np.abs(xd2 - xd).max() < 0.5  # no jump in the commanded velocity
    for _ in range(2000):
        x, xd = p.step(x, xd, 0.01)
    assert np.linalg.norm(x - p.dmps_[1].goal_) < 1e-3
    p.set_parameter(q0)  # unchanged parameter: same engine terms
    with pytest.raises(ValidationError, match="Expected q with 3 elements"):
        p.set_parameter([1.0])
    plain = ParametricDMP(dmp=AttractorDMP(adapt_start=False, **KP)).fit(regime_demos(rng, [(0, 0, 0), (0, 8, 0)]))
    plain.reset(q0)
    plain.set_parameter(q1)  # before any step, without start adaptation
    assert np.all(np.isfinite(plain.step(np.zeros(2), np.zeros(2), 0.01)[0]))
    fresh = ParametricDMP(dmp=AttractorDMP(**KP)).fit(regime_demos(rng, [(0, 0, 0)]))
    with pytest.raises(ValidationError, match="call reset\\(q\\) with the regime parameter before set_parameter"):
        fresh.set_parameter([0, 0, 0])


def test_bad_rollout_steps_and_horizon():
    rng = np.random.default_rng(13)
    p = ParametricDMP(dmp=AttractorDMP(**KP)).fit(regime_demos(rng, [(0, 0, 0)]))
    with pytest.raises(ValidationError, match="dt must be finite and > 0"):
        p.rollout([0.0, 0.0], [0, 0, 0], dt=0.0)
    with pytest.raises(ValidationError, match="horizon / dt gives"):
        p.rollout([0.0, 0.0], [0, 0, 0], dt=1e-7, horizon=10.0)
    with pytest.raises(ValidationError, match="horizon must be finite and > 0"):
        p.rollout([0.0, 0.0], [0, 0, 0], horizon=-1.0)
    with pytest.raises(ValidationError, match="Expected xd0 with 2 elements"):
        p.rollout([0.0, 0.0], [0, 0, 0], xd0=[0.0])


# ------------------------------------------------------------- scikit-learn contract
def test_follows_the_scikit_learn_estimator_contract():
    from sklearn.base import BaseEstimator, clone

    p = ParametricDMP(dmp=AttractorDMP(10, **KP), influence="inverse_square", group_radius=2.0)
    assert isinstance(p, BaseEstimator)
    assert p.get_params()["influence"] == "inverse_square" and p.get_params()["dmp__n_gaussians"] == 10
    assert set(p.get_params(deep=False)) == {"dmp", "influence", "group_radius"}
    assert not [k for k in vars(p) if k.endswith("_")], "__init__ stores parameters only"
    rng = np.random.default_rng(11)
    demos = regime_demos(rng, [(0, 0, 0), (0, 8, 0)])
    assert p.fit(demos) is p
    fitted = {k for k in vars(p) if not k.startswith("_") and k not in p.get_params()}
    assert fitted and all(k.endswith("_") for k in fitted), fitted
    c = clone(p)
    assert c.dmp is not p.dmp and c.dmp.get_params() == p.dmp.get_params() and not hasattr(c, "dmps_")
    assert {k: v for k, v in c.get_params().items() if k != "dmp"} == {
        k: v for k, v in p.get_params().items() if k != "dmp"
    }
    assert all(m is not p.dmp and m.get_params() == p.dmp.get_params() for m in p.dmps_), "clones of the template"
    c.fit(demos)
    q = [0.0, 3.0, 0.0]
    assert np.array_equal(c.rollout(np.zeros(2), q), p.rollout(np.zeros(2), q))
    with pytest.raises(ValidationError, match="influence must be"):
        clone(p).set_params(influence="softmax").fit(demos)


def test_influence_can_change_on_a_fitted_model():
    """The influence mode acts at reproduction only: set_params on a fitted model re-weights it."""
    rng = np.random.default_rng(12)
    p = ParametricDMP(dmp=AttractorDMP(**KP)).fit(regime_demos(rng, [(0, 0, 0), (0, 8, 0)]))
    q = [0.0, 2.0, 0.0]
    d = np.linalg.norm(p.params_ - np.asarray(q)[None, :], axis=1)
    before = p.influences(q)
    np.testing.assert_allclose(before, (1 / d) / np.sum(1 / d), rtol=1e-12)
    p.set_params(influence="inverse_square")
    np.testing.assert_allclose(p.influences(q), (1 / d**2) / np.sum(1 / d**2), rtol=1e-12)
    assert p.influences(q)[0] > before[0] > 0.5  # leans harder on the nearest group


@given(st.lists(st.one_of(st.just(0.0), st.floats(1e-3, 50.0)), min_size=1, max_size=6))
def test_inverse_square_influences_sum_to_one_and_order_like_distances(d):
    m = influence_weights(d, "inverse_square")
    assert np.all(m >= 0) and abs(m.sum() - 1.0) < 1e-12
    d = np.asarray(d)
    if d.min() > 0:
        oracle = (1 / d**2) / np.sum(1 / d**2)
        np.testing.assert_allclose(m, oracle, rtol=1e-9)
    else:
        np.testing.assert_allclose(m[d > 0], 0.0)  # an exact match takes every weight
    i, j = np.argmin(d), np.argmax(d)
    assert m[i] >= m[j]


def test_square_regime_matrix_groups_without_a_warning():
    """Three demos with 3-vector regimes, all calm: one group, no 'distance matrix' guess."""
    import warnings

    rng = np.random.default_rng(13)
    demos = regime_demos(rng, [(0, 0, 0)], per=3)
    demos = [demo(d.t, d.x, regime=[0.0, 0.0, 0.0]) for d in demos]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        p = ParametricDMP(dmp=AttractorDMP(**KP)).fit(demos)
    assert p.groups_ == ("g0",)


def test_the_former_keywords_still_build_the_template_with_a_deprecation_warning():
    """ParametricDMP(n_gaussians=..., kp_min=...) is ParametricDMP(dmp=AttractorDMP(...)), with a warning."""
    rng = np.random.default_rng(21)
    demos = regime_demos(rng, [(0, 0, 0), (0, 8, 0)])
    new = ParametricDMP(dmp=AttractorDMP(8, adapt_start=False, **KP), influence="inverse_square").fit(demos)
    with pytest.warns(DeprecationWarning, match=r"ParametricDMP\(dmp=AttractorDMP\(n_gaussians=8, kp_min=20.0"):
        old = ParametricDMP(8, adapt_start=False, influence="inverse_square", **KP)
    with pytest.warns(DeprecationWarning, match="deprecated"):
        old_kw = ParametricDMP(n_gaussians=8, adapt_start=False, influence="inverse_square", **KP)
    for p in (old, old_kw):
        assert p.dmp.get_params() == new.dmp.get_params() and p.influence == "inverse_square"
        p.fit(demos)
        q = [0.0, 3.0, 0.0]
        assert np.array_equal(p.rollout(np.zeros(2), q), new.rollout(np.zeros(2), q))
        assert p.to_data().params == new.to_data().params
    with pytest.raises(TypeError, match="unexpected keyword"):
        ParametricDMP(n_gaussian=8)


def test_the_template_must_be_an_attractor_dmp():
    demos = regime_demos(np.random.default_rng(2), [(0, 0, 0), (0, 8, 0)])
    from cogskills.skills import GMMSkill

    with pytest.raises(ValidationError, match="dmp must be an AttractorDMP"):
        ParametricDMP(dmp=GMMSkill()).fit(demos)


def test_a_stored_model_keeps_its_template():
    """The template's settings, auto candidates included, come back from the stored form."""
    demos = regime_demos(np.random.default_rng(4), [(0, 0, 0), (0, 8, 0)])
    tpl = AttractorDMP(6, width=1.5, auto_gaussians=(4, 6), **KP)
    p = ParametricDMP(dmp=tpl, group_radius=3.0).fit(demos)
    back = model_from_data(p.to_data())
    assert back.dmp.get_params() == tpl.get_params() and back.group_radius == 3.0
    assert back.to_data().params == p.to_data().params
