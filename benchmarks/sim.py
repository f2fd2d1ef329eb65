"""Simulation speed and expert success.

    .venv/bin/python benchmarks/sim.py [--repeats 3] [--attempts 8] [--quick]

Measures, in PyBullet DIRECT mode on one core:

* ``valve_realtime_factor``: simulated seconds per wall second of whole valve
  episodes (current estimation + the expert's attempt), median over repeats;
  ``valve_realtime_factor_mujoco`` (and ``_cpu``) the same episodes in the MuJoCo
  valve world (``docs/engines.md``; None without the ``mujoco`` package), its
  ``physics_only`` floor under ``valve_mujoco``;
* ``pick_realtime_factor``: the same for pick episodes (the pick world and
  its expert), median over repeats;
* ``scene_realtime_factor``: the same for the open pick and push scenes
  (``scenarios.pick_scene``: a free-floating vehicle, one to three objects,
  rocks and walls, every body watched by the cameras) over the scripted
  teacher's whole attempt (flight to the stance, then the pick-up or the
  push), median over the attempts of both actions; per action in
  ``scene_realtime_factor_by_action``.  A scene whose teacher's rule admits no
  grasp is skipped and the next seed taken (``seeds["scene_skipped"]``);
* ``robot_scene_realtime_factor`` (and ``_cpu``, ``_cpu_by_action``): with
  ``--scene-memory`` (a scene memory the scene campaign built), the robot's own
  episodes in the same scenes (survey, decision, flight, arm: the executor driving
  the scene skill, context inferred), from the world ready to the result; None
  without it;
* side by side, the floor of the same worlds: ``physics_only`` real-time
  factors (PyBullet stepping the same scene with no controller, sensors or
  task logic; each measured open scene stepped afresh, median), so the cost of
  our Python layer shows as a ratio (``overhead_ratio``: floor over real-time factor);
* ``expert_success``: the expert's success rate per current level (auto
  strategy), and ``strategy_success_high``: both strategies forced under the
  high current on the same seeds.

Every episode runs on an evaluation block (seeds 10 000 and up) measured once:
without ``--first-seed`` the next block the record ``benchmarks/evaluation_blocks.json``
has not seen, added there; a block already in the record is refused unless
``--in-sample`` (the JSON then says ``"in_sample": true``).  The JSON's ``seeds``
lists them.  The last line printed is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import scenarios
from missions.campaigns import EVALUATION_SEED0
from scenarios.expert import ValveExpert, record_valve
from scenarios.valve import ValveTurning


def _has_mujoco() -> bool:
    try:
        import mujoco  # noqa: F401
    except ImportError:
        return False
    return True


def _valve_episode(seed: int, engine: str = "pybullet") -> tuple[float, float, float]:
    """(simulated s, wall s, cpu s) of one valve episode on ``engine`` (world built outside the timing)."""
    world = scenarios.load("valve_turning", seed=seed, engine=engine, current="moderate")
    expert = ValveExpert(seed=seed)
    with world.calm_water():
        expert.estimator.calibrate(world.robot)
    try:
        w0, c0 = time.perf_counter(), time.process_time()
        expert.attempt(world, seed)
        wall, cpu = time.perf_counter() - w0, time.process_time() - c0
        # estimation (settle + hold) plus the attempt itself
        sim = expert.estimator.settle_time + expert.estimator.hold_time + world.attempt_time
    finally:
        world.close()
    return sim, wall, cpu


def _pick_episode(seed: int) -> tuple[float, float, float] | None:
    try:
        from scenarios.expert_pick import PickExpert
        from scenarios.pick import PickTask
    except ImportError:  # the pick world is not there yet
        return None
    import numpy as np

    with PickTask(seed, object="box", grasp="top") as task:
        expert = PickExpert(task, np.random.default_rng([seed, 17]))
        t0 = task.robot.time
        w0, c0 = time.perf_counter(), time.process_time()
        expert.pick_up()
        wall, cpu = time.perf_counter() - w0, time.process_time() - c0
        sim = task.robot.time - t0
    return sim, wall, cpu


def _scene_episode(seed: int, action: str) -> tuple[float, float, float] | None:
    """(simulated s, wall s, cpu s) of the teacher's whole attempt in an open scene, or None when
    its rule admits no grasp there (the scene built outside the timing)."""
    import numpy as np

    from scenarios.expert_scene import SceneExpert
    from scenarios.pick_scene import PickScene

    with PickScene(seed, action=action) as scene:
        decision = scene.teacher_decision()
        if decision.chosen is None:
            return None
        t0 = scene.robot.time
        w0, c0 = time.perf_counter(), time.process_time()
        SceneExpert(scene, np.random.default_rng([seed, 17]), decision).run()
        wall, cpu = time.perf_counter() - w0, time.process_time() - c0
        sim = scene.robot.time - t0
    return sim, wall, cpu


def _robot_scene_episode(seed: int, action: str, memory: str) -> tuple[float, float, float] | None:
    """(simulated s, wall s, cpu s) of the robot's own open-scene episode against the scene
    memory at ``memory`` (the campaign's episode, context inferred, no run log saved), timed
    from the world being ready to the episode's result; None when the episode failed with an
    error (not the robot's failure: that is timed)."""
    from missions.campaigns import run_episode

    ready: dict[str, Any] = {}

    def start(scene: Any) -> None:
        ready.update(scene=scene, t0=scene.robot.time, w0=time.perf_counter(), c0=time.process_time())

    spec = {"task": "scene", "action": action, "seed": seed, "world_seed": seed, "level": "none"}
    out = run_episode({**spec, "context": "inferred"}, memory, perturb=start)
    wall, cpu = time.perf_counter() - ready.get("w0", 0.0), time.process_time() - ready.get("c0", 0.0)
    if out.get("error") or "scene" not in ready:
        print(f"warning: the robot's scene episode {action} {seed} failed: {out.get('error')}", file=sys.stderr)
        return None
    return ready["scene"].robot.time - ready["t0"], wall, cpu


def scene_realtime_factor(
    first: int, repeats: int, candidates: int = 30, floor_seconds: float = 20.0, memory: str | None = None
) -> dict[str, Any]:
    """Real-time factors of the open scenes' teacher attempts, beside the scenes' physics-only floor.

    Per action (pick-up, push) the first ``repeats`` seeds from ``first`` on (at most
    ``candidates`` tried) whose teacher's rule admits a grasp; each such scene is also
    stepped ``floor_seconds`` with no controller, sensors or task logic (:func:`_physics_only`),
    and with a scene ``memory`` (a ``sqlite:///`` URL, its scene models beside it) the robot's
    own episode runs in it too (:func:`_robot_scene_episode`).

    Returns
    -------
    dict
        ``realtime_factor`` / ``realtime_factor_cpu`` (median over every attempt, wall / CPU),
        ``by_action`` (median wall real-time factor per action), ``physics_only`` (median floor),
        ``overhead_ratio`` (floor over ``realtime_factor``), ``seeds`` and ``skipped`` per action,
        ``robot`` (the robot's episodes: ``realtime_factor``, ``realtime_factor_cpu``,
        ``by_action_cpu``; None without ``memory``), ``None`` figures when no scene was measured.
    """
    from scenarios.pick_scene import PickScene

    robot: dict[str, list[tuple[float, float, float]]] = {}
    runs: list[tuple[float, float, float]] = []
    floors: list[float] = []
    by_action: dict[str, float | None] = {}
    seeds: dict[str, list[int]] = {}
    skipped: dict[str, list[int]] = {}
    for action in ("pick-up", "push"):
        mine: list[tuple[float, float, float]] = []
        seeds[action], skipped[action] = [], []
        for seed in range(first, first + candidates):
            if len(mine) == repeats:
                break
            run = _scene_episode(seed, action)
            if run is None:
                skipped[action].append(seed)
                continue
            mine.append(run)
            seeds[action].append(seed)
            with PickScene(seed, action=action) as scene:
                floors.append(_physics_only(scene.client, floor_seconds))
            if memory is not None:
                ep = _robot_scene_episode(seed, action, memory)
                robot.setdefault(action, []).extend([] if ep is None else [ep])
        by_action[action] = _rtf(mine, 1)
        runs += mine
    rtf, floor = _rtf(runs, 1), (statistics.median(floors) if floors else None)
    every = [r for v in robot.values() for r in v]
    return {
        "robot": None
        if memory is None
        else {
            "realtime_factor": _rtf(every, 1),
            "realtime_factor_cpu": _rtf(every, 2),
            "by_action_cpu": {a: _rtf(v, 2) for a, v in robot.items()},
        },
        "realtime_factor": rtf,
        "realtime_factor_cpu": _rtf(runs, 2),
        "by_action": by_action,
        "physics_only": floor,
        "overhead_ratio": _ratio(floor, rtf),
        "seeds": seeds,
        "skipped": skipped,
    }


def _rtf(runs: list[tuple[float, float, float]], k: int) -> float | None:
    """Median simulated seconds per wall (``k`` 1) or CPU (``k`` 2) second of ``runs`` (None: none)."""
    return statistics.median(r[0] / r[k] for r in runs) if runs else None


def _physics_only(client: Any, seconds: float = 20.0) -> float:
    n = int(seconds / client.step_duration)
    w0 = time.perf_counter()
    for _ in range(n):
        client.step()
    return seconds / (time.perf_counter() - w0)


def _ratio(floor: float | None, rtf: float | None) -> float | None:
    """The floor over the real-time factor (None when either is missing)."""
    return floor / rtf if floor and rtf else None


def _fmt(value: float | None) -> str:
    return "n/a" if value is None else f"{value:.1f}"


def main(argv: Sequence[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--attempts", type=int, default=8, help="attempts per current level for the success rates")
    ap.add_argument("--quick", action="store_true", help="2 repeats, 3 attempts per level")
    ap.add_argument("--first-seed", type=int, default=None, help="first seed (default: the next fresh block)")
    ap.add_argument(
        "--in-sample", action="store_true", help="measure on a block already in the record (marked in_sample)"
    )
    ap.add_argument(
        "--scene-memory",
        default=None,
        help="a scene memory (sqlite:///FILE, its scene models beside it, as the scene campaign builds "
        "it): the robot's own episodes in the measured open scenes are timed too",
    )
    args = ap.parse_args(argv)
    if args.quick:
        args.repeats, args.attempts = 2, 3
    if not 1 <= args.repeats <= 30 or not 1 <= args.attempts <= 40:
        ap.error("--repeats must be 1-30 and --attempts 1-40 (the seeds of one block)")

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    import _blocks

    block = _blocks.claim("sim", args.first_seed, in_sample=args.in_sample)
    s0 = block.first
    if s0 < EVALUATION_SEED0:
        print(f"warning: --first-seed {s0} is a development seed; report figures from a fresh block", file=sys.stderr)
    seeds: dict[str, Any] = {
        "valve": [s0 + i for i in range(args.repeats)],
        "pick": [s0 + 30 + i for i in range(args.repeats)],
        # the open scenes' first candidate (their own layouts; skipped ones replaced, see below)
        "scene": s0 + 30,
        "expert": s0 + 60,
    }
    valve = [_valve_episode(s) for s in seeds["valve"]]
    mujoco = _has_mujoco()
    valve_mj = [_valve_episode(s, "mujoco") for s in seeds["valve"]] if mujoco else []
    pick = [p for p in (_pick_episode(s) for s in seeds["pick"]) if p is not None]
    with ValveTurning(0) as w:
        floor_valve = statistics.median(_physics_only(w.pb) for _ in range(args.repeats))
    floor_valve_mj = None
    if mujoco:
        with scenarios.load("valve_turning", seed=0, engine="mujoco") as w:
            floor_valve_mj = statistics.median(_physics_only(w.pb) for _ in range(args.repeats))
    floor_pick = None
    try:
        from scenarios.pick import PickTask

        with PickTask(0, object="box", grasp="top") as task:
            floor_pick = statistics.median(_physics_only(task.client) for _ in range(args.repeats))
    except ImportError:
        pass

    scene = scene_realtime_factor(seeds["scene"], args.repeats, memory=args.scene_memory)
    for action, value in scene["by_action"].items():
        print(f"open scene, {action}: real-time factor {_fmt(value)}", flush=True)
    print(
        f"open scene: real-time factor {_fmt(scene['realtime_factor'])} "
        f"(CPU {_fmt(scene['realtime_factor_cpu'])}), physics only {_fmt(scene['physics_only'])}",
        flush=True,
    )
    if scene["robot"] is not None:
        print(
            f"open scene, the robot's episodes: real-time factor {_fmt(scene['robot']['realtime_factor'])} "
            f"(CPU {_fmt(scene['robot']['realtime_factor_cpu'])})",
            flush=True,
        )

    success = {}
    for level in ("none", "moderate", "high"):
        demos = record_valve(args.attempts, current=level, seed=seeds["expert"])
        success[level] = sum(d.meta["success"] for d in demos) / len(demos)
        print(
            f"expert success, current {level}: {success[level]:.2f} "
            f"(strategies: {sorted(set(d.meta['strategy'] for d in demos))})",
            flush=True,
        )
    strat = {}
    for s in ("perpendicular", "angled"):
        demos = record_valve(args.attempts, current="high", seed=seeds["expert"], strategy=s)
        strat[s] = sum(d.meta["success"] for d in demos) / len(demos)
        print(f"high current, {s}: {strat[s]:.2f}", flush=True)

    out = {
        "valve_realtime_factor": _rtf(valve, 1),
        "pick_realtime_factor": _rtf(pick, 1),
        "valve_realtime_factor_cpu": _rtf(valve, 2),
        "valve_realtime_factor_mujoco": _rtf(valve_mj, 1),
        "valve_realtime_factor_mujoco_cpu": _rtf(valve_mj, 2),
        "pick_realtime_factor_cpu": _rtf(pick, 2),
        "scene_realtime_factor": scene["realtime_factor"],
        "scene_realtime_factor_cpu": scene["realtime_factor_cpu"],
        "scene_realtime_factor_by_action": scene["by_action"],
        "robot_scene_realtime_factor": None if scene["robot"] is None else scene["robot"]["realtime_factor"],
        "robot_scene_realtime_factor_cpu": None if scene["robot"] is None else scene["robot"]["realtime_factor_cpu"],
        "robot_scene_realtime_factor_cpu_by_action": None
        if scene["robot"] is None
        else scene["robot"]["by_action_cpu"],
        "physics_only_realtime_factor": {
            "valve": floor_valve,
            "valve_mujoco": floor_valve_mj,
            "pick": floor_pick,
            "scene": scene["physics_only"],
        },
        "overhead_ratio": {
            "valve": _ratio(floor_valve, _rtf(valve, 1)),
            "valve_mujoco": _ratio(floor_valve_mj, _rtf(valve_mj, 1)),
            "pick": _ratio(floor_pick, _rtf(pick, 1)),
            "scene": scene["overhead_ratio"],
        },
        "expert_success": success,
        "strategy_success_high": strat,
        "attempts_per_level": args.attempts,
        "repeats": args.repeats,
        "seeds": {**seeds, "scene": scene["seeds"], "scene_skipped": scene["skipped"]},
        "load_average_1min": os.getloadavg()[0],
        **block.as_json(),
    }
    _blocks.record(block, out, argv)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
