"""One autonomous episode: build the world through :func:`scenarios.load`, run the executor, judge.

The executor is handed what the robot may know only: the world's robot through
:func:`~cogskills.execution.robot_view` (the :class:`~cogskills.execution.Robot`
protocol and the capabilities the robot declares) and a run log header of the
mission goal and the robot's own settings (:func:`robot_meta`).  The spec, the
world's truth (the object, the grasp, the level, the valve, the seeds), goes into
the episode's result only.

An episode ends in one of three ways, kept apart in its result:

* the world's verdict ``success`` true;
* a failure of the robot (``success`` false, ``reason`` from the executor:
  a safety abort, a time limit, a phase that never ended);
* an ``error``: something that is not the robot's doing (a bug, a corrupt
  skill, an unwritable log folder).  Such episodes are counted apart and make
  the campaign commands exit non-zero.
"""

from __future__ import annotations

import json
import logging
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

import scenarios
from cogskills.execution import Executor, ExecutorConfig, Robot, Skill, robot_view
from cogskills.memory import SkillMemory
from cogskills.tasks.scene import SceneModels
from cogskills.tasks.valve import ValveConfig
from cogskills.validation import ValidationError
from scenarios.current import SwitchingCurrent, WaterCurrent, speed_for_force, switch_at_reach
from scenarios.estimator import CurrentEstimator, OnlineCurrentEstimator, begin_valve_attempt
from scenarios.scene_record import SceneRecorder
from scenarios.vehicle import VehicleParams

from ._scene_episode import scene_episode, scene_models_path, scene_stem
from ._specs import CONTEXT_MODES, STRATEGY_KIND
from ._teacher_ticks import TeacherTicks, robot_stream

__all__ = ["ROBOT_KNOWS", "episode_executor", "episode_stem", "robot_meta", "run_episode", "strip_traces"]

log = logging.getLogger(__name__)

#: trace keys of an episode result (thinned arrays for the plots); dropped by :func:`strip_traces`
TRACE_KEYS = ("x", "ee", "joints", "phase", "teacher_phase")


#: the spec keys the robot may know (its run log header): the task, the mission goal and the
#: robot's own settings; the other keys are the world's truth, kept in the episode's result
ROBOT_KNOWS = ("task", "action", "context", "strategy", "reach_mode", "estimate")


@dataclass(frozen=True)
class _Hooks:
    """How :func:`run_episode` lets a caller watch the executor's robot and perturb the world."""

    watch: Callable[[Robot], Robot] = field(default=lambda robot: robot)
    perturb: Callable[[Any], None] | None = None


#: the campaign's robot's current estimator per valve world (and physics engine: each world is
#: calibrated in itself), calibrated once (in calm water, with the robot's own seed) the first
#: time a process needs it and reused by every later attempt in that world
_ESTIMATORS: dict[tuple[str, int], CurrentEstimator] = {}


def _estimator(valve: int, engine: str = "pybullet") -> CurrentEstimator:
    est = _ESTIMATORS.get((engine, valve))
    if est is None:
        est = _ESTIMATORS[(engine, valve)] = CurrentEstimator()
    return est


def _valve_episode(spec: Mapping[str, Any], memory: Any, log_dir: Path | None, hooks: _Hooks) -> dict[str, Any]:
    seed = int(spec["world_seed"])
    switching = None
    if spec.get("switch"):  # "none>high": the level changes when the tool nears the valve
        before, after = str(spec["switch"]).split(">")
        switching = SwitchingCurrent(before, after)
    current: Any = spec["level"] if switching is None else switching
    if spec.get("current_force") is not None:  # an ablation: a steady sideways current of this force, N
        p = VehicleParams()
        speed = speed_for_force(float(spec["current_force"]), float(p.linear_damping[1]), float(p.quadratic_damping[1]))
        current = WaterCurrent((0.0, -speed, 0.0), gust_std=0.15)
    # the engine is a setting of the world, never told to the robot (not in ROBOT_KNOWS)
    engine = str(spec.get("engine", "pybullet"))
    world = scenarios.load("valve_turning", seed=seed, engine=engine, current=current, valve=int(spec["valve"]))
    try:
        force = begin_valve_attempt(world, seed, _estimator(int(spec["valve"]), engine))
        if switching is not None:
            switch_at_reach(world, switching)
        if spec.get("estimate", "once") == "online":
            OnlineCurrentEstimator(_estimator(int(spec["valve"]), engine)).attach(world.robot)
        if hooks.perturb is not None:
            hooks.perturb(world)
        teacher = _valve_teacher(world)
        # the world's record, beside the log: it lists PyBullet's bodies, which a MuJoCo world's client has not
        scene = None if log_dir is None or engine != "pybullet" else SceneRecorder(world.robot)
        res = episode_executor(spec, hooks.watch(robot_view(world.robot)), memory).run(max_time=world.time_limit)
        arr = res.log.arrays()
        return _outcome(
            spec,
            res,
            bool(world.succeeded()),
            log_dir,
            scene,
            current_estimate=[float(v) for v in force],
            switch_time=None if switching is None else switching.switch_time,
            status=_json(world.status()),
            inferred=res.log.outcome.get("context"),
            reprobes=int((res.log.outcome.get("context") or {}).get("reprobes", 0)),
            time_limit=world.time_limit,
            x=_thin(arr["x"]),
            phase=_thin(arr["phase"][:, 0]),
            **robot_stream(spec, res.log, teacher),
        )
    finally:
        world.close()


def _pick_episode(spec: Mapping[str, Any], memory: Any, log_dir: Path | None, hooks: _Hooks) -> dict[str, Any]:
    name = "pick" if spec["action"] == "pick-up" else "push"
    engine = str(spec.get("engine", "pybullet"))  # a setting of the world, never told to the robot
    task = scenarios.load(name, seed=int(spec["world_seed"]), engine=engine, object=spec["object"], grasp=spec["grasp"])
    try:
        if hooks.perturb is not None:
            hooks.perturb(task)
        teacher = _pick_teacher(task)
        # the world's record beside the log (the recorder reads PyBullet's bodies)
        scene = None if log_dir is None or engine != "pybullet" else SceneRecorder(task.robot)
        res = episode_executor(spec, hooks.watch(robot_view(task.robot)), memory).run(max_time=task.time_limit)
        arr = res.log.arrays()
        status = task.status()
        return _outcome(
            spec,
            res,
            bool(status["success"]),
            log_dir,
            scene,
            lift=status["lift"],
            pushed=status["pushed"],
            fallback_used=any(a["fallback"] for a in res.answers),
            inferred=res.log.outcome.get("context"),
            object_right_at_reach=_right_at_reach(spec, res),
            reprobes=int((res.log.outcome.get("context") or {}).get("reprobes", 0)),
            time_limit=task.time_limit,
            ee=_thin(arr["ee_pose"][:, :3]),
            joints=_thin(arr["joints"]),
            phase=_thin(arr["phase"][:, 0]),
            **robot_stream(spec, res.log, teacher),
        )
    finally:
        task.close()


def robot_meta(spec: Mapping[str, Any]) -> dict[str, Any]:
    """What of an episode's spec the robot may know: the run log header the executor is given.

    The mission goal (the action) and the robot's own settings (:data:`ROBOT_KNOWS`);
    a given context adds, through the executor's own arguments, the object and grasp
    the operator names.  The world's truth (the object, the grasp, the current level,
    the valve, the world seed) stays out: the episode's result holds it.

    Parameters
    ----------
    spec : mapping
        An episode spec (:func:`~missions.campaigns.valve_specs`, :func:`~missions.campaigns.pick_specs`).

    Returns
    -------
    dict
    """
    meta = {k: spec[k] for k in ROBOT_KNOWS if k in spec}
    meta["action"] = "valve-turn" if spec["task"] == "valve" else str(spec["action"])
    meta["context"] = _context(spec)
    return meta


def episode_executor(spec: Mapping[str, Any], robot: Robot, memory: Any, *, skill: Skill | None = None) -> Executor:
    """The executor a campaign runs ``spec``'s episode with, on ``robot``.

    Its settings come from the spec's strategy and modes, its run log header from
    :func:`robot_meta`; in a given context it is handed the object and grasp the
    operator names (in a swapped-object cell the believed object), else the action alone.

    Parameters
    ----------
    spec : mapping
        The episode spec.
    robot : Robot
        What the executor is handed (a campaign: :func:`~cogskills.execution.robot_view`
        of the world's robot).
    memory : SkillMemory or MemoryProbe
    skill : Skill, optional
        The task's skill (found by action when omitted).

    Returns
    -------
    Executor
    """
    given = _context(spec) == "given"
    if spec["task"] == "valve":
        kind, influence = STRATEGY_KIND[spec["strategy"]]
        valve = ValveConfig(kind_valve=kind, influence=influence, reach_mode=str(spec.get("reach_mode", "guarded")))
        return Executor(
            robot,
            memory,
            action="valve-turn",
            object="valve" if given else None,
            grasp="front" if given else None,
            config=ExecutorConfig(tasks={"valve-turn": valve}),
            meta=robot_meta(spec),
            skill=skill,
        )
    # given context: the operator's belief, which in a swapped-object cell is the stale object
    believed = str(spec.get("believed_object") or spec["object"])
    return Executor(
        robot,
        memory,
        action=spec["action"],
        object=believed if given else None,
        grasp=spec["grasp"] if given else None,
        config=ExecutorConfig(dt=0.05),
        meta=robot_meta(spec),
        skill=skill,
    )


# ------------------------------------------------ the scorer's truth of the run (the robot never reads it)
def _valve_teacher(world: Any) -> TeacherTicks:
    """The true tip-to-valve distance after every control period (the valve expert's phase rule)."""
    robot = world.robot

    def distance() -> float:
        tgt = robot.target_pose_true()
        return float("inf") if tgt is None else float(np.linalg.norm(tgt[0] - robot.arm.tip_pose()[0]))

    return TeacherTicks(robot, distance)


def _pick_teacher(task: Any) -> TeacherTicks:
    """The true tip-to-grasp-point distance and the tool's contact (the pick expert's phase rule)."""
    robot = task.robot
    return TeacherTicks(
        robot,
        lambda: float(np.linalg.norm(task.grasp_point_world() - robot.arm.tip_pose()[0])),
        task.tool_touches,
    )


def _context(spec: Mapping[str, Any]) -> str:
    """The episode's context mode: ``"inferred"`` (the default) or ``"given"`` (the ablation)."""
    mode = str(spec.get("context", "inferred"))
    if mode not in CONTEXT_MODES:
        raise ValidationError(f"episode context must be one of {', '.join(CONTEXT_MODES)}, got {mode!r}")
    return mode


def _right_at_reach(spec: Mapping[str, Any], res: Any) -> bool | None:
    """Whether the object the robot probed the reach with is the world's (None: no reach)."""
    ctx = res.log.outcome.get("context") or {}
    at = ctx.get("object_at_reach")
    return None if at is None else bool(at == spec["object"])


def _outcome(
    spec: Mapping[str, Any], res: Any, ok: bool, log_dir: Path | None, scene: SceneRecorder | None, **extra: Any
) -> dict[str, Any]:
    """The episode's JSON result (the world's verdict ``ok``); its run log (and the world's scene
    beside it, ``STEM.scene.json``, which the robot never had) saved under ``log_dir``."""
    if log_dir is not None:
        res.log.outcome["success"] = ok
        res.log.save(log_dir / episode_stem(spec), overwrite=True)  # a campaign folder holds its own logs
        if scene is not None:
            scene.save(log_dir / episode_stem(spec))
    return {
        **dict(spec),
        "success": ok,
        "reason": res.reason,
        "completed": res.completed,
        "phase_times": res.phase_times,
        "answers": res.answers,
        "learned_share": res.log.learned_share(),
        "command_split": res.log.command_split(),
        **extra,
    }


def _thin(a: np.ndarray, every: int = 2) -> list[Any]:
    a = np.asarray(a)[::every]
    return np.where(np.isfinite(a), a, 0.0).round(5).tolist()  # type: ignore[no-any-return]


def _json(d: Mapping[str, Any]) -> dict[str, Any]:
    return json.loads(json.dumps(dict(d), default=lambda o: o.item() if hasattr(o, "item") else str(o)))  # type: ignore[no-any-return]


def episode_stem(spec: Mapping[str, Any]) -> str:
    """File stem of an episode's run log (unique within a campaign)."""
    if spec["task"] == "scene":
        return scene_stem(spec)
    if spec["task"] == "valve":
        mode = "" if spec.get("reach_mode", "guarded") == "guarded" else f"_{spec['reach_mode']}"
        if spec.get("switch"):
            mode += f"_{str(spec['switch']).replace('>', 'to')}_{spec.get('estimate', 'once')}"
        if spec.get("current_force") is not None:
            mode += f"_{float(spec['current_force']):g}N"
        ctx = "" if spec.get("context", "inferred") == "inferred" else f"_{spec['context']}"
        ctx += "" if spec.get("engine", "pybullet") == "pybullet" else f"_{spec['engine']}"
        return f"valve_{spec['strategy']}{mode}{ctx}_{spec['level']}_s{spec['seed']}_v{spec['valve']}_t{spec['turn']}"
    ctx = "" if spec.get("context", "inferred") == "inferred" else f"_{spec['context']}"
    ctx += "" if spec.get("engine", "pybullet") == "pybullet" else f"_{spec['engine']}"
    swap = f"_swapped-{spec['believed_object']}" if spec.get("swapped") else ""
    return f"pick_{spec['action']}_{spec['object']}_{spec['grasp']}{swap}{ctx}_s{spec['seed']}_a{spec['attempt']}"


def strip_traces(r: Mapping[str, Any]) -> dict[str, Any]:
    """An episode result without its thinned traces (for ``episodes.json``)."""
    return {k: v for k, v in r.items() if k not in TRACE_KEYS}


def run_episode(
    spec: Mapping[str, Any],
    db_url: str,
    log_dir: str | None = None,
    *,
    watch: Callable[[Robot], Robot] | None = None,
    perturb: Callable[[Any], None] | None = None,
) -> dict[str, Any]:
    """Run one episode against the memory at ``db_url``; returns a JSON-able result.

    The executor is handed the world's robot through :func:`~cogskills.execution.robot_view`
    (the :class:`~cogskills.execution.Robot` protocol and the capabilities the robot
    declares) and a run log header of what the robot may know (:func:`robot_meta`);
    the spec, the world's truth, goes into the result only.

    A fault that is not the robot's (an exception anywhere in the episode)
    does not stop the campaign: the result has ``success`` false, ``reason``
    ``"error: ..."`` and ``error`` set, so tables count it apart.

    Parameters
    ----------
    spec : mapping
        The episode spec.
    db_url : str
        The skill memory.
    log_dir : str, optional
        Where the run log is saved (its stem: :func:`episode_stem`).
    watch : callable, optional
        Given the robot view, returns what the executor is handed (a recorder, say);
        the view itself by default.
    perturb : callable, optional
        Called with the world once it is ready, before the executor starts (a
        counterfactual of what the robot cannot sense).

    Raises
    ------
    ValidationError
        When the spec itself is malformed (bad input, not a fault).
    """
    t0 = time.perf_counter()
    ld = None if log_dir is None else Path(log_dir)
    if spec.get("task") not in ("valve", "pick", "scene"):
        raise ValidationError(f"unknown episode task {spec.get('task')!r}; expected valve, pick or scene")
    hooks = _Hooks(perturb=perturb) if watch is None else _Hooks(watch, perturb)
    try:
        with SkillMemory(db_url, create=False, readonly=True) as memory:
            if spec["task"] == "valve":
                out = _valve_episode(spec, memory, ld, hooks)
            elif spec["task"] == "scene":  # the scene models are kept beside the memory's file
                models = SceneModels.load(str(spec.get("scene_models") or scene_models_path(db_url)))
                out = scene_episode(spec, memory, models, hooks, ld)
            else:
                out = _pick_episode(spec, memory, ld, hooks)
    except Exception as exc:
        log.exception("episode %s failed", spec)
        msg = f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}".rstrip(": ")
        out = {**dict(spec), "success": False, "reason": f"error: {msg}", "error": msg, "completed": False}
    out["wall_s"] = time.perf_counter() - t0
    return out
