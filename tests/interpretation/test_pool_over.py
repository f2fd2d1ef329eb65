"""Backing an unseen parent configuration off onto its siblings along one parent (``pool_over``)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cogskills import ValidationError
from cogskills.interpretation import (
    SYNTHETIC_STATES,
    GaussianLikelihood,
    InterpretationNetwork,
    frames_to_demos,
    synthetic_model,
)
from cogskills.interpretation._fit import pool_configurations

#: laser given (object, action, grasp), as the campaign networks read it
EVIDENCE = {
    "theta": ("grasp", "phase"),
    "laser": ("object", "action", "grasp"),
    "distance": ("phase",),
    "current": ("regime",),
}


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.integers(0, 11), min_size=4, max_size=80),
    st.integers(0, 2),
)
def test_an_unseen_configuration_takes_its_siblings_rows(config, axis):
    """Oracle: brute force over the configurations of a (2, 3, 2) parent grid."""
    cards = (2, 3, 2)
    conf = np.array(config, np.intp)
    X = np.arange(conf.size, dtype=float)[:, None]
    X2, c2 = pool_configurations(X, conf, cards, axis, 2)
    np.testing.assert_array_equal(X2[: conf.size], X)  # the own rows come first, unchanged
    np.testing.assert_array_equal(c2[: conf.size], conf)
    grid = list(np.ndindex(*cards))
    for k, idx in enumerate(grid):
        own = set(np.flatnonzero(conf == k))
        sib = [
            j for j, other in enumerate(grid) if other != idx and all(other[a] == idx[a] for a in range(3) if a != axis)
        ]
        sib_rows = set(np.flatnonzero(np.isin(conf, sib)))
        state_seen = any(conf_idx[axis] == idx[axis] for conf_idx in (grid[c] for c in conf))
        want = own if len(own) >= 2 or len(sib_rows) < 2 or not state_seen else own | sib_rows
        got = {int(x) for x in X2[c2 == k, 0]}
        assert got == want, (k, idx)


def _frames(seed: int = 3):
    labels, feats = synthetic_model(0).sample(6000, seed)
    keep = ~((labels["object"] == "stone") & (labels["grasp"] == "front"))
    return {k: v[keep] for k, v in labels.items()}, {k: v[keep] for k, v in feats.items()}


def test_the_laser_of_an_object_never_seen_with_a_grasp_is_that_grasps_layout():
    labels, feats = _frames()
    demos = frames_to_demos(labels, feats)
    kw = {"states": SYNTHETIC_STATES, "evidence": EVIDENCE}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        plain = InterpretationNetwork(**kw, likelihoods="gaussian").fit(demos)
        pooled = InterpretationNetwork(
            **kw, likelihoods={k: "gaussian" for k in EVIDENCE} | {"laser": {"kind": "gaussian", "pool_over": "object"}}
        ).fit(demos)
    names = [pooled.states_[p] for p in EVIDENCE["laser"]]
    grid = list(np.ndindex(*[len(n) for n in names]))
    for a in SYNTHETIC_STATES["action"]:
        k = grid.index((names[0].index("stone"), names[1].index(a), names[2].index("front")))
        rows = (labels["action"] == a) & (labels["grasp"] == "front")  # every object but the stone
        oracle = GaussianLikelihood.fit("laser", ("c",), 1, feats["laser"][rows], np.zeros(rows.sum(), np.intp))
        np.testing.assert_allclose(pooled.likelihoods_["laser"].means[k], oracle.means[0], atol=1e-10)
        np.testing.assert_allclose(pooled.likelihoods_["laser"].covariances[k], oracle.covariances[0], atol=1e-10)
        # without it the configuration has the density of every sample (all the layouts)
        everything = feats["laser"].mean(axis=0)
        np.testing.assert_allclose(plain.likelihoods_["laser"].means[k], everything, atol=1e-3)
        assert np.abs(oracle.means[0] - everything).max() > 0.02  # the two are told apart
    # the seen configurations are fitted on their own rows either way
    k = grid.index((names[0].index("box"), 0, names[2].index("front")))
    np.testing.assert_allclose(pooled.likelihoods_["laser"].means[k], plain.likelihoods_["laser"].means[k])


def test_pool_over_must_be_a_parent():
    labels, feats = _frames()
    with pytest.raises(ValidationError, match=r"likelihoods\['laser'\]\['pool_over'\] must be one of the parents"):
        InterpretationNetwork(
            states=SYNTHETIC_STATES,
            evidence=EVIDENCE,
            likelihoods={"laser": {"kind": "gaussian", "pool_over": "phase"}},
        ).fit(frames_to_demos(labels, feats))
