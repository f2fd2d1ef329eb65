"""Learning the attractors of a DMP from demonstrations (Carrera et al., eqs. 3-7).

Demonstrations are resampled on one phase grid (:class:`PreparedDemos`); the
attractor centres come from a weighted least-squares fit (eq. 3), the
stiffness and damping matrices from the eigen-decomposition of the inverse
residual covariances (eqs. 4-7), and a start-adaptation basis moves the
centres for a new start (docs/dmp.md).  Everything here is a pure function of
arrays; :class:`~cogskills.skills.AttractorDMP` is the thin estimator above it.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from ..data import Demonstration
from ..geometry import TWO_PI
from ..validation import ValidationError
from ._dmp_basis import phase_weights

__all__ = ["AttractorFit", "PreparedDemos", "check_demos", "fit_attractors"]


class AttractorFit(NamedTuple):
    """The fitted arrays of one attractor DMP (``K`` attractors, ``D`` DoFs)."""

    centres: NDArray[np.float64]  # (K,) phase centres of the Gaussians
    sigma: float  # phase standard deviation of the Gaussians
    mu: NDArray[np.float64]  # (K, D) attractor centres, mu[-1] the goal
    stiffness: NDArray[np.float64]  # (K, D, D) K_i^P
    damping: NDArray[np.float64]  # (K, D, D) K_i^V
    covariances: NDArray[np.float64]  # (K, D, D) residual covariances
    goal: NDArray[np.float64]  # (D,) mean final state
    duration: float  # mean demonstration duration T, s
    start: NDArray[np.float64]  # (D,) mean first state
    start_basis: NDArray[np.float64]  # (K, D, D) centre shift per unit start offset


class PreparedDemos:
    """Demonstrations resampled on one phase grid.

    Parameters
    ----------
    demos : sequence of Demonstration, length M
        Checked by :func:`check_demos`.
    n_samples : int
        Points ``n`` of the phase grid.

    Attributes
    ----------
    phi : ndarray, shape (n,)
        The phase grid on ``[0, 1]``.
    positions : ndarray, shape (M, n, D)
        Positions; angles unwrapped and on demo 0's :math:`2\\pi` branch.
    phase_velocities, phase_accelerations : ndarray, shape (M, n, D)
        First and second derivatives with respect to the phase (divide by
        ``T`` and ``T**2`` for time derivatives).
    durations : ndarray, shape (M,)
        Durations of the demonstrations, s.
    angular : ndarray of bool, shape (D,)
        Angular DoFs.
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
                    x[:, angular] -= TWO_PI * np.round((x[0, angular] - ref0) / TWO_PI)
            s = (d.t - d.t[0]) / (d.t[-1] - d.t[0])
            for j in range(x.shape[1]):
                X[m, :, j] = np.interp(phi, s, x[:, j])
        h = phi[1] - phi[0]
        self.phi = phi
        self.positions = X
        self.phase_velocities = np.gradient(X, h, axis=1, edge_order=2)
        self.phase_accelerations = np.gradient(self.phase_velocities, h, axis=1, edge_order=2)
        self.durations = np.array([d.duration for d in demos], float)
        self.angular = np.asarray(angular, bool)


def fit_attractors(
    prep: PreparedDemos,
    idx: NDArray[np.intp],
    n_gaussians: int,
    width: float,
    kp_min: float,
    kp_max: float,
    centres_mode: str,
    reg: float,
) -> AttractorFit:
    """Fit the attractors on the demonstrations ``idx`` of ``prep`` (eqs. 3-7).

    Parameters
    ----------
    prep : PreparedDemos
    idx : ndarray of int
        Which demonstrations to fit on.
    n_gaussians : int
        Number ``K >= 2`` of attractors.
    width : float
        Gaussian standard deviation in units of the spacing of the centres.
    kp_min, kp_max : float
        Stiffness range, 1/s^2 (eq. 7).
    centres_mode : {"consistent", "paper"}
        How the centres are solved (see :class:`~cogskills.skills.AttractorDMP`).
    reg : float
        Covariance regularisation relative to the mean variance of ``Y``.

    Returns
    -------
    AttractorFit
    """
    X = prep.positions[idx]
    M, n, D = X.shape
    T = float(prep.durations[idx].mean())
    xd = (prep.phase_velocities[idx] / T).reshape(-1, D)
    xdd = (prep.phase_accelerations[idx] / (T * T)).reshape(-1, D)
    x = X.reshape(-1, D)
    K = n_gaussians
    centres = np.linspace(0.0, 1.0, K)
    sigma = width / (K - 1)
    H = np.tile(phase_weights(prep.phi, centres, sigma), (M, 1))  # (M n, K)
    goal = X[:, -1, :].mean(axis=0)

    # eq. 3: one scalar stiffness for building Y; Y = xdd/KP + xd KV/KP + x
    kp = kp_min + 0.5 * (kp_max - kp_min)
    kv = 2.0 * math.sqrt(kp)
    Y = xdd / kp + xd * (kv / kp) + x
    mu = np.empty((K, D))
    mu[-1] = goal  # the last attractor sits on the goal (docs/dmp.md)
    mu[:-1] = np.linalg.lstsq(H[:, :-1], Y - H[:, -1:] * goal, rcond=None)[0]

    Kp, Kv, cov = _stiffness_from_residuals(H, Y, mu, kp, kp_min, kp_max, reg)
    if centres_mode == "consistent":
        mu[:-1] = _consistent_centres(H, Kp, Kv, x, xd, xdd, goal)
    B = _start_basis(H[:n], prep.phi, T, Kp, Kv, kp, kv, centres_mode == "consistent")
    return AttractorFit(
        centres=centres,
        sigma=sigma,
        mu=mu,
        stiffness=Kp,
        damping=Kv,
        covariances=cov,
        goal=goal,
        duration=T,
        start=X[:, 0, :].mean(axis=0),
        start_basis=B,
    )


def _stiffness_from_residuals(
    H: NDArray[np.float64],
    Y: NDArray[np.float64],
    mu: NDArray[np.float64],
    kp: float,
    kp_min: float,
    kp_max: float,
    reg: float,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Stiffness ``(K, D, D)``, critical damping ``(K, D, D)`` and residual covariances (eqs. 4-7)."""
    D = Y.shape[1]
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
    return Kp, Kv, cov


def _consistent_centres(
    H: NDArray[np.float64],
    Kp: NDArray[np.float64],
    Kv: NDArray[np.float64],
    x: NDArray[np.float64],
    xd: NDArray[np.float64],
    xdd: NDArray[np.float64],
    goal: NDArray[np.float64],
) -> NDArray[np.float64]:
    """Centres ``(K - 1, D)`` whose reproduction with ``Kp, Kv`` matches the accelerations best.

    Least squares with the goal pinned (``centres="consistent"``, docs/dmp.md).
    """
    K, D = Kp.shape[0], Kp.shape[1]
    Hx = H[:, :, None, None] * Kp[None]  # (N, K, D, D)
    rhs = xdd + np.einsum("nk,kij,nj->ni", H, Kv, xd) + np.einsum("nk,kij,nj->ni", H, Kp, x)
    rhs -= np.einsum("nij,j->ni", Hx[:, -1], goal)
    A = Hx[:, :-1].transpose(0, 2, 1, 3).reshape(-1, (K - 1) * D)
    sol = np.linalg.lstsq(A, rhs.reshape(-1), rcond=None)[0]
    out: NDArray[np.float64] = sol.reshape(K - 1, D)
    return out


def _start_basis(
    H0: NDArray[np.float64],
    ph: NDArray[np.float64],
    T: float,
    Kp: NDArray[np.float64],
    Kv: NDArray[np.float64],
    kp: float,
    kv: float,
    consistent: bool,
) -> NDArray[np.float64]:
    """Start adaptation basis ``B (K, D, D)``: the centre shift per unit start offset.

    The centres of the displacement field :math:`f(\\varphi) e_d`,
    :math:`f = 1 - 3\\varphi^2 + 2\\varphi^3`, which moves a demonstration's
    start by :math:`e_d` and fades out at the goal with zero slope at both
    ends; the fit is linear in the data, so a start offset :math:`\\delta`
    moves the centres by :math:`B \\delta` (docs/dmp.md).  ``H0 (n, K)`` are
    the weights on one demonstration's phase grid ``ph (n,)``.
    """
    n = H0.shape[0]
    K, D = Kp.shape[0], Kp.shape[1]
    eye = np.eye(D)[None]
    fade = (1.0 - 3 * ph**2 + 2 * ph**3)[:, None, None] * eye  # (n, D [dof], D [basis])
    fade_d = ((-6 * ph + 6 * ph**2) / T)[:, None, None] * eye
    fade_dd = ((-6 + 12 * ph) / (T * T))[:, None, None] * eye
    B = np.zeros((K, D, D))
    if consistent:
        rhs = fade_dd + np.einsum("nk,kij,njb->nib", H0, Kv, fade_d) + np.einsum("nk,kij,njb->nib", H0, Kp, fade)
        A0 = (H0[:, :-1, None, None] * Kp[None, :-1]).transpose(0, 2, 1, 3).reshape(-1, (K - 1) * D)
        sol = np.linalg.lstsq(A0, rhs.reshape(-1, D), rcond=None)[0]
        B[:-1] = sol.reshape(K - 1, D, D)
    else:
        Yd = (fade_dd / kp + fade_d * (kv / kp) + fade).reshape(n, D * D)
        sol = np.linalg.lstsq(H0[:, :-1], Yd, rcond=None)[0]
        B[:-1] = sol.reshape(K - 1, D, D)
    return B


def check_demos(demos: Iterable[Demonstration], what: str = "demos") -> list[Demonstration]:
    """The demonstrations of one DMP as a list, checked for matching DoFs and enough samples.

    Raises
    ------
    ValidationError
        Naming the first demonstration at fault and the fix.
    """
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
