"""The open-scene runtime's parts without a simulator: the goal's track as the executor's target,
the models learned from scene demonstrations, the pose controller and the start gate's hook."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cogskills.execution import Detection, Executor, ExecutorConfig, Observation
from cogskills.tasks.scene import (
    DemoStanceModel,
    ExtentClassifier,
    SceneConfig,
    SceneRuntime,
    WaypointPath,
    pose_command,
)
from cogskills.validation import ValidationError

BOX = np.array([0.08, 0.16])
ROCK = np.array([0.30, 0.45])


def _recording_robot() -> tuple[object, list[np.ndarray]]:
    """A kinematic robot that keeps every vehicle set-point it was sent, and that list."""
    from cogskills.testing import KinematicRobot

    sent: list[np.ndarray] = []

    class Recording(KinematicRobot):
        def command_vehicle(self, velocity):
            sent.append(np.array(velocity, float))
            super().command_vehicle(velocity)

    return Recording(target=(0.6, 0.0, -0.4), vehicle=(0.0, 0.0, 0.0, 0.0)), sent


def _classifier() -> ExtentClassifier:
    return ExtentClassifier(
        {"box": tuple(np.log(BOX)), "vessel": tuple(np.log([0.15, 0.05]))}, {"box": (0.1, 0.1), "vessel": (0.1, 0.1)}
    )


def _obs(t: float, dets: tuple[Detection, ...]) -> Observation:
    z = np.zeros(6)
    ee = np.array([0.5, 0.0, -0.2, 0.0, 0.0, 0.0])
    return Observation(t, z, z, np.zeros(4), np.zeros(4), ee, z, detections=dets)


def _scan(t: float, rng: np.random.Generator) -> tuple[Detection, ...]:
    box = np.array([2.0, 1.0, -1.0, 0.0, 0.0, 0.3]) + np.r_[rng.normal(0, 0.01, 3), 0, 0, 0]
    rock = np.array([2.0, -1.0, -1.0, 0.0, 0.0, 1.0]) + np.r_[rng.normal(0, 0.01, 3), 0, 0, 0]
    # the detector lists its detections in any order
    pair = (Detection(t - 0.1, rock, ROCK), Detection(t - 0.1, box, BOX))
    return pair if rng.random() < 0.5 else pair[::-1]


def test_the_executor_sees_the_goal_tracks_detections_alone(rng):
    rt = SceneRuntime("box", _classifier().posterior, SceneConfig(survey_time=0.5))
    first = rt.observe(_obs(0.2, _scan(0.2, rng)))
    assert first.target_pose is None and first.detections == ()  # nothing confirmed yet
    for k in range(2, 8):
        shown = rt.observe(_obs(0.2 * k, _scan(0.2 * k, rng)))
    assert rt.surveyed(1.6)
    goal = rt.select()
    assert goal is not None and abs(goal.pos[1] - 1.0) < 0.05
    rt.lock(goal)
    shown = rt.observe(_obs(1.8, _scan(1.8, rng)))
    assert len(shown.detections) == 1 and shown.detections[0].extent is not None
    assert np.allclose(shown.detections[0].extent, BOX)
    assert np.array_equal(shown.target_pose, shown.detections[0].pose)
    assert shown.distance == pytest.approx(float(np.linalg.norm(shown.target_pose[:3] - [0.5, 0.0, -0.2])))
    kinds = {tuple(np.round(t["pos"][:2])): t["kind"] for t in rt.tracks_json()}
    assert kinds == {(2.0, 1.0): "box", (2.0, -1.0): "obstacle"}


def test_the_survey_looks_on_while_a_body_seen_late_may_still_be_confirmed(rng):
    # the first look is at 0.2 s; the rock comes into view at 1.6 s, before the survey's 1.5 s are up
    wall = np.array([3.0, 0.0, -1.0, 0.0, 0.0, 0.0])
    rt = SceneRuntime("box", _classifier().posterior, SceneConfig(survey_time=1.5, survey_settle=1.0))
    answers = {}
    for k in range(1, 12):
        t = round(0.2 * k, 6)
        dets = tuple(d for d in _scan(t, rng) if d.extent is BOX)
        if t >= 1.6:
            dets += (Detection(t - 0.1, wall + np.r_[rng.normal(0, 0.01, 3), 0, 0, 0], ROCK),)
        rt.observe(_obs(t, dets))
        answers[t] = rt.surveyed(t)
    # 1.7 s looked at 1.8 s: the rock's track is tentative until its third hit, at 2.0 s
    assert [answers[t] for t in (1.6, 1.8, 2.0, 2.2)] == [False, False, True, True]
    assert rt.surveyed(2.2) and len(rt.tracker.confirmed) == 2
    # a track that stays tentative holds the survey for survey_settle at most
    late = SceneRuntime("box", _classifier().posterior, SceneConfig(survey_time=0.5, survey_settle=0.6))
    for k in range(1, 6):
        late.observe(_obs(0.2 * k, tuple(d for d in _scan(0.2 * k, rng) if d.extent is BOX)))
    late.observe(_obs(1.0, (Detection(0.9, wall, ROCK),)))  # one glimpse: tentative
    assert any(not tr.confirmed for tr in late.tracker.tracks)
    # looked 0.8 s, then 1.0 s (< 0.5 + 0.6), then 1.1 s: held, held, then done whatever is left
    assert [late.surveyed(t) for t in (1.0, 1.2, 1.3)] == [False, False, True]
    with pytest.raises(ValidationError, match="survey_settle"):
        SceneConfig(survey_settle=-1.0)
    with pytest.raises(ValidationError, match="survey_settle"):
        SceneConfig(survey_time=2.0, survey_settle=2.5, search_after=4.0)


def test_an_unseen_goal_leaves_the_executor_without_a_target(rng):
    rt = SceneRuntime("box", _classifier().posterior, SceneConfig(survey_time=0.5))
    for k in range(1, 8):
        rt.observe(_obs(0.2 * k, _scan(0.2 * k, rng)))
    rt.lock(rt.select())
    rock_only = tuple(d for d in _scan(1.8, rng) if d.extent is ROCK)
    shown = rt.observe(_obs(1.8, rock_only))
    assert shown.target_pose is None and shown.detections == () and math.isnan(shown.distance)


def test_the_extent_classifier_reads_sizes_and_keeps_an_obstacle_class():
    c = _classifier()
    assert max(c.posterior({"extent": BOX}).items(), key=lambda kv: kv[1])[0] == "box"
    assert c.posterior({"extent": ROCK})["obstacle"] > 0.99
    flat = c.posterior({"extent": np.array([np.nan, 0.1])})
    assert set(flat) == {"box", "vessel", "obstacle"} and len(set(flat.values())) == 1


def test_a_stance_path_runs_through_its_waypoints():
    w = np.array([[0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 2.0, 0.0], [3.0, 0.0, 2.0, 0.0], [3.0, 0.0, 2.0, math.pi / 2]])
    p = WaypointPath(w[-1], w, turn=1.0)
    assert p.length == pytest.approx(1.0 + 3.0 + math.pi / 2)
    assert np.allclose(p.reference(0.0), w[0]) and np.allclose(p.reference(1.0), w[-1])
    assert np.allclose(p.reference(2.5 / p.length), [1.5, 0.0, 2.0, 0.0])


def test_the_stance_model_takes_the_nearer_end_and_mirrors_a_lateral_side():
    cells = {
        "pick-up/box/top": {
            "offset": [-1.2, 0.0],
            "dz": 0.8,
            "dyaw": 0.0,
            "rise": 0.5,
            "tip": [1.2, 0.0, -0.7],
            "sided": False,
        },
        "pick-up/box/lateral": {
            "offset": [-0.3, -1.0],
            "dz": 0.3,
            "dyaw": 0.5,
            "rise": 0.5,
            "tip": [1.0, 0.5, -0.5],
            "sided": True,
        },
    }
    m = DemoStanceModel(cells)
    goal = np.array([0.0, 0.0, -1.0, 0.0])
    path, side = m.path("pick-up", "box", "top", goal, start=np.array([3.0, 0.5, 0.5, 0.0]))
    # the box's far end faces away from the vehicle: the stance behind its near end, facing the box
    assert np.allclose(path.stance[:2], [1.2, 0.0]) and abs(abs(path.stance[3]) - math.pi) < 1e-9
    assert side == 1.0 and path.waypoints[1, 2] == pytest.approx(max(0.5, -0.2 + 0.5))
    lat, side = m.path("pick-up", "box", "lateral", goal, start=np.array([0.0, -3.0, 0.5, 0.0]))
    assert side in (1.0, -1.0)
    assert float(np.linalg.norm(lat.stance[:2] - [0.0, -3.0])) < 3.0
    np.testing.assert_allclose(m.tip_offset("pick-up", "box", "lateral", -1.0), [1.0, -0.5, -0.5])
    with pytest.raises(ValidationError, match="no stance learned"):
        m.path("push", "box", "front", goal, start=np.zeros(4), direction=(1.0, 0.0))


def test_the_pose_controller_works_in_the_body_frame_and_saturates():
    pose = np.array([0.0, 0.0, 0.0, 0.0, 0.0, math.pi / 2])  # heading +y
    v = pose_command(pose, np.array([0.0, 0.1, 0.0, math.pi / 2]), (1.0, 1.0, 1.0, 1.0), (1.0, 1.0, 1.0, 1.0))
    np.testing.assert_allclose(v, [0.1, 0.0, 0.0, 0.0], atol=1e-12)  # ahead of the bow: surge
    v = pose_command(pose, np.array([5.0, 0.0, -5.0, 0.0]), (1.0, 1.0, 1.0, 1.0), (0.2, 0.1, 0.15, 0.3))
    np.testing.assert_allclose(v, [0.0, -0.1, -0.15, -0.3], atol=1e-12)


def test_a_skill_that_decides_its_own_context_is_asked_at_the_start_gate():
    from cogskills import tasks
    from cogskills.execution import canonical_pick_demo
    from cogskills.labels import PHASES
    from cogskills.memory import SkillMemory
    from cogskills.skills import GMMSkill
    from cogskills.testing import KinematicRobot, pick_demo

    rng = np.random.default_rng(0)
    demos = [canonical_pick_demo(pick_demo(rng)) for _ in range(2)]
    cfg = ExecutorConfig(use_network=False)
    base = tasks.get("pick-up").build(cfg)

    class Deciding(type(base)):
        calls = 0

        def decide_context(self, ctx):
            type(self).calls += 1
            return None if type(self).calls < 4 else ("box", "top", {"top": 0.8, "front": 0.2})

    with SkillMemory("sqlite://") as memory:
        for phase in PHASES:
            parts = [d.phase_slice(phase) for d in demos]
            gmm = GMMSkill(2, inputs=("s",), outputs=("distance", "rel_x", "rel_y", "rel_z"), random_state=0)
            memory.store(gmm.fit(parts), ("pick-up", "box", "top", phase))
        robot = KinematicRobot(target=(0.6, 0.0, -0.4), vehicle=(0.0, 0.0, 0.0, 0.0))
        ex = Executor(robot, memory, action="pick-up", config=cfg, skill=Deciding(cfg))
        res = ex.run()
    assert Deciding.calls == 4, "asked every tick until it decided"
    assert res.completed, res.reason
    assert [a["requested"][:3] for a in res.answers] == [["pick-up", "box", "top"]] * 3
    summary = res.log.outcome["context"]
    assert summary["mode"] == "inferred" and summary["grasp_posterior"] == {"top": 0.8, "front": 0.2}


@pytest.mark.parametrize("given", [False, True], ids=["inferred", "given grasp"])
def test_a_grasp_the_skill_revises_in_the_approach_becomes_the_tasks(given):
    """A skill that decides its own context may revise the grasp in the approach
    (``Command.regrasp``): the memory is probed for the approach anew and the later phases ask
    for the revised cell; against a grasp the operator named the run ends, at zero set-points."""
    from cogskills import tasks
    from cogskills.execution import canonical_pick_demo
    from cogskills.labels import PHASES
    from cogskills.memory import SkillMemory
    from cogskills.skills import GMMSkill
    from cogskills.testing import pick_demo

    rng = np.random.default_rng(0)
    demos = [canonical_pick_demo(pick_demo(rng)) for _ in range(2)]
    cfg = ExecutorConfig(use_network=False)
    base = tasks.get("pick-up").build(cfg)

    class Revising(type(base)):
        revised = False

        def decide_context(self, ctx):
            return ("box", "top", {"top": 0.8, "front": 0.2})

        def command(self, phase, ctx, tp):
            cmd = super().command(phase, ctx, tp)
            if phase == "approach" and not self.revised and tp > 0.5:
                self.revised, cmd.regrasp = True, "front"
            return cmd

    with SkillMemory("sqlite://") as memory:
        for phase in PHASES:
            parts = [d.phase_slice(phase) for d in demos]
            gmm = GMMSkill(2, inputs=("s",), outputs=("distance", "rel_x", "rel_y", "rel_z"), random_state=0)
            for grasp in ("top", "front"):
                memory.store(gmm.fit(parts), ("pick-up", "box", grasp, phase))
        robot, sent = _recording_robot()
        named = {"object": "box", "grasp": "top"} if given else {}
        res = Executor(robot, memory, action="pick-up", config=cfg, skill=Revising(cfg), **named).run()
    changes = [e for e in res.log.events if e["event"] == "context change"]
    if given:
        assert not res.completed and "grasp revised" in res.reason, res.reason
        assert not changes and not np.any(sent[-1])
        return
    assert res.completed, res.reason
    asked = [(a["requested"][2:], a["trigger"]) for a in res.answers]
    assert asked == [
        (["top", "approach"], "phase"),
        (["front", "approach"], "grasp"),
        (["front", "reach"], "phase"),
        (["front", "manipulation"], "phase"),
    ]
    assert [(c["changed"], c["old"][2], c["new"][2]) for c in changes] == [(["grasp"], "top", "front")]


def test_a_track_classifier_names_the_kinds_from_each_tracks_history(rng):
    from cogskills.execution import TrackClassifier

    sizes = {"box": BOX, "stone": np.array([0.03, 0.07]), "vessel": np.array([0.15, 0.05]), "rock": ROCK}
    X, y = [], []
    for label, e in sizes.items():
        for _ in range(20):
            X.append(np.log(e * np.exp(rng.normal(0, 0.05, 2))))
            y.append(label)
    clf = TrackClassifier().fit(np.asarray(X), y)
    rt = SceneRuntime("box", clf, SceneConfig(survey_time=0.5))
    assert rt.belief is not None
    for k in range(1, 8):
        rt.observe(_obs(0.2 * k, _scan(0.2 * k, rng)))
    kinds = {tuple(np.round(t["pos"][:2])): t["kind"] for t in rt.tracks_json()}
    assert kinds == {(2.0, 1.0): "box", (2.0, -1.0): "obstacle"}
    goal = rt.select()
    assert goal is not None and abs(goal.pos[1] - 1.0) < 0.05


class _Unseen:
    """A robot whose target shows only once the skill has decided; before, nothing (or a decoy far off)."""

    def __init__(self, inner, decoy=None):
        self.inner, self.decoy, self.decided = inner, decoy, False

    def __getattr__(self, name):
        return getattr(self.inner, name)

    def _shown(self, obs):
        from dataclasses import replace

        if self.decided:
            return obs
        if self.decoy is None:
            return replace(obs, target_pose=None, detections=(), distance=float("nan"))
        pose = np.array([*self.decoy, 0.0, 0.0, 0.0])
        return replace(obs, target_pose=pose, detections=(), distance=float(np.linalg.norm(pose[:3])))

    def sense(self):
        return self._shown(self.inner.sense())

    def advance(self, duration):
        return self._shown(self.inner.advance(duration))


@pytest.mark.parametrize("given", [False, True], ids=["inferred", "given context"])
@pytest.mark.parametrize("decoy", [None, (6.0, 0.0, -0.4)], ids=["nothing in view", "another track first"])
def test_a_skill_that_decides_its_context_finds_its_target_in_the_gate(decoy, given):
    """The goal out of view for longer than ``target_lost_time`` (or another track shown first,
    beyond the workspace radius) does not end the run: the first detection is awaited after the
    gate, on a target filter started afresh on what the skill decided.  With the context given
    (the object and the grasp named) the skill still finds its target in the gate."""
    from cogskills import tasks
    from cogskills.execution import canonical_pick_demo
    from cogskills.labels import PHASES
    from cogskills.memory import SkillMemory
    from cogskills.skills import GMMSkill
    from cogskills.testing import KinematicRobot, pick_demo

    rng = np.random.default_rng(0)
    demos = [canonical_pick_demo(pick_demo(rng)) for _ in range(2)]
    cfg = ExecutorConfig(use_network=False)
    assert cfg.target_lost_time < 5.0
    base = tasks.get("pick-up").build(cfg)
    robot = _Unseen(KinematicRobot(target=(0.6, 0.0, -0.4), vehicle=(0.0, 0.0, 0.0, 0.0)), decoy)

    asked = []

    class Deciding(type(base)):
        def decide_context(self, ctx):
            asked.append((ctx.task.object, ctx.task.grasp))
            if ctx.obs.time < 5.0:  # searching: the goal is not in view yet
                return None
            robot.decided = True
            return ("box", "top", {"top": 1.0})

    with SkillMemory("sqlite://") as memory:
        for phase in PHASES:
            parts = [d.phase_slice(phase) for d in demos]
            gmm = GMMSkill(2, inputs=("s",), outputs=("distance", "rel_x", "rel_y", "rel_z"), random_state=0)
            memory.store(gmm.fit(parts), ("pick-up", "box", "top", phase))
        named = {"object": "box", "grasp": "top"} if given else {}
        res = Executor(robot, memory, action="pick-up", config=cfg, skill=Deciding(cfg), **named).run()
    assert res.completed, res.reason
    assert len(asked) > 10 and set(asked) == {("box", "top") if given else ("", "")}
    assert res.log.outcome["context"]["mode"] == ("given" if given else "inferred")


def test_the_gate_sends_the_skills_set_point_and_a_fault_there_ends_at_zero():
    """While the gate looks the vehicle gets the skill's gate set-point (saturated); when the gate
    gives up ("ambiguous context") the last set-point is zero, whatever the skill asked."""
    from cogskills import tasks
    from cogskills.memory import SkillMemory

    cfg = ExecutorConfig(use_network=False, look_time=2.0)
    base = tasks.get("pick-up").build(cfg)

    class Searching(type(base)):
        def decide_context(self, ctx):
            return None  # never decides

        def gate_velocity(self, ctx):
            return np.array([0.05, 0.0, 0.0, 5.0])  # a yaw rate past the executor's limit

    robot, sent = _recording_robot()
    with SkillMemory("sqlite://") as memory:
        res = Executor(robot, memory, action="pick-up", config=cfg, skill=Searching(cfg)).run()
    assert not res.completed and res.reason.startswith("ambiguous context"), res.reason
    moving = [v for v in sent if np.any(v)]
    assert len(moving) >= 10
    assert np.allclose(moving[0], [0.05, 0.0, 0.0, cfg.vehicle_speed_limit[3]])
    assert not np.any(sent[-1]), "the run ended with the search's set-point still sent"


def _box_at(t: float, x: float, rng: np.random.Generator) -> Detection:
    return Detection(t - 0.1, np.array([x, 1.0, -1.0, 0.0, 0.0, 0.3]) + np.r_[rng.normal(0, 0.01, 3), 0, 0, 0], BOX)


def _locked_box(rng: np.random.Generator, beside: Detection | None = None) -> tuple[SceneRuntime, int]:
    rt = SceneRuntime("box", _classifier().posterior, SceneConfig(survey_time=0.5))
    for k in range(1, 8):
        t = 0.2 * k
        rt.observe(_obs(t, (_box_at(t, 2.0, rng),) + (() if beside is None else (replace_stamp(beside, t),))))
    goal = rt.select()
    rt.lock(goal)
    return rt, int(goal.id)


def replace_stamp(det: Detection, t: float) -> Detection:
    return Detection(t - 0.1, det.pose, det.extent)


def test_a_goal_moved_while_hidden_hands_its_lock_to_the_track_that_continues_it(rng):
    rt, old = _locked_box(rng)
    # hidden 1.6-2.4 s (the arm over it), then seen 0.25 m on: outside the gate of a still object
    for k in range(8, 13):
        rt.observe(_obs(0.2 * k, ()))
    handed = {}
    for k in range(13, 22):
        t = round(0.2 * k, 6)
        shown = rt.observe(_obs(t, (_box_at(t, 2.25, rng),)))
        handed[t] = rt.locked != old
    new = rt.locked
    assert new != old and rt.tracker.get(old) is None  # the stale track is dropped, not left as a body
    # confirmed on its third hit (3.0 s), the locked track unseen since 1.3 s: handed over at once
    assert [handed[t] for t in (2.6, 2.8, 3.0, 3.2)] == [False, False, True, True]
    assert rt.relocks[-1]["reason"] == "moved" and rt.relocks[-1]["from"] == old
    assert rt.relocks[-1]["distance"] == pytest.approx(0.25, abs=0.04)
    assert shown.target_pose is not None and shown.target_pose[0] == pytest.approx(2.25, abs=0.05)
    rt.tracker._check()


def test_a_goal_hidden_briefly_keeps_its_lock_until_it_has_been_unseen_long_enough(rng):
    rt, old = _locked_box(rng)
    rt.observe(_obs(1.6, ()))  # one scan hidden, then 0.25 m on
    for k in range(9, 12):
        t = round(0.2 * k, 6)
        rt.observe(_obs(t, (_box_at(t, 2.25, rng),)))
    # the successor is confirmed at 2.2 s, the locked track unseen 0.9 s < successor_after
    assert rt.locked == old and len(rt.tracker.confirmed) == 2
    rt.observe(_obs(2.4, (_box_at(2.4, 2.25, rng),)))
    assert rt.locked != old  # 1.1 s unseen
    late = SceneRuntime("box", _classifier().posterior, SceneConfig(survey_time=0.5, successor_after=5.0))
    assert late.config.successor_after == 5.0
    with pytest.raises(ValidationError, match="successor_after"):
        SceneConfig(successor_after=0.0)
    with pytest.raises(ValidationError, match="successor_radius"):
        SceneConfig(successor_radius=-0.1)


def test_no_successor_farther_than_the_radius_nor_one_seen_before_the_goal_was_hidden(rng):
    # a rock 0.35 m beside the box, seen with it all along: it never continues the box
    rock = Detection(0.0, np.array([2.0, 1.35, -1.0, 0.0, 0.0, 1.0]), ROCK)
    rt, old = _locked_box(rng, beside=rock)
    for k in range(8, 30):
        t = round(0.2 * k, 6)
        far = (_box_at(t, 2.6, rng),) if k >= 13 else ()  # a body born 0.6 m on: past the radius
        rt.observe(_obs(t, (replace_stamp(rock, t),) + far))
    assert rt.locked == old and rt.relocks == []
    assert len(rt.tracker.confirmed) == 3


def test_a_body_of_another_kind_first_seen_beside_the_hidden_goal_does_not_take_its_lock(rng):
    rt, old = _locked_box(rng)
    # the box hidden from 1.6 s on; a rock 0.3 m beside it comes into view at 2.6 s (the vehicle came
    # round a wall): born after the box's newest hit and within the radius, but not a box
    for k in range(8, 30):
        t = round(0.2 * k, 6)
        shown = () if k < 13 else (Detection(t - 0.1, np.array([2.0, 1.3, -1.0, 0.0, 0.0, 1.0]), ROCK),)
        rt.observe(_obs(t, shown))
    rock = next(tr for tr in rt.tracker.confirmed if tr.id != old)
    assert max(rt.posterior(rock), key=rt.posterior(rock).get) != "box"
    assert float(np.linalg.norm(rock.pos[:2] - rt.tracker.get(old).pos[:2])) < rt.config.successor_radius
    assert rt.locked == old and rt.relocks == []


def test_a_lost_lock_passes_to_a_track_of_the_goals_kind_not_to_a_body_beside_it(rng):
    rt, old = _locked_box(rng, beside=Detection(0.0, np.array([2.0, 1.25, -1.0, 0.0, 0.0, 1.0]), ROCK))
    rock = next(tr for tr in rt.tracker.confirmed if tr.id != old)
    assert float(np.linalg.norm(rock.pos[:2] - rt.tracker.get(old).pos[:2])) < rt.config.relock_radius
    # the box unseen from 1.6 s on (the arm over it) until its track dies; the rock seen all along
    t = 1.6
    while rt.tracker.get(old) is not None:
        rt.observe(_obs(t, (Detection(t - 0.1, np.array([2.0, 1.25, -1.0, 0.0, 0.0, 1.0]), ROCK),)))
        t = round(t + 0.2, 6)
    assert rt.locked == old and rt.relocks == []  # the rock, nearest and within the radius, is no box
    # the box seen again 5 cm on: its new track takes the lock as the lost one's
    for _ in range(4):
        rt.observe(
            _obs(t, (_box_at(t, 2.05, rng), Detection(t - 0.1, np.array([2.0, 1.25, -1.0, 0.0, 0.0, 1.0]), ROCK)))
        )
        t = round(t + 0.2, 6)
    assert rt.locked not in (old, int(rock.id)) and rt.relocks[-1]["reason"] == "lost"
    assert rt.goal() is not None and float(rt.goal().pos[0]) == pytest.approx(2.05, abs=0.05)
    rt.tracker._check()


def test_the_tracker_drops_a_track_and_every_mention_of_it(rng):
    rt, old = _locked_box(rng, beside=Detection(0.0, np.array([2.0, -1.0, -1.0, 0.0, 0.0, 1.0]), ROCK))
    tracker = rt.tracker
    other = next(tr for tr in tracker.tracks if tr.id != old)
    assert old in other._apart
    dropped = tracker.drop(old)
    assert dropped.id == old and tracker.get(old) is None and old not in other._apart
    tracker._check()
    with pytest.raises(ValidationError, match="no live track 999"):
        tracker.drop(999)


def test_the_transit_tuck_is_moved_out_to_where_the_folded_elbow_can_hold_the_tip():
    from cogskills.tasks.scene import VehicleGeometry
    from cogskills.tasks.scene.skill import _reachable_shift

    g = VehicleGeometry()
    pose = np.array([1.0, 2.0, 0.5, 0.0, 0.0, math.pi / 2])  # heading +y: the vehicle's x is world +y
    # a top grasp's descent pose (1.245 m ahead) lifted to the slew axis' height: 0.345 m from the
    # slew axis, 0.245 m from the elevation joint, short of the elbow's 0.56 m
    want = pose[:3] + np.array([0.0, 1.245, g.slew_axis[2]])
    out = _reachable_shift(pose, want)
    assert out[0] == pytest.approx(0.0, abs=1e-12) and out[1] > 0.0  # outwards along the arm
    shoulder = pose[:3] + np.array([0.0, g.slew_axis[0] + g.shoulder, g.slew_axis[2]])
    assert float(np.linalg.norm(want + np.r_[out, 0.0] - shoulder)) == pytest.approx(g.min_reach)
    # a tip the arm reaches (the front grasp's descent pose) is left where it is
    front = pose[:3] + np.array([0.0, 1.618, -0.166])
    np.testing.assert_array_equal(_reachable_shift(pose, front), np.zeros(2))
    with pytest.raises(ValidationError, match="min_reach"):
        VehicleGeometry(min_reach=-1.0)


def test_a_grasp_point_beyond_the_arms_reach_moves_the_vehicle_to_where_the_bent_arm_holds_it():
    from cogskills.tasks.scene import VehicleGeometry
    from cogskills.tasks.scene.skill import _reach_shift
    from scenarios.pick import _L1, _L2, _SLEW_AXIS, arm_tip

    g = VehicleGeometry()
    # the robot's geometry is the arm's: slew axis, elevation joint, and a stretch short of straight
    np.testing.assert_allclose(g.slew_axis, _SLEW_AXIS)
    assert g.max_reach < _L1 + _L2
    shoulder_v = np.array([g.slew_axis[0] + g.shoulder, 0.0, g.slew_axis[2]])
    front = arm_tip(0.0, -0.25, -0.45)  # the teacher's side grasp: within a centimetre of the stretch
    assert _L1 + _L2 - 0.01 < float(np.linalg.norm(front - shoulder_v)) <= _L1 + _L2
    pose = np.array([1.0, 2.0, 0.5, 0.0, 0.0, math.pi / 2])  # heading +y: the vehicle's x is world +y
    rot = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    # the learned stance 5 cm too far back and 2 cm high: the point lies beyond the stretch
    point = pose[:3] + rot @ (front + np.array([0.05, 0.0, -0.02]))
    out = _reach_shift(pose, point, cap=0.2)
    assert out[0] == pytest.approx(0.0, abs=1e-12) and out[1] > 0.0  # forwards, along the arm
    moved = pose[:3] + np.r_[out, 0.0]
    assert float(np.linalg.norm(point - (moved + rot @ shoulder_v))) == pytest.approx(g.max_reach)
    # the bent arm reaches it there: the law of cosines gives the elbow short of straight
    d = g.max_reach
    elbow = math.pi - math.acos((_L1**2 + _L2**2 - d**2) / (2 * _L1 * _L2))
    assert 0.2 < elbow < 0.5
    # the cap bounds the move; a point within reach (a top grasp's) leaves the vehicle where it is
    np.testing.assert_allclose(np.linalg.norm(_reach_shift(pose, point, cap=0.01)), 0.01)
    top = pose[:3] + rot @ arm_tip(0.0, -0.2, -math.pi / 2)
    np.testing.assert_array_equal(_reach_shift(pose, top, cap=0.2), np.zeros(2))
    with pytest.raises(ValidationError, match="max_reach"):
        VehicleGeometry(max_reach=0.5)


def test_the_transit_tuck_is_not_moved_out_once_its_lift_is_gone():
    from cogskills.tasks.scene import VehicleGeometry
    from cogskills.tasks.scene.skill import _reachable_shift, _tuck_shift

    g = VehicleGeometry()
    pose = np.array([1.0, 2.0, 0.5, 0.0, 0.0, math.pi / 2])
    # a top grasp's descent pose, 1.245 m ahead and 0.2 m under the slew axis: nearer the elevation
    # joint than the elbow's limit, where the arm holds it all the same (the reach starts there)
    want = pose[:3] + np.array([0.0, 1.245, g.slew_axis[2] - 0.2])
    assert float(np.linalg.norm(_reachable_shift(pose, want))) > 0.0
    np.testing.assert_allclose(_tuck_shift(pose, want, 0.0), np.zeros(2), atol=1e-12)
    # lifted to the slew axis: out along the arm by what the lift adds, less than the lifted tip's
    full = _reachable_shift(pose, want + np.array([0.0, 0.0, 0.2]))
    out = _tuck_shift(pose, want, 0.2)
    assert out[0] == pytest.approx(0.0, abs=1e-12) and 0.0 < out[1] < full[1]
    # the shift grows with the lift, never inwards
    lifts = np.linspace(0.0, 0.2, 9)
    shifts = [_tuck_shift(pose, want, float(h))[1] for h in lifts]
    assert all(b >= a - 1e-12 for a, b in zip(shifts, shifts[1:], strict=False))
