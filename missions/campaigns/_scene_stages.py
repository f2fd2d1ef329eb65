"""The main job's open scenes and engines: the scene cell, an episode per task on the other engine, the pictures.

``scene-campaign``: the teacher records scene demonstrations (development seeds from
:data:`SCENE_DEMO_SEED0`), :func:`~missions.campaigns.build_scene_memory` fits a scene memory
of its own on them (``scene.db`` in the report folder, the models beside it) with the tracks'
kind classifier from labelled development scenes (from :data:`SCENE_TRACK_SEED0`), and the
robot runs open scenes (from :data:`SCENE_RUN_SEED0`, disjoint from both), the context
inferred, each with its run log and the world's scene record beside it.

``engines``: one valve, pick and open-scene episode on the other physics engine than the
loop's (:func:`~missions.campaigns.other_engine`: MuJoCo after a PyBullet loop, PyBullet after a
MuJoCo one) with the skills the loop learned (the transfer: the same memory, the same
executor, another physics engine), each where its world is registered for that engine.

``scene-figures``: per open-scene run a top-down picture (:func:`plot_scene_run`) and its
replay page.

The sizes come from the scale's ``scenes`` and ``engines`` (:data:`~missions.campaigns.SCALES`);
a custom scale without them runs neither.
"""

from __future__ import annotations

import importlib.util
from collections.abc import Mapping, Sequence
from typing import Any

from cogskills.reports import success_rate
from cogskills.validation import ValidationError

from ._dispatch import run_episodes
from ._episodes import episode_stem
from ._scene_episode import SCENE_ACTIONS, build_scene_memory, scene_specs
from ._scene_metrics import scene_metrics
from ._specs import pick_specs, valve_specs
from ._state import PipelineState, _cfg, _engine_name, _on_engine, _url, other_engine

__all__ = ["SCENE_DEMO_SEED0", "SCENE_RUN_SEED0", "SCENE_TRACK_SEED0", "check_scene_scale"]

#: first seed of the scene demonstrations (per action, as ``benchmarks/campaigns.py`` records them)
SCENE_DEMO_SEED0 = 100
#: first seed of the labelled development scenes the tracks' classifier learns from
SCENE_TRACK_SEED0 = 200
#: first seed of the open scenes the robot runs
SCENE_RUN_SEED0 = 600
#: the largest count of each block: demonstrations stay below the classifier's seeds, the
#: classifier's below the runs', the runs below the evaluation seeds' range (development only)
_MAX = {"demos": SCENE_TRACK_SEED0 - SCENE_DEMO_SEED0, "track_scenes": SCENE_RUN_SEED0 - SCENE_TRACK_SEED0}
_MAX_RUNS = 1000 - SCENE_RUN_SEED0


def _count(where: str, value: Any, low: int, high: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise ValidationError(f"{where} must be a whole number from {low} to {high}, got {value!r}")
    return value


def check_scene_scale(scenes: Any) -> dict[str, Any] | None:
    """A scale's ``scenes`` entry, checked: None (no open scenes) or ``{"demos": {action: n},
    "track_scenes": n, "runs": {action: n}}`` (raises ValidationError naming the field)."""
    if scenes is None:
        return None
    if not isinstance(scenes, Mapping) or set(scenes) != {"demos", "track_scenes", "runs"}:
        raise ValidationError("scale.scenes must be None or a mapping with demos, track_scenes and runs")
    out: dict[str, Any] = {
        "track_scenes": _count("scale.scenes.track_scenes", scenes["track_scenes"], 0, _MAX["track_scenes"])
    }
    for key, low, high in (("demos", 1, _MAX["demos"]), ("runs", 0, _MAX_RUNS)):
        per = scenes[key]
        if not isinstance(per, Mapping) or not per or set(per) - set(SCENE_ACTIONS):
            raise ValidationError(f"scale.scenes.{key} must map actions of {', '.join(SCENE_ACTIONS)} to counts")
        out[key] = {str(a): _count(f"scale.scenes.{key}.{a}", n, low, high) for a, n in per.items()}
    return out


def _scene_cfg(state: PipelineState) -> dict[str, Any] | None:
    cfg = _cfg(state)
    if not isinstance(cfg.get("engines", False), bool):
        raise ValidationError(f"scale.engines must be true or false, got {cfg['engines']!r}")
    return check_scene_scale(cfg.get("scenes"))


def _stage_scene(state: PipelineState) -> None:
    """Record scene demonstrations, fit the scene memory, run the open scenes (module docstring)."""
    import time

    from scenarios.expert_scene import record_scene

    sc = _scene_cfg(state)
    if sc is None:
        state.loop["scene"] = None
        return
    t0 = time.perf_counter()
    demos = [d for a, n in sc["demos"].items() for d in record_scene(a, n, seed=SCENE_DEMO_SEED0, engine=state.engine)]
    t1 = time.perf_counter()
    url = f"sqlite:///{(state.out / 'scene.db').resolve()}"
    track_seeds = list(range(SCENE_TRACK_SEED0, SCENE_TRACK_SEED0 + sc["track_scenes"]))
    build_scene_memory(url, demos, random_state=state.seed, track_seeds=track_seeds, engine=state.engine)
    t2 = time.perf_counter()
    per_action = [scene_specs(range(SCENE_RUN_SEED0, SCENE_RUN_SEED0 + n), [a]) for a, n in sc["runs"].items()]
    specs = _on_engine(state, [s for specs_a in per_action for s in specs_a])
    results = run_episodes(
        specs,
        url,
        workers=state.workers,
        ray=state.ray,
        log_dir=state.out / "logs",
        progress=state.progress,
        desc="open scenes",
    )
    state.loop["scene"] = {
        "results": results,
        "settings": sc,
        "demonstrations": {
            a: {
                "scenes": sc["demos"][a],
                "taught": sum(d.action == a for d in demos),
                "successful": sum(d.action == a and bool(d.meta.get("success")) for d in demos),
            }
            for a in sc["demos"]
        },
        "seeds": {
            "demonstrations": list(range(SCENE_DEMO_SEED0, SCENE_DEMO_SEED0 + max(sc["demos"].values()))),
            "track_classifier": track_seeds,
            "runs": sorted({int(s["seed"]) for s in specs}),
        },
        "timings_s": {"record": t1 - t0, "memory": t2 - t1, "runs": time.perf_counter() - t2},
    }


def scene_section(scene: Mapping[str, Any] | None) -> dict[str, Any] | None:
    """The open scenes' part of ``autonomy.json``: :func:`scene_metrics` with every rate of
    independent episodes also as a :func:`~cogskills.reports.success_rate` entry (counts and
    the 95 % interval), the runs' pictures, the memory's demonstrations and the seeds."""
    if scene is None:
        return None
    rows = [r for r in scene["results"] if not r.get("error")]
    m = scene_metrics(scene["results"])

    def rate(sel: Sequence[Any]) -> Any:
        return success_rate([bool(v) for v in sel])

    counts = {
        "success": rate([r.get("success") for r in rows]),
        "by_cell": {
            k: rate([r.get("success") for r in rows if f"{r.get('action')}/{r.get('goal_object')}" == k])
            for k in m["by_cell"]
        },
        "by_objects": {
            k: rate([r.get("success") for r in rows if str(r.get("objects")) == k]) for k in m["by_objects"]
        },
        "target_right": rate([r["target_right"] for r in rows if r.get("target_right") is not None]),
        "wrong_object": rate([r.get("wrong_object") is not None for r in rows]),
        "grasp_agreement": rate(
            [
                r["decided_grasp"] == r["teacher_grasp"]
                for r in rows
                if r.get("decided_grasp") and r.get("teacher_grasp")
            ]
        ),
        "fallback_used": rate([r["fallback_used"] for r in rows if r.get("fallback_used") is not None]),
    }
    return {
        "metrics": m,
        "counts": counts,
        "runs": list(scene.get("runs", [])),
        "demonstrations": scene["demonstrations"],
        "seeds": scene["seeds"],
        "timings_s": scene["timings_s"],
    }


def _stage_scene_figures(state: PipelineState) -> None:
    """Per open-scene run: its top-down picture (``scenes/STEM.png``) and its replay page."""
    from cogskills.execution import RunLog
    from cogskills.reports import write_replay
    from scenarios._scene_layout import draw_layout
    from scenarios.scene_record import scene_path

    from ._scene_figure import plot_scene_run

    scene = state.loop.get("scene")
    if scene is None:
        return
    logs, shown = state.out / "logs", []
    for r in scene["results"]:
        stem = logs / episode_stem(r)
        if r.get("error") or not stem.with_suffix(".json").exists():
            continue
        log = RunLog.load(stem)
        outcome = "success" if r.get("success") else "failure"
        n = r.get("objects")
        title = f"{r['action']} {r.get('goal_object')}, {n} object{'' if n == 1 else 's'}, seed {r['seed']}: {outcome}"
        write_replay(log, state.out / "replay", stem.name, title=title, back="../index.html", overwrite=True)
        lay = draw_layout(int(r["world_seed"]), objects=r.get("objects"), action=str(r["action"]))  # the truth side
        plot_scene_run(
            log,
            scene_path(stem),
            state.out / "scenes" / f"{stem.name}.png",
            title=title,
            goal_xy=lay.objects[lay.goal].xy,
        )
        shown.append(
            {
                "title": title,
                "png": f"scenes/{stem.name}.png",
                "html": f"replay/{stem.name}.html",
                "success": bool(r.get("success")),
                "reason": str(r.get("reason")),
                "decided_grasp": r.get("decided_grasp"),
                "teacher_grasp": r.get("teacher_grasp"),
                "scene_record": scene_path(stem).exists(),
            }
        )
    scene["runs"] = shown


def _mujoco_missing() -> str | None:
    """Why MuJoCo episodes cannot run here (None: they can)."""
    if importlib.util.find_spec("mujoco") is None:
        return "the mujoco package is not installed (pip install 'cogskills[mujoco]')"
    return None


#: per task of the ``engines`` stage, the scenario whose engines its world is registered for
_ENGINE_SCENARIOS = {"valve": "valve_turning", "pick": "pick", "scene": "pick_scene"}


def _stage_engines(state: PipelineState) -> None:
    """One episode of each task on the other engine (:func:`other_engine`) with the skills the
    loop learned on its own: a valve turn, a pick of the first demonstrated cell and the first
    open scene of the scene stage (on its memory), each where its world is registered."""
    import scenarios

    cfg = _cfg(state)
    if not cfg.get("engines", False):
        state.loop["engines"] = None
        return
    other = other_engine(state.engine)
    missing = _mujoco_missing() if other == "mujoco" else None
    world = {task: missing is None and other in scenarios.engines(name) for task, name in _ENGINE_SCENARIOS.items()}
    specs: dict[str, dict[str, Any]] = {}
    if world["valve"]:
        valve = valve_specs([state.seed], strategies=("pdmp",), valves=cfg["valves"][:1], turns=1, levels=("none",))
        specs["valve"] = {**valve[0], "engine": other}
    if world["pick"]:  # one episode of the first demonstrated cell
        pick = pick_specs([state.seed], cells=cfg["cells"][:1], attempts=1, demonstrated=cfg["cells"])[0]
        specs["pick"] = {**pick, "engine": other}
    results: dict[str, Any] = {}
    if specs:
        ran = run_episodes(list(specs.values()), _url(state), workers=1, log_dir=state.out / "logs", progress=False)
        results = dict(zip(specs, ran))
    scene = state.loop.get("scene")
    if world["scene"] and scene and scene["results"]:  # the scene stage's first scene, on its memory
        first = scene["results"][0]
        specs["scene"] = {**scene_specs([int(first["seed"])], [str(first["action"])])[0], "engine": other}
        url = f"sqlite:///{(state.out / 'scene.db').resolve()}"
        results["scene"] = run_episodes([specs["scene"]], url, workers=1, log_dir=state.out / "logs", progress=False)[0]
    rows = [
        _engine_row(state, task, other, specs.get(task), results.get(task), missing, world[task])
        for task in ("valve", "pick", "scene")
    ]
    state.loop["engines"] = {"rows": rows, "results": list(results.values())}


def _engine_row(
    state: PipelineState,
    task: str,
    engine: str,
    spec: Mapping[str, Any] | None,
    res: Mapping[str, Any] | None,
    missing: str | None,
    world: bool,
) -> dict[str, Any]:
    """One row of the page's Engines table: what ran on ``engine``, its outcome, and the same world's
    outcome on the loop's own engine (``world``: the task's world is registered for ``engine``)."""
    learned = _engine_name(state.engine)
    what = {
        "valve": f"valve turn (p-DMP, calm water), skills learned in {learned}",
        "pick": f"pick (first demonstrated cell), skills learned in {learned}",
        "scene": f"open scene (the first of the open scenes above), skills learned in {learned}",
    }[task]
    row: dict[str, Any] = {
        "task": task,
        "engine": engine,
        "learned_in": state.engine,
        "what": what,
        "ran": res is not None,
    }
    if res is None:
        if missing:
            row["note"] = missing
        elif not world:
            kind = "open scene" if task == "scene" else task
            row["note"] = f"no {_engine_name(engine)} {kind} world is registered"
        elif task == "scene":
            row["note"] = "no open scene ran"
        else:
            row["note"] = "not run"
        return row
    scene = state.loop.get("scene") or {}
    own = scene.get("results", []) if task == "scene" else state.loop.get(task, [])
    same = [
        r
        for r in own
        if r.get("world_seed") == res.get("world_seed")
        and all(r.get(k) == res.get(k) for k in ("strategy", "action", "object", "grasp", "valve", "level"))
    ]
    log = f"logs/{episode_stem(spec or res)}.json"
    row.update(
        success=bool(res.get("success")),
        reason=str(res.get("reason")),
        error=res.get("error"),
        world_seed=res.get("world_seed"),
        wall_s=res.get("wall_s"),
        log=log if (state.out / log).exists() else None,
        own_success=bool(same[0].get("success")) if same else None,
    )
    return row
