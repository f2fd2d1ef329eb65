"""The papers' figures and tables, drawn from our models and runs.

Figures after Carrera et al. (attractors of a DMP and their activations
:math:`h_i(t)`, OCEANS 2015 Fig. 2 and the learning-by-demonstration paper's
Fig. 1), the spread of reproductions per DoF (the learning-by-demonstration
paper's Table 1), and Santos et al. 2013 (Fig. 4, the learned
:math:`P(\\theta_1 \\mid P)`; Figs. 5-7, raw data, GMM and GMR of
:math:`d = f(t)`, :math:`\\theta_i = f(t)`, :math:`\\theta_i = f(d)`).

Every figure is drawn on a matplotlib :class:`~matplotlib.figure.Figure` with
an Agg canvas (no pyplot state, nothing shown) and written as PNG; every
function returns the path it wrote.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._atomic import save_figure
from ..data import Demonstration
from ..geometry import wrap_angle
from ..interpretation import GaussianLikelihood
from ..skills import AttractorDMP, GMMSkill
from ..validation import ValidationError, check_array

__all__ = [
    "SANTOS_FUNCTIONS",
    "encode_functions",
    "phase_gaussians",
    "plot_dmp_attractors",
    "plot_encoding",
    "plot_phase_gaussians",
    "trajectory_spread",
]

#: names of the three functions of Santos et al. eq. 2: d = f(t), theta_j = f(t), theta_j = f(d)
SANTOS_FUNCTIONS: tuple[str, ...] = ("d(t)", "theta(t)", "theta(d)")
_STAGES = ("raw", "gmm", "gmr")


def _figure(width: float, height: float) -> Any:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _save(fig: Any, path: str | os.PathLike[str], dpi: int) -> Path:
    return save_figure(fig, path, dpi=dpi)


# --------------------------------------------------------------- Table 1 (LbD paper)
def trajectory_spread(
    trajectories: Sequence[ArrayLike],
    *,
    angular: ArrayLike | None = None,
    n_points: int = 200,
) -> NDArray[np.float64]:
    """Mean over normalised time of the standard deviation across trajectories, per DoF.

    Carrera et al.'s Table 1 (learning by demonstration applied to underwater
    intervention): each trajectory is resampled at ``n_points`` equally spaced
    instants of its own duration (normalised time ``s`` in ``[0, 1]``), the
    sample standard deviation (``ddof=1``) across trajectories is taken at each
    ``s``, and averaged over ``s``.  Angular DoFs are spread around their
    circular mean, with wrapped deviations, so a yaw near :math:`\\pm\\pi`
    is not counted as :math:`2\\pi` apart.

    Parameters
    ----------
    trajectories : sequence of array-like, each shape (n_i, D)
        At least two trajectories of the same ``D`` DoFs, each at least two
        samples long, finite, sampled uniformly in time.
    angular : array-like of bool, shape (D,), optional
        Which DoFs are angles (rad); none by default.
    n_points : int, default=200
        Samples of the normalised time grid (at least 2).

    Returns
    -------
    spread : ndarray, shape (D,)
        In the DoFs' units.

    Raises
    ------
    ValidationError
        Fewer than two trajectories, mismatched DoF counts, non-finite values.
    """
    if int(n_points) < 2:
        raise ValidationError(f"n_points must be >= 2, got {n_points!r}")
    trajs = [check_array(f"trajectories[{i}]", t, ndim=2, min_rows=2) for i, t in enumerate(trajectories)]
    if len(trajs) < 2:
        raise ValidationError(f"trajectories: a spread needs at least 2 trajectories, got {len(trajs)}")
    D = trajs[0].shape[1]
    for i, t in enumerate(trajs):
        if t.shape[1] != D:
            raise ValidationError(f"trajectories[{i}] has {t.shape[1]} DoFs, trajectories[0] has {D}")
        if not np.all(np.isfinite(t)):
            raise ValidationError(f"trajectories[{i}] holds NaN or inf; drop the samples that were not sensed")
    ang = np.zeros(D, bool) if angular is None else np.asarray(angular, bool).reshape(-1)
    if ang.shape != (D,):
        raise ValidationError(f"angular must have {D} entries (one per DoF), got {ang.size}")
    grid = np.linspace(0.0, 1.0, int(n_points))
    stack = np.empty((len(trajs), grid.size, D))
    for i, t in enumerate(trajs):
        s = np.linspace(0.0, 1.0, t.shape[0])
        for j in range(D):
            col = np.unwrap(t[:, j]) if ang[j] else t[:, j]
            stack[i, :, j] = np.interp(grid, s, col)
    dev = stack - stack.mean(axis=0, keepdims=True)
    if ang.any():
        a = stack[:, :, ang]
        centre = np.arctan2(np.sin(a).mean(axis=0), np.cos(a).mean(axis=0))
        dev[:, :, ang] = wrap_angle(a - centre[None])
    std = np.sqrt((dev**2).sum(axis=0) / (len(trajs) - 1))
    out: NDArray[np.float64] = std.mean(axis=0)
    return out


# ----------------------------------------------------------- Fig. 2 / Fig. 1 (Carrera)
def plot_dmp_attractors(
    dmp: AttractorDMP,
    demos: Sequence[Demonstration],
    path: str | os.PathLike[str],
    *,
    dofs: tuple[int, int] = (0, 1),
    reproduction: ArrayLike | None = None,
    title: str = "",
    dpi: int = 90,
) -> Path:
    """Demonstrations, one reproduction and the attractors in a plane; their activations below.

    The layout of Carrera et al.'s Fig. 2 (OCEANS 2015) and Fig. 1 (learning
    by demonstration): the top panel shows the demonstrations (black) in the
    plane of two DoFs, one reproduction (red) and the attractor centres
    :math:`\\mu_i` (numbered); the bottom panel the normalised activation
    :math:`h_i(t)` of each of the ``K`` Gaussians over the model's duration
    (eq. 1), one line each.

    Parameters
    ----------
    dmp : AttractorDMP
        Fitted.
    demos : sequence of Demonstration
        What it was fitted on (the same DoFs).
    path : path
        PNG to write.
    dofs : (int, int), default=(0, 1)
        The two DoFs of the plane (columns of ``x``).
    reproduction : array-like, shape (n, D), optional
        A reproduction to draw; by default the model's open-loop rollout from
        the first demonstration's start.
    title : str, default=""
    dpi : int, default=90

    Returns
    -------
    Path
        The PNG written.
    """
    D = dmp.n_dofs_
    i, j = (int(v) for v in dofs)
    if not (0 <= i < D and 0 <= j < D) or i == j:
        raise ValidationError(f"dofs must be two distinct DoF indices in 0..{D - 1}, got {dofs!r}")
    if not demos:
        raise ValidationError("demos is empty; pass the demonstrations the DMP was fitted on")
    for k, d in enumerate(demos):
        if d.n_dofs != D:
            raise ValidationError(f"demos[{k}] has {d.n_dofs} DoFs, the DMP {D}")
    if reproduction is None:
        rep = dmp.rollout(demos[0].x[0], dt=max(dmp.duration_ / 400.0, 1e-3))
    else:
        rep = check_array("reproduction", reproduction, ndim=2, min_rows=2)
        if rep.shape[1] != D:
            raise ValidationError(f"reproduction has {rep.shape[1]} DoFs, the DMP {D}")
    names = demos[0].dof_names
    fig = _figure(6.0, 6.4)
    top, bottom = fig.subplots(2, 1, height_ratios=(2.0, 1.0))
    for k, d in enumerate(demos):
        top.plot(d.x[:, i], d.x[:, j], color="k", lw=0.9, label="demonstrations" if k == 0 else None)
    top.plot(rep[:, i], rep[:, j], color="tab:red", lw=1.6, label="reproduction")
    mu = dmp.mu_
    top.scatter(mu[:, i], mu[:, j], s=18, color="tab:blue", zorder=3, label="attractors $\\mu_i$")
    for k in range(mu.shape[0]):
        top.annotate(
            str(k + 1), (mu[k, i], mu[k, j]), fontsize=6, color="tab:blue", xytext=(2, 2), textcoords="offset points"
        )
    top.set_xlabel(names[i])
    top.set_ylabel(names[j])
    top.legend(fontsize=7, loc="best")
    top.set_title(title or f"{mu.shape[0]} attractors from {len(demos)} demonstrations", fontsize=10)
    t = np.linspace(0.0, dmp.duration_, 400)
    h = dmp.weights(dmp.phase(t))
    for k in range(h.shape[1]):
        bottom.plot(t, h[:, k], lw=1.0)
    bottom.set_xlabel("t (s)")
    bottom.set_ylabel("$h_i(t)$")
    bottom.set_ylim(0.0, 1.05)
    return _save(fig, path, dpi)


# -------------------------------------------------------------------- Fig. 4 (Santos)
def _phase_labels(d: Demonstration, variable: str) -> NDArray[Any]:
    if variable == "phase":
        if d.phase is None:
            raise ValidationError("a stream has no per-sample phase; label its samples with phase=...")
        return np.asarray(d.phase)
    value = getattr(d, variable, None)
    if value is None:
        raise ValidationError(
            f"variable {variable!r} is not a label of the streams (use phase, action, object or grasp)"
        )
    return np.full(d.n_samples, str(value))


def phase_gaussians(
    streams: Sequence[Demonstration],
    *,
    feature: str = "theta",
    column: int = 0,
    variable: str = "phase",
    states: Sequence[str] | None = None,
) -> dict[str, tuple[float, float]]:
    """The Gaussian :math:`p(x \\mid V = v)` of one feature column per state of a label.

    Fitted with :class:`~cogskills.interpretation.GaussianLikelihood` (the
    network's Gaussian kind) on the labelled frames, one configuration per
    state: Santos et al.'s Fig. 4 is :math:`P(\\theta_1 \\mid P = p)`.

    Parameters
    ----------
    streams : sequence of Demonstration
        Labelled streams holding ``features[feature]``.
    feature : str, default="theta"
    column : int, default=0
        Column of the feature (0 is :math:`\\theta_1`).
    variable : str, default="phase"
        The label conditioned on: ``"phase"`` (per sample) or a stream label.
    states : sequence of str, optional
        Its states, in order; by default those seen, in order of first appearance.

    Returns
    -------
    dict of str to (float, float)
        ``state -> (mean, standard deviation)``.
    """
    if not streams:
        raise ValidationError("streams is empty; pass labelled demonstrations")
    xs, labs = [], []
    for k, d in enumerate(streams):
        if feature not in d.features:
            raise ValidationError(f"streams[{k}] has no feature {feature!r}; it has {sorted(d.features)}")
        f = d.features[feature]
        if not 0 <= int(column) < f.shape[1]:
            raise ValidationError(f"column {column!r} is out of range: feature {feature!r} has {f.shape[1]} columns")
        xs.append(f[:, int(column)])
        labs.append(_phase_labels(d, variable))
    x = np.concatenate(xs)
    lab = np.concatenate(labs).astype(str)
    ok = np.isfinite(x)
    x, lab = x[ok], lab[ok]
    names = list(dict.fromkeys(lab.tolist())) if states is None else [str(s) for s in states]
    keep = np.isin(lab, names)
    if not keep.any():
        raise ValidationError(f"no frame of the streams has {variable} in {names}")
    cfg = np.array([names.index(v) for v in lab[keep]], dtype=np.intp)
    g = GaussianLikelihood.fit(f"{feature}[{column}]", (variable,), len(names), x[keep, None], cfg, config_names=names)
    return {s: (float(g.means[k, 0]), float(np.sqrt(g.covariances[k, 0, 0]))) for k, s in enumerate(names)}


def plot_phase_gaussians(
    gaussians: Mapping[str, tuple[float, float]],
    path: str | os.PathLike[str],
    *,
    xlabel: str = "$\\theta_1$ (rad)",
    variable: str = "P",
    title: str = "",
    dpi: int = 90,
) -> Path:
    """One density curve per state: the layout of Santos et al.'s Fig. 4.

    Parameters
    ----------
    gaussians : mapping of str to (float, float)
        ``state -> (mean, standard deviation)``, e.g. from :func:`phase_gaussians`.
    path : path
        PNG to write.
    xlabel : str
    variable : str, default="P"
        Name of the conditioning variable in the legend.
    title : str, default=""
    dpi : int, default=90

    Returns
    -------
    Path
        The PNG written.
    """
    if not gaussians:
        raise ValidationError("gaussians is empty; pass state -> (mean, std)")
    for s, (m, sd) in gaussians.items():
        if not (np.isfinite(m) and np.isfinite(sd) and sd > 0):
            raise ValidationError(f"gaussians[{s!r}] must be a finite mean and a positive std, got {(m, sd)!r}")
    lo = min(m - 4 * sd for m, sd in gaussians.values())
    hi = max(m + 4 * sd for m, sd in gaussians.values())
    x = np.linspace(lo, hi, 600)
    fig = _figure(5.2, 3.2)
    ax = fig.subplots()
    for s, (m, sd) in gaussians.items():
        pdf = np.exp(-0.5 * ((x - m) / sd) ** 2) / (sd * np.sqrt(2.0 * np.pi))
        ax.plot(x, pdf, lw=1.5, label=f"{variable} = {s}")
    ax.set_xlabel(xlabel)
    ax.set_ylabel("density")
    ax.legend(fontsize=8)
    ax.set_title(title or f"learned Gaussians $p(\\theta_1 \\mid {variable})$", fontsize=10)
    return _save(fig, path, dpi)


# --------------------------------------------------------------- Figs. 5-7 (Santos)
def _function_columns(joint: int) -> dict[str, tuple[str, str]]:
    th = f"theta[{int(joint)}]"
    return {"d(t)": ("t", "distance"), "theta(t)": ("t", th), "theta(d)": ("distance", th)}


def _raw(d: Demonstration, col: str) -> NDArray[np.float64]:
    if col == "t":
        return np.asarray(d.t - d.t[0], float)
    if col == "distance":
        return np.asarray(d.features["distance"][:, 0], float)
    j = int(col[len("theta[") : -1])
    return np.asarray(d.features["theta"][:, j], float)


def _check_streams(demos: Sequence[Demonstration], joint: int) -> None:
    if not demos:
        raise ValidationError("demos is empty; pass the demonstrations of one leaf and phase")
    for k, d in enumerate(demos):
        for f in ("theta", "distance"):
            if f not in d.features:
                raise ValidationError(f"demos[{k}] has no feature {f!r}; Santos' functions need theta and distance")
        if not 0 <= int(joint) < d.features["theta"].shape[1]:
            raise ValidationError(
                f"joint {joint!r} is out of range: demos[{k}] has {d.features['theta'].shape[1]} joints"
            )


def encode_functions(
    demos: Sequence[Demonstration],
    *,
    joint: int = 0,
    n_components: int = 2,
    random_state: int = 0,
) -> dict[str, GMMSkill]:
    """One GMM per function of Santos et al.'s eq. 2 for joint ``joint``.

    :math:`d = f(t)`, :math:`\\theta_j = f(t)` and :math:`\\theta_j = f(d)`,
    each a :class:`~cogskills.skills.GMMSkill` of ``n_components`` Gaussians
    (the paper's Fig. 6 uses :math:`k = 2`) over time since the stream's start
    and the ``distance`` / ``theta`` features.

    Returns
    -------
    dict of str to GMMSkill
        Keyed by :data:`SANTOS_FUNCTIONS`.
    """
    _check_streams(demos, joint)
    return {
        name: GMMSkill(n_components, inputs=(i,), outputs=(o,), random_state=random_state).fit(demos)
        for name, (i, o) in _function_columns(joint).items()
    }


def plot_encoding(
    demos: Sequence[Demonstration],
    path: str | os.PathLike[str],
    *,
    stage: str = "raw",
    skills: Mapping[str, GMMSkill] | None = None,
    joint: int = 0,
    title: str = "",
    dpi: int = 90,
) -> Path:
    """Santos et al.'s Figs. 5, 6 or 7: the three functions of eq. 2, one panel each.

    ``stage="raw"`` (Fig. 5) draws every demonstration, one line per
    demonstration and panel; ``"gmm"`` (Fig. 6) the demonstrations in grey
    with each Gaussian's 2-sigma ellipse; ``"gmr"`` (Fig. 7) the regression
    mean (red, one line) with its 2-sigma band.

    Parameters
    ----------
    demos : sequence of Demonstration
        One leaf's demonstrations of one phase (``theta`` and ``distance`` features).
    path : path
        PNG to write.
    stage : {"raw", "gmm", "gmr"}, default="raw"
    skills : mapping of str to GMMSkill, optional
        From :func:`encode_functions`; fitted here (``k = 2``) when needed and not given.
    joint : int, default=0
        The joint :math:`\\theta_{j+1}` drawn.
    title : str, default=""
    dpi : int, default=90

    Returns
    -------
    Path
        The PNG written.
    """
    if stage not in _STAGES:
        raise ValidationError(f"unknown stage {stage!r}; expected one of {', '.join(_STAGES)}")
    _check_streams(demos, joint)
    cols = _function_columns(joint)
    if stage != "raw" and skills is None:
        skills = encode_functions(demos, joint=joint)
    if skills is not None:
        missing = [k for k in SANTOS_FUNCTIONS if k not in skills]
        if missing:
            raise ValidationError(f"skills lacks {missing}; pass the dict encode_functions returns")
    from matplotlib.patches import Ellipse

    label = {"t": "t (s)", "distance": "d (m)", f"theta[{joint}]": f"$\\theta_{joint + 1}$ (rad)"}
    fig = _figure(11.0, 3.2)
    axes = fig.subplots(1, 3)
    for ax, name in zip(axes, SANTOS_FUNCTIONS):
        ci, co = cols[name]
        for d in demos:
            ax.plot(_raw(d, ci), _raw(d, co), lw=0.8, color="k" if stage == "raw" else "0.75")
        if stage == "gmm" and skills is not None:
            sk = skills[name]
            for k in range(sk.n_components_):
                vals, vecs = np.linalg.eigh(sk.covariances_[k])
                ang = float(np.degrees(np.arctan2(vecs[1, -1], vecs[0, -1])))
                w, h = 4.0 * np.sqrt(np.maximum(vals[::-1], 0.0))
                ax.add_patch(Ellipse(tuple(sk.means_[k]), w, h, angle=ang, fc="tab:blue", ec="tab:blue", alpha=0.35))
        if stage == "gmr" and skills is not None:
            sk = skills[name]
            lo = min(float(_raw(d, ci).min()) for d in demos)
            hi = max(float(_raw(d, ci).max()) for d in demos)
            q = np.linspace(lo, hi, 200)
            mean, cov = sk.predict(q[:, None], return_cov=True)
            sd = np.sqrt(np.maximum(cov[:, 0, 0], 0.0))
            ax.fill_between(q, mean[:, 0] - 2 * sd, mean[:, 0] + 2 * sd, color="tab:blue", alpha=0.3, lw=0)
            ax.plot(q, mean[:, 0], color="tab:red", lw=1.8)
        ax.set_xlabel(label[ci])
        ax.set_ylabel(label[co])
        ax.set_title(name.replace("theta", f"θ{joint + 1}"), fontsize=9)
    what = {"raw": "raw data", "gmm": "GMM", "gmr": "GMR"}[stage]
    fig.suptitle(title or f"{what}: {len(demos)} demonstrations", fontsize=10)
    return _save(fig, path, dpi)
