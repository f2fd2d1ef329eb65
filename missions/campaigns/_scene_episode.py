"""One open-scene episode: the robot surveys, decides, flies to its stance and picks or pushes.

The executor is handed a :class:`~cogskills.tasks.scene.SceneRobot` of the world's
robot (through :func:`~cogskills.execution.robot_view`: the Robot protocol and
its declared capabilities) and the :class:`~cogskills.tasks.scene.SceneSkill`;
the robot knows the mission (the action, the object's kind, a push's direction)
and its memory: the pick task's leaves fitted on the arm's part of the scene
demonstrations and the scene models beside them (:func:`scene_models_path`).
The grasp decision reads the memory's outcome record of the mission's
(action, object) as it stands at the episode's start; an episode records no
outcome itself, so a campaign's episodes stay independent and reproducible
(whatever order they run in).

The world's truth goes into the result only: the teacher's grasp
(``scene.teacher_decision()``), whether the acted track was the goal
(``target_right``: its estimate within :data:`~scenarios.expert_scene.ASSOCIATION_RADIUS`
of the goal's true centre at the start of the reach, both in the robot's navigation
frame) and the true kind of every track the survey classified (``track_classes``:
``[true kind or "obstacle" or "none", predicted]``).

A spec's ``"engine"`` (``"pybullet"`` by default, or ``"mujoco"``) builds the scene on that
physics engine; it is a setting of the world, not in the robot's meta.
"""

from __future__ import annotations

import math
from collections.abc import Collection, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

import scenarios
from cogskills.data import Demonstration
from cogskills.execution import Executor, ExecutorConfig, Robot, robot_view
from cogskills.geometry import rot_z, wrap_angle
from cogskills.tasks.scene import (
    SceneConfig,
    SceneModels,
    SceneRobot,
    SceneRuntime,
    SceneSkill,
    SceneView,
    arm_part,
    fit_scene_runtime_models,
)
from cogskills.tasks.scene._footprints import point_segment
from cogskills.validation import ValidationError
from scenarios._scene_layout import draw_layout
from scenarios.expert_scene import ASSOCIATION_RADIUS
from scenarios.pick_scene import scene_scenario
from scenarios.scene_record import SceneRecorder

__all__ = [
    "SCENE_PHASE_LIMITS",
    "build_scene_memory",
    "record_scene_outcomes",
    "scene_episode",
    "scene_executor_config",
    "scene_models_path",
    "scene_specs",
    "scene_stem",
    "scene_views",
]

#: phase time limits of a scene run, s: the approach holds the flight (its clock restarts at
#: the stance) as well as the arm's approach
SCENE_PHASE_LIMITS = {"approach": 90.0, "reach": 45.0, "manipulation": 45.0}


#: the actions of the open scenes (pick up or push the named object)
SCENE_ACTIONS = ("pick-up", "push")


def scene_specs(
    seeds: Sequence[int],
    actions: Sequence[str] = SCENE_ACTIONS,
    *,
    context: str = "inferred",
    level: str = "none",
    objects: int | None = None,
) -> list[dict[str, Any]]:
    """Open-scene episodes: one scene per seed and action, its world seed the seed itself.

    ``context``: ``"inferred"`` (the robot is told the mission alone: it finds the goal's
    track and decides the grasp) or ``"given"`` (the ablation: the operator names the
    object and the teacher's grasp; the robot still finds the track).  ``objects``: the
    number of objects per scene (seeded when None).
    """
    if context not in ("inferred", "given"):
        raise ValidationError(f"context must be 'inferred' or 'given', got {context!r}")
    bad = [a for a in actions if a not in SCENE_ACTIONS]
    if bad:
        raise ValidationError(f"scene actions are {', '.join(SCENE_ACTIONS)}; got {bad}")
    out = []
    for a in actions:
        for s in seeds:
            spec: dict[str, Any] = {
                "task": "scene",
                "action": a,
                "seed": int(s),
                "world_seed": int(s),
                "level": level,
                "context": context,
            }
            if objects is not None:
                spec["objects"] = int(objects)
            out.append(spec)
    return out


def record_scene_outcomes(url: str, results: Sequence[Mapping[str, Any]], *, source: str) -> int:
    """Store each open-scene episode's outcome in the memory's outcome record; returns how many.

    The verdict is the robot's own (``completed``: its chain ran to the end without an
    abort), never the world's success; an episode that ended in an error (not the
    robot's doing) or before a grasp was decided records nothing.  One transaction per
    episode, each validated before it is written (:meth:`~cogskills.memory.SkillMemory.record_outcome`).

    Parameters
    ----------
    url : str
        The memory's URL (opened for writing).
    results : sequence of mapping
        Episode results of task ``"scene"`` (:func:`~missions.campaigns.run_episodes`).
    source : str
        Where the outcomes come from, stored with each (``"run scene"``, ``"practice"``).
    """
    from cogskills.memory import SkillMemory

    n = 0
    with SkillMemory(url, create=False) as memory:
        for r in results:
            grasp = r.get("decided_grasp")
            if r.get("error") or not grasp:
                continue
            memory.record_outcome(
                str(r["action"]),
                str(r["goal_object"]),
                str(grasp),
                bool(r["completed"]),
                reason=str(r.get("reason") or ""),
                source=source,
            )
            n += 1
    return n


def scene_models_path(db_url: str) -> Path:
    """Where the scene models of the memory at ``db_url`` (a ``sqlite:///`` file) are kept."""
    prefix = "sqlite:///"
    if not db_url.startswith(prefix) or db_url == prefix:
        raise ValidationError(f"the scene models live beside a SQLite memory file; got {db_url!r}")
    return Path(db_url[len(prefix) :]).with_suffix(".scene.json")


def scene_views(demos: Sequence[Demonstration]) -> list[SceneView | None]:
    """Each scene demonstration's scene as its robot would see it at the start (the grasp
    decision's training input): every body of the demonstration's true layout at its centre,
    heading and extent (height, longer side), mapped into the demonstration's navigation frame
    by the rigid map of the vehicle's true start onto its first navigation estimate.  None for
    a demonstration of another source."""
    out: list[SceneView | None] = []
    for d in demos:
        if d.source != "expert_scene":
            out.append(None)
            continue
        lay = draw_layout(int(d.meta["seed"]), objects=int(d.meta["objects"]), action=d.action)
        start, nav = np.asarray(lay.start_pose, float), np.asarray(d.features["vehicle"], float)[0]
        dyaw = float(wrap_angle(float(nav[3] - start[3])))
        r = rot_z(dyaw)

        def pose(xy: Any, z: float, yaw: float) -> np.ndarray:
            p = nav[:3] + r @ (np.array([xy[0], xy[1], z]) - start[:3])  # noqa: B023 - used at once
            out: np.ndarray = np.r_[p, wrap_angle(yaw + dyaw)]  # noqa: B023
            return out

        goal, others = None, []
        for k, o in enumerate(lay.objects):
            sx, sy, sz = o.spec.size
            item = (pose(o.xy, lay.seabed_z + sz / 2, o.yaw), np.array([sz, max(sx, sy)]))
            if k == lay.goal:
                goal = item
            else:
                others.append(item)
        for ob in lay.obstacles:
            sx, sy, sz = ob.spec.size
            others.append((pose(ob.xy, lay.seabed_z + sz / 2, ob.yaw), np.array([sz, max(sx, sy)])))
        direction = None if lay.mission.direction is None else (r[:2, :2] @ np.asarray(lay.mission.direction, float))
        if goal is None:  # pragma: no cover - a layout always has its goal
            out.append(None)
            continue
        out.append(SceneView(goal[0], goal[1], tuple(others), nav.copy(), direction))
    return out


def build_scene_memory(
    db_url: str,
    demos: Sequence[Demonstration],
    *,
    random_state: int = 0,
    track_seeds: Sequence[int] = (),
    track_duration: float | None = 8.0,
    leave_out: Collection[tuple[str, str, str]] = (),
    models: SceneModels | None = None,
    engine: str = "pybullet",
) -> SceneModels:
    """A memory for open scenes at ``db_url`` (a new SQLite file) from scene demonstrations.

    The arm's part of each demonstration whose flight ended at its stance
    (:func:`~cogskills.tasks.scene.arm_part`) is registered and the trainers fit the pick
    task's leaves on it; the scene models (:func:`~cogskills.tasks.scene.fit_scene_runtime_models`,
    on the whole demonstrations) are saved at :func:`scene_models_path`; with ``track_seeds``
    (development scenes) the tracks' kind classifier is fitted on their labelled track
    recordings (``scenarios._scene_tracks.fit_track_classifier``, the first ``track_duration``
    seconds of each teacher's flight: the range the survey sees; those scenes built on
    ``engine``), else the kinds come from the demonstrations' goal extents alone.  Returns them.

    ``leave_out`` names (action, object, grasp) cells whose arm parts are not registered:
    the memory holds no leaf of them and answers them by its fallback, while the scene
    models (the grasp decision, the flight to the stance) still know them, so a scene
    the robot decides into such a cell runs the arm on another cell's leaves.  ``models``:
    scene models fitted already (on the same demonstrations), saved instead of fitted anew
    (``track_seeds`` then unused).
    """
    import trainers
    from cogskills.memory import SkillMemory

    path = scene_models_path(db_url)
    empty = {tuple(str(v) for v in c) for c in leave_out}
    if any(len(c) != 3 for c in empty):
        raise ValidationError(f"leave_out holds (action, object, grasp) cells; got {sorted(empty)}")
    if models is None:
        kinds = None
        if track_seeds:
            from scenarios._scene_tracks import fit_track_classifier

            options = {"duration": track_duration, "engine": engine}
            kinds = fit_track_classifier([int(v) for v in track_seeds], record_options=options)
        models = fit_scene_runtime_models(demos, scene_views(demos), kinds)
    parts = [
        arm_part(d)
        for d in demos
        if d.source == "expert_scene"
        and d.meta.get("flight_end") is not None
        and (d.action, d.object, d.grasp) not in empty
    ]
    if not parts:
        raise ValidationError("no scene demonstration reached its stance; record more scenes")
    with SkillMemory(db_url) as m:
        m.register(parts)
        trainers.train(m, random_state=random_state)
    models.save(str(path))
    return models


def scene_executor_config() -> ExecutorConfig:
    """The executor's settings in an open scene: the pick task's tick, no interpretation
    network (the survey's classifier names the tracks), the flight's phase limits, and a
    start gate that looks as long as a survey and its search may take (the search gives up
    itself, "goal not found")."""
    return ExecutorConfig(
        dt=0.05, use_network=False, phase_time_limit=dict(SCENE_PHASE_LIMITS), look_time=SceneConfig().gate_time
    )


def scene_stem(spec: Mapping[str, Any]) -> str:
    """File stem of a scene episode's run log."""
    ctx = "" if spec.get("context", "inferred") == "inferred" else f"_{spec['context']}"
    ctx += "" if spec.get("engine", "pybullet") == "pybullet" else f"_{spec['engine']}"
    return f"scene_{spec['action']}{ctx}_{spec.get('level', 'none')}_s{spec['seed']}_w{spec['world_seed']}"


class _Scorer:
    """The world's truth after every step (the scorer's; the robot never reads it)."""

    def __init__(self, robot: Robot, scene: Any) -> None:
        self._robot, self._scene = robot, scene
        self.times: list[float] = []
        self.true: list[np.ndarray] = []
        self.nav: list[np.ndarray] = []
        self.goal: list[np.ndarray] = []

    def _note(self, obs: Any) -> Any:
        self.times.append(float(obs.time))
        self.true.append(np.asarray(self._scene.robot.true_pose(), float))
        self.nav.append(np.asarray(obs.vehicle_pose, float))
        self.goal.append(np.asarray(self._scene.goal_pose_true()[0], float))
        return obs

    def to_nav(self, t: float, p: np.ndarray) -> np.ndarray:
        """A true point (3,) in the robot's navigation frame at time ``t`` (the teacher's map)."""
        k = int(np.argmin(np.abs(np.asarray(self.times) - t)))
        tr, nv = self.true[k], self.nav[k]
        out: np.ndarray = nv[:3] + rot_z(float(wrap_angle(float(nv[5] - tr[5])))) @ (np.asarray(p, float) - tr[:3])
        return out

    def goal_at(self, t: float) -> np.ndarray:
        k = int(np.argmin(np.abs(np.asarray(self.times) - t)))
        return self.goal[k]

    def sense(self) -> Any:
        return self._note(self._robot.sense())

    def advance(self, duration: float) -> Any:
        return self._note(self._robot.advance(duration))

    def reset(self, seed: int | None = None) -> Any:
        return self._note(self._robot.reset(seed))

    def __getattr__(self, name: str) -> Any:
        return getattr(self._robot, name)


def _bodies_nav(scene: Any, scorer: _Scorer, t: float) -> list[tuple[str, np.ndarray]]:
    """Every true body's (kind, horizontal centre (2,)) in the navigation frame at ``t``."""
    lay, z = scene.layout, scene.layout.seabed_z
    out = [(o.kind, scorer.to_nav(t, np.array([o.xy[0], o.xy[1], z]))[:2]) for o in lay.objects]
    out += [("obstacle", scorer.to_nav(t, np.array([ob.xy[0], ob.xy[1], z]))[:2]) for ob in lay.obstacles]
    return out


def _track_classes(scene: Any, scorer: _Scorer, survey: Mapping[str, Any] | None) -> list[list[str]]:
    """``[true kind, predicted]`` per classified track: the nearest true body within the
    association radius (an obstacle's centre within its half-length), else ``"none"``."""
    if survey is None:
        return []
    bodies = _bodies_nav(scene, scorer, float(survey["t"]))
    reach = [ASSOCIATION_RADIUS] * len(scene.layout.objects)
    reach += [max(ASSOCIATION_RADIUS, 0.5 * float(max(ob.spec.size[:2]))) for ob in scene.layout.obstacles]
    pairs = []
    for tr in survey["tracks"]:
        p = np.asarray(tr["pos"][:2], float)
        dist = [float(np.linalg.norm(p - b)) for _, b in bodies]
        k = int(np.argmin(dist)) if dist else -1
        truth = bodies[k][0] if k >= 0 and dist[k] <= reach[k] else "none"
        pairs.append([truth, str(tr["kind"])])
    return pairs


def _target_right(scene: Any, scorer: _Scorer, event: Mapping[str, Any] | None) -> bool | None:
    """Whether the track at ``event["pos"]`` is the goal's: within ``ASSOCIATION_RADIUS`` of the
    goal's true centre and no nearer to another body (another object's centre, an obstacle's
    footprint along its length), all in the navigation frame at ``event["t"]``.  A wall's track
    beside a goal can lie within the radius of it (development scene 1024: 0.3 m in the navigation
    frame); None without an event."""
    if event is None or event.get("pos") is None:
        return None
    t = float(event["t"])
    p = np.asarray([float(v) for v in event["pos"][:2]])
    d = float(np.linalg.norm(scorer.to_nav(t, scorer.goal_at(t))[:2] - p))
    if d > ASSOCIATION_RADIUS:
        return False
    lay, z = scene.layout, scene.layout.seabed_z
    others = [
        float(np.linalg.norm(scorer.to_nav(t, np.array([*o.xy, z]))[:2] - p))
        for o in lay.objects
        if o is not lay.goal_object
    ]
    for ob in lay.obstacles:
        half = 0.5 * float(ob.spec.size[0]) * np.array([math.cos(ob.yaw), math.sin(ob.yaw), 0.0])
        a, b = (scorer.to_nav(t, np.array([*ob.xy, z]) + sgn * half)[:2] for sgn in (-1.0, 1.0))
        others.append(point_segment(p, a, b))
    return all(d <= o for o in others)


def _fallback_used(res: Any) -> bool:
    """The memory answered another (action, object, grasp) than decided for a phase the arm ran
    (a phase's leaf standing in for another phase of the same cell is not a fallback of the
    decision; an approach the flight made is not run by the arm)."""
    skipped = _event(res.log, "approach by the flight") is not None
    return any(
        set(a.get("differs", ())) - {"phase"}
        for a in res.answers
        if not (skipped and a.get("requested", [None] * 4)[3] == "approach")
    )


def _event(log: Any, name: str) -> dict[str, Any] | None:
    return next((e for e in log.events if e["event"] == name), None)


def scene_episode(
    spec: Mapping[str, Any], memory: Any, models: SceneModels, hooks: Any, log_dir: Path | None
) -> dict[str, Any]:
    """Run one open-scene episode (see the module docstring); its JSON-able result."""
    from ._episodes import _outcome, robot_meta  # the campaign's shared result format

    action = str(spec["action"])
    name = scene_scenario(action)
    engine = str(spec.get("engine", "pybullet"))  # a setting of the world, never told to the robot
    scene = scenarios.load(
        name,
        seed=int(spec["world_seed"]),
        engine=engine,
        objects=spec.get("objects"),
        current=str(spec.get("level", "none")),
    )
    try:
        if hooks.perturb is not None:
            hooks.perturb(scene)
        mission, teacher = scene.mission, scene.teacher_decision()
        given = spec.get("context", "inferred") == "given"
        cfg = scene_executor_config()
        runtime = SceneRuntime(mission.object, models.kinds(), SceneConfig())
        scorer = _Scorer(robot_view(scene.robot), scene)
        view = SceneRobot(hooks.watch(scorer), runtime)
        # the outcome record as it stands at the start; the episode writes none (independent episodes)
        record = {(action, mission.object): memory.outcomes(action, mission.object)}
        skill = SceneSkill(cfg, runtime, models, direction=mission.direction, outcomes=record)
        meta = {**robot_meta({**dict(spec), "task": "pick"}), "mission": mission.object}
        if mission.direction is not None:
            meta["direction"] = [float(v) for v in mission.direction]
        ex = Executor(
            view,
            memory,
            action=action,
            object=mission.object if given else None,
            grasp=(teacher.chosen if given else None),
            config=cfg,
            meta=meta,
            skill=skill,
        )
        # the world's record, beside the log (it reads PyBullet's shapes: PyBullet scenes only)
        recorder = None if log_dir is None or engine != "pybullet" else SceneRecorder(scene.robot)
        res = ex.run(max_time=scene.time_limit)
        status = scene.status()
        dec = skill.decision or {}
        acted = _event(res.log, "acted track")
        decided = _event(res.log, "scene decision")
        return _outcome(
            {**dict(spec), "task": "scene"},
            res,
            bool(status["success"]),
            log_dir,
            recorder,
            failure=status["failure"],
            wrong_object=status["wrong_object"],
            obstacle_contact=bool(status["obstacle_contact"]),
            objects=len(scene.layout.objects),
            goal_object=mission.object,
            decided_grasp=dec.get("grasp"),
            grasp_revised_from=dec.get("revised_from"),
            grasp_posterior=dec.get("posterior"),
            teacher_grasp=teacher.chosen,
            teacher_admissible=list(teacher.admissible),
            target_right=_target_right(scene, scorer, acted),
            target_right_at_decision=_target_right(
                scene, scorer, None if decided is None else {"t": decided["t"], "pos": decided.get("track_pos")}
            ),
            fallback_used=_fallback_used(res),
            relocks=len(runtime.relocks),
            track_classes=_track_classes(scene, scorer, _event(res.log, "scene survey")),
            context_mode=ex.context_mode,
            stance_reached=_event(res.log, "stance reached") is not None,
            lift=float(status["lift"]),
            pushed=float(status["pushed"]),
            time_limit=scene.time_limit,
        )
    finally:
        scene.close()
