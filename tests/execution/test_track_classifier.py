"""The track kind classifier against closed-form oracles on synthetic Gaussians."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.special import logsumexp
from scipy.stats import multivariate_normal

from cogskills.execution import (
    TRACK_KINDS,
    Detection,
    MultiTargetTracker,
    Observation,
    TrackClassifier,
    TrackKindBelief,
    track_confusion,
    track_features,
)
from cogskills.validation import ValidationError

#: true (mean, covariance) per label: log height, log longer side (about the scene's measured sizes)
TRUTH = {
    "box": ([-2.5, -1.8], [[0.02, 0.005], [0.005, 0.01]]),
    "stone": ([-3.6, -2.6], [[0.09, 0.02], [0.02, 0.03]]),
    "vessel": ([-1.7, -2.85], [[0.005, 0.0], [0.0, 0.02]]),
    "rock": ([-1.9, -1.4], [[0.2, 0.05], [0.05, 0.04]]),
    "wall": ([-0.7, 0.0], [[0.1, 0.03], [0.03, 0.05]]),
}
#: samples per label (the walls twice the rocks: the obstacle's mixture weights 1/3, 2/3)
COUNTS = {"box": 300, "stone": 300, "vessel": 300, "rock": 200, "wall": 400}


def _sample(seed: int, scale: float = 1.0) -> tuple[np.ndarray, list[str]]:
    rng = np.random.default_rng(seed)
    xs, ys = [], []
    for lab, (m, c) in TRUTH.items():
        n = int(COUNTS[lab] * scale)
        xs.append(rng.multivariate_normal(m, c, n))
        ys += [lab] * n
    return np.vstack(xs), ys


def _oracle_log_lik(x: np.ndarray, params: dict[str, tuple[np.ndarray, np.ndarray]], weights: dict[str, float]):
    """log p(x | kind) by scipy, a NaN feature dropped from the mean and covariance."""
    m = np.isfinite(x)
    out = {}
    for kind in TRACK_KINDS:
        labs = ["rock", "wall"] if kind == "obstacle" else [kind]
        terms = [
            math.log(weights[lab]) + multivariate_normal(params[lab][0][m], params[lab][1][np.ix_(m, m)]).logpdf(x[m])
            for lab in labs
        ]
        out[kind] = float(logsumexp(terms))
    return out


def _fitted_params(x, y, reg):
    ya = np.array(y)
    return {lab: (x[ya == lab].mean(axis=0), np.cov(x[ya == lab].T) + reg * np.eye(2)) for lab in TRUTH}


def test_the_fit_is_the_sample_mean_and_covariance_and_the_mixture_weights_the_obstacles_shares():
    x, y = _sample(1)
    clf = TrackClassifier(reg=1e-3).fit(x, y)
    params = _fitted_params(x, y, 1e-3)
    assert clf.labels_ == ("box", "stone", "vessel", "rock", "wall")
    assert clf.kind_of_ == ("box", "stone", "vessel", "obstacle", "obstacle")
    for k, lab in enumerate(clf.labels_):
        assert np.allclose(clf.means_[k], params[lab][0])
        assert np.allclose(clf.covariances_[k], params[lab][1])
    assert np.allclose(clf.weights_, [1, 1, 1, 1 / 3, 2 / 3])
    assert clf.counts_.tolist() == [300, 300, 300, 200, 400]


def test_the_posterior_is_bayes_rule_over_the_gaussian_mixture_and_marginalises_a_missing_feature():
    x, y = _sample(2)
    clf = TrackClassifier(reg=1e-4, priors={"box": 0.4, "stone": 0.3, "vessel": 0.2, "obstacle": 0.1}).fit(x, y)
    params = _fitted_params(x, y, 1e-4)
    weights = {"box": 1.0, "stone": 1.0, "vessel": 1.0, "rock": 1 / 3, "wall": 2 / 3}
    prior = {"box": 0.4, "stone": 0.3, "vessel": 0.2, "obstacle": 0.1}
    probes = np.array([[-2.5, -1.8], [-2.0, -1.5], [-3.0, -2.2], [-1.2, -0.6], [-2.2, np.nan], [np.nan, -2.7]])
    for v in probes:
        ll = _oracle_log_lik(v, params, weights)
        lp = np.array([math.log(prior[k]) + ll[k] for k in TRACK_KINDS])
        want = np.exp(lp - logsumexp(lp))
        got = clf.posterior(v)
        assert list(got) == list(TRACK_KINDS)
        assert np.allclose([got[k] for k in TRACK_KINDS], want, rtol=1e-9, atol=1e-12)
    # no finite feature: the priors
    assert np.allclose(list(clf.posterior(np.array([np.nan, np.nan])).values()), [0.4, 0.3, 0.2, 0.1])


def _unkept_log_lik(clf: TrackClassifier, v: np.ndarray) -> np.ndarray:
    """log p(v | kind) with every marginal factored afresh, by scipy's triangular solve and logsumexp (an oracle)."""
    from scipy.linalg import solve_triangular

    m = np.isfinite(v)
    comp = []
    for w, mu, cov in zip(clf.weights_, clf.means_, clf.covariances_):
        chol = np.linalg.cholesky(cov[np.ix_(m, m)])
        z = solve_triangular(chol, (v[m][None, :] - mu[m]).T, lower=True)
        comp.append(
            math.log(w)
            + (-0.5 * np.sum(z * z, axis=0) - np.log(np.diag(chol)).sum() - 0.5 * m.sum() * math.log(2 * math.pi))
        )
    c = np.stack(comp, axis=1)
    kind = np.array([TRACK_KINDS.index(k) for k in clf.kind_of_])
    return np.array([logsumexp(c[:, kind == k], axis=1)[0] for k in range(len(TRACK_KINDS))])


def test_the_kept_marginal_factors_give_the_same_log_likelihoods_to_the_last_bit():
    x, y = _sample(5)
    clf = TrackClassifier(reg=1e-4).fit(x, y)
    rng = np.random.default_rng(6)
    probes = rng.normal([-2.3, -1.7], 0.8, (60, 2))
    probes[rng.random(60) < 0.3, 0] = np.nan
    probes[rng.random(60) < 0.3, 1] = np.nan
    for v in np.vstack([probes, probes]):  # the second pass reads the kept factors
        got = clf.kind_log_likelihoods(v)[0]
        fresh = TrackClassifier(reg=1e-4).fit(x, y)  # nothing kept: this pattern factored afresh
        np.testing.assert_array_equal(got, fresh.kind_log_likelihoods(v)[0])
        want = _unkept_log_lik(clf, v) if np.isfinite(v).any() else np.zeros(len(TRACK_KINDS))
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)
    # a refit forgets the factors of the former fit
    x2, y2 = _sample(7, scale=0.5)
    clf.fit(x2 + 0.3, y2)
    for v in probes[:10]:
        if np.isfinite(v).any():
            np.testing.assert_allclose(clf.kind_log_likelihoods(v)[0], _unkept_log_lik(clf, v), rtol=1e-12, atol=1e-12)


def test_held_out_accuracy_is_that_of_the_bayes_classifier_with_the_true_parameters():
    x, y = _sample(3)
    clf = TrackClassifier().fit(x, y)
    xt, yt = _sample(4, scale=2.0)
    kind = ["obstacle" if v in ("rock", "wall") else v for v in yt]
    truth = {lab: (np.array(m), np.array(c)) for lab, (m, c) in TRUTH.items()}
    weights = {"box": 1.0, "stone": 1.0, "vessel": 1.0, "rock": 1 / 3, "wall": 2 / 3}
    lab_ll = {lab: np.log(weights[lab]) + multivariate_normal(m, c).logpdf(xt) for lab, (m, c) in truth.items()}
    oracle = np.stack([lab_ll[k] for k in ("box", "stone", "vessel")] + [np.logaddexp(lab_ll["rock"], lab_ll["wall"])])
    bayes = [TRACK_KINDS[i] for i in np.argmax(oracle, axis=0)]
    ll = clf.kind_log_likelihoods(xt)
    pred = [TRACK_KINDS[i] for i in np.argmax(ll, axis=1)]
    assert pred[:20] == [clf.predict(v) for v in xt[:20]]
    acc_bayes = np.mean([a == b for a, b in zip(bayes, kind)])
    acc = np.mean([a == b for a, b in zip(pred, kind)])
    assert acc_bayes > 0.97  # the synthetic kinds overlap a little (rock against box)
    assert acc >= acc_bayes - 0.01
    assert np.mean([a == b for a, b in zip(pred, bayes)]) > 0.99


def test_a_history_is_fused_with_one_full_vector_and_the_history_weight_for_each_further_one():
    x, y = _sample(5)
    clf = TrackClassifier(history_weight=0.25).fit(x, y)
    hist = np.array([[-2.4, -1.9], [-2.6, -1.7], [-2.9, -2.0], [-2.5, np.nan]])
    ll = clf.kind_log_likelihoods(hist)
    assert ll.shape == (4, 4)
    fused = ll.sum(axis=0) * (1 + 0.25 * 3) / 4
    want = np.exp(fused - logsumexp(fused))  # uniform priors
    got = clf.posterior(hist)
    assert np.allclose([got[k] for k in TRACK_KINDS], want)
    # a history of one is the vector's own posterior; the online belief gives the same as the batch
    assert clf.posterior(hist[:1]) == clf.posterior(hist[0])
    belief = TrackKindBelief(clf)
    for row in hist:
        belief.update(7, row)
    assert np.allclose(list(belief.posterior(7).values()), list(got.values()))
    belief.keep([3])
    assert np.allclose(list(belief.posterior(7).values()), [0.25] * 4)  # forgotten: the priors


def test_feature_dicts_of_track_features_are_read_by_name():
    z = np.zeros(6)
    det = Detection(0.0, np.array([2.0, 0, -4.8, 0, 0, 0]), extent=np.array([0.08, 0.16]))
    obs = Observation(0.1, z, z, z[:4], z[:4], z, z, detections=(det,))
    tracker = MultiTargetTracker()
    tracker.update(obs)
    f = track_features(tracker.tracks[0], obs, seabed_z=-4.85)
    assert np.allclose(f["log_extent"], np.log([0.08, 0.16]))
    assert np.allclose(f["top_height"], [0.05 + 0.04])
    x, y = _sample(6)
    clf = TrackClassifier().fit(x, y)
    assert clf.posterior(f) == clf.posterior(np.log([0.08, 0.16]))
    assert clf.predict(f) == "box"
    two = TrackClassifier(features=("log_extent", "top_height"))
    rows = [{"log_extent": v, "top_height": np.array([0.05 * (1 + k % 3)])} for k, v in enumerate(x)]
    two.fit(rows, y)
    assert two.sizes_ == (2, 1) and two.dim_ == 3
    # a feature the vector lacks is marginalised
    p = two.posterior({"log_extent": np.log([0.08, 0.16])})
    assert max(p, key=p.get) == "box"
    # the same from an array whose columns the sizes split
    arr = np.hstack([x, np.array([r["top_height"] for r in rows])])
    three = TrackClassifier(features=("log_extent", "top_height")).fit(arr, y, sizes=(2, 1))
    assert three.sizes_ == (2, 1) and np.allclose(three.means_, two.means_)
    assert three.posterior({"log_extent": np.log([0.08, 0.16])}) == p
    with pytest.raises(ValidationError, match="sizes"):
        TrackClassifier(features=("log_extent", "top_height")).fit(arr, y, sizes=(2, 2))
    with pytest.raises(ValidationError, match="split"):
        TrackClassifier(features=("log_extent", "top_height")).fit(arr, y)


def test_json_round_trip_gives_the_same_posteriors_and_no_pickle():
    x, y = _sample(7)
    clf = TrackClassifier(reg=2e-4, history_weight=0.1).fit(x, y)
    text = json.dumps(clf.to_json())
    back = TrackClassifier.from_json(json.loads(text))
    again = TrackClassifier.from_json(text)
    probe = np.array([[-2.3, -1.7], [-1.0, -0.2], [-3.5, np.nan]])
    for v in probe:
        assert back.posterior(v) == clf.posterior(v) == again.posterior(v)
    assert back.posterior(probe) == clf.posterior(probe)
    assert back.history_weight == 0.1 and back.reg == 2e-4 and back.labels_ == clf.labels_


def test_validation_names_the_field():
    x, y = _sample(8, scale=0.1)
    with pytest.raises(ValidationError, match="reg"):
        TrackClassifier(reg=0.0)
    with pytest.raises(ValidationError, match="history_weight"):
        TrackClassifier(history_weight=1.5)
    with pytest.raises(ValidationError, match="priors"):
        TrackClassifier(priors={"box": 1.0})
    with pytest.raises(ValidationError, match="groups"):
        TrackClassifier(groups={"rock": "boulder"})
    with pytest.raises(ValidationError, match="features"):
        TrackClassifier(features="log_extent")
    with pytest.raises(ValidationError, match="not fitted"):
        TrackClassifier().posterior(np.zeros(2))
    with pytest.raises(ValidationError, match="labels"):
        TrackClassifier().fit(x, y[:-1])
    with pytest.raises(ValidationError, match="crab"):
        TrackClassifier().fit(x, y[:-1] + ["crab"])
    keep = [i for i, v in enumerate(y) if v != "vessel"]
    with pytest.raises(ValidationError, match="vessel"):
        TrackClassifier().fit(x[keep], [y[i] for i in keep])
    clf = TrackClassifier().fit(x, y)
    with pytest.raises(ValidationError, match="2 columns"):
        clf.posterior(np.zeros(3))
    rec = clf.to_json()
    with pytest.raises(ValidationError, match="format"):
        TrackClassifier.from_json({**rec, "format": "pickle"})
    with pytest.raises(ValidationError, match="covariances"):
        TrackClassifier.from_json({**rec, "covariances": (-np.array(rec["covariances"])).tolist()})
    with pytest.raises(ValidationError, match="not fitted"):
        TrackKindBelief(TrackClassifier())
    with pytest.raises(ValidationError, match="classifier must be a TrackClassifier"):
        TrackKindBelief({"box": 1.0})  # type: ignore[arg-type]


def test_the_confusion_table_counts_and_its_precision_and_recall():
    true = ["box", "box", "box", "stone", "vessel", "obstacle", "obstacle"]
    pred = ["box", "stone", "box", "stone", "vessel", "obstacle", "box"]
    c = track_confusion(true, pred)
    assert c.counts["box"] == {"box": 2, "stone": 1, "vessel": 0, "obstacle": 0}
    assert c.counts["obstacle"] == {"box": 1, "stone": 0, "vessel": 0, "obstacle": 1}
    assert sum(sum(r.values()) for r in c.counts.values()) == 7
    assert c.precision == {"box": 2 / 3, "stone": 1 / 2, "vessel": 1.0, "obstacle": 1.0}
    assert c.recall == {"box": 2 / 3, "stone": 1.0, "vessel": 1.0, "obstacle": 1 / 2}
    assert c.accuracy == 5 / 7
    assert "| box | 2 | 1 | 0 | 0 | 0.667 |" in c.markdown()
    assert math.isnan(track_confusion(["box"], ["box"]).precision["stone"])
    with pytest.raises(ValidationError, match="obstacle"):
        track_confusion(["rock"], ["box"])
    with pytest.raises(ValidationError, match="predicted"):
        track_confusion(["box"], [])


# ---------------------------------------------------------------- partly hidden views


def _hidden_oracle_log_lik(v: np.ndarray, w: float, eps: float, rate: float, mu: np.ndarray, cov: np.ndarray) -> float:
    """log of w [(1 - eps) N(v; mu, cov) + eps prod_d int_0^inf N(v_d + s; mu_d, sd_d) rate e^(-rate s) ds],
    by quadrature."""
    from scipy.integrate import quad
    from scipy.stats import norm

    m = np.isfinite(v)
    clear = multivariate_normal(mu[m], cov[np.ix_(m, m)]).pdf(v[m])
    hid = 1.0
    for d in np.flatnonzero(m):
        sd = math.sqrt(cov[d, d])
        hid *= quad(lambda s, d=d, sd=sd: norm.pdf(v[d] + s, mu[d], sd) * rate * math.exp(-rate * s), 0, np.inf)[0]
    return math.log(w) + math.log((1 - eps) * clear + eps * hid)


def _planted(seed: int, eps: float, n: int = 4000, rate: float = 1.0) -> tuple[np.ndarray, list[str]]:
    """Views of the TRUTH labels, a share ``eps`` of each partly hidden (its log sizes shrunk by Exp(rate) each)."""
    rng = np.random.default_rng(seed)
    xs, ys = [], []
    for lab, (m, c) in TRUTH.items():
        v = rng.multivariate_normal(m, c, n)
        hid = rng.random(n) < eps
        v[hid] -= rng.exponential(1.0 / rate, (int(hid.sum()), 2))
        xs.append(v)
        ys += [lab] * n
    return np.vstack(xs), ys


def test_a_hidden_view_mixture_is_the_clear_gaussian_plus_the_exponentially_modified_one_by_quadrature():
    x, y = _planted(11, 0.15, n=400, rate=2.0)
    clf = TrackClassifier(hidden=0.15, hidden_rate=2.0).fit(x, y)
    assert np.allclose(clf.hidden_, 0.15) and np.allclose(clf.hidden_rate_, 2.0) and np.all(clf.n_iter_ >= 1)
    probes = np.array([[-2.5, -1.8], [-3.4, -2.5], [-4.5, -3.5], [-1.2, -0.5], [-2.2, np.nan], [np.nan, -2.9]])
    for v in probes:
        want = []
        for kind in TRACK_KINDS:
            terms = [
                _hidden_oracle_log_lik(
                    v, clf.weights_[j], clf.hidden_[j], clf.hidden_rate_[j], clf.means_[j], clf.covariances_[j]
                )
                for j, k in enumerate(clf.kind_of_)
                if k == kind
            ]
            want.append(float(logsumexp(terms)))
        np.testing.assert_allclose(clf.kind_log_likelihoods(v)[0], want, rtol=1e-7, atol=1e-7)


@pytest.mark.parametrize("rate", [1.0, 3.0])
def test_em_recovers_a_planted_share_and_rate_of_hidden_views_and_the_clear_sizes(rate):
    x, y = _planted(12, 0.2, rate=rate)
    clf = TrackClassifier(hidden="fit").fit(x, y)
    plain = TrackClassifier().fit(x, y)
    for j, lab in enumerate(clf.labels_):
        mean, cov = (np.array(a) for a in TRUTH[lab])
        assert abs(clf.hidden_[j] - 0.2) < 0.04, (lab, clf.hidden_[j])
        assert abs(clf.hidden_rate_[j] / rate - 1) < 0.25, (lab, clf.hidden_rate_[j])
        assert np.all(np.abs(clf.means_[j] - mean) < 0.04), (lab, clf.means_[j])
        # the plain Gaussian's mean is dragged down by the hidden views; EM's is not
        assert np.all(plain.means_[j] < clf.means_[j])
        np.testing.assert_allclose(np.diag(clf.covariances_[j]), np.diag(cov), rtol=0.35)
        assert 1 <= clf.n_iter_[j] < clf.max_iter


def test_a_box_first_seen_half_hidden_is_a_box_once_it_is_seen_whole():
    # 20 views of a box half hidden (its log sizes minus log 3: those of a stone), then 10 clear ones
    x, y = _planted(13, 0.1, n=600)
    box = np.array(TRUTH["box"][0])
    rng = np.random.default_rng(14)
    hist = np.vstack([box + math.log(1 / 3) + rng.normal(0, 0.05, (20, 2)), box + rng.normal(0, 0.05, (10, 2))])
    mixture = TrackClassifier(hidden="fit").fit(x, y)
    plain = TrackClassifier().fit(x, y)
    assert mixture.predict(hist) == "box" and mixture.posterior(hist)["box"] > 0.99
    assert plain.predict(hist) == "stone"  # the Gaussians take the hidden views as a stone's
    # a view larger than a stone stays as unlikely as the Gaussian says: hiding only shrinks
    big = box + 0.6
    assert mixture.kind_log_likelihoods(big)[0][1] < mixture.kind_log_likelihoods(box)[0][1] - 20


def test_hidden_views_round_trip_through_json_and_the_first_format_still_loads():
    x, y = _planted(15, 0.1, n=300)
    clf = TrackClassifier(hidden="fit", max_iter=40, tol=1e-7).fit(x, y)
    rec = json.loads(json.dumps(clf.to_json()))
    back = TrackClassifier.from_json(rec)
    probe = np.array([[-2.3, -1.7], [-3.9, -2.9], [-3.5, np.nan]])
    np.testing.assert_array_equal(back.kind_log_likelihoods(probe), clf.kind_log_likelihoods(probe))
    assert back.hidden == "fit" and back.max_iter == 40 and back.tol == 1e-7
    np.testing.assert_array_equal(back.hidden_, clf.hidden_)
    np.testing.assert_array_equal(back.hidden_rate_, clf.hidden_rate_)
    old = {k: v for k, v in rec.items() if k not in ("hidden", "hidden_rate", "n_iter")}
    old["format"] = "cogskills.track_classifier/1"
    old["params"] = {k: v for k, v in rec["params"].items() if k not in ("hidden", "hidden_rate", "max_iter", "tol")}
    first = TrackClassifier.from_json(old)  # written before hidden views: plain Gaussians
    assert np.all(first.hidden_ == 0)
    gauss = TrackClassifier.from_json({**old, "hidden": [0.0] * len(clf.labels_)})
    np.testing.assert_array_equal(first.kind_log_likelihoods(probe), gauss.kind_log_likelihoods(probe))
    with pytest.raises(ValidationError, match="hidden"):
        TrackClassifier.from_json({**rec, "hidden": [1.5] * len(clf.labels_)})
    with pytest.raises(ValidationError, match="hidden_rate"):
        TrackClassifier.from_json({**rec, "hidden_rate": [0.0] * len(clf.labels_)})


def test_hidden_validation_names_the_field():
    with pytest.raises(ValidationError, match="hidden"):
        TrackClassifier(hidden="learn")
    with pytest.raises(ValidationError, match="hidden"):
        TrackClassifier(hidden=1.0)
    with pytest.raises(ValidationError, match="hidden"):
        TrackClassifier(hidden=-0.1)
    with pytest.raises(ValidationError, match="hidden_rate"):
        TrackClassifier(hidden_rate=0.0)
    with pytest.raises(ValidationError, match="hidden_rate"):
        TrackClassifier(hidden_rate="learn")
    with pytest.raises(ValidationError, match="max_iter"):
        TrackClassifier(max_iter=0)
    with pytest.raises(ValidationError, match="tol"):
        TrackClassifier(tol=0.0)
