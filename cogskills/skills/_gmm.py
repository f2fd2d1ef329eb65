"""GMM encoding and GMR synthesis (Santos et al., eqs. 2-10).

A :class:`GMMSkill` encodes the joint density of chosen *input* and *output*
columns of several demonstrations with a Gaussian mixture (eq. 3), fitted by
EM with scikit-learn's :class:`~sklearn.mixture.GaussianMixture` (eq. 4), and
synthesises outputs from inputs by Gaussian mixture regression (eqs. 6-10).

Column names
------------
``"t"``
    time since the demonstration's first sample, s;
``"s"``
    normalised time ``(t - t[0]) / (t[-1] - t[0])`` in ``[0, 1]``;
a DoF name
    a column of ``Demonstration.x`` (``"x"``, ``"theta_1"``...);
a feature column
    ``"distance"`` for a one-column feature, ``"theta[2]"`` for column 2 of
    a multi-column feature (see :attr:`cogskills.Demonstration.features`).

``"t"`` and ``"s"`` are reserved: they always mean time, even when a DoF has
the same name.

The regression terms of every component (Cholesky factor of the input block,
regression matrix, conditional covariance) are computed once, when the
parameters are set, so :meth:`GMMSkill.predict` is a few vectorised array
operations over all query points and components.  The regression itself is
in ``_gmr``, the column names in ``_gmm_columns``.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable, Sequence
from typing import Any, Union

import numpy as np
from numpy.typing import ArrayLike, NDArray
from sklearn.base import BaseEstimator

from .._serial import ModelData, check_schema, register_model
from ..data import Demonstration
from ..validation import ValidationError, check_names
from ._gmm_columns import (
    TIME_COLUMNS,
    angular_columns,
    check_param_names,
    column,
    column_names,
    resolve_seed,
    stacked_columns,
)
from ._gmr import check_gmm_parameters, check_queries, gmr_apply, gmr_predict, gmr_terms

__all__ = ["GMMSkill", "gmr_predict", "GMM_SCHEMA_VERSION"]

logger = logging.getLogger(__name__)

#: layout version of the "gmm" model data
GMM_SCHEMA_VERSION = 1


@register_model("gmm")
class GMMSkill(BaseEstimator):  # type: ignore[misc]  # sklearn has no type hints
    r"""A skill encoded as a Gaussian mixture over named columns, synthesised by GMR.

    Santos et al. encode :math:`d = f(t)`, :math:`\theta_i = f(t)` and
    :math:`\theta_i = f(d)` (eq. 2) as

    .. math::

        p(\gamma) = \sum_{k=1}^{K} \phi_k \mathcal{N}(\gamma; \mu_k, \Sigma_k)

    over the stacked samples :math:`\gamma = (\text{inputs}, \text{outputs})`
    of all demonstrations (eq. 3), fitted by EM (eq. 4), and synthesise the
    outputs by GMR (eqs. 6-10, :func:`gmr_predict`).

    Parameters
    ----------
    n_components : int or "bic", default="bic"
        Number of Gaussians ``K``; ``"bic"`` picks the ``K`` in
        ``1..max_components`` with the lowest Bayesian information criterion.
    inputs : sequence of str, default=("t",)
        Input column names (see the module docstring).
    outputs : sequence of str, default=None
        Output column names; ``None`` takes every DoF of the demonstrations
        not used as an input.
    max_components : int, default=10
        Upper bound of the BIC search.
    reg_covar : float, default=1e-6
        Added to the diagonal of every covariance (scikit-learn's
        ``reg_covar``); also the jitter for a singular input block.
    n_init : int, default=1
        EM restarts per component count (the best likelihood is kept).
    random_state : int, numpy Generator or None, default=0
        Seed of the EM initialisation; ``None`` draws a fresh one.

    Attributes
    ----------
    priors_ : ndarray, shape (K,)
    means_ : ndarray, shape (K, n_in + n_out)
        Inputs first, then outputs, in the order of ``inputs_ + outputs_``.
    covariances_ : ndarray, shape (K, n_in + n_out, n_in + n_out)
    inputs_, outputs_ : tuple of str
        Resolved column names.
    n_components_ : int
        The chosen ``K``.
    bic_ : ndarray, shape (n_tried,)
        BIC of each tried ``K`` (``1..`` for ``"bic"``, one value otherwise).
    n_samples_ : int
        Number of stacked samples used by the fit.
    angular_ : tuple of str
        Columns that are angular DoFs of the demonstrations.  They are
        unwrapped along each demonstration and shifted by multiples of
        :math:`2\pi` onto the first demonstration's branch before the fit, so
        GMR predicts continuous angles (wrap them for display if needed).

    See Also
    --------
    gmr_predict : the same regression for mixture parameters given as arrays.

    References
    ----------
    L. Santos, J. Sales, P. J. Sanz, J. Dias, "Cognitive Skills Models:
    Towards Increasing Autonomy in Underwater Intervention Missions", IROS
    2013 workshop on cognitive robotics systems, 2013, eqs. 2-10
    (docs/references.md).

    Examples
    --------
    Three demonstrations of a joint angle that rises and falls over the
    movement, encoded against normalised time and synthesised back:

    >>> import numpy as np
    >>> from cogskills import Demonstration
    >>> from cogskills.skills import GMMSkill
    >>> t = np.linspace(0.0, 4.0, 80)
    >>> demos = [Demonstration(t, np.sin(np.pi * t / 4.0)[:, None] * (1.0 + 0.05 * k),
    ...                        action="pick-up", object="box", grasp="top",
    ...                        dof_names=["theta_1"]) for k in range(3)]
    >>> skill = GMMSkill(n_components=5, inputs=("s",)).fit(demos)
    >>> skill.outputs_, skill.n_components_
    (('theta_1',), 5)
    >>> mean, cov = skill.predict([0.0, 0.5, 1.0], return_cov=True)
    >>> mean.round(1).ravel().tolist()
    [0.0, 1.0, 0.0]
    >>> cov.shape
    (3, 1, 1)

    The fitted skill is plain data, and comes back with the same predictions:

    >>> again = GMMSkill.from_data(skill.to_data())
    >>> bool(np.array_equal(again.predict([0.5]), skill.predict([0.5])))
    True
    """

    def __init__(
        self,
        n_components: Union[int, str] = "bic",
        inputs: Sequence[str] = ("t",),
        outputs: Sequence[str] | None = None,
        max_components: int = 10,
        reg_covar: float = 1e-6,
        n_init: int = 1,
        random_state: int | np.random.Generator | None = 0,
    ) -> None:
        self.n_components = n_components
        self.inputs = inputs
        self.outputs = outputs
        self.max_components = max_components
        self.reg_covar = reg_covar
        self.n_init = n_init
        self.random_state = random_state

    # ------------------------------------------------------------------ params
    def set_params(self, **params: Any) -> GMMSkill:
        """Set constructor parameters (scikit-learn convention); returns self.

        Raises
        ------
        ValidationError
            For a name that is not a constructor parameter (the message lists
            the valid ones); nothing is changed then.
        """
        check_param_names(self, params)
        super().set_params(**params)
        return self

    def _check_hyper(self) -> None:
        nc = self.n_components
        if isinstance(nc, str):
            if nc != "bic":
                raise ValidationError(f"n_components must be a positive int or 'bic', got {nc!r}")
        elif isinstance(nc, bool) or not isinstance(nc, (int, np.integer)) or nc < 1:
            raise ValidationError(f"n_components must be a positive int or 'bic', got {nc!r}")
        mc = self.max_components
        if isinstance(mc, bool) or not isinstance(mc, (int, np.integer)) or mc < 1:
            raise ValidationError(f"max_components must be a positive int, got {mc!r}")
        ni = self.n_init
        if isinstance(ni, bool) or not isinstance(ni, (int, np.integer)) or ni < 1:
            raise ValidationError(f"n_init must be a positive int, got {ni!r}")
        try:
            rc = float(self.reg_covar)
        except (TypeError, ValueError):
            raise ValidationError(f"reg_covar must be a number, got {self.reg_covar!r}") from None
        if not np.isfinite(rc) or rc < 0:
            raise ValidationError(f"reg_covar must be finite and >= 0, got {self.reg_covar!r}")

    # --------------------------------------------------------------------- fit
    def _columns(self, demos: Sequence[Demonstration]) -> tuple[tuple[str, ...], tuple[str, ...]]:
        ins = column_names("inputs", self.inputs, "input column such as 't'")
        if self.outputs is None:
            outs = tuple(n for n in demos[0].dof_names if n not in ins and n not in TIME_COLUMNS)
            if not outs:
                raise ValidationError(
                    "outputs=None selects the DoFs not used as inputs, and none is left; pass outputs explicitly"
                )
        else:
            outs = column_names("outputs", self.outputs, "output column")
        both = sorted(set(ins) & set(outs))
        if both:
            raise ValidationError(f"columns {both} are both inputs and outputs; a column is one or the other")
        return ins, outs

    def fit(self, demos: Iterable[Demonstration], y: Any = None) -> GMMSkill:
        """Fit the mixture to the stacked samples of ``demos``.

        Parameters
        ----------
        demos : iterable of Demonstration
            At least one demonstration holding every input and output column.
        y : ignored
            For scikit-learn compatibility.

        Returns
        -------
        self : GMMSkill

        Raises
        ------
        ValidationError
            For unknown columns, too few samples for the component count or
            bad hyper-parameters.
        """
        self._check_hyper()
        demos = list(demos) if not isinstance(demos, Demonstration) else [demos]
        if not demos:
            raise ValidationError("demos is empty; pass at least one Demonstration")
        for i, d in enumerate(demos):
            if not isinstance(d, Demonstration):
                raise ValidationError(
                    f"demos[{i}] is a {type(d).__name__}, not a Demonstration; "
                    f"wrap the arrays with cogskills.Demonstration(...)"
                )
        ins, outs = self._columns(demos)
        names = ins + outs
        data, angular = stacked_columns(demos, names, ins)
        n = data.shape[0]
        bics, best = self._em(data, self._candidates(data))
        self.bic_ = bics
        self.n_samples_ = int(n)
        self.angular_ = tuple(names[j] for j in angular)
        self._set_parameters(best.weights_, best.means_, best.covariances_, ins, outs)
        logger.debug("GMMSkill: K=%d over %s -> %s from %d samples", self.n_components_, ins, outs, n)
        return self

    def _candidates(self, data: NDArray[np.float64]) -> list[int]:
        """Component counts to try on the stacked samples ``data (n, dim)``."""
        n, dim = data.shape
        per_component = dim + 1  # a full covariance in `dim` dimensions needs dim + 1 points
        k_fit = n // per_component
        if self.n_components == "bic":
            k_max = min(int(self.max_components), k_fit)
            if k_max < 1:
                raise ValidationError(
                    f"too few samples: {n} stacked samples cannot fit even one full "
                    f"{dim}-D Gaussian (needs {per_component}); record more samples"
                )
            candidates = list(range(1, k_max + 1))
        else:
            k = int(self.n_components)
            if k > k_fit:
                raise ValidationError(
                    f"too few samples for n_components={k}: {n} stacked samples over {dim} "
                    f"columns support at most {k_fit} components (each needs {per_component}); "
                    f"lower n_components or record more samples"
                )
            candidates = [k]
        return candidates

    def _em(self, data: NDArray[np.float64], candidates: list[int]) -> tuple[NDArray[np.float64], Any]:
        """BIC of every candidate count (EM fits) and the fitted mixture of the lowest."""
        from sklearn.mixture import GaussianMixture
        from threadpoolctl import threadpool_limits

        seed = resolve_seed(self.random_state)
        best: Any = None
        bics = np.empty(len(candidates))
        best_bic = np.inf
        # EM (and its k-means start) on a few columns is many small BLAS and OpenMP
        # calls: one thread is much faster than a pool (4-10x on the loaded 2-core
        # machine), with the same results up to rounding
        with threadpool_limits(limits=1):
            for j, k in enumerate(candidates):
                gm = GaussianMixture(
                    n_components=k,
                    covariance_type="full",
                    reg_covar=float(self.reg_covar),
                    n_init=int(self.n_init),
                    random_state=seed,
                ).fit(data)
                bics[j] = gm.bic(data)
                if bics[j] < best_bic:
                    best, best_bic = gm, bics[j]
        return bics, best

    def _set_parameters(
        self,
        priors: ArrayLike,
        means: ArrayLike,
        covariances: ArrayLike,
        inputs: tuple[str, ...],
        outputs: tuple[str, ...],
    ) -> None:
        pri, mu, cov = check_gmm_parameters(priors, means, covariances)
        if mu.shape[1] != len(inputs) + len(outputs):
            raise ValidationError(
                f"means has {mu.shape[1]} columns but {len(inputs)} inputs + {len(outputs)} "
                f"outputs were named; name one column per mean entry (inputs first)"
            )
        n_in = len(inputs)
        ii = np.arange(n_in)
        oo = np.arange(n_in, mu.shape[1])
        terms = gmr_terms(pri, mu, cov, ii, oo, float(self.reg_covar))
        for arr in (pri, mu, cov):
            arr.setflags(write=False)
        self.priors_ = pri
        self.means_ = mu
        self.covariances_ = cov
        self.inputs_ = tuple(inputs)
        self.outputs_ = tuple(outputs)
        self.n_components_ = int(pri.shape[0])
        self._terms = terms

    @classmethod
    def from_parameters(
        cls,
        priors: ArrayLike,
        means: ArrayLike,
        covariances: ArrayLike,
        inputs: Sequence[str],
        outputs: Sequence[str],
        *,
        reg_covar: float = 1e-6,
    ) -> GMMSkill:
        """A fitted skill from known mixture parameters (no EM).

        Parameters
        ----------
        priors : array-like, shape (K,)
        means : array-like, shape (K, n_in + n_out)
            Input columns first, then output columns.
        covariances : array-like, shape (K, n_in + n_out, n_in + n_out)
        inputs, outputs : sequence of str
            Column names, ``n_in`` and ``n_out`` of them.
        reg_covar : float, default=1e-6
            Jitter used if an input block is singular (with a warning).

        Returns
        -------
        skill : GMMSkill
            Fitted: ``bic_`` is empty and ``n_samples_`` is 0.
        """
        ins = check_names("inputs", [str(c) for c in inputs], len(list(inputs)))
        outs = check_names("outputs", [str(c) for c in outputs], len(list(outputs)))
        if not ins or not outs:
            raise ValidationError("inputs and outputs each need at least one column name")
        both = sorted(set(ins) & set(outs))
        if both:
            raise ValidationError(f"columns {both} are both inputs and outputs; a column is one or the other")
        k = np.asarray(priors).reshape(-1).shape[0]
        self = cls(n_components=max(int(k), 1), inputs=ins, outputs=outs, reg_covar=reg_covar)
        self._check_hyper()
        self._set_parameters(priors, means, covariances, ins, outs)
        self.bic_ = np.empty(0)
        self.n_samples_ = 0
        self.angular_ = ()
        return self

    # ----------------------------------------------------------------- predict
    def _check_fitted(self) -> None:
        if not hasattr(self, "_terms"):
            raise ValidationError("this GMMSkill is not fitted; call fit(demos) or use GMMSkill.from_parameters")

    def predict(
        self, X: ArrayLike, return_cov: bool = False
    ) -> NDArray[np.float64] | tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Synthesise the outputs for query inputs by GMR (eqs. 8-10).

        Parameters
        ----------
        X : array-like, shape (m, n_in)
            Input values in the order of ``inputs_``; 1-D when ``n_in == 1``.
        return_cov : bool, default=False
            Also return the conditional covariances.

        Returns
        -------
        mean : ndarray, shape (m, n_out)
        cov : ndarray, shape (m, n_out, n_out)
            Only with ``return_cov=True``.
        """
        self._check_fitted()
        Xq, lo, hi = check_queries(X, len(self.inputs_))
        return gmr_apply(self._terms, Xq, lo, hi, return_cov)

    def columns(self, demo: Demonstration) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The input ``(n, n_in)`` and output ``(n, n_out)`` columns of one demonstration.

        Angular DoF columns are unwrapped along the demonstration (not shifted
        onto the training branch).
        """
        self._check_fitted()
        cols = []
        for names, field in ((self.inputs_, "inputs"), (self.outputs_, "outputs")):
            block = np.column_stack([column(demo, c, field, 0) for c in names])
            for j in angular_columns(demo, names):
                block[:, j] = np.unwrap(block[:, j])
            cols.append(block)
        return cols[0], cols[1]

    # ------------------------------------------------------------------- data
    def to_data(self) -> ModelData:
        """The fitted skill as plain data (kind ``"gmm"``)."""
        self._check_fitted()
        params = {
            "n_components": self.n_components if isinstance(self.n_components, str) else int(self.n_components),
            "inputs": list(self.inputs_),
            "outputs": list(self.outputs_),
            "max_components": int(self.max_components),
            "reg_covar": float(self.reg_covar),
            "n_init": int(self.n_init),
            "random_state": int(self.random_state) if isinstance(self.random_state, (int, np.integer)) else None,
            "n_samples": int(self.n_samples_),
            "angular": list(self.angular_),
        }
        arrays = {
            "priors": np.array(self.priors_),
            "means": np.array(self.means_),
            "covariances": np.array(self.covariances_),
            "bic": np.array(self.bic_, dtype=float),
        }
        return ModelData("gmm", GMM_SCHEMA_VERSION, params, arrays)

    @classmethod
    def from_data(cls, data: ModelData) -> GMMSkill:
        """Rebuild a skill from :meth:`to_data` output (identical predictions)."""
        check_schema(data, "gmm", GMM_SCHEMA_VERSION)
        p = data.params
        try:
            self = cls(
                n_components=p["n_components"],
                inputs=tuple(p["inputs"]),
                outputs=tuple(p["outputs"]),
                max_components=p["max_components"],
                reg_covar=p["reg_covar"],
                n_init=p["n_init"],
                random_state=p["random_state"],
            )
            arrays = (data.arrays["priors"], data.arrays["means"], data.arrays["covariances"])
        except KeyError as exc:
            raise ValidationError(f"'gmm' model data lacks {exc}; it was not written by GMMSkill.to_data") from None
        self._check_hyper()
        self._set_parameters(*arrays, tuple(p["inputs"]), tuple(p["outputs"]))
        self.bic_ = np.asarray(data.arrays.get("bic", np.empty(0)), dtype=float)
        self.n_samples_ = int(p.get("n_samples", 0))
        self.angular_ = tuple(p.get("angular", ()))
        return self

    def __repr__(self) -> str:
        if hasattr(self, "_terms"):
            return f"GMMSkill(K={self.n_components_}, inputs={self.inputs_}, outputs={self.outputs_})"
        return f"GMMSkill(n_components={self.n_components!r}, inputs={tuple(self.inputs)!r})"
