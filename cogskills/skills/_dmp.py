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

The time-varying part of the dynamics depends on the phase only, so every
per-Gaussian product (:math:`K_i^P`, :math:`K_i^V`, :math:`K_i^P \\mu_i`) is
folded into one affine one-step transition per Gaussian when the model is
built; a closed-loop :meth:`AttractorDMP.step` is then a handful of small
array operations.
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
from ..validation import ValidationError, check_array, check_positive

__all__ = ["AttractorDMP", "DMP_SCHEMA_VERSION"]

logger = logging.getLogger(__name__)

#: layout version of the "dmp" model data
DMP_SCHEMA_VERSION = 1

_TWO_PI = 2.0 * math.pi
#: closed-loop steps whose transitions are computed in one batch
_CHUNK = 128
#: beyond the last centre, the phase is clipped this many widths away; the
#: last Gaussian then holds all the weight (to 1e-10) and nothing underflows
_PHI_TAIL_WIDTHS = 25.0


def wrap_angle(a: NDArray[np.float64]) -> NDArray[np.float64]:
    """Wrap angles (rad) into ``[-pi, pi)``."""
    out: NDArray[np.float64] = np.remainder(np.asarray(a, float) + math.pi, _TWO_PI) - math.pi
    return out


# --------------------------------------------------------------------------
# demonstrations -> resampled trajectories with phase derivatives
# --------------------------------------------------------------------------
class _Prepared:
    """Demonstrations resampled on one phase grid.

    ``X`` (M, n, D) positions (angles unwrapped and aligned on demo 0),
    ``dX``, ``ddX`` their first and second derivatives with respect to the
    phase (divide by ``T`` and ``T**2`` for time derivatives), ``durations``
    (M,), ``phi`` (n,).
    """

    def __init__(self, demos: Sequence[Demonstration], n_samples: int) -> None:
        angular = demos[0].angular
        phi = np.linspace(0.0, 1.0, n_samples)
        X = np.empty((len(demos), n_samples, demos[0].n_dofs))
        ref0 = None
        for m, d in enumerate(demos):
            x = np.array(d.x, dtype=float)
            if angular.any():
                x[:, angular] = np.unwrap(x[:, angular], axis=0)
                if ref0 is None:
                    ref0 = x[0, angular].copy()
                else:  # same 2*pi branch as demo 0, so averages never cancel
                    x[:, angular] -= _TWO_PI * np.round((x[0, angular] - ref0) / _TWO_PI)
            s = (d.t - d.t[0]) / (d.t[-1] - d.t[0])
            for j in range(x.shape[1]):
                X[m, :, j] = np.interp(phi, s, x[:, j])
        h = phi[1] - phi[0]
        self.phi = phi
        self.X = X
        self.dX = np.gradient(X, h, axis=1, edge_order=2)
        self.ddX = np.gradient(self.dX, h, axis=1, edge_order=2)
        self.durations = np.array([d.duration for d in demos], float)
        self.angular = np.asarray(angular, bool)


def _phase_weights(phi: NDArray[np.float64], centres: NDArray[np.float64], sigma: float) -> NDArray[np.float64]:
    """Normalised Gaussian weights ``h (n, K)`` at phases ``phi (n,)`` (eq. 1)."""
    z = (phi[:, None] - centres[None, :]) / sigma
    e = -0.5 * z * z
    e -= e.max(axis=1, keepdims=True)
    g = np.exp(e)
    h: NDArray[np.float64] = g / g.sum(axis=1, keepdims=True)
    return h


def _fit_core(
    prep: _Prepared,
    idx: NDArray[np.intp],
    n_gaussians: int,
    width: float,
    kp_min: float,
    kp_max: float,
    centres_mode: str,
    reg: float,
) -> dict[str, Any]:
    """Fit the attractors on the demonstrations ``idx`` of ``prep``."""
    X, dX, ddX = prep.X[idx], prep.dX[idx], prep.ddX[idx]
    M, n, D = X.shape
    T = float(prep.durations[idx].mean())
    xd = (dX / T).reshape(-1, D)
    xdd = (ddX / (T * T)).reshape(-1, D)
    x = X.reshape(-1, D)
    K = n_gaussians
    centres = np.linspace(0.0, 1.0, K)
    sigma = width / (K - 1)
    H = np.tile(_phase_weights(prep.phi, centres, sigma), (M, 1))  # (M n, K)
    goal = X[:, -1, :].mean(axis=0)

    # eq. 3: one scalar stiffness for building Y; Y = xdd/KP + xd KV/KP + x
    kp = kp_min + 0.5 * (kp_max - kp_min)
    kv = 2.0 * math.sqrt(kp)
    Y = xdd / kp + xd * (kv / kp) + x
    mu = np.empty((K, D))
    mu[-1] = goal  # the last attractor sits on the goal (docs/dmp.md)
    mu[:-1] = np.linalg.lstsq(H[:, :-1], Y - H[:, -1:] * goal, rcond=None)[0]

    # eqs. 4-5: per-Gaussian residual covariance of the weighted regression
    Yp = H[:, :, None] * (Y[:, None, :] - mu[None, :, :])  # (N, K, D)
    Yp -= Yp.mean(axis=0, keepdims=True)
    cov = np.einsum("nki,nkj->kij", Yp, Yp) / Yp.shape[0]
    scale = np.trace(np.cov(Y.T).reshape(D, D)) / D
    cov += (reg * scale + 1e-300) * np.eye(D)[None]
    # eqs. 6-7: eigen-decomposition of the inverse covariance, eigenvalues
    # rescaled (over all Gaussians) into [kp_min, kp_max]
    evals, V = np.linalg.eigh(cov)
    lam = 1.0 / evals
    lo, hi = lam.min(), lam.max()
    if hi - lo <= 1e-12 * hi:
        Dk = np.full_like(lam, kp)
    else:
        Dk = kp_min + (kp_max - kp_min) * (lam - lo) / (hi - lo)
    Kp = np.einsum("kij,kj,klj->kil", V, Dk, V)
    Kv = np.einsum("kij,kj,klj->kil", V, 2.0 * np.sqrt(Dk), V)

    if centres_mode == "consistent":
        # centres such that the reproduction with these K_i reproduces the
        # demonstrations' accelerations best (least squares, goal pinned)
        Hx = H[:, :, None, None] * Kp[None]  # (N, K, D, D)
        rhs = xdd + np.einsum("nk,kij,nj->ni", H, Kv, xd) + np.einsum("nk,kij,nj->ni", H, Kp, x)
        rhs -= np.einsum("nij,j->ni", Hx[:, -1], goal)
        A = Hx[:, :-1].transpose(0, 2, 1, 3).reshape(-1, (K - 1) * D)
        sol = np.linalg.lstsq(A, rhs.reshape(-1), rcond=None)[0]
        mu[:-1] = sol.reshape(K - 1, D)
    # start adaptation basis B (K, D, D): centres of the displacement field
    # f(phi) e_d, f = 1 - 3 phi^2 + 2 phi^3, which moves a demonstration's
    # start by e_d and fades out at the goal with zero slope at both ends;
    # the fit is linear in the data, so a start offset delta moves the
    # centres by B @ delta (docs/dmp.md)
    H0 = H[:n]
    ph = prep.phi
    eye = np.eye(D)[None]
    fade = (1.0 - 3 * ph**2 + 2 * ph**3)[:, None, None] * eye  # (n, D [dof], D [basis])
    fade_d = ((-6 * ph + 6 * ph**2) / T)[:, None, None] * eye
    fade_dd = ((-6 + 12 * ph) / (T * T))[:, None, None] * eye
    B = np.zeros((K, D, D))
    if centres_mode == "consistent":
        rhs = fade_dd + np.einsum("nk,kij,njb->nib", H0, Kv, fade_d) + np.einsum("nk,kij,njb->nib", H0, Kp, fade)
        A0 = (H0[:, :-1, None, None] * Kp[None, :-1]).transpose(0, 2, 1, 3).reshape(-1, (K - 1) * D)
        sol = np.linalg.lstsq(A0, rhs.reshape(-1, D), rcond=None)[0]
        B[:-1] = sol.reshape(K - 1, D, D)
    else:
        Yd = (fade_dd / kp + fade_d * (kv / kp) + fade).reshape(n, D * D)
        sol = np.linalg.lstsq(H0[:, :-1], Yd, rcond=None)[0]
        B[:-1] = sol.reshape(K - 1, D, D)
    return {
        "centres": centres,
        "sigma": sigma,
        "mu": mu,
        "Kp": Kp,
        "Kv": Kv,
        "cov": cov,
        "goal": goal,
        "duration": T,
        "start": X[:, 0, :].mean(axis=0),
        "B": B,
    }


# --------------------------------------------------------------------------
# the fast engine shared by AttractorDMP and ParametricDMP
# --------------------------------------------------------------------------
class _Block:
    """Gaussians sharing centres and width: weighted sums of their terms."""

    __slots__ = ("ck", "k", "phi_max", "P", "C", "b", "mu_w", "tab", "tab_dt")

    def __init__(self, centres: NDArray[np.float64], sigma: float, D: int) -> None:
        self.k = math.sqrt(0.5) / sigma
        self.ck = centres * self.k
        self.phi_max = float(centres.max()) + _PHI_TAIL_WIDTHS * sigma
        Kn = centres.shape[0]
        self.P = np.zeros((Kn, D, D))  # stiffness terms (K, D, D)
        self.C = np.zeros((Kn, D, D))  # damping terms (K, D, D)
        self.b = np.zeros((Kn, D))  # K_i mu_i terms (K, D)
        self.mu_w = np.zeros((Kn, D))
        self.tab = np.empty((0, 0))  # one-step maps for tab_dt (none yet)
        self.tab_dt = -1.0


class _Engine:
    """Blend of attractor groups on one phase ``phi = rate * t``.

    ``parts`` holds, per group, ``(centres, sigma, Kp, Kv, mu, wk, wd, wm)``:
    stiffness terms are weighted by ``wk``, damping by ``wd`` and the centre
    used to align angles by ``wm``.  Groups with the same centres and width
    share one block, so blending J groups costs one group's work per step.
    """

    def __init__(self, parts: Sequence[tuple[Any, ...]], rate: float, angular: NDArray[np.bool_]) -> None:
        blocks: dict[tuple[bytes, float], _Block] = {}
        D = parts[0][4].shape[1]
        for centres, sigma, Kp, Kv, mu, wk, wd, wm in parts:
            key = (np.asarray(centres).tobytes(), float(sigma))
            blk = blocks.get(key)
            if blk is None:
                blk = blocks[key] = _Block(np.asarray(centres, float), float(sigma), D)
            blk.P += wk * Kp
            blk.C += wd * Kv
            blk.b += wk * np.einsum("kij,kj->ki", Kp, mu)
            blk.mu_w += wm * mu
        self.blocks = list(blocks.values())
        self.D = D
        self.rate = float(rate)
        self.angular = np.asarray(angular, bool)
        self.has_angular = bool(self.angular.any())
        self.ang_idx = tuple(int(i) for i in np.flatnonzero(self.angular))
        b0 = self.blocks[0]
        h0 = _phase_weights(np.zeros(1), b0.ck / b0.k, math.sqrt(0.5) / b0.k)[0]
        self.ref0 = h0 @ b0.mu_w + sum(
            _phase_weights(np.zeros(1), b.ck / b.k, math.sqrt(0.5) / b.k)[0] @ b.mu_w for b in self.blocks[1:]
        )
        self.v = np.ones(2 * D + 1)
        self.vx = self.v[:D]
        self.vv = self.v[D : 2 * D]
        self.D2 = 2 * D
        self.t0 = 0.0
        self.dt = -1.0
        self.k = 0
        self.chunk: NDArray[np.float64] = np.empty((0, 0, 0))  # filled by the first step

    # one-step affine transitions, per Gaussian, for a time step dt
    def _table(self, blk: _Block, dt: float, first: bool) -> NDArray[np.float64]:
        if blk.tab_dt == dt:
            return blk.tab
        D = self.D
        Kn = blk.P.shape[0]
        T = np.zeros((Kn, 2 * D, 2 * D + 1))
        # semi-implicit Euler: xd' = xd + dt (b - P x - C xd); x' = x + dt xd'
        T[:, D:, :D] = -dt * blk.P
        T[:, D:, D : 2 * D] = -dt * blk.C
        T[:, D:, 2 * D] = dt * blk.b
        T[:, :D, :] = dt * T[:, D:, :]
        if first:
            eye = np.eye(D)
            T[:, D:, D : 2 * D] += eye
            T[:, :D, :D] += eye
            T[:, :D, D : 2 * D] += dt * eye
        flat = T.reshape(Kn, -1)
        blk.tab = flat
        blk.tab_dt = dt
        return flat

    def transitions(self, t: NDArray[np.floating[Any]], dt: float) -> NDArray[np.float64]:
        """Affine maps ``(n, 2D, 2D+1)`` from ``[x, xd, 1]`` at ``t`` to ``t + dt``."""
        D = self.D
        out = np.zeros((t.size, 2 * D, 2 * D + 1))
        for j, blk in enumerate(self.blocks):
            tab = self._table(blk, dt, j == 0)
            phi = np.minimum(t * self.rate, blk.phi_max)
            H = _phase_weights(phi, blk.ck / blk.k, math.sqrt(0.5) / blk.k)
            out += (H @ tab).reshape(t.size, 2 * D, 2 * D + 1)
        return out

    def _refill(self, dt: float) -> None:
        """Transitions of the next ``_CHUNK`` steps of length ``dt`` (exact)."""
        self.t0 += self.k * self.dt if self.dt > 0 else 0.0
        self.dt = dt
        self.k = 0
        D2 = 2 * self.D
        chunk = np.empty((_CHUNK, D2 + 1, D2 + 1))
        chunk[:, :D2] = self.transitions(self.t0 + np.arange(_CHUNK) * dt, dt)
        chunk[:, D2] = 1.0  # last output: the sum of the inputs, a finite check for free
        self.chunk = chunk

    def step(self, x: NDArray[np.float64], xd: NDArray[np.float64], dt: float) -> NDArray[np.float64]:
        """``[x', xd', sum]`` (2D+1,) after one step of ``dt`` from the engine's clock.

        ``sum`` is the sum of ``[x, xd, 1]``: finite exactly when the inputs are.

        Transitions are computed ``_CHUNK`` steps at a time for the current
        ``dt``; a step is then one small matrix-vector product.
        """
        k = self.k
        if dt != self.dt or k >= _CHUNK:
            self._refill(dt)
            k = 0
        self.k = k + 1
        v = self.v
        D = self.D
        v[:D] = x
        v[D : 2 * D] = xd
        out: NDArray[np.float64] = self.chunk[k].dot(v)
        return out

    def step_scaled(
        self, x: NDArray[np.float64], xd: NDArray[np.float64], dt: float, rate: float
    ) -> NDArray[np.float64]:
        """Like :meth:`step`, with the canonical clock advanced by ``rate * dt`` instead of ``dt``.

        The dynamics are integrated over ``dt`` with the weights of the phase
        reached so far; only the clock moves slower (``rate < 1``) or faster.
        One transition is computed for this step (no batch: the clock is no
        longer on a regular grid).
        """
        t = self.time
        v = self.v
        D = self.D
        v[:D] = x
        v[D : 2 * D] = xd
        out = np.empty(2 * D + 1)
        out[: 2 * D] = self.transitions(np.array([t]), dt)[0].dot(v)
        out[2 * D] = float(v.sum())
        self.t0 = t + rate * dt
        self.k = 0
        self.dt = -1.0  # the next regular step refills its batch from t0
        return out

    @property
    def time(self) -> float:
        """Seconds of canonical time since the start of the run."""
        return self.t0 + self.k * self.dt if self.dt > 0 else self.t0


def _check_demos(demos: Iterable[Demonstration], what: str = "demos") -> list[Demonstration]:
    if isinstance(demos, Demonstration):
        demos = [demos]
    try:
        demos = list(demos)
    except TypeError:
        raise ValidationError(f"{what} must be a list of Demonstration objects") from None
    if not demos:
        raise ValidationError(f"{what} is empty; pass at least one Demonstration")
    for i, d in enumerate(demos):
        if not isinstance(d, Demonstration):
            raise ValidationError(
                f"{what}[{i}] is a {type(d).__name__}, not a Demonstration; wrap the arrays in cogskills.Demonstration"
            )
        if d.n_samples < 3:
            raise ValidationError(
                f"{what}[{i}] has {d.n_samples} samples; a DMP needs at least 3 per demonstration for accelerations"
            )
        if d.dof_names != demos[0].dof_names:
            raise ValidationError(
                f"{what}[{i}] has DoFs {d.dof_names}, {what}[0] has {demos[0].dof_names}; "
                f"every demonstration of one skill needs the same DoFs"
            )
        if not np.array_equal(d.angular, demos[0].angular):
            raise ValidationError(
                f"{what}[{i}] flags angular DoFs {d.angular.tolist()}, {what}[0] flags "
                f"{demos[0].angular.tolist()}; mark the same DoFs as angles in every demonstration"
            )
    return demos


def _rollout_rmse(
    fit: dict[str, Any], X: NDArray[np.float64], duration: float, angular: NDArray[np.bool_], adapt: bool
) -> float:
    """Mean distance between a reproduction from ``X[0]`` and ``X`` (n, D)."""
    n = X.shape[0]
    dt = duration / (n - 1)
    eng = _engine_from_fit(fit, angular, duration, X[0] if adapt else None)
    Y = _rollout_engine(eng, X[0], np.zeros(X.shape[1]), n, dt)
    diff = Y - X
    if angular.any():
        diff[:, angular] = wrap_angle(diff[:, angular])
    return float(np.sqrt((diff * diff).sum(axis=1)).mean())


def _adapted_centres(
    fit: dict[str, Any],
    angular: NDArray[np.bool_],
    x0: NDArray[np.float64] | None,
    shift: NDArray[np.float64] | None = None,
) -> NDArray[np.float64]:
    """Centres moved for a start at ``x0``: ``mu + B (x0 - start)`` (docs/dmp.md)."""
    mu: NDArray[np.float64] = fit["mu"] if shift is None else fit["mu"] + shift
    if x0 is None:
        return mu
    start = fit["start"] if shift is None else fit["start"] + shift
    delta = np.asarray(x0, float) - start
    if angular.any():
        delta[angular] = wrap_angle(delta[angular])
    moved: NDArray[np.float64] = mu + fit["B"] @ delta
    return moved


def _engine_from_fit(
    fit: dict[str, Any], angular: NDArray[np.bool_], duration: float, x0: NDArray[np.float64] | None = None
) -> _Engine:
    n = fit["duration"] / duration  # time-scaling factor (docs/dmp.md)
    mu = _adapted_centres(fit, angular, x0)
    part = (fit["centres"], fit["sigma"], fit["Kp"], fit["Kv"], mu, n * n, n, 1.0)
    return _Engine([part], 1.0 / duration, angular)


def _rollout_engine(
    eng: _Engine, x0: NDArray[np.float64], xd0: NDArray[np.float64], n: int, dt: float
) -> NDArray[np.float64]:
    """Positions (n, D) from ``x0`` at ``t = 0, dt, ..., (n-1) dt`` (unwrapped)."""
    D = eng.D
    x0 = np.array(x0, float)
    if eng.has_angular:
        a = eng.angular
        x0[a] = eng.ref0[a] + wrap_angle(x0[a] - eng.ref0[a])
    out = np.empty((n, D))
    out[0] = x0
    if n == 1:
        return out
    t = np.arange(n - 1) * dt
    V = np.ones((n, 2 * D + 1))  # rows [x, xd, 1]
    V[0, :D] = x0
    V[0, D : 2 * D] = xd0
    chunk = max(1, 2_000_000 // (2 * D * (2 * D + 1)))
    dot = np.dot
    for s0 in range(0, n - 1, chunk):
        Phi = eng.transitions(t[s0 : s0 + chunk], dt)
        for k in range(Phi.shape[0]):
            i = s0 + k
            dot(Phi[k], V[i], out=V[i + 1, : 2 * D])
    out[1:] = V[1:, :D]
    return out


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
        demos = _check_demos(demos)
        # the least-squares problems are small: threaded BLAS only adds
        # contention (13x slower fits measured on a loaded 2-core machine)
        with threadpool_limits(limits=1, user_api="blas"):
            return self._fit(demos)

    def _fit(self, demos: list[Demonstration]) -> AttractorDMP:
        prep = _Prepared(demos, int(self.n_samples))
        M = len(demos)
        self.cv_scores_ = None
        K, mult = self.n_gaussians, 1.0
        if K == "auto":
            if M < 2:
                logger.info("n_gaussians='auto' needs 2 demonstrations; using 15")
                K = 15
            else:
                K, mult, self.cv_scores_ = self._cross_validate(prep)
        fit = _fit_core(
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

    def _cross_validate(self, prep: _Prepared) -> tuple[int, float, dict[tuple[int, float], float]]:
        M = prep.X.shape[0]
        scores: dict[tuple[int, float], float] = {}
        for K in self.auto_gaussians:
            for mult in self.auto_stiffness:
                errs = []
                for i in range(M):
                    idx = np.array([j for j in range(M) if j != i])
                    fit = _fit_core(
                        prep,
                        idx,
                        int(K),
                        float(self.width),
                        float(self.kp_min) * mult,
                        float(self.kp_max) * mult,
                        self.centres,
                        float(self.reg),
                    )
                    errs.append(
                        _rollout_rmse(fit, prep.X[i], float(prep.durations[i]), prep.angular, bool(self.adapt_start))
                    )
                scores[(int(K), float(mult))] = float(np.mean(errs))
        best = min(scores, key=lambda k: (scores[k], k))
        logger.debug("DMP cross-validation scores %s, best %s", scores, best)
        return best[0], best[1], scores

    def _set_fit(
        self,
        fit: dict[str, Any],
        dof_names: Sequence[str],
        angular: NDArray[np.bool_],
        K: int,
        kmin: float,
        kmax: float,
    ) -> None:
        self.centres_ = np.asarray(fit["centres"], float)
        self.sigma_ = float(fit["sigma"])
        self.mu_ = np.asarray(fit["mu"], float)
        self.stiffness_ = np.asarray(fit["Kp"], float)
        self.damping_ = np.asarray(fit["Kv"], float)
        self.covariances_ = np.asarray(fit["cov"], float)
        self.goal_ = np.asarray(fit["goal"], float)
        self.start_ = np.asarray(fit["start"], float)
        self.start_basis_ = np.asarray(fit["B"], float)
        self.duration_ = float(fit["duration"])
        self.alpha_ = -math.log(float(self.s_end)) / self.duration_
        self.dof_names_ = tuple(dof_names)
        self.angular_ = np.asarray(angular, bool)
        self.n_gaussians_ = K
        self.kp_min_ = kmin
        self.kp_max_ = kmax
        self._engine: _Engine | None = None
        self.reset()

    def _fit_dict(self) -> dict[str, Any]:
        return {
            "centres": self.centres_,
            "sigma": self.sigma_,
            "mu": self.mu_,
            "Kp": self.stiffness_,
            "Kv": self.damping_,
            "cov": self.covariances_,
            "goal": self.goal_,
            "duration": self.duration_,
            "start": self.start_,
            "B": self.start_basis_,
        }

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
        alpha = -math.log(float(self.s_end)) / T
        s = np.exp(-alpha * np.asarray(t, float))  # canonical system, s(0) = 1
        out: NDArray[np.float64] = np.log(s) / math.log(float(self.s_end))
        return out

    def weights(self, phi: ArrayLike) -> NDArray[np.float64]:
        """Normalised weights ``h (n, K)`` of the Gaussians at phases ``phi (n,)`` (eq. 1)."""
        self._check_fitted()
        p = check_array("phi", phi, ndim=None).reshape(-1)
        return _phase_weights(p, self.centres_, self.sigma_)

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
        phi = min(t / T, float(self.centres_.max()) + _PHI_TAIL_WIDTHS * self.sigma_)
        h = _phase_weights(np.array([phi]), self.centres_, self.sigma_)[0]
        diff = self.mu_ - x[None, :]
        if self.angular_.any():
            diff[:, self.angular_] = wrap_angle(diff[:, self.angular_])
        acc: NDArray[np.float64] = np.einsum("k,kij,kj->i", h, self.stiffness_, diff) * n * n
        acc -= np.einsum("k,kij,j->i", h, self.damping_, xd) * n
        return acc

    def _build_engine(self, duration: float, x0: NDArray[np.float64] | None = None) -> _Engine:
        return _engine_from_fit(self._fit_dict(), self.angular_, duration, x0 if self.adapt_start else None)

    def _start_engine(self, x0: NDArray[np.float64]) -> _Engine:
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
            eng = cast(_Engine, self.reset()._engine)
        return _fast_step(self, eng, x, xd, dt, phase_rate)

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
        n = int(math.floor(H / dt + 1e-9)) + 1
        if n > 10_000_000:
            raise ValidationError(f"horizon / dt gives {n} steps; use a larger dt or a shorter horizon")
        eng = self._build_engine(T, x0)
        out = _rollout_engine(eng, x0, xd0, n, dt)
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
            fit = {
                "centres": a["centres"],
                "sigma": float(p["sigma"]),
                "mu": a["mu"],
                "Kp": a["stiffness"],
                "Kv": a["damping"],
                "cov": a["covariances"],
                "goal": a["goal"],
                "duration": float(p["duration"]),
                "start": a["start"],
                "B": a["start_basis"],
            }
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


_F64 = np.dtype(np.float64)
_PI = math.pi
_NDARRAY = np.ndarray
_isfinite = math.isfinite


def _check_rate(phase_rate: Any) -> float:
    """``phase_rate`` as a float in ``[0, 1e3]`` (0 stops the canonical system)."""
    try:
        r = float(phase_rate)
    except (TypeError, ValueError):
        raise ValidationError(f"phase_rate must be a number in [0, 1000], got {phase_rate!r}") from None
    if not (0.0 <= r <= 1e3):
        raise ValidationError(f"phase_rate must lie in [0, 1000] (1 is the learned pace), got {phase_rate!r}")
    return r


def _fast_step(
    model: Any, eng: _Engine, x: Any, xd: Any, dt: Any, phase_rate: Any = 1.0
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Hot path of AttractorDMP.step and ParametricDMP.step.

    Plain float64 arrays of the right shape and a float ``dt`` take a
    straight path (two copies and one matrix-vector product whose extra row
    sums the inputs, a finite check for free; scalar unwrapping of the few
    angular DoFs); anything else goes through validation first.
    """
    shape = model._shape
    if phase_rate != 1.0:
        x, xd, dt = _check_step(shape[0], x, xd, dt)
        return _engine_step(model, eng, x, xd, dt, _check_rate(phase_rate))
    if (
        model._pending
        or type(x) is not _NDARRAY
        or type(xd) is not _NDARRAY
        or x.shape != shape
        or xd.shape != shape
        or x.dtype is not _F64
        or xd.dtype is not _F64
        or type(dt) is not float
        or not dt > 0.0
    ):
        x, xd, dt = _check_step(shape[0], x, xd, dt)
        return _engine_step(model, eng, x, xd, dt)
    k = eng.k
    if dt != eng.dt or k >= _CHUNK:
        eng._refill(dt)
        k = 0
    eng.k = k + 1
    v = eng.v
    eng.vx[...] = x
    eng.vv[...] = xd
    angs = eng.ang_idx
    if angs:  # the measured angle on the branch of the last command
        ref = model._ref
        if ref is None:
            ref = eng.ref0
        for i in angs:
            r = ref[i]
            d = v[i] - r
            if d >= _PI or d < -_PI:
                v[i] = r + ((d + _PI) % _TWO_PI - _PI)
    out = eng.chunk[k].dot(v)
    D = eng.D
    if not _isfinite(out[eng.D2]):
        raise ValidationError(
            "x or xd contains NaN or infinite values (or the state diverged); pass finite measurements and a smaller dt"
        )
    if angs:
        model._ref = out
        xc = out[:D].copy()
        for i in angs:
            xc[i] = (xc[i] + _PI) % _TWO_PI - _PI
        return xc, out[D : eng.D2]
    return out[:D], out[D : eng.D2]


def _check_step(D: int, x: ArrayLike, xd: ArrayLike, dt: Any) -> tuple[Any, Any, float]:
    x = check_array("x", x, ndim=1)
    if x.shape != (D,):
        raise ValidationError(f"Expected x with {D} elements, got {x.size}")
    xd = check_array("xd", xd, ndim=1)
    if xd.shape != (D,):
        raise ValidationError(f"Expected xd with {D} elements, got {xd.size}")
    return x, xd, check_positive("dt", dt)


def _engine_step(
    model: Any, eng: _Engine, x: NDArray[np.float64], xd: NDArray[np.float64], dt: float, rate: float = 1.0
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """General path of a step: start adaptation, angle unwrapping, a scaled phase advance."""
    if model._pending:
        eng = model._start_engine(x)
    D = eng.D
    if eng.has_angular:
        a = eng.angular
        ref = model._ref if model._ref is not None else eng.ref0
        x = x.copy()
        x[a] = ref[a] + wrap_angle(x[a] - ref[a])
    out = eng.step(x, xd, dt) if rate == 1.0 else eng.step_scaled(x, xd, dt, rate)
    if not math.isfinite(out[eng.D2]):
        raise ValidationError(
            "x or xd contains NaN or infinite values (or the state diverged); pass finite measurements and a smaller dt"
        )
    x_cmd = out[:D]
    xd_cmd = out[D : 2 * D]
    if eng.has_angular:
        model._ref = x_cmd.copy()
        x_cmd = x_cmd.copy()
        x_cmd[eng.angular] = wrap_angle(x_cmd[eng.angular])
    return x_cmd, xd_cmd
