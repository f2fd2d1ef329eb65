"""Parametric DMP: one attractor DMP per regime, blended (Carrera et al., eqs. 9-12).

Demonstrations are grouped by their regime parameter vector (e.g. the
estimated current force, N); one :class:`~cogskills.skills.AttractorDMP` is
fitted per group ``j`` with parameter :math:`q_j` (the mean regime of its
members) and duration :math:`u_j`.  For a query parameter ``p``:

.. math::

    m_j = \\frac{1/d_j}{\\sum_i 1/d_i},\\quad d_j = \\lVert p - q_j \\rVert
    \\qquad (\\text{eq. 9 generalised; see below})

    n_j = \\frac{u_j}{\\sum_i u_i m_i} \\qquad (\\text{eq. 11})

    \\ddot x = \\sum_j m_j \\sum_i h_{j,i}(\\varphi)
        \\left[ n_j^2 K^P_{j,i} (\\mu_{j,i} - x) - n_j K^V_{j,i} \\dot x \\right]
    \\qquad (\\text{eq. 12, time-scaled})

Every group's canonical system advances at :math:`\\dot s_j = -\\alpha_j n_j
s_j` (eq. 10), so all groups share the phase :math:`\\varphi = t / \\bar u`
with :math:`\\bar u = \\sum_i u_i m_i`.

Eq. 9 as printed, :math:`m_j = 1 - d_j / \\sum_i d_i`, sums to ``J - 1``.
``influence="paper"`` divides it by ``J - 1`` (for ``J = 2`` it equals the
default); the default ``"inverse_distance"`` is the same for ``J = 2`` and,
for any ``J``, gives all the weight to an exactly matching group;
``"inverse_square"`` weights by :math:`1/d_j^2`, which leans harder on the
nearest group.  All are safe for one group, exact matches and equal
distances (docs/dmp.md).

Blending the groups' *velocity* set-points instead of their accelerations
gives the same command: each group's semi-implicit Euler step from the same
measured state ``(x, xd)`` is :math:`\\dot x + \\ddot x_j\\,dt`, and with
:math:`\\sum_j m_j = 1`,
:math:`\\sum_j m_j (\\dot x + \\ddot x_j\\,dt) = \\dot x + (\\sum_j m_j \\ddot x_j)\\,dt`,
the blended acceleration of eq. 12 integrated once.  So one engine serves
both readings (tested against a loop over the groups' own DMPs).
"""

from __future__ import annotations

import logging
import warnings
from collections.abc import Hashable, Iterable, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from sklearn.base import BaseEstimator, clone

from .._serial import ModelData, check_schema, register_model
from ..data import Demonstration
from ..geometry import TWO_PI, wrap_angle
from ..validation import ValidationError, check_array, check_positive
from ._dmp import DMP_SCHEMA_VERSION, AttractorDMP
from ._dmp_engine import Engine, adapted_centres, check_steps, fast_step, rollout_engine
from ._dmp_fit import check_demos

__all__ = ["INFLUENCE_MODES", "ParametricDMP", "PDMP_SCHEMA_VERSION", "influence_weights"]

logger = logging.getLogger(__name__)

#: layout version of the "pdmp" model data
PDMP_SCHEMA_VERSION = 1
#: how distances become influences (see :func:`influence_weights`)
INFLUENCE_MODES = ("inverse_distance", "inverse_square", "paper")
#: the settings of the group DMPs that the constructor took before ``dmp=AttractorDMP(...)``
LEGACY_DMP_KEYWORDS = (
    "n_gaussians",
    "kp_min",
    "kp_max",
    "width",
    "s_end",
    "n_samples",
    "centres",
    "reg",
    "adapt_start",
)
_BAD_MODE = "influence must be 'inverse_distance' or 'paper' (eq. 9), or 'inverse_square'; got {mode}"


def influence_weights(distances: ArrayLike, mode: str = "inverse_distance") -> NDArray[np.float64]:
    """Influences ``m (J,)`` of the groups from distances ``d (J,)`` (eq. 9).

    Parameters
    ----------
    distances : array-like, shape (J,)
        Non-negative distances between the query parameter and each group's.
    mode : {"inverse_distance", "inverse_square", "paper"}, default "inverse_distance"
        ``"inverse_distance"``: :math:`m_j \\propto 1/d_j`; ``"inverse_square"``:
        :math:`m_j \\propto 1/d_j^2`; with either, exact matches (``d_j = 0``)
        share all the weight.  ``"paper"``: eq. 9 divided by ``J - 1``,
        :math:`m_j = (1 - d_j/\\sum_i d_i)/(J - 1)`.

    Returns
    -------
    m : ndarray, shape (J,)
        Non-negative, sums to 1; uniform for equal distances; ``[1.0]`` for
        one group.  No division by zero for any input.
    """
    d = check_array("distances", distances, ndim=1, min_rows=1)
    if np.any(d < 0):
        raise ValidationError("distances must be >= 0; pass Euclidean distances")
    J = d.size
    if J == 1:
        return np.ones(1)
    if mode == "inverse_distance":
        dmin = float(d.min())
        w = (d <= 0.0).astype(float) if dmin <= 0.0 else dmin / d
        return np.asarray(w / w.sum(), float)
    if mode == "inverse_square":
        dmin = float(d.min())
        if dmin <= 0.0:
            w = (d <= 0.0).astype(float)
        else:
            r = dmin / d  # in (0, 1]: no overflow for any distances
            w = r * r
        return np.asarray(w / w.sum(), float)
    if mode == "paper":
        S = float(d.sum())
        if S <= 0.0:
            return np.full(J, 1.0 / J)
        m = 1.0 - d / S
        m = np.clip(m, 0.0, None) / (J - 1)
        return np.asarray(m / m.sum(), float)
    raise ValidationError(_BAD_MODE.format(mode=repr(mode)))


@register_model("pdmp")
class ParametricDMP(BaseEstimator):  # type: ignore[misc]
    """Parametric DMP over groups of demonstrations recorded in different regimes.

    A meta-estimator in the scikit-learn sense: it holds a template
    :class:`~cogskills.skills.AttractorDMP` whose parameters it clones
    (:func:`sklearn.base.clone`) for each regime group.

    Parameters
    ----------
    dmp : AttractorDMP, default=None
        Unfitted template of every group's DMP (``n_gaussians="auto"`` lets
        each group choose its own); ``None`` uses ``AttractorDMP()``.  Its
        ``adapt_start`` also decides, at reproduction, whether the centres
        move for the actual start.
    influence : {"inverse_distance", "inverse_square", "paper"}, default "inverse_distance"
        How distances become influences (see :func:`influence_weights`).  It
        acts at reproduction only, so it may be changed on a fitted model with
        ``set_params(influence=...)`` (the next :meth:`reset` uses it).
    group_radius : float, default 1.0
        With ``groups=None``, demonstrations whose regime vectors lie within
        this distance (complete linkage, regime units, e.g. N) form a group.
    **legacy
        Deprecated: the template's settings given directly
        (``n_gaussians, kp_min, kp_max, width, s_end, n_samples, centres, reg,
        adapt_start``, or ``n_gaussians`` as the first positional argument);
        they build ``dmp=AttractorDMP(...)`` with a :class:`DeprecationWarning`.

    Attributes
    ----------
    groups_ : tuple of str
        Group labels, in the order of the other group attributes.
    params_ : ndarray, shape (J, P)
        Parameter vector :math:`q_j` of each group (mean regime of members).
    durations_ : ndarray, shape (J,)
        Duration :math:`u_j` of each group's DMP, s.
    dmps_ : list of AttractorDMP
        One fitted DMP per group.
    dof_names_, angular_ :
        DoFs of the demonstrations.

    References
    ----------
    A. Carrera, N. Palomeras, N. Hurtós, P. Kormushev, M. Carreras, "Learning
    multiple strategies to perform a valve turning with underwater currents
    using an I-AUV", OCEANS 2015 - Genova, MTS/IEEE, 2015, eqs. 9-12.

    Examples
    --------
    Two regimes (a calm and a strong current, the parameter is the current
    force in N), two demonstrations each; the strong current's strategy goes
    farther:

    >>> import numpy as np
    >>> from cogskills import Demonstration
    >>> from cogskills.skills import AttractorDMP, ParametricDMP
    >>> t = np.linspace(0.0, 2.0, 50)
    >>> def demo(goal, force):
    ...     x = goal * (1.0 - np.cos(np.pi * t / 2.0))[:, None] / 2.0
    ...     return Demonstration(t, x, action="valve-turn", object="valve",
    ...                          grasp="front", regime=[force])
    >>> demos = [demo(1.0, 0.0), demo(1.1, 0.0), demo(2.0, 8.0), demo(2.1, 8.0)]
    >>> model = ParametricDMP(dmp=AttractorDMP(n_gaussians=6))
    >>> model = model.fit(demos, groups=["calm", "calm", "high", "high"])
    >>> model.groups_
    ('calm', 'high')
    >>> model.influences([2.0]).round(3).tolist()
    [0.75, 0.25]
    >>> path = model.rollout([0.0], q=[8.0], dt=0.02)
    >>> bool(abs(path[-1, 0] - 2.05) < 0.05)
    True

    The same skill leaning harder on the nearest group:

    >>> model.set_params(influence="inverse_square").influences([2.0]).round(3).tolist()
    [0.9, 0.1]
    """

    def __init__(
        self,
        dmp: AttractorDMP | None = None,
        *,
        influence: str = "inverse_distance",
        group_radius: float = 1.0,
        **legacy: Any,
    ) -> None:
        if legacy or not (dmp is None or isinstance(dmp, BaseEstimator)):
            dmp = _legacy_template(dmp, legacy)
        self.dmp = dmp
        self.influence = influence
        self.group_radius = group_radius

    def _template(self) -> AttractorDMP:
        """The (unfitted) template of the group DMPs."""
        if self.dmp is None:
            return AttractorDMP()
        if not isinstance(self.dmp, AttractorDMP):
            raise ValidationError(
                f"dmp must be an AttractorDMP (the template of every group's DMP), got {type(self.dmp).__name__}"
            )
        return self.dmp

    @property
    def _adapt_start(self) -> bool:
        return bool(self._template().adapt_start)

    # ------------------------------------------------------------------ fit
    def fit(self, demos: Iterable[Demonstration], groups: Sequence[Hashable] | None = None) -> ParametricDMP:
        """Group the demonstrations and fit one DMP per group.

        Parameters
        ----------
        demos : sequence of Demonstration, length M
            Each with a ``regime`` vector of the same length ``P``.
        groups : sequence of hashable, length M, optional
            Explicit group label per demonstration.  Without it, regime
            vectors closer than ``group_radius`` are grouped automatically.

        Returns
        -------
        self : ParametricDMP
        """
        if self.influence not in INFLUENCE_MODES:
            raise ValidationError(_BAD_MODE.format(mode=repr(self.influence)))
        radius = check_positive("group_radius", self.group_radius)
        template = self._template()
        demos = check_demos(demos)
        R = _regimes(demos)
        names, idx_arr = _group_indices(R, groups, radius)
        dmps, params = [], []
        for j in range(len(names)):
            members = [demos[i] for i in np.flatnonzero(idx_arr == j)]
            dmps.append(clone(template).fit(members))
            params.append(R[idx_arr == j].mean(axis=0))
        self._set_groups(tuple(names), np.asarray(params, float), dmps)
        return self

    def _set_groups(self, names: tuple[str, ...], params: NDArray[np.float64], dmps: list[AttractorDMP]) -> None:
        self.groups_ = names
        self.params_ = params
        self.dmps_ = dmps
        self.durations_ = np.array([m.duration_ for m in dmps], float)
        self.dof_names_ = dmps[0].dof_names_
        self.angular_ = dmps[0].angular_
        # angular centres of every group on the branch of group 0
        self._branch_shifts = []
        a = self.angular_
        for m in dmps:
            shift = np.zeros(m.mu_.shape[1])
            if a.any():
                shift[a] = -TWO_PI * np.round((m.mu_[0, a] - dmps[0].mu_[0, a]) / TWO_PI)
            self._branch_shifts.append(shift)
        self._engine: Engine | None = None
        self._pending = False
        self._ref = None
        self._shape = (len(self.dof_names_),)

    def _check_fitted(self) -> None:
        if not hasattr(self, "dmps_"):
            raise ValidationError("this ParametricDMP is not fitted; call fit(demos) first")

    # ------------------------------------------------------------ blending
    def _check_q(self, q: ArrayLike) -> NDArray[np.float64]:
        P = self.params_.shape[1]
        qa = check_array("q", q)
        qa = np.atleast_1d(qa)
        if qa.shape != (P,):
            raise ValidationError(f"Expected q with {P} elements (the regime vector), got {qa.size}")
        return qa

    def influences(self, q: ArrayLike) -> NDArray[np.float64]:
        """Influence ``m (J,)`` of each group for parameter ``q (P,)``; sums to 1."""
        self._check_fitted()
        qa = self._check_q(q)
        d = np.linalg.norm(self.params_ - qa[None, :], axis=1)
        return influence_weights(d, self.influence)

    def time_advance(self, q: ArrayLike, duration: float | None = None) -> NDArray[np.float64]:
        """Proportional advance ``n (J,)`` of each group's time (eq. 11)."""
        m = self.influences(q)
        total = float(m @ self.durations_) if duration is None else check_positive("duration", duration)
        out: NDArray[np.float64] = self.durations_ / total
        return out

    def _build_engine(self, q: ArrayLike, duration: float | None, x0: NDArray[np.float64] | None = None) -> Engine:
        m = self.influences(q)
        total = float(m @ self.durations_) if duration is None else check_positive("duration", duration)
        n = self.durations_ / total
        start = x0 if self._adapt_start else None
        parts = []
        for j, dmp in enumerate(self.dmps_):
            if m[j] <= 0.0:
                continue
            mu = adapted_centres(dmp._attractor_fit(), self.angular_, start, self._branch_shifts[j])
            parts.append(
                (dmp.centres_, dmp.sigma_, dmp.stiffness_, dmp.damping_, mu, m[j] * n[j] ** 2, m[j] * n[j], m[j])
            )
        return Engine(parts, 1.0 / total, self.angular_)

    def blended_duration(self, q: ArrayLike) -> float:
        """:math:`\\bar u = \\sum_j m_j u_j`, the reproduction's duration for ``q``, s."""
        return float(self.influences(q) @ self.durations_)

    # ------------------------------------------------------------ reproduce
    def reset(self, q: ArrayLike, duration: float | None = None) -> ParametricDMP:
        """Restart the closed loop at ``t = 0`` for regime parameter ``q (P,)``.

        Influences, time advances and the blended per-Gaussian terms are
        computed here once, so :meth:`step` does no blending work.
        ``duration`` overrides :math:`\\bar u` (every group is time-scaled).
        """
        self._check_fitted()
        self._q = self._check_q(q)
        self._run_duration = duration
        self._engine = self._build_engine(self._q, duration)
        self._pending = self._adapt_start
        self._x0: NDArray[np.float64] | None = None
        self._ref = None
        return self

    def _start_engine(self, x0: NDArray[np.float64]) -> Engine:
        """Engine for the run that starts at ``x0`` (first step after reset)."""
        self._x0 = np.array(x0, float)
        self._engine = self._build_engine(self._q, self._run_duration, x0)
        self._pending = False
        return self._engine

    def set_parameter(self, q: ArrayLike) -> ParametricDMP:
        """Change the regime parameter during a run, keeping the phase continuous.

        The influences and time advances are recomputed for ``q (P,)``; the
        phase reached so far is kept (the new blended duration only changes
        how fast it advances from now on), so the commands do not jump in
        time.  Call :meth:`reset` to start a new run instead.
        """
        old = getattr(self, "_engine", None)
        if old is None:
            self._check_fitted()
            raise ValidationError("call reset(q) with the regime parameter before set_parameter()")
        phase = old.time * old.rate
        self._q = self._check_q(q)
        x0 = self._x0  # None until the first step of the run has fixed the start
        eng = self._build_engine(self._q, self._run_duration, x0)
        eng.set_time(phase / eng.rate)
        self._engine = eng
        return self

    def step(
        self, x: ArrayLike, xd: ArrayLike, dt: float, phase_rate: float = 1.0
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """One closed-loop step; see :meth:`AttractorDMP.step` (``phase_rate`` paces the shared phase).

        Returns
        -------
        x_cmd : ndarray, shape (D,)
            Commanded next position (angles wrapped into ``[-pi, pi)``).
        xd_cmd : ndarray, shape (D,)
            Commanded next velocity (the velocity set-point).
        """
        eng = getattr(self, "_engine", None)
        if eng is None:
            self._check_fitted()
            raise ValidationError("call reset(q) with the regime parameter before step()")
        return fast_step(self, eng, x, xd, dt, phase_rate)

    def rollout(
        self,
        x0: ArrayLike,
        q: ArrayLike,
        duration: float | None = None,
        dt: float = 0.01,
        xd0: ArrayLike | None = None,
        *,
        horizon: float | None = None,
    ) -> NDArray[np.float64]:
        """Open-loop reproduction from ``x0 (D,)`` for regime ``q (P,)``.

        Returns positions ``(n, D)`` at ``t = 0, dt, ...`` up to ``horizon``
        (default: the duration, :math:`\\bar u` unless given); the same
        numbers as a loop over :meth:`step` after :meth:`reset`.
        """
        self._check_fitted()
        D = len(self.dof_names_)
        x0 = check_array("x0", x0, ndim=1)
        if x0.shape != (D,):
            raise ValidationError(f"Expected x0 with {D} elements, got {x0.size}")
        xd0 = np.zeros(D) if xd0 is None else check_array("xd0", xd0, shape=(D,))
        eng = self._build_engine(q, duration, x0)
        T = 1.0 / eng.rate
        dt = check_positive("dt", dt)
        H = T if horizon is None else check_positive("horizon", horizon)
        n = check_steps(H, dt)
        out = rollout_engine(eng, x0, xd0, n, dt)
        if eng.has_angular:
            out[:, eng.angular] = wrap_angle(out[:, eng.angular])
        return out

    # --------------------------------------------------------------- data
    def to_data(self) -> ModelData:
        """The fitted model as :class:`~cogskills.ModelData` (kind ``"pdmp"``).

        The template's settings are stored flat in ``params["hyper"]`` beside
        ``influence`` and ``group_radius`` (the layout of schema version 1).
        """
        self._check_fitted()
        arrays: dict[str, NDArray[Any]] = {"params": self.params_}
        subs = []
        for j, m in enumerate(self.dmps_):
            d = m.to_data()
            subs.append({"params": d.params, "schema_version": d.schema_version})
            for k, v in d.arrays.items():
                arrays[f"g{j}:{k}"] = v
        t = self._template()
        hyper = {
            "n_gaussians": t.n_gaussians if isinstance(t.n_gaussians, str) else int(t.n_gaussians),
            "kp_min": float(t.kp_min),
            "kp_max": float(t.kp_max),
            "width": float(t.width),
            "s_end": float(t.s_end),
            "n_samples": int(t.n_samples),
            "centres": str(t.centres),
            "reg": float(t.reg),
            "adapt_start": bool(t.adapt_start),
            "influence": str(self.influence),
            "group_radius": float(self.group_radius),
        }
        return ModelData(
            kind="pdmp",
            schema_version=PDMP_SCHEMA_VERSION,
            params={"hyper": hyper, "groups": list(self.groups_), "dmps": subs},
            arrays=arrays,
        )

    @classmethod
    def from_data(cls, data: ModelData) -> ParametricDMP:
        """Rebuild a model written by :meth:`to_data`."""
        check_schema(data, "pdmp", PDMP_SCHEMA_VERSION)
        try:
            p = data.params
            obj = cls(**_constructor_from_hyper(p["hyper"], p["dmps"]))
            dmps = []
            for j, sub in enumerate(p["dmps"]):
                pre = f"g{j}:"
                arrs = {k[len(pre) :]: v for k, v in data.arrays.items() if k.startswith(pre)}
                dmps.append(
                    AttractorDMP.from_data(
                        ModelData("dmp", int(sub.get("schema_version", DMP_SCHEMA_VERSION)), sub["params"], arrs)
                    )
                )
            params = np.asarray(data.arrays["params"], float)
            if params.shape[0] != len(dmps) or len(p["groups"]) != len(dmps):
                raise ValueError("group count mismatch")
            obj._set_groups(tuple(str(g) for g in p["groups"]), params, dmps)
        except ValidationError:
            raise
        except (KeyError, TypeError, ValueError, IndexError) as exc:
            raise ValidationError(
                f"'pdmp' model data is incomplete or malformed ({exc!r}); re-fit and store it again"
            ) from None
        return obj


def _legacy_template(first: Any, legacy: dict[str, Any]) -> AttractorDMP:
    """``AttractorDMP(**settings)`` from the constructor's former keywords, with a DeprecationWarning."""
    unknown = sorted(set(legacy) - set(LEGACY_DMP_KEYWORDS))
    if unknown:
        raise TypeError(f"ParametricDMP() got unexpected keyword arguments {unknown}")
    settings = dict(legacy)
    if first is not None:
        if "n_gaussians" in settings:
            raise TypeError("ParametricDMP() got multiple values for argument 'n_gaussians'")
        settings["n_gaussians"] = first
    given = ", ".join(f"{k}={settings[k]!r}" for k in LEGACY_DMP_KEYWORDS if k in settings)
    warnings.warn(
        f"ParametricDMP({given}) is deprecated; pass the group DMP's settings as a template: "
        f"ParametricDMP(dmp=AttractorDMP({given}))",
        DeprecationWarning,
        stacklevel=3,
    )
    return AttractorDMP(**settings)


def _constructor_from_hyper(hyper: dict[str, Any], subs: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Constructor keywords of a stored model: the flat ``hyper`` back into a template DMP.

    The template's candidate lists of ``n_gaussians="auto"`` are not in
    ``hyper``; they come from the first group's stored settings.
    """
    settings = {k: v for k, v in hyper.items() if k not in ("influence", "group_radius")}
    sub_hyper = subs[0]["params"].get("hyper", {}) if subs else {}
    for key in ("auto_gaussians", "auto_stiffness"):
        if key in sub_hyper:
            settings[key] = tuple(sub_hyper[key])
    out: dict[str, Any] = {"dmp": AttractorDMP(**settings)}
    for key in ("influence", "group_radius"):
        if key in hyper:
            out[key] = hyper[key]
    return out


def _regimes(demos: Sequence[Demonstration]) -> NDArray[np.float64]:
    """Regime vectors ``(M, P)`` of the demonstrations, checked to exist and agree in length."""
    regimes = []
    for i, d in enumerate(demos):
        if d.regime is None:
            raise ValidationError(
                f"demos[{i}] has no regime vector; give every demonstration a regime "
                f"(e.g. the estimated current force, N)"
            )
        if d.regime.shape != demos[0].regime.shape:  # type: ignore[union-attr]
            raise ValidationError(
                f"Expected demos[{i}].regime with {demos[0].regime.size} elements "  # type: ignore[union-attr]
                f"like demos[0], got {d.regime.size}"
            )
        regimes.append(d.regime)
    return np.asarray(regimes, float)


def _group_indices(
    R: NDArray[np.float64], groups: Sequence[Hashable] | None, radius: float
) -> tuple[list[str], NDArray[np.intp]]:
    """Group names and the group index of each demonstration, in order of first appearance.

    Without ``groups``, regime vectors ``R (M, P)`` are clustered by complete
    linkage at ``radius``.
    """
    M = R.shape[0]
    if groups is None:
        if M == 1:
            labels = np.zeros(1, int)
        else:
            from scipy.cluster.hierarchy import fcluster, linkage
            from scipy.spatial.distance import pdist

            # condensed distances: a square regime matrix is never mistaken for distances
            labels = fcluster(linkage(pdist(R), method="complete"), t=radius, criterion="distance")
        names = [f"g{k}" for k in range(len(set(labels.tolist())))]
        order = {lab: k for k, lab in enumerate(dict.fromkeys(labels.tolist()))}
        idx = [order[lab] for lab in labels.tolist()]
    else:
        groups = list(groups)
        if len(groups) != M:
            raise ValidationError(f"Expected groups with {M} elements (one per demo), got {len(groups)}")
        keys = list(dict.fromkeys(groups))
        names = [str(k) for k in keys]
        if len(set(names)) != len(names):
            raise ValidationError("groups labels must stay distinct as strings; use str labels")
        order_g = {lab: k for k, lab in enumerate(keys)}
        idx = [order_g[g] for g in groups]
    return names, np.asarray(idx)
