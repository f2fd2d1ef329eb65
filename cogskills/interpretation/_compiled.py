"""Exact inference on a small discrete network, compiled to numpy tables.

The network's CPDs are multiplied once into the log joint table over every
configuration of the discrete variables (``S = prod(cards)`` states).  A
query then only *adds* the log evidence factors (gathered onto the joint
states through precomputed index arrays), normalises, and reads the
marginals with one matrix product; a batch of ``B`` frames is one
``(B, S)`` array.  This is exact (no approximation anywhere) and for the
interpretation network (``S`` in the hundreds) far faster than variable
elimination, whose cost is dominated by Python overhead per factor.

The dense joint limits the size of the network: :data:`MAX_JOINT_STATES`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from ..validation import ValidationError
from ._likelihood import GaussianLikelihood, Likelihood, MixtureLikelihood
from ._likelihood_base import _MIN_RANGE

__all__ = ["CompiledNetwork", "CompiledResult", "FusedPlan", "MAX_JOINT_STATES", "MixturePlan"]

_CONTROLLER: Any = None


def _blas_one_thread() -> Any:
    """Context manager limiting BLAS to one thread (threadpoolctl, created once).

    Nested use is cheap: an inner limit on an already limited pool is a no-op.
    """
    global _CONTROLLER
    if _CONTROLLER is None:
        from threadpoolctl import ThreadpoolController

        _CONTROLLER = ThreadpoolController()
    return _CONTROLLER.limit(limits=1, user_api="blas")


#: the largest joint table the compiled path accepts (8 MB of float64)
MAX_JOINT_STATES = 1_000_000


@dataclass(frozen=True)
class CompiledResult:
    """Posteriors of a batch of ``B`` queries.

    Attributes
    ----------
    marginals : dict of str to ndarray, shape (B, card)
        Posterior marginal of every variable.
    joint_map : ndarray of int, shape (B, n_vars)
        State index of every variable in the most probable joint
        configuration (the MAP of eq. 1 over all variables at once).
    log_evidence : ndarray, shape (B,)
        Natural log of the probability (density) of the evidence.
    """

    marginals: dict[str, NDArray[np.float64]]
    joint_map: NDArray[np.intp]
    log_evidence: NDArray[np.float64]


class CompiledNetwork:
    """A discrete Bayesian network as one dense log joint table.

    Parameters
    ----------
    variables : sequence of str
        Variable names; the order of the joint table's axes.
    cards : sequence of int
        Cardinality of each variable.
    cpds : mapping of str to (tuple of str, ndarray)
        For every variable, its parents and its CPD with shape
        ``(card_child, card_parent_1, ..., card_parent_k)``; each column
        (fixed parent configuration) sums to one.

    Notes
    -----
    With :math:`s` a joint configuration, the compiled table is

    .. math:: \\log p(s) = \\sum_v \\log p(s_v \\mid s_{\\mathrm{pa}(v)})

    and a query with evidence factors :math:`\\phi_f` over scopes
    :math:`C_f` computes

    .. math:: p(s \\mid e) \\propto p(s) \\prod_f \\phi_f(s_{C_f}).

    Attributes
    ----------
    n_states : int
        Number ``S`` of joint states.
    coords : ndarray of int, shape (n_vars, S)
        State index of every variable in every joint state.
    log_joint : ndarray, shape (S,)
        Log prior of every joint state.
    states : dict of str to tuple of str
        State names per variable (set by :meth:`from_pgmpy`; empty otherwise).

    Examples
    --------
    Rain makes the grass wet; the grass is wet, so how likely is rain?

    >>> import numpy as np
    >>> from cogskills.interpretation import CompiledNetwork
    >>> net = CompiledNetwork(["rain", "wet"], [2, 2], {
    ...     "rain": ((), np.array([0.8, 0.2])),
    ...     "wet": (("rain",), np.array([[0.9, 0.1], [0.1, 0.9]]))})
    >>> res = net.infer(hard={"wet": 1})
    >>> res.marginals["rain"].round(3)
    array([[0.308, 0.692]])
    >>> round(float(np.exp(res.log_evidence[0])), 2)
    0.26
    """

    def __init__(
        self,
        variables: Sequence[str],
        cards: Sequence[int],
        cpds: Mapping[str, tuple[Sequence[str], NDArray[np.float64]]],
    ) -> None:
        self._index_cache: dict[tuple[str, ...], NDArray[np.intp]] = {}
        #: state names per variable (set by :meth:`from_pgmpy`; empty otherwise)
        self.states: dict[str, tuple[str, ...]] = {}
        self.variables = tuple(str(v) for v in variables)
        self.cards = tuple(int(c) for c in cards)
        if len(self.cards) != len(self.variables):
            raise ValidationError(f"Expected cards with {len(self.variables)} elements, got {len(self.cards)}")
        self.n_states = int(np.prod(self.cards, dtype=np.int64))
        if self.n_states > MAX_JOINT_STATES:
            raise ValidationError(
                f"the joint table has {self.n_states} states, more than the compiled path's "
                f"limit {MAX_JOINT_STATES}; use fewer or smaller variables"
            )
        self._axis = {v: i for i, v in enumerate(self.variables)}
        grids = np.indices(self.cards).reshape(len(self.cards), -1)
        #: state index of each variable in each joint state, shape (n_vars, S)
        self.coords = grids.astype(np.intp)
        log_joint = np.zeros(self.n_states)
        missing = [v for v in self.variables if v not in cpds]
        if missing:
            raise ValidationError(f"no CPD given for variable(s) {missing}; give one per variable")
        with np.errstate(divide="ignore"):
            for v in self.variables:
                parents, table = cpds[v]
                scope = (v, *parents)
                table = np.asarray(table, dtype=float)
                want = tuple(self.cards[self._axis[u]] for u in scope)
                if table.shape != want:
                    raise ValidationError(f"Expected the CPD of {v} with shape {want}, got {table.shape}")
                log_joint += np.log(table).reshape(-1)[self.index(scope)]
        self.log_joint = log_joint
        # one-hot of every (variable, state) per joint state: marginals = P @ onehot
        self._offsets = np.cumsum([0, *self.cards])
        onehot = np.zeros((self.n_states, int(self._offsets[-1])))
        for i in range(len(self.variables)):
            onehot[np.arange(self.n_states), self._offsets[i] + self.coords[i]] = 1.0
        self._onehot = onehot

    @classmethod
    def from_pgmpy(cls, model: Any) -> CompiledNetwork:
        """Compile a pgmpy ``DiscreteBayesianNetwork`` (variables in ``model.nodes()`` order).

        Returns
        -------
        CompiledNetwork
            With ``states`` set to each variable's pgmpy state names.
        """
        variables = [str(v) for v in model.nodes()]
        states = {}
        cpds = {}
        for v in variables:
            cpd = model.get_cpds(v)
            if cpd is None:
                raise ValidationError(f"the pgmpy model has no CPD for {v!r}; add one")
            states[v] = list(cpd.state_names[v])
        for v in variables:
            cpd = model.get_cpds(v)
            scope = list(cpd.variables)
            table = np.asarray(cpd.get_values(), float).reshape([len(cpd.state_names[u]) for u in scope])
            for ax, u in enumerate(scope):
                order = [list(cpd.state_names[u]).index(s) for s in states[u]]
                table = np.take(table, order, axis=ax)
            cpds[v] = (tuple(scope[1:]), table)
        net = cls(variables, [len(states[v]) for v in variables], cpds)
        net.states = {v: tuple(s) for v, s in states.items()}
        return net

    def axis(self, variable: str) -> int:
        """Position of ``variable`` in the joint table."""
        try:
            return self._axis[variable]
        except KeyError:
            raise ValidationError(
                f"unknown variable {variable!r}; expected one of {', '.join(self.variables)}"
            ) from None

    def index(self, scope: Sequence[str]) -> NDArray[np.intp]:
        """Flat index into a table over ``scope`` (C order) for each joint state, (S,)."""
        key = tuple(scope)
        cached = self._index_cache.get(key)
        if cached is not None:
            return cached
        axes = [self.axis(v) for v in key]
        idx: NDArray[np.intp] = np.ravel_multi_index(
            tuple(self.coords[a] for a in axes), tuple(self.cards[a] for a in axes)
        ).astype(np.intp)
        self._index_cache[key] = idx
        return idx

    def log_posterior(
        self,
        factors: Sequence[tuple[Sequence[str], NDArray[np.float64]]] = (),
        hard: Mapping[str, NDArray[np.intp] | int] | None = None,
        batch: int | None = None,
        *,
        include_prior: bool = True,
    ) -> NDArray[np.float64]:
        """Unnormalised log posterior over joint states, shape (B, S).

        Parameters
        ----------
        factors : sequence of (scope, ndarray of shape (B, K) or (K,))
            Log evidence factors; ``K`` is the product of the scope's cards
            (C order).  A 1-D factor is shared by the whole batch.
        hard : mapping of str to int or ndarray of int, shape (B,)
            Observed state index per variable; ``-1`` means not observed.
        batch : int, default=None
            ``B`` when no factor or hard evidence carries a batch axis.
        include_prior : bool, default=True
            Add the network's log joint; ``False`` gives the log evidence
            term alone (what the temporal filter multiplies in per frame).

        Returns
        -------
        ndarray, shape (B, S)
        """
        sizes = [np.shape(f)[0] for _, f in factors if np.ndim(f) == 2]
        sizes += [np.size(h) for h in (hard or {}).values() if np.ndim(h) == 1]
        b = batch if batch is not None else (max(sizes) if sizes else 1)
        if include_prior:
            out = np.broadcast_to(self.log_joint, (b, self.n_states)).copy()
        else:
            out = np.zeros((b, self.n_states))
        for scope, f in factors:
            f = np.asarray(f, dtype=float)
            idx = self.index(scope)
            if f.ndim == 1:
                out += f[idx]
            else:
                out += f[:, idx]
        for var, h in (hard or {}).items():
            coord = self.coords[self.axis(var)]
            h = np.asarray(h, dtype=np.intp)
            if h.ndim == 0:
                if h >= 0:
                    out[:, coord != h] = -np.inf
            else:
                mask = (coord[None, :] != h[:, None]) & (h[:, None] >= 0)
                out[mask] = -np.inf
        return out

    def infer(
        self,
        factors: Sequence[tuple[Sequence[str], NDArray[np.float64]]] = (),
        hard: Mapping[str, NDArray[np.intp] | int] | None = None,
        batch: int | None = None,
    ) -> CompiledResult:
        """Posterior marginals, joint MAP and log evidence of a batch.

        Parameters
        ----------
        factors, hard, batch
            As for :meth:`log_posterior`.

        Returns
        -------
        CompiledResult

        Raises
        ------
        ValidationError
            When the evidence of some frame has probability zero.
        """
        logp = self.log_posterior(factors, hard, batch)
        return self.normalise(logp)

    def normalise(self, logp: NDArray[np.float64]) -> CompiledResult:
        """Turn an unnormalised log posterior (B, S) into a :class:`CompiledResult`."""
        top = logp.max(axis=1)
        if not np.all(np.isfinite(top)):
            bad = int(np.argmax(~np.isfinite(top)))
            raise ValidationError(
                f"the evidence of frame {bad} has probability zero under the network "
                f"(contradictory hard evidence or a zero CPD entry); check the evidence"
            )
        best = np.argmax(logp, axis=1)
        p = np.subtract(logp, top[:, None])
        np.exp(p, out=p)
        if p.shape[0] > 16:
            # OpenBLAS threads this product and, on a loaded machine, loses 10-30x to
            # contention; one thread is what a (B, S) x (S, sum cards) product needs
            with _blas_one_thread():
                flat = p @ self._onehot
        else:
            flat = p @ self._onehot
        # every variable's block of `flat` sums to the normaliser; take the first one
        z = flat[:, : self._offsets[1]].sum(axis=1)
        flat /= z[:, None]
        log_evidence = top + np.log(z)
        marginals = {v: flat[:, self._offsets[i] : self._offsets[i + 1]] for i, v in enumerate(self.variables)}
        joint_map = self.coords[:, best].T
        return CompiledResult(marginals, joint_map, log_evidence)


# --------------------------------------------------------------------------- fused evidence
class MixturePlan(NamedTuple):
    """The mixtures' part of a :class:`FusedPlan`: one log-sum-exp per configuration.

    With ``M`` used components over ``C`` configurations of all the fused
    mixtures (components of a configuration contiguous):

    Attributes
    ----------
    log_weights : ndarray, shape (M,)
        Log weight plus Gaussian normaliser of every component.
    positions : ndarray of int, shape (M,)
        Index of every component in the plan's squared norms.
    starts : ndarray of int, shape (C,)
        First component of every configuration (``reduceat`` indices).
    owner : ndarray of int, shape (M,)
        Configuration of every component.
    gather : ndarray of int, shape (S,) or (n_mixtures, S)
        Configuration of every joint state, per mixture.
    """

    log_weights: NDArray[np.float64]
    positions: NDArray[np.intp]
    starts: NDArray[np.intp]
    owner: NDArray[np.intp]
    gather: NDArray[np.intp]


class FusedPlan(NamedTuple):
    """One frame's log joint given a fixed set of features, as matrix products.

    With ``x`` the concatenated features (a mixture's after its proximity
    map), ``z = x W - c`` whitens every Gaussian of every feature at once:
    each parent configuration of a Gaussian likelihood, each used component
    of a mixture (its PCA transform folded into ``W``).  One ``reduceat``
    sums each component's squares into ``sq``; Gaussian terms are gathered
    onto the joint states (``log p = base - sq / 2``, ``base`` holding the
    prior and the normalisers); a mixture's per-component terms are combined
    by a log-sum-exp over its components (:class:`MixturePlan`) and gathered
    onto the joint states.  Built by :meth:`build`, evaluated by
    :meth:`log_joint`.

    Attributes
    ----------
    base : ndarray, shape (S,)
        Log joint table plus the Gaussian likelihoods' normalisers.
    weights : ndarray, shape (D, Q)
        ``W``: whitening of every component (``D`` the summed feature dims).
    offsets : ndarray, shape (Q,)
        ``c``: whitened means.
    component_starts : ndarray of int, shape (n_components,)
        First column of every whitened component in ``z``.
    gauss_gather : ndarray of int, shape (S,) or (n_gaussians, S), or None
        Index into ``sq`` of every joint state's configuration, per Gaussian
        likelihood (``None`` without Gaussian likelihoods).
    dims : dict of str to int
        Length of every fused feature, in concatenation order.
    mixture : MixturePlan or None
        The mixtures' part (``None`` without mixtures).
    proximity : tuple of (int, int)
        Slices of ``x`` mapped to ``1 / max(x, 1e-3)`` first.
    """

    base: NDArray[np.float64]
    weights: NDArray[np.float64]
    offsets: NDArray[np.float64]
    component_starts: NDArray[np.intp]
    gauss_gather: NDArray[np.intp] | None
    dims: dict[str, int]
    mixture: MixturePlan | None
    proximity: tuple[tuple[int, int], ...]

    @classmethod
    def build(cls, network: CompiledNetwork, likelihoods: Mapping[str, Likelihood]) -> FusedPlan:
        """The plan of the features ``likelihoods`` (Gaussian or mixture) over ``network``."""
        gs = list(likelihoods.values())
        used: list[NDArray[np.bool_]] = []
        banks: list[GaussianLikelihood] = []
        for g in gs:
            if isinstance(g, GaussianLikelihood):
                used.append(np.ones(g.n_configs, bool))
                banks.append(g)
            elif isinstance(g, MixtureLikelihood):
                used.append((g.weights > 0).reshape(-1))
                banks.append(g._bank)
            else:
                raise TypeError(f"a {type(g).__name__} cannot be fused; only Gaussians and mixtures")
        rows = sum(g.dim for g in gs)
        cols = sum(int(u.sum()) * b.dim for u, b in zip(used, banks))
        W = np.zeros((rows, cols))
        c = np.zeros(cols)
        comp_starts: list[NDArray[np.intp]] = []  # first column of every component in z
        gauss_gathers: list[NDArray[np.intp]] = []
        mix_pos: list[NDArray[np.intp]] = []
        n_comp = 0
        base = network.log_joint.copy()
        offs: list[NDArray[np.float64]] = []
        starts: list[NDArray[np.intp]] = []
        owners: list[NDArray[np.intp]] = []
        gathers: list[NDArray[np.intp]] = []
        proximity = []
        r = q = 0
        m = n_conf = 0
        for g, b, u in zip(gs, banks, used):
            n_used = int(u.sum())
            kd = n_used * b.dim
            w_b = b._whiten.reshape(b.dim, b.n_configs, b.dim)[:, u].reshape(b.dim, kd)
            c_b = b._whiten_shift.reshape(b.n_configs, b.dim)[u].reshape(kd)
            idx = network.index(g.parents)
            if isinstance(g, GaussianLikelihood):
                W[r : r + g.dim, q : q + kd] = w_b
                c[q : q + kd] = c_b
                base += b._log_norm[idx]
                gauss_gathers.append(n_comp + idx)
            elif isinstance(g, MixtureLikelihood):
                # z = x' T - shift, whitened by the bank: x' (T W_b) - (shift W_b + c_b)
                W[r : r + g.dim, q : q + kd] = g.transform @ w_b
                c[q : q + kd] = g._shift @ w_b + c_b
                mix_pos.append(n_comp + np.arange(n_used))
                offs.append((b._log_norm + g._log_w.reshape(-1))[u])
                per_conf = (g.weights > 0).sum(axis=1)
                starts.append(m + np.r_[0, np.cumsum(per_conf)[:-1]])
                owners.append(n_conf + np.repeat(np.arange(g.n_configs), per_conf))
                gathers.append(n_conf + idx)
                m += n_used
                n_conf += g.n_configs
                if g.proximity:
                    proximity.append((r, r + g.dim))
            comp_starts.append(q + b.dim * np.arange(n_used))
            n_comp += n_used
            r += g.dim
            q += kd
        gg = None
        if gauss_gathers:
            gg = np.stack(gauss_gathers) if len(gauss_gathers) > 1 else gauss_gathers[0]
        mix = _mixture_plan(offs, mix_pos, starts, owners, gathers) if offs else None
        return cls(
            base,
            W,
            c,
            np.concatenate(comp_starts).astype(np.intp),
            gg,
            {k: g.dim for k, g in likelihoods.items()},
            mix,
            tuple(proximity),
        )

    def log_joint(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """Unnormalised log posterior over the joint states, shape (S,).

        ``x`` is the concatenation of the features in :attr:`dims` order,
        checked finite; it is overwritten (the proximity maps).
        """
        base, weights, offsets, component_starts, gg, _, mix, proximity = self  # one unpacking
        for lo, hi in proximity:
            x[lo:hi] = 1.0 / np.maximum(x[lo:hi], _MIN_RANGE)
        z = x @ weights
        z -= offsets
        z *= z
        sq = np.add.reduceat(z, component_starts)  # squared norm of every component
        if gg is None:
            lp = base.copy()
        else:
            lp = base - 0.5 * (sq[gg].sum(axis=0) if gg.ndim == 2 else sq[gg])
        if mix is not None:  # log-sum-exp over each configuration's components
            log_w, positions, starts, owner, gather = mix
            a = log_w - 0.5 * sq[positions]
            top = np.maximum.reduceat(a, starts)
            a -= top[owner]
            np.exp(a, out=a)
            lse = np.log(np.add.reduceat(a, starts))
            lse += top
            lp += lse[gather].sum(axis=0) if gather.ndim == 2 else lse[gather]
        out: NDArray[np.float64] = lp
        return out


def _mixture_plan(
    offs: list[NDArray[np.float64]],
    mix_pos: list[NDArray[np.intp]],
    starts: list[NDArray[np.intp]],
    owners: list[NDArray[np.intp]],
    gathers: list[NDArray[np.intp]],
) -> MixturePlan:
    """The mixture part of a :class:`FusedPlan` from its per-feature pieces."""
    return MixturePlan(
        np.concatenate(offs),
        np.concatenate(mix_pos).astype(np.intp),
        np.concatenate(starts).astype(np.intp),
        np.concatenate(owners).astype(np.intp),
        np.stack(gathers) if len(gathers) > 1 else gathers[0],
    )
