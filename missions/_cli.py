"""Commands that need a world: ``record``, ``run``, ``autonomy``, ``pipeline`` and ``snapshot``.

They reach the ``cogskills`` command line through the entry-point group
``cogskills.commands`` (see :mod:`cogskills.cli`).  Every input, output path
and the skill memory are checked before the first episode, so a campaign
never runs for an hour to fail on its last write.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from cogskills._atomic import check_destination, looks_like_output, staged_dir, write_text
from cogskills._limits import MAX_EPISODES, MAX_REPEATS, check_count, check_seed, check_workers
from cogskills.cli._memory import add_db_argument, open_memory, positive_int
from cogskills.cli._output import JSON_HELP, json_value, print_json
from cogskills.data import Context
from cogskills.progress import bar
from cogskills.validation import ValidationError

__all__ = ["add_commands"]

_NO_PROGRESS = "hide the progress bars"
#: help of ``--json`` on the commands whose only output is already one JSON line
_JSON_ALWAYS = "print the result as one JSON object on the last line of stdout (this command always does)"


def _progress(args: argparse.Namespace) -> bool | None:
    return False if args.no_progress else None


def _check_out_file(path: str | None, flag: str = "--out", force: bool = False) -> Path | None:
    """Prove ``path`` can be written (a file in an existing, writable folder) before the work.

    A symbolic link is refused, and an existing file unless ``force`` and it
    looks like what the command writes (see `cogskills._atomic`).
    """
    if path is None:
        return None
    p = Path(path)
    if p.is_dir() and not p.is_symlink():
        raise ValidationError(f"{flag} {p} is a directory; give a file path such as {p / 'campaign.json'}")
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise ValidationError(f"{flag} {p}: folder {parent} does not exist; create it first")
    return check_destination(p, overwrite=force, is_ours=looks_like_output, flag=flag)


def _check_out_names(folder: str, names: Sequence[str], flag: str, force: bool) -> None:
    """Refuse ``folder`` (a link, a file) or files of ``names`` in it before the work starts; creates nothing."""
    f = check_destination(folder, kind="folder", merge=True, flag=flag)
    for name in names:
        check_destination(f / name, overwrite=force, is_ours=looks_like_output, flag=flag)


# --------------------------------------------------------------------------- record
def _record_names(args: argparse.Namespace, name: str) -> list[str]:
    return [f"{name}_{args.seed + i:04d}.npz" for i in range(args.attempts)]


def _finish(args: argparse.Namespace, demos: list[Any], name: str) -> int:
    out: dict[str, Any] = {"attempts": len(demos), "successes": sum(bool(d.meta.get("success")) for d in demos)}
    if args.out:
        from cogskills.io import save_npz

        folder = Path(args.out)
        paths = []
        with staged_dir(folder, merge=True, overwrite=args.force, is_ours=looks_like_output, flag="--out") as tmp:
            for i, d in enumerate(demos):
                file = f"{name}_{args.seed + i:04d}.npz"
                save_npz(tmp / file, d)
                paths.append(str(folder / file))
        out["files"] = paths
    if not args.no_register:
        with open_memory(args) as mem:
            res = mem.register(demos)
        out["registered"] = {"ids": list(res.ids), "new": len(res.new), "duplicates": len(res.duplicates)}
    print_json(out)
    return 0


def _record_preflight(args: argparse.Namespace, name: str) -> None:
    check_count("--attempts", args.attempts, MAX_REPEATS, "MAX_REPEATS")
    check_seed("--seed", args.seed, span=args.attempts)
    if args.out:
        _check_out_names(args.out, _record_names(args, name), "--out", args.force)


#: per task, the scenario whose engines its worlds are built on, and how a message names them
_ENGINE_WORLDS = {
    "valve": ("valve_turning", "the valve world has"),
    "pick": ("pick", "the pick world has"),
    "scene": ("pick_scene", "the open scenes have"),
}


def _check_engine(engine: Any, task: str, where: str | None = None) -> str:
    """``engine`` when the task's world is built on it, else a ValidationError naming ``--engine``,
    the engines and (``where``) where the engine came from."""
    import scenarios

    name, world = _ENGINE_WORLDS[task]
    available = scenarios.engines(name)
    if engine not in available:
        at = "" if where is None else f" ({where})"
        raise ValidationError(f"--engine: {world} no {engine!r} engine{at}; expected {' or '.join(available)}")
    return str(engine)


def _add_engine_argument(p: argparse.ArgumentParser, default_help: str) -> None:
    # the names of scenarios.ENGINES, written out so that building the parser imports no world
    p.add_argument(
        "--engine", default="pybullet", help=f"physics engine of the world: pybullet or mujoco ({default_help})"
    )


def _cmd_record_valve(args: argparse.Namespace) -> int:
    from cogskills.labels import REGIMES
    from scenarios.expert import STRATEGIES, record_valve

    REGIMES.check(args.current)
    if args.strategy not in ("auto", *STRATEGIES):
        raise ValidationError(f"unknown strategy {args.strategy!r}; expected auto, {', '.join(STRATEGIES)}")
    if args.valve is not None and not 0 <= args.valve <= 3:
        raise ValidationError(f"Expected --valve between 0 and 3, got {args.valve}")
    _check_engine(args.engine, "valve")
    if args.gui and args.engine != "pybullet":
        raise ValidationError(
            f"--gui: the {args.engine} valve world is headless; leave out --gui or use --engine pybullet"
        )
    _record_preflight(args, f"valve_{args.current}")
    demos = record_valve(
        args.attempts,
        current=args.current,
        seed=args.seed,
        strategy=args.strategy,
        valve=args.valve,
        gui=args.gui,
        engine=args.engine,
        progress=lambda it: bar(it, desc=f"valve ({args.current})", unit="attempt", enabled=_progress(args)),
    )
    return _finish(args, demos, f"valve_{args.current}")


def _cmd_record_pick(args: argparse.Namespace) -> int:
    from cogskills.labels import ACTIONS, GRASPS, OBJECTS
    from scenarios.expert_pick import record_pick

    OBJECTS.check(args.object)
    GRASPS.check(args.grasp)
    if args.action not in ("pick-up", "push"):
        ACTIONS.check(args.action)
        raise ValidationError(f"record pick does actions pick-up or push, got {args.action!r}")
    _check_engine(args.engine, "pick")
    if args.gui and args.engine != "pybullet":
        raise ValidationError(
            f"--gui: the {args.engine} pick world is headless; leave out --gui or use --engine pybullet"
        )
    _record_preflight(args, f"{args.action}_{args.object}_{args.grasp}")
    demos = []
    for i in bar(
        range(args.attempts), desc=f"{args.action} {args.object}/{args.grasp}", unit="attempt", enabled=_progress(args)
    ):
        demos += record_pick(
            args.object, args.grasp, 1, args.seed + i, action=args.action, gui=args.gui, engine=args.engine
        )
    return _finish(args, demos, f"{args.action}_{args.object}_{args.grasp}")


def _add_record(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    def common(p: argparse.ArgumentParser) -> None:
        p.add_argument("--attempts", type=positive_int, default=4, help="number of attempts (default 4)")
        p.add_argument("--seed", type=int, default=0, help="base seed; attempt i uses seed+i (default 0)")
        add_db_argument(p)
        p.add_argument("--out", metavar="DIR", default=None, help="also write one .npz file per demonstration here")
        p.add_argument("--force", action="store_true", help="replace .npz files of the same names in --out")
        p.add_argument("--no-register", action="store_true", help="do not store the demonstrations in the memory")
        p.add_argument("--gui", action="store_true", help="show the PyBullet GUI (when a display exists)")
        p.add_argument("--no-progress", action="store_true", help=_NO_PROGRESS)
        p.add_argument("--json", action="store_true", help=_JSON_ALWAYS)

    p = sub.add_parser(
        "record",
        help="record expert demonstrations in the simulated world",
        description="Let the scripted expert solve a task in the simulated I-AUV world and "
        "store each attempt as a labelled demonstration.",
    )
    rs = p.add_subparsers(dest="world", metavar="WORLD")
    v = rs.add_parser(
        "valve",
        help="valve turning under a water current",
        description="Valve turning (Carrera et al.): the current estimator runs before "
        "each attempt; the strategy follows the estimated current.",
    )
    v.add_argument("--current", default="none", help="current level: none, moderate or high (default none)")
    v.add_argument("--strategy", default="auto", help="auto, perpendicular or angled (default auto)")
    v.add_argument("--valve", type=int, default=None, help="valve index 0-3 (default: attempt i uses i %% 4)")
    _add_engine_argument(v, "default pybullet; mujoco needs the mujoco package")
    common(v)
    v.set_defaults(func=_cmd_record_valve)
    k = rs.add_parser(
        "pick",
        help="pick-up or push of a box, stone or vessel",
        description="Pick-up (or push) with the jaw, the vehicle held at a fixed pose (Santos et al.).",
    )
    k.add_argument("--object", default="box", help="box, stone or vessel (default box)")
    k.add_argument("--grasp", default="top", help="top, lateral or front (default top)")
    k.add_argument("--action", default="pick-up", help="pick-up or push (default pick-up)")
    _add_engine_argument(k, "default pybullet; mujoco needs the mujoco package")
    common(k)
    k.set_defaults(func=_cmd_record_pick)
    from ._scene_cli import add_record_scene

    add_record_scene(rs)

    def no_world(_: argparse.Namespace) -> int:
        p.print_usage(sys.stderr)
        print("cogskills record: error: give a world: valve, pick or scene", file=sys.stderr)
        return 2

    p.set_defaults(func=no_world)


# --------------------------------------------------------------------------- run
def _preflight_memory(args: argparse.Namespace, task: str) -> str:
    """Open the memory, check it holds a training run and load every model the campaign needs."""
    from cogskills.execution import MemoryProbe

    with open_memory(args, create=False, readonly=True) as memory:
        url: str = memory.db.url
        probe = MemoryProbe(memory)
        if probe.manifest is None:
            raise ValidationError(
                f"the memory at {memory.db.safe_url} holds no trained models; run `cogskills train --db URL` first"
            )
        valve = [lf for lf in probe.manifest.leaves if lf["key"][0] == "valve-turn"]
        leaves = valve if task == "valve" else [lf for lf in probe.manifest.leaves if lf not in valve]
        if not leaves:
            raise ValidationError(
                f"the memory's training run holds no {task} skills; record {task} "
                f"demonstrations and run `cogskills train` again"
            )
        for lf in leaves:
            probe.query(Context(*lf["key"]), lf["kind"])
        for name in probe.manifest.named:
            probe.named(name)
    return url


def _run_specs(args: argparse.Namespace, seeds: list[int]) -> list[dict[str, Any]]:
    """The campaign's episode specs, their count checked against the limit first."""
    from .campaigns import PICK_DEMONSTRATED, PICK_EMPTY, PICK_SWAPPED, parse_seeds, pick_specs, valve_specs

    _check_engine(args.engine, args.task)
    if args.task == "valve":
        check_count("--turns", args.turns, MAX_REPEATS, "MAX_REPEATS")
        strategies = tuple(s for s in args.strategies.split(",") if s)
        valves = parse_seeds(args.valves, "--valves", 4)
        levels = tuple(args.levels.split(","))
        _check_episodes(len(seeds) * len(strategies) * len(valves) * len(levels) * args.turns)
        specs = valve_specs(
            seeds,
            strategies=strategies,
            turns=args.turns,
            valves=valves,
            levels=levels,
            reach_mode=args.reach_mode,
            context=args.context,
        )
    else:
        check_count("--attempts", args.attempts, MAX_REPEATS, "MAX_REPEATS")
        cells = None if args.cells is None else _parse_cells(args.cells)
        swapped = PICK_SWAPPED if args.swapped else ()
        n_cells = len(PICK_DEMONSTRATED) + len(PICK_EMPTY) if cells is None else len(cells)
        _check_episodes(len(seeds) * (n_cells + len(swapped)) * args.attempts)
        specs = pick_specs(seeds, cells=cells, attempts=args.attempts, context=args.context, swapped=swapped)
    for sp in specs:  # a setting of the world, never told to the robot
        sp["engine"] = args.engine
    return specs


def _print_campaign(args: argparse.Namespace, table: Any, n_episodes: int, seeds: list[int]) -> None:
    """The success table as text (or as one JSON line with ``--json``)."""
    from .campaigns import VALVE_LEVELS

    if args.json:
        print_json(table)
    elif args.task == "valve":
        print(f"valve campaign ({args.context} context): {n_episodes} episodes, seeds {_seed_text(seeds)}")
        print("strategy   " + "".join(f"{lv:>10}" for lv in VALVE_LEVELS))
        for s, row in table.items():
            print(f"{s:<11}" + "".join(f"{100 * row[lv]:>9.1f}%" if lv in row else f"{'-':>10}" for lv in VALVE_LEVELS))
    else:
        print(f"pick campaign ({args.context} context): {n_episodes} episodes, seeds {_seed_text(seeds)}")
        for cell, v in table["cells"].items():
            print(f"  {cell:<28} {100 * v:5.1f}%")
        print(f"  demonstrated cells {_pct(table['demonstrated'])}, fallback cells {_pct(table['fallback'])}")
        if args.swapped:
            print(f"  swapped-object cells {_pct(table['swapped_object'])}")


def _cmd_run(args: argparse.Namespace) -> int:
    from cogskills.reports import context_table, count_errors, pick_table, valve_table

    from ._scene_cli import check_scene_options, cmd_run_scene
    from .campaigns import episode_stem, parse_seeds, run_episodes, strip_traces

    if args.task == "scene":
        return cmd_run_scene(args)
    check_scene_options(args)
    seeds = parse_seeds(args.seeds)
    if args.ray is None:
        check_workers("--workers", args.workers)
    specs = _run_specs(args, seeds)
    out = _check_out_file(args.out, force=args.force)
    if args.logs:
        names = [f"{episode_stem(sp)}{sfx}" for sp in specs for sfx in (".npz", ".json", ".scene.json")]
        _check_out_names(args.logs, names, "--logs", args.force)
    url = _preflight_memory(args, args.task)
    with contextlib.ExitStack() as stack:
        logs = None
        if args.logs:  # the logs are moved into --logs when the campaign is over
            logs = stack.enter_context(
                staged_dir(args.logs, merge=True, overwrite=args.force, is_ours=looks_like_output, flag="--logs")
            )
        res = run_episodes(
            specs,
            url,
            workers=args.workers,
            ray=args.ray,
            log_dir=logs,
            progress=_progress(args),
            desc=f"{args.task} campaign",
        )
    table: Any = valve_table(res) if args.task == "valve" else pick_table([r for r in res if not r.get("swapped")])
    if args.task == "pick" and args.swapped:
        table["swapped_object"] = context_table(res)["swapped_object"][args.context]
    n_err = count_errors(res)
    if out is not None:
        write_text(
            out,
            json.dumps(
                json_value({"table": table, "errors": n_err, "episodes": [strip_traces(r) for r in res]}),
                indent=1,
                allow_nan=False,
            ),
            overwrite=args.force,
            is_ours=looks_like_output,
            flag="--out",
        )
    _print_campaign(args, table, len(res), seeds)
    first = next((r["error"] for r in res if r.get("error")), "")
    return _exit_for_errors(
        "run", n_err, f"{n_err} of {len(res)}", f"first: {first}; they are left out of the success rates"
    )


def _check_episodes(n: int) -> None:
    """Refuse a campaign of more than ``MAX_EPISODES`` episodes before any is built."""
    if n > MAX_EPISODES:
        raise ValidationError(
            f"the campaign asks for {n} episodes, over the limit of {MAX_EPISODES} (MAX_EPISODES); "
            f"give fewer seeds, cells, --attempts or --turns"
        )


def _parse_cells(text: str) -> list[tuple[str, str, str]]:
    """``--cells`` as (action, object, grasp) triples, every label checked."""
    from cogskills.labels import ACTIONS, GRASPS, OBJECTS

    cells = []
    for item in text.split(","):
        parts = tuple(p.strip() for p in item.split("/"))
        if len(parts) != 3:
            raise ValidationError(f"--cells must look like pick-up/box/top,push/box/front; got {text!r}")
        action, obj, grasp = parts
        try:
            ACTIONS.check(action)
            OBJECTS.check(obj)
            GRASPS.check(grasp)
        except ValidationError as exc:
            raise ValidationError(f"--cells {item!r}: {exc}") from None
        if action not in ("pick-up", "push"):
            raise ValidationError(f"--cells {item!r}: the pick world does actions pick-up or push, got {action!r}")
        cells.append((action, obj, grasp))
    return cells


def _exit_for_errors(command: str, n_err: int, count: str, detail: str) -> int:
    """Exit code of a campaign command: 1, with one line on stderr, when episodes ended in an error."""
    if not n_err:
        return 0
    print(
        f"cogskills {command}: failed: {count} episodes ended in an error that is not the robot's ({detail})",
        file=sys.stderr,
    )
    return 1


def _seed_text(seeds: Sequence[int]) -> str:
    if len(seeds) > 2 and list(seeds) == list(range(seeds[0], seeds[-1] + 1)):
        return f"{seeds[0]}-{seeds[-1]}"
    return ",".join(str(s) for s in seeds)


def _pct(v: float | None) -> str:
    return "-" if v is None else f"{100 * v:.1f}%"


def _add_loop_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--workers", type=positive_int, default=2, help="local processes for the campaigns (default 2)")
    p.add_argument(
        "--ray", metavar="ADDRESS", default=None, help="run the episodes on Ray: a cluster address, 'auto', or 'local'"
    )


def _add_run(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    r = sub.add_parser(
        "run",
        help="autonomous campaign: valve protocol, pick cells or open scenes",
        description="Run the executor in the simulated worlds with the stored skills "
        "(open scenes: against a memory of `cogskills record scene`). "
        "Episodes that fail for a reason that is not the robot's (a fault in the "
        "code, the memory or the file system) are counted apart and make the "
        "command exit 1.",
    )
    r.add_argument("task", choices=("valve", "pick", "scene"))
    add_db_argument(r)
    r.add_argument("--seeds", default="0", help="seeds, e.g. 0,1,2 or 0-4 (default 0)")
    r.add_argument("--turns", type=positive_int, default=3, help="valve: attempts per valve and level (default 3)")
    r.add_argument("--strategies", default="pdmp,single", help="valve: pdmp, single or both")
    r.add_argument("--valves", default="0-3", help="valve: valve indices (default 0-3)")
    r.add_argument("--levels", default="none,moderate,high", help="valve: current levels")
    r.add_argument(
        "--reach-mode",
        default="guarded",
        choices=("guarded", "dmp"),
        help="valve: the executor's reach, 'guarded' (aligned on the sensed bar, default) or "
        "'dmp' (the reach DMP reproduced as the papers do)",
    )
    r.add_argument(
        "--context",
        default="inferred",
        choices=("inferred", "given"),
        help="how the executor gets the object and the grasp: 'inferred' by the robot from its "
        "sensing, the mission goal only (default), or 'given' from the cell (the ablation)",
    )
    r.add_argument(
        "--swapped",
        action="store_true",
        help="pick: add the swapped-object cells (the world holds another object than the one believed)",
    )
    _add_engine_argument(r, "default pybullet; mujoco needs the mujoco package")
    r.add_argument("--attempts", type=positive_int, default=3, help="pick: attempts per cell (default 3)")
    r.add_argument(
        "--cells",
        default=None,
        help="pick: cells action/object/grasp, comma-separated (default: demonstrated + empty ones)",
    )
    from ._scene_cli import add_run_scene_arguments

    add_run_scene_arguments(r)
    _add_loop_arguments(r)
    r.add_argument("--logs", default=None, metavar="DIR", help="write every run log (NPZ + JSON) here")
    r.add_argument("--out", default=None, metavar="FILE", help="write the table and episodes as JSON")
    r.add_argument("--force", action="store_true", help="replace an existing --out file and run logs of the same names")
    r.add_argument("--json", action="store_true", help="print the table as one JSON object on the last line of stdout")
    r.add_argument("--no-progress", action="store_true", help=_NO_PROGRESS)
    r.set_defaults(func=_cmd_run)


# --------------------------------------------------------------------------- the whole loop
def _cmd_autonomy(args: argparse.Namespace) -> int:
    from .campaigns import check_job_engine, run_autonomy

    if args.ray is None:
        check_workers("--workers", args.workers)
    check_seed("--seed", args.seed)
    check_job_engine(args.engine, "--engine")

    s = run_autonomy(
        args.out,
        db_url=args.db,
        quick=args.quick,
        workers=args.workers,
        ray=args.ray,
        seed=args.seed,
        progress=_progress(args),
        engine=args.engine,
    )
    v = s["valve"]
    index = Path(args.out) / "index.html"
    if args.json:
        print_json({**s, "index": str(index)})
    else:
        print(
            f"autonomy: valve p-DMP {v.get('pdmp')}, single {v.get('single')}; pick demonstrated "
            f"{_pct(s['pick']['demonstrated'])}, fallback {_pct(s['pick']['fallback'])}; wrote {index}"
        )
    return _exit_for_errors("autonomy", s["errors"], str(s["errors"]), f"see {Path(args.out) / 'episodes.json'}")


def _cmd_pipeline(args: argparse.Namespace) -> int:
    from cogskills.datasets import lasa_shapes

    from .campaigns import PipelineState, check_job_engine, pipeline_stages, run_pipeline

    if args.shape not in lasa_shapes():
        raise ValidationError(f"unknown --shape {args.shape!r}; expected one of {', '.join(lasa_shapes())}")
    if args.ray is None:
        check_workers("--workers", args.workers)
    check_seed("--seed", args.seed)
    if args.autonomy:
        check_job_engine(args.engine, "--engine")
    elif args.engine != "pybullet":
        raise ValidationError("--engine: the LASA models build no world; add --autonomy or leave out --engine")
    state = PipelineState(
        out=Path(args.out),
        shape=args.shape,
        quick=args.quick,
        seed=args.seed,
        autonomy=args.autonomy,
        workers=args.workers,
        ray=args.ray,
        engine=args.engine,
    )
    run_pipeline(state, pipeline_stages(autonomy=args.autonomy), progress=_progress(args))
    parts = [f"GMR (K={state.models['gmr'].n_components_}) rmse {state.metrics['gmr']['median_rmse']:.3f}"]
    if "dmp" in state.metrics:
        parts.append(
            f"DMP rmse {state.metrics['dmp']['median_rmse']:.3f}, final {state.metrics['dmp']['median_final']:.3f}"
        )
    n_err = state.metrics.get("autonomy", {}).get("errors", 0)
    if args.json:
        print_json(
            {
                "shape": state.shape,
                "n_demos": len(state.demos),
                "metrics": state.metrics,
                "artifacts": [str(p) for p in state.artifacts],
                "errors": n_err,
            }
        )
    else:
        print(
            f"pipeline: LASA {state.shape}, {len(state.demos)} demos; "
            + "; ".join(parts)
            + f" (median, in-sample); wrote {', '.join(str(p) for p in state.artifacts)}"
        )
    return _exit_for_errors("pipeline", n_err, str(n_err), f"see {state.out / 'episodes.json'}")


def _add_loop(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    a = sub.add_parser(
        "autonomy",
        help="the whole loop: record, register, train, campaigns, report",
        description="Record expert demonstrations, register them, train, run the valve and "
        "pick campaigns, write the confusion report, tables and plots with an index.",
    )
    a.add_argument("--out", default="results", help="output folder (default results)")
    a.add_argument("--db", metavar="URL", default=None, help="skill memory URL (default: a SQLite file inside --out)")
    a.add_argument("--quick", action="store_true", help="a few-minute version")
    a.add_argument("--seed", type=int, default=0, help="seed of the demonstrations, training and worlds")
    _add_engine_argument(a, "default pybullet, every world of the loop; its Engines rows run on the other one")
    _add_loop_arguments(a)
    a.add_argument("--no-progress", action="store_true", help=_NO_PROGRESS)
    a.add_argument("--json", action="store_true", help=JSON_HELP)
    a.set_defaults(func=_cmd_autonomy)

    p = sub.add_parser(
        "pipeline",
        help="the main job: fit the skill models and write plots + a JSON summary",
        description="Fit a GMMSkill (GMR) and an AttractorDMP on a LASA shape, reproduce every "
        "demonstration, and write lasa_<shape>.png and summary.json into --out; with --autonomy, "
        "the whole loop too (see `cogskills autonomy`).",
    )
    p.add_argument("--out", default="results", help="output directory (default: results)")
    p.add_argument("--shape", default="Angle", help="LASA shape (default: Angle)")
    p.add_argument(
        "--quick", action="store_true", help="sub-sampled demonstrations and smaller models, for a fast smoke run"
    )
    p.add_argument("--seed", type=int, default=0, help="random seed (default: 0)")
    p.add_argument("--no-progress", action="store_true", help=_NO_PROGRESS)
    p.add_argument(
        "--autonomy",
        action="store_true",
        help="also run the whole autonomy loop (record, train, campaigns, index.html)",
    )
    _add_engine_argument(p, "default pybullet, every world of the --autonomy loop; its Engines rows on the other")
    _add_loop_arguments(p)
    p.add_argument("--json", action="store_true", help=JSON_HELP)
    p.set_defaults(func=_cmd_pipeline)


# --------------------------------------------------------------------------- snapshot
def _cmd_snapshot(args: argparse.Namespace) -> int:
    from scenarios.snapshot import render

    try:
        width, height = (int(v) for v in args.size.lower().split("x"))
    except ValueError:
        raise ValidationError(f"--size must be WIDTHxHEIGHT, e.g. 960x600, got {args.size!r}") from None
    if width < 16 or height < 16:
        raise ValidationError(f"--size must be at least 16x16 pixels, got {args.size!r}")
    _check_out_file(args.out, "OUT", force=args.force)
    path = render(args.out, args.seed, width=width, height=height)
    if args.json:
        print_json({"scene": args.scene, "path": str(path), "seed": args.seed, "width": width, "height": height})
    else:
        print(path)
    return 0


def _add_snapshot(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "snapshot",
        help="render a scene to PNG (headless TinyRenderer)",
        description="Draw the valve scene: the vehicle at its stand-off in front of the panel, "
        "the arm reaching for the valve (the README's picture).",
    )
    p.add_argument("scene", choices=["valve"], help="which scene to draw")
    p.add_argument("out", nargs="?", default="docs/img/valve_scene.png", help="PNG path to write")
    p.add_argument("--seed", type=int, default=0, help="world seed (default 0)")
    p.add_argument("--size", default="960x600", help="WIDTHxHEIGHT in pixels (default 960x600)")
    p.add_argument("--force", action="store_true", help="replace OUT if it is an existing PNG image")
    p.add_argument("--json", action="store_true", help=JSON_HELP)
    p.set_defaults(func=_cmd_snapshot)


def add_commands(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Register ``record``, ``run``, ``autonomy``, ``pipeline`` and ``snapshot``."""
    _add_loop(sub)
    _add_record(sub)
    _add_run(sub)
    _add_snapshot(sub)
