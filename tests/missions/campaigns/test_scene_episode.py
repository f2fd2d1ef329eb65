"""One open scene end to end: survey, decision, flight to the learned stance, the pick skill.

The memory is fitted from four scene demonstrations of development seeds 600-603
(one object each) and kept for the module.  The robot runs behind a proxy that lets
through the Robot protocol alone (its documented capabilities included): whatever
the executor or the scene skill reached for past it would fail the test.  Its run
log header holds what the robot may know (the mission), never the world's seeds or
labels; the truth-side figures (the teacher's grasp, whether the acted track was the
goal, the tracks' true kinds) are in the result only.
"""

from __future__ import annotations

import json

import pytest

from cogskills.execution import RunLog
from cogskills.validation import ValidationError
from tests._robot_proxy import PROTOCOL, ProtocolOnly

KEYS = {
    "success",
    "reason",
    "failure",
    "wrong_object",
    "objects",
    "action",
    "goal_object",
    "decided_grasp",
    "grasp_posterior",
    "teacher_grasp",
    "target_right",
    "fallback_used",
    "track_classes",
    "context_mode",
    "stance_reached",
}


@pytest.fixture(scope="module")
def scene_demos():
    from scenarios.expert_scene import record_scene

    return record_scene("pick-up", 4, seed=600, objects=1)  # boxes taken from above (the teacher's rule)


@pytest.fixture(scope="module")
def scene_memory(scene_demos, tmp_path_factory):
    from missions.campaigns import build_scene_memory

    url = f"sqlite:///{tmp_path_factory.mktemp('scene') / 'scene.db'}"
    build_scene_memory(url, scene_demos)
    return url


def test_a_left_out_cell_leaves_the_memory_without_its_arm_parts(scene_demos, scene_memory, tmp_path):
    from cogskills.tasks.scene import SceneModels
    from missions.campaigns import build_scene_memory, scene_models_path

    models = SceneModels.load(str(scene_models_path(scene_memory)))
    cells = {(d.action, d.object, d.grasp) for d in scene_demos if d.meta.get("flight_end") is not None}
    assert cells == {("pick-up", "box", "top")}
    with pytest.raises(ValidationError, match="reached its stance"):  # nothing left once the cell is out
        build_scene_memory(f"sqlite:///{tmp_path / 'a.db'}", scene_demos, leave_out=cells, models=models)
    url = f"sqlite:///{tmp_path / 'b.db'}"
    build_scene_memory(url, scene_demos, leave_out=[("pick-up", "vessel", "front")], models=models)
    saved = json.loads(scene_models_path(url).read_text())
    assert saved == json.loads(scene_models_path(scene_memory).read_text())  # the models as given, not refitted
    with pytest.raises(ValidationError, match="leave_out"):
        build_scene_memory(f"sqlite:///{tmp_path / 'c.db'}", scene_demos, leave_out=[("pick-up", "box")], models=models)


@pytest.fixture(scope="module")
def scene_run(scene_memory, tmp_path_factory):
    from missions.campaigns import run_episode

    logs = tmp_path_factory.mktemp("scene-logs")
    spec = {"task": "scene", "action": "pick-up", "seed": 7, "world_seed": 601, "objects": 1, "context": "inferred"}
    proxies = []

    def watch(robot):
        proxies.append(ProtocolOnly(robot))
        return proxies[-1]

    res = run_episode(spec, scene_memory, log_dir=str(logs), watch=watch)
    return spec, res, proxies[0], logs


def test_an_open_scene_runs_to_its_reach_with_the_outcome_keys(scene_run):
    spec, res, _, _ = scene_run
    assert not res.get("error"), res["reason"]
    assert KEYS <= set(res), KEYS - set(res)
    assert res["stance_reached"], res["reason"]
    assert res["phase_times"]["reach"] > 0, res["reason"]
    assert res["goal_object"] == "box" and res["objects"] == 1
    assert res["decided_grasp"] in res["grasp_posterior"]
    assert res["context_mode"] == "inferred"
    # the track acted on is the goal's (truth side: within the association radius at the reach)
    assert res["target_right"] is True
    assert ["box", "box"] in res["track_classes"]


def test_the_robot_used_the_protocol_alone_and_its_header_holds_no_truth(scene_run):
    from missions.campaigns import ROBOT_KNOWS, episode_stem

    spec, res, proxy, logs = scene_run
    assert proxy.refused == [], f"the robot reached past the Robot protocol: {proxy.refused}"
    assert {"sense", "advance", "command_vehicle", "command_end_effector"} <= proxy.used <= PROTOCOL
    log = RunLog.load(logs / episode_stem(spec))
    truth = set(spec) - set(ROBOT_KNOWS)
    assert truth >= {"world_seed", "seed", "objects"}
    assert not truth & set(log.meta), f"the header holds {truth & set(log.meta)}"
    assert log.meta["mission"] == "box" and log.meta["grasp"] is None and log.meta["object"] is None
    events = [e["event"] for e in log.events]
    assert events.index("scene survey") < events.index("scene decision") < events.index("stance")
    assert events.index("stance") < events.index("stance reached") < events.index("acted track")


def test_the_episode_wrote_no_outcome(scene_run, scene_memory):
    from cogskills.memory import SkillMemory

    assert not scene_run[1].get("error")
    with SkillMemory(scene_memory, readonly=True) as mem:
        assert mem.outcome_cells() == {} and mem.stats()["outcomes"] == 0


def test_the_skill_is_given_the_outcome_record_read_at_the_episode_s_start(scene_memory, tmp_path, monkeypatch):
    import shutil

    from cogskills.memory import SkillMemory
    from missions.campaigns import _scene_episode, run_episode, scene_models_path

    url = f"sqlite:///{tmp_path / 'rec.db'}"
    shutil.copy(scene_memory.removeprefix("sqlite:///"), tmp_path / "rec.db")
    shutil.copy(scene_models_path(scene_memory), scene_models_path(url))
    with SkillMemory(url) as mem:
        for ok in (True, False, False):
            mem.record_outcome("pick-up", "box", "top", ok, reason="done" if ok else "object lost")
        mem.record_outcome("pick-up", "stone", "front", True)
        before = mem.db.dump()
    given: list[object] = []

    def stop(*args, **kw):  # the skill as built, and the episode stopped before it runs
        given.append(kw.get("outcomes"))
        raise RuntimeError("stopped once the skill was built")

    monkeypatch.setattr(_scene_episode, "SceneSkill", stop)
    spec = {"task": "scene", "action": "pick-up", "seed": 7, "world_seed": 601, "objects": 1, "context": "inferred"}
    res = run_episode(spec, url)
    assert "stopped once the skill was built" in res["error"]
    assert given == [{("pick-up", "box"): {"top": (1, 2)}}]
    with SkillMemory(url, readonly=True) as mem:
        assert mem.db.dump() == before


def test_target_right_is_the_goal_within_the_radius_and_no_other_body_nearer():
    from types import SimpleNamespace

    import numpy as np

    from missions.campaigns._scene_episode import _target_right

    goal = SimpleNamespace(kind="vessel", xy=(0.0, 0.0))
    box = SimpleNamespace(kind="box", xy=(2.0, 0.0))
    # a wall 1 m long, its footprint 0.35 m from the vessel's centre (along y), heading along x
    wall = SimpleNamespace(xy=(0.0, 0.35), yaw=0.0, spec=SimpleNamespace(size=(1.0, 0.12, 0.9)))
    scene = SimpleNamespace(
        layout=SimpleNamespace(objects=(goal, box), goal_object=goal, obstacles=(wall,), seabed_z=-0.4)
    )
    scorer = SimpleNamespace(to_nav=lambda t, p: np.asarray(p, float), goal_at=lambda t: np.array([0.0, 0.0, -0.3]))
    ev = lambda x, y: {"t": 1.0, "pos": [x, y, 0.0]}  # noqa: E731
    assert _target_right(scene, scorer, ev(0.05, 0.02)) is True
    # within 0.3 m of the goal (0.27 m), but nearer the wall's footprint (0.1 m)
    assert _target_right(scene, scorer, ev(0.1, 0.25)) is False
    # the same point with the wall turned across, its centre 0.6 m off and its nearest end 0.14 m: still nearer the wall
    across = SimpleNamespace(xy=(0.0, 0.35 + 0.5), yaw=np.pi / 2, spec=wall.spec)
    scene.layout.obstacles = (across,)
    assert _target_right(scene, scorer, ev(0.1, 0.25)) is False
    scene.layout.obstacles = (wall,)
    assert _target_right(scene, scorer, ev(0.0, -0.25)) is True  # the far side of the goal
    assert _target_right(scene, scorer, ev(0.35, -0.1)) is False  # past the radius
    assert _target_right(scene, scorer, None) is None
    assert _target_right(scene, scorer, {"t": 1.0, "pos": None}) is None
