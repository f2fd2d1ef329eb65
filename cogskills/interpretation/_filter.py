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

from typing import TYPE_CHECKING, Any, Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

from .._validation import ValidationError
from ._compiled import CompiledResult

if TYPE_CHECKING:  # pragma: no cover
    from ._network import Interpretation, InterpretationNetwork

__all__ = ["PhaseFilter", "forward"]


def _phase_shape(net: "InterpretationNetwork", phase: str) -> tuple[int, int, int]:
    comp = net.compiled_
    if phase not in comp.variables or net.transition_ is None:
        raise ValidationError(
            f"the network has no {phase!r} variable with a transition matrix; fit it on "
            f"streams with per-sample phase labels"
        )
    a = comp.axis(phase)
    pre = int(np.prod(comp.cards[:a], dtype=np.int64))
    post = int(np.prod(comp.cards[a + 1:], dtype=np.int64))
    return pre, comp.cards[a], post


def _predict(alpha: NDArray[np.float64], transition: NDArray[np.float64], shape: tuple[int, int, int]) -> NDArray[np.float64]:
    """One transition step of the phase axis of a joint belief (S,)."""
    pre, k, post = shape
    return np.einsum("apb,pq->aqb", alpha.reshape(pre, k, post), transition).reshape(-1)


def forward(
    net: "InterpretationNetwork",
    factors: Sequence[tuple[Sequence[str], NDArray[np.float64]]],
    hard: Mapping[str, Any],
    n: int,
    phase: str = "phase",
) -> CompiledResult:
    """Filtered posteriors of ``n`` frames (see the module docstring).

    ``factors`` and ``hard`` are the parsed batched evidence of the frames.
    """
    comp = net.compiled_
    shape = _phase_shape(net, phase)
    le = comp.log_posterior(factors, hard, batch=n, include_prior=False)
    prior = np.exp(comp.log_joint - comp.log_joint.max())
    prior /= prior.sum()
    out = np.empty_like(le)
    log_norm = np.empty(n)
    alpha = prior
    for t in range(n):
        pred = prior if t == 0 else _predict(alpha, net.transition_, shape)
        top = le[t].max()
        if not np.isfinite(top):
            raise ValidationError(f"the evidence of frame {t} has probability zero under the network")
        w = pred * np.exp(le[t] - top)
        z = w.sum()
        if z <= 0.0:
            raise ValidationError(
                f"the evidence of frame {t} is impossible given the previous frames"
            )
        alpha = w / z
        log_norm[t] = top + np.log(z)
        with np.errstate(divide="ignore"):
            out[t] = np.log(alpha)
    res = comp.normalise(out)
    return CompiledResult(res.marginals, res.joint_map, log_norm)


class PhaseFilter:
    """Online forward filter for a control loop: one :meth:`update` per tick.

    Parameters
    ----------
    network : InterpretationNetwork
        A fitted network with a phase transition matrix.
    given : dict of str to str, optional
        Hard evidence held for every tick (operator-given task variables).

    Examples
    --------
    >>> f = PhaseFilter(net)                       # doctest: +SKIP
    >>> f.update({"distance": [0.4], "theta": q}).map["phase"]   # doctest: +SKIP
    'reach'
    """

    def __init__(self, network: "InterpretationNetwork", given: Mapping[str, str] | None = None) -> None:
        network._check_fitted()
        self.network = network
        self.given = dict(given or {})
        self._shape = _phase_shape(network, "phase")
        self.reset()

    def reset(self) -> None:
        """Forget the past: the next update starts from the network's prior."""
        self._alpha: NDArray[np.float64] | None = None
        self.n_updates = 0

    def update(self, evidence: Mapping[str, Any]) -> "Interpretation":
        """Fold in one frame's evidence and return the filtered interpretation."""
        net = self.network
        comp = net.compiled_
        ev = dict(evidence)
        ev.update(self.given)
        factors, hard, _ = net._parse(ev, batched=False)
        le = comp.log_posterior(factors, hard, batch=1, include_prior=False)[0]
        if self._alpha is None:
            pred = np.exp(comp.log_joint - comp.log_joint.max())
            pred /= pred.sum()
        else:
            pred = _predict(self._alpha, net.transition_, self._shape)
        top = le.max()
        w = pred * np.exp(le - top) if np.isfinite(top) else np.zeros_like(pred)
        z = w.sum()
        if z <= 0.0:
            raise ValidationError(
                "this frame's evidence is impossible given the previous frames; call reset()"
            )
        self._alpha = w / z
        self.n_updates += 1
        with np.errstate(divide="ignore"):
            res = comp.normalise(np.log(self._alpha)[None, :])
        res = CompiledResult(res.marginals, res.joint_map, np.array([top + np.log(z)]))
        return net._result(res)[0]
