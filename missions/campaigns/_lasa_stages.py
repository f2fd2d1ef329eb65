"""The LASA job's stages: load the shape, fit the GMM and the DMP, reproduce, plot, write ``summary.json``.

Listed, with the autonomy loop's, by :func:`missions.campaigns.pipeline_stages`.
"""

from __future__ import annotations

import json
import platform
from typing import Any

import numpy as np
from numpy.typing import NDArray

from cogskills._atomic import looks_like_output, save_figure, write_text

from ._state import PipelineState, _provenance

SUMMARY_SCHEMA_VERSION = 1


def _stage_load(state: PipelineState) -> None:
    from cogskills.data import Demonstration
    from cogskills.datasets import load_lasa

    demos = load_lasa(state.shape)
    if state.quick:  # every 5th sample, keeping the last one (the goal)
        idx = np.unique(np.r_[np.arange(0, demos[0].n_samples, 5), demos[0].n_samples - 1])
        demos = [
            Demonstration(
                d.t[idx],
                d.x[idx],
                action=d.action,
                object=d.object,
                grasp=d.grasp,
                dof_names=d.dof_names,
                source=d.source,
                meta=d.meta,
            )
            for d in demos
        ]
    state.demos = demos
    state.settings["data"] = {
        "dataset": "LASA",
        "shape": state.shape,
        "n_demos": len(demos),
        "samples_per_demo": [d.n_samples for d in demos],
    }


def _stage_fit_gmm(state: PipelineState) -> None:
    from cogskills.skills import GMMSkill

    max_k = 6 if state.quick else 10
    gmm = GMMSkill(
        n_components="bic", inputs=("s",), outputs=("x", "y"), max_components=max_k, random_state=state.seed
    ).fit(state.demos)
    state.models["gmr"] = gmm
    state.settings["gmr"] = {
        "model": "GMMSkill",
        "inputs": list(gmm.inputs_),
        "outputs": list(gmm.outputs_),
        "n_components": "bic",
        "max_components": max_k,
        "n_components_chosen": gmm.n_components_,
        "reg_covar": gmm.reg_covar,
        "random_state": state.seed,
    }


def _stage_fit_dmp(state: PipelineState) -> None:
    from cogskills.datasets import LASA_DMP_PARAMS
    from cogskills.skills import AttractorDMP

    params = dict(LASA_DMP_PARAMS)
    if state.quick:
        params["n_gaussians"] = 20
    dmp = AttractorDMP(**params).fit(state.demos)
    state.models["dmp"] = dmp
    state.settings["dmp"] = {"model": "AttractorDMP", **params}


def _resample(
    t_src: NDArray[np.float64], x_src: NDArray[np.float64], t_dst: NDArray[np.float64]
) -> NDArray[np.float64]:
    return np.column_stack([np.interp(t_dst, t_src, x_src[:, j]) for j in range(x_src.shape[1])])


def _stage_reproduce(state: PipelineState) -> None:
    gmm = state.models["gmr"]
    state.reproductions["gmr"] = []
    state.bands = []
    for d in state.demos:
        s = (d.t - d.t[0]) / d.duration
        mean, cov = gmm.predict(s[:, None], return_cov=True)
        state.reproductions["gmr"].append(mean)
        state.bands.append((mean, cov))
    dmp = state.models.get("dmp")
    if dmp is not None:
        reps = []
        for d in state.demos:
            dt = d.duration / (d.n_samples - 1)
            roll = dmp.rollout(d.x[0], duration=d.duration, dt=dt)
            t_roll = d.t[0] + dt * np.arange(roll.shape[0])
            reps.append(_resample(t_roll, roll, d.t))
        state.reproductions["dmp"] = reps
    for name, reps in state.reproductions.items():
        rmse = [float(np.mean(np.linalg.norm(r - d.x, axis=1))) for r, d in zip(reps, state.demos)]
        final = [float(np.linalg.norm(r[-1] - d.x[-1])) for r, d in zip(reps, state.demos)]
        state.metrics[name] = {
            "rmse_per_demo": rmse,
            "median_rmse": float(np.median(rmse)),
            "mean_rmse": float(np.mean(rmse)),
            "final_per_demo": final,
            "median_final": float(np.median(final)),
        }
    state.metrics["definition"] = (
        "in-sample: models fitted on all demonstrations, each reproduced on its own time "
        "stamps (DMP from its first point); rmse = mean Euclidean distance between matching "
        "samples, final = distance of the last reproduced point from the demonstration's last"
    )


def _stage_plot(state: PipelineState) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Ellipse

    fig, axes = plt.subplots(1, 3, figsize=(15, 4.8), gridspec_kw={"width_ratios": [1.4, 1, 1]})
    ax_xy, ax_x, ax_y = axes
    for i, d in enumerate(state.demos):
        s = (d.t - d.t[0]) / d.duration
        lab = "demonstrations" if i == 0 else None
        ax_xy.plot(d.x[:, 0], d.x[:, 1], color="0.6", lw=1, label=lab)
        ax_x.plot(s, d.x[:, 0], color="0.6", lw=1, label=lab)
        ax_y.plot(s, d.x[:, 1], color="0.6", lw=1, label=lab)
    # GMR mean and 2-sigma band (the same for every demonstration: it depends on s only)
    mean, cov = state.bands[0]
    d0 = state.demos[0]
    s0 = (d0.t - d0.t[0]) / d0.duration
    ax_xy.plot(mean[:, 0], mean[:, 1], color="tab:blue", lw=2, label="GMR mean")
    for j in np.linspace(0, len(s0) - 1, 25).astype(int):
        w, v = np.linalg.eigh(cov[j])
        angle = float(np.degrees(np.arctan2(v[1, -1], v[0, -1])))
        ax_xy.add_patch(
            Ellipse(
                tuple(mean[j]),
                4 * np.sqrt(max(w[-1], 0)),
                4 * np.sqrt(max(w[0], 0)),
                angle=angle,
                color="tab:blue",
                alpha=0.15,
                lw=0,
            )
        )
    for ax, j, name in ((ax_x, 0, "x"), (ax_y, 1, "y")):
        sd = np.sqrt(np.maximum(cov[:, j, j], 0))
        ax.plot(s0, mean[:, j], color="tab:blue", lw=2, label="GMR mean")
        ax.fill_between(s0, mean[:, j] - 2 * sd, mean[:, j] + 2 * sd, color="tab:blue", alpha=0.2, label="GMR ±2σ")
        ax.set_xlabel("normalised time s")
        ax.set_ylabel(name)
    for i, (r, d) in enumerate(zip(state.reproductions.get("dmp", []), state.demos)):
        s = (d.t - d.t[0]) / d.duration
        lab = "DMP rollouts" if i == 0 else None
        ax_xy.plot(r[:, 0], r[:, 1], color="tab:red", lw=1.2, ls="--", label=lab)
        ax_x.plot(s, r[:, 0], color="tab:red", lw=1, ls="--", label=lab)
        ax_y.plot(s, r[:, 1], color="tab:red", lw=1, ls="--", label=lab)
    ax_xy.plot([0], [0], "k*", ms=10, label="goal")
    ax_xy.set_xlabel("x")
    ax_xy.set_ylabel("y")
    ax_xy.set_aspect("equal", adjustable="datalim")
    parts = [f"GMR rmse {state.metrics['gmr']['median_rmse']:.2f}"]
    if "dmp" in state.metrics:
        parts.append(f"DMP rmse {state.metrics['dmp']['median_rmse']:.2f}")
    ax_xy.set_title(f"LASA {state.shape}: " + ", ".join(parts) + " (median, in-sample)")
    ax_xy.legend(loc="best", fontsize=8)
    ax_x.legend(loc="best", fontsize=8)
    fig.tight_layout()
    path = state.out / f"lasa_{state.shape}.png"
    save_figure(fig, path, dpi=110)
    plt.close(fig)
    state.artifacts.append(path)


def _versions() -> dict[str, str]:
    import matplotlib
    import scipy
    import sklearn

    from cogskills import __version__

    return {
        "cogskills": __version__,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "scikit-learn": sklearn.__version__,
        "matplotlib": matplotlib.__version__,
    }


def _lasa_section(state: PipelineState) -> dict[str, Any] | None:
    """The LASA job's figures for the results page (``None`` when its stages did not run)."""
    if "gmr" not in state.metrics:
        return None
    models = {}
    for name in ("gmr", "dmp"):
        if name in state.metrics:
            m = state.metrics[name]
            models[name] = {k: m[k] for k in ("median_rmse", "mean_rmse", "median_final")}
    if "gmr" in state.settings:
        models["gmr"]["n_components"] = state.settings["gmr"]["n_components_chosen"]
    if "dmp" in state.settings and "dmp" in models:
        models["dmp"]["n_gaussians"] = state.settings["dmp"].get("n_gaussians")
    figure = state.out / f"lasa_{state.shape}.png"
    return {
        "shape": state.shape,
        "n_demos": len(state.demos),
        "samples_per_demo": [d.n_samples for d in state.demos],
        "models": models,
        "definition": state.metrics.get("definition", ""),
        "figure": figure.name if figure.exists() else None,
    }


def _stage_summary(state: PipelineState) -> None:
    path = state.out / "summary.json"
    summary = {
        "schema_version": SUMMARY_SCHEMA_VERSION,
        "job": "lasa",
        "shape": state.shape,
        "quick": state.quick,
        "seed": state.seed,
        "settings": state.settings,
        "metrics": state.metrics,
        "timings_s": {k: round(v, 4) for k, v in state.timings.items()},
        "artifacts": [p.name for p in state.artifacts] + [path.name],
        "versions": _versions(),
        "provenance": _provenance(state),
    }
    write_text(
        path,
        json.dumps(summary, indent=2, sort_keys=True, allow_nan=False) + "\n",
        overwrite=True,
        is_ours=looks_like_output,
    )
    state.artifacts.append(path)
