"""Smoothed histogram likelihoods of scalar features, one per parent configuration."""

from __future__ import annotations

import bisect
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..validation import ValidationError, check_array, check_positive
from ._likelihood_base import _LOG_2PI, FitData, Likelihood

__all__ = ["HistogramLikelihood"]


# --------------------------------------------------------------------------- histograms
class HistogramLikelihood(Likelihood):
    """A smoothed histogram density per parent configuration of a scalar feature.

    For features whose states are *defined* by thresholds on the feature
    (the phase of Santos et al. §IV-A comes from distance thresholds), a
    Gaussian per state cannot represent the sharp boundaries; a histogram
    can.  Bins are equal-frequency bins of all training samples (so they
    are fine where data are dense and a threshold falls within a narrow
    bin); each configuration's counts get a Dirichlet pseudo count per bin;
    a small weight ``tail`` on a broad Gaussian (pooled mean, 3x the pooled
    standard deviation) keeps the density positive and proper on the whole
    line, outside the training range too.

    Parameters
    ----------
    name : str
        Evidence name, used in messages.
    parents : sequence of str
        Discrete parent variables; configuration ``k`` is their C-order index.
    edges : ndarray, shape (nb + 1,)
        Strictly increasing bin edges.
    densities : ndarray, shape (K, nb)
        Histogram density per configuration (integrating to 1 over the bins).
    tail : float
        Weight of the broad Gaussian, in [0, 1).
    tail_loc, tail_scale : float
        Its mean and standard deviation.

    Notes
    -----
    .. math::

        p(x \\mid k) = (1 - \\epsilon)\\, \\frac{n_{kb} + \\alpha}{(N_k + \\alpha n_b)\\, w_b}
        \\big|_{x \\in \\text{bin } b} + \\epsilon\\, \\mathcal N(x; m, s^2)

    Examples
    --------
    Phases defined by distance thresholds (0.6 m and 0.1 m):

    >>> import numpy as np
    >>> from cogskills.interpretation import HistogramLikelihood
    >>> d = np.random.default_rng(0).uniform(0.0, 1.5, 3000)
    >>> phase = np.where(d > 0.6, 0, np.where(d > 0.1, 1, 2))
    >>> h = HistogramLikelihood.fit("distance", ("phase",), 3, d[:, None], phase)
    >>> h.log_pdf(np.array([[1.0], [0.3], [0.05]])).argmax(axis=1)
    array([0, 1, 2])
    """

    kind = "histogram"
    #: ``tail`` holds (tail, tail_loc, tail_scale)
    array_fields = ("edges", "densities", "tail")

    def __init__(
        self,
        name: str,
        parents: Sequence[str],
        edges: NDArray[np.float64],
        densities: NDArray[np.float64],
        tail: float,
        tail_loc: float,
        tail_scale: float,
    ) -> None:
        self.name = str(name)
        self.parents = tuple(parents)
        self.edges = check_array(f"edges of {name}", edges, ndim=1)
        if self.edges.shape[0] < 2 or np.any(np.diff(self.edges) <= 0):
            raise ValidationError(f"edges of {name} must be at least 2 strictly increasing values")
        nb = self.edges.shape[0] - 1
        self.densities = check_array(f"densities of {name}", densities, ndim=2)
        if self.densities.shape[1] != nb:
            raise ValidationError(
                f"Expected densities of {name} with {nb} columns (one per bin), got {self.densities.shape[1]}"
            )
        mass = self.densities @ np.diff(self.edges)
        if np.any(self.densities < 0) or not np.allclose(mass, 1.0, atol=1e-8):
            raise ValidationError(f"densities of {name} must be non-negative and integrate to 1")
        if not 0.0 <= float(tail) < 1.0:
            raise ValidationError(f"Expected tail of {name} in [0, 1), got {tail}")
        check_positive(f"tail_scale of {name}", tail_scale)
        self.tail, self.tail_loc, self.tail_scale = float(tail), float(tail_loc), float(tail_scale)
        # log of the bin part, with a column for "outside the bins" (index nb)
        with np.errstate(divide="ignore"):
            self._log_bins = (
                np.log1p(-self.tail) + np.log(np.hstack([self.densities, np.zeros((self.densities.shape[0], 1))])).T
            )  # (nb + 1, K)
        self._edges_list = self.edges.tolist()
        self._log_tail_norm = math.log(self.tail) - math.log(self.tail_scale) - 0.5 * _LOG_2PI if self.tail > 0 else 0.0

    @property
    def dim(self) -> int:
        """Dimension of the evidence vector (1)."""
        return 1

    @property
    def n_configs(self) -> int:
        """Number ``K`` of parent configurations."""
        return int(self.densities.shape[0])

    @classmethod
    def _fit(
        cls, data: FitData, *, n_bins: int = 64, pseudo_count: float = 0.5, tail: float = 1e-3
    ) -> HistogramLikelihood:
        """Equal-frequency bins of all samples; smoothed counts per configuration.

        ``reg_covar`` is added to the variance of the broad tail Gaussian; a
        configuration with fewer than ``min_samples`` samples uses the
        histogram of all samples.

        Parameters
        ----------
        data : FitData
            The checked samples, shape (N, 1), and common options.
        n_bins : int, default=64
            Number of bins (fewer when samples repeat).
        pseudo_count : float, default=0.5
            Dirichlet pseudo count per bin and configuration.
        tail : float, default=1e-3
            Weight of the broad Gaussian.
        """
        X, config, n_configs, name = data.X, data.config, data.n_configs, data.name
        if X.shape[1] != 1:
            raise ValidationError(
                f"a histogram likelihood needs a scalar feature; {name} has {X.shape[1]} columns "
                f"(use the 'mixture' or 'gaussian' kind)"
            )
        check_positive("n_bins", n_bins)
        check_positive("pseudo_count", pseudo_count)
        x = X[:, 0]
        edges = np.unique(np.quantile(x, np.linspace(0.0, 1.0, int(n_bins) + 1)))
        if edges.shape[0] < 2:  # a constant feature
            edges = np.array([x[0] - 0.5, x[0] + 0.5])
        width = np.diff(edges)
        # widen the outer bins by half a typical width so training extremes are inside
        pad = float(np.median(width))
        edges = edges.copy()
        edges[0] -= pad
        edges[-1] += pad
        width = np.diff(edges)
        nb = width.shape[0]
        b = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, nb - 1)
        dens = np.empty((n_configs, nb))
        pooled = []
        all_counts = np.bincount(b, minlength=nb).astype(float)
        for k in range(n_configs):
            sel = config == k
            if sel.sum() < data.min_rows:
                counts = all_counts
                pooled.append(data.label(k))
            else:
                counts = np.bincount(b[sel], minlength=nb).astype(float)
            counts = counts + float(pseudo_count)
            dens[k] = counts / counts.sum() / width
        data.warn_pooled(pooled, "histogram")
        scale = 3.0 * float(np.sqrt(x.var() + data.reg_covar + 1e-12))
        return cls(name, data.parents, edges, dens, tail, float(x.mean()), scale)

    def log_pdf(self, X: NDArray[np.float64]) -> NDArray[np.float64]:
        """Log density of each row under each configuration, shape (B, K)."""
        x = X[:, 0]
        nb = self.edges.shape[0] - 1
        b = np.searchsorted(self.edges, x, side="right") - 1
        b = np.where((b < 0) | (b >= nb), nb, b)
        b = np.where(x == self.edges[-1], nb - 1, b)
        lb: NDArray[np.float64] = self._log_bins[b]  # (B, K)
        if self.tail == 0.0:
            return lb
        u = (x - self.tail_loc) / self.tail_scale
        lt = (np.log(self.tail) - 0.5 * u * u - np.log(self.tail_scale) - 0.5 * _LOG_2PI)[:, None]
        out: NDArray[np.float64] = np.logaddexp(lb, lt)
        return out

    def log_pdf_frame(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """:meth:`log_pdf` of one checked vector ``x`` (1,), shape (K,): :meth:`log_pdf_one`."""
        return self.log_pdf_one(x[0])

    def log_pdf_one(self, x: float) -> NDArray[np.float64]:
        """:meth:`log_pdf` of one scalar, shape (K,) (the single-query fast path)."""
        x = float(x)
        nb = len(self._edges_list) - 1
        b = bisect.bisect_right(self._edges_list, x) - 1
        if b == nb and x == self._edges_list[-1]:
            b = nb - 1
        elif b < 0 or b >= nb:
            b = nb
        row: NDArray[np.float64] = self._log_bins[b]
        if self.tail == 0.0:
            return row.copy()
        u = (x - self.tail_loc) / self.tail_scale
        out: NDArray[np.float64] = np.logaddexp(row, self._log_tail_norm - 0.5 * u * u)
        return out

    def sample(self, config: NDArray[np.intp], rng: np.random.Generator) -> NDArray[np.float64]:
        """One sample per entry of ``config``, shape (len(config), 1)."""
        n = len(config)
        width = np.diff(self.edges)
        p = self.densities[config] * width
        cdf = np.cumsum(p, axis=1)
        b = np.minimum((rng.random(n)[:, None] > cdf).sum(axis=1), p.shape[1] - 1)
        x = self.edges[b] + rng.random(n) * width[b]
        tail = rng.random(n) < self.tail
        x[tail] = self.tail_loc + self.tail_scale * rng.standard_normal(int(tail.sum()))
        out: NDArray[np.float64] = x[:, None]
        return out

    def to_arrays(self) -> dict[str, NDArray[Any]]:
        """``edges``, ``densities`` and ``tail`` = (tail, tail_loc, tail_scale)."""
        return {
            "edges": self.edges,
            "densities": self.densities,
            "tail": np.array([self.tail, self.tail_loc, self.tail_scale]),
        }

    @classmethod
    def from_arrays(cls, name: str, parents: Sequence[str], arrays: Mapping[str, NDArray[Any]]) -> HistogramLikelihood:
        """Rebuild from the arrays of :meth:`to_arrays`."""
        tail = np.asarray(arrays["tail"], float).reshape(-1)
        if tail.shape[0] < 3:
            raise ValidationError(
                f"Expected the tail array of {name} with 3 elements (tail, loc, scale), got {tail.shape[0]}"
            )
        return cls(name, parents, arrays["edges"], arrays["densities"], float(tail[0]), float(tail[1]), float(tail[2]))
