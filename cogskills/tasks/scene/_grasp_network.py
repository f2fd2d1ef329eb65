r"""The grasp decision's discrete Bayesian network: structure, bins, CPDs, inference.

Nodes (pgmpy ``DiscreteBayesianNetwork``):

* ``A`` (the action) and ``O`` (the goal's kind), roots;
* per grasp :math:`g` seen for any action and per feature :math:`n` the robot
  measures, ``F:g:n``: the feature's bin (:func:`learn_cuts`) or ``"none"``
  (no learned approach of :math:`g` for the action: nothing measured);
* per grasp ``X:g`` (``"yes"``/``"no"``): the teacher admits :math:`g` and the
  robot has an approach to it, parents ``A`` and ``F:g:*``;
* ``G``, parents ``A``, ``O`` and every ``X:g``: the teacher's choice among
  the admissible grasps (its order of preference is a column of this CPD).

Every CPD is the Dirichlet (Bayesian) estimate

.. math:: P(x \mid u) = \frac{n_{xu} + \alpha}{\sum_{x'} (n_{x'u} + \alpha)},

with :math:`n_{xu}` the records with the node in state :math:`x` and its
parents in configuration :math:`u` and :math:`\alpha` the pseudo count of
every cell (the estimate of pgmpy's ``DiscreteBayesianEstimator(prior_type="dirichlet")``,
counted with NumPy; a test checks the two agree);
a record missing a node or a parent (``NaN``: a grasp whose admissibility the
record does not say) counts for none of that node's cells.

The network is queried with pgmpy's ``VariableElimination`` for
:math:`P(G \mid A, O, F)`, the admissibility nodes summed out.  It is stored
as JSON (nodes, states, parents, CPD tables, bins), never pickled.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from cogskills.validation import ValidationError

__all__ = [
    "NO",
    "NONE",
    "YES",
    "CPDTable",
    "GraspNetwork",
    "admit_node",
    "bin_state",
    "feature_node",
    "fit_network",
    "learn_cuts",
]

#: a feature node's state when the robot measured nothing for the grasp (no learned approach)
NONE = "none"
#: the admissibility nodes' states
NO, YES = "no", "yes"
#: candidate cut points per feature: these quantiles of its training values
_QUANTILES = np.linspace(0.02, 0.98, 49)


def feature_node(action: str, grasp: str, name: str) -> str:
    """The node of feature ``name`` of ``grasp`` for ``action``."""
    return f"F:{action}:{grasp}:{name}"


def admit_node(action: str, grasp: str) -> str:
    """The admissibility node of ``grasp`` for ``action``."""
    return f"X:{action}:{grasp}"


def bin_state(value: float, cuts: Sequence[float]) -> str:
    """The bin state ``"b<k>"`` of ``value``: ``k`` cuts lie at or below it."""
    return f"b{int(np.searchsorted(np.asarray(cuts, float), float(value), side='right'))}"


def _loglik(codes: NDArray[np.int64], y: NDArray[np.int64]) -> tuple[float, int]:
    """Maximum log-likelihood of binary ``y`` given the cell ``codes`` (small integers >= 0); the
    number of non-empty cells."""
    n = np.bincount(codes)
    k = np.bincount(codes, weights=y)
    ll = 0.0
    for c in (k, n - k):
        m = c > 0
        ll += float(np.sum(c[m] * np.log(c[m] / n[m])))
    return ll, int(np.count_nonzero(n))


def learn_cuts(
    x: NDArray[np.float64], y: NDArray[np.int64], group: NDArray[np.int64], *, max_bins: int
) -> list[list[float]]:
    """Cut points per feature column that best tell the admissible rows from the others.

    Greedy joint discretisation: starting from one bin per feature, each step adds the cut
    (over every feature and every candidate, the quantiles :data:`_QUANTILES` of its values)
    that most raises the Bayesian information criterion of ``y`` given the cell (``group`` and
    every feature's bin), :math:`\\log L - \\tfrac12 \\log N` per non-empty cell; it stops when
    no cut raises it or every feature has ``max_bins`` bins.

    Parameters
    ----------
    x : ndarray of shape (n, k)
        The rows' feature values.
    y : ndarray of shape (n,)
        1 where the grasp was admissible.
    group : ndarray of shape (n,)
        A code per row the cells are split by too (the action).
    max_bins : int
        At most this many bins per feature.

    Returns
    -------
    list of k lists of float
        The sorted cuts of each feature.
    """
    n, k = x.shape
    cuts: list[list[float]] = [[] for _ in range(k)]
    if n == 0:
        return cuts
    cands = [np.unique(np.quantile(x[:, j], _QUANTILES)) for j in range(k)]
    penalty = 0.5 * math.log(n)

    def score(cs: list[list[float]]) -> float:
        codes = group.astype(np.int64)
        for j in range(k):
            codes = codes * (len(cs[j]) + 1) + np.searchsorted(np.asarray(cs[j]), x[:, j], side="right")
        ll, cells = _loglik(codes, y)
        return ll - penalty * cells

    best = score(cuts)
    while True:
        step: tuple[float, int, float] | None = None
        for j in range(k):
            if len(cuts[j]) + 1 >= max_bins:
                continue
            for c in cands[j]:
                if float(c) in cuts[j]:
                    continue
                trial = [list(cs) for cs in cuts]
                trial[j] = sorted([*trial[j], float(c)])
                s = score(trial)
                if s > best + 1e-9 and (step is None or s > step[0]):
                    step = (s, j, float(c))
        if step is None:
            return cuts
        best, j, c = step
        cuts[j] = sorted([*cuts[j], c])


@dataclass(frozen=True)
class CPDTable:
    """One CPD: ``values[state, column]`` of ``variable`` over ``states``, the columns the
    configurations of ``parents`` (their ``parent_states``) with the last parent fastest."""

    variable: str
    states: tuple[str, ...]
    parents: tuple[str, ...]
    parent_states: tuple[tuple[str, ...], ...]
    values: NDArray[np.float64]

    def column(self, evidence: Mapping[str, str]) -> NDArray[np.float64]:
        """The distribution of the variable for its parents' states in ``evidence``, shape (states,)."""
        idx = 0
        for p, ps in zip(self.parents, self.parent_states):
            idx = idx * len(ps) + ps.index(evidence[p])
        out: NDArray[np.float64] = self.values[:, idx]
        return out

    def to_json(self) -> dict[str, Any]:
        return {
            "variable": self.variable,
            "states": list(self.states),
            "parents": list(self.parents),
            "parent_states": [list(s) for s in self.parent_states],
            "values": self.values.tolist(),
        }

    @classmethod
    def from_json(cls, d: Mapping[str, Any]) -> CPDTable:
        t = cls(
            str(d["variable"]),
            tuple(d["states"]),
            tuple(d["parents"]),
            tuple(tuple(s) for s in d["parent_states"]),
            np.asarray(d["values"], float),
        )
        cols = int(np.prod([len(s) for s in t.parent_states], dtype=int))
        if t.values.shape != (len(t.states), cols) or len(t.parents) != len(t.parent_states):
            raise ValidationError(
                f"GraspDecider CPD of {t.variable!r}: values must have shape (states, parent configurations) = "
                f"({len(t.states)}, {cols}), got {t.values.shape}"
            )
        if not np.allclose(t.values.sum(axis=0), 1.0) or (t.values < 0).any():
            raise ValidationError(f"GraspDecider CPD of {t.variable!r}: every column must be a distribution")
        return t


class GraspNetwork:
    """The fitted network (module docstring): its CPD tables, bins and pgmpy inference.

    Parameters
    ----------
    cpds : mapping of str to CPDTable
        One table per node.
    cuts : mapping of str to list of float
        The bins' cut points per feature node.
    features : sequence of str
        The per-grasp features the network reads.
    """

    def __init__(self, cpds: Mapping[str, CPDTable], cuts: Mapping[str, Sequence[float]], features: Sequence[str]):
        self.cpds = dict(cpds)
        self.cuts = {k: [float(c) for c in v] for k, v in cuts.items()}
        self.features = tuple(features)
        self.grasps = tuple(g for g in self.cpds["G"].states)
        #: the (action, grasp) pairs with an admissibility node
        self.pairs = tuple(tuple(v.split(":", 2)[1:]) for v in self.cpds if v.startswith("X:"))
        self._infer: Any = None

    # --------------------------------------------------------------- estimation
    @classmethod
    def estimate(
        cls,
        rows: Sequence[Mapping[str, str | None]],
        states: Mapping[str, Sequence[str]],
        parents: Mapping[str, Sequence[str]],
        cuts: Mapping[str, Sequence[float]],
        features: Sequence[str],
        pseudo_counts: Mapping[str, float | NDArray[np.float64]],
    ) -> GraspNetwork:
        """CPDs by pgmpy's Dirichlet estimate from ``rows`` (node -> state, None: missing) with
        ``pseudo_counts`` per node (one count for every cell, or a table over the node's states and
        its parents' configurations in sorted order)."""
        # the Dirichlet estimate pgmpy's DiscreteBayesianEstimator makes (its parents sorted, a row
        # missing the node or a parent left out of that node's counts), counted with NumPy: the
        # project reads no DataFrame
        tables = {}
        for v, sv in states.items():
            ps = tuple(sorted(parents.get(v, ())))
            pstates = tuple(tuple(states[p]) for p in ps)
            col = {st: k for k, st in enumerate(itertools.product(*pstates))}
            row = {st: k for k, st in enumerate(sv)}
            counts: NDArray[np.float64] = np.zeros((len(sv), len(col)))
            for r in rows:
                x, cfg = r.get(v), [r.get(p) for p in ps]
                if x is not None and all(c is not None for c in cfg):
                    counts[row[x], col[tuple(str(c) for c in cfg)]] += 1.0
            counts += np.asarray(pseudo_counts[v], float)
            with np.errstate(invalid="ignore", divide="ignore"):
                vals = counts / counts.sum(axis=0, keepdims=True)
            tables[v] = CPDTable(v, tuple(sv), ps, pstates, vals)
        return cls(tables, cuts, features)

    # --------------------------------------------------------------- inference
    def to_pgmpy(self) -> Any:
        """The network as a pgmpy ``DiscreteBayesianNetwork`` with TabularCPDs."""
        from pgmpy.factors.discrete import TabularCPD
        from pgmpy.models import DiscreteBayesianNetwork

        model = DiscreteBayesianNetwork([(p, v) for v, t in self.cpds.items() for p in t.parents])
        model.add_nodes_from(self.cpds)
        for v, t in self.cpds.items():
            model.add_cpds(
                TabularCPD(
                    v,
                    len(t.states),
                    t.values,
                    evidence=list(t.parents) or None,
                    evidence_card=[len(s) for s in t.parent_states] or None,
                    state_names={v: list(t.states), **{p: list(s) for p, s in zip(t.parents, t.parent_states)}},
                )
            )
        return model

    def evidence(self, action: str, obj: str | None, feats: Mapping[str, Mapping[str, float]] | None) -> dict[str, str]:
        """The evidence of a scene: ``A``, ``O`` (left out when None or unseen) and every feature
        node's bin (``"none"`` for a grasp without features and for another action's nodes; left
        out when ``feats`` is None)."""
        ev = {"A": action}
        if obj is not None and obj in self.cpds["O"].states:
            ev["O"] = obj
        if feats is not None:
            for a, g in self.pairs:
                f = feats.get(g) if a == action else None
                for n in self.features:
                    node = feature_node(a, g, n)
                    if node in self.cpds:
                        ev[node] = NONE if f is None else bin_state(float(f[n]), self.cuts.get(node, ()))
        return ev

    def query(self, evidence: Mapping[str, str]) -> dict[str, float]:
        """:math:`P(G \\mid \\text{evidence})` by pgmpy's variable elimination."""
        if self._infer is None:
            from pgmpy.inference import VariableElimination

            self._infer = VariableElimination(self.to_pgmpy())
        q = self._infer.query(["G"], evidence=dict(evidence), show_progress=False)
        names = q.state_names["G"]
        return {str(g): float(p) for g, p in zip(names, np.asarray(q.values, float))}

    def admissibility(self, action: str, feats: Mapping[str, Mapping[str, float]]) -> dict[str, float]:
        """:math:`P(X_{a g} = \\text{yes} \\mid F_{a g})` per grasp of ``feats`` the network has a
        node of for ``action`` (its CPD's column: every parent observed)."""
        ev = self.evidence(action, None, feats)
        out = {}
        for g in feats:
            t = self.cpds.get(admit_node(action, g))
            if t is not None:
                out[g] = float(t.column(ev)[t.states.index(YES)])
        return out

    def order(self, action: str, obj: str, grasps: Sequence[str]) -> tuple[str, ...]:
        """``grasps`` (the action's) by the teacher's preference the ``G`` CPD holds: the most
        probable choice with every one of them admissible first, then with that one not, and so on."""
        t = self.cpds["G"]
        rest = [g for g in grasps if admit_node(action, g) in t.parents]
        out: list[str] = []
        while rest:
            ev = {"A": action, "O": obj, **{p: NO for p in t.parents if p.startswith("X:")}}
            ev.update({admit_node(action, g): YES for g in rest})
            col = t.column(ev)
            best = max(rest, key=lambda g: (float(col[t.states.index(g)]), -rest.index(g)))
            out.append(best)
            rest.remove(best)
        return tuple(out)

    # --------------------------------------------------------------- storage
    def to_json(self) -> dict[str, Any]:
        return {"cpds": [t.to_json() for t in self.cpds.values()], "cuts": dict(self.cuts)}

    @classmethod
    def from_json(cls, d: Mapping[str, Any], features: Sequence[str]) -> GraspNetwork:
        tables = {}
        for c in d["cpds"]:
            t = CPDTable.from_json(c)
            tables[t.variable] = t
        for v in ("A", "O", "G"):
            if v not in tables:
                raise ValidationError(f"GraspDecider network has no CPD of {v!r}; refit it")
        for t in tables.values():
            for p in t.parents:
                if p not in tables:
                    raise ValidationError(f"GraspDecider CPD of {t.variable!r} names an unknown parent {p!r}")
        return cls(tables, d.get("cuts", {}), features)


def _row(r: Any, pairs: Sequence[tuple[str, str]], features: Sequence[str], with_features: bool) -> dict[str, Any]:
    """A record's node values before binning (features as floats; None: missing)."""
    row: dict[str, Any] = {"A": r.action, "O": r.object, "G": r.grasp}
    if not with_features:
        return row
    for a, g in pairs:
        f = r.features.get(g) if a == r.action else None
        x = admit_node(a, g)
        if f is None:
            # another action's node, or the robot has no approach to g: nothing to measure
            row[x] = NO if (r.features or a != r.action) else None
            for n in features:
                row[feature_node(a, g, n)] = NONE if row[x] == NO else None
            continue
        if r.admissible is not None:
            row[x] = YES if g in r.admissible else NO
        else:
            row[x] = YES if g == r.grasp else None  # the others' admissibility is not recorded
        for n in features:
            row[feature_node(a, g, n)] = float(f[n])
    return row


def fit_network(
    recs: Sequence[Any],
    grasps_of: Mapping[str, Sequence[str]],
    features: Sequence[str],
    pseudo_count: float,
    max_bins: int,
) -> GraspNetwork:
    """The network from the teacher's choices (``DecisionRecord``: ``action``, ``object``,
    ``grasp``, ``admissible``, ``features``): its bins (:func:`learn_cuts`, per action and grasp)
    and CPDs (:meth:`GraspNetwork.estimate`).  Without any record's features the network is
    :math:`A, O \\to G` alone (the prior)."""
    actions = sorted(grasps_of)
    pairs = [(a, g) for a in actions for g in grasps_of[a]]
    with_features = any(r.features for r in recs)
    rows = [_row(r, pairs, features, with_features) for r in recs]
    states: dict[str, list[str]] = {
        "A": actions,
        "O": sorted({r.object for r in recs}),
        "G": sorted({g for gs in grasps_of.values() for g in gs}),
    }
    parents: dict[str, list[str]] = {"G": ["A", "O"]}
    cuts: dict[str, list[float]] = {}
    if with_features:
        for a, g in pairs:
            x = admit_node(a, g)
            nodes = [feature_node(a, g, n) for n in features]
            keep = [r for r in rows if isinstance(r.get(nodes[0]), float) and r.get(x) is not None]
            xs = np.array([[r[v] for v in nodes] for r in keep], float).reshape(len(keep), len(nodes))
            ys = np.array([r[x] == YES for r in keep], np.int64)
            for v, c in zip(nodes, learn_cuts(xs, ys, np.zeros(len(keep), np.int64), max_bins=max_bins)):
                cuts[v] = c
                states[v] = [f"b{k}" for k in range(len(c) + 1)] + [NONE]
                parents[v] = ["A"]
                for r in rows:
                    if isinstance(r.get(v), float):
                        r[v] = bin_state(float(r[v]), c)
            states[x] = [NO, YES]
            parents[x] = nodes
            parents["G"].append(x)
    counts: dict[str, float | NDArray[np.float64]] = dict.fromkeys(states, float(pseudo_count))
    counts["G"] = choice_pseudo_counts(states, parents["G"], float(pseudo_count), rows)
    for a, g in pairs if with_features else ():
        counts[admit_node(a, g)] = admit_pseudo_counts(states, parents[admit_node(a, g)], float(pseudo_count))
    return GraspNetwork.estimate(rows, states, parents, cuts, features, counts)


def admit_pseudo_counts(
    states: Mapping[str, Sequence[str]], parents: Sequence[str], alpha: float
) -> NDArray[np.float64]:
    """The Dirichlet pseudo counts of an admissibility node, shape (2, parent configurations in
    sorted order): ``alpha`` for each state, but none for ``"yes"`` where a feature is ``"none"``
    (without an approach the robot cannot take the grasp)."""
    ps = sorted(parents)
    cols = list(itertools.product(*(states[p] for p in ps)))
    out = np.full((2, len(cols)), alpha)
    for j, conf in enumerate(cols):
        if NONE in conf:
            out[[NO, YES].index(YES), j] = 0.0
    return out


def choice_pseudo_counts(
    states: Mapping[str, Sequence[str]],
    parents: Sequence[str],
    alpha: float,
    rows: Sequence[Mapping[str, Any]] = (),
) -> NDArray[np.float64]:
    r"""The Dirichlet pseudo counts of ``G``, shape (grasps, parent configurations in sorted order).

    A configuration's :math:`k` admissible grasps (``X:g`` yes; every grasp when none is, or
    without admissibility nodes) share :math:`k \alpha` in proportion to the choice pooled over
    the objects, :math:`\hat P(g \mid A, X) \propto n_{A X g} + \alpha` over the admissible
    grasps (``rows``' counts); the others get none (the teacher takes an admissible grasp).  An
    object's column without records so decides as the other objects do, and its own records
    outweigh the pooled ones as they accumulate.
    """
    ps = sorted(parents)
    grasps = list(states["G"])
    xs = [p for p in ps if p.startswith("X:")]
    pooled: dict[tuple[Any, ...], NDArray[np.float64]] = {}
    for r in rows:
        key = (r.get("A"), *(r.get(x) for x in xs))
        if r.get("G") in grasps and all(k is not None for k in key):
            c = pooled.setdefault(key, np.zeros(len(grasps)))
            c[grasps.index(r["G"])] += 1.0
    cols = list(itertools.product(*(states[p] for p in ps)))
    out = np.zeros((len(grasps), len(cols)))
    for j, conf in enumerate(cols):
        ev = dict(zip(ps, conf))
        ok = np.asarray([ev.get(admit_node(str(ev.get("A")), g)) == YES for g in grasps], float)
        if not ok.any():
            ok[:] = 1.0
        n = pooled.get((ev.get("A"), *(ev[x] for x in xs)), np.zeros(len(grasps)))
        m = (n + alpha) * ok
        out[:, j] = alpha * ok.sum() * m / m.sum()
    return out
