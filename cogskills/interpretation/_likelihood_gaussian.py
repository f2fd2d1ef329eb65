"""Shrunk Gaussian likelihoods (scikit-learn's Ledoit-Wolf estimator), one per parent configuration."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import solve_triangular
from sklearn.covariance import LedoitWolf

from ..validation import ValidationError, check_array
from ._likelihood_base import _LOG_2PI, FitData, Likelihood

__all__ = ["GaussianLikelihood"]


class GaussianLikelihood(Likelihood):
    """``p(x | parents = k) = N(x; mu_k, Sigma_k)`` for ``K`` parent configurations.

    Parameters
    ----------
    name : str
        Evidence name (``"theta"``, ``"laser"``...), used in messages.
    parents : sequence of str
        Discrete parent variables; configuration ``k`` is their C-order index.
    means : ndarray, shape (K, dim)
        Mean per configuration.
    covariances : ndarray, shape (K, dim, dim)
        Symmetric positive definite.

    Notes
    -----
    .. math::

        \\log p(x \\mid k) = -\\tfrac12 \\lVert L_k^{-1}(x - \\mu_k) \\rVert^2
        - \\sum_i \\log (L_k)_{ii} - \\tfrac{n}{2} \\log 2\\pi,
        \\qquad \\Sigma_k = L_k L_k^\\top .

    Examples
    --------
    Two parent states, each with its own cloud of 2-D evidence:

    >>> import numpy as np
    >>> from cogskills.interpretation import GaussianLikelihood
    >>> rng = np.random.default_rng(0)
    >>> X = np.r_[rng.normal(0.0, 1.0, (200, 2)), rng.normal(3.0, 1.0, (200, 2))]
    >>> g = GaussianLikelihood.fit("x", ("state",), 2, X, np.repeat([0, 1], 200))
    >>> g.n_configs, g.dim
    (2, 2)
    >>> g.log_pdf(np.array([[0.0, 0.0], [3.0, 3.0]])).argmax(axis=1)
    array([0, 1])
    """

    kind = "gaussian"
    array_fields = ("means", "covariances")
    fusable = True

    def __init__(
        self,
        name: str,
        parents: Sequence[str],
        means: NDArray[np.float64],
        covariances: NDArray[np.float64],
    ) -> None:
        self.name = str(name)
        self.parents = tuple(parents)
        self.means = check_array(f"means of {name}", means, ndim=2)
        k, dim = self.means.shape
        self.covariances = check_array(f"covariances of {name}", covariances, shape=(k, dim, dim))
        chol = np.empty_like(self.covariances)
        for i in range(k):
            try:
                chol[i] = np.linalg.cholesky(self.covariances[i])
            except np.linalg.LinAlgError:
                raise ValidationError(
                    f"the covariance of {name} for parent configuration {i} is singular or "
                    f"not positive definite; raise reg_covar or record more varied samples"
                ) from None
        inv = np.stack([solve_triangular(c, np.eye(dim), lower=True) for c in chol])
        # whitening of every configuration at once: z = x @ W - c, shape (B, K * dim)
        self._whiten = np.ascontiguousarray(inv.transpose(2, 0, 1).reshape(dim, k * dim))
        self._whiten_shift = np.einsum("kij,kj->ki", inv, self.means).reshape(-1)
        self._log_norm = -np.log(np.diagonal(chol, axis1=1, axis2=2)).sum(axis=1) - 0.5 * dim * _LOG_2PI

    @property
    def dim(self) -> int:
        """Dimension of the evidence vector."""
        return int(self.means.shape[1])

    @property
    def n_configs(self) -> int:
        """Number ``K`` of parent configurations."""
        return int(self.means.shape[0])

    @classmethod
    def _fit(cls, data: FitData) -> GaussianLikelihood:
        """One Ledoit-Wolf shrunk Gaussian per configuration; ``reg_covar`` on every diagonal.

        A configuration with fewer than ``min_samples`` samples uses the
        Gaussian of all samples.
        """
        X = data.X
        dim = X.shape[1]
        pooled_mean, pooled_cov = _shrunk(X)
        means = np.empty((data.n_configs, dim))
        covs = np.empty((data.n_configs, dim, dim))
        pooled = []
        for k in range(data.n_configs):
            rows = X[data.config == k]
            if rows.shape[0] < data.min_rows:
                means[k], covs[k] = pooled_mean, pooled_cov
                pooled.append(data.label(k))
            else:
                means[k], covs[k] = _shrunk(rows)
        covs += data.reg_covar * np.eye(dim)
        data.warn_pooled(pooled, "Gaussian")
        return cls(data.name, data.parents, means, covs)

    def log_pdf(self, X: NDArray[np.float64]) -> NDArray[np.float64]:
        """Log density of each row under each configuration, shape (B, K).

        ``X`` must already be checked to be finite with shape (B, dim).
        """
        z = X @ self._whiten
        z -= self._whiten_shift
        z *= z
        out: NDArray[np.float64] = self._log_norm - 0.5 * z.reshape(X.shape[0], self.n_configs, self.dim).sum(axis=2)
        return out

    def sample(self, config: NDArray[np.intp], rng: np.random.Generator) -> NDArray[np.float64]:
        """One sample per entry of ``config``, shape (len(config), dim)."""
        z = rng.standard_normal((len(config), self.dim))
        chol = np.linalg.cholesky(self.covariances)
        out: NDArray[np.float64] = self.means[config] + np.einsum("bij,bj->bi", chol[config], z)
        return out

    def to_arrays(self) -> dict[str, NDArray[Any]]:
        """``means`` and ``covariances``."""
        return {"means": self.means, "covariances": self.covariances}

    @classmethod
    def from_arrays(cls, name: str, parents: Sequence[str], arrays: Mapping[str, NDArray[Any]]) -> GaussianLikelihood:
        """Rebuild from the arrays of :meth:`to_arrays`."""
        return cls(name, parents, arrays["means"], arrays["covariances"])


def _shrunk(rows: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Mean and Ledoit-Wolf shrunk covariance of ``rows`` (n, dim)."""
    lw = LedoitWolf(assume_centered=False).fit(rows)
    return np.asarray(lw.location_, float), np.asarray(lw.covariance_, float)
