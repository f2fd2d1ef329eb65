r"""What kind of thing a track is: box, stone, vessel, or an obstacle (a rock or a wall).

:class:`TrackClassifier` is a Gaussian class-conditional classifier over the
range-invariant features of :func:`~cogskills.execution.track_features`
(by default ``"log_extent"``, the logarithms of the measured height and longer
horizontal side), fitted from labelled tracks.  A kind may be a mixture of
labels: the obstacles are fitted as one Gaussian per label (``rock``,
``wall``), weighted by their share of the kind's samples, so that

.. math::

    p(x \mid k) = \sum_{c \in k} w_c \, \mathcal N(x; \mu_c, \Sigma_c), \qquad
    P(k \mid x) \propto \pi_k \, p(x \mid k)

(Bishop, *Pattern Recognition and Machine Learning*, 2006, §4.2; one Gaussian
per label as the interpretation network's continuous evidences, Santos et al.).
A feature missing from a vector (NaN) is marginalised: the Gaussian of the
others is the sub-vector's mean and covariance block.

A track's features change as the robot sees more of it; its history of feature
vectors :math:`x_1 \dots x_m` is fused as

.. math::

    \log P(k \mid x_{1:m}) = \log \pi_k + \frac{1 + \lambda (m - 1)}{m}
    \sum_t \log p(x_t \mid k) + \text{const},

one full vector's weight plus :math:`\lambda` (``history_weight``) for each
further one: consecutive vectors are medians over mostly the same detections,
far from independent, so each new one adds a fraction of one vector's
evidence.  :class:`TrackKindBelief` keeps the sums online per track.

A body partly hidden (behind a rock, or past the edge of the view) measures
smaller than it is: the detector's extent is that of its visible part.  With
``hidden`` set, each component is a mixture of a clear view and a partly hidden
one,

.. math::

    p(x \mid c) = (1 - \varepsilon_c)\, \mathcal N(x; \mu_c, \Sigma_c)
    + \varepsilon_c \prod_d h(x_d; \mu_{c,d}, \sigma_{c,d}, \beta_c),

where a hidden view's log size is the clear one's minus a shrinkage
:math:`w_d \sim \operatorname{Exp}(\beta_c)` per feature (independent; a
visible fraction :math:`e^{-w}`, uniform on (0, 1) for :math:`\beta = 1`), so
that :math:`h` is the density of a Gaussian minus an exponential variable, the
exponentially modified Gaussian (Grushka, *Anal. Chem.* 44, 1972,
doi:10.1021/ac60319a011):

.. math::

    \log h(x; \mu, \sigma, \beta) = \log \beta + \beta (x - \mu)
    + \tfrac12 \beta^2 \sigma^2
    + \log \Phi\!\left(\frac{\mu - x}{\sigma} - \beta \sigma\right).

A view much smaller than the kind is then explained as a hidden one at a cost
linear in the log size, not quadratic: the first views of a box half behind a
wall no longer outweigh, in the history's sum, the clear views that follow.  A
view *larger* than the kind stays as unlikely as the Gaussian says (hiding only
shrinks).  ``"fit"`` learns :math:`\varepsilon_c` and :math:`\beta_c` with the
Gaussian by expectation-maximisation (Dempster, Laird and Rubin, *J. R. Stat.
Soc. B* 39, 1977, doi:10.1111/j.2517-6161.1977.tb01600.x): the E-step gives each
view its responsibility of being clear and, if hidden, its expected shrinkage
(the mean of a normal truncated to :math:`w \ge 0`); the M-step takes
:math:`\varepsilon_c` as the hidden responsibilities' mean, :math:`\beta_c` as
their count over their expected shrinkage, and the Gaussian from the views
weighted by their clear responsibility, the hidden views' own evidence on
:math:`\mu_c, \Sigma_c` left out (a generalised EM step).  This applies to log
sizes: give ``hidden`` with the ``"log_extent"`` feature alone.

:func:`track_confusion` scores predicted kinds against true ones.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import solve_triangular
from scipy.special import log_ndtr
from scipy.stats import norm

from ..validation import ValidationError

__all__ = [
    "OBSTACLE_LABELS",
    "TRACK_KINDS",
    "TrackClassifier",
    "TrackConfusion",
    "TrackKindBelief",
    "track_confusion",
]

#: the kinds a track is classified into
TRACK_KINDS = ("box", "stone", "vessel", "obstacle")
#: labels fitted as components of the kind ``"obstacle"`` by default
OBSTACLE_LABELS = ("rock", "wall")
#: ``to_json``'s format tag
_FORMAT = "cogskills.track_classifier/2"
#: earlier formats :meth:`TrackClassifier.from_json` reads (no hidden views)
_FORMATS = ("cogskills.track_classifier/1", _FORMAT)
_LOG_2PI = math.log(2.0 * math.pi)
#: the shrinkage rate's bounds in EM (a rate of a log size: 1e-3 shrinks by e^1000, 1e4 not at all)
_RATE_MIN, _RATE_MAX = 1e-3, 1e4


def _check_names(field: str, value: object, example: str) -> tuple[str, ...]:
    if isinstance(value, str) or not isinstance(value, Iterable):
        raise ValidationError(f"{field} must be a sequence of names, e.g. {example}, got {value!r}")
    out = tuple(value)
    if not out or not all(isinstance(v, str) and v for v in out) or len(set(out)) != len(out):
        raise ValidationError(f"{field} must be distinct non-empty names, e.g. {example}, got {value!r}")
    return out


def _check_number(field: str, value: object, low: float, high: float, example: str, *, open_low: bool) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValidationError(f"{field} must be a number, e.g. {example}, got {value!r}")
    v = float(value)
    if not (low < v if open_low else low <= v) or not v <= high:
        interval = f"{'(' if open_low else '['}{low}, {high}]"
        raise ValidationError(f"{field} must be in {interval}, e.g. {example}, got {value!r}")
    return v


class TrackClassifier:
    """Gaussian class-conditional classifier of tracks by kind (see the module docstring).

    Parameters
    ----------
    features : sequence of str, default ("log_extent",)
        The :func:`~cogskills.execution.track_features` entries a feature vector
        concatenates, in order.
    kinds : sequence of str, default :data:`TRACK_KINDS`
        The kinds of the posterior.
    groups : mapping of str to str, optional
        Labels fitted as components of a kind (label -> kind); by default each of
        :data:`OBSTACLE_LABELS` -> ``"obstacle"``.  Any other label must be a kind.
    priors : mapping of str to float, optional
        Prior :math:`\\pi_k` per kind (normalised); uniform when None.
    reg : float, default 1e-4
        Added to each covariance's diagonal (the features' units squared): keeps a
        component of few or identical samples proper.
    history_weight : float, default 1/15
        The evidence each further vector of a history adds, as a fraction of one vector
        (:math:`\\lambda`; one per ``TrackerConfig.extent_window`` of 15 extents).
    hidden : float or "fit", default 0.0
        The probability :math:`\\varepsilon_c` that a view is of a partly hidden body
        (module docstring): one for every component, or ``"fit"`` to learn each
        component's by EM; 0 gives plain Gaussians.
    hidden_rate : float or "fit", default "fit"
        The rate :math:`\\beta_c` of a hidden view's shrinkage in log size (1: a visible
        fraction uniform on (0, 1)), or ``"fit"`` to learn each component's by EM.
    max_iter : int, default 50
        EM iterations at most (with ``hidden`` > 0 or ``"fit"``: the Gaussians are then
        fitted to the views weighted by their clear responsibility).
    tol : float, default 1e-6
        EM stops once a component's mean log-likelihood per view rises by less.

    Attributes
    ----------
    labels_ : tuple of str
        The fitted components' labels.
    kind_of_ : tuple of str
        Each component's kind.
    means_ : ndarray, shape (c, d)
    covariances_ : ndarray, shape (c, d, d)
    weights_ : ndarray, shape (c,)
        Each component's share of its kind's samples.
    counts_ : ndarray, shape (c,)
        Samples per component.
    hidden_ : ndarray, shape (c,)
        Each component's probability of a partly hidden view :math:`\\varepsilon_c`.
    hidden_rate_ : ndarray, shape (c,)
        Each component's shrinkage rate :math:`\\beta_c` (1 where ``hidden_`` is 0).
    n_iter_ : ndarray, shape (c,) of int
        EM iterations each component took (0: plain Gaussian).
    sizes_ : tuple of int
        Size of each named feature (their sum is d).

    Examples
    --------
    >>> import numpy as np
    >>> from cogskills.execution import TrackClassifier
    >>> rng = np.random.default_rng(0)
    >>> x = np.vstack([rng.normal(m, 0.1, (50, 2)) for m in ([-2.5, -1.8], [-3.6, -2.6], [-1.7, -2.8], [-1.0, -0.3])])
    >>> y = ["box"] * 50 + ["stone"] * 50 + ["vessel"] * 50 + ["wall"] * 50
    >>> clf = TrackClassifier().fit(x, y)
    >>> post = clf.posterior(np.array([-2.5, -1.8]))
    >>> max(post, key=post.get), round(post["box"], 3)
    ('box', 1.0)
    """

    def __init__(
        self,
        *,
        features: Sequence[str] = ("log_extent",),
        kinds: Sequence[str] = TRACK_KINDS,
        groups: Mapping[str, str] | None = None,
        priors: Mapping[str, float] | None = None,
        reg: float = 1e-4,
        history_weight: float = 1.0 / 15.0,
        hidden: float | str = 0.0,
        hidden_rate: float | str = "fit",
        max_iter: int = 50,
        tol: float = 1e-6,
    ) -> None:
        self.features = _check_names("features", features, "('log_extent',)")
        self.kinds = _check_names("kinds", kinds, str(TRACK_KINDS))
        g = {lab: "obstacle" for lab in OBSTACLE_LABELS} if groups is None else dict(groups)
        for lab, kind in g.items():
            if not isinstance(lab, str) or kind not in self.kinds:
                raise ValidationError(
                    f"groups must map label names to one of the kinds {self.kinds}, got {lab!r}: {kind!r}"
                )
        self.groups = {lab: kind for lab, kind in g.items() if lab not in self.kinds}
        if priors is None:
            pri = np.full(len(self.kinds), 1.0 / len(self.kinds))
        else:
            if not isinstance(priors, Mapping) or set(priors) != set(self.kinds):
                raise ValidationError(f"priors must give every kind {self.kinds} a probability, got {priors!r}")
            pri = np.array([float(priors[k]) for k in self.kinds])
            if not np.all(np.isfinite(pri)) or np.any(pri <= 0):
                raise ValidationError(f"priors must be positive and finite, got {priors!r}")
            pri = pri / pri.sum()
        self.priors = {k: float(p) for k, p in zip(self.kinds, pri)}
        self.reg = _check_number("reg", reg, 0.0, math.inf, "1e-4", open_low=True)
        self.history_weight = _check_number(
            "history_weight", history_weight, 0.0, 1.0, "1/15 (a vector's evidence per 15 extents)", open_low=False
        )
        if isinstance(hidden, str):
            if hidden != "fit":
                raise ValidationError(f'hidden must be a probability in [0, 1) or "fit", got {hidden!r}')
            self.hidden: float | str = "fit"
        else:
            h = _check_number("hidden", hidden, 0.0, 1.0, '0.1, or "fit"', open_low=False)
            if h >= 1.0:
                raise ValidationError(f'hidden must be a probability in [0, 1) or "fit", got {hidden!r}')
            self.hidden = h
        if isinstance(hidden_rate, str):
            if hidden_rate != "fit":
                raise ValidationError(f'hidden_rate must be a positive number or "fit", got {hidden_rate!r}')
            self.hidden_rate: float | str = "fit"
        else:
            self.hidden_rate = _check_number("hidden_rate", hidden_rate, 0.0, math.inf, '1.0, or "fit"', open_low=True)
        if isinstance(max_iter, bool) or not isinstance(max_iter, (int, np.integer)) or max_iter < 1:
            raise ValidationError(f"max_iter must be a positive int, e.g. 50, got {max_iter!r}")
        self.max_iter = int(max_iter)
        self.tol = _check_number("tol", tol, 0.0, math.inf, "1e-6", open_low=True)

    # ------------------------------------------------------------------ features
    def vector(self, features: Mapping[str, Any] | NDArray[np.float64]) -> NDArray[np.float64]:
        """One feature vector (d,) from a :func:`track_features` dict (a missing entry: NaN) or an array."""
        if isinstance(features, Mapping):
            sizes = getattr(self, "sizes_", None)
            parts = []
            for k, name in enumerate(self.features):
                v = features.get(name)
                if v is None:
                    if sizes is None:
                        raise ValidationError(f"features lacks {name!r}; give every entry of {self.features} to fit")
                    parts.append(np.full(sizes[k], np.nan))
                else:
                    parts.append(np.asarray(v, float).reshape(-1))
            x = np.concatenate(parts) if parts else np.zeros(0)
        else:
            x = np.asarray(features, float).reshape(-1)
        d = getattr(self, "dim_", None)
        if d is not None and x.shape != (d,):
            raise ValidationError(f"features must be a vector of {d} values ({self.features}), got shape {x.shape}")
        return x

    def _matrix(self, features: Any, field: str = "features") -> NDArray[np.float64]:
        """Feature vectors (n, d) from an array ((d,) or (n, d)), a feature dict or a sequence of them."""
        if isinstance(features, Mapping):
            return self.vector(features)[None, :]
        if isinstance(features, (list, tuple)) and features and all(isinstance(f, Mapping) for f in features):
            rows = [self.vector(f) for f in features]
            if len({r.shape for r in rows}) != 1:
                raise ValidationError(f"{field}: every feature dict must give vectors of one size")
            return np.vstack(rows)
        x = np.asarray(features, float)
        if x.ndim == 1:
            x = x[None, :]
        if x.ndim != 2 or x.shape[0] == 0:
            raise ValidationError(f"{field} must be a (d,) or (n, d) array or feature dicts, got shape {x.shape}")
        return x

    # ------------------------------------------------------------------ fitting
    def fit(self, features: Any, labels: Sequence[str], *, sizes: Sequence[int] | None = None) -> TrackClassifier:
        """Fit one Gaussian per label.

        Parameters
        ----------
        features : ndarray (n, d) or sequence of dict
            Feature vectors, or :func:`track_features` dicts (every named entry present).
        labels : sequence of str, length n
            Each vector's label: a kind, or a label of ``groups``.  Every kind needs at
            least two vectors with finite features.
        sizes : sequence of int, optional
            Size of each named feature within an array's columns; read from the dicts, and
            for an array the columns split evenly over the features when None.

        Returns
        -------
        self
        """
        for attr in ("sizes_", "dim_", "_marginal_cache", "_members"):
            self.__dict__.pop(attr, None)
        if isinstance(features, (list, tuple)) and features and isinstance(features[0], Mapping):
            first = features[0]
            if any(first.get(n) is None for n in self.features):
                raise ValidationError(f"features lacks one of {self.features}; every named entry is needed to fit")
            self.sizes_ = tuple(int(np.asarray(first[n]).size) for n in self.features)
        elif sizes is not None:
            sz = tuple(sizes)
            if len(sz) != len(self.features) or not all(isinstance(v, (int, np.integer)) and v >= 1 for v in sz):
                raise ValidationError(f"sizes must give each of {self.features} a positive int size, got {sizes!r}")
            self.sizes_ = tuple(int(v) for v in sz)
        x = self._matrix(features)
        y = [str(v) for v in labels]
        if len(y) != len(x):
            raise ValidationError(f"labels must have one label per feature vector ({len(x)}), got {len(y)}")
        unknown = sorted({v for v in y if v not in self.kinds and v not in self.groups})
        if unknown:
            raise ValidationError(
                f"labels {unknown} are neither kinds {self.kinds} nor groups' labels {tuple(self.groups)}"
            )
        keep = np.all(np.isfinite(x), axis=1)
        x, y = x[keep], [v for v, k in zip(y, keep) if k]
        comps = sorted(set(y), key=lambda v: (self.kinds.index(self.groups.get(v, v)), v))
        kind_of = tuple(self.groups.get(v, v) for v in comps)
        missing = [k for k in self.kinds if k not in kind_of]
        if missing:
            raise ValidationError(f"labels have no finite feature vector of the kinds {missing}; record some")
        d = x.shape[1]
        ya = np.array(y)
        means, covs, counts, shares, rates, iters = [], [], [], [], [], []
        for lab in comps:
            xs = x[ya == lab]
            if len(xs) < 2:
                raise ValidationError(f"labels: {lab!r} has {len(xs)} finite feature vector; give it at least 2")
            mu = xs.mean(axis=0)
            cov = np.cov(xs.T, bias=False).reshape(d, d) + self.reg * np.eye(d)
            eps, rate, n_iter = 0.0, 1.0, 0
            if self.hidden != 0.0:
                mu, cov, eps, rate, n_iter = _fit_hidden(
                    xs, mu, cov, self.hidden, self.hidden_rate, self.reg, self.max_iter, self.tol
                )
            means.append(mu)
            covs.append(cov)
            counts.append(len(xs))
            shares.append(float(eps))
            rates.append(float(rate))
            iters.append(n_iter)
        self.labels_, self.kind_of_ = tuple(comps), kind_of
        self.means_, self.covariances_ = np.array(means), np.array(covs)
        self.hidden_, self.hidden_rate_ = np.array(shares), np.array(rates)
        self.n_iter_ = np.array(iters, dtype=np.int64)
        self.counts_ = np.array(counts, dtype=np.int64)
        per_kind = {k: sum(c for c, kk in zip(counts, kind_of) if kk == k) for k in self.kinds}
        self.weights_ = np.array([c / per_kind[k] for c, k in zip(counts, kind_of)])
        self.dim_ = d
        if hasattr(self, "sizes_") and sum(self.sizes_) != d:
            raise ValidationError(f"sizes {self.sizes_} must add up to the features' {d} columns")
        if not hasattr(self, "sizes_"):
            if d % len(self.features):
                raise ValidationError(
                    f"features: {d} columns do not split over {self.features}; fit from feature dicts"
                )
            self.sizes_ = (d // len(self.features),) * len(self.features)
        return self

    def _check_fitted(self) -> None:
        if not hasattr(self, "means_"):
            raise ValidationError("TrackClassifier is not fitted; call fit(features, labels) or from_json first")

    # ------------------------------------------------------------------ inference
    def kind_log_likelihoods(self, features: Any) -> NDArray[np.float64]:
        """:math:`\\log p(x \\mid k)` per kind, shape (n, K) (a single vector: (1, K)).

        NaN features are marginalised; a vector with none finite gives zeros (no evidence).
        O(n c d²), and O(c d³) the first time a pattern of missing features is met (c components,
        d features: its marginals are factored once and kept).
        """
        self._check_fitted()
        x = self._matrix(features)
        if x.shape[1] != self.dim_:
            raise ValidationError(f"features must have {self.dim_} columns ({self.features}), got {x.shape[1]}")
        out = np.zeros((len(x), len(self.kinds)))
        members = self._kind_members()
        finite = np.isfinite(x)
        patterns = {tuple(m) for m in finite.tolist()}
        for pat in patterns:  # the rows missing the same features share one marginal per component
            m = np.array(pat, bool)
            if not m.any():
                continue
            rows = np.all(finite == m, axis=1)
            const, mu, inv_chol, sd = self._marginals(pat, m)
            xm = x[np.ix_(rows, m)]
            # z = L^-1 (x - mu) for every component at once: (c, d_m, r)
            z = inv_chol @ (xm[None, :, :] - mu[:, None, :]).transpose(0, 2, 1)
            comp = (const[:, None] - 0.5 * np.einsum("cdr,cdr->cr", z, z)).T  # (r, c)
            if np.any(self.hidden_ > 0):  # each component a clear view or a partly hidden one
                with np.errstate(divide="ignore"):
                    log_eps, log_clear = np.log(self.hidden_), np.log1p(-self.hidden_)
                rate = self.hidden_rate_[None, :, None]
                hid = np.log(self.weights_) + log_eps + _log_hidden(xm[:, None, :], mu[None], sd[None], rate)
                comp = np.logaddexp(comp + log_clear, hid)
            # every kind's components side by side, a kind with fewer padded by -inf (exp 0: adds
            # nothing to its sum), so one log-sum-exp over the last axis gives every kind's mixture
            padded = np.concatenate([comp, np.full((len(comp), 1), -np.inf)], axis=1)[:, members]  # (r, K, c_max)
            top = padded.max(axis=2, keepdims=True)  # finite: every kind has a component
            out[rows] = (top + np.log(np.exp(padded - top).sum(axis=2, keepdims=True)))[:, :, 0]
        return out

    def _kind_members(self) -> NDArray[np.intp]:
        """Per kind its components' indices ``(K, c_max)``, padded with ``c`` (no component)."""
        members = self.__dict__.get("_members")
        if members is None:
            c = len(self.kind_of_)
            per = [[j for j, kk in enumerate(self.kind_of_) if kk == k] for k in self.kinds]
            width = max(len(v) for v in per)
            members = np.array([v + [c] * (width - len(v)) for v in per], dtype=np.intp)
            self.__dict__["_members"] = members
        return members

    def _marginals(
        self, pattern: tuple[bool, ...], m: NDArray[np.bool_]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """The components' marginals over the features ``m`` present (the pattern's key), stacked:
        per component the constant :math:`\\log w - \\tfrac12 \\log\\lvert 2\\pi\\Sigma\\rvert` (c,),
        the mean (c, d_m), the inverse of the covariance's Cholesky factor (c, d_m, d_m) and the
        standard deviations (c, d_m).  Factored once per pattern (O(c d³)) and kept."""
        cache: dict[tuple[bool, ...], tuple[Any, Any, Any, Any]] = self.__dict__.setdefault("_marginal_cache", {})
        out = cache.get(pattern)
        if out is None:
            d, consts, invs = int(m.sum()), [], []
            for w, cov in zip(self.weights_, self.covariances_):
                chol = np.linalg.cholesky(cov[np.ix_(m, m)])
                consts.append(math.log(w) - np.log(np.diag(chol)).sum() - 0.5 * d * _LOG_2PI)
                invs.append(solve_triangular(chol, np.eye(d), lower=True))
            sd = np.sqrt(np.diagonal(np.asarray(self.covariances_), axis1=1, axis2=2))[:, m]
            out = (np.array(consts), np.asarray(self.means_)[:, m], np.stack(invs), sd)
            cache[pattern] = out
        return out

    def history_log_likelihood(self, features: Any) -> NDArray[np.float64]:
        """The fused :math:`\\log p(x_{1:m} \\mid k)` (K,) of a history of m vectors (module docstring)."""
        ll = self.kind_log_likelihoods(features)
        return _fuse(ll.sum(axis=0), len(ll), self.history_weight)

    def posterior_from_log_likelihood(self, log_lik: NDArray[np.float64]) -> dict[str, float]:
        """:math:`P(k \\mid \\cdot)` from per-kind log-likelihoods (K,) and the priors."""
        lp = np.log([self.priors[k] for k in self.kinds]) + np.asarray(log_lik, float)
        lp = lp - lp.max()
        p = np.exp(lp)
        p /= p.sum()
        return {k: float(v) for k, v in zip(self.kinds, p)}

    def posterior(self, features: Any) -> dict[str, float]:
        """The kind posterior of one feature vector (a dict or (d,) array) or of a history ((m, d)
        array or sequence of dicts, fused as in the module docstring)."""
        ll = self.history_log_likelihood(features)  # one vector: a history of one, unweighted
        return self.posterior_from_log_likelihood(ll)

    def predict(self, features: Any) -> str:
        """The most probable kind of :meth:`posterior` (the first kind on a tie)."""
        post = self.posterior(features)
        return max(self.kinds, key=lambda k: post[k])

    # ------------------------------------------------------------------ storage
    def to_json(self) -> dict[str, Any]:
        """The settings and fitted parameters as a JSON-able dict (no pickle)."""
        self._check_fitted()
        return {
            "format": _FORMAT,
            "params": {
                "features": list(self.features),
                "kinds": list(self.kinds),
                "groups": dict(self.groups),
                "priors": dict(self.priors),
                "reg": self.reg,
                "history_weight": self.history_weight,
                "hidden": self.hidden,
                "hidden_rate": self.hidden_rate,
                "max_iter": self.max_iter,
                "tol": self.tol,
            },
            "labels": list(self.labels_),
            "sizes": list(self.sizes_),
            "means": self.means_.tolist(),
            "covariances": self.covariances_.tolist(),
            "counts": self.counts_.tolist(),
            "hidden": self.hidden_.tolist(),
            "hidden_rate": self.hidden_rate_.tolist(),
            "n_iter": self.n_iter_.tolist(),
        }

    @classmethod
    def from_json(cls, record: Mapping[str, Any] | str) -> TrackClassifier:
        """The classifier :meth:`to_json` wrote (a dict, or its JSON text)."""
        rec = json.loads(record) if isinstance(record, str) else record
        if not isinstance(rec, Mapping) or rec.get("format") not in _FORMATS:
            raise ValidationError(f"record must be a TrackClassifier.to_json() dict (format {_FORMAT!r})")
        try:
            clf = cls(**rec["params"])
            labels = [str(v) for v in rec["labels"]]
            means = np.asarray(rec["means"], float)
            covs = np.asarray(rec["covariances"], float)
            counts = np.asarray(rec["counts"], dtype=np.int64)
            sizes = tuple(int(v) for v in rec["sizes"])
            hidden = np.asarray(rec.get("hidden", np.zeros(len(labels))), float)  # format 1: none
            rate = np.asarray(rec.get("hidden_rate", np.ones(len(labels))), float)
            n_iter = np.asarray(rec.get("n_iter", np.zeros(len(labels))), dtype=np.int64)
        except (KeyError, TypeError) as exc:
            raise ValidationError(f"record lacks or mistypes a field of TrackClassifier.to_json(): {exc}") from None
        c = len(labels)
        d = means.shape[1] if means.ndim == 2 else -1
        if means.shape != (c, d) or covs.shape != (c, d, d) or counts.shape != (c,) or sum(sizes) != d:
            raise ValidationError("record: means (c, d), covariances (c, d, d), counts (c,) and sizes must agree")
        if hidden.shape != (c,) or n_iter.shape != (c,) or not np.all((hidden >= 0) & (hidden < 1)):
            raise ValidationError("record: hidden must give each of the c components a probability in [0, 1)")
        if rate.shape != (c,) or not np.all(np.isfinite(rate) & (rate > 0)):
            raise ValidationError("record: hidden_rate must give each of the c components a positive rate")
        kind_of = tuple(clf.groups.get(v, v) for v in labels)
        if any(k not in clf.kinds for k in kind_of) or set(kind_of) != set(clf.kinds):
            raise ValidationError(f"record: labels {labels} must give every kind {clf.kinds} a component")
        for cov in covs:
            try:
                np.linalg.cholesky(cov)
            except np.linalg.LinAlgError:
                raise ValidationError("record: covariances must be symmetric positive definite") from None
        clf.labels_, clf.kind_of_, clf.means_, clf.covariances_, clf.counts_ = (
            tuple(labels),
            kind_of,
            means,
            covs,
            counts,
        )
        clf.hidden_, clf.hidden_rate_, clf.n_iter_ = hidden, rate, n_iter
        per_kind = {k: int(sum(n for n, kk in zip(counts, kind_of) if kk == k)) for k in clf.kinds}
        clf.weights_ = np.array([n / per_kind[k] for n, k in zip(counts, kind_of)], float)
        clf.dim_, clf.sizes_ = d, sizes
        return clf


def _fuse(sums: NDArray[np.float64], m: int, weight: float) -> NDArray[np.float64]:
    """A history's fused log-likelihood from the sums over its m vectors."""
    if m <= 0:
        return np.zeros_like(sums)
    out: NDArray[np.float64] = sums * ((1.0 + weight * (m - 1)) / m)
    return out


class TrackKindBelief:
    """Each track's kind posterior, fused online over its history of feature vectors.

    Parameters
    ----------
    classifier : TrackClassifier
        A fitted classifier.

    Examples
    --------
    >>> # every tick: belief.update(tr.id, track_features(tr, obs)) for each confirmed track,
    >>> # then belief.posterior(tr.id); belief.keep(tr.id for tr in tracker.tracks)
    """

    def __init__(self, classifier: TrackClassifier) -> None:
        if not isinstance(classifier, TrackClassifier):
            raise ValidationError(f"classifier must be a TrackClassifier, got {type(classifier).__name__}")
        classifier._check_fitted()
        self.classifier = classifier
        self._sums: dict[int, tuple[NDArray[np.float64], int]] = {}

    def update(self, track_id: int, features: Mapping[str, Any] | NDArray[np.float64]) -> dict[str, float]:
        """Fold one feature vector of track ``track_id`` in; its posterior.  O(c d²)."""
        ll = self.classifier.kind_log_likelihoods(self.classifier.vector(features)[None, :])[0]
        s, m = self._sums.get(int(track_id), (np.zeros(len(ll)), 0))
        self._sums[int(track_id)] = (s + ll, m + (1 if np.any(ll) else 0))
        return self.posterior(track_id)

    def posterior(self, track_id: int) -> dict[str, float]:
        """The track's kind posterior (the priors for a track never updated)."""
        s, m = self._sums.get(int(track_id), (np.zeros(len(self.classifier.kinds)), 0))
        return self.classifier.posterior_from_log_likelihood(_fuse(s, m, self.classifier.history_weight))

    def keep(self, track_ids: Iterable[int]) -> None:
        """Forget every track not in ``track_ids`` (the tracker's live ones)."""
        live = {int(i) for i in track_ids}
        self._sums = {k: v for k, v in self._sums.items() if k in live}


@dataclass(frozen=True)
class TrackConfusion:
    """Counts of true kind (rows) against predicted kind (columns), and the per-kind rates.

    Attributes
    ----------
    counts : dict of str to dict of str to int
        ``counts[true][predicted]``.
    precision : dict of str to float
        Per predicted kind, the fraction that was right (NaN: never predicted).
    recall : dict of str to float
        Per true kind, the fraction predicted right (NaN: never true).
    accuracy : float
    """

    counts: dict[str, dict[str, int]]
    precision: dict[str, float]
    recall: dict[str, float]
    accuracy: float

    def markdown(self) -> str:
        """The table in Markdown (rows true, columns predicted, then recall; a precision row)."""
        kinds = list(self.counts)
        lines = ["| true \\ predicted | " + " | ".join(kinds) + " | recall |", "| --- |" + " --- |" * (len(kinds) + 1)]
        for t in kinds:
            cells = " | ".join(str(self.counts[t][p]) for p in kinds)
            lines.append(f"| {t} | {cells} | {self.recall[t]:.3f} |")
        lines.append("| precision | " + " | ".join(f"{self.precision[p]:.3f}" for p in kinds) + " | |")
        return "\n".join(lines)


def track_confusion(
    true_labels: Sequence[str], predicted: Sequence[str], kinds: Sequence[str] = TRACK_KINDS
) -> TrackConfusion:
    """The confusion table of ``predicted`` kinds against ``true_labels``.

    Parameters
    ----------
    true_labels, predicted : sequence of str, same length
        Each a kind of ``kinds``.
    kinds : sequence of str, default :data:`TRACK_KINDS`

    Returns
    -------
    TrackConfusion
    """
    ks = _check_names("kinds", kinds, str(TRACK_KINDS))
    t, p = [str(v) for v in true_labels], [str(v) for v in predicted]
    if len(t) != len(p):
        raise ValidationError(f"predicted must have one kind per true label ({len(t)}), got {len(p)}")
    bad = sorted({v for v in (*t, *p) if v not in ks})
    if bad:
        raise ValidationError(
            f"true_labels and predicted must be kinds {ks}; got {bad} (map rocks and walls to obstacle)"
        )
    counts = {a: {b: 0 for b in ks} for a in ks}
    for a, b in zip(t, p):
        counts[a][b] += 1
    col = {b: sum(counts[a][b] for a in ks) for b in ks}
    row = {a: sum(counts[a].values()) for a in ks}
    precision = {b: counts[b][b] / col[b] if col[b] else math.nan for b in ks}
    recall = {a: counts[a][a] / row[a] if row[a] else math.nan for a in ks}
    acc = sum(counts[k][k] for k in ks) / len(t) if t else math.nan
    return TrackConfusion(counts, precision, recall, acc)


def _log_hidden(
    x: NDArray[np.float64], mu: NDArray[np.float64], sd: NDArray[np.float64], rate: Any = 1.0
) -> NDArray[np.float64]:
    """:math:`\\sum_d \\log h(x_d; \\mu_d, \\sigma_d, \\beta)` over the last axis (module docstring), broadcast."""
    b = np.asarray(rate, float)
    out: NDArray[np.float64] = np.sum(
        np.log(b) + b * (x - mu) + 0.5 * (b * sd) ** 2 + log_ndtr((mu - x) / sd - b * sd), axis=-1
    )
    return out


def _expected_shrinkage(
    x: NDArray[np.float64], mu: NDArray[np.float64], sd: NDArray[np.float64], rate: float
) -> NDArray[np.float64]:
    """E[w | x, hidden] (n, d): the mean of N(mu - x - rate sd², sd²) truncated to w >= 0."""
    m = mu - x - rate * sd**2
    a = m / sd
    out: NDArray[np.float64] = m + sd * np.exp(norm.logpdf(a) - log_ndtr(a))
    return out


def _fit_hidden(
    xs: NDArray[np.float64],
    mu: NDArray[np.float64],
    cov: NDArray[np.float64],
    hidden: float | str,
    hidden_rate: float | str,
    reg: float,
    max_iter: int,
    tol: float,
) -> tuple[NDArray[np.float64], NDArray[np.float64], float, float, int]:
    """One component's clear Gaussian, hidden share and shrinkage rate by EM from its views
    ``xs (n, d)``, started at the sample ``mu, cov`` (module docstring): ``(mean, covariance,
    share, rate, iterations)``.  ``hidden``, ``hidden_rate``: "fit", or the value held fixed.
    O(max_iter n d²)."""
    eps = 0.1 if hidden == "fit" else float(hidden)
    rate = 1.0 if hidden_rate == "fit" else float(hidden_rate)
    d = xs.shape[1]
    last, n_iter = -math.inf, 0
    while n_iter < max_iter:
        n_iter += 1
        chol = np.linalg.cholesky(cov)
        sd = np.sqrt(np.diag(cov))
        z = solve_triangular(chol, (xs - mu).T, lower=True)
        gauss = -0.5 * np.sum(z * z, axis=0) - np.log(np.diag(chol)).sum() - 0.5 * d * _LOG_2PI
        a = math.log1p(-eps) + gauss
        b = math.log(eps) + _log_hidden(xs, mu, sd, rate)
        total = np.logaddexp(a, b)
        r = np.exp(a - total)  # each view's responsibility of being clear
        mean_ll = float(total.mean())
        if r.sum() < 2.0:
            raise ValidationError(
                f"hidden: fewer than 2 views of a component are clear (shares {r.sum():.2f} of {len(xs)}); "
                "record more views or give hidden a smaller fixed share"
            )
        q = 1.0 - r
        if hidden_rate == "fit" and q.sum() > 0:
            w = (q[:, None] * _expected_shrinkage(xs, mu, sd, rate)).sum()
            rate = float(np.clip(q.sum() * d / max(w, 1e-12), _RATE_MIN, _RATE_MAX))
        mu = (r[:, None] * xs).sum(axis=0) / r.sum()
        dev = xs - mu
        cov = (r[:, None] * dev).T @ dev / r.sum() + reg * np.eye(d)
        if hidden == "fit":
            eps = float(np.clip(q.mean(), 1e-6, 1.0 - 1e-6))
        if mean_ll - last < tol:
            break
        last = mean_ll
    return mu, cov, eps, rate, n_iter
