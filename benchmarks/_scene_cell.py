"""The campaigns benchmark's open-scene cell: its sub-cells, their memories, seeds and targets.

Each target of the open scenes (:data:`missions.campaigns.SCENE_TARGETS`) is measured on
a sub-cell of its own, every one from the block's first seed on (``--scene-seeds``, or
``--scene-<sub-cell>``):

* ``pick-up_1`` and ``pick-up_3``: pick-ups with one and with three objects;
* ``push``: pushes, the object count seeded;
* ``moderate``: a pick-up and a push per seed in a moderate current, the count seeded;
* ``fallback``: one-object scenes whose decided cell the memory holds no leaf of.  A
  second memory is built from the same demonstrations and scene models with the arm
  parts of :data:`SCENE_EMPTY_CELLS` left out (the decision and the flight still know
  those cells; the arm's leaves come from the memory's fallback); the scenes are the
  first of the block (per empty cell, up to ``--scene-fallback``) whose mission names
  the cell's object and whose teacher's rule (the true layout: the benchmark's choice of
  scenes, never told to the robot) chooses the cell's grasp.

Every scene runs with the context inferred, then given (the object and the teacher's
grasp named); the wall time of each sub-cell and context is in the timings.

With ``--scene-practice N`` the robot first runs ``N`` scenes per action of its own on
development seeds (:data:`PRACTICE_SEED` on, the object count seeded, no current, the
context inferred) on the scene memory, and each one's verdict (the robot's ``completed``,
never the world's success) goes into that memory's outcome record
(:func:`missions.campaigns.record_scene_outcomes`), which the grasp decision of every
block scene then reads.  The fallback memory keeps an empty record: the practice ran the
other memory's leaves.  The practice's own figures are development figures, reported
beside the block's (``practice``), never among its targets.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import _blocks

#: the open-scene sub-cells' size flags (``--scene-<name>``) and what each runs
SCENE_FLAGS = {
    "pick1": "pick-up_1 (pick-up, one object)",
    "pick3": "pick-up_3 (pick-up, three objects)",
    "push": "push (seeded object count)",
    "moderate": "moderate (a pick-up and a push per seed, moderate current)",
    "fallback": "fallback (scenes per empty cell: the first one-object scenes of the block that lead there)",
}

#: the (action, object, grasp) cells the fallback memory leaves out: a box picked from above
#: and a box pushed from the front, the teacher's first choices for a box, so a block holds
#: scenes that lead there (some 20 and 15 in 100 one-object scenes on development seeds),
#: and cells the memory answers with the same grasp on another object, as the pick
#: campaign's empty cells are answered
SCENE_EMPTY_CELLS = (("pick-up", "box", "top"), ("push", "box", "front"))

#: the first development seed of the practice scenes (clear of the scene demonstrations' 100
#: on and the track kinds' scenes 200-229)
PRACTICE_SEED = 300


def add_arguments(ap: argparse.ArgumentParser) -> None:
    """The cell's flags: seeds per sub-cell and the demonstrations of its memory."""
    ap.add_argument(
        "--scene-seeds",
        type=int,
        default=0,
        help="seeds of each open-scene sub-cell (5 scenes per seed and up to 2 fallback scenes; each run "
        "inferred and given; 0 skips it)",
    )
    for sub, what in SCENE_FLAGS.items():
        ap.add_argument(
            f"--scene-{sub}", type=int, default=None, help=f"seeds of the scene sub-cell {what} (default --scene-seeds)"
        )
    ap.add_argument("--scene-demos", type=int, default=30, help="scene demonstrations per action for its memory")
    ap.add_argument(
        "--scene-practice",
        type=int,
        default=0,
        help=f"development scenes per action (seeds {PRACTICE_SEED} on) the robot runs first, its own verdicts "
        "stored in the scene memory's outcome record (default 0: an empty record)",
    )


def scene_counts(args: argparse.Namespace) -> dict[str, int]:
    """Seeds per open-scene sub-cell: its own flag, else ``--scene-seeds``."""
    out = {}
    for sub in SCENE_FLAGS:
        v = getattr(args, f"scene_{sub}")
        out[sub] = int(args.scene_seeds if v is None else v)
        if out[sub] < 0:
            raise SystemExit(f"--scene-{sub} must be 0 or more, got {out[sub]}")
    if args.scene_practice < 0:
        raise SystemExit(f"--scene-practice must be 0 or more, got {args.scene_practice}")
    return out


def leads_to(seed: int, cell: tuple[str, str, str]) -> bool:
    """Whether the one-object scene of ``seed`` for the cell's action leads to ``cell``: its
    mission names the cell's object and the teacher's rule chooses the cell's grasp."""
    from scenarios._scene_layout import draw_layout
    from scenarios._scene_rule import teacher_grasp

    action, obj, grasp = cell
    lay = draw_layout(int(seed), objects=1, action=action)
    return bool(lay.mission.object == obj and teacher_grasp(lay).chosen == grasp)


def scene_seeds(counts: dict[str, int], s0: int) -> dict[str, Any]:
    """Each sub-cell's seeds from the block's first seed ``s0`` on; the fallback's per empty
    cell (keyed ``"action/object/grasp"``), the first ``counts["fallback"]`` seeds of the
    block that lead there."""
    out: dict[str, Any] = {sub: list(range(s0, s0 + n)) for sub, n in counts.items() if sub != "fallback"}
    fb: dict[str, list[int]] = {}
    for cell in SCENE_EMPTY_CELLS:
        found: list[int] = []
        for s in range(s0, s0 + _blocks.BLOCK_SIZE):
            if len(found) >= counts["fallback"]:
                break
            if leads_to(s, cell):
                found.append(s)
        if len(found) < counts["fallback"]:
            print(
                f"warning: the block holds {len(found)} scenes of {'/'.join(cell)}, not {counts['fallback']}",
                file=sys.stderr,
            )
        fb["/".join(cell)] = found
    out["fallback"] = fb
    return out


def scene_plan(seeds: dict[str, Any]) -> dict[str, list[dict[str, Any]]]:
    """The inferred-context specs of each sub-cell, each marked with its ``subcell`` (the
    fallback's also with its ``empty_cell``)."""
    from missions.campaigns import scene_specs

    plan = {
        "pick-up_1": scene_specs(seeds["pick1"], ("pick-up",), objects=1),
        "pick-up_3": scene_specs(seeds["pick3"], ("pick-up",), objects=3),
        "push": scene_specs(seeds["push"], ("push",)),
        "moderate": scene_specs(seeds["moderate"], level="moderate"),
        "fallback": [],
    }
    for cell in SCENE_EMPTY_CELLS:
        for sp in scene_specs(seeds["fallback"]["/".join(cell)], (cell[0],), objects=1):
            plan["fallback"].append({**sp, "empty_cell": list(cell)})
    for sub, specs in plan.items():
        for sp in specs:
            sp["subcell"] = sub
    return plan


def scene_memories(args: argparse.Namespace, tmp: str) -> tuple[str, str, dict[str, Any]]:
    """The scene memory and the fallback memory (the same scene models, the arm parts of
    :data:`SCENE_EMPTY_CELLS` left out): their URLs and build times."""
    from missions.campaigns import build_scene_memory
    from scenarios.expert_scene import record_scene

    t = time.perf_counter()
    demos = [d for a in ("pick-up", "push") for d in record_scene(a, args.scene_demos, seed=100)]
    t_rec = time.perf_counter() - t
    url = f"sqlite:///{Path(tmp) / 'scene.db'}"
    t = time.perf_counter()
    models = build_scene_memory(url, demos, track_seeds=range(200, 230))
    t_fit = time.perf_counter() - t
    fb_url = f"sqlite:///{Path(tmp) / 'scene_fallback.db'}"
    t = time.perf_counter()
    build_scene_memory(fb_url, demos, leave_out=SCENE_EMPTY_CELLS, models=models)
    t_fb = time.perf_counter() - t
    left = sum((d.action, d.object, d.grasp) in SCENE_EMPTY_CELLS for d in demos)
    print(
        f"scene memory: {len(demos)} demonstrations recorded in {t_rec:.0f} s, fitted in {t_fit:.0f} s; "
        f"the fallback memory without {', '.join('/'.join(c) for c in SCENE_EMPTY_CELLS)} "
        f"({left} demonstrations left out) in {t_fb:.0f} s",
        flush=True,
    )
    return url, fb_url, {"scene_record_s": t_rec, "scene_memory_s": t_fit, "scene_fallback_memory_s": t_fb}


def practice_seeds(args: argparse.Namespace) -> list[int]:
    """The development seeds of the practice scenes (empty without ``--scene-practice``)."""
    return list(range(PRACTICE_SEED, PRACTICE_SEED + args.scene_practice))


def practice(args: argparse.Namespace, url: str) -> dict[str, Any]:
    """Run the development practice scenes on the memory at ``url`` and store their outcomes.

    Returns the practice's figures (:func:`missions.campaigns.scene_metrics`' ``n``,
    ``errors``, ``success`` and ``by_cell``), its seeds, the outcomes stored and its wall time;
    an empty mapping when ``--scene-practice`` is 0.
    """
    from missions.campaigns import record_scene_outcomes, run_episodes, scene_metrics, scene_specs

    if args.scene_practice == 0:
        return {}
    seeds = practice_seeds(args)
    t = time.perf_counter()
    res = run_episodes(scene_specs(seeds), url, workers=args.workers)
    stored = record_scene_outcomes(url, res, source="practice")
    m = scene_metrics(res)
    out = {k: m[k] for k in ("n", "errors", "success", "by_cell")}
    out.update(seeds=[seeds[0], seeds[-1]], outcomes_stored=stored, wall_s=time.perf_counter() - t)
    print(
        f"scene practice: {len(res)} development scenes (seeds {seeds[0]}-{seeds[-1]}), success "
        f"{json.dumps(m['success'])}; {stored} outcomes stored in the scene memory's record",
        flush=True,
    )
    return out


def print_scene_targets(targets: dict[str, dict[str, Any]]) -> None:
    """One line per open-scene target: the value, its counts and interval, the target, met."""
    for name, e in targets.items():
        if e["value"] is None:
            print(f"  {name:<22} -  (no episode)", flush=True)
            continue
        if name == "context_gap":
            ci = "; 95 % CI inferred {:.1f}-{:.1f} %, given {:.1f}-{:.1f} %".format(
                *(100 * v for v in e["inferred"]["ci95"] + e["given"]["ci95"])
            )
        else:
            ci = f"; 95 % CI {100 * e['ci95'][0]:.1f}-{100 * e['ci95'][1]:.1f} %"
        op = "|x| <=" if e["op"] == "abs<=" else e["op"]
        unit = " points" if name == "context_gap" else " %"
        print(
            f"  {name:<22} {100 * e['value']:6.1f}{unit} ({e['count']}{ci})  target {op} "
            f"{100 * e['target']:g}{unit}  {'met' if e['met'] else 'NOT met'}",
            flush=True,
        )


def run_scene_cell(
    args: argparse.Namespace, tmp: str, seeds: dict[str, Any]
) -> tuple[list[Any], list[Any], dict[str, Any], dict[str, Any], dict[str, Any]]:
    """The sub-cells, inferred then given context: the results, the figures (``targets`` in
    the inferred one's), and the timings (per sub-cell and context, and per episode)."""
    from missions.campaigns import run_episodes, scene_metrics, scene_targets

    plan = {sub: specs for sub, specs in scene_plan(seeds).items() if specs}
    if not plan:
        return [], [], {}, {}, {}
    url, fb_url, timings = scene_memories(args, tmp)
    practised = practice(args, url)
    if practised:
        timings["scene_practice_s"] = practised["wall_s"]
    res: list[Any] = []
    given: list[Any] = []
    per_episode: dict[str, float] = {}
    for sub, specs in plan.items():
        u = fb_url if sub == "fallback" else url
        for ctx, out in (("inferred", res), ("given", given)):
            t = time.perf_counter()
            out += run_episodes([{**sp, "context": ctx} for sp in specs], u, workers=args.workers)
            dt = time.perf_counter() - t
            timings[f"scene_{sub}_{ctx}_s"] = dt
            per_episode[f"{sub}/{ctx}"] = dt / len(specs)
    timings["scene_s"] = sum(v for k, v in timings.items() if k.endswith(("_inferred_s", "_given_s")))
    timings["scene_wall_s_per_episode"] = per_episode
    m, mg = scene_metrics(res), scene_metrics(given)
    m["targets"] = scene_targets(res, given)
    if practised:
        m["practice"] = practised
    print(
        f"scene: {len(res) + len(given)} episodes in {timings['scene_s']:.0f} s ({args.workers} workers); "
        f"success {json.dumps(m['success'])}, given {json.dumps(mg['success'])}; "
        f"by sub-cell {json.dumps(m['by_subcell'])}",
        flush=True,
    )
    print("scene targets (inferred context; the gap against the given context):", flush=True)
    print_scene_targets(m["targets"])
    return res, given, m, mg, timings
