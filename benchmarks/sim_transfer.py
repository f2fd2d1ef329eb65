"""Sim-to-sim transfer of the valve skills between the PyBullet and the MuJoCo worlds.

One command: ``.venv/bin/python benchmarks/sim_transfer.py`` records the scripted
teacher's valve demonstrations in each engine's world (calm and high current, the
seeds and pilot of ``missions.campaigns.record_demonstrations``), trains one skill
memory per engine with the project's trainers, and runs the p-DMP valve protocol
of each memory in each engine's world: ``pybullet->pybullet``,
``pybullet->mujoco``, ``mujoco->mujoco`` and ``mujoco->pybullet`` (memory's
engine -> world's engine).  The same episode specs (world seeds, valves, levels)
are run in every pair; the engine is a setting of the world, the robot is not told
it.  Only the physics engine changes between the worlds (``docs/engines.md``).

Seeds follow ``benchmarks/campaigns.py``: the demonstrations are recorded on
development seeds; the campaign seed ``--first-seed`` names an evaluation block
(10 000 and up, recorded in ``benchmarks/evaluation_blocks.json``, each measured
once) or, below 10 000, a development run that is neither checked nor recorded.

The last line printed is one JSON object: ``transfer`` (pair -> current level ->
success fraction), ``episodes`` (pair -> episodes run), ``failures`` (pair ->
``level:reason`` -> count), ``demonstrations`` (engine -> recorded, successful, refused: attempts whose recording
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
    ``Demonstration`` refuses (a sample it cannot hold, such as a distance the detector
    lost) is counted and left out instead of ending the recording.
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


def _memory(engine: str, n_demos: int, url: str) -> dict[str, Any]:
    """The teacher's valve demonstrations in ``engine``'s world, registered at ``url`` and trained."""
    from cogskills.memory import SkillMemory
    from trainers import train

    t = time.perf_counter()
    demos: list[Any] = []
    refused = 0
    for li, lv in enumerate(("none", "high")):  # the levels and seeds of record_demonstrations(seed=0)
        got, n_ref = _record(engine, n_demos, lv, 1000 + 100 * li)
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


def _failures(results: list[dict[str, Any]]) -> dict[str, int]:
    out: dict[str, int] = {}
    for r in results:
        if not r["success"]:
            k = f"{r['level']}:{r.get('error') and 'error' or r['reason']}"
            out[k] = out.get(k, 0) + 1
    return dict(sorted(out.items()))


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    from cogskills.reports import count_errors, valve_table
    from missions.campaigns import run_episodes, strip_traces

    if args.attempts < 1 or args.valve_demos < 1:
        raise SystemExit("sim_transfer: --attempts and --valve-demos must be at least 1")
    levels = tuple(lv for lv in args.levels.split(",") if lv)
    block = _blocks.claim("sim_transfer", args.first_seed, [] if args.first_seed is None else [args.first_seed])
    if not block.evaluation:
        print(
            f"warning: --first-seed {block.first} is a development seed; figures from it are not a report",
            file=sys.stderr,
        )
    seed = block.first
    print(f"campaign seed {seed}; demonstrations on development seeds 1000-{1100 + args.valve_demos - 1}", flush=True)
    tmp = tempfile.TemporaryDirectory(prefix="cogskills-transfer-")
    urls = {e: f"sqlite:///{Path(tmp.name) / f'{e}.db'}" for e in ENGINES}
    demos = {e: _memory(e, args.valve_demos, urls[e]) for e in ENGINES}
    transfer: dict[str, dict[str, float]] = {}
    runs: dict[str, list[dict[str, Any]]] = {}
    timings: dict[str, float] = {}
    for src in ENGINES:
        for dst in ENGINES:
            pair = f"{src}->{dst}"
            specs = [{**sp, "engine": dst} for sp in _specs(seed, args.attempts, levels)]
            t = time.perf_counter()
            runs[pair] = run_episodes(specs, urls[src], workers=args.workers)
            timings[pair] = time.perf_counter() - t
            transfer[pair] = valve_table(runs[pair]).get("pdmp", {})
            print(
                f"{pair}: {len(specs)} episodes in {timings[pair]:.0f} s; "
                + "  ".join(f"{lv} {100 * v:5.1f} %" for lv, v in transfer[pair].items()),
                flush=True,
            )
    if args.out:
        from cogskills._atomic import is_json_file, write_text

        text = json.dumps({p: [strip_traces(r) for r in rs] for p, rs in runs.items()}, default=str)
        write_text(args.out, text, overwrite=True, is_ours=is_json_file, flag="--out")
    result = {
        "transfer": transfer,
        "episodes": {p: len(rs) for p, rs in runs.items()},
        "failures": {p: _failures(rs) for p, rs in runs.items()},
        "demonstrations": {e: {k: d[k] for k in ("recorded", "successful", "refused")} for e, d in demos.items()},
        "attempts": args.attempts,
        "seeds": {"campaign": seed, "demonstrations": [1000, 1100]},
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
