"""Autonomous campaigns benchmark.

One command: ``.venv/bin/python benchmarks/campaigns.py`` records expert
demonstrations in the simulated worlds, registers them in a fresh SQLite
memory, trains every model, then runs

* the valve protocol (four valves x three turns x three current levels per
  seed) with the p-DMP (calm + high-current demonstrations) and, in the same
  worlds, the single-strategy baseline (one DMP from calm demonstrations);
* the pick campaign over the demonstrated cells and the cells left empty on
  purpose (answered by the memory's fallback), and the swapped-object cells
  (the world holds another object than the one believed there);
* every campaign with the context inferred by the robot (the mission goal
  only: the default) and, in the same worlds, with the context given from the
  spec (``--context given``, the ablation): the p-DMP valve protocol and every
  pick cell;
* the interpretation networks on held-out expert streams (other seeds);
* the switching-current cell (``--switch-seeds``): the current changes level when
  the tool nears the valve (none -> high, high -> none), the p-DMP run with its
  parameter estimated once before the attempt and followed online during it;
* the ablation: the valve protocol again (``--ablation-seeds``) with the bare
  DMPs (``reach_mode="dmp"``: no goal adaptation, no phase stopping), both
  strategies, same worlds, to show what the general DMP extensions add;
* the open-scene cell (``--scene-seeds``, ``benchmarks/_scene_cell.py``): a sub-cell per
  target of the open scenes (``scenarios.pick_scene``: objects, obstacles, the vehicle
  free): pick-ups with one and with three objects, pushes, a moderate current, and the
  fallback scenes (run on a second memory with the decided cell's arm parts left out),
  the robot told the mission alone, on a memory of its own fitted from ``--scene-demos``
  scene demonstrations per action (development seeds from 100) and the tracks' kind
  classifier from the labelled tracks of development scenes 200-229; then the same scenes
  with the context given (the object and the teacher's grasp named: the ``--context
  given`` ablation); its figures are :func:`missions.campaigns.scene_metrics` (``scene``,
  ``scene_given``) and, in ``scene``, ``targets`` (:func:`missions.campaigns.scene_targets`:
  per target the value, counts, Wilson interval, target and whether it is met), printed;
* the thrust-margin ablation (``--margin-seeds``): the high-current attempts again
  with a steady sideways current of ``--margin-force`` N (default 10.5 N, above the
  sway thruster's 9 N), both strategies, same worlds: the strategy matters once the
  broadside vehicle cannot hold station (``valve_thrust_margin``).

Every reported figure comes from an evaluation block (seeds 10 000 and up), measured
once: without ``--first-seed`` the run takes the next block the record
``benchmarks/evaluation_blocks.json`` has not seen and adds it there; a block already
in the record is refused unless ``--in-sample`` (the JSON then says
``"in_sample": true``).  Everything that chooses a change is run on development seeds
(0-999); the demonstrations the models learn from are recorded on development seeds.  The JSON's ``seeds`` lists every
seed used.  Nothing of the scenarios (physics, noise, success rules) is changed here.
The last line printed is one JSON object with the keys ``valve_pdmp``,
``valve_single`` (level -> success fraction), ``pick_demonstrated``,
``pick_fallback``, ``precision`` (variable -> fraction: action, object and
grasp per frame, the phase filtered: the headline figures) and
``episodes_per_minute`` (wall-clock, campaign episodes only, with
``--workers`` processes), ``learned_share`` (task -> phase -> mean share of the
command that is the learned model's output, the ``model`` plus ``coupling``
fractions of ``command_split``; ``valve`` for the p-DMP, ``valve_single`` for the
baseline), ``command_split`` (the same tasks -> phase -> mean fraction of each part
of the command: ``model``, ``coupling``, ``tracking``, ``hand_written``, ``safety``) and ``valve_switching`` (``online`` /
``once`` -> success fraction); beside them ``precision_per_frame`` and
``precision_filtered`` (every variable both ways, pooled over the task families),
``precision_per_family`` (family -> the same on the held-out streams of that
family alone, interpreted with the action given as the executor has it, and the
variables whose labels show one state in the family left out: ``left_out``;
:func:`cogskills.reports.family_precision`), ``precision_robot_streams`` (family
-> the robot's own estimates in the inferred-context valve and pick campaigns
against the teacher's labelling of the same ticks: the filtered MAP phase per
tick, the object, grasp decision and regime of every logged context posterior;
:func:`cogskills.reports.robot_stream_precision`) and the ablation's
``valve_pdmp_dmp_reach`` / ``valve_single_dmp_reach``, and the context figures
(:func:`cogskills.reports.context_table`): ``pick_context``, ``valve_context``,
``object_at_reach``, ``swapped_object``, ``grasp_decisions``, ``reprobes_per_episode``.
The valve and pick tables (``valve_*``, ``pick_*``) are the inferred-context runs.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import _blocks
import _scene_cell


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5, help="valve seeds (36 attempts each per strategy)")
    ap.add_argument("--pick-seeds", type=int, default=2, help="pick seeds (3 attempts per cell each)")
    ap.add_argument(
        "--ablation-seeds", type=int, default=2, help="valve seeds of the reach ablation (reach_mode='dmp'; 0 skips it)"
    )
    ap.add_argument(
        "--switch-seeds", type=int, default=2, help="seeds of the switching-current cell (16 attempts each; 0 skips it)"
    )
    ap.add_argument(
        "--margin-seeds", type=int, default=1, help="seeds of the thrust-margin ablation (24 attempts each; 0 skips it)"
    )
    ap.add_argument("--margin-force", type=float, default=10.5, help="sideways current of that ablation, N")
    _scene_cell.add_arguments(ap)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--valve-demos", type=int, default=8, help="expert demonstrations per trained level")
    ap.add_argument("--pick-demos", type=int, default=4, help="expert demonstrations per pick cell")
    ap.add_argument("--held-out", type=int, default=2, help="held-out streams per level / cell")
    ap.add_argument("--db", default=None, help="reuse this memory (skip recording and training)")
    ap.add_argument("--out", default=None, help="write all episode results as JSON here")
    ap.add_argument(
        "--first-seed",
        type=int,
        default=None,
        help="first evaluation seed of the campaigns and held-out streams (default: the next fresh block)",
    )
    ap.add_argument(
        "--in-sample", action="store_true", help="measure on a block already in the record (marked in_sample)"
    )
    return ap


def _claim_seeds(args: argparse.Namespace) -> tuple[Any, dict[str, Any]]:
    """The evaluation block of this run and the seeds of every campaign in it (printed)."""
    from missions.campaigns import EVALUATION_SEED0

    counts = _scene_cell.scene_counts(args)
    n_max = max(
        args.seeds, args.pick_seeds, args.ablation_seeds, args.switch_seeds, args.margin_seeds, *counts.values(), 1
    )
    first = args.first_seed
    block = _blocks.claim(
        "campaigns", first, [] if first is None else range(first, first + n_max), in_sample=args.in_sample
    )
    s0 = block.first
    if s0 < EVALUATION_SEED0:
        print(f"warning: --first-seed {s0} is a development seed; report figures from a fresh block", file=sys.stderr)
    seeds = {
        "valve": list(range(s0, s0 + args.seeds)),
        "pick": list(range(s0, s0 + args.pick_seeds)),
        "ablation": list(range(s0, s0 + args.ablation_seeds)),
        "switching": list(range(s0, s0 + args.switch_seeds)),
        "margin": list(range(s0, s0 + args.margin_seeds)),
        "scene": _scene_cell.scene_seeds(counts, s0),
        "scene_demonstrations": 100,
        "scene_tracks": [200, 229],
        "scene_practice": _scene_cell.practice_seeds(args),
        "held_out": s0,
        "demonstrations": 0,
    }
    print(f"evaluation seeds: {json.dumps(seeds)}", flush=True)
    return block, seeds


def _record_and_train(args: argparse.Namespace, url: str) -> dict[str, float]:
    """Expert demonstrations on development seeds, registered in the memory at ``url`` and trained."""
    from cogskills.memory import SkillMemory
    from missions.campaigns import record_demonstrations

    timings = {}
    t = time.perf_counter()
    demos = record_demonstrations(valve_per_level=args.valve_demos, pick_per_cell=args.pick_demos, seed=0)
    timings["record_s"] = time.perf_counter() - t
    from trainers import train

    t = time.perf_counter()
    with SkillMemory(url) as m:
        m.register(demos)
        train(m, random_state=0)
    timings["train_s"] = time.perf_counter() - t
    print(
        f"recorded {len(demos)} demonstrations ({sum(bool(d.meta.get('success')) for d in demos)} "
        f"successful) in {timings['record_s']:.0f} s, trained in {timings['train_s']:.0f} s",
        flush=True,
    )
    return timings


def _interpretation(args: argparse.Namespace, url: str, seed: int) -> tuple[dict[str, Any], float]:
    """The networks' precision on held-out expert streams from ``seed`` on; the seconds it took."""
    from cogskills.memory import SkillMemory
    from missions.campaigns import interpretation_precision, record_demonstrations

    t = time.perf_counter()
    held = record_demonstrations(valve_per_level=args.held_out, pick_per_cell=args.held_out, seed=seed)
    with SkillMemory(url, create=False) as m:
        prec_all = interpretation_precision(m, held)
    seconds = time.perf_counter() - t
    print(
        f"interpretation precision on {len(held)} held-out streams: "
        + ", ".join(f"{k} {100 * v:.2f} %" for k, v in prec_all["precision"].items()),
        flush=True,
    )
    for fam, r in prec_all["precision_per_family"].items():
        print(
            f"  {fam} (action given; left out: {', '.join(r['left_out']) or '-'}): "
            + ", ".join(f"{k} {100 * v:.2f} %" for k, v in r["filtered"].items())
            + " filtered",
            flush=True,
        )
    return prec_all, seconds


def _print_valve_table(table: dict[str, dict[str, float]]) -> None:
    for s, row in table.items():
        print(f"  {s:<7} " + "  ".join(f"{lv} {100 * v:5.1f} %" for lv, v in row.items()), flush=True)


def _valve(args: argparse.Namespace, url: str, seeds: list[int]) -> tuple[list, list, dict, float, float]:
    """The valve protocol, both strategies, then the p-DMP with the context given (the ablation)."""
    from cogskills.reports import valve_table
    from missions.campaigns import run_episodes, valve_specs

    t = time.perf_counter()
    vres = run_episodes(valve_specs(seeds), url, workers=args.workers)
    tv = time.perf_counter() - t
    vt = valve_table(vres)
    t = time.perf_counter()
    vgiven = run_episodes(valve_specs(seeds, strategies=("pdmp",), context="given"), url, workers=args.workers)
    tvg = time.perf_counter() - t
    print(f"valve: {len(vres)} episodes in {tv:.0f} s", flush=True)
    _print_valve_table(vt)
    return vres, vgiven, vt, tv, tvg


def _ablation(args: argparse.Namespace, url: str, seeds: list[int]) -> tuple[list, dict, float]:
    """The valve protocol with the bare DMPs (``reach_mode="dmp"``); nothing with 0 seeds."""
    from cogskills.reports import valve_table
    from missions.campaigns import run_episodes, valve_specs

    if args.ablation_seeds <= 0:
        return [], {}, 0.0
    t = time.perf_counter()
    ares = run_episodes(valve_specs(seeds, reach_mode="dmp"), url, workers=args.workers)
    ta = time.perf_counter() - t
    at = valve_table(ares)
    print(
        f"ablation, bare DMPs (no goal adaptation, no phase stopping): {len(ares)} episodes in {ta:.0f} s",
        flush=True,
    )
    _print_valve_table(at)
    return ares, at, ta


def _switching(args: argparse.Namespace, url: str, seeds: list[int]) -> tuple[list, dict[str, float], float]:
    """The switching-current cell: success with the current estimated ``online`` and ``once``."""
    from missions.campaigns import run_episodes, valve_switching_specs

    sres: list = []
    switching: dict[str, float] = {}
    ts = 0.0
    if args.switch_seeds > 0:
        t = time.perf_counter()
        sres = run_episodes(valve_switching_specs(seeds), url, workers=args.workers)
        ts = time.perf_counter() - t
        for est in ("online", "once"):
            ok = [bool(r["success"]) for r in sres if r["estimate"] == est and not r.get("error")]
            switching[est] = sum(ok) / len(ok) if ok else float("nan")
        print(
            f"switching current: {len(sres)} episodes in {ts:.0f} s; "
            + ", ".join(f"{k} {100 * v:5.1f} %" for k, v in switching.items()),
            flush=True,
        )
    return sres, switching, ts


def _margin(args: argparse.Namespace, url: str, seeds: list[int]) -> tuple[list, dict[str, float], float]:
    """The thrust-margin ablation: the high-current attempts under a steady sideways current."""
    from missions.campaigns import run_episodes, valve_specs

    mres: list = []
    margin: dict[str, float] = {}
    tm = 0.0
    if args.margin_seeds > 0:
        t = time.perf_counter()
        mspecs = valve_specs(seeds, levels=("high",))
        for sp in mspecs:
            sp["current_force"] = float(args.margin_force)
        mres = run_episodes(mspecs, url, workers=args.workers)
        tm = time.perf_counter() - t
        margin = {"force_N": float(args.margin_force)}
        for strat in ("pdmp", "single"):
            ok = [bool(r["success"]) for r in mres if r["strategy"] == strat and not r.get("error")]
            margin[strat] = sum(ok) / len(ok) if ok else float("nan")
        print(
            f"thrust margin, {args.margin_force:g} N sideways: {len(mres)} episodes in {tm:.0f} s; "
            f"pdmp {100 * margin['pdmp']:5.1f} %  single {100 * margin['single']:5.1f} %",
            flush=True,
        )
    return mres, margin, tm


def _pick(
    args: argparse.Namespace, url: str, seeds: list[int], vres: list, vgiven: list
) -> tuple[list, list, dict, dict, float, float]:
    """The pick campaign (swapped cells included), inferred then given context; the context table."""
    from cogskills.reports import context_table, pick_table
    from missions.campaigns import PICK_SWAPPED, pick_specs, run_episodes

    t = time.perf_counter()
    pres = run_episodes(pick_specs(seeds, swapped=PICK_SWAPPED), url, workers=args.workers)
    tp = time.perf_counter() - t
    t = time.perf_counter()
    pgiven = run_episodes(pick_specs(seeds, swapped=PICK_SWAPPED, context="given"), url, workers=args.workers)
    tpg = time.perf_counter() - t
    pt = pick_table([r for r in pres if not r.get("swapped")])
    ct = context_table(pres + pgiven, vres + vgiven)
    print("context: " + json.dumps({k: v for k, v in ct.items() if k != "grasp_decisions"}), flush=True)
    print(
        f"pick: {len(pres)} episodes in {tp:.0f} s; demonstrated {100 * (pt['demonstrated'] or 0):.1f} %, "
        f"fallback {100 * (pt['fallback'] or 0):.1f} %",
        flush=True,
    )
    for cell, v in pt["cells"].items():
        print(f"  {cell:<28} {100 * v:5.1f} %")
    return pres, pgiven, pt, ct, tp, tpg


def _failure_reasons(results: list) -> dict[str, int]:
    """Failed episodes counted by task, strategy, variant, level and reason."""
    reasons: dict[str, int] = {}
    for r in results:
        if not r["success"]:
            mode = "" if r.get("reach_mode", "guarded") == "guarded" else f"[{r['reach_mode']} reach]"
            mode += "" if r.get("context", "inferred") == "inferred" else f"[{r['context']} context]"
            sw = f"[{r['switch']} {r['estimate']}]" if r.get("switch") else ""
            sw += f"[{r['current_force']:g} N]" if r.get("current_force") is not None else ""
            k = f"{r['task']}:{r.get('strategy', '')}{mode}{sw}:{r.get('level', '')}:{r['reason']}"
            reasons[k] = reasons.get(k, 0) + 1
    return reasons


def _write_episodes(path: str, runs: dict[str, list]) -> None:
    """Every episode result of the run, by campaign, as one JSON file (``--out``)."""
    from cogskills._atomic import is_json_file, write_text

    write_text(path, json.dumps(runs, default=str), overwrite=True, is_ours=is_json_file, flag="--out")


def _robot_streams(vres: list, pres: list) -> dict[str, Any]:
    """Precision of the robot's own estimates in the inferred-context campaigns, per family (printed)."""
    from cogskills.reports import robot_stream_precision

    robot_prec = robot_stream_precision(vres + pres)
    print(
        "precision on the robot's own streams: "
        + "; ".join(
            f"{fam} " + ", ".join(f"{k} {100 * v:.2f} %" for k, v in r["precision"].items())
            for fam, r in robot_prec.items()
        ),
        flush=True,
    )
    return robot_prec


def _by_strategy(table: Any, vres: list, pres: list) -> dict[str, Any]:
    """``table`` of the p-DMP's valve episodes and the pick's, with the baseline's valve as ``valve_single``."""
    out: dict[str, Any] = table([r for r in vres if r.get("strategy") == "pdmp"] + pres)
    single = table([r for r in vres if r.get("strategy") == "single"]).get("valve")
    if single:
        out["valve_single"] = single
    return out


def _learned_shares(vres: list, pres: list) -> dict[str, Any]:
    from cogskills.reports import learned_share_table

    return _by_strategy(learned_share_table, vres, pres)


def _command_splits(vres: list, pres: list) -> dict[str, Any]:
    from cogskills.reports import command_split_table

    return _by_strategy(command_split_table, vres, pres)


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)

    from cogskills.reports import count_errors

    block, seeds = _claim_seeds(args)
    tmp = tempfile.TemporaryDirectory(prefix="cogskills-bench-")
    url = args.db or f"sqlite:///{Path(tmp.name) / 'bench.db'}"
    timings = {}
    if args.db is None:
        timings.update(_record_and_train(args, url))
    prec_all, timings["interpretation_s"] = _interpretation(args, url, seeds["held_out"])
    prec = prec_all["precision"]

    vres, vgiven, vt, tv, tvg = _valve(args, url, seeds["valve"])
    ares, at, ta = _ablation(args, url, seeds["ablation"])
    sres, switching, ts = _switching(args, url, seeds["switching"])
    mres, margin, tm = _margin(args, url, seeds["margin"])
    pres, pgiven, pt, ct, tp, tpg = _pick(args, url, seeds["pick"], vres, vgiven)
    scres, scgiven, scm, scmg, tsc = _scene_cell.run_scene_cell(args, tmp.name, seeds["scene"])
    reasons = _failure_reasons(vres + pres + ares + sres + mres + vgiven + pgiven + scres + scgiven)
    print("failures by reason: " + json.dumps(reasons, sort_keys=True))
    if args.out:
        _write_episodes(
            args.out,
            {
                "valve": vres,
                "pick": pres,
                "ablation": ares,
                "switching": sres,
                "margin": mres,
                "valve_given": vgiven,
                "pick_given": pgiven,
                "scene": scres,
                "scene_given": scgiven,
            },
        )
    robot_prec = _robot_streams(vres, pres)
    shares = _learned_shares(vres, pres)
    print("learned share: " + json.dumps(shares), flush=True)
    splits = _command_splits(vres, pres)
    result = {
        "valve_pdmp": vt.get("pdmp", {}),
        "valve_single": vt.get("single", {}),
        "pick_demonstrated": pt["demonstrated"],
        "pick_fallback": pt["fallback"],
        "precision": prec,
        "episodes_per_minute": 60.0 * (len(vres) + len(pres)) / max(tv + tp, 1e-9),
        "learned_share": shares,
        "command_split": splits,
        "valve_switching": switching,
        "valve_thrust_margin": margin,
        "scene": scm,
        "scene_given": scmg,
        "scene_episodes": len(scres) + len(scgiven),
        "precision_per_frame": prec_all["precision_per_frame"],
        "precision_filtered": prec_all["precision_filtered"],
        "precision_per_family": prec_all["precision_per_family"],
        "precision_robot_streams": robot_prec,
        **ct,
        "valve_pdmp_dmp_reach": at.get("pdmp", {}),
        "valve_single_dmp_reach": at.get("single", {}),
        "valve_episodes": len(vres),
        "ablation_episodes": len(ares),
        "pick_episodes": len(pres),
        "given_context_episodes": len(vgiven) + len(pgiven),
        "workers": args.workers,
        "seeds": seeds,
        "switching_episodes": len(sres),
        "margin_episodes": len(mres),
        "errors": count_errors(vres + pres + ares + sres + mres + vgiven + pgiven + scres + scgiven),
        "timings_s": {
            **timings,
            "valve_s": tv,
            "ablation_s": ta,
            "switching_s": ts,
            "margin_s": tm,
            "pick_s": tp,
            "valve_given_s": tvg,
            "pick_given_s": tpg,
            "scene_s": tsc.get("scene_s", 0.0),
            "scene": tsc,
        },
    }
    result.update(block.as_json())
    _blocks.record(block, result, argv)
    print(json.dumps(result, allow_nan=False))
    tmp.cleanup()
    return 0


if __name__ == "__main__":
    sys.exit(main())
