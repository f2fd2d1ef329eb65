"""The interface every likelihood of continuous evidence shares, and its checked training data.

See :mod:`cogskills.interpretation._likelihood` for the kinds.
"""

from __future__ import annotations

import inspect
import warnings
from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from typing import Any, ClassVar, NamedTuple, TypeVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..validation import ValidationError, check_array, check_positive

__all__ = ["FitData", "Likelihood"]

_LOG_2PI = float(np.log(2.0 * np.pi))
_L = TypeVar("_L", bound="Likelihood")
_MIN_RANGE = 1e-3


class FitData(NamedTuple):
    """The checked training data of one likelihood, shared by every kind's fit.

    Attributes
    ----------
    name : str
        Evidence name, used in messages.
    parents : tuple of str
        Discrete parent variables.
    n_configs : int
        Number ``K`` of parent configurations.
    X : ndarray, shape (N, dim)
        Finite evidence samples.
    config : ndarray of int, shape (N,)
        Parent configuration of each sample, in ``[0, K)``.
    reg_covar : float
        Non-negative regularisation (each kind says where it goes).
    min_samples : int
        Configurations with fewer samples (and at least 2) are pooled.
    config_names : tuple of str or None
        Readable configuration names for the warning.
    """

    name: str
    parents: tuple[str, ...]
    n_configs: int
    X: NDArray[np.float64]
    config: NDArray[np.intp]
    reg_covar: float
    min_samples: int
    config_names: tuple[str, ...] | None

    @property
    def min_rows(self) -> int:
        """Fewest samples a configuration is fitted on (fewer: pooled)."""
        return max(2, self.min_samples)

    def label(self, k: int) -> str:
        """Readable name of configuration ``k``."""
        return self.config_names[k] if self.config_names is not None else str(k)

    def warn_pooled(self, pooled: Sequence[str], what: str) -> None:
        """Warn that the configurations ``pooled`` use ``what`` of all samples."""
        if pooled:
            warnings.warn(
                f"likelihood of {self.name}: parent configuration(s) {', '.join(pooled)} have "
                f"fewer than {self.min_rows} training samples; they use the {what} of all "
                f"samples (uninformative about these states)",
                UserWarning,
                stacklevel=4,  # warn_pooled <- _fit <- Likelihood.fit <- its caller
            )


class Likelihood(ABC):
    """``p(x | parents = k)`` for each of the ``K`` configurations of the discrete parents.

    The interface the network needs of a continuous evidence's density;
    subclasses are the kinds of :data:`LIKELIHOOD_KINDS`.

    Attributes
    ----------
    kind : str
        Name of the kind (the ``likelihoods=`` option of the network).
    array_fields : tuple of str
        Names of the arrays :meth:`to_arrays` returns and
        :meth:`from_arrays` reads.
    fusable : bool
        Whether the network's single-query path evaluates it as whitened
        Gaussians in one matrix product (``FusedPlan`` in the compiled
        network).
    name : str
        Evidence name.
    parents : tuple of str
        Discrete parents; configuration ``k`` is their C-order index.
    """

    kind: ClassVar[str]
    array_fields: ClassVar[tuple[str, ...]]
    fusable: ClassVar[bool] = False
    name: str
    parents: tuple[str, ...]

    @property
    @abstractmethod
    def dim(self) -> int:
        """Dimension of the evidence vector."""

    @property
    @abstractmethod
    def n_configs(self) -> int:
        """Number ``K`` of parent configurations."""

    @abstractmethod
    def log_pdf(self, X: NDArray[np.float64]) -> NDArray[np.float64]:
        """Log density of each row under each configuration, shape (B, K).

        ``X`` must already be checked to be finite with shape (B, dim).
        """

    def log_pdf_frame(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """:meth:`log_pdf` of one checked vector ``x`` (dim,), shape (K,)."""
        out: NDArray[np.float64] = self.log_pdf(x[None, :])[0]
        return out

    @abstractmethod
    def sample(self, config: NDArray[np.intp], rng: np.random.Generator) -> NDArray[np.float64]:
        """One sample per entry of ``config``, shape (len(config), dim)."""

    @abstractmethod
    def to_arrays(self) -> dict[str, NDArray[Any]]:
        """The parameters as named arrays (the keys of :attr:`array_fields`)."""

    @classmethod
    @abstractmethod
    def from_arrays(cls: type[_L], name: str, parents: Sequence[str], arrays: Mapping[str, NDArray[Any]]) -> _L:
        """Rebuild a likelihood from the arrays of :meth:`to_arrays`."""

    @classmethod
    def fit_options(cls) -> tuple[str, ...]:
        """Names of the kind's own fit options (beyond :meth:`fit`'s common ones)."""
        params = inspect.signature(cls._fit).parameters.values()
        return tuple(p.name for p in params if p.kind is inspect.Parameter.KEYWORD_ONLY)

    @classmethod
    def fit(
        cls: type[_L],
        name: str,
        parents: Sequence[str],
        n_configs: int,
        X: ArrayLike,
        config: ArrayLike,
        *,
        reg_covar: float = 1e-6,
        min_samples: int = 2,
        config_names: Sequence[str] | None = None,
        **options: Any,
    ) -> _L:
        """Fit one density per parent configuration.

        Parameters
        ----------
        name : str
            Evidence name, used in messages.
        parents : sequence of str
            Discrete parent variables.
        n_configs : int
            Number ``K`` of parent configurations.
        X : array-like, shape (N, dim)
            Evidence samples.
        config : array-like of int, shape (N,)
            Parent configuration of each sample, in ``[0, K)``.
        reg_covar : float, default=1e-6
            Non-negative regularisation; each kind says where it is added.
        min_samples : int, default=2
            Configurations with fewer samples (and at least 2) use the
            density of all samples, with a warning that names them.
        config_names : sequence of str, default=None
            Readable names of the configurations for that warning.
        **options
            The kind's own options (:meth:`fit_options`).

        Returns
        -------
        Likelihood
            A fitted instance of the class ``fit`` is called on.
        """
        X = check_array(name, X, ndim=2, min_rows=2)
        k = int(n_configs)
        if k < 1:
            raise ValidationError(f"n_configs of {name} must be >= 1, got {n_configs}")
        conf = np.asarray(config)
        if conf.shape != (X.shape[0],) or (conf.size and conf.dtype.kind not in "iu"):
            raise ValidationError(
                f"Expected config of {name} as {X.shape[0]} integers (one per sample), got "
                f"shape {conf.shape} of dtype {conf.dtype}"
            )
        if conf.size and (conf.min() < 0 or conf.max() >= k):
            raise ValidationError(
                f"config of {name} must lie in [0, {k}) (one index per parent configuration), "
                f"got values in [{conf.min()}, {conf.max()}]"
            )
        names = None
        if config_names is not None:
            names = tuple(str(c) for c in config_names)
            if len(names) != k:
                raise ValidationError(f"Expected config_names of {name} with {k} elements, got {len(names)}")
        allowed = cls.fit_options()
        bad = sorted(set(options) - set(allowed))
        if bad:
            raise ValidationError(
                f"unknown option(s) {bad} for the {cls.kind} likelihood of {name}; expected some of {sorted(allowed)}"
            )
        data = FitData(
            str(name),
            tuple(parents),
            k,
            X,
            conf.astype(np.intp, copy=False),
            check_positive("reg_covar", reg_covar, strict=False),
            int(check_positive("min_samples", min_samples, strict=False)),
            names,
        )
        return cls._fit(data, **options)

    @classmethod
    @abstractmethod
    def _fit(cls: type[_L], data: FitData) -> _L:
        """The kind's fit on checked data; its keyword-only parameters are its options."""
