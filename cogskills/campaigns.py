"""Autonomous campaigns: the valve protocol (p-DMP vs single strategy) and the pick cells.

Valve (Carrera et al., 000 §V, Table I): per seed, four valves x three turns
x three current levels (none, moderate, high) = 36 attempts, run once with
the p-DMP learnt from calm and high-current demonstrations and once with the
single-strategy baseline (one DMP from calm demonstrations only), in the same
worlds (same seeds).  Pick (Santos et al., 002 §V): every demonstrated
(action, object, grasp) cell and cells left empty on purpose, which the
memory answers by fallback.

Episodes are independent, described by JSON-able specs and seeded, so they
run in any order on local processes (``workers``) or on Ray (``ray``) and
give the same results for the same seeds.  This module imports
:mod:`scenarios` lazily (only inside an episode).
"""
from __future__ import annotations

import json
import logging
import math
import os
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping, Sequence

import numpy as np

from ._validation import ValidationError
from .labels import REGIMES

__all__ = [
    "VALVE_LEVELS",
    "PICK_DEMONSTRATED",
    "PICK_EMPTY",
    "valve_specs",
    "pick_specs",
    "run_episode",
    "run_episodes",
    "valve_table",
    "pick_table",
    "record_demonstrations",
]

log = logging.getLogger(__name__)

VALVE_LEVELS = ("none", "moderate", "high")
#: cells (action, object, grasp) the pipeline demonstrates
PICK_DEMONSTRATED: tuple[tuple[str, str, str], ...] = (
    ("pick-up", "box", "top"), ("pick-up", "stone", "top"), ("pick-up", "vessel", "top"),
    ("pick-up", "box", "lateral"), ("pick-up", "stone", "lateral"),
    ("pick-up", "box", "front"), ("pick-up", "vessel", "front"),
    ("push", "box", "front"), ("push", "stone", "front"),
)
#: cells left empty on purpose: each shares action, grasp and phase with a demonstrated cell
PICK_EMPTY: tuple[tuple[str, str, str], ...] = (
    ("pick-up", "vessel", "lateral"), ("pick-up", "stone", "front"), ("push", "vessel", "front"),
)
_STRATEGY_KIND = {"pdmp": "regime-dmp", "single": "dmp"}


# --------------------------------------------------------------------------- specs
def valve_specs(seeds: Sequence[int], strategies: Sequence[str] = ("pdmp", "single"),
                valves: Sequence[int] = (0, 1, 2, 3), turns: int = 3,
                levels: Sequence[str] = VALVE_LEVELS) -> list[dict[str, Any]]:
    """The valve protocol's episodes: seed x level x valve x turn, for each strategy.

    The world seed of an attempt depends on (seed, level, valve, turn) only,
    so both strategies meet the same worlds.
    """
    for s in strategies:
        if s not in _STRATEGY_KIND:
            raise ValidationError(f"unknown strategy {s!r}; expected pdmp or single")
    for lv in levels:
        REGIMES.check(lv)
    if turns < 1:
        raise ValidationError(f"Expected turns >= 1, got {turns!r}")
    out = []
    for seed in seeds:
        for li, lv in enumerate(levels):
            for v in valves:
                for k in range(turns):
                    world_seed = int(10_000 + 1000 * int(seed) + 100 * li + 10 * int(v) + k)
                    for s in strategies:
                        out.append({"task": "valve", "seed": int(seed), "level": lv, "valve": int(v),
                                    "turn": k, "strategy": s, "world_seed": world_seed})
    return out


def pick_specs(seeds: Sequence[int], cells: Iterable[tuple[str, str, str]] | None = None,
               attempts: int = 3) -> list[dict[str, Any]]:
    """Pick episodes: every cell (demonstrated and empty ones by default) x attempts x seed."""
    if cells is None:
        cells = [*PICK_DEMONSTRATED, *PICK_EMPTY]
    out = []
    for seed in seeds:
        for ci, (a, o, g) in enumerate(cells):
            for k in range(attempts):
                out.append({"task": "pick", "seed": int(seed), "action": a, "object": o, "grasp": g,
                            "attempt": k, "world_seed": int(50_000 + 1000 * int(seed) + 10 * ci + k),
                            "fallback_cell": (a, o, g) in PICK_EMPTY})
    return out


# --------------------------------------------------------------------------- one episode
def _valve_episode(spec: Mapping[str, Any], memory: Any, log_dir: Path | None) -> dict[str, Any]:
    from scenarios.estimator import CurrentEstimator
    from scenarios.valve import ValveTurning

    from .execution import Executor, ExecutorConfig

    seed = int(spec["world_seed"])
    world = ValveTurning(seed, current=spec["level"], valve=int(spec["valve"]))
    try:
        robot = world.robot
        est = CurrentEstimator()
        world.reset(seed)
        with world.calm_water():
            est.calibrate(robot)
        est.frame = world.valve_rotation
        world.reset(seed)
        force = est.estimate(robot)
        robot.current_estimate = force
        world.start_attempt()
        cfg = ExecutorConfig(kind_valve=_STRATEGY_KIND[spec["strategy"]])
        ex = Executor(robot, memory, action="valve-turn", object="valve", grasp="front",
                      regime=force, config=cfg, meta=dict(spec))
        res = ex.run(max_time=world.time_limit)
        status = world.status()
        ok = bool(world.succeeded())
        out = {**dict(spec), "success": ok, "reason": res.reason, "completed": res.completed,
               "current_estimate": [float(v) for v in force], "status": _json(status),
               "phase_times": res.phase_times, "answers": res.answers,
               "x": _thin(res.log.arrays()["x"]), "phase": _thin(res.log.arrays()["phase"][:, 0])}
        if log_dir is not None:
            res.log.outcome["success"] = ok
            res.log.save(log_dir / _stem(spec))
        return out
    finally:
        world.close()


def _pick_episode(spec: Mapping[str, Any], memory: Any, log_dir: Path | None) -> dict[str, Any]:
    from scenarios.pick import PickTask

    from .execution import Executor, ExecutorConfig

    seed = int(spec["world_seed"])
    task = PickTask(seed, object=spec["object"], grasp=spec["grasp"], action=spec["action"])
    try:
        ex = Executor(task.robot, memory, action=spec["action"], object=spec["object"],
                      grasp=spec["grasp"], config=ExecutorConfig(dt=0.05), meta=dict(spec))
        res = ex.run(max_time=60.0)
        ok = bool(task.success())
        arr = res.log.arrays()
        out = {**dict(spec), "success": ok, "reason": res.reason, "completed": res.completed,
               "lift": float(task.lifted()), "pushed": float(task.pushed()),
               "phase_times": res.phase_times, "answers": res.answers,
               "fallback_used": any(a["fallback"] for a in res.answers),
               "ee": _thin(arr["ee_pose"][:, :3]), "joints": _thin(arr["joints"]),
               "phase": _thin(arr["phase"][:, 0])}
        if log_dir is not None:
            res.log.outcome["success"] = ok
            res.log.save(log_dir / _stem(spec))
        return out
    finally:
        task.close()


def _thin(a: np.ndarray, every: int = 2) -> list[Any]:
    a = np.asarray(a)[::every]
    return np.where(np.isfinite(a), a, 0.0).round(5).tolist()


def _json(d: Mapping[str, Any]) -> dict[str, Any]:
    return json.loads(json.dumps(dict(d), default=lambda o: o.item() if hasattr(o, "item") else str(o)))


def _stem(spec: Mapping[str, Any]) -> str:
    if spec["task"] == "valve":
        return f"valve_{spec['strategy']}_{spec['level']}_s{spec['seed']}_v{spec['valve']}_t{spec['turn']}"
    return f"pick_{spec['action']}_{spec['object']}_{spec['grasp']}_s{spec['seed']}_a{spec['attempt']}"


def run_episode(spec: Mapping[str, Any], db_url: str, log_dir: str | None = None) -> dict[str, Any]:
    """Run one episode against the memory at ``db_url``; returns a JSON-able result.

    A crash inside the episode is caught and reported as a failed episode
    with ``reason = "error: ..."`` so one bad world does not stop a campaign.
    """
    from .memory import SkillMemory

    t0 = time.perf_counter()
    ld = None if log_dir is None else Path(log_dir)
    with SkillMemory(db_url, create=False) as memory:
        try:
            if spec["task"] == "valve":
                out = _valve_episode(spec, memory, ld)
            elif spec["task"] == "pick":
                out = _pick_episode(spec, memory, ld)
            else:
                raise ValidationError(f"unknown episode task {spec['task']!r}; expected valve or pick")
        except ValidationError:
            raise
        except Exception as exc:  # noqa: BLE001 - reported per episode
            log.exception("episode %s failed", spec)
            out = {**dict(spec), "success": False, "reason": f"error: {type(exc).__name__}: {exc}",
                   "completed": False}
    out["wall_s"] = time.perf_counter() - t0
    return out


def _run_one(args: tuple[Mapping[str, Any], str, str | None]) -> dict[str, Any]:
    return run_episode(*args)


def run_episodes(specs: Sequence[Mapping[str, Any]], db_url: str, *, workers: int = 1,
                 ray: str | None = None, log_dir: str | os.PathLike[str] | None = None,
                 progress: Callable[[Iterable[Any], int], Iterable[Any]] | None = None) -> list[dict[str, Any]]:
    """Run episodes locally (``workers`` processes) or on Ray (``ray`` = address or ``"auto"``).

    Results come back in the order of ``specs`` whatever the backend.
    """
    if workers < 1:
        raise ValidationError(f"Expected --workers >= 1, got {workers}")
    ld = None if log_dir is None else str(log_dir)
    jobs = [(dict(s), db_url, ld) for s in specs]
    wrap = progress or (lambda it, n: it)
    if ray is not None:
        return _run_ray(jobs, ray, wrap)
    if workers == 1 or len(jobs) <= 1:
        return [r for r in wrap((_run_one(j) for j in jobs), len(jobs))]
    import multiprocessing as mp

    with ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn")) as pool:
        return list(wrap(pool.map(_run_one, jobs, chunksize=1), len(jobs)))


def _run_ray(jobs: list[tuple[Any, ...]], address: str, wrap: Callable[..., Iterable[Any]]) -> list[dict[str, Any]]:
    try:
        import ray
    except ImportError:
        raise ValidationError("--ray needs the ray package: pip install 'cogskills[ray]'") from None
    started = False
    if not ray.is_initialized():
        if address == "local":
            ray.init(num_cpus=os.cpu_count() or 1, include_dashboard=False, log_to_driver=False)
        else:
            ray.init(address=address, include_dashboard=False, log_to_driver=False)
        started = True
    try:
        remote = ray.remote(num_cpus=1)(_run_one)
        refs = [remote.remote(j) for j in jobs]
        out = [ray.get(r) for r in wrap(refs, len(refs))]
    finally:
        if started:
            ray.shutdown()
    return out


# --------------------------------------------------------------------------- tables
def valve_table(results: Sequence[Mapping[str, Any]]) -> dict[str, dict[str, float]]:
    """Success fraction per strategy and level: ``{strategy: {level: fraction}}``."""
    out: dict[str, dict[str, float]] = {}
    for s in sorted({r["strategy"] for r in results}):
        out[s] = {}
        for lv in VALVE_LEVELS:
            sel = [r["success"] for r in results if r["strategy"] == s and r["level"] == lv]
            if sel:
                out[s][lv] = float(np.mean(sel))
    return out


def pick_table(results: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Success per cell plus the demonstrated and fallback totals."""
    cells: dict[str, list[bool]] = {}
    for r in results:
        cells.setdefault(f"{r['action']}/{r['object']}/{r['grasp']}", []).append(bool(r["success"]))
    demo = [r["success"] for r in results if not r.get("fallback_cell")]
    fb = [r["success"] for r in results if r.get("fallback_cell")]
    return {
        "cells": {k: float(np.mean(v)) for k, v in sorted(cells.items())},
        "demonstrated": float(np.mean(demo)) if demo else math.nan,
        "fallback": float(np.mean(fb)) if fb else math.nan,
    }


# --------------------------------------------------------------------------- demonstrations
def record_demonstrations(*, valve_per_level: int = 8, pick_per_cell: int = 4, seed: int = 0,
                          valve_levels: Sequence[str] = ("none", "high"),
                          cells: Sequence[tuple[str, str, str]] = PICK_DEMONSTRATED,
                          progress: Callable[[Iterable[Any], int], Iterable[Any]] | None = None
                          ) -> list[Any]:
    """Expert demonstrations for the pipeline: the valve task per level and every pick cell."""
    from scenarios.expert import record_valve
    from scenarios.expert_pick import record_pick

    jobs: list[tuple[str, Any]] = []
    for li, lv in enumerate(valve_levels):
        jobs.append(("valve", (valve_per_level, lv, 1000 + 100 * li + seed * 10_000)))
    for ci, cell in enumerate(cells):
        jobs.append(("pick", (cell, pick_per_cell, 3000 + 20 * ci + seed * 10_000)))
    wrap = progress or (lambda it, n: it)
    demos: list[Any] = []
    for kind, args in wrap(jobs, len(jobs)):
        if kind == "valve":
            n, lv, s = args
            demos += record_valve(n, current=lv, seed=s)
        else:
            (a, o, g), n, s = args
            demos += record_pick(o, g, n, s, action=a)
    return demos
