"""Phase over time: the forward algorithm over the dynamic network.

The paper's network is dynamic (Santos et al., Fig. 3): the phase changes
from frame to frame while action, grasp, object and regime stay fixed for
a stream.  With :math:`s_t` the joint configuration at frame :math:`t`,
:math:`e_t` its evidence and :math:`T` the learned phase transition matrix,

.. math::

    \\alpha_0(s) &\\propto p(s)\\, p(e_0 \\mid s), \\\\
    \\alpha_t(s) &\\propto p(e_t \\mid s) \\sum_{p'} \\alpha_{t-1}(s_{P \\leftarrow p'})\\,
    T_{p' s_P},

so :math:`\\alpha_t = p(s_t \\mid e_{0:t})` (filtered, causal: usable in a
control loop).  The per-frame log likelihood returned is
:math:`\\log p(e_t \\mid e_{0:t-1})`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from ..data import Demonstration
from ..validation import ValidationError
from ._compiled import CompiledNetwork, CompiledResult, _blas_one_thread
from ._evidence import ParsedEvidence
from ._results import Interpretation, InterpretationBatch, StreamInterpretation

__all__ = ["PhaseFilter", "forward", "interpret"]


class _Network(Protocol):
    """What the filter reads of a fitted :class:`InterpretationNetwork`."""

    @property
    def compiled_(self) -> CompiledNetwork: ...

    @property
    def transition_(self) -> NDArray[np.float64] | None: ...

    @property
    def states_(self) -> dict[str, tuple[str, ...]]: ...

    def _check_fitted(self) -> None: ...

    def _parse(self, evidence: Mapping[str, Any], batched: bool) -> ParsedEvidence: ...

    def evidence_from_demo(self, demo: Demonstration) -> dict[str, NDArray[np.float64]]: ...


def _phase_plan(net: _Network, phase: str) -> tuple[tuple[int, int, int], NDArray[np.float64]]:
    """The joint table's shape around the phase axis, (pre, k, post), and the log transitions."""
    comp = net.compiled_
    transition = net.transition_
    if phase not in comp.variables or transition is None:
        raise ValidationError(
            f"the network has no {phase!r} variable with a transition matrix; fit it on "
            f"streams with per-sample phase labels"
        )
    a = comp.axis(phase)
    pre = int(np.prod(comp.cards[:a], dtype=np.int64))
    post = int(np.prod(comp.cards[a + 1 :], dtype=np.int64))
    with np.errstate(divide="ignore"):
        log_t = np.log(transition)
    return (pre, comp.cards[a], post), log_t


def _log_predict(
    log_alpha: NDArray[np.float64], log_t: NDArray[np.float64], shape: tuple[int, int, int]
) -> NDArray[np.float64]:
    """One transition step of the phase axis of a log belief (S,), in log space.

    ``log sum_p' alpha(.., p', ..) T[p', q]`` with a max-shift per output
    state, so a configuration far below the best one (a grasp ruled out a
    thousand nats ago) keeps a finite log belief instead of underflowing to
    zero and making later evidence for it "impossible".
    """
    pre, k, post = shape
    a = log_alpha.reshape(pre, k, 1, post) + log_t.reshape(1, k, k, 1)
    top = a.max(axis=1)
    safe = np.where(np.isfinite(top), top, 0.0)
    with np.errstate(divide="ignore"):
        out = safe + np.log(np.exp(a - safe[:, None, :, :]).sum(axis=1))
    flat: NDArray[np.float64] = out.reshape(-1)
    return flat


def _log_change(
    log_pred: NDArray[np.float64], shape: tuple[int, int, int], log_stay: float, log_move: float
) -> NDArray[np.float64]:
    """Mix one static variable's axis of a log belief with its marginal (the change model)."""
    from scipy.special import logsumexp

    pre, k, post = shape
    a = log_pred.reshape(pre, k, post)
    m = logsumexp(a, axis=1, keepdims=True)
    out: NDArray[np.float64] = np.logaddexp(log_stay + a, log_move + m).reshape(-1)
    return out


def _step(log_pred: NDArray[np.float64], le: NDArray[np.float64], t: int) -> tuple[NDArray[np.float64], float]:
    """Fold one frame's log evidence into a log prediction: (log alpha normalised, log norm)."""
    w = log_pred + le
    top = w.max()
    if not np.isfinite(top):
        raise ValidationError(
            f"the evidence of frame {t} has probability zero given the previous frames "
            f"(contradictory hard evidence or a zero CPD entry); check the evidence or reset"
        )
    z = np.log(np.exp(w - top).sum()) + top
    return w - z, float(z)


def forward(
    net: _Network,
    factors: Sequence[tuple[Sequence[str], NDArray[np.float64]]],
    hard: Mapping[str, Any],
    n: int,
    phase: str = "phase",
) -> CompiledResult:
    """Filtered posteriors of ``n`` frames (see the module docstring).

    Parameters
    ----------
    net : InterpretationNetwork
        A fitted network with a phase transition matrix.
    factors : sequence of (scope, ndarray of shape (n, K) or (K,))
        The parsed batched log evidence factors of the frames.
    hard : mapping of str to int or ndarray of int
        The parsed hard evidence.
    n : int
        Number of frames.
    phase : str, default="phase"
        The dynamic variable.

    Returns
    -------
    CompiledResult
        Filtered marginals; ``log_evidence[t]`` is
        :math:`\\log p(e_t \\mid e_{0:t-1})`.
    """
    comp = net.compiled_
    shape, log_t = _phase_plan(net, phase)
    le = comp.log_posterior(factors, hard, batch=n, include_prior=False)
    out = np.empty_like(le)
    log_norm = np.empty(n)
    log_alpha = comp.log_joint
    for t in range(n):
        log_pred = comp.log_joint if t == 0 else _log_predict(log_alpha, log_t, shape)
        log_alpha, log_norm[t] = _step(log_pred, le[t], t)
        out[t] = log_alpha
    res = comp.normalise(out)
    return CompiledResult(res.marginals, res.joint_map, log_norm)


def interpret(
    network: _Network,
    demo: Demonstration,
    *,
    given: Mapping[str, str] | None = None,
) -> StreamInterpretation:
    """Per-frame and filtered interpretation of a stream.

    Parameters
    ----------
    network : InterpretationNetwork
        A fitted network with a phase transition matrix.
    demo : Demonstration
        The stream; its features are the evidence.
    given : dict of str to str, default=None
        Hard evidence held for the whole stream (task variables given by
        an operator).

    Returns
    -------
    StreamInterpretation
        ``per_frame``: every frame on its own evidence; ``filtered``: the
        forward filter of the module docstring.
    """
    ev: dict[str, Any] = dict(network.evidence_from_demo(demo))
    ev.update(given or {})
    n = demo.n_samples
    with _blas_one_thread():
        factors, hard, _ = network._parse(ev, batched=True)
        per_frame = network.compiled_.infer(factors, hard, batch=n)
        filtered = forward(network, factors, hard, n)
    return StreamInterpretation(
        InterpretationBatch.from_compiled(network.states_, per_frame),
        InterpretationBatch.from_compiled(network.states_, filtered),
    )


class PhaseFilter:
    """Online forward filter for a control loop: one :meth:`update` per tick.

    Parameters
    ----------
    network : InterpretationNetwork
        A fitted network with a phase transition matrix.
    given : dict of str to str, default=None
        Hard evidence held for every tick (operator-given task variables).
    change : dict of str to float, default=None
        Per-tick probability that a static variable changes (e.g. ``{"object": 1e-4}``:
        an object swapped under the robot's eyes).  Each prediction step mixes that
        variable's belief with its marginal spread evenly over its states,
        :math:`\\alpha'(s) = (1 - \\epsilon)\\,\\alpha(s) + \\frac{\\epsilon}{K}\\sum_{v}
        \\alpha(s_{V \\leftarrow v})`, so the log odds against a state stay below about
        :math:`\\log(K / \\epsilon)` and new evidence can overturn an old belief in a bounded
        number of frames.  None: static variables never change (the batch
        ``interpret`` model).

    Attributes
    ----------
    n_updates : int
        Frames folded in since the last :meth:`reset`.

    Examples
    --------
    Filter a stream sampled from the known synthetic network, one frame per
    tick, with the distance to the target and the joint angles only; the
    filtered phase follows the labelled one:

    >>> import numpy as np
    >>> from cogskills.interpretation import PhaseFilter, synthetic_model, synthetic_streams
    >>> net = synthetic_model(0)
    >>> demo = synthetic_streams(1, 1, model=net)[0]
    >>> f = PhaseFilter(net, given={"action": demo.action})
    >>> phases = [f.update({"distance": demo.features["distance"][t],
    ...                     "theta": demo.features["theta"][t]}).map["phase"]
    ...           for t in range(demo.n_samples)]
    >>> f.n_updates == demo.n_samples
    True
    >>> bool(np.mean(np.asarray(phases) == demo.phase) > 0.9)
    True
    """

    def __init__(
        self,
        network: _Network,
        given: Mapping[str, str] | None = None,
        change: Mapping[str, float] | None = None,
    ) -> None:
        network._check_fitted()
        self.network = network
        self.given = dict(given or {})
        self._shape, self._log_t = _phase_plan(network, "phase")
        comp = network.compiled_
        self.change = {}
        self._change_plan = []
        for var, eps in dict(change or {}).items():
            if var == "phase":
                raise ValidationError("change: the phase has its own transition matrix; give static variables only")
            a = comp.axis(var)
            e = float(eps)
            if not 0.0 <= e < 1.0 or not np.isfinite(e):
                raise ValidationError(f"change[{var!r}] must be a probability in [0, 1), got {eps!r}")
            self.change[var] = e
            if e > 0.0:
                pre = int(np.prod(comp.cards[:a], dtype=np.int64))
                post = int(np.prod(comp.cards[a + 1 :], dtype=np.int64))
                self._change_plan.append(
                    ((pre, comp.cards[a], post), float(np.log1p(-e)), float(np.log(e / comp.cards[a])))
                )
        self.reset()

    def reset(self) -> None:
        """Forget the past: the next update starts from the network's prior."""
        self._log_alpha: NDArray[np.float64] | None = None
        self.n_updates = 0

    def update(self, evidence: Mapping[str, Any]) -> Interpretation:
        """Fold in one frame's evidence and return the filtered interpretation.

        Parameters
        ----------
        evidence : dict
            One frame's evidence, as for :meth:`InterpretationNetwork.query`.

        Returns
        -------
        Interpretation
            The filtered posteriors; ``log_likelihood`` is
            :math:`\\log p(e_t \\mid e_{0:t-1})`.
        """
        net = self.network
        comp = net.compiled_
        ev = dict(evidence)
        ev.update(self.given)
        factors, hard, _ = net._parse(ev, batched=False)
        le = comp.log_posterior(factors, hard, batch=1, include_prior=False)[0]
        if self._log_alpha is None:
            log_pred = comp.log_joint
        else:
            log_pred = _log_predict(self._log_alpha, self._log_t, self._shape)
            for shape, log_stay, log_move in self._change_plan:
                log_pred = _log_change(log_pred, shape, log_stay, log_move)
        self._log_alpha, log_norm = _step(log_pred, le, self.n_updates)
        self.n_updates += 1
        res = comp.normalise(self._log_alpha[None, :])
        res = CompiledResult(res.marginals, res.joint_map, np.array([log_norm]))
        return InterpretationBatch.from_compiled(net.states_, res)[0]

    def log_joint(self, variables: Sequence[str]) -> NDArray[np.float64]:
        """The filtered joint log posterior of ``variables`` after the last :meth:`update`.

        Parameters
        ----------
        variables : sequence of str
            Distinct variables of the network.

        Returns
        -------
        ndarray of shape (card_1, ..., card_k)
            ``log p(v_1, ..., v_k | e_{0:t})`` (log-sum-exp over the other variables, so a
            state far below the best keeps a finite value), axes in the order given, states
            in ``network.states_`` order; the prior before the first update.
        """
        from scipy.special import logsumexp

        comp = self.network.compiled_
        names = list(variables)
        if len(set(names)) != len(names) or not names:
            raise ValidationError(f"variables must be distinct and non-empty, got {names}")
        axes = [comp.axis(v) for v in names]
        log_a = (comp.log_joint if self._log_alpha is None else self._log_alpha).reshape(comp.cards)
        rest = tuple(i for i in range(len(comp.cards)) if i not in axes)
        m = logsumexp(log_a, axis=rest) if rest else log_a
        # the kept axes stay in their table order; move them into the order asked
        order = sorted(axes)
        m = np.moveaxis(m, [order.index(a) for a in axes], list(range(len(axes))))
        out: NDArray[np.float64] = m - logsumexp(m)
        return out

    def joint(self, variables: Sequence[str]) -> NDArray[np.float64]:
        """:meth:`log_joint` as probabilities (sums to 1)."""
        out: NDArray[np.float64] = np.exp(self.log_joint(variables))
        return out
