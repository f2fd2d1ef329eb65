"""Reproduction engine shared by AttractorDMP and ParametricDMP (Carrera et al., eqs. 8, 12).

The time-varying part of the dynamics depends on the phase only, so every
per-Gaussian product (:math:`K_i^P`, :math:`K_i^V`, :math:`K_i^P \\mu_i`) is
folded into one affine one-step transition per Gaussian when the engine is
built; a closed-loop step is then a handful of small array operations, and an
open-loop rollout a chain of small matrix-vector products.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..geometry import TWO_PI, wrap_angle
from ..validation import ValidationError, check_array, check_positive
from ._dmp_basis import PHI_TAIL_WIDTHS, phase_weights
from ._dmp_fit import AttractorFit

__all__ = [
    "CHUNK",
    "BlendPart",
    "Engine",
    "adapted_centres",
    "check_rate",
    "engine_from_fit",
    "fast_step",
    "rollout_engine",
]

#: closed-loop steps whose transitions are computed in one batch
CHUNK = 128
#: one group of a blend: ``(centres, sigma, stiffness, damping, mu, w_stiffness, w_damping, w_mu)``
BlendPart = tuple[Any, ...]

_NOT_FINITE = (
    "x or xd contains NaN or infinite values (or the state diverged); pass finite measurements and a smaller dt"
)


class _Block:
    """Gaussians sharing centres and width: weighted sums of their terms."""

    __slots__ = (
        "scaled_centres",
        "inv_width",
        "phi_max",
        "stiffness",
        "damping",
        "pull",
        "weighted_mu",
        "table",
        "table_dt",
    )

    def __init__(self, centres: NDArray[np.float64], sigma: float, D: int) -> None:
        #: 1 / (sqrt(2) sigma), and the centres times it
        self.inv_width = math.sqrt(0.5) / sigma
        self.scaled_centres = centres * self.inv_width
        self.phi_max = float(centres.max()) + PHI_TAIL_WIDTHS * sigma
        Kn = centres.shape[0]
        self.stiffness = np.zeros((Kn, D, D))  # stiffness terms (K, D, D)
        self.damping = np.zeros((Kn, D, D))  # damping terms (K, D, D)
        self.pull = np.zeros((Kn, D))  # K_i mu_i terms (K, D)
        self.weighted_mu = np.zeros((Kn, D))
        self.table = np.empty((0, 0))  # one-step maps for table_dt (none yet)
        self.table_dt = -1.0

    def weights(self, phi: NDArray[np.float64]) -> NDArray[np.float64]:
        """Normalised weights ``(n, K)`` of the block's Gaussians at phases ``phi (n,)``."""
        return phase_weights(phi, self.scaled_centres / self.inv_width, math.sqrt(0.5) / self.inv_width)


class Engine:
    """Blend of attractor groups on one phase ``phi = rate * t``.

    Parameters
    ----------
    parts : sequence of BlendPart
        Per group ``(centres, sigma, Kp, Kv, mu, wk, wd, wm)``: stiffness terms
        are weighted by ``wk``, damping by ``wd`` and the centre used to align
        angles by ``wm``.  Groups with the same centres and width share one
        block, so blending J groups costs one group's work per step.
    rate : float
        Phase per second, ``1 / duration``.
    angular : ndarray of bool, shape (D,)
        Angular DoFs.
    """

    def __init__(self, parts: Sequence[BlendPart], rate: float, angular: NDArray[np.bool_]) -> None:
        blocks: dict[tuple[bytes, float], _Block] = {}
        D = parts[0][4].shape[1]
        for centres, sigma, Kp, Kv, mu, wk, wd, wm in parts:
            key = (np.asarray(centres).tobytes(), float(sigma))
            blk = blocks.get(key)
            if blk is None:
                blk = blocks[key] = _Block(np.asarray(centres, float), float(sigma), D)
            blk.stiffness += wk * Kp
            blk.damping += wd * Kv
            blk.pull += wk * np.einsum("kij,kj->ki", Kp, mu)
            blk.weighted_mu += wm * mu
        self.blocks = list(blocks.values())
        self.n_dofs = D
        self.rate = float(rate)
        self.angular = np.asarray(angular, bool)
        self.has_angular = bool(self.angular.any())
        self.angular_idx = tuple(int(i) for i in np.flatnonzero(self.angular))
        b0 = self.blocks[0]
        h0 = b0.weights(np.zeros(1))[0]
        #: the blended centre at t = 0: the branch angles are aligned on before the first command
        self.start_reference = h0 @ b0.weighted_mu + sum(
            b.weights(np.zeros(1))[0] @ b.weighted_mu for b in self.blocks[1:]
        )
        #: input vector ``[x, xd, 1]`` of a step, and views on its two parts
        self.state = np.ones(2 * D + 1)
        self.state_x = self.state[:D]
        self.state_xd = self.state[D : 2 * D]
        self.n_state = 2 * D
        #: canonical time at the start of the current batch, its step and the steps taken in it
        self.batch_start = 0.0
        self.batch_dt = -1.0
        self.batch_pos = 0
        self.batch: NDArray[np.float64] = np.empty((0, 0, 0))  # filled by the first step

    def _table(self, blk: _Block, dt: float, first: bool) -> NDArray[np.float64]:
        """One-step affine transitions of every Gaussian of ``blk`` for a time step ``dt``."""
        if blk.table_dt == dt:
            return blk.table
        D = self.n_dofs
        Kn = blk.stiffness.shape[0]
        T = np.zeros((Kn, 2 * D, 2 * D + 1))
        # semi-implicit Euler: xd' = xd + dt (b - P x - C xd); x' = x + dt xd'
        T[:, D:, :D] = -dt * blk.stiffness
        T[:, D:, D : 2 * D] = -dt * blk.damping
        T[:, D:, 2 * D] = dt * blk.pull
        T[:, :D, :] = dt * T[:, D:, :]
        if first:
            eye = np.eye(D)
            T[:, D:, D : 2 * D] += eye
            T[:, :D, :D] += eye
            T[:, :D, D : 2 * D] += dt * eye
        flat = T.reshape(Kn, -1)
        blk.table = flat
        blk.table_dt = dt
        return flat

    def transitions(self, t: NDArray[np.floating[Any]], dt: float) -> NDArray[np.float64]:
        """Affine maps ``(n, 2D, 2D+1)`` from ``[x, xd, 1]`` at ``t`` to ``t + dt``."""
        D = self.n_dofs
        out = np.zeros((t.size, 2 * D, 2 * D + 1))
        for j, blk in enumerate(self.blocks):
            tab = self._table(blk, dt, j == 0)
            phi = np.minimum(t * self.rate, blk.phi_max)
            H = blk.weights(phi)
            out += (H @ tab).reshape(t.size, 2 * D, 2 * D + 1)
        return out

    def refill(self, dt: float) -> None:
        """Transitions of the next ``CHUNK`` steps of length ``dt`` (exact)."""
        self.batch_start += self.batch_pos * self.batch_dt if self.batch_dt > 0 else 0.0
        self.batch_dt = dt
        self.batch_pos = 0
        D2 = 2 * self.n_dofs
        batch = np.empty((CHUNK, D2 + 1, D2 + 1))
        batch[:, :D2] = self.transitions(self.batch_start + np.arange(CHUNK) * dt, dt)
        batch[:, D2] = 1.0  # last output: the sum of the inputs, a finite check for free
        self.batch = batch

    def step(self, x: NDArray[np.float64], xd: NDArray[np.float64], dt: float) -> NDArray[np.float64]:
        """``[x', xd', sum]`` (2D+1,) after one step of ``dt`` from the engine's clock.

        ``sum`` is the sum of ``[x, xd, 1]``: finite exactly when the inputs are.

        Transitions are computed ``CHUNK`` steps at a time for the current
        ``dt``; a step is then one small matrix-vector product.
        """
        k = self.batch_pos
        if dt != self.batch_dt or k >= CHUNK:
            self.refill(dt)
            k = 0
        self.batch_pos = k + 1
        v = self.state
        D = self.n_dofs
        v[:D] = x
        v[D : 2 * D] = xd
        out: NDArray[np.float64] = self.batch[k].dot(v)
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
        v = self.state
        D = self.n_dofs
        v[:D] = x
        v[D : 2 * D] = xd
        out = np.empty(2 * D + 1)
        out[: 2 * D] = self.transitions(np.array([t]), dt)[0].dot(v)
        out[2 * D] = float(v.sum())
        self.batch_start = t + rate * dt
        self.batch_pos = 0
        self.batch_dt = -1.0  # the next regular step refills its batch from batch_start
        return out

    @property
    def time(self) -> float:
        """Seconds of canonical time since the start of the run."""
        return self.batch_start + self.batch_pos * self.batch_dt if self.batch_dt > 0 else self.batch_start

    def set_time(self, t: float) -> None:
        """Move the canonical clock to ``t`` s (the next step refills its batch from there)."""
        self.batch_start = t


def adapted_centres(
    fit: AttractorFit,
    angular: NDArray[np.bool_],
    x0: NDArray[np.float64] | None,
    shift: NDArray[np.float64] | None = None,
) -> NDArray[np.float64]:
    """Centres moved for a start at ``x0``: ``mu + B (x0 - start)`` (docs/dmp.md).

    ``shift (D,)`` first moves the centres and the start (angles onto another
    :math:`2\\pi` branch).
    """
    mu: NDArray[np.float64] = fit.mu if shift is None else fit.mu + shift
    if x0 is None:
        return mu
    start = fit.start if shift is None else fit.start + shift
    delta = np.asarray(x0, float) - start
    if angular.any():
        delta[angular] = wrap_angle(delta[angular])
    moved: NDArray[np.float64] = mu + fit.start_basis @ delta
    return moved


def engine_from_fit(
    fit: AttractorFit, angular: NDArray[np.bool_], duration: float, x0: NDArray[np.float64] | None = None
) -> Engine:
    """Engine of one DMP time-scaled to ``duration`` s, its centres adapted to ``x0`` if given."""
    n = fit.duration / duration  # time-scaling factor (docs/dmp.md)
    mu = adapted_centres(fit, angular, x0)
    part = (fit.centres, fit.sigma, fit.stiffness, fit.damping, mu, n * n, n, 1.0)
    return Engine([part], 1.0 / duration, angular)


def rollout_engine(
    eng: Engine, x0: NDArray[np.float64], xd0: NDArray[np.float64], n: int, dt: float
) -> NDArray[np.float64]:
    """Positions (n, D) from ``x0`` at ``t = 0, dt, ..., (n-1) dt`` (unwrapped)."""
    D = eng.n_dofs
    x0 = np.array(x0, float)
    if eng.has_angular:
        a = eng.angular
        x0[a] = eng.start_reference[a] + wrap_angle(x0[a] - eng.start_reference[a])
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


def check_steps(horizon: float, dt: float) -> int:
    """Samples ``floor(horizon / dt) + 1`` of a rollout, refused past ten million."""
    n = int(math.floor(horizon / dt + 1e-9)) + 1
    if n > 10_000_000:
        raise ValidationError(f"horizon / dt gives {n} steps; use a larger dt or a shorter horizon")
    return n


_F64 = np.dtype(np.float64)
_PI = math.pi
_NDARRAY = np.ndarray
_isfinite = math.isfinite


def check_rate(phase_rate: Any) -> float:
    """``phase_rate`` as a float in ``[0, 1e3]`` (0 stops the canonical system)."""
    try:
        r = float(phase_rate)
    except (TypeError, ValueError):
        raise ValidationError(f"phase_rate must be a number in [0, 1000], got {phase_rate!r}") from None
    if not (0.0 <= r <= 1e3):
        raise ValidationError(f"phase_rate must lie in [0, 1000] (1 is the learned pace), got {phase_rate!r}")
    return r


def fast_step(
    model: Any, eng: Engine, x: Any, xd: Any, dt: Any, phase_rate: Any = 1.0
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Hot path of AttractorDMP.step and ParametricDMP.step.

    Plain float64 arrays of the right shape and a float ``dt`` take a
    straight path (two copies and one matrix-vector product whose extra row
    sums the inputs, a finite check for free; scalar unwrapping of the few
    angular DoFs); anything else goes through validation first.

    ``model`` carries the run's state: ``_shape`` ``(D,)``, ``_pending``
    (the start is not fixed yet), ``_ref`` (the last command, whose branch
    the measured angles are put on) and ``_start_engine(x0)``.
    """
    shape = model._shape
    if phase_rate != 1.0:
        x, xd, dt = _check_step(shape[0], x, xd, dt)
        return _engine_step(model, eng, x, xd, dt, check_rate(phase_rate))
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
    k = eng.batch_pos
    if dt != eng.batch_dt or k >= CHUNK:
        eng.refill(dt)
        k = 0
    eng.batch_pos = k + 1
    v = eng.state
    eng.state_x[...] = x
    eng.state_xd[...] = xd
    angs = eng.angular_idx
    if angs:  # the measured angle on the branch of the last command
        ref = model._ref
        if ref is None:
            ref = eng.start_reference
        for i in angs:
            r = ref[i]
            d = v[i] - r
            if d >= _PI or d < -_PI:
                v[i] = r + ((d + _PI) % TWO_PI - _PI)
    out = eng.batch[k].dot(v)
    D = eng.n_dofs
    if not _isfinite(out[eng.n_state]):
        raise ValidationError(_NOT_FINITE)
    if angs:
        model._ref = out
        xc = out[:D].copy()
        for i in angs:
            xc[i] = (xc[i] + _PI) % TWO_PI - _PI
        return xc, out[D : eng.n_state]
    return out[:D], out[D : eng.n_state]


def _check_step(D: int, x: ArrayLike, xd: ArrayLike, dt: Any) -> tuple[Any, Any, float]:
    x = check_array("x", x, ndim=1)
    if x.shape != (D,):
        raise ValidationError(f"Expected x with {D} elements, got {x.size}")
    xd = check_array("xd", xd, ndim=1)
    if xd.shape != (D,):
        raise ValidationError(f"Expected xd with {D} elements, got {xd.size}")
    return x, xd, check_positive("dt", dt)


def _engine_step(
    model: Any, eng: Engine, x: NDArray[np.float64], xd: NDArray[np.float64], dt: float, rate: float = 1.0
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """General path of a step: start adaptation, angle unwrapping, a scaled phase advance."""
    if model._pending:
        eng = model._start_engine(x)
    D = eng.n_dofs
    if eng.has_angular:
        a = eng.angular
        # the fast path keeps its whole output [x, xd, sum] as the reference: its first D entries
        ref = (model._ref if model._ref is not None else eng.start_reference)[:D]
        x = x.copy()
        x[a] = ref[a] + wrap_angle(x[a] - ref[a])
    out = eng.step(x, xd, dt) if rate == 1.0 else eng.step_scaled(x, xd, dt, rate)
    if not math.isfinite(out[eng.n_state]):
        raise ValidationError(_NOT_FINITE)
    x_cmd = out[:D]
    xd_cmd = out[D : 2 * D]
    if eng.has_angular:
        model._ref = x_cmd.copy()
        x_cmd = x_cmd.copy()
        x_cmd[eng.angular] = wrap_angle(x_cmd[eng.angular])
    return x_cmd, xd_cmd
