"""GMMSkill and gmr_predict: oracles (gmr, closed forms, scikit-learn), properties, data, errors."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from cogskills import Demonstration, ModelData, ValidationError, model_from_data
from cogskills.skills import GMMSkill, gmr_predict

gmr = pytest.importorskip("gmr")


# --------------------------------------------------------------------------- helpers
def random_gmm(rng: np.random.Generator, k: int, n: int, scale: float = 1.0):
    """Well-conditioned random mixture parameters."""
    a = rng.normal(size=(k, n, n))
    cov = a @ np.swapaxes(a, 1, 2) / n + 0.1 * np.eye(n)
    means = rng.normal(scale=scale, size=(k, n))
    priors = rng.dirichlet(np.ones(k))
    return priors, means, cov


def gmr_oracle_cov(g, in_idx, x):
    """Moment-matched covariance of gmr's conditional mixture at one point."""
    cond = g.condition(in_idx, x)
    mean = cond.priors @ cond.means
    dev = cond.means - mean
    return mean, np.einsum("k,kij->ij", cond.priors, cond.covariances) + np.einsum("k,ki,kj->ij", cond.priors, dev, dev)


def demo(t, x, names=("x", "y"), **kw):
    return Demonstration(t, x, action="push", object="box", grasp="front", dof_names=names, **kw)


# --------------------------------------------------------------------------- gmr oracle
@pytest.mark.parametrize("n_in", [1, 2, 3])
def test_gmr_matches_gmr_package_means_and_covariances(rng, n_in):
    k, n_out = 10, 6
    priors, means, cov = random_gmm(rng, k, n_in + n_out)
    X = rng.normal(size=(1000, n_in))
    peer = gmr.GMM(n_components=k, priors=priors, means=means, covariances=cov)
    in_idx = np.arange(n_in)
    skill = GMMSkill.from_parameters(
        priors, means, cov, [f"i{j}" for j in range(n_in)], [f"o{j}" for j in range(n_out)]
    )
    mean, covs = skill.predict(X, return_cov=True)
    assert mean.shape == (1000, n_out) and covs.shape == (1000, n_out, n_out)
    assert np.max(np.abs(mean - peer.predict(in_idx, X))) <= 1e-8
    for j in range(0, 1000, 50):
        m_ref, c_ref = gmr_oracle_cov(peer, in_idx, X[j])
        assert np.max(np.abs(mean[j] - m_ref)) <= 1e-8
        assert np.max(np.abs(covs[j] - c_ref)) <= 1e-8
    # the plain function gives the same numbers
    fm, fc = gmr_predict(priors, means, cov, in_idx, np.arange(n_in, n_in + n_out), X, return_cov=True)
    np.testing.assert_array_equal(fm, mean)
    np.testing.assert_array_equal(fc, covs)
    np.testing.assert_array_equal(skill.predict(X), mean)


def test_gmr_inputs_anywhere_in_the_columns(rng):
    """gmr_predict accepts any disjoint input/output index sets, not only inputs first."""
    priors, means, cov = random_gmm(rng, 4, 5)
    X = rng.normal(size=(30, 2))
    in_idx, out_idx = [3, 1], [0, 4, 2]
    peer = gmr.GMM(n_components=4, priors=priors, means=means, covariances=cov)
    # gmr orders outputs ascending: (0, 2, 4)
    ours = gmr_predict(priors, means, cov, in_idx, out_idx, X)
    ref = peer.predict(np.array(in_idx), X)
    np.testing.assert_allclose(ours[:, [0, 2, 1]], ref, atol=1e-10, rtol=0)


# --------------------------------------------------------------------------- closed forms
def test_one_component_is_gaussian_conditioning(rng):
    priors, means, cov = random_gmm(rng, 1, 4)
    in_idx, out_idx = np.array([0, 1]), np.array([2, 3])
    X = rng.normal(size=(25, 2))
    mean, covs = gmr_predict(priors, means, cov, in_idx, out_idx, X, return_cov=True)
    s_ii = cov[0][np.ix_(in_idx, in_idx)]
    s_oi = cov[0][np.ix_(out_idx, in_idx)]
    s_oo = cov[0][np.ix_(out_idx, out_idx)]
    expect_mean = means[0, out_idx] + np.linalg.solve(s_ii, (X - means[0, in_idx]).T).T @ s_oi.T
    expect_cov = s_oo - s_oi @ np.linalg.solve(s_ii, s_oi.T)
    np.testing.assert_allclose(mean, expect_mean, atol=1e-12, rtol=0)
    for c in covs:
        np.testing.assert_allclose(c, expect_cov, atol=1e-12, rtol=0)


def test_two_separated_components_closed_form():
    """Near a component GMR is that component's line; midway it is the average."""
    priors = np.array([0.5, 0.5])
    means = np.array([[-10.0, 1.0], [10.0, -3.0]])
    cov = np.array([[[1.0, 0.5], [0.5, 2.0]], [[1.0, -0.25], [-0.25, 1.0]]])
    X = np.array([[-10.0], [-9.0], [0.0], [9.5]])
    mean, covs = gmr_predict(priors, means, cov, [0], [1], X, return_cov=True)
    # component lines: y = mu_y + (s_xy / s_xx)(x - mu_x), variance s_yy - s_xy^2 / s_xx
    line1 = 1.0 + 0.5 * (X[:, 0] + 10.0)
    line2 = -3.0 - 0.25 * (X[:, 0] - 10.0)
    np.testing.assert_allclose(mean[[0, 1], 0], line1[[0, 1]], atol=1e-12)
    np.testing.assert_allclose(mean[3, 0], line2[3], atol=1e-12)
    np.testing.assert_allclose(covs[0, 0, 0], 2.0 - 0.25, atol=1e-12)
    # at x = 0 both have equal density (same input variance, same distance): h = 1/2 each
    mid = 0.5 * (line1[2] + line2[2])
    np.testing.assert_allclose(mean[2, 0], mid, atol=1e-12)
    spread = 0.5 * ((line1[2] - mid) ** 2 + (line2[2] - mid) ** 2)
    np.testing.assert_allclose(covs[2, 0, 0], 0.5 * (1.75 + 0.9375) + spread, atol=1e-12)


def test_far_queries_do_not_underflow():
    """log-sum-exp: a query far from every component still gets finite output."""
    priors = np.array([0.3, 0.7])
    means = np.array([[0.0, 0.0], [1.0, 5.0]])
    cov = np.array([np.eye(2) * 1e-3, np.eye(2) * 1e-3])
    mean, covs = gmr_predict(priors, means, cov, [0], [1], [[1e4], [-1e4]], return_cov=True)
    assert np.all(np.isfinite(mean)) and np.all(np.isfinite(covs))
    np.testing.assert_allclose(mean[:, 0], [5.0, 0.0], atol=1e-9)
    # beyond what float64 can represent, a clear error instead of NaN
    with pytest.raises(ValidationError, match=r"X\[1\] = \[1e\+200\] is so far from every component"):
        gmr_predict(priors, means, cov, [0], [1], [[0.5], [1e200]])


# --------------------------------------------------------------------------- properties
@st.composite
def gmm_case(draw):
    k = draw(st.integers(1, 5))
    n_in = draw(st.integers(1, 3))
    n_out = draw(st.integers(1, 3))
    m = draw(st.integers(1, 20))
    seed = draw(st.integers(0, 2**31 - 1))
    rng = np.random.default_rng(seed)
    scale = draw(st.sampled_from([0.1, 1.0, 10.0]))
    priors, means, cov = random_gmm(rng, k, n_in + n_out, scale)
    X = rng.normal(scale=scale, size=(m, n_in))
    perm = rng.permutation(k)
    return priors, means, cov, n_in, n_out, X, perm


@given(gmm_case())
def test_property_shapes_symmetric_psd_and_order_invariant(case):
    priors, means, cov, n_in, n_out, X, perm = case
    in_idx, out_idx = np.arange(n_in), np.arange(n_in, n_in + n_out)
    mean, covs = gmr_predict(priors, means, cov, in_idx, out_idx, X, return_cov=True)
    m = X.shape[0]
    assert mean.shape == (m, n_out) and covs.shape == (m, n_out, n_out)
    assert np.all(np.isfinite(mean)) and np.all(np.isfinite(covs))
    np.testing.assert_array_equal(covs, np.swapaxes(covs, 1, 2))
    eig = np.linalg.eigvalsh(covs)
    assert np.all(eig >= -1e-9 * max(1.0, np.abs(cov).max()))
    pm, pc = gmr_predict(priors[perm], means[perm], cov[perm], in_idx, out_idx, X, return_cov=True)
    np.testing.assert_allclose(pm, mean, rtol=1e-9, atol=1e-9 * max(1.0, np.abs(means).max()))
    np.testing.assert_allclose(pc, covs, rtol=1e-9, atol=1e-9 * max(1.0, np.abs(cov).max()))


@given(gmm_case())
def test_property_matches_gmr_package(case):
    """For any random mixture and split, means and covariances equal gmr's (<= 1e-8)."""
    priors, means, cov, n_in, n_out, X, _ = case
    in_idx = np.arange(n_in)
    mean, covs = gmr_predict(priors, means, cov, in_idx, np.arange(n_in, n_in + n_out), X, return_cov=True)
    peer = gmr.GMM(n_components=len(priors), priors=priors, means=means, covariances=cov)
    np.testing.assert_allclose(mean, peer.predict(in_idx, X), atol=1e-8, rtol=0)
    m_ref, c_ref = gmr_oracle_cov(peer, in_idx, X[0])
    np.testing.assert_allclose(mean[0], m_ref, atol=1e-8, rtol=0)
    np.testing.assert_allclose(covs[0], c_ref, atol=1e-8, rtol=0)


@given(st.integers(0, 2**31 - 1), st.integers(1, 4))
def test_property_mean_within_component_means_for_one_input(seed, k):
    """With independent inputs and outputs, the GMR mean is a convex mix of the mu_out."""
    rng = np.random.default_rng(seed)
    priors = rng.dirichlet(np.ones(k))
    means = rng.normal(size=(k, 2))
    cov = np.zeros((k, 2, 2))
    cov[:, 0, 0] = rng.uniform(0.1, 2, size=k)
    cov[:, 1, 1] = rng.uniform(0.1, 2, size=k)
    mean = gmr_predict(priors, means, cov, [0], [1], rng.normal(size=(10, 1)))
    assert np.all(mean >= means[:, 1].min() - 1e-12) and np.all(mean <= means[:, 1].max() + 1e-12)


# --------------------------------------------------------------------------- fitting
def blob_demos(rng, centers, n_per=200, n_demos=3):
    """Demos whose (a, b) samples come from well-separated 2-D Gaussians."""
    out = []
    for _ in range(n_demos):
        pts = np.vstack([c + 0.3 * rng.normal(size=(n_per, 2)) for c in centers])
        rng.shuffle(pts)
        out.append(demo(np.arange(len(pts), dtype=float), pts, names=("a", "b")))
    return out


def test_bic_picks_the_true_count(rng):
    centers = np.array([[0.0, 0.0], [6.0, 0.0], [0.0, 6.0]])
    skill = GMMSkill(n_components="bic", inputs=("a",), outputs=("b",), max_components=6).fit(blob_demos(rng, centers))
    assert skill.n_components_ == 3
    assert skill.bic_.shape == (6,) and int(np.argmin(skill.bic_)) == 2
    np.testing.assert_allclose(np.sort(skill.priors_), [1 / 3] * 3, atol=0.02)


def test_fit_matches_scikit_learn(rng):
    from sklearn.mixture import GaussianMixture

    demos = blob_demos(rng, np.array([[0.0, 0.0], [5.0, 5.0]]), n_per=50, n_demos=2)
    skill = GMMSkill(n_components=2, inputs=("a",), outputs=("b",), random_state=7).fit(demos)
    data = np.vstack([d.x for d in demos])
    ref = GaussianMixture(2, covariance_type="full", reg_covar=1e-6, random_state=7).fit(data)
    # same EM, same seed (BLAS threading may change the last bits only)
    np.testing.assert_allclose(skill.means_, ref.means_, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(skill.covariances_, ref.covariances_, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(skill.priors_, ref.weights_, rtol=1e-10, atol=1e-12)
    assert skill.n_samples_ == 200


def test_fit_time_columns_and_default_outputs(rng):
    t = np.linspace(2.0, 4.0, 101)
    demos = [demo(t, np.column_stack([np.sin(t) + 0.01 * rng.normal(size=101), t**2])) for _ in range(3)]
    skill = GMMSkill(n_components=3, inputs=("s",)).fit(demos)
    assert skill.inputs_ == ("s",) and skill.outputs_ == ("x", "y")
    assert 0.0 <= skill.means_[:, 0].min() and skill.means_[:, 0].max() <= 1.0
    skill_t = GMMSkill(n_components=3, inputs=("t",), outputs=("y",)).fit(demos)
    assert skill_t.means_[:, 0].max() <= 2.0  # time since the demo's start
    # GMR tracks the curve it was fitted to
    pred = skill.predict(np.linspace(0, 1, 11))
    np.testing.assert_allclose(pred[:, 0], np.sin(np.linspace(2, 4, 11)), atol=0.1)


def test_fit_feature_columns(rng):
    n = 120
    t = np.linspace(0, 1, n)
    dist = 1.0 - t
    theta = np.column_stack([t, 2 * t, 0.5 + 0.3 * dist]) + 0.001 * rng.normal(size=(n, 3))
    feats = {"distance": dist, "theta": theta}
    demos = [demo(t, np.column_stack([t, t]), features=feats) for _ in range(2)]
    skill = GMMSkill(n_components=2, inputs=("distance",), outputs=("theta[2]", "theta[0]")).fit(demos)
    pred = skill.predict([[0.0], [1.0]])
    np.testing.assert_allclose(pred[:, 0], [0.5, 0.8], atol=0.02)
    X, Y = skill.columns(demos[0])
    assert X.shape == (n, 1) and Y.shape == (n, 2)


def test_random_state_generator_and_repeatability(rng):
    demos = blob_demos(rng, np.array([[0.0, 0.0], [5.0, 5.0]]), n_per=40, n_demos=2)
    a = GMMSkill(n_components=2, inputs=("a",), outputs=("b",), random_state=3).fit(demos)
    b = GMMSkill(n_components=2, inputs=("a",), outputs=("b",), random_state=3).fit(demos)
    np.testing.assert_array_equal(a.means_, b.means_)
    c = GMMSkill(n_components=2, inputs=("a",), outputs=("b",), random_state=np.random.default_rng(1)).fit(demos)
    assert c.n_components_ == 2


# --------------------------------------------------------------------------- data round trip
def test_round_trip_identical_predictions(rng):
    t = np.linspace(0, 2, 80)
    demos = [demo(t, np.column_stack([np.cos(t), np.sin(t)]) + 0.01 * rng.normal(size=(80, 2))) for _ in range(3)]
    skill = GMMSkill(n_components="bic", max_components=4, inputs=("t",)).fit(demos)
    data = skill.to_data()
    assert data.kind == "gmm" and data.schema_version == 1
    data.params_json()  # JSON-able
    back = ModelData.from_npz_bytes(data.to_npz_bytes())
    again = model_from_data(back)
    assert isinstance(again, GMMSkill)
    X = np.linspace(-0.5, 2.5, 57)
    m1, c1 = skill.predict(X, return_cov=True)
    m2, c2 = again.predict(X, return_cov=True)
    np.testing.assert_array_equal(m1, m2)
    np.testing.assert_array_equal(c1, c2)
    assert again.inputs_ == skill.inputs_ and again.outputs_ == skill.outputs_
    np.testing.assert_array_equal(again.bic_, skill.bic_)
    fp = GMMSkill.from_parameters(skill.priors_, skill.means_, skill.covariances_, ("t",), ("x", "y"))
    np.testing.assert_array_equal(model_from_data(fp.to_data()).predict(X), m1)


def test_from_data_refuses_other_kinds_and_newer_schema(rng):
    priors, means, cov = random_gmm(rng, 2, 2)
    data = GMMSkill.from_parameters(priors, means, cov, ["a"], ["b"]).to_data()
    with pytest.raises(ValidationError, match="expected model data of kind 'gmm'"):
        GMMSkill.from_data(ModelData("dmp", 1, data.params, data.arrays))
    with pytest.raises(ValidationError, match="newer than"):
        GMMSkill.from_data(ModelData("gmm", 99, data.params, data.arrays))
    with pytest.raises(ValidationError, match="lacks 'means'"):
        GMMSkill.from_data(ModelData("gmm", 1, data.params, {"priors": priors}))


# --------------------------------------------------------------------------- validation
@pytest.fixture
def fitted(rng):
    priors, means, cov = random_gmm(rng, 2, 3)
    return GMMSkill.from_parameters(priors, means, cov, ["t"], ["x", "y"])


def test_error_predict_nan(fitted):
    with pytest.raises(ValidationError, match=r"X contains NaN or infinite values \(first at index \(1, 0\)\)"):
        fitted.predict([[0.0], [np.nan]])


def test_error_predict_wrong_width(fitted):
    with pytest.raises(ValidationError, match="Expected X with 1 columns"):
        fitted.predict(np.zeros((4, 2)))
    with pytest.raises(ValidationError, match=r"Expected X with 2 dimensions \(m, 1\)"):
        fitted.predict(np.zeros((4, 1, 1)))


def test_error_not_fitted():
    with pytest.raises(ValidationError, match="not fitted; call fit"):
        GMMSkill().predict([[0.0]])


def test_error_unknown_column(rng):
    demos = [demo(np.linspace(0, 1, 30), rng.normal(size=(30, 2)))]
    with pytest.raises(
        ValidationError, match=r"unknown column 'z' in outputs \(demonstrations\[0\]\); expected one of t, s, x, y"
    ):
        GMMSkill(n_components=1, outputs=("z",)).fit(demos)
    other = demo(np.linspace(0, 1, 30), rng.normal(size=(30, 2)), names=("u", "v"))
    with pytest.raises(ValidationError, match=r"unknown column 'x' in outputs \(demonstrations\[1\]\)"):
        GMMSkill(n_components=1).fit(demos + [other])


def test_error_feature_columns(rng):
    n = 30
    d = demo(np.linspace(0, 1, n), rng.normal(size=(n, 2)), features={"theta": rng.normal(size=(n, 3))})
    with pytest.raises(
        ValidationError, match=r"names a feature with 3 columns; pick one as theta\[0\] \.\. theta\[2\]"
    ):
        GMMSkill(n_components=1, outputs=("theta",)).fit([d])
    with pytest.raises(ValidationError, match=r"'theta\[5\]' in outputs is out of range"):
        GMMSkill(n_components=1, outputs=("theta[5]",)).fit([d])


def test_error_too_few_samples(rng):
    demos = [demo(np.linspace(0, 1, 6), rng.normal(size=(6, 2)))]
    with pytest.raises(
        ValidationError, match="too few samples for n_components=3: 6 stacked samples over 3 columns support at most 1"
    ):
        GMMSkill(n_components=3).fit(demos)
    tiny = [demo(np.linspace(0, 1, 3), rng.normal(size=(3, 2)))]
    with pytest.raises(ValidationError, match="too few samples: 3 stacked samples cannot fit even one"):
        GMMSkill(n_components="bic").fit(tiny)
    # BIC silently caps the search at what the data supports
    skill = GMMSkill(n_components="bic", max_components=10).fit(demos * 2)
    assert skill.bic_.shape == (3,)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"n_components": 0}, "n_components must be a positive int or 'bic', got 0"),
        ({"n_components": "aic"}, "n_components must be a positive int or 'bic', got 'aic'"),
        ({"max_components": 0}, "max_components must be a positive int"),
        ({"n_init": 0}, "n_init must be a positive int"),
        ({"reg_covar": -1.0}, r"reg_covar must be finite and >= 0"),
        ({"reg_covar": "x"}, "reg_covar must be a number"),
        ({"random_state": "seed"}, "random_state must be None, an int or a numpy Generator"),
        ({"inputs": "t"}, r"inputs must be a sequence of column names, got the string 't'; write inputs=\('t',\)"),
        ({"inputs": ()}, "inputs is empty"),
        ({"outputs": ()}, "outputs is empty"),
        ({"outputs": "x"}, "outputs must be a sequence of column names"),
        ({"inputs": ("x",), "outputs": ("x", "y")}, r"columns \['x'\] are both inputs and outputs"),
        ({"inputs": ("x", "y")}, "outputs=None selects the DoFs not used as inputs, and none is left"),
        ({"inputs": ("t", "t")}, r"inputs must be distinct; repeated: \['t'\]"),
    ],
)
def test_error_bad_hyper_parameters(rng, kwargs, match):
    demos = [demo(np.linspace(0, 1, 40), rng.normal(size=(40, 2)))]
    with pytest.raises(ValidationError, match=match):
        GMMSkill(**kwargs).fit(demos)


def test_error_bad_demos():
    with pytest.raises(ValidationError, match="demos is empty"):
        GMMSkill().fit([])
    with pytest.raises(ValidationError, match=r"demos\[0\] is a ndarray, not a Demonstration"):
        GMMSkill().fit([np.zeros((3, 2))])


def test_error_bad_parameters(rng):
    priors, means, cov = random_gmm(rng, 2, 3)
    with pytest.raises(ValidationError, match="priors must be non-negative and sum to 1"):
        gmr_predict(priors * 2, means, cov, [0], [1, 2], [[0.0]])
    with pytest.raises(ValidationError, match=r"Expected means with 2 rows \(one per component\), got 3"):
        gmr_predict(priors, np.vstack([means, means[:1]]), cov, [0], [1, 2], [[0.0]])
    with pytest.raises(ValidationError, match=r"Expected covariances with shape \(2, 3, 3\)"):
        gmr_predict(priors, means, cov[:, :2, :2], [0], [1, 2], [[0.0]])
    bad = cov.copy()
    bad[1, 0, 1] += 1.0
    with pytest.raises(ValidationError, match=r"covariances\[1\] is not symmetric"):
        gmr_predict(priors, means, bad, [0], [1, 2], [[0.0]])
    neg = cov.copy()
    neg[0] = -np.eye(3)
    with pytest.raises(ValidationError, match=r"covariances\[0\] is not positive semi-definite"):
        gmr_predict(priors, means, neg, [0], [1, 2], [[0.0]])
    with pytest.raises(ValidationError, match=r"in_idx \[0\] and out_idx \[0, 1\] share columns \[0\]"):
        gmr_predict(priors, means, cov, [0], [0, 1], [[0.0]])
    with pytest.raises(ValidationError, match=r"out_idx \[1, 5\] has indices outside 0\.\.2"):
        gmr_predict(priors, means, cov, [0], [1, 5], [[0.0]])
    with pytest.raises(ValidationError, match="in_idx is empty"):
        gmr_predict(priors, means, cov, [], [1, 2], [[0.0]])
    with pytest.raises(ValidationError, match=r"out_idx \[1, 1\] repeats a column"):
        gmr_predict(priors, means, cov, [0], [1, 1], [[0.0]])
    with pytest.raises(ValidationError, match="means has 3 columns but 1 inputs \\+ 1 outputs were named"):
        GMMSkill.from_parameters(priors, means, cov, ["t"], ["x"])
    with pytest.raises(ValidationError, match=r"columns \['t'\] are both inputs and outputs"):
        GMMSkill.from_parameters(priors, means, cov, ["t"], ["t", "x"])


def test_singular_input_block_is_regularised_with_warning():
    priors = np.array([0.5, 0.5])
    means = np.array([[0.0, 0.0], [1.0, 1.0]])
    cov = np.array([[[0.0, 0.0], [0.0, 1.0]], np.eye(2)])
    with pytest.warns(RuntimeWarning, match=r"input block of covariances\[0\] is singular; adding 0\.001"):
        skill = GMMSkill.from_parameters(priors, means, cov, ["t"], ["x"], reg_covar=1e-3)
    mean, covs = skill.predict([[0.0], [0.5], [1.0]], return_cov=True)
    assert np.all(np.isfinite(mean)) and np.all(np.isfinite(covs))


# --------------------------------------------------------------------------- benchmark
def test_gmr_speed_benchmark_runs_and_agrees():
    """The benchmark's run() compares equal outputs and reports its keys (no timing asserted)."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "benchmarks" / "gmr_speed.py"
    spec = importlib.util.spec_from_file_location("_gmr_speed_bench", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    res = mod.run(repeats=1)
    assert set(res) == {"gmr_ms", "peer_gmr_ms", "gmr_speedup", "gmr_max_abs_diff"}
    assert res["gmr_max_abs_diff"] <= 1e-8
    assert res["gmr_ms"] > 0 and res["peer_gmr_ms"] > 0


def test_estimator_contract_and_empty_queries(rng):
    from sklearn.base import clone

    est = GMMSkill(n_components=3, inputs=("s",), random_state=5)
    assert clone(est).get_params() == est.get_params()
    assert est.set_params(n_components=2) is est and est.n_components == 2
    with pytest.raises(ValidationError, match="unknown parameter 'foo' for GMMSkill; valid: inputs"):
        est.set_params(foo=1)
    priors, means, cov = random_gmm(rng, 2, 3)
    skill = GMMSkill.from_parameters(priors, means, cov, ["t"], ["x", "y"])
    m, c = skill.predict(np.zeros((0, 1)), return_cov=True)
    assert m.shape == (0, 2) and c.shape == (0, 2, 2)
    assert "K=2" in repr(skill) and "n_components=2" in repr(est)


def test_angular_dofs_are_unwrapped_onto_one_branch():
    """Two demos of the same yaw motion across +-pi, one recorded 2 pi apart: GMR follows it."""
    t = np.linspace(0.0, 1.0, 200)
    yaw = 3.0 + 0.3 * t  # crosses pi at t ~ 0.47
    wrapped = np.remainder(yaw + np.pi, 2 * np.pi) - np.pi
    d1 = demo(t, np.column_stack([t, wrapped]), names=("x", "yaw"), angular=[False, True])
    d2 = demo(t, np.column_stack([t, wrapped - 2 * np.pi * (wrapped > 0)]), names=("x", "yaw"), angular=[False, True])
    skill = GMMSkill(n_components=2, inputs=("s",), outputs=("yaw",)).fit([d1, d2])
    assert skill.angular_ == ("yaw",)
    pred = skill.predict(np.linspace(0, 1, 11))[:, 0]
    np.testing.assert_allclose(pred, 3.0 + 0.3 * np.linspace(0, 1, 11), atol=0.02)
    # the flag travels with the model data
    again = GMMSkill.from_data(skill.to_data())
    assert again.angular_ == ("yaw",)
    X, Y = skill.columns(d1)
    np.testing.assert_allclose(Y[:, 0], yaw, atol=1e-12)
    # without the flag the same data averages two branches and is far off
    plain = [demo(d.t, d.x, names=("x", "yaw")) for d in (d1, d2)]
    bad = GMMSkill(n_components=2, inputs=("s",), outputs=("yaw",)).fit(plain).predict([[1.0]])
    assert abs(bad[0, 0] - 3.3) > 1.0


# --------------------------------------------------------------------------- one-input fast path
def _terms(priors, means, cov):
    from cogskills.skills._gmr import check_gmm_parameters, gmr_terms

    pri, mu, cv = check_gmm_parameters(priors, means, cov)
    return gmr_terms(pri, mu, cv, np.array([0]), np.arange(1, mu.shape[1]))


def _exact(terms, X, return_cov=True):
    """The cancellation-free path, forced by claiming the queries span everything."""
    from cogskills.skills._gmr import gmr_apply

    return gmr_apply(terms, np.asarray(X, float), -np.inf, np.inf, return_cov)


@st.composite
def one_input_case(draw):
    k = draw(st.integers(1, 8))
    n_out = draw(st.integers(1, 4))
    seed = draw(st.integers(0, 2**31 - 1))
    rng = np.random.default_rng(seed)
    centre = draw(st.sampled_from([0.0, 3.0, -250.0, 1e4]))
    spread = draw(st.sampled_from([0.1, 1.0, 30.0]))
    width = draw(st.sampled_from([0.01, 0.1, 1.0]))
    priors, means, cov = random_gmm(rng, k, 1 + n_out)
    means[:, 0] = centre + spread * rng.uniform(-1, 1, size=k)
    cov[:, 0, :] *= width
    cov[:, :, 0] *= width  # still positive definite: a congruence by diag(width, 1, ...)
    edge = rng.uniform(-1.0, 1.0, size=20)
    return priors, means, cov, edge


@given(one_input_case())
def test_property_quadratic_form_log_weights_within_their_bound(case):
    """In its window the expanded quadratic is within _QUAD_TOL of log-weights in long double."""
    from cogskills.skills._gmr import _QUAD_TOL

    priors, means, cov, edge = case
    terms = _terms(priors, means, cov)
    x_ref, lo, hi = terms.window
    if lo > hi:
        return  # no window for this mixture: the exact path is always taken
    x = x_ref + edge * (hi - x_ref)  # up to the window's edges
    u = x - x_ref
    fast = terms.quad @ np.vstack([np.ones_like(u), u, u * u])
    ld = np.longdouble
    var = cov[:, 0, 0].astype(ld)
    xl, mul = x.astype(ld), means[:, 0].astype(ld)
    ref = (
        np.log(priors.astype(ld))[:, None]
        - 0.5 * np.log(2 * ld(np.pi) * var)[:, None]
        - (xl[None, :] - mul[:, None]) ** 2 / (2 * var[:, None])
    )
    assert np.max(np.abs(fast - ref.astype(float))) <= _QUAD_TOL


@given(one_input_case())
def test_property_fast_path_equals_exact_path(case):
    """Means and covariances of the one-input fast path equal the cancellation-free ones."""
    priors, means, cov, edge = case
    skill = GMMSkill.from_parameters(priors, means, cov, ["t"], [f"o{j}" for j in range(cov.shape[1] - 1)])
    x_ref, lo, hi = skill._terms.window
    half = (hi - x_ref) if lo <= hi else 1.0
    X = (x_ref + edge * half)[:, None]
    mean, covs = skill.predict(X, return_cov=True)
    em, ec = _exact(skill._terms, X)
    scale = max(1.0, np.abs(means).max())
    np.testing.assert_allclose(mean, em, rtol=0, atol=1e-9 * scale)
    np.testing.assert_allclose(covs, ec, rtol=0, atol=1e-9 * max(1.0, np.abs(cov).max()))


def test_fast_path_zero_prior_and_window_edges(rng):
    """A zero-prior component gets no weight on the fast path; out-of-window queries still agree."""
    priors, means, cov = random_gmm(rng, 3, 3)
    priors = np.array([0.4, 0.6, 0.0])
    means[:, 0] = [0.0, 1.0, 0.5]
    terms = _terms(priors, means, cov)
    x_ref, lo, hi = terms.window
    assert lo < 0.0 and hi > 1.0 and x_ref == 0.5
    X = np.array([[lo], [0.2], [0.5], [hi]])
    mean, covs = gmr_predict(priors, means, cov, [0], [1, 2], X, return_cov=True)
    em, ec = _exact(terms, X)
    np.testing.assert_allclose(mean, em, atol=1e-12, rtol=0)
    np.testing.assert_allclose(covs, ec, atol=1e-12, rtol=0)
    two = gmr_predict(priors[:2] / priors[:2].sum(), means[:2], cov[:2], [0], [1, 2], X)
    np.testing.assert_allclose(mean, two, atol=1e-12, rtol=0)
    # one query past the window sends the batch down the exact path: same numbers as gmr
    X2 = np.vstack([X, [[hi + 10.0]]])
    peer = gmr.GMM(n_components=2, priors=priors[:2] / 1.0, means=means[:2], covariances=cov[:2])
    np.testing.assert_allclose(
        gmr_predict(priors, means, cov, [0], [1, 2], X2), peer.predict(np.array([0]), X2), atol=1e-8, rtol=0
    )


def test_narrow_mixture_has_no_window_and_stays_exact():
    """Components far narrower than their spread leave no window: GMR equals gmr's."""
    priors = np.array([0.5, 0.5])
    means = np.array([[0.0, 1.0], [1e4, -1.0]])
    cov = np.array([[[1e-4, 0.0], [0.0, 1.0]], [[1e-4, 0.0], [0.0, 1.0]]])
    terms = _terms(priors, means, cov)
    assert terms.window[1] > terms.window[2]
    X = np.array([[0.0], [0.01], [1e4 - 0.01]])
    peer = gmr.GMM(n_components=2, priors=priors, means=means, covariances=cov)
    np.testing.assert_allclose(
        gmr_predict(priors, means, cov, [0], [1], X), peer.predict(np.array([0]), X), atol=1e-12, rtol=0
    )


def test_benchmark_mixture_takes_the_fast_path():
    """The speed benchmark's fit (10 components over s in [0, 1]) has a window covering [0, 1]."""
    rng = np.random.default_rng(0)
    t = np.linspace(0.0, 5.0, 250)
    demos = [
        demo(t, np.column_stack([np.sin(t), np.cos(1.2 * t)]) + 0.02 * rng.normal(size=(250, 2))) for _ in range(5)
    ]
    skill = GMMSkill(n_components=10, inputs=("s",), random_state=0).fit(demos)
    _, lo, hi = skill._terms.window
    assert lo < 0.0 and hi > 1.0


# --------------------------------------------------------------------------- estimator contract
def test_estimator_contract_clone_refits_to_the_same_model(rng):
    """BaseEstimator: clone gives an unfitted copy; fitted on the same data, the same mixture."""
    from sklearn.base import BaseEstimator, clone

    t = np.linspace(0.0, 2.0, 120)
    demos = [
        demo(
            t, np.column_stack([np.sin(t) + 0.05 * rng.normal(size=t.size), np.cos(t) + 0.05 * rng.normal(size=t.size)])
        )
        for _ in range(3)
    ]
    for seed in (3, np.random.default_rng(3)):
        est = GMMSkill(n_components="bic", inputs=("s",), max_components=4, random_state=seed)
        assert isinstance(est, BaseEstimator)
        params = est.get_params()
        assert set(params) == {
            "n_components",
            "inputs",
            "outputs",
            "max_components",
            "reg_covar",
            "n_init",
            "random_state",
        }
        assert {k for k in vars(est) if not k.startswith("_")} == set(params)
        twin = clone(est)  # before the fit: a Generator is copied, not shared
        assert est.fit(demos) is est
        added = {k for k in vars(est) if not k.startswith("_")} - set(params)
        assert added and all(k.endswith("_") for k in added)
        assert not hasattr(twin, "priors_")
        assert twin.fit(demos) is twin
        assert twin.n_components_ == est.n_components_
        for name in ("priors_", "means_", "covariances_", "bic_"):
            np.testing.assert_array_equal(getattr(twin, name), getattr(est, name))
        q = np.linspace(0.0, 1.0, 7)
        np.testing.assert_array_equal(twin.predict(q), est.predict(q))
        again = clone(est)
        assert again.get_params().keys() == params.keys() and not hasattr(again, "priors_")
    with pytest.raises(ValidationError, match="n_components must be a positive int or 'bic'"):
        clone(GMMSkill(n_components=0)).fit(demos)
