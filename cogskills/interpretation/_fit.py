"""Fitting the interpretation network from labelled streams.

The discrete CPDs are Bayesian (Dirichlet) estimates: with :math:`n_{xu}`
the number of samples with the variable in state :math:`x` and its parents
in configuration :math:`u`, and :math:`\\alpha` the pseudo count of every
cell,

.. math:: P(x \\mid u) = \\frac{n_{xu} + \\alpha}{\\sum_{x'} (n_{x'u} + \\alpha)},

which is pgmpy's ``DiscreteBayesianEstimator(prior_type="dirichlet",
pseudo_counts=alpha)``, computed here from counts gathered with
``np.add.at``; pgmpy holds the result as TabularCPDs
(:meth:`InterpretationNetwork.to_pgmpy`).  Continuous evidence gets one
likelihood per parent configuration (:mod:`._likelihood`); the phase
transition matrix is the same Dirichlet estimate over consecutive samples.
"""

from __future__ import annotations

import warnings
from collections.abc import Iterable, Mapping, Sequence
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from ..data import Demonstration
from ..labels import vocabulary
from ..validation import ValidationError
from ._config import DEFAULT_STRUCTURE, NetworkConfig
from ._levels import REGIME_THRESHOLDS, regime_level
from ._likelihood import LIKELIHOOD_KINDS, Likelihood

__all__ = [
    "TrainingData",
    "collect",
    "dirichlet_cpds",
    "fit_likelihoods",
    "frame_labels",
    "phase_transition",
]


def frame_labels(
    demo: Demonstration,
    variables: Iterable[str] = tuple(DEFAULT_STRUCTURE),
    thresholds: tuple[float, float] = REGIME_THRESHOLDS,
) -> dict[str, NDArray[np.str_]]:
    """True label of every sample of ``demo`` for each known variable, ``(n,)`` arrays.

    ``action``, ``object``, ``grasp`` come from the demonstration's labels,
    ``phase`` from its per-sample phase, ``regime`` from
    ``meta["regime_level"]`` when present, else from
    :func:`regime_level` of ``features["current"]`` per sample.  A variable
    without a source is left out.

    Parameters
    ----------
    demo : Demonstration
        A labelled stream.
    variables : iterable of str, default=tuple(DEFAULT_STRUCTURE)
        The variables wanted.
    thresholds : (float, float), default=REGIME_THRESHOLDS
        Force magnitudes (N) of :func:`regime_level`.

    Returns
    -------
    dict of str to ndarray of str, shape (n,)

    Examples
    --------
    >>> import numpy as np
    >>> from cogskills import Demonstration
    >>> from cogskills.interpretation import frame_labels
    >>> d = Demonstration(np.arange(3.0), np.zeros((3, 1)), action="push", object="box",
    ...                   grasp="front", phase=["approach", "reach", "reach"],
    ...                   features={"current": np.tile([0.0, 8.0, 0.0], (3, 1))})
    >>> {v: a.tolist() for v, a in frame_labels(d).items()}["regime"]
    ['high', 'high', 'high']
    """
    n = demo.n_samples
    out: dict[str, NDArray[np.str_]] = {}
    for v in variables:
        if v in ("action", "object", "grasp"):
            out[v] = np.full(n, getattr(demo, v))
        elif v == "phase" and demo.phase is not None:
            out[v] = np.asarray(demo.phase)
        elif v == "regime":
            level = demo.meta.get("regime_level")
            if level is not None:
                out[v] = np.full(n, vocabulary("regime").check(str(level)))
            elif "current" in demo.features and demo.features["current"].shape[1] == 3:
                out[v] = np.asarray([regime_level(c, thresholds) for c in demo.features["current"]])
    return out


class TrainingData(NamedTuple):
    """Labelled samples of every stream, concatenated and checked.

    Attributes
    ----------
    state_index : dict of str to ndarray of int, shape (N,)
        State index of every sample, per discrete variable.
    features : dict of str to ndarray, shape (N, dim)
        Every continuous evidence.
    phase_sequences : list of ndarray of int
        Per stream, the phase index of every sample (empty without a phase
        variable).
    n_streams : int
        Number of streams.
    """

    state_index: dict[str, NDArray[np.intp]]
    features: dict[str, NDArray[np.float64]]
    phase_sequences: list[NDArray[np.intp]]
    n_streams: int

    @property
    def n_samples(self) -> int:
        """Number ``N`` of samples."""
        return int(next(iter(self.state_index.values())).shape[0])


def _state_indices(
    i: int,
    d: Demonstration,
    structure: Mapping[str, Sequence[str]],
    states: Mapping[str, Sequence[str]],
    pos: Mapping[str, Mapping[str, int]],
    regime_thresholds: tuple[float, float],
) -> dict[str, NDArray[np.intp]]:
    """State index per sample of every variable of ``structure`` for ``demos[i]``, checked."""
    lab = frame_labels(d, structure, regime_thresholds)
    out: dict[str, NDArray[np.intp]] = {}
    for v in structure:
        if v not in lab:
            how = (
                "per-sample phase= labels"
                if v == "phase"
                else "meta['regime_level'] or a 'current' feature (n, 3)"
                if v == "regime"
                else f"a {v} label"
            )
            raise ValidationError(f"demos[{i}] has no {v} label; give it {how}")
        bad = sorted(set(lab[v].tolist()) - set(states[v]))
        if bad:
            raise ValidationError(
                f"demos[{i}] has {v} {bad[0]!r}, not among the network's {v} states "
                f"{states[v]}; add it to states={{{v!r}: ...}}"
            )
        out[v] = np.asarray([pos[v][s] for s in lab[v].tolist()], np.intp)
    return out


def collect(
    demos: Sequence[Demonstration],
    config: NetworkConfig,
    regime_thresholds: tuple[float, float] = REGIME_THRESHOLDS,
) -> TrainingData:
    """Labels and features of ``demos`` for a network of ``config``, checked.

    Raises
    ------
    ValidationError
        On an empty list, a non-demonstration, a missing label or feature,
        a state outside the network's, features of different widths, or
        fewer than 2 samples in all.

    Warns
    -----
    UserWarning
        For every state never seen (its CPD entries come from the prior).
    """
    structure, evidence, states = config
    demos = list(demos)
    if not demos:
        raise ValidationError("demos is empty; pass at least one labelled demonstration")
    pos = {v: {s: j for j, s in enumerate(states[v])} for v in structure}
    index: dict[str, list[NDArray[np.intp]]] = {v: [] for v in structure}
    feats: dict[str, list[NDArray[np.float64]]] = {e: [] for e in evidence}
    phase_seqs: list[NDArray[np.intp]] = []
    dims: dict[str, int] = {}
    for i, d in enumerate(demos):
        if not isinstance(d, Demonstration):
            raise ValidationError(f"demos[{i}] is a {type(d).__name__}, not a Demonstration")
        for v, ix in _state_indices(i, d, structure, states, pos, regime_thresholds).items():
            index[v].append(ix)
        for e in evidence:
            if e not in d.features:
                raise ValidationError(f"demos[{i}] has no feature {e!r}; record it or drop {e!r} from evidence=")
            arr = d.features[e]
            if dims.setdefault(e, arr.shape[1]) != arr.shape[1]:
                raise ValidationError(
                    f"Expected features[{e!r}] of demos[{i}] with {dims[e]} columns (as demos[0]), got {arr.shape[1]}"
                )
            feats[e].append(arr)
        if "phase" in structure:
            phase_seqs.append(index["phase"][-1])
    data = TrainingData(
        {v: np.concatenate(index[v]) for v in structure},
        {e: np.concatenate(feats[e]) for e in evidence},
        phase_seqs,
        len(demos),
    )
    n = data.n_samples
    if n < 2:
        raise ValidationError(f"the demonstrations hold {n} samples; at least 2 are needed")
    unseen = [
        f"{v}={s!r}"
        for v in structure
        for s, c in zip(states[v], np.bincount(data.state_index[v], minlength=len(states[v])))
        if c == 0
    ]
    if unseen:
        warnings.warn(
            f"state(s) never seen in training: {', '.join(unseen)}; their CPD entries come "
            f"from the Dirichlet prior and their likelihoods from the pooled Gaussian",
            UserWarning,
            stacklevel=4,  # collect <- _fit <- fit <- its caller
        )
    return data


def dirichlet_cpds(
    structure: Mapping[str, tuple[str, ...]],
    cards: Mapping[str, int],
    index: Mapping[str, NDArray[np.intp]],
    pseudo_count: float,
) -> dict[str, tuple[tuple[str, ...], NDArray[np.float64]]]:
    """Dirichlet estimate of every CPD from the samples' state indices.

    Parameters
    ----------
    structure : mapping of str to tuple of str
        Every variable and its parents.
    cards : mapping of str to int
        Cardinality of every variable.
    index : mapping of str to ndarray of int, shape (N,)
        State index of every sample, per variable.
    pseudo_count : float
        Dirichlet pseudo count added to every cell.

    Returns
    -------
    dict of str to (tuple of str, ndarray)
        Parents and CPD of shape ``(card, *parent_cards)``; every column
        sums to one.
    """
    out = {}
    for v, parents in structure.items():
        counts = np.zeros((cards[v], *[cards[p] for p in parents]))
        np.add.at(counts, (index[v], *[index[p] for p in parents]), 1.0)
        counts += float(pseudo_count)
        out[v] = (tuple(parents), counts / counts.sum(axis=0, keepdims=True))
    return out


def fit_likelihoods(
    data: TrainingData,
    config: NetworkConfig,
    specs: Mapping[str, tuple[str, dict[str, Any]]],
    *,
    reg_covar: float,
    min_samples: int,
    random_state: int,
) -> dict[str, Likelihood]:
    """One likelihood per continuous evidence, of the kind and options of ``specs``.

    ``reg_covar`` and (for mixtures) ``random_state`` are the network's; a
    per-evidence ``reg_covar`` in ``specs`` wins.  A spec's ``pool_over``
    (a parent) gives a configuration with too few samples the pooled density of
    the configurations that differ from it in that parent only
    (``pool_configurations``), instead of the density of all samples.
    """
    structure, evidence, states = config
    out: dict[str, Likelihood] = {}
    for e, parents in evidence.items():
        cards = [len(states[p]) for p in parents]
        conf = (
            np.ravel_multi_index(tuple(data.state_index[p] for p in parents), cards)
            if parents
            else np.zeros(data.n_samples, np.intp)
        )
        names = (
            [", ".join(f"{p}={states[p][j]}" for p, j in zip(parents, combo)) for combo in np.ndindex(*cards)]
            if parents
            else ["(none)"]
        )
        kind, given = specs[e]
        options = dict(given)
        if kind == "mixture":
            options.setdefault("random_state", int(random_state))
        options.setdefault("reg_covar", float(reg_covar))
        X = data.features[e]
        pool_over = options.pop("pool_over", None)
        if pool_over is not None:
            X, conf = pool_configurations(X, conf, cards, parents.index(pool_over), max(2, int(min_samples)))
        out[e] = LIKELIHOOD_KINDS[kind].fit(
            e,
            parents,
            int(np.prod(cards, dtype=int)),
            X,
            conf,
            min_samples=int(min_samples),
            config_names=names,
            **options,
        )
    return out


def pool_configurations(
    X: NDArray[np.float64], config: NDArray[np.intp], cards: Sequence[int], axis: int, min_rows: int
) -> tuple[NDArray[np.float64], NDArray[np.intp]]:
    """Back off an unseen parent configuration onto its siblings along one parent.

    A configuration with fewer than ``min_rows`` samples gets, as its own, the
    samples of every configuration that differs from it in parent ``axis`` only
    (when those have any): its density becomes theirs pooled, so the evidence
    says nothing about that parent there.  Only a state of that parent seen in
    some other configuration is backed off: a state never seen at all keeps the
    kind's pooled density of all samples (it must not fit as well as the seen
    ones).  E.g. the laser given (object, action, grasp) pooled over the object:
    a scan of an object never picked up with a grasp is compared with that
    grasp's layout, not with every layout of the training set, where the grasp's
    own objects fit it far better.

    Parameters
    ----------
    X : ndarray, shape (N, dim)
    config : ndarray of int, shape (N,)
        C-order index of each sample's parent configuration over ``cards``.
    cards : sequence of int
        Cardinality of each parent.
    axis : int
        The parent pooled over.
    min_rows : int

    Returns
    -------
    X, config : the samples with the borrowed rows appended, and their configurations.

    Complexity: O(N) per configuration backed off.
    """
    cards = [int(c) for c in cards]
    k = int(np.prod(cards, dtype=int))
    counts = np.bincount(config, minlength=k)
    seen = counts.reshape(cards).sum(axis=tuple(a for a in range(len(cards)) if a != axis)) > 0
    extra_x, extra_c = [X], [config]
    for kk in np.flatnonzero(counts < min_rows):
        idx = [int(i) for i in np.unravel_index(int(kk), cards)]
        if not seen[idx[axis]]:
            continue
        sib = [
            int(np.ravel_multi_index((*idx[:axis], j, *idx[axis + 1 :]), cards))
            for j in range(cards[axis])
            if j != idx[axis]
        ]
        rows = np.flatnonzero(np.isin(config, sib))
        if rows.size >= min_rows:
            extra_x.append(X[rows])
            extra_c.append(np.full(rows.size, kk, np.intp))
    return np.concatenate(extra_x), np.concatenate(extra_c)


def phase_transition(sequences: Sequence[NDArray[np.intp]], n_phases: int, pseudo_count: float) -> NDArray[np.float64]:
    """Dirichlet estimate of ``P(P_t = j | P_{t-1} = i)`` from phase index sequences, (k, k)."""
    counts = np.full((n_phases, n_phases), float(pseudo_count))
    for seq in sequences:
        np.add.at(counts, (seq[:-1], seq[1:]), 1.0)
    out: NDArray[np.float64] = counts / counts.sum(axis=1, keepdims=True)
    return out
