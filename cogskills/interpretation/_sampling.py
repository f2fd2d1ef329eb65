"""Ancestral sampling of frames from a fitted interpretation network (Santos et al., Fig. 2)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

from ._likelihood import Likelihood

__all__ = ["ancestral_sample"]


def ancestral_sample(
    variables: Sequence[str],
    cpds: Mapping[str, tuple[tuple[str, ...], NDArray[np.float64]]],
    likelihoods: Mapping[str, Likelihood],
    states: Mapping[str, Sequence[str]],
    n: int,
    rng: np.random.Generator,
) -> tuple[dict[str, NDArray[np.str_]], dict[str, NDArray[np.float64]]]:
    """``n`` independent frames: each variable drawn after its parents, then every feature.

    Parameters
    ----------
    variables : sequence of str
        The discrete variables; their draws follow this order among those
        whose parents are drawn.
    cpds : mapping of str to (parents, ndarray of shape (card, *parent_cards))
    likelihoods : mapping of str to Likelihood
    states : mapping of str to sequence of str
    n : int
    rng : numpy Generator

    Returns
    -------
    labels : dict of str to ndarray of str, shape (n,)
    features : dict of str to ndarray, shape (n, dim)
    """
    idx: dict[str, NDArray[np.intp]] = {}
    pending = list(variables)
    while pending:
        for v in list(pending):
            parents, table = cpds[v]
            if all(p in idx for p in parents):
                card = table.shape[0]
                cols = table.reshape(card, -1)
                conf = (
                    np.ravel_multi_index(tuple(idx[p] for p in parents), table.shape[1:])
                    if parents
                    else np.zeros(n, np.intp)
                )
                cdf = np.cumsum(cols[:, conf], axis=0)
                u = rng.random(n)
                idx[v] = np.minimum((u[None, :] > cdf).sum(axis=0), card - 1)
                pending.remove(v)
    feats = {}
    for e, g in likelihoods.items():
        conf = (
            np.ravel_multi_index(tuple(idx[p] for p in g.parents), [len(states[p]) for p in g.parents])
            if g.parents
            else np.zeros(n, np.intp)
        )
        feats[e] = g.sample(conf, rng)
    labels = {v: np.asarray(states[v])[idx[v]] for v in variables}
    return labels, feats
