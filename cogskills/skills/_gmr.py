"""Gaussian mixture regression (Santos et al., eqs. 6-10).

Conditioning a Gaussian mixture on some of its columns: the regression terms
of every component (Cholesky factor of the input block, regression matrix,
conditional covariance) are computed once (:func:`gmr_terms`), so a query is
a few vectorised array operations over all query points and components
(:func:`gmr_apply`).  :func:`gmr_predict` is the one-call form on mixture
parameters given as arrays; :class:`~cogskills.skills.GMMSkill` keeps the
terms.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import linalg

from ..validation import ValidationError, check_array, check_finite

__all__ = ["GMRTerms", "check_gmm_parameters", "check_queries", "gmr_apply", "gmr_predict", "gmr_terms"]

_LOG_2PI = float(np.log(2.0 * np.pi))
#: largest error allowed in a log-weight by the one-input quadratic form
_QUAD_TOL = 1e-11
#: a window that no query falls in
_NO_WINDOW = (0.0, math.inf, -math.inf)
#: log-weight of a zero-prior component on that path: finite, and exp() of it is 0
_DEAD_LOG_WEIGHT = -1e300


@dataclass(frozen=True)
class GMRTerms:
    """Per-component regression terms, computed once from the GMM parameters.

    Shapes use ``K`` components, ``i`` inputs and ``o`` outputs.
    """

    mu_in: NDArray[np.float64]  # (K, i)
    mu_out: NDArray[np.float64]  # (K, o)
    chol_inv: NDArray[np.float64]  # (K, i, i): L_k^{-1}, L_k L_k^T = Sigma_k,in,in
    log_norm: NDArray[np.float64]  # (K,): log phi_k - log sqrt((2 pi)^i |Sigma_in|)
    regress: NDArray[np.float64]  # (K, o, i): A_k = Sigma_out,in Sigma_in,in^{-1}
    offset: NDArray[np.float64]  # (K, o): b_k = mu_out - A_k mu_in
    offset_regress: NDArray[np.float64]  # (2 K, o): [b_k; A_k], one input only
    half_scale: NDArray[np.float64]  # (K,): 1 / (sqrt(2) sigma_k), one input only
    half_scaled_mu: NDArray[np.float64]  # (K, 1): mu_k / (sqrt(2) sigma_k), one input only
    cond_cov: NDArray[np.float64]  # (K, o, o): Sigma_out,out - A Sigma_in,out
    # one input only: log-weights as a quadratic in x' = x - x_ref, valid in a window
    quad: NDArray[np.float64]  # (K, 3): [c0, c1, c2], log_w = c0 + c1 x' + c2 x'^2
    window: tuple[float, float, float]  # (x_ref, x_lo, x_hi); x_lo > x_hi disables it
    offset_regress_ref: NDArray[np.float64]  # (2 K, o): [b_k + A_k x_ref; A_k]


def check_gmm_parameters(
    priors: ArrayLike, means: ArrayLike, covariances: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Validate mixture parameters; return them as float arrays."""
    pri = check_array("priors", priors, ndim=1, min_rows=1)
    k = pri.shape[0]
    mu = check_array("means", means, ndim=2)
    if mu.shape[0] != k:
        raise ValidationError(f"Expected means with {k} rows (one per component), got {mu.shape[0]}")
    n = mu.shape[1]
    if n < 2:
        raise ValidationError(f"Expected means with at least 2 columns (inputs + outputs), got {n}")
    cov = check_array("covariances", covariances, ndim=3)
    if cov.shape != (k, n, n):
        raise ValidationError(f"Expected covariances with shape ({k}, {n}, {n}), got {cov.shape}")
    if np.any(pri < 0) or not np.isclose(pri.sum(), 1.0, rtol=0, atol=1e-6):
        raise ValidationError(
            f"priors must be non-negative and sum to 1, got sum {pri.sum():.6g} "
            f"(normalise them with priors / priors.sum())"
        )
    scale = np.maximum(np.abs(cov).max(axis=(1, 2)), 1e-300)
    asym = np.abs(cov - np.swapaxes(cov, 1, 2)).max(axis=(1, 2))
    bad = np.flatnonzero(asym > 1e-8 * scale)
    if bad.size:
        raise ValidationError(
            f"covariances[{bad[0]}] is not symmetric (max |C - C.T| = {asym[bad[0]]:.3g}); pass (C + C.T) / 2"
        )
    eig_min = np.linalg.eigvalsh(0.5 * (cov + np.swapaxes(cov, 1, 2))).min(axis=1)
    bad = np.flatnonzero(eig_min < -1e-10 * scale)
    if bad.size:
        raise ValidationError(
            f"covariances[{bad[0]}] is not positive semi-definite (smallest eigenvalue "
            f"{eig_min[bad[0]]:.3g}); pass a valid covariance matrix"
        )
    return pri / pri.sum(), mu, cov


def check_indices(
    in_idx: Sequence[int], out_idx: Sequence[int], n_features: int
) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    ii = np.asarray(in_idx, dtype=np.intp).reshape(-1)
    oo = np.asarray(out_idx, dtype=np.intp).reshape(-1)
    for name, idx in (("in_idx", ii), ("out_idx", oo)):
        if idx.size == 0:
            raise ValidationError(f"{name} is empty; give at least one column index")
        if np.any(idx < 0) or np.any(idx >= n_features):
            raise ValidationError(
                f"{name} {idx.tolist()} has indices outside 0..{n_features - 1} (the GMM has {n_features} columns)"
            )
        if np.unique(idx).size != idx.size:
            raise ValidationError(f"{name} {idx.tolist()} repeats a column; list each once")
    if np.intersect1d(ii, oo).size:
        raise ValidationError(
            f"in_idx {ii.tolist()} and out_idx {oo.tolist()} share columns "
            f"{np.intersect1d(ii, oo).tolist()}; a column is either input or output"
        )
    return ii, oo


def gmr_terms(
    priors: NDArray[np.float64],
    means: NDArray[np.float64],
    covariances: NDArray[np.float64],
    in_idx: NDArray[np.intp],
    out_idx: NDArray[np.intp],
    reg_covar: float = 0.0,
) -> GMRTerms:
    """Condition every component once (Cholesky + triangular solves, no inverse).

    A singular input block is regularised by adding ``reg_covar`` (or
    ``1e-6`` when that is 0, scikit-learn's default) to its diagonal, with a
    warning; if it is still not positive definite a :class:`ValidationError`
    is raised.
    """
    k = priors.shape[0]
    n_in, n_out = in_idx.size, out_idx.size
    s_ii = covariances[:, in_idx[:, None], in_idx[None, :]]  # (K, i, i)
    s_oi = covariances[:, out_idx[:, None], in_idx[None, :]]  # (K, o, i)
    s_oo = covariances[:, out_idx[:, None], out_idx[None, :]]  # (K, o, o)
    chol_inv = np.empty((k, n_in, n_in))
    regress = np.empty((k, n_out, n_in))
    log_det = np.empty(k)
    eye = np.eye(n_in)
    for c in range(k):
        block = s_ii[c]
        try:
            low = linalg.cholesky(block, lower=True)
        except linalg.LinAlgError:
            jitter = reg_covar if reg_covar > 0 else 1e-6
            warnings.warn(
                f"the input block of covariances[{c}] is singular; adding {jitter:.3g} "
                f"to its diagonal (raise reg_covar or use fewer components)",
                RuntimeWarning,
                stacklevel=3,
            )
            try:
                low = linalg.cholesky(block + jitter * eye, lower=True)
            except linalg.LinAlgError:  # pragma: no cover - PSD was checked before
                raise ValidationError(
                    f"the input block of covariances[{c}] is singular even after "
                    f"regularisation; check the inputs vary in the data or raise reg_covar"
                ) from None
        chol_inv[c] = linalg.solve_triangular(low, eye, lower=True)
        log_det[c] = 2.0 * np.log(np.diag(low)).sum()
        # A = S_oi S_ii^{-1}  <=>  S_ii A^T = S_io, solved with the Cholesky factor
        regress[c] = linalg.cho_solve((low, True), s_oi[c].T).T
    cond = s_oo - regress @ np.swapaxes(s_oi, 1, 2)
    cond = 0.5 * (cond + np.swapaxes(cond, 1, 2))
    with np.errstate(divide="ignore"):
        log_pri = np.log(priors)
    log_norm = log_pri - 0.5 * (n_in * _LOG_2PI + log_det)
    offset = means[:, out_idx] - np.einsum("koi,ki->ko", regress, means[:, in_idx])
    half = chol_inv[:, 0, 0] / np.sqrt(2.0)
    if n_in == 1:
        quad, window, offset_regress_ref = _quadratic_form(
            means[:, in_idx[0]], half, log_norm, offset, regress[:, :, 0]
        )
    else:
        quad, window, offset_regress_ref = np.empty((0, 3)), _NO_WINDOW, np.empty((0, n_out))
    terms = GMRTerms(
        mu_in=np.ascontiguousarray(means[:, in_idx]),
        mu_out=np.ascontiguousarray(means[:, out_idx]),
        chol_inv=chol_inv,
        log_norm=log_norm,
        regress=regress,
        offset=offset,
        offset_regress=np.vstack([offset, regress[:, :, 0]]) if n_in == 1 else np.empty((0, n_out)),
        half_scale=half,
        half_scaled_mu=(half * means[:, in_idx[0]])[:, None],
        cond_cov=cond,
        quad=quad,
        window=window,
        offset_regress_ref=offset_regress_ref,
    )
    for arr in terms.__dict__.values():
        if isinstance(arr, np.ndarray):
            arr.setflags(write=False)
    return terms


def _quadratic_form(
    mu: NDArray[np.float64],
    half: NDArray[np.float64],
    log_norm: NDArray[np.float64],
    offset: NDArray[np.float64],
    slope: NDArray[np.float64],
) -> tuple[NDArray[np.float64], tuple[float, float, float], NDArray[np.float64]]:
    r"""One input: the log-weights as one small matrix product, and where it is exact enough.

    With :math:`a_k = 1 / (\sqrt 2 \sigma_k)`,
    :math:`\ell_k = \log \phi_k - \tfrac12 \log(2 \pi \sigma_k^2)`,
    :math:`x' = x - x_{ref}` and :math:`\mu'_k = \mu_k - x_{ref}`
    (:math:`x_{ref}` the middle of the component means),

    .. math::

        \log w_k = \ell_k - a_k^2 (x' - \mu'_k)^2
                  = (\ell_k - a_k^2 \mu_k'^2) + 2 a_k^2 \mu'_k x' - a_k^2 x'^2,

    so the ``(K, m)`` log-weights are ``quad (K, 3) @ [1; x'; x'^2] (3, m)``.
    Expanding the square trades the cancellation-free form for one product.
    Rounding the coefficients, :math:`x'`, :math:`x'^2` and the three-term
    dot product errs by about
    :math:`9 \epsilon (|\ell_k| + a_k^2 (|\mu'_k| + |x'|)^2)` at most; the
    window ``|x'| <= B`` is the largest in which
    :math:`16 \epsilon (\ldots)` stays below ``_QUAD_TOL`` for every
    component, so a weight is off by a relative ``1e-11`` at most.  Queries
    outside the window (and mixtures too narrow for any window) take the
    cancellation-free path.  Components with a zero prior get the constant
    log-weight ``-1e300`` (zero weight, as :math:`\ell_k = -\infty` gives on
    the other path) and are left out of the bound.
    """
    x_ref = 0.5 * (float(mu.min()) + float(mu.max()))
    mu_c = mu - x_ref
    live = np.isfinite(log_norm)
    with np.errstate(over="ignore", invalid="ignore"):  # such mixtures get no window
        a2 = half * half
        quad = np.column_stack([log_norm - a2 * mu_c * mu_c, 2.0 * a2 * mu_c, -a2])
        budget = _QUAD_TOL / (16.0 * np.finfo(float).eps) - np.abs(log_norm[live])
        reach = np.sqrt(budget / a2[live]) - np.abs(mu_c[live])
    # a zero prior: a finite log-weight whose exp is 0, so no -inf enters the product
    quad[~live, 0] = _DEAD_LOG_WEIGHT
    bound = float(reach.min()) if reach.size else -1.0
    if math.isfinite(bound) and bound > 0.0:
        window = (x_ref, x_ref - bound, x_ref + bound)
    else:
        window = _NO_WINDOW
    offset_regress_ref = np.vstack([offset + slope * x_ref, slope])
    return quad, window, offset_regress_ref


def _log_weights(
    terms: GMRTerms, X: NDArray[np.float64], lo: float, hi: float
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Log-responsibilities ``(K, m)`` shifted to a column maximum of 0, for :func:`gmr_apply`.

    Also returns the one-input query column ``u (m,)`` the mean is linear in
    (centred on the window's reference inside the window) and the matching
    ``[b; A]`` terms ``(2 K, o)``.
    """
    m, n_in = X.shape
    x_ref, x_lo, x_hi = terms.window
    u = X[:, 0]
    if n_in == 1 and x_lo <= lo and hi <= x_hi:
        # inside the window: no overflow is possible and every log-weight of a
        # component with a non-zero prior is finite
        V = np.empty((3, m))
        V[0] = 1.0
        u = np.subtract(X[:, 0], x_ref, out=V[1])  # x' = x - x_ref
        np.multiply(u, u, out=V[2])
        log_w = terms.quad @ V  # (K, m)
        log_w -= log_w.max(axis=0)
        offset_regress = terms.offset_regress_ref
    else:
        with np.errstate(over="ignore"):  # an overflow is caught below as a clear error
            if n_in == 1:  # one input (time or distance): fewest passes
                # -0.5 ((x - mu_k) / sigma_k)^2 + log_norm_k, in place on one (K, m) array
                log_w = np.multiply.outer(terms.half_scale, u)
                log_w -= terms.half_scaled_mu
                log_w *= log_w
                np.subtract(terms.log_norm[:, None], log_w, out=log_w)
            else:
                diff = X[None, :, :] - terms.mu_in[:, None, :]  # (K, m, i)
                zz = diff @ np.swapaxes(terms.chol_inv, 1, 2)  # (K, m, i)
                log_w = terms.log_norm[:, None] - 0.5 * np.einsum("kmi,kmi->km", zz, zz)
        # responsibilities by log-sum-exp: subtract the column maximum before exp
        top = log_w.max(axis=0)  # (m,)
        if not np.all(np.isfinite(top)):
            row = int(np.flatnonzero(~np.isfinite(top))[0])
            raise ValidationError(
                f"X[{row}] = {X[row].tolist()} is so far from every component that all its "
                f"densities underflow; query inside (or near) the range of the training inputs"
            )
        log_w -= top
        offset_regress = terms.offset_regress
    return log_w, u, offset_regress


def gmr_apply(
    terms: GMRTerms, X: NDArray[np.float64], lo: float, hi: float, return_cov: bool
) -> NDArray[np.float64] | tuple[NDArray[np.float64], NDArray[np.float64]]:
    """GMR for finite query points ``X (m, i)``, whose values lie in ``[lo, hi]``.

    Arrays are laid out ``(K, m)`` so the reductions over components run
    along the first axis (vectorised over the query points).  For one input
    inside the window of :func:`_quadratic_form` the log-weights are one
    ``(K, 3) @ (3, m)`` product; elsewhere Mahalanobis distances use the
    differences ``x - mu_k`` whitened by the inverse Cholesky factors (for
    one input, ``x a_k - mu_k a_k`` with ``a_k = 1 / (sqrt(2) sigma_k)``, in
    place).  The mean uses the affine form ``m_k(x) = b_k + A_k x``
    contracted with the responsibilities first, so no ``(m, K, o)`` array is
    built unless covariances are asked for.
    """
    m, n_in = X.shape
    k, n_out = terms.mu_out.shape
    log_w, u, offset_regress = _log_weights(terms, X, lo, hi)
    if n_in == 1:
        # [h; h u] (2K, m) against [b; a] (2K, o): the mean in one matrix product,
        # the responsibilities h normalised on the (K, m) layout where it is cheap
        wx = np.empty((2 * k, m))
        w = np.exp(log_w, out=wx[:k])  # (K, m)
        inv = 1.0 / w.sum(axis=0)  # (m,), the sums are >= 1
        w *= inv
        np.multiply(w, u, out=wx[k:])
        mean = wx.T @ offset_regress
        ht = w.T  # (m, K) normalised responsibilities
    else:
        w = np.exp(log_w, out=log_w)  # (K, m), unnormalised responsibilities
        total = w.sum(axis=0)  # (m,), >= 1
        wt = w.T
        ha = (wt @ terms.regress.reshape(k, n_out * n_in)).reshape(m, n_out, n_in)
        mean = wt @ terms.offset + (ha @ X[:, :, None])[:, :, 0]
        mean /= total[:, None]
    if not return_cov:
        return mean
    if n_in != 1:
        ht = (w / total).T  # (m, K) normalised responsibilities
    # conditional means of every component, centred on the mixture mean
    dev = (X @ terms.regress.reshape(k * n_out, n_in).T).reshape(m, k, n_out)
    dev += terms.offset
    dev -= mean[:, None, :]  # (m, K, o)
    # law of total covariance: E[Cov | k] + Cov(E[. | k])
    cov = (ht @ terms.cond_cov.reshape(k, n_out * n_out)).reshape(m, n_out, n_out)
    cov += np.swapaxes(dev * ht[:, :, None], 1, 2) @ dev
    cov += np.swapaxes(cov, 1, 2)
    cov *= 0.5
    return mean, cov


def gmr_predict(
    priors: ArrayLike,
    means: ArrayLike,
    covariances: ArrayLike,
    in_idx: Sequence[int],
    out_idx: Sequence[int],
    X: ArrayLike,
    return_cov: bool = False,
) -> NDArray[np.float64] | tuple[NDArray[np.float64], NDArray[np.float64]]:
    r"""Gaussian mixture regression of ``out_idx`` columns on ``in_idx`` columns.

    For each query point :math:`x` (Santos et al., eqs. 8-9):

    .. math::

        h_k(x) = \frac{\phi_k \mathcal{N}(x; \mu_k^{I}, \Sigma_k^{II})}
                      {\sum_j \phi_j \mathcal{N}(x; \mu_j^{I}, \Sigma_j^{II})}, \quad
        m_k(x) = \mu_k^{O} + \Sigma_k^{OI} (\Sigma_k^{II})^{-1} (x - \mu_k^{I}),

        \hat\mu(x) = \sum_k h_k m_k, \quad
        \hat\Sigma(x) = \sum_k h_k \left(\Sigma_k^{OO} - \Sigma_k^{OI}
            (\Sigma_k^{II})^{-1} \Sigma_k^{IO}
            + (m_k - \hat\mu)(m_k - \hat\mu)^T\right).

    :math:`\hat\Sigma` is the covariance of the conditional mixture (law of
    total covariance), i.e. the moment-matched Gaussian of eq. 10.

    Parameters
    ----------
    priors : array-like, shape (K,)
        Mixing weights :math:`\phi_k`, non-negative, summing to 1.
    means : array-like, shape (K, n)
        Component means over all ``n`` columns.
    covariances : array-like, shape (K, n, n)
        Full, symmetric positive semi-definite component covariances.
    in_idx : sequence of int, length i
        Columns conditioned on.
    out_idx : sequence of int, length o
        Columns predicted (disjoint from ``in_idx``).
    X : array-like, shape (m, i)
        Query points; a 1-D array is accepted when ``i == 1``.
    return_cov : bool, default=False
        Also return the conditional covariances.

    Returns
    -------
    mean : ndarray, shape (m, o)
        Conditional means.
    cov : ndarray, shape (m, o, o)
        Conditional covariances (only with ``return_cov=True``).

    Notes
    -----
    Responsibilities are normalised with log-sum-exp, so query points far
    from every component do not underflow to 0/0.  This function re-derives
    the regression terms on each call; :class:`GMMSkill` keeps them.
    """
    pri, mu, cov = check_gmm_parameters(priors, means, covariances)
    ii, oo = check_indices(in_idx, out_idx, mu.shape[1])
    Xq, lo, hi = check_queries(X, ii.size)
    return gmr_apply(gmr_terms(pri, mu, cov, ii, oo), Xq, lo, hi, return_cov)


def check_queries(X: ArrayLike, n_in: int) -> tuple[NDArray[np.float64], float, float]:
    """Query points as a float ``(m, n_in)`` array, with their smallest and largest value.

    The two extremes are the finiteness check (they are finite exactly when
    every value is) and tell :func:`gmr_apply` whether the queries lie in
    the window of the one-input quadratic form.
    """
    arr = check_array("X", X, finite=False)
    if arr.ndim == 1 and n_in == 1:
        arr = arr[:, None]
    if arr.ndim != 2:
        raise ValidationError(f"Expected X with 2 dimensions (m, {n_in}), got shape {arr.shape}")
    if arr.shape[1] != n_in:
        raise ValidationError(f"Expected X with {n_in} columns (one per input), got {arr.shape[1]}")
    if not arr.size:
        return arr, math.inf, -math.inf
    lo, hi = float(arr.min()), float(arr.max())
    if not (math.isfinite(lo) and math.isfinite(hi)):
        check_finite("X", arr)  # raises, naming the first bad index
    return arr, lo, hi
