"""Choosing the number of attractors and the stiffness range by cross-validation.

With ``n_gaussians="auto"``, :class:`~cogskills.skills.AttractorDMP` fits
every candidate on all demonstrations but one and scores the reproduction of
the one left out (leave-one-demonstration-out; docs/dmp.md).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from ..geometry import wrap_angle
from ._dmp_engine import engine_from_fit, rollout_engine
from ._dmp_fit import AttractorFit, PreparedDemos, fit_attractors

__all__ = ["cross_validate", "rollout_rmse"]


def rollout_rmse(
    fit: AttractorFit, X: NDArray[np.float64], duration: float, angular: NDArray[np.bool_], adapt: bool
) -> float:
    """Mean distance between a reproduction from ``X[0]`` and ``X`` (n, D)."""
    n = X.shape[0]
    dt = duration / (n - 1)
    eng = engine_from_fit(fit, angular, duration, X[0] if adapt else None)
    Y = rollout_engine(eng, X[0], np.zeros(X.shape[1]), n, dt)
    diff = Y - X
    if angular.any():
        diff[:, angular] = wrap_angle(diff[:, angular])
    return float(np.sqrt((diff * diff).sum(axis=1)).mean())


def cross_validate(
    prep: PreparedDemos,
    gaussians: Sequence[int],
    stiffness: Sequence[float],
    *,
    width: float,
    kp_min: float,
    kp_max: float,
    centres: str,
    reg: float,
    adapt: bool,
) -> dict[tuple[int, float], float]:
    """Leave-one-out scores ``{(K, stiffness multiplier): mean rmse}`` of every candidate.

    Parameters
    ----------
    prep : PreparedDemos
        At least 2 demonstrations.
    gaussians, stiffness : sequence
        Candidate ``K`` and multipliers of ``[kp_min, kp_max]``.
    width, kp_min, kp_max, centres, reg :
        As for :func:`~cogskills.skills._dmp_fit.fit_attractors`.
    adapt : bool
        Reproduce with start adaptation.
    """
    M = prep.positions.shape[0]
    scores: dict[tuple[int, float], float] = {}
    for K in gaussians:
        for mult in stiffness:
            errs = []
            for i in range(M):
                idx = np.array([j for j in range(M) if j != i])
                fit = fit_attractors(prep, idx, int(K), width, kp_min * mult, kp_max * mult, centres, reg)
                errs.append(rollout_rmse(fit, prep.positions[i], float(prep.durations[i]), prep.angular, adapt))
            scores[(int(K), float(mult))] = float(np.mean(errs))
    return scores
