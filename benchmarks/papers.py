#!/usr/bin/env python3
"""The papers' experiments, side by side: ours measured the way the papers measured theirs.

One command, ``.venv/bin/python benchmarks/papers.py [--out DIR]``, runs

* Carrera et al.'s learning-by-demonstration experiment (an attractor DMP of
  ``--lbd-attractors`` = 20 Gaussians per phase learnt from ``--lbd-demos`` = 5
  calm-water valve demonstrations of the scripted expert, recorded on
  development seeds; ``--lbd-reproductions`` = 16 autonomous attempts in calm
  water through the executor, on evaluation seeds): the success count (the
  paper: 13 of 16) and the spread per DoF of the successful reproductions
  beside that of the demonstrations (the paper's Table 1);
* Carrera et al.'s OCEANS 2015 Table I: the valve protocol (four valves x
  ``--turns`` turns x three current levels per seed, ``--table-seeds`` seeds)
  with the p-DMP (calm and high-current demonstrations) and, in the same
  worlds, the single strategy (one DMP from the calm demonstrations), through
  the campaign API;
* Santos et al.'s Tables I and II (confusion and precision of the
  interpretation network on held-out simulated pick streams, through the
  interpretation benchmark's ``record`` / ``evaluate``);
* the figures, as PNG in ``--out`` (default: a new ``cogskills-papers-*``
  folder in the system's temp folder; each figure is written beside its
  destination and renamed into place): the attractors and their activations
  :math:`h_i(t)` (OCEANS 2015 Fig. 2, the LbD paper's Fig. 1), the LbD
  reproductions over the demonstrations (the LbD paper's Fig. 4), the
  demonstrations of both strategies with the p-DMP's runs (OCEANS 2015 Figs.
  4-5), :math:`P(\\theta_1 \\mid P)` (Santos Fig. 4) and raw data, GMM and GMR of
  box / top / approach (Santos Figs. 5-7).

Every reported figure comes from an evaluation block (seeds 10 000 and up) measured
once: without ``--first-seed`` the next block the record
``benchmarks/evaluation_blocks.json`` has not seen, added there; a block already in
the record is refused unless ``--in-sample`` (the JSON then says ``"in_sample":
true``).  Santos et al.'s experiments record the interpretation benchmark's
streams with held-out worlds of the run's own block (from ``first seed * 10 000``,
seeds no campaign world, test or development run uses; ``santos_in_sample`` says
whether that block was measured before); a development run takes the development
held-out seeds.  The demonstrations are recorded on development seeds.
The last line printed is one JSON object with ``lbd_successes``,
``lbd_attempts``, ``lbd_spread`` (DoF -> reproductions, demonstrations),
``table_i`` (strategy -> level -> fraction), ``santos_table_ii``,
``santos_table_i``, ``santos_precision_per_family`` (``pick-up`` / ``push`` ->
the precision with the action given and the variables with one state in the
family left out), ``figures`` (name -> path) and ``seeds``.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import math
import sys
import tempfile
import time
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

warnings.filterwarnings("ignore", category=FutureWarning)

#: the papers' own figures, printed beside ours
PAPER = {
    "lbd_successes": 13,
    "lbd_attempts": 16,
    # Carrera et al., LbD paper, Table 1: vehicle x, y, z (m), yaw (rad); end-effector x, y, z (m), roll (rad)
    "lbd_spread": [0.0713, 0.0812, 0.2071, 0.0633, 0.0984, 0.1056, 0.2198, 0.925],
    "table_i": {"pdmp": {"none": 0.916, "moderate": 0.75, "high": 0.75}, "single": {"moderate": 0.65, "high": 0.50}},
    "santos_table_ii": {"action": 0.95, "object": 0.9912, "grasp": 0.9666, "phase": 0.865},
}
#: the leaf of Santos et al.'s Figs. 5-7
SANTOS_CELL = ("pick-up", "box", "top")
VALVE_KEY = ("valve-turn", "valve", "front")


def _interpretation_sim() -> Any:
    """The interpretation benchmark beside this file, imported by path (its workers pickle it by name)."""
    if "interpretation_sim" in sys.modules:
        return sys.modules["interpretation_sim"]
    path = Path(__file__).resolve().with_name("interpretation_sim.py")
    spec = importlib.util.spec_from_file_location("interpretation_sim", path)
    if spec is None or spec.loader is None:
        raise SystemExit(f"cannot import the interpretation benchmark from {path}")
    mod = importlib.util.module_from_spec(spec)
    sys.modules["interpretation_sim"] = mod
    spec.loader.exec_module(mod)
    return mod


def _spec_seeds(n: int, first_seed: int, per_seed: int) -> list[int]:
    return list(range(first_seed, first_seed + max(1, math.ceil(n / per_seed))))


def _lbd_figures(out: Path, approach: Any, ok_demos: Sequence[Any], res: Sequence[dict[str, Any]]) -> dict[str, str]:
    """Carrera et al.'s Figs. 1 and 4: the approach DMP's attractors, the reproductions over the demonstrations."""
    from cogskills.reports import plot_dmp_attractors, plot_trajectories

    return {
        "lbd_attractors": str(
            plot_dmp_attractors(
                approach,
                [d.phase_slice("approach") for d in ok_demos],
                out / "papers_lbd_attractors.png",
                dofs=(0, 1),
                title=f"approach: {approach.n_gaussians} attractors from {len(ok_demos)} calm-water demonstrations",
            )
        ),
        "lbd_reproductions": str(
            plot_trajectories(
                ok_demos,
                res,
                out / "papers_lbd_reproductions.png",
                key="x",
                dt=0.2,
                title=f"{len(ok_demos)} demonstrations, {len(res)} reproductions in calm water",
            )
        ),
    }


# ------------------------------------------------------------ learning by demonstration
def lbd_experiment(
    out: Path,
    *,
    n_demos: int = 5,
    n_attractors: int = 20,
    n_reproductions: int = 16,
    first_seed: int = 10_000,
    workers: int = 2,
    progress: bool | None = None,
) -> dict[str, Any]:
    """Carrera et al.'s LbD experiment in calm water: success count, Table 1, Figs. 1 and 4.

    The demonstrations are the scripted expert's in calm water (development
    seeds, :func:`missions.campaigns.record_demonstrations`); :func:`trainers.train`
    stores an attractor DMP of ``n_attractors`` Gaussians per DMP phase
    (approach, reach) from them, the single-strategy valve skill; the
    reproductions are campaign episodes (``strategy="single"``, level none,
    the four valves in turn) on evaluation seeds from ``first_seed``.
    """
    from cogskills.memory import SkillMemory
    from cogskills.reports import trajectory_spread
    from missions.campaigns import record_demonstrations, run_episodes, valve_specs
    from trainers import train

    t0 = time.perf_counter()
    demos = record_demonstrations(
        valve_per_level=n_demos, pick_per_cell=1, valve_levels=("none",), cells=(), progress=progress, desc="LbD demos"
    )
    ok_demos = [d for d in demos if d.meta.get("success")]
    tmp = tempfile.TemporaryDirectory(prefix="cogskills-papers-")
    url = f"sqlite:///{Path(tmp.name) / 'lbd.db'}"
    with SkillMemory(url) as m:
        m.register(demos)
        train(m, random_state=0, n_gaussians=n_attractors)
        approach = m.query((*VALVE_KEY, "approach"), kind="dmp").model
    turns = 4
    seeds = _spec_seeds(n_reproductions, first_seed, 4 * turns)
    specs = valve_specs(seeds, strategies=("single",), levels=("none",), turns=turns)[:n_reproductions]
    res = run_episodes(specs, url, workers=workers, progress=progress, desc="LbD reproductions")
    tmp.cleanup()
    wins = [r for r in res if r["success"] and not r.get("error")]
    names = list(ok_demos[0].dof_names)
    angular = [n.endswith(("yaw", "roll")) for n in names]
    demo_spread = trajectory_spread([d.x for d in ok_demos], angular=angular)
    rep_spread = trajectory_spread([r["x"] for r in wins], angular=angular) if len(wins) >= 2 else None
    figs = _lbd_figures(out, approach, ok_demos, res)
    reasons: dict[str, int] = {}
    for r in res:
        if not r["success"]:
            reasons[str(r["reason"])] = reasons.get(str(r["reason"]), 0) + 1
    return {
        "lbd_successes": len(wins),
        "lbd_attempts": len(res),
        "lbd_demos": len(ok_demos),
        "lbd_attractors": int(approach.n_gaussians),
        "lbd_failures": reasons,
        "lbd_spread": {
            n: {
                "reproductions": None if rep_spread is None else float(rep_spread[k]),
                "demonstrations": float(demo_spread[k]),
            }
            for k, n in enumerate(names)
        },
        "lbd_learned_share": _learned_share(res),
        "figures": figs,
        "seeds": {"lbd_demonstrations": sorted({int(d.meta.get("seed", -1)) for d in demos}), "lbd": seeds},
        "lbd_s": time.perf_counter() - t0,
    }


def _learned_share(results: Sequence[dict[str, Any]]) -> dict[str, float] | None:
    """Mean learned share per phase over episodes that report one (None when none does)."""
    acc: dict[str, list[float]] = {}
    for r in results:
        share = r.get("learned_share")
        if not isinstance(share, dict):
            continue
        per = share.get(r.get("task", ""), share)
        for ph, v in per.items() if isinstance(per, dict) else ():
            if isinstance(v, (int, float)) and math.isfinite(v):
                acc.setdefault(str(ph), []).append(float(v))
    return {ph: sum(v) / len(v) for ph, v in acc.items()} or None


# ------------------------------------------------------------------------ Table I
def table_i_experiment(
    out: Path,
    *,
    n_seeds: int = 1,
    turns: int = 3,
    demos_per_level: int = 8,
    first_seed: int = 10_000,
    workers: int = 2,
    progress: bool | None = None,
) -> dict[str, Any]:
    """Carrera et al.'s Table I: p-DMP against the single strategy per current level, same worlds.

    The campaign API end to end: :func:`~missions.campaigns.record_demonstrations`
    (calm and high current, development seeds), :func:`trainers.train`,
    :func:`~missions.campaigns.valve_specs` on ``n_seeds`` evaluation seeds and
    :func:`~missions.campaigns.run_episodes`; success per strategy and level
    by :func:`cogskills.reports.valve_table`.
    """
    from cogskills.memory import SkillMemory
    from cogskills.reports import plot_success_bars, plot_trajectories, valve_table
    from missions.campaigns import record_demonstrations, run_episodes, valve_specs
    from trainers import train

    t0 = time.perf_counter()
    demos = record_demonstrations(
        valve_per_level=demos_per_level, pick_per_cell=1, cells=(), progress=progress, desc="Table I demos"
    )
    tmp = tempfile.TemporaryDirectory(prefix="cogskills-papers-")
    url = f"sqlite:///{Path(tmp.name) / 'table1.db'}"
    with SkillMemory(url) as m:
        m.register(demos)
        train(m, random_state=0)
    seeds = list(range(first_seed, first_seed + n_seeds))
    res = run_episodes(valve_specs(seeds, turns=turns), url, workers=workers, progress=progress, desc="Table I")
    tmp.cleanup()
    table = valve_table(res)
    figs = {
        "table_i": str(
            plot_success_bars(
                {
                    "p-DMP (ours)": table.get("pdmp", {}),
                    "single (ours)": table.get("single", {}),
                    "p-DMP (paper)": PAPER["table_i"]["pdmp"],
                    "single (paper)": PAPER["table_i"]["single"],
                },
                out / "papers_table_i.png",
                "valve turns per current level",
            )
        )
    }
    for lv in ("none", "high"):
        group = [d for d in demos if d.meta.get("success") and d.meta.get("regime_level", lv) == lv]
        runs = [r for r in res if r["strategy"] == "pdmp" and r["level"] == lv]
        if group and runs:
            figs[f"pdmp_{lv}"] = str(
                plot_trajectories(
                    group,
                    runs,
                    out / f"papers_pdmp_{lv}.png",
                    key="x",
                    dt=0.2,
                    title=f"p-DMP runs, current {lv}, over the {lv}-current demonstrations",
                )
            )
    reasons: dict[str, int] = {}
    for r in res:
        if not r["success"]:
            k = f"{r['strategy']}:{r['level']}:{r['reason']}"
            reasons[k] = reasons.get(k, 0) + 1
    return {
        "table_i": table,
        "table_i_episodes": len(res),
        "table_i_failures": reasons,
        "table_i_learned_share": _learned_share(res),
        "figures": figs,
        "seeds": {"table_i": seeds, "table_i_demonstrations": sorted({int(d.meta.get("seed", -1)) for d in demos})},
        "table_i_s": time.perf_counter() - t0,
    }


# ---------------------------------------------------------------- Santos et al.
def santos_experiment(
    out: Path,
    *,
    n_train: int = 6,
    n_test: int = 4,
    trials: int = 10,
    workers: int = 2,
    cache: Path | None = None,
    first_seed: int | None = None,
) -> dict[str, Any]:
    """Santos et al.'s Tables I and II, Fig. 4 and Figs. 5-7 from simulated pick streams.

    Streams come from the interpretation benchmark's ``record`` (training and
    held-out seeds disjoint, every cell of the pick world); the held-out worlds
    are the run's own, derived from the first seed of the evaluation block it
    claims (``first_seed``: the interpretation benchmark's ``held_out_seed``,
    ``first_seed * 10 000 + 50 cell + k``); a development ``first_seed`` (below
    10 000, or None) takes the development held-out seeds.  The precision
    and confusion from its ``evaluate`` (the default network).  Fig. 4 is the
    Gaussian of :math:`\\theta_1` per phase and Figs. 5-7 the raw data, GMM and
    GMR of the approach phase, both over ``trials`` training streams of box / top.
    The tables come from the network over the states the pick world shows
    (``seen_states``, as Santos et al.'s network holds only those); the
    precision with the label vocabularies' states (the library default) is
    reported beside it.
    """
    from cogskills.labels import Phase
    from cogskills.reports import encode_functions, phase_gaussians, plot_encoding, plot_phase_gaussians

    sim = _interpretation_sim()
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="cogskills-papers-") as tmp:
        where = cache or Path(tmp)
        test_seed = sim.DEV_TEST_SEED if first_seed is None else sim.held_out_seed(first_seed)
        train, test = sim.record(where, n_train, n_test, workers, test_seed=test_seed)
        box, _ = sim.record(where, max(trials, 2), 0, workers, cells=(SANTOS_CELL,))
    # the tables over the states the pick world shows, as Santos et al.'s network has them
    res, rep = sim.evaluate(train, test, seen_states=True)
    vocab, _ = sim.evaluate(train, test)
    tables = {}
    for var, modes in rep.variables.items():
        mode = "filtered" if var == "phase" else "per_frame"
        r = modes[mode]
        tables[var] = {
            "mode": mode,
            "states": list(r.states),
            "normalised": [[round(float(v), 4) for v in row] for row in r.normalised],
        }
    gauss = phase_gaussians(box, feature="theta", column=0, variable="phase", states=tuple(p.value for p in Phase))
    approach = [d.phase_slice("approach") for d in box]
    skills = encode_functions(approach, joint=0, n_components=2, random_state=0)
    figs = {
        "santos_fig4": str(plot_phase_gaussians(gauss, out / "papers_santos_fig4.png")),
        **{
            f"santos_{stage}": str(
                plot_encoding(
                    approach,
                    out / f"papers_santos_{stage}.png",
                    stage=stage,
                    skills=skills,
                    title=f"{stage.upper() if stage != 'raw' else 'raw data'}: pick a box from the top, approach "
                    f"({len(approach)} demonstrations)",
                )
            )
            for stage in ("raw", "gmm", "gmr")
        },
    }
    return {
        "santos_table_ii": res["precision"],
        "santos_precision_per_frame": res["precision_per_frame"],
        "santos_precision_filtered": res["precision_filtered"],
        "santos_precision_per_family": res["precision_per_family"],
        "santos_table_ii_vocabulary_states": vocab["precision"],
        "santos_table_i": tables,
        "santos_theta1_given_phase": {k: {"mean": m, "std": s} for k, (m, s) in gauss.items()},
        "santos_streams": {"train": res["n_train"], "test": res["n_test"], "box_top": len(box)},
        "figures": figs,
        "seeds": {"santos_train": sim.TRAIN_SEED, "santos_test": test_seed},
        "santos_s": time.perf_counter() - t0,
    }


def _merge(parts: Sequence[dict[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {"figures": {}, "seeds": {}}
    for p in parts:
        for k, v in p.items():
            if k in ("figures", "seeds"):
                out[k].update(v)
            else:
                out[k] = v
    return out


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--out",
        type=Path,
        default=None,
        help="folder of the figures (created; default: a new cogskills-papers-* folder in the system's temp folder)",
    )
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument(
        "--first-seed", type=int, default=None, help="first evaluation seed (default: the next fresh block)"
    )
    ap.add_argument(
        "--in-sample", action="store_true", help="measure on a block already in the record (marked in_sample)"
    )
    ap.add_argument("--lbd-demos", type=int, default=5, help="calm-water demonstrations of the LbD experiment")
    ap.add_argument("--lbd-attractors", type=int, default=20, help="Gaussians per DMP phase")
    ap.add_argument("--lbd-reproductions", type=int, default=16, help="autonomous attempts in calm water")
    ap.add_argument(
        "--table-seeds", type=int, default=1, help="valve seeds of Table I (36 attempts each per strategy; 0 skips)"
    )
    ap.add_argument("--turns", type=int, default=3, help="turns per valve and level in Table I")
    ap.add_argument("--table-demos", type=int, default=8, help="demonstrations per current level for Table I")
    ap.add_argument("--pick-train", type=int, default=6, help="training pick streams per cell (Santos)")
    ap.add_argument("--pick-test", type=int, default=4, help="held-out pick streams per cell (Santos)")
    ap.add_argument("--santos-trials", type=int, default=10, help="box / top streams of Santos Figs. 5-7")
    ap.add_argument("--no-santos", action="store_true", help="skip Santos et al.'s experiments")
    ap.add_argument("--cache", type=Path, default=None, help="keep / reuse the pick streams here")
    ap.add_argument("--no-progress", action="store_true", help="no progress bars")
    return ap


def _print_lbd(lbd: dict[str, Any]) -> None:
    print(
        f"LbD: {lbd['lbd_successes']} / {lbd['lbd_attempts']} reproductions succeeded "
        f"(paper {PAPER['lbd_successes']} / {PAPER['lbd_attempts']}) in {lbd['lbd_s']:.0f} s",
        flush=True,
    )
    print("  spread per DoF      ours (reproductions)  ours (demonstrations)  paper", flush=True)
    for (n, v), p in zip(lbd["lbd_spread"].items(), PAPER["lbd_spread"]):
        r = "-" if v["reproductions"] is None else f"{v['reproductions']:.4f}"
        print(f"  {n:<14} {r:>22} {v['demonstrations']:>22.4f} {p:>8.4f}", flush=True)


def _print_table_i(t1: dict[str, Any]) -> None:
    print(f"Table I: {t1['table_i_episodes']} episodes in {t1['table_i_s']:.0f} s", flush=True)
    for s, row in t1["table_i"].items():
        paper = PAPER["table_i"].get(s, {})
        print(
            f"  {s:<7} "
            + "  ".join(
                f"{lv} {100 * v:5.1f} % (paper {100 * paper[lv]:.1f} %)" if lv in paper else f"{lv} {100 * v:5.1f} %"
                for lv, v in row.items()
            ),
            flush=True,
        )


def _print_santos(sa: dict[str, Any]) -> None:
    print(
        "Santos Table II: "
        + ", ".join(
            f"{k} {100 * v:.2f} % (paper {100 * PAPER['santos_table_ii'].get(k.replace('_filtered', ''), float('nan')):.2f} %)"
            for k, v in sa["santos_table_ii"].items()
        ),
        flush=True,
    )


def main(argv: list[str] | None = None) -> int:
    ap = _parser()
    args = ap.parse_args(argv)
    for name in ("workers", "lbd_demos", "lbd_attractors", "lbd_reproductions", "turns", "table_demos"):
        if getattr(args, name) < 1:
            ap.error(f"--{name.replace('_', '-')} must be >= 1")
    for name in ("table_seeds", "pick_train", "pick_test"):
        if getattr(args, name) < 0:
            ap.error(f"--{name.replace('_', '-')} must be >= 0")

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    import _blocks

    from missions.campaigns import EVALUATION_SEED0

    first = args.first_seed
    block = _blocks.claim("papers", first, [] if first is None else [first], in_sample=args.in_sample)
    s0 = block.first
    if s0 < EVALUATION_SEED0:
        print(
            f"warning: --first-seed {s0} is a development seed; report figures from {EVALUATION_SEED0} up",
            file=sys.stderr,
        )
    progress = False if args.no_progress else None
    if args.out is None:  # never the working directory: it may be a checkout
        args.out = Path(tempfile.mkdtemp(prefix="cogskills-papers-"))
    print(f"evaluation seeds from {s0}; figures into {args.out}", flush=True)

    parts = []
    lbd = lbd_experiment(
        args.out,
        n_demos=args.lbd_demos,
        n_attractors=args.lbd_attractors,
        n_reproductions=args.lbd_reproductions,
        first_seed=s0,
        workers=args.workers,
        progress=progress,
    )
    parts.append(lbd)
    _print_lbd(lbd)
    if args.table_seeds > 0:
        t1 = table_i_experiment(
            args.out,
            n_seeds=args.table_seeds,
            turns=args.turns,
            demos_per_level=args.table_demos,
            first_seed=s0,
            workers=args.workers,
            progress=progress,
        )
        parts.append(t1)
        _print_table_i(t1)
    if not args.no_santos and args.pick_train > 0 and args.pick_test > 0:
        sa = santos_experiment(
            args.out,
            n_train=args.pick_train,
            n_test=args.pick_test,
            trials=args.santos_trials,
            workers=args.workers,
            cache=args.cache,
            first_seed=s0,
        )
        parts.append(sa)
        _print_santos(sa)
    result = _merge(parts)
    result["paper"] = PAPER
    result["seeds"]["first_evaluation_seed"] = s0
    result.update(block.as_json())
    if not args.no_santos and args.pick_train > 0 and args.pick_test > 0:
        result["santos_in_sample"] = block.in_sample  # its held-out worlds belong to this run's block
    _blocks.record(block, result, argv)
    print(json.dumps(result, allow_nan=False, default=float))
    return 0


if __name__ == "__main__":
    sys.exit(main())
