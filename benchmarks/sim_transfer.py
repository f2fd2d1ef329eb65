"""Sim-to-sim transfer of the valve and pick skills between the PyBullet and the MuJoCo worlds.

One command: ``.venv/bin/python benchmarks/sim_transfer.py`` records the scripted
teacher's demonstrations in each engine's world (valve: calm and high current;
pick: every demonstrated pick cell; the seeds and pilots of
``missions.campaigns.record_demonstrations``), trains one skill memory per engine
with the project's trainers, and runs the p-DMP valve protocol and the pick cells
of each memory in each engine's world: ``pybullet->pybullet``,
``pybullet->mujoco``, ``mujoco->mujoco`` and ``mujoco->pybullet`` (memory's
engine -> world's engine).  The same episode specs (world seeds, valves, levels,
cells) are run in every pair; the engine is a setting of the world, the robot is
not told it.  Only the physics engine changes between the worlds (``docs/engines.md``).
``--tasks`` picks ``valve``, ``pick`` or both (the default).

Seeds follow ``benchmarks/campaigns.py``: the demonstrations are recorded on
development seeds; the campaign seed ``--first-seed`` names an evaluation block
(10 000 and up, recorded in ``benchmarks/evaluation_blocks.json``, each measured
once) or, below 10 000, a development run that is neither checked nor recorded.

The last line printed is one JSON object: ``transfer`` (pair -> current level ->
valve success fraction), ``pick_transfer`` (pair -> the pick table: success per cell
``action/object/grasp``, and its ``demonstrated`` total), ``episodes`` (pair -> episodes
run), ``failures`` (pair -> ``level:reason`` or ``cell:reason`` -> count), ``demonstrations`` (engine -> recorded, successful, refused: attempts whose recording
the ``Demonstration`` refused),
``attempts`` (per level and pair), ``seeds``, ``errors`` and ``timings_s``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import _blocks

ENGINES = ("pybullet", "mujoco")


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--attempts", type=int, default=4, help="valve attempts per current level and pair (default 4)")
    ap.add_argument("--valve-demos", type=int, default=8, help="teacher demonstrations per trained level and engine")
    ap.add_argument("--tasks", default="valve,pick", help="valve, pick or both (default valve,pick)")
    ap.add_argument("--pick-demos", type=int, default=4, help="teacher demonstrations per pick cell and engine")
    ap.add_argument("--pick-attempts", type=int, default=2, help="pick attempts per cell and pair (default 2)")
    ap.add_argument(
        "--pick-cells", default=None, help="pick cells action/object/grasp, comma-separated (default: the demonstrated)"
    )
    ap.add_argument("--levels", default="none,moderate,high", help="current levels of the campaigns")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default=None, help="write every episode result (traces left out) as JSON here")
    ap.add_argument(
        "--first-seed", type=int, default=None, help="campaign seed (default: the next fresh evaluation block)"
    )
    ap.add_argument(
        "--in-sample", action="store_true", help="measure on a block already in the record (marked in_sample)"
    )
    return ap


def _record(engine: str, n: int, level: str, seed: int) -> tuple[list[Any], int]:
    """The teacher's attempts of ``record_valve(n, current=level, seed=seed)`` in ``engine``'s world.

    The same pilot, seeds and valves as ``record_valve``; an attempt whose recording the
    ``Demonstration`` refuses (a sample it cannot hold) is counted and left out instead of
    ending the recording; a distance the detector lost holds the last measured one.
    """
    import scenarios
    from cogskills.validation import ValidationError
    from scenarios.expert import ValveExpert

    expert = ValveExpert("auto", seed=seed)
    worlds: dict[int, Any] = {}
    demos, refused = [], 0
    try:
        for i in range(n):
            if i % 4 not in worlds:
                worlds[i % 4] = scenarios.load(
                    "valve_turning", seed=seed + i, engine=engine, current=level, valve=i % 4
                )
            try:
                demos.append(expert.attempt(worlds[i % 4], seed + i))
            except ValidationError:
                refused += 1
    finally:
        for w in worlds.values():
            w.close()
    return demos, refused


def _record_pick(engine: str, n: int, cells: list[tuple[str, str, str]]) -> tuple[list[Any], int]:
    """The pick teacher's ``n`` attempts per cell in ``engine``'s world, the seeds of ``record_demonstrations``.

    Cell ``ci`` of :data:`missions.campaigns.PICK_DEMONSTRATED` records seeds
    ``3000 + 20 ci`` on; an attempt whose recording the ``Demonstration`` refuses is
    counted and left out.
    """
    from cogskills.validation import ValidationError
    from missions.campaigns import PICK_DEMONSTRATED
    from scenarios.expert_pick import record_pick

    demos, refused = [], 0
    for cell in cells:
        action, obj, grasp = cell
        first = 3000 + 20 * PICK_DEMONSTRATED.index(cell)
        for s in range(first, first + n):
            try:
                demos += record_pick(obj, grasp, 1, s, action=action, engine=engine)
            except ValidationError:
                refused += 1
    return demos, refused


def _memory(engine: str, args: argparse.Namespace, cells: list[tuple[str, str, str]], url: str) -> dict[str, Any]:
    """The teacher's demonstrations of the tasks in ``engine``'s world, registered at ``url`` and trained."""
    from cogskills.memory import SkillMemory
    from trainers import train

    t = time.perf_counter()
    demos: list[Any] = []
    refused = 0
    if "valve" in args.tasks:
        for li, lv in enumerate(("none", "high")):  # the levels and seeds of record_demonstrations(seed=0)
            got, n_ref = _record(engine, args.valve_demos, lv, 1000 + 100 * li)
            demos += got
            refused += n_ref
    if "pick" in args.tasks:
        got, n_ref = _record_pick(engine, args.pick_demos, cells)
        demos += got
        refused += n_ref
    t_rec = time.perf_counter() - t
    t = time.perf_counter()
    with SkillMemory(url) as m:
        m.register(demos)
        train(m, random_state=0)
    ok = sum(bool(d.meta.get("success")) for d in demos)
    print(
        f"{engine}: {len(demos)} demonstrations ({ok} successful, {refused} attempts refused) in {t_rec:.0f} s, "
        f"trained in {time.perf_counter() - t:.0f} s",
        flush=True,
    )
    return {
        "recorded": len(demos),
        "successful": ok,
        "refused": refused,
        "record_s": t_rec,
        "train_s": time.perf_counter() - t,
    }


def _specs(seed: int, attempts: int, levels: tuple[str, ...]) -> list[dict[str, Any]]:
    """The first ``attempts`` p-DMP episodes per level of the valve protocol of campaign ``seed``."""
    from missions.campaigns import valve_specs

    specs = valve_specs([seed], strategies=("pdmp",), turns=math.ceil(attempts / 4), levels=levels)
    return [sp for lv in levels for sp in [s for s in specs if s["level"] == lv][:attempts]]


def _pick_specs(seed: int, attempts: int, cells: list[tuple[str, str, str]]) -> list[dict[str, Any]]:
    """The pick episodes of campaign ``seed``: ``attempts`` per cell."""
    from missions.campaigns import pick_specs

    return pick_specs([seed], cells=cells, attempts=attempts)


def _cells(text: str | None) -> list[tuple[str, str, str]]:
    from missions.campaigns import PICK_DEMONSTRATED

    if text is None:
        return list(PICK_DEMONSTRATED)
    cells = [tuple(c.strip() for c in item.split("/")) for item in text.split(",") if item]
    for c in cells:
        if c not in PICK_DEMONSTRATED:
            raise SystemExit(f"sim_transfer: --pick-cells: {'/'.join(c)} is not a demonstrated cell")
    return cells  # type: ignore[return-value]


def _failures(results: list[dict[str, Any]]) -> dict[str, int]:
    out: dict[str, int] = {}
    for r in results:
        if not r["success"]:
            where = r["level"] if r.get("task", "valve") == "valve" else f"{r['action']}/{r['object']}/{r['grasp']}"
            k = f"{where}:{r.get('error') and 'error' or r['reason']}"
            out[k] = out.get(k, 0) + 1
    return dict(sorted(out.items()))


def _run_pairs(
    base: list[dict[str, Any]], urls: dict[str, str], workers: int
) -> tuple[dict[str, list[dict[str, Any]]], dict[str, float], dict[str, dict[str, float]], dict[str, dict[str, Any]]]:
    """Every episode of ``base`` with each engine's memory in each engine's world.

    Returns the results, the wall time per pair, the valve table and the pick table per pair.
    """
    from cogskills.reports import pick_table, valve_table
    from missions.campaigns import run_episodes

    runs: dict[str, list[dict[str, Any]]] = {}
    timings: dict[str, float] = {}
    transfer: dict[str, dict[str, float]] = {}
    pick: dict[str, dict[str, Any]] = {}
    for src in ENGINES:
        for dst in ENGINES:
            pair = f"{src}->{dst}"
            specs = [{**sp, "engine": dst} for sp in base]
            t = time.perf_counter()
            runs[pair] = run_episodes(specs, urls[src], workers=workers)
            timings[pair] = time.perf_counter() - t
            valve = [r for r in runs[pair] if r["task"] == "valve"]
            transfer[pair] = valve_table(valve).get("pdmp", {}) if valve else {}
            picks = [r for r in runs[pair] if r["task"] == "pick"]
            pick[pair] = pick_table(picks) if picks else {}
            print(
                f"{pair}: {len(specs)} episodes in {timings[pair]:.0f} s; "
                + "  ".join(f"{lv} {100 * v:5.1f} %" for lv, v in transfer[pair].items())
                + (f"  pick {sum(r['success'] for r in picks)} / {len(picks)}" if picks else ""),
                flush=True,
            )
    return runs, timings, transfer, pick


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    from cogskills.reports import count_errors
    from missions.campaigns import strip_traces

    if min(args.attempts, args.valve_demos, args.pick_demos, args.pick_attempts) < 1:
        raise SystemExit("sim_transfer: --attempts, --valve-demos, --pick-demos and --pick-attempts must be at least 1")
    args.tasks = tuple(t for t in args.tasks.split(",") if t)
    if not args.tasks or set(args.tasks) - {"valve", "pick"}:
        raise SystemExit("sim_transfer: --tasks is valve, pick or valve,pick")
    levels = tuple(lv for lv in args.levels.split(",") if lv)
    cells = _cells(args.pick_cells)
    block = _blocks.claim("sim_transfer", args.first_seed, [] if args.first_seed is None else [args.first_seed])
    if not block.evaluation:
        print(
            f"warning: --first-seed {block.first} is a development seed; figures from it are not a report",
            file=sys.stderr,
        )
    seed = block.first
    print(f"campaign seed {seed}; demonstrations on development seeds", flush=True)
    tmp = tempfile.TemporaryDirectory(prefix="cogskills-transfer-")
    urls = {e: f"sqlite:///{Path(tmp.name) / f'{e}.db'}" for e in ENGINES}
    demos = {e: _memory(e, args, cells, urls[e]) for e in ENGINES}
    base: list[dict[str, Any]] = []
    if "valve" in args.tasks:
        base += _specs(seed, args.attempts, levels)
    if "pick" in args.tasks:
        base += _pick_specs(seed, args.pick_attempts, cells)
    runs, timings, transfer, pick = _run_pairs(base, urls, args.workers)
    if args.out:
        from cogskills._atomic import is_json_file, write_text

        text = json.dumps({p: [strip_traces(r) for r in rs] for p, rs in runs.items()}, default=str)
        write_text(args.out, text, overwrite=True, is_ours=is_json_file, flag="--out")
    result = {
        "transfer": transfer,
        "pick_transfer": pick,
        "episodes": {p: len(rs) for p, rs in runs.items()},
        "failures": {p: _failures(rs) for p, rs in runs.items()},
        "demonstrations": {e: {k: d[k] for k in ("recorded", "successful", "refused")} for e, d in demos.items()},
        "attempts": args.attempts,
        "pick_attempts": args.pick_attempts,
        "tasks": list(args.tasks),
        "seeds": {"campaign": seed, "demonstrations": [1000, 1100, 3000]},
        "errors": count_errors([r for rs in runs.values() for r in rs]),
        "timings_s": {**{f"{e}_record_s": d["record_s"] for e, d in demos.items()}, **timings},
    }
    result.update(block.as_json())
    _blocks.record(block, result, argv)
    print(json.dumps(result, allow_nan=False))
    tmp.cleanup()
    return 0


if __name__ == "__main__":
    sys.exit(main())
