"""Gaussian likelihoods of continuous evidence per parent configuration.

pgmpy's discrete networks cannot hold continuous variables, so the
real-valued evidence of Santos et al. §III (joint angles Θ, laser vector F,
distance d) and our current estimate c enter through this layer: one
multivariate Gaussian per configuration of the evidence node's discrete
parents, fitted with a shrinkage covariance (scikit-learn's
:class:`~sklearn.covariance.LedoitWolf`), evaluated for a batch of frames
as a ``(B, K)`` table of log densities that the discrete network takes as
soft evidence.
"""
from __future__ import annotations

import warnings
from typing import Sequence

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import solve_triangular
from sklearn.covariance import LedoitWolf

from .._validation import ValidationError, check_array

__all__ = ["GaussianLikelihood"]

_LOG_2PI = float(np.log(2.0 * np.pi))


class GaussianLikelihood:
    """``p(x | parents = k) = N(x; mu_k, Sigma_k)`` for ``K`` parent configurations.

    Parameters
    ----------
    name : str
        Evidence name (``"theta"``, ``"laser"``...), used in messages.
    parents : sequence of str
        Discrete parent variables; configuration ``k`` is their C-order index.
    means : ndarray, shape (K, dim)
    covariances : ndarray, shape (K, dim, dim)
        Symmetric positive definite.

    Notes
    -----
    .. math::

        \\log p(x \\mid k) = -\\tfrac12 \\lVert L_k^{-1}(x - \\mu_k) \\rVert^2
        - \\sum_i \\log (L_k)_{ii} - \\tfrac{n}{2} \\log 2\\pi,
        \\qquad \\Sigma_k = L_k L_k^\\top .
    """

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
        self.covariances = check_array(
            f"covariances of {name}", covariances, shape=(k, dim, dim)
        )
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
        self._w = np.ascontiguousarray(inv.transpose(2, 0, 1).reshape(dim, k * dim))
        self._c = np.einsum("kij,kj->ki", inv, self.means).reshape(-1)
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
    def fit(
        cls,
        name: str,
        parents: Sequence[str],
        n_configs: int,
        X: NDArray[np.float64],
        config: NDArray[np.intp],
        *,
        reg_covar: float = 1e-6,
        min_samples: int = 2,
        config_names: Sequence[str] | None = None,
    ) -> "GaussianLikelihood":
        """Fit one shrunk Gaussian per parent configuration.

        Parameters
        ----------
        X : ndarray, shape (N, dim)
            Evidence samples.
        config : ndarray of int, shape (N,)
            Parent configuration of each sample.
        reg_covar : float
            Added to the diagonal of every covariance.
        min_samples : int
            Configurations with fewer samples use the pooled Gaussian of all
            samples (a warning says which).
        config_names : sequence of str, optional
            Readable names of the configurations for the warning.
        """
        X = check_array(name, X, ndim=2, min_rows=2)
        dim = X.shape[1]
        pooled_mean, pooled_cov = _shrunk(X)
        means = np.empty((n_configs, dim))
        covs = np.empty((n_configs, dim, dim))
        pooled = []
        for k in range(n_configs):
            rows = X[config == k]
            if rows.shape[0] < max(2, min_samples):
                means[k], covs[k] = pooled_mean, pooled_cov
                pooled.append(config_names[k] if config_names is not None else str(k))
            else:
                means[k], covs[k] = _shrunk(rows)
        covs += reg_covar * np.eye(dim)
        if pooled:
            warnings.warn(
                f"likelihood of {name}: parent configuration(s) {', '.join(pooled)} have fewer "
                f"than {max(2, min_samples)} training samples; they use the Gaussian of all "
                f"samples (uninformative about these states)",
                UserWarning,
                stacklevel=3,
            )
        return cls(name, parents, means, covs)

    def log_pdf(self, X: NDArray[np.float64]) -> NDArray[np.float64]:
        """Log density of each row under each configuration, shape (B, K).

        ``X`` must already be checked to be finite with shape (B, dim).
        """
        z = X @ self._w
        z -= self._c
        z *= z
        return self._log_norm - 0.5 * z.reshape(X.shape[0], self.n_configs, self.dim).sum(axis=2)

    def sample(self, config: NDArray[np.intp], rng: np.random.Generator) -> NDArray[np.float64]:
        """One sample per entry of ``config``, shape (len(config), dim)."""
        z = rng.standard_normal((len(config), self.dim))
        chol = np.linalg.cholesky(self.covariances)
        return self.means[config] + np.einsum("bij,bj->bi", chol[config], z)


def _shrunk(rows: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Mean and Ledoit-Wolf shrunk covariance of ``rows`` (n, dim)."""
    lw = LedoitWolf(assume_centered=False).fit(rows)
    return np.asarray(lw.location_, float), np.asarray(lw.covariance_, float)
