"""AttractorDMP: analytic cases, documented choices, closed loop, round trip, validation."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cogskills import Demonstration, ModelData
from cogskills._serial import model_from_data
from cogskills.geometry import wrap_angle
from cogskills.skills import AttractorDMP
from cogskills.validation import ValidationError

#: stiff enough for the 4 s test movements: sqrt(kp) * T >= 20 (docs/dmp.md)
KP = {"kp_min": 20.0, "kp_max": 100.0}


def demo(t, x, **kw) -> Demonstration:
    x = np.asarray(x, float)
    if x.ndim == 1:
        x = x[:, None]
    kw.setdefault("dof_names", [f"q{i}" for i in range(x.shape[1])])
    return Demonstration(t, x, action="push", object="box", grasp="front", **kw)


def minjerk(n: int) -> np.ndarray:
    s = np.linspace(0.0, 1.0, n)
    return 10 * s**3 - 15 * s**4 + 6 * s**5


def line_demos(a=(0.0, 0.0), b=(1.0, 2.0), T=5.0, n=251, durations=(1.0,)):
    a, b = np.asarray(a), np.asarray(b)
    out = []
    for c in durations:
        t = np.linspace(0.0, T * c, n)
        out.append(demo(t, a + minjerk(n)[:, None] * (b - a)))
    return out


def sine_demos(rng, m=5, n=301, T=4.0):
    out = []
    for _ in range(m):
        t = np.linspace(0.0, T * rng.uniform(0.9, 1.1), n)
        s = np.linspace(0, 1, n)
        off = rng.normal(scale=0.05, size=2)
        x = np.column_stack([s * 2 + off[0] * (1 - s), np.sin(2 * np.pi * s) + off[1] * (1 - s)])
        out.append(demo(t, x))
    return out


def point_line_distance(p, a, b):
    a, b = np.asarray(a), np.asarray(b)
    u = (b - a) / np.linalg.norm(b - a)
    d = p - a
    return np.linalg.norm(d - (d @ u)[:, None] * u, axis=1)


# --------------------------------------------------------------------- analytic
def test_straight_line_is_reproduced():
    demos = line_demos(durations=(1.0, 1.0, 1.0))
    m = AttractorDMP().fit(demos)
    y = m.rollout([0.0, 0.0], dt=0.01)
    assert y.shape == (501, 2)
    assert point_line_distance(y, (0, 0), (1, 2)).max() < 1e-6  # stays on the line
    ref = demos[0].x[::1]
    truth = np.interp(np.linspace(0, 1, 501), np.linspace(0, 1, ref.shape[0]), ref[:, 1])
    assert np.abs(y[:, 1] - truth).max() < 0.02 * 2.0  # follows the demonstrated profile
    assert np.linalg.norm(y[-1] - [1.0, 2.0]) < 0.01


def test_goal_is_reached_and_held_after_the_last_gaussian():
    m = AttractorDMP().fit(line_demos())
    assert np.allclose(m.mu_[-1], m.goal_)
    assert np.allclose(m.goal_, [1.0, 2.0])
    y = m.rollout([0.0, 0.0], dt=0.01, horizon=10 * m.duration_)
    assert np.linalg.norm(y[-1] - m.goal_) < 1e-6


@pytest.mark.parametrize("adapt", [True, False])
def test_perturbed_start_converges(adapt):
    m = AttractorDMP(adapt_start=adapt).fit(line_demos(durations=(1.0, 1.05, 0.95)))
    ref = m.rollout([0.0, 0.0], dt=0.01, horizon=10 * m.duration_)
    y = m.rollout([0.4, -0.3], dt=0.01, horizon=10 * m.duration_)
    gap = np.linalg.norm(y - ref, axis=1)
    assert gap[0] == pytest.approx(0.5)
    assert gap[-1] < 1e-6 and np.linalg.norm(y[-1] - m.goal_) < 1e-6


def test_start_adaptation_removes_the_start_transient():
    rng = np.random.default_rng(3)
    demos = sine_demos(rng)
    delta = np.array([0.3, -0.2])
    x0 = np.mean([d.x[0] for d in demos], axis=0) + delta
    s = np.linspace(0, 1, 401)
    res = []
    for adapt in (True, False):
        m = AttractorDMP(adapt_start=adapt, **KP).fit(demos)
        y = m.rollout(x0, dt=m.duration_ / 400)
        mean = m.rollout(m.start_, dt=m.duration_ / 400)
        fade = 1 - 3 * s**2 + 2 * s**3  # the documented displacement profile
        res.append(np.abs(y - (mean + fade[:, None] * delta)).max())
    assert res[0] < 0.3 * res[1]
    # with no offset both are the same model
    a = AttractorDMP(adapt_start=True).fit(demos)
    b = AttractorDMP(adapt_start=False).fit(demos)
    assert np.allclose(a.rollout(a.start_), b.rollout(b.start_), atol=1e-12)


def yaw_demos(branch_shift=(0.0, 0.0, 0.0)):
    out = []
    for k, sh in enumerate(branch_shift):
        t = np.linspace(0.0, 10.0, 201)
        ang = math.radians(170) + minjerk(201) * math.radians(20 + k)  # 170 deg -> 190+k deg
        out.append(demo(t, wrap_angle(ang) + sh, angular=[True], dof_names=["yaw"]))
    return out


@pytest.mark.parametrize("start_deg", [170.0, -190.0, 530.0, -175.0])
def test_wrapped_angles_never_spin_the_long_way(start_deg):
    m = AttractorDMP().fit(yaw_demos(branch_shift=(0.0, 2 * np.pi, -2 * np.pi)))
    y = m.rollout([math.radians(start_deg)], dt=0.05, horizon=2 * m.duration_)
    assert np.all((y >= -np.pi) & (y < np.pi))
    u = np.unwrap(y[:, 0])
    u += 2 * np.pi * np.round((math.radians(175) - u[0]) / (2 * np.pi))
    assert u.min() > math.radians(160) and u.max() < math.radians(200)
    assert abs(wrap_angle(y[-1, 0] - math.radians(-169))) < math.radians(1)


def test_closed_loop_step_with_wrapped_measurements_takes_the_short_way():
    m = AttractorDMP().fit(yaw_demos())
    m.reset()
    x, xd = np.array([math.radians(170)]), np.zeros(1)
    seen = []
    for _ in range(400):
        x, xd = m.step(x, xd, 0.05)
        assert -np.pi <= x[0] < np.pi
        seen.append(x[0])
    u = np.unwrap(seen)
    assert u.min() > math.radians(160) and u.max() < math.radians(200)


def test_acceleration_reference_matches_the_engine():
    rng = np.random.default_rng(0)
    m = AttractorDMP(n_gaussians=7).fit(sine_demos(rng))
    x, xd = np.array([0.3, 0.1]), np.array([0.2, -0.1])
    for t in (0.0, 1.3, 3.9, 10.0):
        acc = m.acceleration(t, x, xd)
        eng = m._build_engine(m.duration_)
        dt = 1e-3
        Phi = eng.transitions(np.array([t]), dt)[0]
        v = np.r_[x, xd, 1.0]
        acc_engine = (Phi @ v)[2:] - xd
        assert np.allclose(acc_engine / dt, acc, rtol=1e-9, atol=1e-9)


# ----------------------------------------------------------- documented choices
def test_time_gaussians_width_and_partition_of_unity():
    m = AttractorDMP(n_gaussians=11, width=1.0).fit(line_demos())
    assert m.sigma_ == pytest.approx(1.0 / 10)
    assert np.allclose(m.centres_, np.linspace(0, 1, 11))
    phi = np.linspace(-0.2, 1 + 25 * m.sigma_, 301)
    h = m.weights(phi)
    assert np.allclose(h.sum(axis=1), 1.0)
    assert np.array_equal(np.argmax(m.weights(m.centres_), axis=1), np.arange(11))
    assert h[-1, -1] > 1 - 1e-9  # beyond the end the last (goal) Gaussian holds the weight


def test_canonical_system_decays_and_alpha_follows_the_duration():
    m = AttractorDMP(s_end=0.01).fit(line_demos(T=4.0))
    assert m.duration_ == pytest.approx(4.0)
    assert m.alpha_ == pytest.approx(-math.log(0.01) / 4.0)
    t = np.linspace(0, 4.0, 9)
    assert np.allclose(m.phase(t), t / 4.0)
    assert np.allclose(m.phase(t, duration=8.0), t / 8.0)
    m2 = AttractorDMP(s_end=0.01).fit(line_demos(T=4.0, durations=(0.5, 1.5)))
    assert m2.duration_ == pytest.approx(4.0)  # mean of 2 s and 6 s


def test_duration_time_scales_the_same_path():
    rng = np.random.default_rng(1)
    m = AttractorDMP().fit(sine_demos(rng))
    x0 = m.start_ + 0.1
    a = m.rollout(x0, duration=m.duration_, dt=0.01)
    b = m.rollout(x0, duration=2 * m.duration_, dt=0.02)
    n = min(len(a), len(b))
    assert np.allclose(a[:n], b[:n], rtol=1e-9, atol=1e-9)


def test_length_units_do_not_matter():
    rng = np.random.default_rng(2)
    demos = sine_demos(rng)
    mm = [demo(d.t, d.x * 1000.0) for d in demos]
    a = AttractorDMP().fit(demos)
    b = AttractorDMP().fit(mm)
    assert np.allclose(a.stiffness_, b.stiffness_, rtol=1e-6)
    ya = a.rollout([0.1, 0.2])
    yb = b.rollout([100.0, 200.0])
    assert np.allclose(yb, 1000.0 * ya, rtol=1e-6, atol=1e-6)


def test_stiffness_in_range_and_symmetric():
    rng = np.random.default_rng(4)
    m = AttractorDMP(kp_min=0.7, kp_max=3.1).fit(sine_demos(rng))
    ev = np.linalg.eigvalsh(m.stiffness_)
    assert ev.min() >= 0.7 - 1e-9 and ev.max() <= 3.1 + 1e-9
    assert ev.min() == pytest.approx(0.7) and ev.max() == pytest.approx(3.1)
    assert np.allclose(m.stiffness_, np.swapaxes(m.stiffness_, 1, 2))
    dv = np.linalg.eigvalsh(m.damping_)
    assert np.allclose(np.sort(dv, axis=1), np.sort(2 * np.sqrt(ev), axis=1))
    # stiffer where the demonstrations agree: the larger eigenvalue of K_i
    # belongs to the direction of the smaller residual variance
    i = 5
    w, V = np.linalg.eigh(m.covariances_[i])
    kv = V.T @ m.stiffness_[i] @ V
    assert kv[0, 0] >= kv[1, 1]


def test_consistent_centres_reproduce_better_than_the_paper_fit():
    rng = np.random.default_rng(5)
    demos = sine_demos(rng)
    errs = {}
    for mode in ("consistent", "paper"):
        m = AttractorDMP(centres=mode, adapt_start=False, **KP).fit(demos)
        y = m.rollout(m.start_, dt=m.duration_ / 300)
        mean = np.mean([d.x for d in demos], axis=0)
        errs[mode] = np.linalg.norm(y - mean, axis=1).mean()
    assert errs["consistent"] < 0.5 * errs["paper"]


def test_auto_choice_by_cross_validation():
    rng = np.random.default_rng(6)
    m = AttractorDMP("auto", auto_gaussians=(3, 12), auto_stiffness=(1.0, 8.0)).fit(sine_demos(rng, m=4))
    assert set(m.cv_scores_) == {(3, 1.0), (3, 8.0), (12, 1.0), (12, 8.0)}
    best = min(m.cv_scores_, key=m.cv_scores_.get)
    assert (m.n_gaussians_, m.kp_max_ / 2.5) == best
    assert best[0] == 12  # 3 Gaussians cannot follow a full sine period
    one = AttractorDMP("auto").fit(sine_demos(rng, m=1))
    assert one.n_gaussians_ == 15 and one.cv_scores_ is None


# ------------------------------------------------------------------ closed loop
def test_step_loop_equals_rollout_and_returns_position_and_velocity():
    rng = np.random.default_rng(7)
    m = AttractorDMP().fit(sine_demos(rng))
    x0 = m.start_ + np.array([0.05, -0.05])
    y = m.rollout(x0, dt=0.01, horizon=1.5 * m.duration_)
    m.reset()
    x, xd = x0.copy(), np.zeros(2)
    xs, prev = [x], x
    for _ in range(len(y) - 1):
        x, xd = m.step(x, xd, 0.01)
        assert np.allclose(x, prev + 0.01 * xd)  # semi-implicit Euler: x' = x + dt xd'
        prev = x
        xs.append(x)
    assert np.allclose(np.array(xs), y, rtol=0, atol=1e-10)


def test_step_accepts_lists_and_variable_dt_and_reset_restarts():
    rng = np.random.default_rng(8)
    m = AttractorDMP().fit(sine_demos(rng))
    m.reset()
    x, xd = list(m.start_), [0.0, 0.0]
    for dt in (0.01, 0.02, 0.005) * 50:
        x, xd = m.step(x, xd, dt)
    assert np.all(np.isfinite(x))
    m.reset()
    a = m.step(m.start_, np.zeros(2), 0.01)
    m.reset()
    b = m.step(m.start_, np.zeros(2), 0.01)
    assert np.array_equal(a[0], b[0])


# ------------------------------------------------------------------- round trip
def test_round_trip_gives_identical_rollouts():
    rng = np.random.default_rng(9)
    m = AttractorDMP(n_gaussians=9, kp_min=1.0, kp_max=4.0).fit(sine_demos(rng))
    data = m.to_data()
    assert data.kind == "dmp" and data.schema_version == 1
    data.params_json()
    back = ModelData.from_npz_bytes(data.to_npz_bytes())
    m2 = model_from_data(back)
    assert isinstance(m2, AttractorDMP)
    x0 = m.start_ + 0.1
    assert np.array_equal(m.rollout(x0), m2.rollout(x0))
    assert np.array_equal(m.stiffness_, m2.stiffness_)
    m.reset()
    m2.reset()
    assert np.array_equal(m.step(x0, np.zeros(2), 0.01)[1], m2.step(x0, np.zeros(2), 0.01)[1])


# ------------------------------------------------------------------- properties
@st.composite
def demo_sets(draw):
    D = draw(st.integers(1, 3))
    M = draw(st.integers(1, 3))
    n = draw(st.integers(5, 40))
    seed = draw(st.integers(0, 2**16))
    rng = np.random.default_rng(seed)
    demos = []
    for _ in range(M):
        T = rng.uniform(0.5, 20.0)
        t = np.sort(rng.uniform(0, T, n))
        t = np.unique(t)
        if t.size < 3:
            t = np.linspace(0, T, n)
        c = rng.normal(size=(3, D))
        s = (t - t[0]) / (t[-1] - t[0])
        x = c[0] + np.outer(s, c[1]) + np.outer(np.sin(3 * s), c[2])
        demos.append(demo(t, x))
    return demos


@settings(max_examples=15)
@given(demo_sets(), st.integers(2, 8), st.floats(0.1, 5.0))
def test_property_shapes_and_invariants(demos, K, kmax):
    D = demos[0].n_dofs
    m = AttractorDMP(n_gaussians=K, kp_min=0.1, kp_max=0.1 + kmax, n_samples=30).fit(demos)
    assert m.mu_.shape == (K, D) and m.stiffness_.shape == (K, D, D)
    ev = np.linalg.eigvalsh(m.stiffness_)
    assert ev.min() >= 0.1 - 1e-9 and ev.max() <= 0.1 + kmax + 1e-9
    assert np.allclose(m.weights(np.linspace(0, 1.5, 7)).sum(axis=1), 1.0)
    y = m.rollout(demos[0].x[0], dt=m.duration_ / 50, horizon=m.duration_ * 40)
    assert y.shape == (2001, D)
    assert np.all(np.isfinite(y))
    assert np.allclose(y[0], demos[0].x[0])
    # the goal attracts: after many durations the state has settled on it
    assert np.linalg.norm(y[-1] - m.goal_) <= 1e-3 * (1 + np.abs(demos[0].x).max())


# ------------------------------------------------------------------- validation
@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"n_gaussians": "many"}, "n_gaussians must be an int >= 2 or 'auto'"),
        ({"n_gaussians": 1}, "n_gaussians must be an int >= 2"),
        ({"n_gaussians": 2.5}, "n_gaussians must be an int >= 2"),
        ({"kp_min": 0.0}, "kp_min must be finite and > 0"),
        ({"kp_min": 3.0, "kp_max": 1.0}, r"kp_max \(1.0\) must be >= kp_min \(3.0\)"),
        ({"kp_max": float("nan")}, "kp_max must be finite"),
        ({"width": -1.0}, "width must be finite and > 0"),
        ({"s_end": 1.5}, r"s_end must lie in \(0, 1\)"),
        ({"n_samples": 2}, "n_samples must be an int >= 3"),
        ({"centres": "mean"}, "centres must be 'consistent' or 'paper'"),
        ({"reg": -1.0}, "reg must be finite and >= 0"),
        ({"n_gaussians": "auto", "auto_gaussians": ()}, "auto_gaussians must be a non-empty list"),
        ({"n_gaussians": "auto", "auto_gaussians": (1, 4)}, "auto_gaussians must be a non-empty list of ints >= 2"),
        ({"n_gaussians": "auto", "auto_stiffness": ()}, "auto_stiffness must be a non-empty list"),
        ({"n_gaussians": "auto", "auto_stiffness": (1.0, -2.0)}, "auto_stiffness must be finite and > 0"),
    ],
)
def test_bad_parameters(kwargs, match):
    with pytest.raises(ValidationError, match=match):
        AttractorDMP(**kwargs).fit(line_demos())


def test_bad_demonstrations():
    good = line_demos()[0]
    with pytest.raises(ValidationError, match="demos is empty; pass at least one"):
        AttractorDMP().fit([])
    with pytest.raises(ValidationError, match=r"demos\[1\] is a ndarray, not a Demonstration"):
        AttractorDMP().fit([good, np.zeros((3, 2))])
    with pytest.raises(ValidationError, match="must be a list of Demonstration"):
        AttractorDMP().fit(5)
    two = demo([0.0, 1.0], [[0.0, 0.0], [1.0, 1.0]])
    with pytest.raises(ValidationError, match=r"demos\[1\] has 2 samples; a DMP needs at least 3"):
        AttractorDMP().fit([good, two])
    other = demo(good.t, good.x, dof_names=["a", "b"])
    with pytest.raises(ValidationError, match=r"demos\[1\] has DoFs \('a', 'b'\)"):
        AttractorDMP().fit([good, other])
    ang = demo(good.t, good.x, angular=[True, False])
    with pytest.raises(ValidationError, match=r"demos\[1\] flags angular DoFs"):
        AttractorDMP().fit([good, ang])


def test_bad_reproduction_inputs():
    m = AttractorDMP()
    with pytest.raises(ValidationError, match="not fitted; call fit"):
        m.rollout([0.0, 0.0])
    m.fit(line_demos())
    with pytest.raises(ValidationError, match="Expected x0 with 2 elements, got 3"):
        m.rollout([0.0, 0.0, 0.0])
    with pytest.raises(ValidationError, match="x0 contains NaN"):
        m.rollout([np.nan, 0.0])
    with pytest.raises(ValidationError, match="dt must be finite and > 0"):
        m.rollout([0.0, 0.0], dt=0.0)
    with pytest.raises(ValidationError, match="duration must be finite and > 0"):
        m.rollout([0.0, 0.0], duration=-1.0)
    with pytest.raises(ValidationError, match="horizon / dt gives"):
        m.rollout([0.0, 0.0], dt=1e-7, horizon=10.0)
    with pytest.raises(ValidationError, match=r"Expected xd0 with 2 elements"):
        m.rollout([0.0, 0.0], xd0=[0.0])
    m.reset()
    with pytest.raises(ValidationError, match="Expected x with 2 elements, got 1"):
        m.step(np.zeros(1), np.zeros(2), 0.01)
    with pytest.raises(ValidationError, match="Expected xd with 2 elements, got 3"):
        m.step(np.zeros(2), np.zeros(3), 0.01)
    with pytest.raises(ValidationError, match="dt must be finite and > 0"):
        m.step(np.zeros(2), np.zeros(2), -0.01)
    m.step(np.zeros(2), np.zeros(2), 0.01)  # past the start adaptation: the fast path
    with pytest.raises(ValidationError, match="x or xd contains NaN or infinite values"):
        m.step(np.array([np.nan, 0.0]), np.zeros(2), 0.01)
    with pytest.raises(ValidationError, match="xd contains NaN"):
        m.step([0.0, 0.0], [np.inf, 0.0], 0.01)


def test_bad_model_data():
    m = AttractorDMP().fit(line_demos())
    d = m.to_data()
    with pytest.raises(ValidationError, match="expected model data of kind 'dmp', got 'gmm'"):
        AttractorDMP.from_data(ModelData("gmm", 1, d.params, d.arrays))
    with pytest.raises(ValidationError, match="schema version 99, newer than"):
        AttractorDMP.from_data(ModelData("dmp", 99, d.params, d.arrays))
    arrays = dict(d.arrays)
    del arrays["stiffness"]
    with pytest.raises(ValidationError, match="'dmp' model data is incomplete or malformed"):
        AttractorDMP.from_data(ModelData("dmp", 1, d.params, arrays))


def test_lasa_benchmark_runs_and_keeps_its_accuracy():
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "benchmarks" / "lasa.py"
    spec = importlib.util.spec_from_file_location("lasa_benchmark", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    out = mod.run_shape("Line", methods=("ours_dmp",))
    res = out["results"]["ours_dmp"]
    assert len(res) == 7
    rmse = np.median([r for r, _ in res])
    final = np.median([f for _, f in res])
    assert rmse < 2.8 and final < 0.5  # measured 2.50 and ~0.06 (docs/dmp.md)


def test_bad_reference_and_reset_inputs():
    m = AttractorDMP().fit(line_demos())
    with pytest.raises(ValidationError, match="Expected x with 2 elements along axis 0"):
        m.acceleration(0.0, [0.0], [0.0, 0.0])
    with pytest.raises(ValidationError, match="Expected xd with 2 elements along axis 0"):
        m.acceleration(0.0, [0.0, 0.0], [0.0, 0.0, 1.0])
    with pytest.raises(ValidationError, match="duration must be finite and > 0"):
        m.reset(duration=0.0)
    with pytest.raises(ValidationError, match="phi contains NaN"):
        m.weights([np.nan])


# ------------------------------------------------------------ estimator contract
def _public_state(model):
    return {k for k in vars(model) if not k.startswith("_")}


def test_estimator_contract_clone_refit_and_params():
    """BaseEstimator: clone gives an unfitted copy that refits to the same model; set_params checks names."""
    from sklearn.base import BaseEstimator, clone

    demos = sine_demos(np.random.default_rng(11), m=3)
    est = AttractorDMP(8, width=1.5, auto_gaussians=[4, 8], **KP)
    assert isinstance(est, BaseEstimator)
    params = est.get_params()
    assert set(params) == {
        "n_gaussians",
        "kp_min",
        "kp_max",
        "width",
        "s_end",
        "n_samples",
        "centres",
        "reg",
        "adapt_start",
        "auto_gaussians",
        "auto_stiffness",
    }
    assert _public_state(est) == set(params)  # __init__ stores its parameters and nothing else
    fitted = est.fit(demos)
    assert fitted is est
    # every attribute fit adds ends in "_"
    assert all(k.endswith("_") for k in _public_state(fitted) - set(params))
    twin = clone(fitted)
    assert twin.get_params() == fitted.get_params() and not hasattr(twin, "mu_")
    assert twin.fit(demos) is twin
    for name in (
        "centres_",
        "mu_",
        "stiffness_",
        "damping_",
        "covariances_",
        "goal_",
        "start_",
        "start_basis_",
        "angular_",
    ):
        np.testing.assert_array_equal(getattr(twin, name), getattr(fitted, name))
    assert (twin.duration_, twin.sigma_, twin.dof_names_) == (fitted.duration_, fitted.sigma_, fitted.dof_names_)
    x0 = fitted.start_ + 0.03
    np.testing.assert_array_equal(twin.rollout(x0), fitted.rollout(x0))
    # set_params: known names change, an unknown name changes nothing
    assert est.set_params(n_gaussians=6, width=1.0) is est and est.n_gaussians == 6
    with pytest.raises(ValidationError, match="unknown parameter 'foo' for AttractorDMP; valid: adapt_start"):
        est.set_params(n_gaussians=9, foo=1)
    assert est.n_gaussians == 6
    # bad values are stored as given and refused by fit
    with pytest.raises(ValidationError, match="n_gaussians must be an int >= 2"):
        clone(AttractorDMP(n_gaussians=1)).fit(demos)


def test_clone_of_an_automatic_choice_makes_the_same_choice():
    from sklearn.base import clone

    demos = sine_demos(np.random.default_rng(12), m=3)
    auto = AttractorDMP("auto", auto_gaussians=(4, 10), auto_stiffness=(1.0, 8.0)).fit(demos)
    twin = clone(auto).fit(demos)
    assert twin.n_gaussians == "auto"
    assert (twin.n_gaussians_, twin.kp_min_, twin.kp_max_) == (auto.n_gaussians_, auto.kp_min_, auto.kp_max_)
    assert twin.cv_scores_ == auto.cv_scores_
    np.testing.assert_array_equal(twin.mu_, auto.mu_)
