"""Gaussian-mixture likelihoods on a PCA whitening of the feature, one mixture per parent configuration."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..validation import ValidationError, check_array, check_positive
from ._likelihood_base import _MIN_RANGE, FitData, Likelihood
from ._likelihood_gaussian import GaussianLikelihood

__all__ = ["MixtureLikelihood"]


# --------------------------------------------------------------------------- mixtures
class MixtureLikelihood(Likelihood):
    """``p(z | parents = k) = sum_j w_kj N(z; mu_kj, Sigma_kj)`` on a fitted transform ``z`` of ``x``.

    A Gaussian mixture per parent configuration (scikit-learn's
    :class:`~sklearn.mixture.GaussianMixture`, the number of components per
    configuration chosen by BIC), over the features after one fitted linear
    transform shared by every configuration: PCA whitening,
    ``z = (x - c) T`` with ``T`` (dim, r) the leading principal axes scaled
    by the inverse square roots of their variances.  Because ``T`` is the
    same for every configuration, the density of ``z`` ranks and weighs the
    configurations exactly as a density of ``x`` would when ``r = dim`` (the
    Jacobian ``|det T|`` cancels in every posterior); with ``r < dim`` it is
    the likelihood of the ``r`` leading components, the "processed laser
    vector" of Santos et al. §III.

    Parameters
    ----------
    name : str
        Evidence name, used in messages.
    parents : sequence of str
        Discrete parent variables; configuration ``k`` is their C-order index.
    weights : ndarray, shape (K, J)
        Mixture weights per configuration, rows summing to 1; unused
        components have weight 0 (``J`` is the largest number of components).
    means : ndarray, shape (K, J, r)
        Component means in the transformed space.
    covariances : ndarray, shape (K, J, r, r)
        Symmetric positive definite (unused components: any SPD matrix).
    center : ndarray of shape (dim,), default=None
        Centre of the transform; zeros when omitted.
    transform : ndarray of shape (dim, r), default=None
        ``z = (x - center) @ transform``; identity when omitted.
    proximity : bool, default=False
        Map each feature to ``1 / max(x, 1e-3)`` before the transform (for
        ranges: a saturated beam becomes a small proximity, a hit a large
        one).  The map is the same for every configuration, so its Jacobian
        cancels in every posterior.

    Notes
    -----
    .. math::

        \\log p(x \\mid k) = \\operatorname{logsumexp}_j \\big(\\log w_{kj}
        + \\log \\mathcal N(z; \\mu_{kj}, \\Sigma_{kj})\\big),
        \\qquad z = (x - c)\\, T .

    Examples
    --------
    Evidence in two clusters for one configuration: BIC picks two components.

    >>> import numpy as np
    >>> from cogskills.interpretation import MixtureLikelihood
    >>> rng = np.random.default_rng(0)
    >>> X = np.r_[rng.normal(-3.0, 0.3, (300, 2)), rng.normal(3.0, 0.3, (300, 2))]
    >>> g = MixtureLikelihood.fit("x", (), 1, X, np.zeros(600, int), n_pca=None)
    >>> g.n_components
    array([2])
    >>> bool(g.log_pdf(np.array([[3.0, 3.0]]))[0, 0] > g.log_pdf(np.array([[0.0, 0.0]]))[0, 0])
    True
    """

    kind = "mixture"
    array_fields = ("weights", "means", "covariances", "center", "transform", "proximity")
    fusable = True

    def __init__(
        self,
        name: str,
        parents: Sequence[str],
        weights: NDArray[np.float64],
        means: NDArray[np.float64],
        covariances: NDArray[np.float64],
        center: NDArray[np.float64] | None = None,
        transform: NDArray[np.float64] | None = None,
        proximity: bool = False,
    ) -> None:
        self.name = str(name)
        self.parents = tuple(parents)
        self.proximity = bool(np.asarray(proximity).reshape(-1)[0])
        self.weights = check_array(f"weights of {name}", weights, ndim=2)
        k, j = self.weights.shape
        self.means = check_array(f"means of {name}", means, ndim=3)
        r = self.means.shape[2]
        if self.means.shape[:2] != (k, j):
            raise ValidationError(f"Expected means of {name} with shape ({k}, {j}, r), got {self.means.shape}")
        self.covariances = check_array(f"covariances of {name}", covariances, shape=(k, j, r, r))
        if np.any(self.weights < 0) or not np.allclose(self.weights.sum(axis=1), 1.0, atol=1e-8):
            raise ValidationError(f"weights of {name} must be non-negative with rows summing to 1")
        if transform is None:
            self.center = np.zeros(r)
            self.transform = np.eye(r)
        else:
            self.transform = check_array(f"transform of {name}", transform, ndim=2)
            if self.transform.shape[1] != r:
                raise ValidationError(f"Expected transform of {name} with {r} columns, got {self.transform.shape}")
            self.center = check_array(
                f"center of {name}",
                np.zeros(self.transform.shape[0]) if center is None else center,
                shape=(self.transform.shape[0],),
            )
        self._bank = GaussianLikelihood(name, (), self.means.reshape(k * j, r), self.covariances.reshape(k * j, r, r))
        with np.errstate(divide="ignore"):
            self._log_w = np.log(self.weights)
        # fold the centring into the whitening of the bank: z W - c' with z = x T - center T
        self._shift = self.center @ self.transform

    @property
    def dim(self) -> int:
        """Dimension of the raw evidence vector."""
        return int(self.transform.shape[0])

    @property
    def n_configs(self) -> int:
        """Number ``K`` of parent configurations."""
        return int(self.weights.shape[0])

    @property
    def n_components(self) -> NDArray[np.intp]:
        """Number of components in use per configuration, shape (K,)."""
        out: NDArray[np.intp] = (self.weights > 0).sum(axis=1)
        return out

    @classmethod
    def _fit(
        cls,
        data: FitData,
        *,
        max_components: int = 3,
        n_pca: int | float | None = 0.999,
        max_fit_samples: int = 1000,
        proximity: bool = False,
        pooled_scale: float = 1000.0,
        random_state: int = 0,
    ) -> MixtureLikelihood:
        """Fit the transform on all samples, then one BIC-selected mixture per configuration.

        ``reg_covar`` is added to the diagonal of every component covariance
        (in whitened units, at least 1e-6); a configuration with fewer than
        ``min_samples`` samples uses the mixture of all samples, broadened.

        Parameters
        ----------
        data : FitData
            The checked samples and common options.
        max_components : int, default=3
            Largest number of components tried per configuration (1 ..
            ``max_components``, and at most one per 10 samples).
        n_pca : int, float or None, default=0.999
            PCA components kept: an int, a fraction of variance (0 < f <= 1),
            or None for no transform.
        max_fit_samples : int, default=1000
            A configuration with more samples is fitted on a seeded random
            subset of this size (the transform uses every sample).
        proximity : bool, default=False
            Fit and evaluate on ``1 / max(x, 1e-3)`` (see the class).
        pooled_scale : float, default=1000.0
            Covariance factor of the pooled mixture that configurations
            without samples use (> 1 makes it broader, so a configuration
            never seen does not out-fit the seen ones).  The default 1000
            makes it nearly flat over the data (about 41 nats lower per 12
            dimensions at typical points) but finite, so hard evidence for an
            unseen state still works.
        random_state : int, default=0
            Seed of the mixtures' k-means initialisation and of the subsets.
        """
        X, config, n_configs = data.X, data.config, data.n_configs
        check_positive("max_components", max_components)
        check_positive("pooled_scale", pooled_scale)
        if proximity:
            X = 1.0 / np.maximum(X, _MIN_RANGE)
        center, transform = _whitening(X, n_pca)
        Z = (X - center) @ transform
        rng = np.random.default_rng(random_state)
        check_positive("max_fit_samples", max_fit_samples)

        def _subset(rows: NDArray[np.float64]) -> NDArray[np.float64]:
            if rows.shape[0] <= max_fit_samples:
                return rows
            return rows[np.sort(rng.choice(rows.shape[0], int(max_fit_samples), replace=False))]

        fits: list[tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]] = []
        pooled_fit = None
        pooled = []
        for k in range(n_configs):
            rows = Z[config == k]
            if rows.shape[0] < data.min_rows:
                if pooled_fit is None:
                    pw, pm, pc = _bic_mixture(_subset(Z), max_components, data.reg_covar, random_state)
                    pooled_fit = (pw, pm, pc * float(pooled_scale))
                fits.append(pooled_fit)
                pooled.append(data.label(k))
            else:
                fits.append(_bic_mixture(_subset(rows), max_components, data.reg_covar, random_state))
        data.warn_pooled(pooled, "mixture")
        weights, means, covs = _padded(fits, Z.shape[1])
        return cls(data.name, data.parents, weights, means, covs, center, transform, proximity)

    def transformed(self, X: NDArray[np.float64]) -> NDArray[np.float64]:
        """The transformed features ``z``, shape (B, r)."""
        if self.proximity:
            X = 1.0 / np.maximum(X, _MIN_RANGE)
        return X @ self.transform - self._shift

    def log_pdf(self, X: NDArray[np.float64]) -> NDArray[np.float64]:
        """Log density of each row under each configuration, shape (B, K)."""
        lc = self._bank.log_pdf(self.transformed(X))
        lc = lc.reshape(X.shape[0], *self.weights.shape) + self._log_w
        top = lc.max(axis=2, keepdims=True)
        out: NDArray[np.float64] = top[..., 0] + np.log(np.exp(lc - top).sum(axis=2))
        return out

    def sample(self, config: NDArray[np.intp], rng: np.random.Generator) -> NDArray[np.float64]:
        """One sample per entry of ``config`` in the transformed space, shape (len(config), r).

        Only defined without a dimension-reducing transform; raises otherwise.
        """
        r = self.means.shape[2]
        if self.transform.shape != (r, r):
            raise ValidationError(
                f"cannot sample {self.name}: its likelihood is on {r} of {self.dim} transformed components"
            )
        cdf = np.cumsum(self.weights[config], axis=1)
        comp = np.minimum((rng.random(len(config))[:, None] > cdf).sum(axis=1), self.weights.shape[1] - 1)
        chol = np.linalg.cholesky(self.covariances[config, comp])
        z = self.means[config, comp] + np.einsum("bij,bj->bi", chol, rng.standard_normal((len(config), r)))
        x = np.linalg.solve(self.transform.T, z.T).T + self.center
        return 1.0 / x if self.proximity else x

    def to_arrays(self) -> dict[str, NDArray[Any]]:
        """Weights, means, covariances, the transform and the proximity flag (a (1,) array)."""
        return {
            "weights": self.weights,
            "means": self.means,
            "covariances": self.covariances,
            "center": self.center,
            "transform": self.transform,
            "proximity": np.array([self.proximity]),
        }

    @classmethod
    def from_arrays(cls, name: str, parents: Sequence[str], arrays: Mapping[str, NDArray[Any]]) -> MixtureLikelihood:
        """Rebuild from the arrays of :meth:`to_arrays`."""
        return cls(
            name,
            parents,
            arrays["weights"],
            arrays["means"],
            arrays["covariances"],
            arrays["center"],
            arrays["transform"],
            bool(np.asarray(arrays["proximity"]).reshape(-1)[0]),
        )


def _whitening(X: NDArray[np.float64], n_pca: int | float | None) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Centre ``(dim,)`` and whitening map ``(dim, r)`` of the PCA kept by ``n_pca`` (identity for None).

    Components with a negligible variance are dropped; a constant feature
    keeps one axis at unit scale.
    """
    from sklearn.decomposition import PCA

    dim = X.shape[1]
    if isinstance(n_pca, (int, np.integer)) and not isinstance(n_pca, bool):
        n_pca = int(min(n_pca, dim, X.shape[0]))
    if n_pca is None:
        return np.zeros(dim), np.eye(dim)
    pca = PCA(n_components=n_pca if not isinstance(n_pca, float) or n_pca < 1 else None, svd_solver="full").fit(X)
    keep = pca.explained_variance_ > 1e-12 * max(pca.explained_variance_[0], 1e-300)
    comps = pca.components_[keep]
    var = pca.explained_variance_[keep]
    if comps.shape[0] == 0:  # constant feature: keep one axis, unit scale
        comps, var = np.eye(dim)[:1], np.ones(1)
    center = np.asarray(pca.mean_, float)
    transform: NDArray[np.float64] = comps.T / np.sqrt(var)
    return center, transform


def _padded(
    fits: list[tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]], r: int
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Per-configuration mixtures as arrays padded to the largest: zero weights, unit covariances."""
    n_configs = len(fits)
    j = max(f[0].shape[0] for f in fits)
    weights = np.zeros((n_configs, j))
    means = np.zeros((n_configs, j, r))
    covs = np.tile(np.eye(r), (n_configs, j, 1, 1))
    for k, (w, m, c) in enumerate(fits):
        weights[k, : w.shape[0]] = w
        means[k, : w.shape[0]] = m
        covs[k, : w.shape[0]] = c
    return weights, means, covs


def _bic_mixture(
    rows: NDArray[np.float64], max_components: int, reg_covar: float, random_state: int
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Weights (J,), means (J, r), covariances (J, r, r) of the BIC-best full-covariance GMM."""
    from sklearn.mixture import GaussianMixture

    n = rows.shape[0]
    fits = [
        GaussianMixture(
            j,
            covariance_type="full",
            reg_covar=max(reg_covar, 1e-6),
            random_state=random_state,
            n_init=1,
            max_iter=200,
        ).fit(rows)
        for j in range(1, max(1, min(int(max_components), n // 10)) + 1)
    ]
    best = min(fits, key=lambda gm: gm.bic(rows))  # the first of equal BICs, as a strict "<" scan
    return (np.asarray(best.weights_, float), np.asarray(best.means_, float), np.asarray(best.covariances_, float))
