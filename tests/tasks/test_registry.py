"""The task registry, the executor's view of it, and what every built-in skill answers explicitly."""

from __future__ import annotations

import warnings

import pytest

from cogskills import tasks
from cogskills.execution import (
    ExecutorConfig,
    register_skill,
    registered_actions,
    skill_for,
)
from cogskills.tasks.pick import PickConfig, PickSkill
from cogskills.tasks.valve import ValveConfig, ValveSkill
from cogskills.validation import ValidationError


def test_the_built_in_tasks_run_their_actions():
    assert tasks.actions() == ("pick-up", "push", "valve-turn") == registered_actions()
    assert tasks.get("valve-turn").name == "valve-turn" and tasks.get("valve-turn").config is ValveConfig
    assert tasks.get("pick-up") is tasks.get("push") and tasks.get("push").config is PickConfig
    assert [t.name for t in tasks.tasks()] == ["pick", "valve-turn"]
    assert isinstance(skill_for("valve-turn", ExecutorConfig()), ValveSkill)
    assert isinstance(skill_for("push", ExecutorConfig()), PickSkill)


def test_an_unknown_action_names_the_registered_ones():
    with pytest.raises(ValidationError, match="registered: pick-up, push, valve-turn"):
        tasks.get("juggle")
    with pytest.raises(ValidationError, match="no skill is registered for action 'juggle'"):
        skill_for("juggle", ExecutorConfig())


def test_a_task_is_not_replaced_unless_asked():
    valve = tasks.get("valve-turn")
    other = tasks.Task(name="other", actions=("valve-turn",), skill=ValveSkill, config=ValveConfig)
    with pytest.raises(ValidationError, match="already registered for action 'valve-turn'"):
        tasks.register(other)
    tasks.register(valve)  # the same task again: nothing changes
    assert tasks.get("valve-turn") is valve


@pytest.mark.parametrize(
    "kw,match",
    [
        ({"name": ""}, "Task.name"),
        ({"actions": "push"}, "Task.actions"),
        ({"skill": 3}, "Task.skill"),
        ({"config": ValveConfig()}, "Task.config"),
    ],
)
def test_a_task_is_validated(kw, match):
    args = {"name": "t", "actions": ("push",), "skill": ValveSkill, "config": ValveConfig, **kw}
    with pytest.raises(ValidationError, match=match):
        tasks.Task(**args)


def test_register_skill_enters_a_bare_factory_for_the_executor():
    pick = tasks.get("push")
    try:

        def factory(config):
            return PickSkill(config)

        register_skill("push", factory, replace=True)
        register_skill("push", factory)  # the same factory again is fine
        assert isinstance(skill_for("push", ExecutorConfig()), PickSkill)
        with pytest.raises(ValidationError, match="pass replace=True"):
            register_skill("push", lambda config: PickSkill(config))
        with pytest.raises(ValidationError, match="factory must be callable"):
            register_skill("push", 3, replace=True)
    finally:
        tasks.register(pick, replace=True)
    assert tasks.get("push") is pick
    assert isinstance(skill_for("push", ExecutorConfig()), PickSkill)


def test_registering_a_task_enters_its_skill_for_each_action():
    pick = tasks.get("push")
    assert {"valve-turn", "pick-up", "push"} <= set(registered_actions())
    try:
        tasks._registry._unregister("push")
        with pytest.raises(ValidationError, match="no skill is registered for action 'push'"):
            skill_for("push", ExecutorConfig())
    finally:
        tasks.register(pick, replace=True)
    assert isinstance(skill_for("push", ExecutorConfig()), PickSkill)


def test_a_factory_that_returns_no_skill_is_refused():
    pick = tasks.get("push")
    try:
        register_skill("push", lambda config: object(), replace=True)
        with pytest.raises(ValidationError, match="does not implement cogskills.execution.Skill"):
            skill_for("push", ExecutorConfig())
    finally:
        tasks.register(pick, replace=True)


@pytest.mark.parametrize("action", ["valve-turn", "pick-up", "push"])
def test_every_built_in_skill_answers_what_the_executor_asks(action):
    skill = skill_for(action, ExecutorConfig())
    for name in ("memory_kind", "enter", "command", "task_state", "needs_target", "distance"):
        assert callable(getattr(type(skill), name)), name
    assert isinstance(type(skill).__dict__.get("phase_rate"), property)
    assert skill.needs_target("approach") and not skill.needs_target("manipulation")


def test_the_valve_skill_gets_its_settings_from_the_executor_config():
    valve = ValveConfig(kind_valve="dmp", max_regrasps=5)
    skill = skill_for("valve-turn", ExecutorConfig(tasks={"valve-turn": valve}))
    assert skill.valve is valve and skill.memory_kind("reach") == "dmp" and skill.memory_kind("manipulation") is None
    assert ValveSkill(ExecutorConfig()).valve == ValveConfig()
    assert ValveSkill(ExecutorConfig(), valve).valve is valve
    with pytest.raises(ValidationError, match=r"tasks\['valve-turn'\] must be a ValveConfig"):
        skill_for("valve-turn", ExecutorConfig(tasks={"valve-turn": PickConfig()}))


def test_the_old_valve_keywords_map_onto_the_valve_task_with_a_warning():
    with pytest.warns(DeprecationWarning, match="moved to cogskills.tasks.valve.ValveConfig"):
        cfg = ExecutorConfig(kind_valve="dmp", influence="inverse_square", reach_mode="dmp", dt=0.05)
    assert cfg.dt == 0.05
    want = ValveConfig(kind_valve="dmp", influence="inverse_square", reach_mode="dmp")
    assert cfg.task_settings("valve-turn", ValveConfig) == want
    assert skill_for("valve-turn", cfg).valve == want
    with pytest.warns(DeprecationWarning):
        both = ExecutorConfig(tasks={"valve-turn": ValveConfig(max_regrasps=1)}, kind_valve="dmp")
    assert both.task_settings("valve-turn", ValveConfig) == ValveConfig(max_regrasps=1, kind_valve="dmp")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        new = ExecutorConfig(tasks={"valve-turn": ValveConfig(max_regrasps=1)})
        assert new.task_settings("valve-turn", ValveConfig).max_regrasps == 1
    with pytest.warns(DeprecationWarning):
        bad = ExecutorConfig(kind_valve="spline")
    with pytest.raises(ValidationError, match="kind_valve must be"):
        skill_for("valve-turn", bad)
    with pytest.raises(ValidationError, match=r"tasks\['valve-turn'\]: .*give the fields of ValveConfig"):
        ExecutorConfig(tasks={"valve-turn": {"no_such_field": 1}}).task_settings("valve-turn", ValveConfig)


@pytest.mark.parametrize(
    "kw,match",
    [
        ({"torque_soft": 9.0}, "torque_soft < torque_limit"),
        ({"kind_valve": "regime-dmp"}, "influence='inverse_square'"),
        ({"influence": "nearest"}, "influence must be None"),
        ({"max_regrasps": -1}, "max_regrasps must be an int >= 0"),
        ({"valve_frame_offset": (0.0, 0.0)}, "valve_frame_offset"),
        ({"slip_margin": 0.0}, "slip_margin must be finite and > 0"),
    ],
)
def test_the_valve_settings_are_validated(kw, match):
    with pytest.raises(ValidationError, match=match):
        ValveConfig(**kw)


def test_the_pick_settings_are_validated():
    assert PickConfig().reach_speed == pytest.approx(0.1)  # half the end-effector's safety limit
    with pytest.raises(ValidationError, match="push_again must be an int >= 0"):
        PickConfig(push_again=-1)
    with pytest.raises(ValidationError, match="reach_speed must be finite and > 0"):
        PickConfig(reach_speed=0.0)


def test_the_trainers_old_name_of_the_mean_grasp_offset_warns():
    import trainers

    with pytest.warns(DeprecationWarning, match="mean_grasp_offset"):
        old = trainers.grasp_in_object
    assert old is trainers.mean_grasp_offset
