"""Canonical system and phase basis of the attractor DMP (Carrera et al., eq. 1).

The canonical variable decays as :math:`\\dot s = -\\alpha s`, :math:`s(0) = 1`,
with :math:`\\alpha = -\\ln(s_{end}) / T`; the phase
:math:`\\varphi = \\ln s / \\ln s_{end} = t / T` runs over ``[0, 1]``.  Each
attractor's weight is a Gaussian in the phase, normalised over the attractors.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["PHI_TAIL_WIDTHS", "canonical_phase", "phase_weights"]

#: beyond the last centre, the phase is clipped this many widths away; the
#: last Gaussian then holds all the weight (to 1e-10) and nothing underflows
PHI_TAIL_WIDTHS = 25.0


def phase_weights(phi: NDArray[np.float64], centres: NDArray[np.float64], sigma: float) -> NDArray[np.float64]:
    """Normalised Gaussian weights ``h (n, K)`` at phases ``phi (n,)`` (eq. 1).

    Parameters
    ----------
    phi : ndarray, shape (n,)
        Phases.
    centres : ndarray, shape (K,)
        Phase centres of the Gaussians.
    sigma : float
        Their common phase standard deviation.

    Returns
    -------
    h : ndarray, shape (n, K)
        Rows sum to 1 (the exponents are shifted by their row maximum first).
    """
    z = (phi[:, None] - centres[None, :]) / sigma
    e = -0.5 * z * z
    e -= e.max(axis=1, keepdims=True)
    g = np.exp(e)
    h: NDArray[np.float64] = g / g.sum(axis=1, keepdims=True)
    return h


def canonical_phase(t: ArrayLike, duration: float, s_end: float) -> NDArray[np.float64]:
    """Phase :math:`\\varphi = \\ln s(t) / \\ln s_{end}` of times ``t`` (s) for a movement of ``duration`` s.

    Parameters
    ----------
    t : array-like
        Times, s.
    duration : float
        Movement duration ``T``, s.
    s_end : float
        Canonical variable at ``t = T``, in ``(0, 1)``.

    Returns
    -------
    ndarray
        ``t / T`` up to rounding, of ``t``'s shape.
    """
    alpha = -math.log(float(s_end)) / duration
    s = np.exp(-alpha * np.asarray(t, float))  # canonical system, s(0) = 1
    out: NDArray[np.float64] = np.log(s) / math.log(float(s_end))
    return out
