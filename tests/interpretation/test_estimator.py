"""The network as a scikit-learn estimator, and its CPDs counted without pandas."""

from __future__ import annotations

import ast
import copy
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from sklearn.base import clone
from sklearn.exceptions import NotFittedError
from sklearn.utils.validation import check_is_fitted

warnings.filterwarnings("ignore", category=FutureWarning)

from cogskills import ValidationError  # noqa: E402
from cogskills.interpretation import (  # noqa: E402
    PAPER_EVIDENCE,
    SYNTHETIC_STATES,
    CompiledNetwork,
    InterpretationNetwork,
    frames_to_demos,
    synthetic_model,
    synthetic_streams,
)
from cogskills.interpretation._fit import dirichlet_cpds  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
PAPER = {"evidence": PAPER_EVIDENCE, "likelihoods": "gaussian"}
MIXED = {
    "theta": {"kind": "mixture", "reg_covar": 0.1, "max_components": 1},
    "laser": {"kind": "mixture", "n_pca": 4, "max_components": 1, "proximity": True},
    "distance": "histogram",
    "current": "gaussian",
}


@pytest.fixture(scope="module")
def true_net():
    return synthetic_model(0)


@pytest.fixture(scope="module")
def demos(true_net):
    return synthetic_streams(1, 12, model=true_net)


def _arrays(net):
    return net.to_data().arrays


# --------------------------------------------------------------------------- estimator contract
def test_init_stores_parameters_only_and_fit_validates(demos):
    net = InterpretationNetwork(pseudo_count=-1.0, likelihoods="kde")  # no check yet
    assert net.get_params()["pseudo_count"] == -1.0
    assert not [k for k in vars(net) if k.endswith("_")]
    with pytest.raises(ValidationError, match="pseudo_count must be finite and > 0"):
        net.fit(demos)
    with pytest.raises(ValidationError, match="min_samples must be finite and >= 0"):
        InterpretationNetwork(min_samples=-3).fit(demos)
    with pytest.raises(ValidationError, match="unknown likelihood kind 'kde'"):
        net.set_params(pseudo_count=1.0).fit(demos)


def test_fit_returns_self_and_sets_trailing_underscore_attributes(demos):
    net = InterpretationNetwork(states=SYNTHETIC_STATES, **PAPER)
    params = set(net.get_params())
    with pytest.raises(NotFittedError):
        check_is_fitted(net)
    assert net.fit(demos) is net
    check_is_fitted(net)
    public = {k for k in vars(net) if not k.startswith("_")}
    assert public - params, "fit set no attribute"
    assert all(k.endswith("_") for k in public - params), sorted(public - params)
    assert {
        "states_",
        "cpds_",
        "likelihoods_",
        "transition_",
        "compiled_",
        "model_",
        "n_samples_",
        "evidence_parents_",
    } <= public


def test_fit_does_not_change_its_parameters(demos):
    opts = copy.deepcopy(MIXED)
    net = InterpretationNetwork(states=SYNTHETIC_STATES, likelihoods=opts)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        net.fit(demos)
    assert net.likelihoods is opts and opts == MIXED


@pytest.mark.parametrize("likelihoods", ["gaussian", MIXED])
def test_clone_is_unfitted_with_equal_parameters_and_refits_identically(demos, likelihoods):
    kw = dict(
        states=SYNTHETIC_STATES, evidence=PAPER_EVIDENCE, likelihoods=likelihoods, pseudo_count=0.5, random_state=3
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        net = InterpretationNetwork(**kw).fit(demos)
        for source in (net, InterpretationNetwork(**kw)):
            twin = clone(source)
            assert twin is not source and type(twin) is InterpretationNetwork
            assert twin.get_params() == source.get_params()
            with pytest.raises(NotFittedError):
                check_is_fitted(twin)
            with pytest.raises(ValidationError, match="not fitted"):
                twin.query({})
            a, b = _arrays(twin.fit(demos)), _arrays(net)
            assert a.keys() == b.keys()
            for k in a:
                np.testing.assert_array_equal(a[k], b[k], err_msg=k)


def test_set_params_then_fit_uses_them(demos):
    net = InterpretationNetwork(states=SYNTHETIC_STATES, **PAPER).fit(demos)
    before = net.cpds_["grasp"][1].copy()
    net.set_params(pseudo_count=50.0).fit(demos)
    assert not np.allclose(net.cpds_["grasp"][1], before)
    # a large prior pulls every column towards uniform
    assert np.ptp(net.cpds_["grasp"][1], axis=0).max() < np.ptp(before, axis=0).max()


def test_loaded_network_keeps_its_parameters(demos):
    from cogskills import model_from_data

    net = InterpretationNetwork(
        states=SYNTHETIC_STATES, pseudo_count=0.25, min_samples=5, regime_thresholds=(2.0, 7.0), random_state=4, **PAPER
    ).fit(demos)
    back = model_from_data(net.to_data())
    want = net.get_params()
    got = back.get_params()
    for k in (
        "pseudo_count",
        "reg_covar",
        "min_samples",
        "transition_pseudo_count",
        "regime_thresholds",
        "random_state",
    ):
        assert got[k] == want[k], k
    check_is_fitted(back)


# --------------------------------------------------------------------------- CPDs without pandas
def _pgmpy_fit_cpds(structure, states, table, pseudo_count):
    """The CPDs pgmpy's Bayesian estimator gives on a DataFrame (pgmpy needs pandas for this)."""
    import pandas as pd
    from pgmpy.models import DiscreteBayesianNetwork

    model = DiscreteBayesianNetwork()
    model.add_nodes_from(structure)
    model.add_edges_from([(p, v) for v, ps in structure.items() for p in ps])
    df = pd.DataFrame({v: table[v] for v in structure})
    names = {v: list(s) for v, s in states.items()}
    try:  # pgmpy >= 1.1.2: an estimator instance
        from pgmpy.parameter_estimator import DiscreteBayesianEstimator

        model.fit(
            df,
            estimator=DiscreteBayesianEstimator(
                state_names=names, prior_type="dirichlet", pseudo_counts=float(pseudo_count)
            ),
        )
    except ImportError:  # pgmpy 1.1.0: the estimator class and its options
        from pgmpy.estimators import BayesianEstimator

        model.fit(
            df,
            estimator=BayesianEstimator,
            state_names=names,
            prior_type="dirichlet",
            pseudo_counts=float(pseudo_count),
        )
    out = {}
    for v, parents in structure.items():
        cpd = model.get_cpds(v)
        scope = list(cpd.variables)
        t = np.asarray(cpd.get_values(), float).reshape([len(cpd.state_names[u]) for u in scope])
        for ax, u in enumerate(scope):
            t = np.take(t, [list(cpd.state_names[u]).index(s) for s in states[u]], axis=ax)
        out[v] = np.transpose(t, [scope.index(u) for u in (v, *parents)])
    return out


@settings(max_examples=12, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(2, 400), pseudo=st.sampled_from([1e-3, 0.5, 1.0, 7.0]))
def test_counted_cpds_equal_pgmpy_bayesian_estimator(seed, n, pseudo):
    rng = np.random.default_rng(seed)
    structure = {"a": (), "b": ("a",), "c": ("a", "b"), "d": ("c",)}
    states = {"a": ("x", "y"), "b": ("p", "q", "r"), "c": ("u", "v"), "d": ("k", "l", "m", "n")}
    # skewed draws: some states and parent configurations stay unseen
    idx = {v: np.minimum(rng.geometric(0.6, n) - 1, len(s) - 1) for v, s in states.items()}
    table = {v: np.asarray(states[v])[idx[v]] for v in structure}
    cards = {v: len(s) for v, s in states.items()}
    ours = dirichlet_cpds(structure, cards, idx, pseudo)
    theirs = _pgmpy_fit_cpds(structure, states, table, pseudo)
    for v in structure:
        assert ours[v][0] == structure[v]
        np.testing.assert_allclose(ours[v][1], theirs[v], rtol=0, atol=1e-12, err_msg=v)


def test_fitted_network_cpds_equal_the_pgmpy_fit(true_net):
    labels, feats = true_net.sample(3_000, 5)
    demos = [d for d in frames_to_demos(labels, feats) if d.object != "vessel"]  # an unseen state
    with (
        pytest.warns(UserWarning, match="never seen in training: object='vessel'"),
        pytest.warns(UserWarning, match="laser: parent configuration.*object=vessel have fewer than 2"),
    ):
        net = InterpretationNetwork(states=SYNTHETIC_STATES, pseudo_count=0.7, **PAPER).fit(demos)
    from cogskills.interpretation import frame_labels

    lab = [frame_labels(d) for d in demos]
    table = {v: np.concatenate([x[v] for x in lab]) for v in net.variables}
    structure = {v: net.cpds_[v][0] for v in net.variables}
    theirs = _pgmpy_fit_cpds(structure, net.states_, table, 0.7)
    for v in net.variables:
        np.testing.assert_allclose(net.cpds_[v][1], theirs[v], rtol=0, atol=1e-12, err_msg=v)
    # pgmpy holds the same tables
    comp = CompiledNetwork.from_pgmpy(net.model_)
    np.testing.assert_allclose(comp.log_joint, net.compiled_.log_joint, atol=1e-12)


def test_the_project_does_not_import_pandas():
    found = []
    for pkg in ("cogskills", "memory_db", "scenarios", "trainers"):
        for path in (ROOT / pkg).rglob("*.py"):
            for node in ast.walk(ast.parse(path.read_text(), str(path))):
                names = []
                if isinstance(node, ast.Import):
                    names = [a.name for a in node.names]
                elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                    names = [node.module]
                if any(n == "pandas" or n.startswith("pandas.") for n in names):
                    found.append(f"{path.relative_to(ROOT)}:{node.lineno}")
    assert not found, found
