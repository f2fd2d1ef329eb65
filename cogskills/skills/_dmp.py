"""Attractor dynamic movement primitive (Carrera et al., eqs. 1-8).

A movement is a superposition of ``K`` linear attractors; attractor ``i``
pulls the state towards its centre :math:`\\mu_i` with a stiffness matrix
:math:`K_i^P` and damping :math:`K_i^V`, and its weight :math:`h_i` follows a
Gaussian in the canonical phase:

.. math::

    \\ddot x = \\sum_{i=1}^K h_i(\\varphi)
        \\left[ K_i^P (\\mu_i - x) - K_i^V \\dot x \\right],
    \\qquad h_i(\\varphi) = \\frac{\\mathcal N(\\varphi; c_i, \\sigma^2)}
        {\\sum_k \\mathcal N(\\varphi; c_k, \\sigma^2)}

with the canonical system :math:`\\dot s = -\\alpha s`, :math:`s(0) = 1`,
:math:`\\alpha = -\\ln(s_{end}) / T`, and the phase
:math:`\\varphi = \\ln s / \\ln s_{end} = t / T` in ``[0, 1]`` over the
movement's duration ``T``.  The choices the papers leave open are written
down, with their reasons, in ``docs/dmp.md``.

This module holds the estimator; the numeric parts live beside it: the
canonical system and basis in ``_dmp_basis``, the fit (eqs. 3-7) in
``_dmp_fit``, the automatic choice of ``K`` in ``_dmp_select`` and the
reproduction engine (eq. 8) in ``_dmp_engine``.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Iterable, Sequence
from typing import Any, Union, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray
from sklearn.base import BaseEstimator
from threadpoolctl import threadpool_limits

from .._serial import ModelData, check_schema, register_model
from ..data import Demonstration
from ..geometry import wrap_angle
from ..validation import ValidationError, check_array, check_positive
from ._dmp_basis import PHI_TAIL_WIDTHS, canonical_phase, phase_weights
from ._dmp_engine import Engine, check_steps, engine_from_fit, fast_step, rollout_engine
from ._dmp_fit import AttractorFit, PreparedDemos, check_demos, fit_attractors
from ._dmp_select import cross_validate

__all__ = ["AttractorDMP", "DMP_SCHEMA_VERSION"]

logger = logging.getLogger(__name__)

#: layout version of the "dmp" model data
DMP_SCHEMA_VERSION = 1


ParamInt = Union[int, str]


@register_model("dmp")
class AttractorDMP(BaseEstimator):  # type: ignore[misc]  # sklearn has no type hints
    """Attractor DMP learnt from several demonstrations (Carrera et al.).

    Parameters
    ----------
    n_gaussians : int or "auto", default=15
        Number ``K >= 2`` of attractors, equally spaced in phase.  ``"auto"``
        picks it, together with a multiplier of the stiffness range, by
        leave-one-demonstration-out cross-validation over ``auto_gaussians``
        x ``auto_stiffness`` (needs at least 2 demonstrations).
    kp_min : float, default=0.5
        Lower end of the stiffness range, 1/s^2, at the demonstrations' mean
        duration (eq. 7).  Independent of the length unit of the state
        (docs/dmp.md).
    kp_max : float, default=2.5
        Upper end of the stiffness range, 1/s^2 (``>= kp_min``).
    width : float, default=1.0
        Standard deviation of the time Gaussians, in units of the spacing of
        their centres.
    s_end : float, default=0.01
        Value of the canonical variable at the end of the movement; sets
        :math:`\\alpha = -\\ln(s_{end})/T`.
    n_samples : int, default=200
        Points per demonstration after resampling on the phase grid.
    centres : {"consistent", "paper"}, default="consistent"
        ``"paper"``: :math:`\\mu = H^+ Y` with the scalar mid-range stiffness
        (eq. 3).  ``"consistent"``: the centres are re-solved by least squares
        with the learnt :math:`K_i^P, K_i^V`, so the reproduction's
        acceleration matches the demonstrations' (docs/dmp.md).
    reg : float, default=1e-6
        Regularisation added to each residual covariance, relative to the mean
        variance of ``Y``.
    adapt_start : bool, default=True
        Move the centres for the actual start ``x0``: as if every
        demonstration were displaced to start at ``x0``, the displacement
        fading to zero at the goal as :math:`1 - 3\\varphi^2 + 2\\varphi^3`
        (docs/dmp.md).
    auto_gaussians : sequence of int, default=(5, 10, 15, 20, 30)
        Candidate ``K`` for ``n_gaussians="auto"``.
    auto_stiffness : sequence of float, default=(0.25, 0.5, 1.0, 2.0, 4.0)
        Candidate multipliers of ``[kp_min, kp_max]`` for ``n_gaussians="auto"``.

    Attributes
    ----------
    mu_ : ndarray, shape (K, D)
        Attractor centres; ``mu_[-1]`` is the goal.
    stiffness_ : ndarray, shape (K, D, D)
        :math:`K_i^P = V_i D_i V_i^{-1}` (eq. 6).
    damping_ : ndarray, shape (K, D, D)
        :math:`K_i^V = V_i\\, 2\\sqrt{D_i}\\, V_i^{-1}` (critical damping).
    covariances_ : ndarray, shape (K, D, D)
        Residual covariances (eq. 4).
    centres_ : ndarray, shape (K,)
        Phase centres of the Gaussians.
    sigma_ : float
        Phase standard deviation of the Gaussians.
    duration_ : float
        Mean demonstration duration ``T``, s.
    alpha_ : float
        Canonical decay rate for ``duration_``.
    goal_ : ndarray, shape (D,)
        Mean final state of the demonstrations.
    start_ : ndarray, shape (D,)
        Mean first state of the demonstrations.
    start_basis_ : ndarray, shape (K, D, D)
        Centre shift per unit start offset (``mu + start_basis_ @ delta``).
    dof_names_, angular_ :
        DoF names and angular flags of the demonstrations.
    n_gaussians_, kp_min_, kp_max_ : the values used (after "auto").
    cv_scores_ : dict or None
        ``{(K, stiffness multiplier): mean rmse}`` of the automatic choice.

    References
    ----------
    A. Carrera, M. Carreras, P. Kormushev, N. Palomeras, S. Nagappa,
    "Learning by demonstration applied to underwater intervention",
    Artificial Intelligence Research and Development (CCIA 2013), Frontiers
    in Artificial Intelligence and Applications 256, IOS Press, 2013,
    eqs. 1-8 (docs/references.md).

    Examples
    --------
    Three minimum-jerk demonstrations from 0 to about 1 in 2 s; the model
    reproduces the movement open loop from another start, and closed loop
    one control step at a time:

    >>> import numpy as np
    >>> from cogskills import Demonstration
    >>> from cogskills.skills import AttractorDMP
    >>> t = np.linspace(0.0, 2.0, 101)
    >>> s = t / 2.0
    >>> shape = 10 * s**3 - 15 * s**4 + 6 * s**5
    >>> demos = [Demonstration(t, (g * shape)[:, None], action="push", object="box",
    ...                        grasp="front") for g in (0.9, 1.0, 1.1)]
    >>> dmp = AttractorDMP(n_gaussians=10, kp_min=100.0, kp_max=500.0).fit(demos)
    >>> dmp.mu_.shape, dmp.stiffness_.shape, dmp.duration_
    ((10, 1), (10, 1, 1), 2.0)
    >>> path = dmp.rollout([0.2], dt=0.01)
    >>> path.shape, float(path[-1, 0].round(2))
    ((201, 1), 1.0)
    >>> x, xd = dmp.reset().step(np.zeros(1), np.zeros(1), 0.01)
    >>> for _ in range(199):
    ...     x, xd = dmp.step(x, xd, 0.01)
    >>> float(x[0].round(2)), bool(abs(xd[0]) < 0.05)
    (1.0, True)
    """

    def __init__(
        self,
        n_gaussians: ParamInt = 15,
        kp_min: float = 0.5,
        kp_max: float = 2.5,
        *,
        width: float = 1.0,
        s_end: float = 0.01,
        n_samples: int = 200,
        centres: str = "consistent",
        reg: float = 1e-6,
        adapt_start: bool = True,
        auto_gaussians: Sequence[int] = (5, 10, 15, 20, 30),
        auto_stiffness: Sequence[float] = (0.25, 0.5, 1.0, 2.0, 4.0),
    ) -> None:
        self.n_gaussians = n_gaussians
        self.kp_min = kp_min
        self.kp_max = kp_max
        self.width = width
        self.s_end = s_end
        self.n_samples = n_samples
        self.centres = centres
        self.reg = reg
        self.adapt_start = adapt_start
        self.auto_gaussians = auto_gaussians
        self.auto_stiffness = auto_stiffness

    def set_params(self, **params: Any) -> AttractorDMP:
        """Set constructor parameters (scikit-learn convention); returns self.

        A fitted model keeps its fitted attributes until the next :meth:`fit`.

        Raises
        ------
        ValidationError
            For a name that is not a constructor parameter (the message lists
            the valid ones); nothing is changed then.
        """
        valid = self.get_params(deep=False)
        for key in params:
            if key not in valid:
                raise ValidationError(f"unknown parameter {key!r} for AttractorDMP; valid: {', '.join(sorted(valid))}")
        super().set_params(**params)
        return self

    # ------------------------------------------------------------------ fit
    def _check_params(self) -> None:
        ng = self.n_gaussians
        if isinstance(ng, str):
            if ng != "auto":
                raise ValidationError(f"n_gaussians must be an int >= 2 or 'auto', got {ng!r}")
        elif not isinstance(ng, (int, np.integer)) or isinstance(ng, bool) or ng < 2:
            raise ValidationError(f"n_gaussians must be an int >= 2 or 'auto', got {ng!r}")
        kmin = check_positive("kp_min", self.kp_min)
        kmax = check_positive("kp_max", self.kp_max)
        if kmax < kmin:
            raise ValidationError(f"kp_max ({kmax}) must be >= kp_min ({kmin}); swap them or widen the range")
        check_positive("width", self.width)
        s_end = check_positive("s_end", self.s_end)
        if s_end >= 1.0:
            raise ValidationError(f"s_end must lie in (0, 1), got {self.s_end!r}")
        if not isinstance(self.n_samples, (int, np.integer)) or self.n_samples < 3:
            raise ValidationError(f"n_samples must be an int >= 3, got {self.n_samples!r}")
        if self.centres not in ("consistent", "paper"):
            raise ValidationError(f"centres must be 'consistent' or 'paper', got {self.centres!r}")
        check_positive("reg", self.reg, strict=False)
        if ng == "auto":
            gs = list(self.auto_gaussians)
            if not gs or any(not isinstance(g, (int, np.integer)) or g < 2 for g in gs):
                raise ValidationError(
                    f"auto_gaussians must be a non-empty list of ints >= 2, got {self.auto_gaussians!r}"
                )
            ss = list(self.auto_stiffness)
            if not ss:
                raise ValidationError("auto_stiffness must be a non-empty list of positive multipliers")
            for s in ss:
                check_positive("auto_stiffness", s)

    def fit(self, demos: Iterable[Demonstration], y: Any = None) -> AttractorDMP:
        """Learn the attractors from demonstrations.

        Parameters
        ----------
        demos : sequence of Demonstration
            Demonstrations with the same DoFs; times may differ in length and
            sampling.  ``d.t``, ``d.x`` and ``d.angular`` are used.
        y : ignored
            Not used; present for scikit-learn compatibility.

        Returns
        -------
        self : AttractorDMP
        """
        self._check_params()
        demos = check_demos(demos)
        # the least-squares problems are small: threaded BLAS only adds
        # contention (13x slower fits measured on a loaded 2-core machine)
        with threadpool_limits(limits=1, user_api="blas"):
            return self._fit(demos)

    def _fit(self, demos: list[Demonstration]) -> AttractorDMP:
        prep = PreparedDemos(demos, int(self.n_samples))
        M = len(demos)
        self.cv_scores_ = None
        K, mult = self.n_gaussians, 1.0
        if K == "auto":
            if M < 2:
                logger.info("n_gaussians='auto' needs 2 demonstrations; using 15")
                K = 15
            else:
                K, mult, self.cv_scores_ = self._cross_validate(prep)
        fit = fit_attractors(
            prep,
            np.arange(M),
            int(K),
            float(self.width),
            float(self.kp_min) * mult,
            float(self.kp_max) * mult,
            self.centres,
            float(self.reg),
        )
        self._set_fit(
            fit, demos[0].dof_names, prep.angular, int(K), float(self.kp_min) * mult, float(self.kp_max) * mult
        )
        return self

    def _cross_validate(self, prep: PreparedDemos) -> tuple[int, float, dict[tuple[int, float], float]]:
        scores = cross_validate(
            prep,
            self.auto_gaussians,
            self.auto_stiffness,
            width=float(self.width),
            kp_min=float(self.kp_min),
            kp_max=float(self.kp_max),
            centres=self.centres,
            reg=float(self.reg),
            adapt=bool(self.adapt_start),
        )
        best = min(scores, key=lambda k: (scores[k], k))
        logger.debug("DMP cross-validation scores %s, best %s", scores, best)
        return best[0], best[1], scores

    def _set_fit(
        self,
        fit: AttractorFit,
        dof_names: Sequence[str],
        angular: NDArray[np.bool_],
        K: int,
        kmin: float,
        kmax: float,
    ) -> None:
        self.centres_ = np.asarray(fit.centres, float)
        self.sigma_ = float(fit.sigma)
        self.mu_ = np.asarray(fit.mu, float)
        self.stiffness_ = np.asarray(fit.stiffness, float)
        self.damping_ = np.asarray(fit.damping, float)
        self.covariances_ = np.asarray(fit.covariances, float)
        self.goal_ = np.asarray(fit.goal, float)
        self.start_ = np.asarray(fit.start, float)
        self.start_basis_ = np.asarray(fit.start_basis, float)
        self.duration_ = float(fit.duration)
        self.alpha_ = -math.log(float(self.s_end)) / self.duration_
        self.dof_names_ = tuple(dof_names)
        self.angular_ = np.asarray(angular, bool)
        self.n_gaussians_ = K
        self.kp_min_ = kmin
        self.kp_max_ = kmax
        self._engine: Engine | None = None
        self.reset()

    def _attractor_fit(self) -> AttractorFit:
        """The fitted arrays, for the engine."""
        return AttractorFit(
            centres=self.centres_,
            sigma=self.sigma_,
            mu=self.mu_,
            stiffness=self.stiffness_,
            damping=self.damping_,
            covariances=self.covariances_,
            goal=self.goal_,
            duration=self.duration_,
            start=self.start_,
            start_basis=self.start_basis_,
        )

    def _check_fitted(self) -> None:
        if not hasattr(self, "mu_"):
            raise ValidationError("this AttractorDMP is not fitted; call fit(demos) first")

    # ------------------------------------------------------------ reproduce
    @property
    def n_dofs_(self) -> int:
        """Number of DoFs ``D``."""
        self._check_fitted()
        return int(self.mu_.shape[1])

    def phase(self, t: ArrayLike, duration: float | None = None) -> NDArray[np.float64]:
        """Phase :math:`\\varphi = \\ln s(t) / \\ln s_{end} = t / T` of times ``t`` (s)."""
        self._check_fitted()
        T = self.duration_ if duration is None else check_positive("duration", duration)
        return canonical_phase(t, T, float(self.s_end))

    def weights(self, phi: ArrayLike) -> NDArray[np.float64]:
        """Normalised weights ``h (n, K)`` of the Gaussians at phases ``phi (n,)`` (eq. 1)."""
        self._check_fitted()
        p = check_array("phi", phi, ndim=None).reshape(-1)
        return phase_weights(p, self.centres_, self.sigma_)

    def acceleration(self, t: float, x: ArrayLike, xd: ArrayLike, duration: float | None = None) -> NDArray[np.float64]:
        """Eq. 8 evaluated directly (reference implementation, not the hot path).

        Angular DoFs take wrapped differences :math:`\\mathrm{wrap}(\\mu_i - x)`.
        """
        self._check_fitted()
        D = self.n_dofs_
        x = check_array("x", x, shape=(D,))
        xd = check_array("xd", xd, shape=(D,))
        T = self.duration_ if duration is None else check_positive("duration", duration)
        n = self.duration_ / T
        phi = min(t / T, float(self.centres_.max()) + PHI_TAIL_WIDTHS * self.sigma_)
        h = phase_weights(np.array([phi]), self.centres_, self.sigma_)[0]
        diff = self.mu_ - x[None, :]
        if self.angular_.any():
            diff[:, self.angular_] = wrap_angle(diff[:, self.angular_])
        acc: NDArray[np.float64] = np.einsum("k,kij,kj->i", h, self.stiffness_, diff) * n * n
        acc -= np.einsum("k,kij,j->i", h, self.damping_, xd) * n
        return acc

    def _build_engine(self, duration: float, x0: NDArray[np.float64] | None = None) -> Engine:
        return engine_from_fit(self._attractor_fit(), self.angular_, duration, x0 if self.adapt_start else None)

    def _start_engine(self, x0: NDArray[np.float64]) -> Engine:
        """Engine for the run that starts at ``x0`` (first step after reset)."""
        eng = self._engine = self._build_engine(self._run_duration, x0)
        self._pending = False
        return eng

    def reset(self, duration: float | None = None) -> AttractorDMP:
        """Restart the closed loop at ``t = 0`` (``s = 1``).

        Parameters
        ----------
        duration : float, default=None
            Duration of the reproduction, s; the model is time-scaled to it
            (stiffness by :math:`(T/\\text{duration})^2`, damping by
            :math:`T/\\text{duration}`); ``None`` uses ``duration_``.
        """
        self._check_fitted()
        T = self.duration_ if duration is None else check_positive("duration", duration)
        self._run_duration = T
        self._engine = self._build_engine(T)
        self._pending = bool(self.adapt_start)
        self._ref: NDArray[np.float64] | None = None
        self._shape = (self.n_dofs_,)
        return self

    def step(
        self, x: ArrayLike, xd: ArrayLike, dt: float, phase_rate: float = 1.0
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """One closed-loop control step.

        Computes the acceleration of eq. 8 at the current time from the
        *measured* state, integrates it over ``dt`` (semi-implicit Euler:
        :math:`\\dot x' = \\dot x + \\ddot x\\,dt`, :math:`x' = x + \\dot x'\\,dt`)
        and advances the canonical system by ``phase_rate * dt``.

        Parameters
        ----------
        x : ndarray, shape (D,)
            Measured position (angles in rad, any branch).
        xd : ndarray, shape (D,)
            Measured velocity.
        dt : float
            Control period, s (> 0).
        phase_rate : float, default 1.0
            Pace of the canonical system in ``[0, 1000]``: the phase advances
            by ``phase_rate * dt``.  A coupling term below 1 slows the movement
            down (phase stopping, :class:`~cogskills.execution.PhaseStopping`);
            0 holds the phase where it is.

        Returns
        -------
        x_cmd : ndarray, shape (D,)
            Commanded next position; angular DoFs wrapped into ``[-pi, pi)``.
        xd_cmd : ndarray, shape (D,)
            Commanded next velocity: the set-point for a velocity controller.
        """
        eng = self._engine
        if eng is None:
            self._check_fitted()
            eng = cast(Engine, self.reset()._engine)
        return fast_step(self, eng, x, xd, dt, phase_rate)

    def rollout(
        self,
        x0: ArrayLike,
        duration: float | None = None,
        dt: float = 0.01,
        xd0: ArrayLike | None = None,
        *,
        horizon: float | None = None,
    ) -> NDArray[np.float64]:
        """Open-loop reproduction from ``x0``.

        Parameters
        ----------
        x0 : ndarray, shape (D,)
            Start position.
        duration : float, default=None
            Reproduction time, s; ``None`` uses ``duration_`` (the model is
            time-scaled to it, see :meth:`reset`).
        dt : float, default=0.01
            Integration step, s.
        xd0 : ndarray, shape (D,), default=None
            Start velocity; ``None`` starts at rest.
        horizon : float, default=None
            How long to integrate, s; ``None`` integrates for ``duration``.  Past the
            duration the last attractor (the goal) holds all the weight.

        Returns
        -------
        x : ndarray, shape (n, D)
            Positions at ``t = 0, dt, ..., (n-1) dt`` with
            ``n = floor(horizon / dt) + 1``; angular DoFs wrapped into
            ``[-pi, pi)``.  The same numbers as a loop over :meth:`step`.
        """
        self._check_fitted()
        D = self.n_dofs_
        x0 = check_array("x0", x0, ndim=1)
        if x0.shape != (D,):
            raise ValidationError(f"Expected x0 with {D} elements, got {x0.size}")
        xd0 = np.zeros(D) if xd0 is None else check_array("xd0", xd0, shape=(D,))
        T = self.duration_ if duration is None else check_positive("duration", duration)
        dt = check_positive("dt", dt)
        H = T if horizon is None else check_positive("horizon", horizon)
        n = check_steps(H, dt)
        eng = self._build_engine(T, x0)
        out = rollout_engine(eng, x0, xd0, n, dt)
        if eng.has_angular:
            out[:, eng.angular] = wrap_angle(out[:, eng.angular])
        return out

    # --------------------------------------------------------------- data
    def to_data(self) -> ModelData:
        """The fitted model as :class:`~cogskills.ModelData` (kind ``"dmp"``)."""
        self._check_fitted()
        return ModelData(
            kind="dmp",
            schema_version=DMP_SCHEMA_VERSION,
            params={
                "hyper": _hyper(self),
                "sigma": self.sigma_,
                "duration": self.duration_,
                "dof_names": list(self.dof_names_),
                "n_gaussians": self.n_gaussians_,
                "kp_min_": self.kp_min_,
                "kp_max_": self.kp_max_,
            },
            arrays={
                "centres": self.centres_,
                "mu": self.mu_,
                "stiffness": self.stiffness_,
                "damping": self.damping_,
                "covariances": self.covariances_,
                "goal": self.goal_,
                "start": self.start_,
                "start_basis": self.start_basis_,
                "angular": self.angular_.astype(np.int8),
            },
        )

    @classmethod
    def from_data(cls, data: ModelData) -> AttractorDMP:
        """Rebuild a model written by :meth:`to_data`."""
        check_schema(data, "dmp", DMP_SCHEMA_VERSION)
        try:
            p, a = data.params, data.arrays
            obj = cls(**p["hyper"])
            fit = AttractorFit(
                centres=a["centres"],
                sigma=float(p["sigma"]),
                mu=a["mu"],
                stiffness=a["stiffness"],
                damping=a["damping"],
                covariances=a["covariances"],
                goal=a["goal"],
                duration=float(p["duration"]),
                start=a["start"],
                start_basis=a["start_basis"],
            )
            obj._set_fit(
                fit,
                p["dof_names"],
                np.asarray(a["angular"], bool),
                int(p["n_gaussians"]),
                float(p["kp_min_"]),
                float(p["kp_max_"]),
            )
        except (KeyError, TypeError, ValueError) as exc:
            if isinstance(exc, ValidationError):
                raise
            raise ValidationError(
                f"'dmp' model data is incomplete or malformed ({exc!r}); re-fit and store it again"
            ) from None
        return obj

    def __repr__(self) -> str:
        return f"AttractorDMP(n_gaussians={self.n_gaussians!r}, kp_min={self.kp_min!r}, kp_max={self.kp_max!r})"


def _hyper(m: AttractorDMP) -> dict[str, Any]:
    ng = m.n_gaussians if isinstance(m.n_gaussians, str) else int(m.n_gaussians)
    return {
        "n_gaussians": ng,
        "kp_min": float(m.kp_min),
        "kp_max": float(m.kp_max),
        "width": float(m.width),
        "s_end": float(m.s_end),
        "n_samples": int(m.n_samples),
        "centres": str(m.centres),
        "reg": float(m.reg),
        "adapt_start": bool(m.adapt_start),
        "auto_gaussians": [int(g) for g in m.auto_gaussians],
        "auto_stiffness": [float(s) for s in m.auto_stiffness],
    }
