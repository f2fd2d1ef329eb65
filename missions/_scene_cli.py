"""``cogskills record scene`` and ``cogskills run scene``: the open pick and push scenes.

``record scene`` lets the teacher (:func:`scenarios.expert_scene.record_scene`) solve
open scenes and builds a scene memory from its demonstrations
(:func:`missions.campaigns.build_scene_memory`: the arm's part of each demonstration
registered and trained, the scene models saved beside the SQLite file).  The memory
is built whole from one command's demonstrations, so its file must be new.

``run scene`` runs the robot in open scenes against that memory
(:func:`missions.campaigns.run_episodes`) and prints the figures of
:func:`missions.campaigns.scene_metrics`: success per (action, object) and per
number of objects, whether the acted track was the goal, wrong objects touched,
the grasp decision's agreement with the teacher and the memory's fallback use.
"""

from __future__ import annotations

import argparse
import contextlib
import json
from pathlib import Path
from typing import Any

from cogskills._atomic import looks_like_output, staged_dir, write_text
from cogskills._limits import MAX_REPEATS, check_count, check_seed, check_workers
from cogskills.cli._memory import check_db_url, positive_int
from cogskills.cli._output import json_value, print_json
from cogskills.progress import bar
from cogskills.validation import ValidationError

from ._cli import (
    _NO_PROGRESS,
    _add_engine_argument,
    _check_engine,
    _check_episodes,
    _check_out_file,
    _check_out_names,
    _exit_for_errors,
    _progress,
    _seed_text,
)

__all__ = ["add_record_scene", "add_run_scene_arguments", "check_scene_options", "cmd_run_scene"]

#: the open scenes' actions (``missions.campaigns.SCENE_ACTIONS``, written out so that
#: building the parser imports no world)
_ACTIONS = ("pick-up", "push")
#: the water currents of an open scene
_LEVELS = ("none", "moderate")


def _actions(text: str | None) -> tuple[str, ...]:
    """``--action``: one of the scene actions, or ``both`` (the default)."""
    if text is None or text == "both":
        return _ACTIONS
    if text not in _ACTIONS:
        raise ValidationError(f"--action must be pick-up, push or both, got {text!r}")
    return (text,)


def _objects(text: str | None) -> int | None:
    """``--objects``: 1, 2 or 3 objects per scene (None: seeded per scene)."""
    if text is None:
        return None
    if text.strip() not in ("1", "2", "3"):
        raise ValidationError(f"--objects must be 1, 2 or 3 (leave it out for a seeded count), got {text!r}")
    return int(text)


def _level(flag: str, text: str) -> str:
    if text not in _LEVELS:
        raise ValidationError(f"{flag} must be none or moderate (an open scene's current), got {text!r}")
    return text


def _scene_files(args: argparse.Namespace) -> tuple[str, Path, Path]:
    """The memory's URL (a SQLite file), the file and its scene models' file beside it."""
    from memory_db import describe_url, resolve_url

    url = check_db_url(args, store=True)
    target = describe_url(url)
    given = "--db" if url else "the database URL (from $COGSKILLS_DB or the default)"
    if target.dialect != "sqlite" or target.path is None:
        raise ValidationError(
            f"{given} {target.safe}: a scene memory is a SQLite file (its scene models are kept beside it); "
            f"pass e.g. --db sqlite:///scene.db"
        )
    return resolve_url(url), target.path, target.path.with_suffix(".scene.json")


# --------------------------------------------------------------------------- record scene
def _npz_name(action: str, seed: int) -> str:
    """The ``--out`` file of the demonstration of ``action`` in the scene of ``seed``."""
    return f"scene_{action}_{seed:04d}.npz"


def _record_names(args: argparse.Namespace, actions: tuple[str, ...]) -> list[str]:
    return [_npz_name(a, args.seed + i) for a in actions for i in range(args.attempts)]


def _new_memory(args: argparse.Namespace) -> tuple[str, Path, Path]:
    """The scene memory's URL and files, refused when either file exists or its folder does not."""
    url, db, models = _scene_files(args)
    for f in (db, models):
        if f.exists() or f.is_symlink():
            raise ValidationError(
                f"--db {url}: {f} exists; a scene memory is built whole from one recording, so give a new "
                f"file, e.g. --db sqlite:///{db.with_name(db.stem + '_2' + db.suffix)}, or remove {f.name}"
            )
    parent = db.parent if str(db.parent) else Path(".")
    if not parent.is_dir():
        raise ValidationError(f"--db {url}: folder {parent} does not exist; create it first")
    return url, db, models


def _record(
    args: argparse.Namespace, actions: tuple[str, ...], objects: int | None
) -> tuple[list[Any], dict[str, dict[str, int]]]:
    """The teacher in ``--attempts`` scenes per action; the demonstrations and the counts per action."""
    from scenarios.expert_scene import record_scene

    demos: list[Any] = []
    per: dict[str, dict[str, int]] = {}
    jobs = [(a, args.seed + i) for a in actions for i in range(args.attempts)]
    for a, s in bar(jobs, desc="open scenes", unit="scene", enabled=_progress(args)):
        got = record_scene(a, 1, s, objects=objects, current=args.current, engine=args.engine)
        c = per.setdefault(a, {"scenes": 0, "skipped": 0, "demonstrations": 0, "successes": 0, "reached_stance": 0})
        c["scenes"] += 1
        c["skipped"] += not got  # the teacher's rule admits no grasp in this scene
        c["demonstrations"] += len(got)
        c["successes"] += sum(bool(d.meta.get("success")) for d in got)
        c["reached_stance"] += sum(d.meta.get("flight_end") is not None for d in got)
        demos += got
    return demos, per


def _write_npz(args: argparse.Namespace, demos: list[Any]) -> list[str]:
    from cogskills.io import save_npz

    folder, paths = Path(args.out), []
    with staged_dir(folder, merge=True, overwrite=args.force, is_ours=looks_like_output, flag="--out") as tmp:
        for d in demos:
            name = _npz_name(d.action, int(d.meta["seed"]))
            save_npz(tmp / name, d)
            paths.append(str(folder / name))
    return paths


def _build(url: str, db: Path, models: Path, demos: list[Any], track_seeds: list[int]) -> None:
    """:func:`~missions.campaigns.build_scene_memory`; the files it began are removed when it fails."""
    from missions.campaigns import build_scene_memory

    try:
        build_scene_memory(url, demos, track_seeds=track_seeds)
    except BaseException:
        for f in (db, models, Path(f"{db}-wal"), Path(f"{db}-shm"), Path(f"{db}-journal")):
            with contextlib.suppress(OSError):
                f.unlink()
        raise


def _cmd_record_scene(args: argparse.Namespace) -> int:
    from missions.campaigns import parse_seeds

    actions = _actions(args.action)
    objects = _objects(args.objects)
    _level("--current", args.current)
    _check_engine(args.engine, "scene")
    check_count("--attempts", args.attempts, MAX_REPEATS, "MAX_REPEATS")
    check_seed("--seed", args.seed, span=args.attempts)
    track = [] if args.track_seeds is None else parse_seeds(args.track_seeds, "--track-seeds")
    url, db, models = _new_memory(args)
    if args.out:
        _check_out_names(args.out, _record_names(args, actions), "--out", args.force)
    demos, per = _record(args, actions, objects)
    if not demos:
        raise ValidationError(
            f"no scene of seeds {args.seed}-{args.seed + args.attempts - 1} admits a grasp; "
            f"give more --attempts or another --seed"
        )
    out: dict[str, Any] = {
        "attempts": sum(c["scenes"] for c in per.values()),
        "skipped": sum(c["skipped"] for c in per.values()),
        "demonstrations": len(demos),
        "successes": sum(c["successes"] for c in per.values()),
        "by_action": per,
    }
    if args.out:
        out["files"] = _write_npz(args, demos)
    _build(url, db, models, demos, track)
    cells = sorted({f"{d.action}/{d.object}/{d.grasp}" for d in demos if d.meta.get("flight_end") is not None})
    out["memory"] = {
        "db": url,
        "scene_models": str(models),
        "registered": sum(c["reached_stance"] for c in per.values()),
        "cells": cells,
        "track_seeds": track,
    }
    if args.json:
        print_json(out)
    else:
        _print_record(args, out)
    return 0


def _print_record(args: argparse.Namespace, out: dict[str, Any]) -> None:
    seeds = _seed_text(list(range(args.seed, args.seed + args.attempts)))
    print(f"open scenes ({args.current} current), seeds {seeds}:")
    for a, c in out["by_action"].items():
        print(
            f"  {a:<8} {c['scenes']} scenes, {c['skipped']} skipped (no grasp admitted), "
            f"{c['demonstrations']} demonstrations, {c['successes']} successful, {c['reached_stance']} at the stance"
        )
    m = out["memory"]
    kinds = f"track seeds {_seed_text(m['track_seeds'])}" if m["track_seeds"] else "goal extents only"
    print(f"  memory {m['db']}: {m['registered']} arm parts registered and trained ({', '.join(m['cells'])})")
    print(f"  scene models {m['scene_models']} (track kinds from {kinds})")
    for f in out.get("files", []):
        print(f"  wrote {f}")


def add_record_scene(rs: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add ``record scene`` to the ``record`` command's worlds."""
    s = rs.add_parser(
        "scene",
        help="open pick-up and push scenes: the teacher flies, decides the grasp and acts",
        description="Let the teacher solve open scenes (one to three objects, obstacles, the vehicle "
        "flying to its stance) and build a scene memory from its demonstrations: the arm's part of "
        "each registered and trained, the scene models (grasp decision, stance, track kinds) saved "
        "beside the SQLite file as NAME.scene.json.  The memory is built whole from this command's "
        "demonstrations, so --db must name a new SQLite file; record both actions at once.  Scenes "
        "whose teacher admits no grasp are skipped and counted.",
    )
    s.add_argument("--action", default=None, help="pick-up, push or both (default both)")
    s.add_argument("--attempts", type=positive_int, default=4, help="scenes per action (default 4)")
    s.add_argument("--seed", type=int, default=0, help="base seed; scene i of each action uses seed+i (default 0)")
    s.add_argument("--objects", default=None, help="objects per scene: 1, 2 or 3 (default: seeded per scene)")
    s.add_argument("--current", default="none", help="water current: none or moderate (default none)")
    _add_engine_argument(s, "default pybullet; mujoco needs the mujoco package")
    s.add_argument(
        "--track-seeds",
        default=None,
        metavar="SEEDS",
        help="scenes (e.g. 200-229) whose labelled tracks fit the tracks' kind classifier "
        "(default: the kinds from the demonstrations' goal extents alone)",
    )
    s.add_argument(
        "--db",
        metavar="URL",
        default=None,
        help="a new SQLite file for the scene memory, e.g. sqlite:///scene.db (default: $COGSKILLS_DB or "
        "sqlite:///./cogskills.db); its scene models go beside it as NAME.scene.json",
    )
    s.add_argument("--out", metavar="DIR", default=None, help="also write one .npz file per demonstration here")
    s.add_argument("--force", action="store_true", help="replace .npz files of the same names in --out")
    s.add_argument("--no-progress", action="store_true", help=_NO_PROGRESS)
    s.add_argument("--json", action="store_true", help="print the summary as one JSON object on the last line")
    s.set_defaults(func=_cmd_record_scene)


# --------------------------------------------------------------------------- run scene
def add_run_scene_arguments(r: argparse.ArgumentParser) -> None:
    """The ``run`` options of the open scenes alone (``run scene``)."""
    r.add_argument("--action", default=None, help="scene: pick-up, push or both (default both)")
    r.add_argument("--objects", default=None, help="scene: objects per scene, 1, 2 or 3 (default seeded)")
    r.add_argument("--level", default=None, help="scene: water current, none or moderate (default none)")
    r.add_argument(
        "--record-outcomes",
        action="store_true",
        help="scene: store each episode's outcome in the memory's outcome record (the robot's own "
        "verdict per decided action/object/grasp), which later grasp decisions weigh",
    )


def check_scene_options(args: argparse.Namespace) -> None:
    """Refuse the options of the valve and pick campaigns in ``run scene``, and the reverse."""
    if args.task != "scene":
        given = [
            f
            for f, v in (
                ("--action", args.action),
                ("--objects", args.objects),
                ("--level", args.level),
                ("--record-outcomes", args.record_outcomes),
            )
            if v
        ]
        if given:
            hint = "; the valve protocol takes --levels" if "--level" in given else ""
            raise ValidationError(f"{given[0]} is an option of `run scene`, not of `run {args.task}`{hint}")
        return
    if args.cells is not None or args.swapped:
        raise ValidationError(
            "--cells and --swapped are options of `run pick`; `run scene` takes --action and --objects"
        )
    _check_engine(args.engine, "scene")


def _scene_memory(args: argparse.Namespace) -> tuple[str, Path]:
    """The memory's URL and scene models, both checked before the first episode."""
    from cogskills.execution import MemoryProbe
    from cogskills.memory import SkillMemory
    from cogskills.tasks.scene import SceneModels

    url, _, models = _scene_files(args)
    with SkillMemory(url, create=False, readonly=True) as memory:
        probe = MemoryProbe(memory)
        leaves = [] if probe.manifest is None else [lf for lf in probe.manifest.leaves if lf["key"][0] in _ACTIONS]
        if not leaves:
            raise ValidationError(
                f"the memory at {memory.db.safe_url} holds no trained pick-up or push skills; "
                f"build a scene memory with `cogskills record scene --db URL` first"
            )
    if not models.is_file():
        raise ValidationError(
            f"--db {url}: no scene models at {models}; build the memory with `cogskills record scene --db URL`"
        )
    try:
        SceneModels.load(str(models))
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise ValidationError(
            f"--db {url}: the scene models {models} cannot be read ({exc}); record the memory anew"
        ) from None
    return url, models


def _scene_specs(
    args: argparse.Namespace, seeds: list[int], actions: tuple[str, ...], level: str, models: Path
) -> list[dict[str, Any]]:
    from missions.campaigns import scene_specs

    specs = scene_specs(seeds, actions, context=args.context, level=level, objects=args.objects)
    for sp in specs:  # where the episode loads the scene models (beside the memory's file)
        sp["scene_models"] = str(models)
        sp["engine"] = args.engine  # a setting of the world, never told to the robot
    return specs


#: the keys of each episode in ``run scene --json`` (the ``--out`` file holds every key)
_EPISODE_KEYS = (
    "action",
    "seed",
    "world_seed",
    "level",
    "context",
    "objects",
    "goal_object",
    "success",
    "reason",
    "failure",
    "stance_reached",
    "decided_grasp",
    "teacher_grasp",
    "target_right",
    "wrong_object",
    "fallback_used",
    "error",
)


def cmd_run_scene(args: argparse.Namespace) -> int:
    """``cogskills run scene`` (see the module docstring)."""
    from cogskills.reports import count_errors

    from .campaigns import episode_stem, parse_seeds, record_scene_outcomes, run_episodes, scene_metrics, strip_traces

    check_scene_options(args)
    actions, args.objects = _actions(args.action), _objects(args.objects)
    level = _level("--level", args.level or "none")
    seeds = parse_seeds(args.seeds)
    _check_episodes(len(seeds) * len(actions))
    if args.ray is None:
        check_workers("--workers", args.workers)
    out = _check_out_file(args.out, force=args.force)
    url, models = _scene_memory(args)
    specs = _scene_specs(args, seeds, actions, level, models)
    if args.logs:
        names = [f"{episode_stem(sp)}{sfx}" for sp in specs for sfx in (".npz", ".json", ".scene.json")]
        _check_out_names(args.logs, names, "--logs", args.force)
    with contextlib.ExitStack() as stack:
        logs = None
        if args.logs:  # the logs are moved into --logs when the campaign is over
            logs = stack.enter_context(
                staged_dir(args.logs, merge=True, overwrite=args.force, is_ours=looks_like_output, flag="--logs")
            )
        res = run_episodes(
            specs, url, workers=args.workers, ray=args.ray, log_dir=logs, progress=_progress(args), desc="open scenes"
        )
    if args.record_outcomes:  # the memory was read-only up to here
        record_scene_outcomes(url, res, source="run scene")
    table = scene_metrics(res)
    n_err = count_errors(res)
    if out is not None:
        doc = {"table": table, "errors": n_err, "episodes": [strip_traces(r) for r in res]}
        text = json.dumps(json_value(doc), indent=1, allow_nan=False)  # a phase never run has a NaN share
        write_text(out, text, overwrite=args.force, is_ours=looks_like_output, flag="--out")
    if args.json:
        print_json({"table": table, "errors": n_err, "episodes": [{k: r.get(k) for k in _EPISODE_KEYS} for r in res]})
    else:
        _print_scene_table(args, table, seeds)
    first = next((r["error"] for r in res if r.get("error")), "")
    return _exit_for_errors(
        "run", n_err, f"{n_err} of {len(res)}", f"first: {first}; they are left out of the success rates"
    )


def _frac(e: dict[str, Any], hits: str) -> str:
    """``rate% (k/n)``, or ``-`` when no episode counts."""
    return f"{'-':>5}" if e["rate"] is None else f"{100 * e['rate']:5.1f}% ({e[hits]}/{e['n']})"


def _print_scene_table(args: argparse.Namespace, table: dict[str, Any], seeds: list[int]) -> None:
    """The figures of :func:`~missions.campaigns.scene_metrics` as text, like the pick table."""
    level = args.level or "none"
    print(
        f"scene campaign ({args.context} context, {level} current): {table['n'] + table['errors']} episodes, "
        f"seeds {_seed_text(seeds)}"
    )
    print(f"  {'all':<28} {_frac(table['success'], 'success')}")
    for cell, v in table["by_cell"].items():
        print(f"  {cell:<28} {_frac(v, 'success')}")
    for n, v in table["by_objects"].items():
        print(f"  {n + (' object' if n == '1' else ' objects'):<28} {_frac(v, 'success')}")
    for key, label in (
        ("target_right", "target right"),
        ("wrong_object", "wrong object touched"),
        ("grasp_agreement", "grasp agrees with teacher"),
        ("fallback_used", "fallback leaves used"),
    ):
        print(f"  {label:<28} {_frac(table[key], 'true')}")
