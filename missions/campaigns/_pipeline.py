"""The main job as one list of stages: the LASA models, then (optionally) the whole autonomy loop.

The pipeline is a list of :class:`Stage` objects run in order over one
:class:`PipelineState`; each stage reads what earlier stages left in the
state and adds its own results.  :func:`pipeline_stages` is the one place
that lists them::

    load-lasa -> fit-gmm -> fit-dmp -> reproduce -> plot
      [-> record -> train -> interpretation -> valve-campaign -> pick-campaign
          -> figures -> replays -> index]                          (--autonomy)
      -> summary

:func:`run_autonomy` runs the autonomy stages alone through the same
:func:`run_pipeline`.
"""

from __future__ import annotations

import json
import logging
import platform
import tempfile
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from cogskills._atomic import looks_like_output, save_figure, write_text
from cogskills.memory import SkillMemory
from cogskills.progress import bar
from cogskills.reports import (
    CONFIDENCE,
    context_table,
    count_errors,
    pick_counts,
    pick_table,
    plot_success_bars,
    plot_trajectories,
    provenance,
    save_heatmaps,
    valve_counts,
    valve_table,
    write_replay,
)
from cogskills.validation import ValidationError

from ._demos import interpretation_precision, record_demonstrations
from ._dispatch import run_episodes
from ._episodes import episode_stem, strip_traces
from ._index import write_index
from ._specs import VALVE_LEVELS, pick_specs, resolve_scale, valve_specs

__all__ = ["PipelineState", "Stage", "check_output_dir", "pipeline_stages", "run_autonomy", "run_pipeline"]

logger = logging.getLogger(__name__)

SUMMARY_SCHEMA_VERSION = 1


@dataclass
class PipelineState:
    """What flows between stages.

    Attributes
    ----------
    out : Path
        Output directory.
    shape : str
        LASA shape name.
    quick : bool
        Smaller models and sub-sampled demonstrations (for tests and smoke runs).
    seed : int
        Seed of every random choice (EM initialisation, worlds of the loop).
    demos : list of Demonstration
        The LASA demonstrations the models are fitted on.
    models : dict of str to model
        Fitted models by name (``"gmr"``, ``"dmp"``).
    reproductions : dict of str to list of ndarray, each (n_i, D)
        Per model, one reproduction per demonstration on its time stamps.
    bands : list of tuple of ndarray
        GMR ``(mean (n_i, D), cov (n_i, D, D))`` per demonstration.
    metrics : dict
        Per model scores written to ``summary.json``.
    settings : dict
        Model settings written to ``summary.json``.
    artifacts : list of Path
        Files written.
    timings : dict of str to float
        Seconds per stage.
    autonomy : bool
        Whether :func:`pipeline_stages` includes the whole loop.
    workers : int
        Local processes of the campaigns.
    ray : str or None
        Ray address of the campaigns instead of local processes.
    db_url : str or None
        Skill memory of the loop (default: a SQLite file inside ``out``).
    scale : str or mapping
        Size of the loop (:data:`SCALES` name, or a complete mapping).
    progress : bool or None
        Progress bars (see :func:`cogskills.progress.bar`).
    loop : dict
        What the autonomy stages hand each other (demonstrations, results,
        tables); its ``"summary"`` is the loop's ``summary.json``.
    provenance : dict
        Where the results came from (:func:`cogskills.reports.provenance`:
        commit or version, date, seeds, versions), made once per run and
        written into ``summary.json`` and ``autonomy.json``.
    """

    out: Path
    shape: str = "Angle"
    quick: bool = False
    seed: int = 0
    demos: list[Any] = field(default_factory=list)
    models: dict[str, Any] = field(default_factory=dict)
    reproductions: dict[str, list[NDArray[np.float64]]] = field(default_factory=dict)
    bands: list[tuple[NDArray[np.float64], NDArray[np.float64]]] = field(default_factory=list)
    metrics: dict[str, Any] = field(default_factory=dict)
    settings: dict[str, Any] = field(default_factory=dict)
    artifacts: list[Path] = field(default_factory=list)
    timings: dict[str, float] = field(default_factory=dict)
    autonomy: bool = False
    workers: int = 2
    ray: str | None = None
    db_url: str | None = None
    scale: str | Mapping[str, Any] | None = None
    progress: bool | None = None
    loop: dict[str, Any] = field(default_factory=dict)
    provenance: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Stage:
    """One named step of the pipeline: ``run(state)`` mutates the state."""

    name: str
    run: Callable[[PipelineState], None]
    description: str = ""


def check_output_dir(path: Path, flag: str = "--out") -> None:
    """Create ``path`` and prove it writable before any work starts (raises ValidationError)."""
    if path.exists() and not path.is_dir():
        raise ValidationError(f"{flag} {path} is a file; give a directory path")
    if path.is_symlink():
        raise ValidationError(
            f"{flag} {path} is a symbolic link; not writing through it: remove it or choose another path"
        )
    try:
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=path):  # created O_EXCL and unlinked: nothing planted there is touched
            pass
    except OSError as exc:
        raise ValidationError(
            f"{flag} {path} is not writable ({exc.strerror or exc}); choose a folder you can write to"
        ) from None


# --------------------------------------------------------------------------- stages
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


def _seed_blocks(state: PipelineState) -> dict[str, Any]:
    """The seeds of every random choice of this run, by what they drive."""
    seeds: dict[str, Any] = {"base": state.seed}
    if "cfg" in state.loop:
        seeds.update(
            demonstrations=state.seed,
            training=state.seed,
            held_out_streams=state.seed + _HELD_OUT_SEED_OFFSET,
            campaign_worlds=_seeds(state),
        )
    return seeds


def _provenance(state: PipelineState) -> dict[str, Any]:
    if not state.provenance:
        state.provenance = provenance(_seed_blocks(state))
    return state.provenance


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


# --------------------------------------------------------------------------- the autonomy loop
def _cfg(state: PipelineState) -> dict[str, Any]:
    if "cfg" not in state.loop:
        scale = state.scale if state.scale is not None else ("quick" if state.quick else "full")
        state.loop["cfg"] = resolve_scale(scale)
        state.loop["scale"] = scale if isinstance(scale, str) else "custom"
    return state.loop["cfg"]  # type: ignore[no-any-return]


def _url(state: PipelineState) -> str:
    return state.db_url or f"sqlite:///{(state.out / 'cogskills.db').resolve()}"


def _stage_record(state: PipelineState) -> None:
    cfg = _cfg(state)
    state.loop["demos"] = record_demonstrations(
        valve_per_level=cfg["valve_per_level"],
        pick_per_cell=cfg["pick_per_cell"],
        seed=state.seed,
        cells=cfg["cells"],
        progress=state.progress,
        desc="record demos",
    )


def _stage_train(state: PipelineState) -> None:
    from trainers import train

    with SkillMemory(_url(state)) as memory:
        state.loop["registered"] = memory.register(state.loop["demos"])

        def jobs_bar(jobs: Sequence[Any]) -> Any:
            return bar(jobs, desc="train", enabled=state.progress)

        state.loop["training"] = train(memory, random_state=state.seed, progress=jobs_bar)


#: the held-out streams of the interpretation are recorded from ``seed + this``
_HELD_OUT_SEED_OFFSET = 77


def _stage_interpretation(state: PipelineState) -> None:
    cfg = _cfg(state)
    held = record_demonstrations(
        valve_per_level=cfg["held_out"],
        pick_per_cell=cfg["held_out"],
        seed=state.seed + _HELD_OUT_SEED_OFFSET,
        cells=cfg["cells"],
        progress=state.progress,
        desc="held-out streams",
    )
    with SkillMemory(_url(state), create=False) as memory:
        prec = interpretation_precision(memory, held)
    conf_md = []
    for name, rep in prec["reports"].items():
        stem = f"confusion_{name.replace(':', '_')}"
        write_text(state.out / f"{stem}.json", rep.to_json(), overwrite=True, is_ours=looks_like_output)
        conf_md.append({"title": name, "report": rep})
        save_heatmaps(rep, state.out / stem)
    state.loop["precision"], state.loop["confusion"] = prec, conf_md


def _seeds(state: PipelineState) -> list[int]:
    return [state.seed + k for k in range(_cfg(state)["seeds"])]


def _stage_valve(state: PipelineState) -> None:
    cfg = _cfg(state)
    specs = valve_specs(_seeds(state), valves=cfg["valves"], turns=cfg["turns"], levels=cfg.get("levels", VALVE_LEVELS))
    state.loop["valve"] = run_episodes(
        specs,
        _url(state),
        workers=state.workers,
        ray=state.ray,
        log_dir=state.out / "logs",
        progress=state.progress,
        desc="valve campaign",
    )


def _stage_pick(state: PipelineState) -> None:
    cfg = _cfg(state)
    specs = pick_specs(
        _seeds(state), cells=[*cfg["cells"], *cfg["empty"]], attempts=cfg["pick_attempts"], demonstrated=cfg["cells"]
    )
    state.loop["pick"] = run_episodes(
        specs,
        _url(state),
        workers=state.workers,
        ray=state.ray,
        log_dir=state.out / "logs",
        progress=state.progress,
        desc="pick campaign",
    )


def _stage_figures(state: PipelineState) -> None:
    cfg, out = _cfg(state), state.out
    demos, vres, pres = state.loop["demos"], state.loop["valve"], state.loop["pick"]
    vt, pt = valve_table(vres), pick_table(pres)
    plots = []
    vdemos = [d for d in demos if d.action == "valve-turn" and d.meta.get("success")]
    for lv in ("none", "high"):
        ds = [d for d in vdemos if d.meta.get("regime_level") == lv]
        runs = [r for r in vres if r["level"] == lv and r["strategy"] == "pdmp"]
        if ds:
            plots.append(
                plot_trajectories(
                    ds,
                    runs,
                    out / f"valve_{lv}_pdmp.png",
                    key="x",
                    dt=0.2,
                    title=f"valve task, {lv} current: demos vs p-DMP runs",
                )
            )
    cell = tuple(cfg["cells"][0])
    ds = [d for d in demos if (d.action, d.object, d.grasp) == cell and d.meta.get("success")]
    runs = [r for r in pres if (r["action"], r["object"], r["grasp"]) == cell]
    if ds:
        plots.append(
            plot_trajectories(
                ds,
                runs,
                out / f"pick_{'_'.join(cell)}.png",
                key="joints",
                dt=0.1,
                columns=[0, 1, 2, 3],
                title=f"{'/'.join(cell)}: demos vs autonomous",
            )
        )
    plots.append(plot_success_bars(vt, out / "valve_success.png", "valve success per current level"))
    plots.append(plot_success_bars({"success": pt["cells"]}, out / "pick_success.png", "pick success per cell"))
    state.loop.update(valve_table=vt, pick_table=pt, plots=plots)


def _stage_replays(state: PipelineState) -> None:
    """Replay a few logged runs (Markdown, PNG and an HTML page each): per task the first
    success and the first failure, and the first pick run answered by fallback."""
    from cogskills.execution import RunLog

    logs, out = state.out / "logs", state.out / "replay"
    picks: dict[str, Mapping[str, Any]] = {}
    for r in state.loop["valve"] + state.loop["pick"]:
        kinds = [f"{r['task']} {'success' if r.get('success') else 'failure'}"]
        if r.get("fallback_used"):
            kinds.append("pick answered by fallback")
        for k in kinds:
            picks.setdefault(k, r)
    shown = []
    for title, r in picks.items():
        stem = logs / episode_stem(r)
        if not stem.with_suffix(".json").exists():
            continue
        log = RunLog.load(stem)
        write_replay(log, out, stem.name, title=f"{title}: {stem.name}", back="../index.html", overwrite=True)
        shown.append(
            {
                "title": title,
                "html": f"replay/{stem.name}.html",
                "md": f"replay/{stem.name}.md",
                "png": f"replay/{stem.name}.png",
                "reason": str(r.get("reason")),
            }
        )
    state.loop["replays"] = shown


def _reasons(results: Sequence[Mapping[str, Any]]) -> dict[str, int]:
    out: dict[str, int] = {}
    for r in results:
        key = f"{r['task']}: {r['reason']}" + ("" if r.get("success") else " (failed)")
        out[key] = out.get(key, 0) + 1
    return dict(sorted(out.items()))


def _stage_index(state: PipelineState) -> None:
    lp, cfg = state.loop, _cfg(state)
    vres, pres = lp["valve"], lp["pick"]
    loop_t = {k: state.timings[k] for k in _LOOP_STAGE_NAMES if k in state.timings}
    n_eps = len(vres) + len(pres)
    camp_s = loop_t.get("valve-campaign", 0.0) + loop_t.get("pick-campaign", 0.0)
    url = _url(state)
    prec = lp["precision"]
    reg, report = lp["registered"], lp["training"]
    summary = {
        "valve": lp["valve_table"],
        "pick": lp["pick_table"],
        "precision": prec["precision"],
        "precision_per_frame": prec["precision_per_frame"],
        "precision_filtered": prec["precision_filtered"],
        "replays": lp["replays"],
        "timings_s": loop_t,
        "episodes": n_eps,
        "errors": count_errors(vres + pres),
        "episodes_per_minute": 60.0 * n_eps / max(camp_s, 1e-9),
        "demonstrations": {
            "registered": len(reg.ids),
            "new": len(reg.new),
            "successful": int(sum(bool(d.meta.get("success")) for d in lp["demos"])),
        },
        "training": {"generation": report.generation, "models": len(report.models), "skipped": report.skipped},
        "settings": {"scale": lp["scale"], **{k: v for k, v in cfg.items() if k not in ("cells", "empty")}},
        "db": url if "@" not in url else "(hidden)",
        "abort_reasons": _reasons(vres + pres),
        "context": context_table(pres, vres),
        "counts": {
            "valve": valve_counts(vres),
            "pick": pick_counts(pres),
            "precision_per_frame": prec["precision_counts"]["per_frame"],
            "precision_filtered": prec["precision_counts"]["filtered"],
        },
        "interval": {
            "method": "wilson",
            "confidence": CONFIDENCE,
            "computed_by": "scipy.stats.binomtest(k, n).proportion_ci(method='wilson')",
            "applies_to": "episode success rates (episodes are independent trials); "
            "frame precisions carry counts only (the frames of one stream are not independent)",
        },
        "provenance": _provenance(state),
    }
    lasa = _lasa_section(state)
    if lasa is not None:
        summary["lasa"] = lasa
    out = state.out
    episodes = json.dumps([strip_traces(r) for r in vres + pres], indent=0, allow_nan=False)
    write_text(
        out / "autonomy.json", json.dumps(summary, indent=1, allow_nan=False), overwrite=True, is_ours=looks_like_output
    )
    write_text(out / "episodes.json", episodes, overwrite=True, is_ours=looks_like_output)
    write_index(out, summary, lp["plots"], lp["confusion"])
    lp["summary"] = summary
    state.metrics["autonomy"] = {k: summary[k] for k in ("valve", "pick", "precision", "episodes_per_minute", "errors")}
    state.artifacts += [out / "autonomy.json", out / "episodes.json", out / "index.md", out / "index.html"]


_LOOP_STAGES = (
    Stage("record", _stage_record, "the scripted experts record labelled demonstrations"),
    Stage("train", _stage_train, "register them in the memory and train every model"),
    Stage("interpretation", _stage_interpretation, "precision of the networks on held-out streams"),
    Stage("valve-campaign", _stage_valve, "the valve protocol, p-DMP and single strategy"),
    Stage("pick-campaign", _stage_pick, "every pick cell, demonstrated and by fallback"),
    Stage("figures", _stage_figures, "success tables and trajectory figures"),
    Stage("replays", _stage_replays, "replay a few run logs"),
    Stage("index", _stage_index, "autonomy.json, episodes.json, index.md and index.html"),
)
_LOOP_STAGE_NAMES = tuple(s.name for s in _LOOP_STAGES)


def pipeline_stages(autonomy: bool = False) -> list[Stage]:
    """The stages of ``cogskills pipeline``, in order (``autonomy``: with the whole loop)."""
    stages = [
        Stage("load-lasa", _stage_load, "load the LASA shape's 7 demonstrations"),
        Stage("fit-gmm", _stage_fit_gmm, "fit a GMMSkill s -> (x, y), K by BIC"),
        Stage("fit-dmp", _stage_fit_dmp, "fit an AttractorDMP"),
        Stage("reproduce", _stage_reproduce, "reproduce every demonstration, score it"),
        Stage("plot", _stage_plot, "write lasa_<shape>.png"),
    ]
    if autonomy:
        stages += list(_LOOP_STAGES)
    return stages + [Stage("summary", _stage_summary, "write summary.json")]


def run_pipeline(
    state: PipelineState, stages: Sequence[Stage] | None = None, progress: bool | None = None
) -> PipelineState:
    """Run ``stages`` (default :func:`pipeline_stages`) over ``state``.

    Parameters
    ----------
    state : PipelineState
        Its ``out`` directory is created (and checked writable) first.
    stages : sequence of Stage, optional
    progress : bool or None, default=None
        Progress bars; ``None`` shows them only on a terminal (see
        :func:`cogskills.progress.bar`). Also sets ``state.progress``.
    """
    check_output_dir(state.out)
    state.progress = progress
    stages = pipeline_stages(state.autonomy) if stages is None else list(stages)
    for stage in bar(stages, desc="pipeline", unit="stage", enabled=progress):
        start = time.perf_counter()
        stage.run(state)
        state.timings[stage.name] = time.perf_counter() - start
        logger.info("stage %s done in %.3f s", stage.name, state.timings[stage.name])
    return state


def run_autonomy(
    out: str | Path,
    *,
    db_url: str | None = None,
    quick: bool = False,
    workers: int = 2,
    ray: str | None = None,
    seed: int = 0,
    progress: bool | None = None,
    scale: str | Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """Record expert demonstrations, register, train, run both campaigns, report, write an index.

    Parameters
    ----------
    out : path
        Output folder (created): ``index.md``, ``index.html``, ``autonomy.json``,
        ``episodes.json``, PNG figures, the confusion reports and the run logs.
    db_url : str, optional
        Skill memory URL; default ``sqlite:///<out>/cogskills.db``.
    quick : bool, default=False
        A few-minute version (fewer demonstrations, one seed, one turn per valve,
        one attempt per pick cell).
    workers : int, default=2
        Local processes for the campaigns.
    ray : str, optional
        Ray address (or ``"auto"`` / ``"local"``) instead of local processes.
    seed : int, default=0
        Seed of the demonstrations, the training and the worlds.
    progress : bool or None, default=None
        Progress bars.
    scale : str or mapping, optional
        A name in :data:`SCALES` or a complete custom mapping; overrides ``quick``.

    Returns
    -------
    dict
        The loop's summary (also written to ``autonomy.json``).
    """
    state = PipelineState(
        out=Path(out), quick=quick, seed=seed, workers=workers, ray=ray, db_url=db_url, scale=scale, autonomy=True
    )
    if workers < 1:
        raise ValidationError(f"Expected workers >= 1, got {workers}")
    _cfg(state)  # a bad scale fails before any work
    run_pipeline(state, _LOOP_STAGES, progress=progress)
    return state.loop["summary"]  # type: ignore[no-any-return]
