"""Mixture and histogram likelihoods: closed forms, oracles, the network with them, persistence."""

from __future__ import annotations

import itertools
import warnings

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.special import logsumexp
from scipy.stats import norm
from sklearn.mixture import GaussianMixture

warnings.filterwarnings("ignore", category=FutureWarning)
from pgmpy.inference import VariableElimination  # noqa: E402

from cogskills import ModelData, ValidationError, model_from_data  # noqa: E402
from cogskills.interpretation import (  # noqa: E402
    PAPER_EVIDENCE,
    SYNTHETIC_STATES,
    HistogramLikelihood,
    InterpretationNetwork,
    MixtureLikelihood,
    pgmpy_evidence,
    synthetic_model,
    synthetic_streams,
)


def _sk_mixture(w, m, c):
    gm = GaussianMixture(len(w), covariance_type="full")
    gm.weights_, gm.means_, gm.covariances_ = w, m, c
    gm.precisions_cholesky_ = np.linalg.cholesky(np.linalg.inv(c))
    return gm


def _spd(rng, j, r):
    a = rng.standard_normal((j, r, r))
    return a @ a.transpose(0, 2, 1) + 0.5 * np.eye(r)


# --------------------------------------------------------------------------- mixture
@pytest.mark.parametrize("transformed", [False, True])
def test_mixture_log_pdf_equals_sklearn_score_samples(rng, transformed):
    k, j, r, dim = 3, 2, 3, 5
    w = rng.dirichlet(np.ones(j), size=k)
    means = rng.standard_normal((k, j, r))
    covs = np.stack([_spd(rng, j, r) for _ in range(k)])
    if transformed:
        center, T = rng.standard_normal(dim), rng.standard_normal((dim, r))
    else:
        center, T, dim = None, None, r
    g = MixtureLikelihood("f", ("p",), w, means, covs, center, T)
    X = rng.standard_normal((40, dim))
    Z = X if T is None else (X - center) @ T
    got = g.log_pdf(X)
    assert got.shape == (40, k)
    for i in range(k):
        np.testing.assert_allclose(got[:, i], _sk_mixture(w[i], means[i], covs[i]).score_samples(Z), atol=1e-10, rtol=0)


def test_mixture_unused_components_and_zero_weights(rng):
    # configuration 0 uses one component, configuration 1 two: padding must not count
    w = np.array([[1.0, 0.0], [0.3, 0.7]])
    means = rng.standard_normal((2, 2, 2))
    covs = np.tile(np.eye(2), (2, 2, 1, 1))
    g = MixtureLikelihood("f", ("p",), w, means, covs)
    X = rng.standard_normal((10, 2))
    ref0 = _sk_mixture(w[0, :1], means[0, :1], covs[0, :1]).score_samples(X)
    np.testing.assert_allclose(g.log_pdf(X)[:, 0], ref0, atol=1e-10)
    assert g.n_components.tolist() == [1, 2]


def test_mixture_fit_picks_components_by_bic_and_whitens(rng):
    a = rng.normal(0.0, 0.3, size=(400, 2))
    b = np.vstack([rng.normal(-3.0, 0.3, size=(300, 2)), rng.normal(3.0, 0.3, size=(300, 2))])
    X = np.vstack([a, b])
    config = np.r_[np.zeros(400, int), np.ones(600, int)]
    g = MixtureLikelihood.fit("f", ("p",), 2, X, config, max_components=4)
    assert g.n_components.tolist() == [1, 2]
    Z = g.transformed(X)
    np.testing.assert_allclose(Z.mean(axis=0), 0.0, atol=1e-9)
    np.testing.assert_allclose(np.cov(Z.T), np.eye(Z.shape[1]), atol=1e-2)  # PCA whitening
    # the likelihood separates the two configurations
    assert (np.argmax(g.log_pdf(X), axis=1) == config).mean() > 0.9


def test_mixture_pca_drops_constant_directions(rng):
    X = np.hstack([rng.standard_normal((200, 3)), np.full((200, 2), 3.0)])  # saturated beams
    g = MixtureLikelihood.fit("laser", ("o",), 1, X, np.zeros(200, int), max_components=1)
    assert g.transform.shape == (5, 3)
    assert np.isfinite(g.log_pdf(X)).all()


def test_mixture_few_samples_pooled_with_warning(rng):
    X = rng.standard_normal((50, 2))
    config = np.zeros(50, int)
    config[0] = 1
    with pytest.warns(UserWarning, match="p=b have fewer than 2 training samples; they use the mixture"):
        MixtureLikelihood.fit("f", ("p",), 2, X, config, config_names=["p=a", "p=b"])


def test_mixture_validation(rng):
    covs = np.tile(np.eye(2), (1, 1, 1, 1))
    with pytest.raises(ValidationError, match="weights of f must be non-negative with rows summing to 1"):
        MixtureLikelihood("f", (), np.array([[0.5]]), np.zeros((1, 1, 2)), covs)
    with pytest.raises(ValidationError, match=r"Expected means of f with shape \(1, 1, r\)"):
        MixtureLikelihood("f", (), np.array([[1.0]]), np.zeros((2, 1, 2)), covs)
    with pytest.raises(ValidationError, match="transform of f with 2 columns"):
        MixtureLikelihood("f", (), np.array([[1.0]]), np.zeros((1, 1, 2)), covs, np.zeros(3), np.zeros((3, 1)))
    with pytest.raises(ValidationError, match="singular or not positive definite"):
        MixtureLikelihood("f", (), np.array([[1.0]]), np.zeros((1, 1, 2)), np.zeros((1, 1, 2, 2)))


# --------------------------------------------------------------------------- histogram
def _threshold_data(rng, n=3000):
    d = rng.uniform(0.0, 1.5, n)
    phase = np.where(d > 0.6, 0, np.where(d > 0.1, 1, 2))
    return d[:, None], phase


def test_histogram_closed_form_and_normalised(rng):
    X, phase = _threshold_data(rng)
    g = HistogramLikelihood.fit("distance", ("phase",), 3, X, phase, n_bins=32, pseudo_count=0.5, tail=1e-3)
    edges = g.edges
    nb = len(edges) - 1
    x = rng.uniform(edges[0], edges[-1], 50)
    b = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, nb - 1)
    allb = np.clip(np.searchsorted(edges, X[:, 0], side="right") - 1, 0, nb - 1)
    for k in range(3):
        counts = np.bincount(allb[phase == k], minlength=nb) + 0.5
        hist = counts / counts.sum() / np.diff(edges)
        ref = 0.999 * hist[b] + 1e-3 * norm(g.tail_loc, g.tail_scale).pdf(x)
        np.testing.assert_allclose(g.log_pdf(x[:, None])[:, k], np.log(ref), atol=1e-12)
        # a proper density on the whole line: the bins plus the broad tail integrate to one
        pdf = lambda t, k=k: float(np.exp(g.log_pdf(np.array([[t]]))[0, k]))  # noqa: E731
        inner = sum(quad(pdf, lo, hi, limit=5)[0] for lo, hi in zip(edges[:-1], edges[1:]))
        outer = quad(pdf, -np.inf, edges[0])[0] + quad(pdf, edges[-1], np.inf)[0]
        assert inner + outer == pytest.approx(1.0, abs=1e-6)
    # outside the training range only the tail remains: finite, equal for every phase
    far = g.log_pdf(np.array([[50.0], [-50.0]]))
    assert np.isfinite(far).all() and np.ptp(far, axis=1).max() < 1e-12


def test_histogram_represents_thresholds_sharply_where_a_gaussian_cannot(rng):
    X, phase = _threshold_data(rng)
    Xt, pt = _threshold_data(np.random.default_rng(99), 3000)
    g = HistogramLikelihood.fit("distance", ("phase",), 3, X, phase)
    acc_h = (np.argmax(g.log_pdf(Xt), axis=1) == pt).mean()
    mu = [X[phase == k, 0].mean() for k in range(3)]
    sd = [X[phase == k, 0].std() for k in range(3)]
    acc_g = (np.argmax(np.stack([norm(m, s).logpdf(Xt[:, 0]) for m, s in zip(mu, sd)], 1), 1) == pt).mean()
    assert acc_h > 0.98
    assert acc_h > acc_g + 0.02


def test_histogram_validation(rng):
    with pytest.raises(ValidationError, match="needs a scalar feature; laser has 3 columns"):
        HistogramLikelihood.fit("laser", (), 1, rng.standard_normal((10, 3)), np.zeros(10, int))
    with pytest.raises(ValidationError, match="edges of d must be at least 2 strictly increasing"):
        HistogramLikelihood("d", (), np.array([0.0, 0.0]), np.ones((1, 1)), 0.0, 0.0, 1.0)
    with pytest.raises(ValidationError, match="densities of d must be non-negative and integrate to 1"):
        HistogramLikelihood("d", (), np.array([0.0, 1.0]), np.full((1, 1), 2.0), 0.0, 0.0, 1.0)
    with pytest.raises(ValidationError, match=r"Expected tail of d in \[0, 1\)"):
        HistogramLikelihood("d", (), np.array([0.0, 1.0]), np.ones((1, 1)), 1.0, 0.0, 1.0)
    g = HistogramLikelihood.fit("d", (), 1, np.full((20, 1), 0.3), np.zeros(20, int))  # constant
    assert np.isfinite(g.log_pdf(np.array([[0.3], [0.31]]))).all()


# --------------------------------------------------------------------------- in the network
KINDS = {
    "theta": "mixture",
    "laser": {"kind": "mixture", "max_components": 2, "n_pca": 6, "proximity": True},
    "distance": "histogram",
    "current": "gaussian",
}


@pytest.fixture(scope="module")
def mixed_net():
    true = synthetic_model(3)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        return InterpretationNetwork(states=SYNTHETIC_STATES, likelihoods=KINDS).fit(
            synthetic_streams(4, 12, model=true, noise=1.0)
        ), synthetic_streams(5, 2, model=true, noise=1.0)


def _brute(net, ev):
    names = net.variables
    logs, assigns = [], []
    for combo in itertools.product(*[range(len(net.states_[v])) for v in names]):
        a = dict(zip(names, combo))
        lp = sum(np.log(net.cpds_[v][1][(a[v], *[a[p] for p in net.cpds_[v][0]])]) for v in names)
        ok = True
        for key, val in ev.items():
            if key in net.likelihoods_:
                g = net.likelihoods_[key]
                k = np.ravel_multi_index(tuple(a[p] for p in g.parents), [len(net.states_[p]) for p in g.parents])
                lp += g.log_pdf(np.atleast_1d(np.asarray(val, float))[None, :])[0, k]
            else:
                ok &= net.states_[key][a[key]] == val
        if ok:
            logs.append(lp)
            assigns.append(a)
    z = logsumexp(logs)
    post = {v: np.zeros(len(net.states_[v])) for v in names}
    for lp, a in zip(logs, assigns):
        for v in names:
            post[v][a[v]] += np.exp(lp - z)
    return post, z


@pytest.mark.parametrize(
    "keys,hard",
    [
        (("theta", "laser", "distance", "current"), ()),
        (("laser", "distance"), ("action",)),
        (("theta",), ("object", "grasp")),
        ((), ()),
    ],
)
def test_mixed_kinds_match_pgmpy_and_brute_force(mixed_net, keys, hard):
    net, test = mixed_net
    d = test[0]
    i = d.n_samples // 2
    ev = {k: d.features[k][i] for k in keys}
    for v in hard:
        ev[v] = getattr(d, v)
    q = net.query(ev)
    bf, logz = _brute(net, ev)
    for v in net.variables:
        got = np.array([q.posteriors[v][s] for s in net.states_[v]])
        np.testing.assert_allclose(got, bf[v], atol=1e-9, rtol=0)
    assert q.log_likelihood == pytest.approx(logz, abs=1e-8)
    model, hard_ev, virtual = pgmpy_evidence(net, ev)
    free = [v for v in net.variables if v not in hard_ev]
    pg = VariableElimination(model).query(
        free, evidence=hard_ev or None, virtual_evidence=virtual or None, joint=False, show_progress=False
    )
    for v in free:
        order = [list(pg[v].state_names[v]).index(s) for s in net.states_[v]]
        got = np.array([q.posteriors[v][s] for s in net.states_[v]])
        np.testing.assert_allclose(got, np.asarray(pg[v].values)[order], atol=1e-9, rtol=0)
    # the batch path and the single path agree
    b = net.query_batch({k: d.features[k][i : i + 1] for k in keys} | {v: getattr(d, v) for v in hard})
    for v in net.variables:
        np.testing.assert_allclose(b.marginals[v][0], [q.posteriors[v][s] for s in net.states_[v]], atol=1e-12)


def test_mixed_kinds_round_trip_and_filter(mixed_net):
    net, test = mixed_net
    data = net.to_data()
    assert data.schema_version == 2
    assert data.params["likelihood_kinds"] == {
        "theta": "mixture",
        "laser": "mixture",
        "distance": "histogram",
        "current": "gaussian",
    }
    back = model_from_data(ModelData(data.kind, data.schema_version, data.params, dict(data.arrays)))
    for k, a in data.arrays.items():
        np.testing.assert_array_equal(back.to_data().arrays[k], a)
    r1, r2 = net.interpret(test[1]), back.interpret(test[1])
    for v in net.variables:
        np.testing.assert_array_equal(r1.filtered.marginals[v], r2.filtered.marginals[v])
    assert back.likelihoods["laser"]["n_pca"] == 6


def test_reads_schema_1_and_refuses_unknown_kinds():
    true = synthetic_model(0)
    net = InterpretationNetwork(states=SYNTHETIC_STATES, evidence=PAPER_EVIDENCE, likelihoods="gaussian").fit(
        synthetic_streams(1, 6, model=true)
    )
    d = net.to_data()
    old = {k: v for k, v in d.params.items() if k not in ("likelihood_kinds", "likelihood_options", "random_state")}
    v1 = model_from_data(ModelData("network", 1, old, dict(d.arrays)))
    ev = {"theta": true.sample(1, 3)[1]["theta"][0]}
    assert v1.query(ev).posteriors == net.query(ev).posteriors
    bad = dict(d.params, likelihood_kinds={**d.params["likelihood_kinds"], "laser": "flow"})
    with pytest.raises(ValidationError, match="likelihood kind 'flow' for laser, unknown"):
        model_from_data(ModelData("network", 2, bad, dict(d.arrays)))
    arrays = {k: v for k, v in d.arrays.items() if k != "lik:laser:covariances"}
    with pytest.raises(ValidationError, match=r"lacks the gaussian likelihood array\(s\) \['covariances'\] of laser"):
        model_from_data(ModelData("network", 2, d.params, arrays))


def test_likelihood_options_validated():
    demos = synthetic_streams(1, 3, model=synthetic_model(0))
    with pytest.raises(ValidationError, match="unknown likelihood kind 'kde' for laser"):
        InterpretationNetwork(likelihoods={"laser": "kde"}).fit(demos)
    with pytest.raises(
        ValidationError, match=r"unknown option\(s\) \['bins'\] for the histogram likelihood of distance"
    ):
        InterpretationNetwork(likelihoods={"distance": {"kind": "histogram", "bins": 3}}).fit(demos)
    with pytest.raises(ValidationError, match=r"likelihoods given for unknown evidence \['sonar'\]"):
        InterpretationNetwork(likelihoods={"sonar": "gaussian"}).fit(demos)
    with pytest.raises(ValidationError, match="must be a kind name or a dict with a 'kind' key"):
        InterpretationNetwork(likelihoods={"laser": 3}).fit(demos)
    # the tiny set leaves states unseen and parent configurations thin: the fit says so first
    with (
        pytest.warns(UserWarning, match="never seen in training"),
        pytest.warns(UserWarning, match="fewer than 2 training samples"),
        pytest.raises(ValidationError, match="needs a scalar feature; laser has 16 columns"),
    ):
        InterpretationNetwork(likelihoods={"laser": "histogram"}).fit(demos)


def test_mixture_evidence_validated(mixed_net):
    net, test = mixed_net
    x = test[0].features["laser"][0].copy()
    x[2] = np.nan
    with pytest.raises(ValidationError, match="laser contains NaN or infinite values"):
        net.query({"laser": x})
    with pytest.raises(ValidationError, match="Expected laser with 16 elements, got 15"):
        net.query({"laser": x[:15]})


def test_histogram_single_value_path_equals_batch(rng):
    X, phase = _threshold_data(rng)
    g = HistogramLikelihood.fit("distance", ("phase",), 3, X, phase, n_bins=16)
    xs = np.r_[rng.uniform(-0.5, 2.0, 40), g.edges, -100.0, 100.0]
    for x in xs:
        np.testing.assert_allclose(g.log_pdf_one(float(x)), g.log_pdf(np.array([[x]]))[0], atol=1e-12)


def test_mixture_unseen_configuration_gets_the_broadened_pooled_mixture(rng):
    X = rng.standard_normal((300, 2))
    config = np.zeros(300, int)
    with pytest.warns(UserWarning, match="they use the mixture of all samples"):
        g1 = MixtureLikelihood.fit("f", ("p",), 2, X, config, pooled_scale=1.0, max_components=1)
    with pytest.warns(UserWarning):
        g = MixtureLikelihood.fit("f", ("p",), 2, X, config, max_components=1)
    np.testing.assert_allclose(g.covariances[1], 1000.0 * g1.covariances[1], rtol=1e-12)
    np.testing.assert_allclose(g.covariances[0], g1.covariances[0], rtol=1e-12)
    lp = g.log_pdf(X)
    assert np.isfinite(lp).all() and (lp[:, 0] > lp[:, 1]).mean() > 0.99  # seen beats unseen
    with pytest.raises(ValidationError, match="pooled_scale"):
        MixtureLikelihood.fit("f", ("p",), 1, X, config, pooled_scale=0.0)


# --------------------------------------------------------------------------- per-evidence options
def test_per_evidence_reg_covar_applies_to_that_evidence_only():
    demos = synthetic_streams(1, 6, model=synthetic_model(0))
    kw = dict(states=SYNTHETIC_STATES, evidence=PAPER_EVIDENCE)
    ref = InterpretationNetwork(likelihoods="gaussian", **kw).fit(demos)
    reg = InterpretationNetwork(
        likelihoods={e: "gaussian" for e in PAPER_EVIDENCE} | {"laser": {"kind": "gaussian", "reg_covar": 0.5}}, **kw
    ).fit(demos)
    # the laser's covariances are the reference ones plus 0.5 I (reference: reg_covar 1e-6)
    np.testing.assert_allclose(
        reg.likelihoods_["laser"].covariances,
        ref.likelihoods_["laser"].covariances + (0.5 - 1e-6) * np.eye(16),
        atol=1e-12,
    )
    np.testing.assert_array_equal(reg.likelihoods_["theta"].covariances, ref.likelihoods_["theta"].covariances)
    assert np.linalg.eigvalsh(reg.likelihoods_["laser"].covariances).min() >= 0.5
    back = model_from_data(reg.to_data())
    assert back.likelihoods["laser"]["reg_covar"] == 0.5
    ev = {"laser": demos[0].features["laser"][3]}
    assert back.query(ev).posteriors == reg.query(ev).posteriors
    with pytest.raises(ValidationError, match=r"likelihoods\['laser'\]\['reg_covar'\] must be finite and >= 0"):
        InterpretationNetwork(likelihoods={"laser": {"kind": "gaussian", "reg_covar": -1.0}}, **kw).fit(demos)


def test_campaign_network_options_are_exact(rng):
    """The trainers' options (regularised Θ, one-Gaussian laser): brute force and the filter."""
    from cogskills.interpretation import PhaseFilter
    from trainers import NETWORK_OPTIONS

    true = synthetic_model(3)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        net = InterpretationNetwork(states=SYNTHETIC_STATES, **NETWORK_OPTIONS).fit(
            synthetic_streams(4, 12, model=true, noise=1.0)
        )
    assert np.all(net.likelihoods_["laser"].n_components == 1)
    assert net.likelihoods_["laser"].transform.shape == (16, 6)
    d = synthetic_streams(5, 1, model=true, noise=1.0)[0]
    for i in (0, d.n_samples // 2):
        ev = {k: d.features[k][i] for k in ("theta", "laser", "distance", "current")}
        q = net.query(ev)
        bf, logz = _brute(net, ev)
        for v in net.variables:
            np.testing.assert_allclose([q.posteriors[v][s] for s in net.states_[v]], bf[v], atol=1e-9, rtol=0)
        assert q.log_likelihood == pytest.approx(logz, abs=1e-8)
    # the online filter equals the stream filter frame by frame
    r = net.interpret(d)
    f = PhaseFilter(net)
    for t in range(6):
        out = f.update({k: d.features[k][t] for k in ("theta", "laser", "distance", "current")})
        for v in net.variables:
            np.testing.assert_allclose(
                [out.posteriors[v][s] for s in net.states_[v]], r.filtered.marginals[v][t], atol=1e-9
            )
