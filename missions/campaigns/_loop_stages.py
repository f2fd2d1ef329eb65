"""The autonomy loop's stages: demonstrations, training, interpretation, the campaigns, the report.

``record -> train -> interpretation -> valve-campaign -> pick-campaign -> scene-campaign
-> engines -> figures -> replays -> scene-figures -> index``, run by ``cogskills pipeline
--autonomy`` and by :func:`missions.campaigns.run_autonomy` (``_LOOP_STAGES``); the open
scenes and the MuJoCo episode are in ``_scene_stages``.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

from cogskills._atomic import looks_like_output, write_text
from cogskills.cli._output import json_value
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
    robot_stream_precision,
    save_heatmaps,
    valve_counts,
    valve_table,
    write_replay,
)

from ._demos import interpretation_precision, record_demonstrations
from ._dispatch import run_episodes
from ._episodes import episode_stem, strip_traces
from ._index import write_index
from ._lasa_stages import _lasa_section
from ._scene_stages import _scene_cfg, _stage_engines, _stage_scene, _stage_scene_figures, scene_section
from ._specs import VALVE_LEVELS, pick_specs, valve_specs
from ._state import _HELD_OUT_SEED_OFFSET, PipelineState, Stage, _cfg, _on_engine, _provenance, _seeds, _url


def _stage_record(state: PipelineState) -> None:
    cfg = _cfg(state)
    _scene_cfg(state)  # a bad scenes entry fails before any work
    state.loop["demos"] = record_demonstrations(
        valve_per_level=cfg["valve_per_level"],
        pick_per_cell=cfg["pick_per_cell"],
        seed=state.seed,
        cells=cfg["cells"],
        progress=state.progress,
        desc="record demos",
        engine=state.engine,
    )


def _stage_train(state: PipelineState) -> None:
    from trainers import train

    with SkillMemory(_url(state)) as memory:
        state.loop["registered"] = memory.register(state.loop["demos"])

        def jobs_bar(jobs: Iterable[Any]) -> Any:
            return bar(jobs, desc="train", enabled=state.progress)

        state.loop["training"] = train(memory, random_state=state.seed, progress=jobs_bar)


def _stage_interpretation(state: PipelineState) -> None:
    cfg = _cfg(state)
    held = record_demonstrations(
        valve_per_level=cfg["held_out"],
        pick_per_cell=cfg["held_out"],
        seed=state.seed + _HELD_OUT_SEED_OFFSET,
        cells=cfg["cells"],
        progress=state.progress,
        desc="held-out streams",
        engine=state.engine,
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


def _stage_valve(state: PipelineState) -> None:
    cfg = _cfg(state)
    specs = valve_specs(_seeds(state), valves=cfg["valves"], turns=cfg["turns"], levels=cfg.get("levels", VALVE_LEVELS))
    specs = _on_engine(state, specs)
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
    specs = _on_engine(state, specs)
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


def _extra_results(state: PipelineState) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """The open scenes' results and the MuJoCo episodes' (empty when they did not run)."""
    scene, engines = state.loop.get("scene"), state.loop.get("engines")
    sres = list(scene["results"]) if scene else []
    eres = list(engines["results"]) if engines else []
    return sres, eres


def _scene_seeds(state: PipelineState) -> None:
    """The open scenes' seeds into the run's provenance (the ``seeds`` of every random choice)."""
    scene = state.loop.get("scene")
    if not scene:
        return
    seeds = _provenance(state).setdefault("seeds", {})
    seeds.update({f"scene_{k}": list(v) for k, v in scene["seeds"].items()})


def _stage_index(state: PipelineState) -> None:
    lp, cfg = state.loop, _cfg(state)
    vres, pres = lp["valve"], lp["pick"]
    sres, eres = _extra_results(state)
    every = vres + pres + sres + eres
    loop_t = {k: state.timings[k] for k in _LOOP_STAGE_NAMES if k in state.timings}
    n_eps = len(every)
    camp_s = sum(loop_t.get(k, 0.0) for k in ("valve-campaign", "pick-campaign", "scene-campaign", "engines"))
    url = _url(state)
    _scene_seeds(state)
    prec = lp["precision"]
    reg, report = lp["registered"], lp["training"]
    summary = {
        "valve": lp["valve_table"],
        "pick": lp["pick_table"],
        "precision": prec["precision"],
        "precision_per_frame": prec["precision_per_frame"],
        "precision_filtered": prec["precision_filtered"],
        "precision_per_family": prec["precision_per_family"],
        "precision_robot_streams": robot_stream_precision(vres + pres),
        "replays": lp["replays"],
        "timings_s": loop_t,
        "episodes": n_eps,
        "errors": count_errors(every),
        "episodes_per_minute": 60.0 * n_eps / max(camp_s, 1e-9),
        "demonstrations": {
            "registered": len(reg.ids),
            "new": len(reg.new),
            "successful": int(sum(bool(d.meta.get("success")) for d in lp["demos"])),
        },
        "training": {"generation": report.generation, "models": len(report.models), "skipped": report.skipped},
        "engine": state.engine,
        "settings": {"scale": lp["scale"], **{k: v for k, v in cfg.items() if k not in ("cells", "empty")}},
        "db": url if "@" not in url else "(hidden)",
        "abort_reasons": _reasons(vres + pres + sres + [{**r, "task": f"{r['task']} on {r['engine']}"} for r in eres]),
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
    scene = scene_section(lp.get("scene"))
    summary["scene_metrics"] = None if scene is None else scene.pop("metrics")
    summary["scene"] = scene
    summary["engines"] = None if lp.get("engines") is None else lp["engines"]["rows"]
    lasa = _lasa_section(state)
    if lasa is not None:
        summary["lasa"] = lasa
    out = state.out
    # a phase whose every tick is at rest (an open scene's survey that never decided) has a NaN
    # share: JSON has no NaN, so every non-finite number is written null
    episodes = json.dumps([json_value(strip_traces(r)) for r in every], indent=0, allow_nan=False)
    write_text(
        out / "autonomy.json", json.dumps(summary, indent=1, allow_nan=False), overwrite=True, is_ours=looks_like_output
    )
    write_text(out / "episodes.json", episodes, overwrite=True, is_ours=looks_like_output)
    write_index(out, summary, lp["plots"], lp["confusion"])
    lp["summary"] = summary
    keys = ("valve", "pick", "scene_metrics", "engines", "precision", "episodes_per_minute", "errors")
    state.metrics["autonomy"] = {k: summary[k] for k in keys}
    state.artifacts += [out / "autonomy.json", out / "episodes.json", out / "index.md", out / "index.html"]


_LOOP_STAGES = (
    Stage("record", _stage_record, "the scripted experts record labelled demonstrations"),
    Stage("train", _stage_train, "register them in the memory and train every model"),
    Stage("interpretation", _stage_interpretation, "precision of the networks on held-out streams"),
    Stage("valve-campaign", _stage_valve, "the valve protocol, p-DMP and single strategy"),
    Stage("pick-campaign", _stage_pick, "every pick cell, demonstrated and by fallback"),
    Stage("scene-campaign", _stage_scene, "scene demonstrations, their memory, open scenes run"),
    Stage("engines", _stage_engines, "one episode of each task on the other engine with the loop's skills"),
    Stage("figures", _stage_figures, "success tables and trajectory figures"),
    Stage("replays", _stage_replays, "replay a few run logs"),
    Stage("scene-figures", _stage_scene_figures, "a top-down picture and a replay of every open scene"),
    Stage("index", _stage_index, "autonomy.json, episodes.json, index.md and index.html"),
)


_LOOP_STAGE_NAMES = tuple(s.name for s in _LOOP_STAGES)
