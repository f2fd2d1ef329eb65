"""The interpretation network: action, grasp, phase, object and current regime.

Santos et al. §III, Fig. 2: the joint distribution of the symbolic
variables and the sensed evidence decomposes as

.. math::

    P(A) P(P \\mid A) P(O, G \\mid A) P(\\Theta \\mid G) P(\\Theta \\mid P)
    P(d \\mid P) P(F \\mid O)

to which we add the current regime :math:`R` with evidence :math:`c`, the
estimated current force (Carrera et al. §IV-B1):
:math:`P(R) P(c \\mid R)`.  We factor :math:`P(O, G \\mid A) = P(G \\mid A)
P(O \\mid A, G)` (the paper's :math:`P(O \\mid G)` lives in it) and give Θ
*one* density per configuration of its parents, :math:`P(\\Theta \\mid G,
P)`, which is a proper density where the paper's product of two Gaussians in
Θ is not.  The pieces live in their own modules: the graph and its defaults
(:mod:`._config`), the Dirichlet CPDs, likelihoods and phase transitions
fitted from streams (:mod:`._fit`), continuous evidence (:mod:`._likelihood`)
entering as soft evidence (:mod:`._evidence`), inference on the compiled
tables (:mod:`._compiled`), the phase filter (:mod:`._filter`), the results
(:mod:`._results`) and the stored form (:mod:`._persist`).  pgmpy holds the
discrete part as TabularCPDs (:meth:`InterpretationNetwork.to_pgmpy`).
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from sklearn.base import BaseEstimator

from .._serial import ModelData, register_model
from ..data import Demonstration
from ..validation import ValidationError, check_array, check_positive, check_random_state
from ._compiled import CompiledNetwork, FusedPlan, _blas_one_thread
from ._config import (
    DEFAULT_EVIDENCE,
    DEFAULT_LIKELIHOODS,
    DEFAULT_STRUCTURE,
    PAPER_EVIDENCE,
    likelihood_specs,
    resolve_config,
)
from ._evidence import EvidenceParser, ParsedEvidence, single_feature
from ._filter import interpret
from ._fit import collect, dirichlet_cpds, fit_likelihoods, frame_labels, phase_transition
from ._levels import REGIME_THRESHOLDS
from ._likelihood import GaussianLikelihood, Likelihood
from ._persist import SCHEMA_VERSION, network_data, read_network_data
from ._results import Interpretation, InterpretationBatch, StreamInterpretation
from ._sampling import ancestral_sample

__all__ = [
    "DEFAULT_EVIDENCE",
    "DEFAULT_LIKELIHOODS",
    "DEFAULT_STRUCTURE",
    "Interpretation",
    "InterpretationBatch",
    "InterpretationNetwork",
    "PAPER_EVIDENCE",
    "SCHEMA_VERSION",
    "StreamInterpretation",
    "frame_labels",
]

logger = logging.getLogger(__name__)


def _three(e: str, v: Any) -> tuple[Any, Any, Any]:
    try:
        parents, means, covs = v
    except (TypeError, ValueError):
        raise ValidationError(
            f"likelihoods[{e!r}] must be (parents, means, covariances) or a likelihood object"
        ) from None
    return parents, means, covs


@register_model("network")
class InterpretationNetwork(BaseEstimator):  # type: ignore[misc]  # sklearn has no type hints
    """Bayesian interpretation of sensed features (Santos et al. §III).

    A scikit-learn estimator: the constructor only stores its keyword
    parameters, :meth:`fit` checks them and the streams and returns the
    network, fitted attributes end in ``_``, and ``sklearn.base.clone``
    gives an unfitted copy with the same parameters.

    Parameters
    ----------
    structure : mapping of str to tuple of str, default=None
        Discrete variables and their parents; ``None`` is
        :data:`DEFAULT_STRUCTURE` (action, phase, grasp, object, regime).
    evidence : mapping of str to tuple of str, default=None
        Continuous evidence (feature key) and its discrete parents; ``None``
        is :data:`DEFAULT_EVIDENCE` (theta, laser, distance, current).
    states : mapping of str to sequence of str, default=None
        States of each discrete variable; a variable not given takes its
        label vocabulary (:mod:`cogskills.labels`).  States that never appear
        in the training data get a warning, prior-only CPD columns and pooled
        likelihoods, never a crash at query time.
    pseudo_count : float, default=1.0
        Dirichlet pseudo count added to every CPD cell (pgmpy's
        ``DiscreteBayesianEstimator(prior_type="dirichlet")``).
    reg_covar : float, default=1e-6
        Added to the diagonal of every likelihood covariance.
    min_samples : int, default=2
        Parent configurations with fewer samples use the pooled likelihood.
    transition_pseudo_count : float, default=1.0
        Dirichlet pseudo count of the phase transition matrix.
    regime_thresholds : (float, float), default=REGIME_THRESHOLDS
        Force magnitudes (N) for :func:`regime_level` when a demonstration
        has no ``meta["regime_level"]``.
    likelihoods : str or mapping of str to str or dict, default=None
        Likelihood kind of each evidence: ``"gaussian"``
        (:class:`GaussianLikelihood`), ``"mixture"`` (PCA-whitened Gaussian
        mixture per configuration, :class:`MixtureLikelihood`) or
        ``"histogram"`` (scalar features, :class:`HistogramLikelihood`), or a
        dict ``{"kind": ..., **fit options}``; :data:`DEFAULT_LIKELIHOODS`
        for evidence not given.  One kind name applies to every evidence
        (``likelihoods="gaussian"`` with ``evidence=PAPER_EVIDENCE`` is the
        paper's model).
    random_state : int, default=0
        Seed of the mixtures' initialisation.

    Attributes
    ----------
    states_ : dict of str to tuple of str
        States of every discrete variable.
    cpds_ : dict of str to (tuple of str, ndarray)
        Parents and CPD of shape ``(card, *parent_cards)``.
    likelihoods_ : dict of str to Likelihood
        Likelihood of every continuous evidence.
    evidence_parents_ : dict of str to tuple of str
        Discrete parents of every continuous evidence.
    transition_ : ndarray of shape (n_phases, n_phases) or None
        ``transition_[i, j] = P(P_t = j | P_{t-1} = i)``; ``None`` without a
        phase variable.
    compiled_ : CompiledNetwork
        The discrete part as one log joint table (what queries run on).
    model_ : pgmpy DiscreteBayesianNetwork
        The discrete part with pgmpy TabularCPDs (set by :meth:`fit`; after
        loading use :meth:`to_pgmpy`).
    n_samples_ : int
        Number of training samples (0 for a network built from parameters).

    Examples
    --------
    Fit the paper's model on streams sampled from a known network, then ask
    for the phase given the distance to the target and the operator's
    action:

    >>> from sklearn.base import clone
    >>> from cogskills.interpretation import (
    ...     PAPER_EVIDENCE, SYNTHETIC_STATES, InterpretationNetwork, synthetic_model,
    ...     synthetic_streams)
    >>> net = InterpretationNetwork(states=SYNTHETIC_STATES, evidence=PAPER_EVIDENCE,
    ...                             likelihoods="gaussian")
    >>> net = net.fit(synthetic_streams(1, 20, model=synthetic_model(0)))
    >>> net.variables
    ('action', 'phase', 'grasp', 'object', 'regime')
    >>> q = net.query({"distance": [0.02], "action": "pick-up"})
    >>> q.map["phase"], q.posteriors["action"]["push"]
    ('manipulation', 0.0)
    >>> clone(net).get_params()["likelihoods"]
    'gaussian'
    """

    def __init__(
        self,
        *,
        structure: Mapping[str, Sequence[str]] | None = None,
        evidence: Mapping[str, Sequence[str]] | None = None,
        states: Mapping[str, Sequence[str]] | None = None,
        pseudo_count: float = 1.0,
        reg_covar: float = 1e-6,
        min_samples: int = 2,
        transition_pseudo_count: float = 1.0,
        regime_thresholds: tuple[float, float] = REGIME_THRESHOLDS,
        likelihoods: str | Mapping[str, str | Mapping[str, Any]] | None = None,
        random_state: int = 0,
    ) -> None:
        self.structure = structure
        self.evidence = evidence
        self.states = states
        self.pseudo_count = pseudo_count
        self.reg_covar = reg_covar
        self.min_samples = min_samples
        self.transition_pseudo_count = transition_pseudo_count
        self.regime_thresholds = regime_thresholds
        self.likelihoods = likelihoods
        self.random_state = random_state

    # ------------------------------------------------------------ fitting
    def fit(self, demos: Sequence[Demonstration], y: None = None) -> InterpretationNetwork:
        """Fit CPDs, likelihoods and the phase transition matrix.

        Parameters
        ----------
        demos : sequence of Demonstration
            Labelled streams with per-sample ``phase`` and the features named
            by ``evidence`` (``theta``, ``laser``, ``distance``, ``current``).
        y : None
            Ignored (the labels are in the demonstrations).

        Returns
        -------
        self : InterpretationNetwork
            The fitted network.
        """
        with _blas_one_thread():  # sklearn's mixtures were 15-50x slower with threaded BLAS here
            return self._fit(demos)

    def _fit(self, demos: Sequence[Demonstration]) -> InterpretationNetwork:
        """The body of :meth:`fit`."""
        check_positive("pseudo_count", self.pseudo_count)
        check_positive("reg_covar", self.reg_covar, strict=False)
        check_positive("min_samples", self.min_samples, strict=False)
        check_positive("transition_pseudo_count", self.transition_pseudo_count)
        config = resolve_config(self.structure, self.evidence, self.states)
        structure, evidence, states = config
        specs = likelihood_specs(self.likelihoods, evidence)
        data = collect(demos, config, self.regime_thresholds)
        cards = {v: len(s) for v, s in states.items()}
        cpds = dirichlet_cpds(structure, cards, data.state_index, float(self.pseudo_count))
        likelihoods = fit_likelihoods(
            data,
            config,
            specs,
            reg_covar=float(self.reg_covar),
            min_samples=int(self.min_samples),
            random_state=int(self.random_state),
        )
        transition = None
        if "phase" in structure:
            transition = phase_transition(data.phase_sequences, cards["phase"], float(self.transition_pseudo_count))
        self._set_fitted(structure, evidence, states, cpds, likelihoods, transition)
        self.model_ = self.to_pgmpy()
        self.n_samples_ = data.n_samples
        logger.info(
            "fitted interpretation network on %d samples of %d streams",
            data.n_samples,
            data.n_streams,
        )
        return self

    def _set_fitted(
        self,
        structure: Mapping[str, tuple[str, ...]],
        evidence: Mapping[str, tuple[str, ...]],
        states: Mapping[str, tuple[str, ...]],
        cpds: Mapping[str, tuple[tuple[str, ...], NDArray[np.float64]]],
        likelihoods: Mapping[str, Likelihood],
        transition: NDArray[np.float64] | None,
    ) -> None:
        self.states_ = {v: tuple(states[v]) for v in structure}
        self.cpds_ = {v: (tuple(cpds[v][0]), np.asarray(cpds[v][1], float)) for v in structure}
        self.likelihoods_ = dict(likelihoods)
        self.evidence_parents_ = {e: tuple(p) for e, p in evidence.items()}
        self.transition_ = None if transition is None else np.asarray(transition, float)
        self.compiled_ = CompiledNetwork(list(structure), [len(self.states_[v]) for v in structure], self.cpds_)
        self._parser = EvidenceParser(self.states_, self.likelihoods_, self.compiled_)
        self._fusable = frozenset(e for e, g in self.likelihoods_.items() if g.fusable)
        self._plans: dict[tuple[str, ...], FusedPlan] = {}

    @classmethod
    def from_parameters(
        cls,
        states: Mapping[str, Sequence[str]],
        cpds: Mapping[str, tuple[Sequence[str], ArrayLike]],
        likelihoods: Mapping[str, tuple[Sequence[str], ArrayLike, ArrayLike] | Likelihood],
        transition: ArrayLike | None = None,
    ) -> InterpretationNetwork:
        """A network with given parameters (no fitting).

        Parameters
        ----------
        states : mapping of str to sequence of str
            States of every discrete variable.
        cpds : mapping of str to (parents, ndarray of shape (card, *parent_cards))
            Parents and CPD of every variable, in joint-table order.
        likelihoods : mapping of str to (parents, means, covariances) or Likelihood
            Gaussian likelihoods as tuples (means (K, dim), covariances (K,
            dim, dim)), or likelihood objects (:class:`GaussianLikelihood`,
            :class:`MixtureLikelihood`, :class:`HistogramLikelihood`).
        transition : ndarray of shape (n_phases, n_phases), default=None
            Row-stochastic phase transition matrix.

        Returns
        -------
        InterpretationNetwork
            Fitted (``n_samples_ = 0``), with ``structure``, ``evidence``
            and ``states`` set from the parameters.
        """
        structure = {v: tuple(p) for v, (p, _) in cpds.items()}
        liks: dict[str, Likelihood] = {
            e: v if isinstance(v, Likelihood) else GaussianLikelihood(e, *_three(e, v)) for e, v in likelihoods.items()
        }
        evidence = {e: tuple(g.parents) for e, g in liks.items()}
        net = cls(structure=structure, evidence=evidence, states=states)
        structure, evidence, st = resolve_config(structure, evidence, states)
        tables = {}
        for v, (parents, table) in cpds.items():
            table = check_array(f"cpds[{v!r}]", table)
            if np.any(table < 0) or not np.allclose(table.sum(axis=0), 1.0, atol=1e-8):
                raise ValidationError(f"cpds[{v!r}] must be non-negative and sum to 1 over its first axis")
            tables[v] = (tuple(parents), table)
        for e, g in liks.items():
            k = int(np.prod([len(st[p]) for p in g.parents], dtype=int))
            if g.n_configs != k:
                raise ValidationError(f"Expected likelihoods[{e!r}] with {k} parent configurations, got {g.n_configs}")
        trans = None
        if transition is not None:
            trans = check_array("transition", transition, ndim=2)
            k = len(st.get("phase", ()))
            if trans.shape != (k, k) or not np.allclose(trans.sum(axis=1), 1.0, atol=1e-8):
                raise ValidationError(
                    f"Expected transition as a ({k}, {k}) row-stochastic matrix, got shape {trans.shape}"
                )
        net._set_fitted(structure, evidence, st, tables, liks, trans)
        net.n_samples_ = 0
        return net

    # ------------------------------------------------------------ properties
    def _check_fitted(self) -> None:
        if not hasattr(self, "compiled_"):
            raise ValidationError("this InterpretationNetwork is not fitted; call fit(demos) first")

    def __sklearn_is_fitted__(self) -> bool:
        """Whether :meth:`fit` (or :meth:`from_parameters`) has run."""
        return hasattr(self, "compiled_")

    @property
    def variables(self) -> tuple[str, ...]:
        """The discrete variables, in joint-table order."""
        self._check_fitted()
        return self.compiled_.variables

    @property
    def feature_dims(self) -> dict[str, int]:
        """Length of every continuous evidence vector."""
        self._check_fitted()
        return {e: g.dim for e, g in self.likelihoods_.items()}

    def to_pgmpy(self) -> Any:
        """The discrete part as a pgmpy ``DiscreteBayesianNetwork`` with TabularCPDs."""
        from pgmpy.factors.discrete import TabularCPD
        from pgmpy.models import DiscreteBayesianNetwork

        self._check_fitted()
        model = DiscreteBayesianNetwork()
        model.add_nodes_from(self.variables)
        model.add_edges_from([(p, v) for v, (ps, _) in self.cpds_.items() for p in ps])
        for v, (ps, table) in self.cpds_.items():
            card = table.shape[0]
            model.add_cpds(
                TabularCPD(
                    v,
                    card,
                    table.reshape(card, -1),
                    evidence=list(ps) or None,
                    evidence_card=[len(self.states_[p]) for p in ps] or None,
                    state_names={u: list(self.states_[u]) for u in (v, *ps)},
                )
            )
        model.check_model()
        return model

    # ------------------------------------------------------------ evidence
    def _parse(self, evidence: Mapping[str, Any], batched: bool) -> ParsedEvidence:
        """Evidence dict -> (log factors, hard evidence, batch size)."""
        self._check_fitted()
        return self._parser.parse(evidence, batched)

    def _result(self, res: Any) -> InterpretationBatch:
        return InterpretationBatch.from_compiled(self.states_, res)

    def _plan(self, feats: tuple[str, ...]) -> FusedPlan:
        """The fused plan of the features ``feats``, built once per set of features."""
        plan = FusedPlan.build(self.compiled_, {k: self.likelihoods_[k] for k in feats})
        self._plans[feats] = plan
        return plan

    # ------------------------------------------------------------ queries
    def query(self, evidence: Mapping[str, Any] | None = None) -> Interpretation:
        """Posteriors and MAP given any subset of evidence.

        Parameters
        ----------
        evidence : dict, default=None
            Feature names (``"theta"``, ``"laser"``, ``"distance"``,
            ``"current"``) to vectors of shape (dim,); variable names to a
            state name (hard evidence, e.g. an operator's ``{"action":
            "pick-up"}``) or to a dict / (card,) array of non-negative
            likelihoods (soft evidence).  Absent keys (or ``None``) are
            marginalised.

        Returns
        -------
        Interpretation
        """
        try:
            comp = self.compiled_
        except AttributeError:
            self._check_fitted()
        evidence = evidence or {}
        if not isinstance(evidence, dict) and not isinstance(evidence, Mapping):
            raise ValidationError(
                f"evidence must be a dict of variable or feature name to value, got {type(evidence).__name__}"
            )
        liks = self.likelihoods_
        fusable = self._fusable
        feats = tuple(k for k, v in evidence.items() if v is not None and k in fusable)
        if feats:
            plan = self._plans.get(feats) or self._plan(feats)
            dims = plan.dims
            parts = []
            for k in feats:
                v = evidence[k]
                dim = dims[k]
                if type(v) is not np.ndarray or v.shape != (dim,) or v.dtype != np.float64:
                    v = single_feature(k, v, dim)
                parts.append(v)
            x = np.concatenate(parts) if len(parts) > 1 else parts[0].copy()
            if not np.isfinite(x).all():
                for k, v in zip(feats, parts):
                    check_array(k, v)  # raises, naming the variable and the first bad index
            lp = plan.log_joint(x)
        else:
            lp = comp.log_joint.copy()
        parser = self._parser
        for key, value in evidence.items():
            if value is None:
                continue
            if key in liks:
                if key not in fusable:  # its own (cheap) log densities
                    g = liks[key]
                    lp += g.log_pdf_frame(single_feature(key, value, g.dim))[comp.index(g.parents)]
                continue
            if isinstance(value, str) and key in parser.not_state:
                lp[parser.hard_mask(key, value)] = -np.inf
            else:  # soft evidence and errors: the general path
                for scope, f in parser.parse({key: value}, batched=False).factors:
                    lp += f[0][comp.index(scope)] if f.ndim == 2 else f[comp.index(scope)]
        top = lp.max()
        if not np.isfinite(top):
            raise ValidationError(
                "the evidence has probability zero under the network (contradictory hard "
                "evidence or a zero CPD entry); check the evidence"
            )
        p = np.exp(lp - top)
        z = p.sum()
        flat = ((p @ comp._onehot) / z).tolist()
        best = comp.coords[:, int(lp.argmax())].tolist()
        post, mp, jm = {}, {}, {}
        for i, v in enumerate(comp.variables):
            st = self.states_[v]
            vals = flat[comp._offsets[i] : comp._offsets[i + 1]]
            post[v] = dict(zip(st, vals))
            mp[v] = st[vals.index(max(vals))]
            jm[v] = st[best[i]]
        return Interpretation(mp, post, jm, float(top + np.log(z)))

    def query_batch(self, evidence: Mapping[str, Any]) -> InterpretationBatch:
        """Posteriors of ``B`` frames at once.

        Parameters
        ----------
        evidence : dict
            Feature values of shape (B, dim); hard evidence one state name
            (shared) or a sequence of ``B`` names; soft evidence a dict
            (shared), a (card,) or a (B, card) array.

        Returns
        -------
        InterpretationBatch
        """
        with _blas_one_thread():
            factors, hard, b = self._parse(evidence, batched=True)
            return self._result(self.compiled_.infer(factors, hard, batch=b or 1))

    def evidence_from_demo(self, demo: Demonstration) -> dict[str, NDArray[np.float64]]:
        """The batched evidence of a stream: every feature the network knows."""
        self._check_fitted()
        return self._parser.from_demo(demo)

    def interpret(
        self,
        demo: Demonstration,
        *,
        given: Mapping[str, str] | None = None,
    ) -> StreamInterpretation:
        """Per-frame and filtered interpretation of a stream.

        Parameters
        ----------
        demo : Demonstration
            The stream; its features are the evidence.
        given : dict of str to str, default=None
            Hard evidence held for the whole stream (task variables given by
            an operator).

        Returns
        -------
        StreamInterpretation
            ``per_frame``: every frame on its own evidence; ``filtered``: the
            forward filter of the phase (the same as :class:`PhaseFilter`
            frame after frame).
        """
        return interpret(self, demo, given=given)

    def sample(
        self, n: int, random_state: int | np.random.Generator | None = 0
    ) -> tuple[dict[str, NDArray[np.str_]], dict[str, NDArray[np.float64]]]:
        """Ancestral samples of ``n`` independent frames.

        Parameters
        ----------
        n : int
            Number of frames.
        random_state : int, Generator or None, default=0
            Seed or generator of the draws.

        Returns
        -------
        labels : dict of str to ndarray of str, shape (n,)
        features : dict of str to ndarray, shape (n, dim)
        """
        self._check_fitted()
        rng = check_random_state(random_state)
        return ancestral_sample(self.variables, self.cpds_, self.likelihoods_, self.states_, n, rng)

    # ------------------------------------------------------------ persistence
    def to_data(self) -> ModelData:
        """The fitted network as data (CPD arrays, likelihoods, states, schema)."""
        self._check_fitted()
        options = None
        if self.likelihoods is not None:
            options = {e: o for e, (_, o) in likelihood_specs(self.likelihoods, self.evidence_parents_).items()}
        return network_data(
            states=self.states_,
            cpds=self.cpds_,
            likelihoods=self.likelihoods_,
            transition=self.transition_,
            likelihood_options=options,
            hyper={
                "pseudo_count": self.pseudo_count,
                "reg_covar": self.reg_covar,
                "min_samples": self.min_samples,
                "transition_pseudo_count": self.transition_pseudo_count,
                "regime_thresholds": self.regime_thresholds,
            },
            random_state=int(self.random_state),
            n_samples=int(getattr(self, "n_samples_", 0)),
        )

    @classmethod
    def from_data(cls, data: ModelData) -> InterpretationNetwork:
        """Rebuild a network stored with :meth:`to_data`."""
        stored = read_network_data(data)
        net = cls.from_parameters(stored.states, stored.cpds, stored.likelihoods, stored.transition)
        net.set_params(**stored.hyper, random_state=stored.random_state)
        if stored.likelihoods_option is not None:
            net.likelihoods = stored.likelihoods_option
        net.n_samples_ = stored.n_samples
        return net

    def __repr__(self) -> str:
        if not hasattr(self, "compiled_"):
            return "InterpretationNetwork(unfitted)"
        return (
            f"InterpretationNetwork(variables={self.variables}, "
            f"evidence={tuple(self.likelihoods_)}, joint_states={self.compiled_.n_states})"
        )
