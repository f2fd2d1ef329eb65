"""The executor's typed ports: detections, the current-estimate input, the skill defaults, the answer type."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import cogskills.execution as ex
from cogskills.data import Context
from cogskills.execution import (
    CurrentInput,
    Detection,
    ExecutorConfig,
    MemoryProbe,
    Observation,
    Skill,
    SkillBase,
    TargetFilter,
)
from cogskills.execution._skill import distance_of, needs_target, phase_rate
from cogskills.labels import PHASES, Phase
from cogskills.memory import QueryResult
from cogskills.tasks.pick import PickSkill
from cogskills.tasks.valve import ValveSkill
from cogskills.testing import KinematicRobot


def _obs(t, pose, detections=()):
    z = np.zeros(6)
    return Observation(t, z, z, np.zeros(4), np.zeros(4), z, z, target_pose=pose, detections=detections)


def test_a_repeated_detection_is_fused_once_and_a_bare_pose_counts_as_new():
    p = np.array([1.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    f = TargetFilter()
    assert f.update(_obs(0.3, p, (Detection(0.1, p, np.array([0.1, 0.2])),)))
    assert not f.update(_obs(0.4, p, (Detection(0.1, p, None, None, new=False),)))
    assert f.n_fused == 1 and f.extent is not None
    g = TargetFilter()
    assert g.update(_obs(0.3, p)) and g.last_seen == 0.3  # no detections: captured at the observation's time


def test_the_current_estimate_reaches_the_robot_through_its_input_port():
    robot = KinematicRobot()
    assert isinstance(robot, CurrentInput) and robot.sense().current is None
    robot.set_current_estimate(np.array([1.0, -2.0, 0.5]))
    assert robot.sense().current.tolist() == [1.0, -2.0, 0.5]
    robot.set_current_estimate(None)
    assert robot.sense().current is None


class _Minimal:
    def memory_kind(self, phase):
        return None

    def enter(self, phase, ctx):
        pass

    def command(self, phase, ctx, tp):
        raise NotImplementedError

    def task_state(self, ctx):
        return None


class _Derived(SkillBase, _Minimal):
    phase_rate = 0.5

    def distance(self, ctx):
        return 1.0


def test_the_skill_defaults_hold_with_and_without_the_base_class():
    for skill in (_Minimal(), SkillBase()):
        assert needs_target(skill, "reach") and distance_of(skill) is None and phase_rate(skill) is None
    d = _Derived()
    assert isinstance(d, Skill) and distance_of(d) is not None and phase_rate(d) == 0.5
    cfg = ExecutorConfig()
    for skill in (ValveSkill(cfg), PickSkill(cfg)):  # the built-in skills are skills as they are
        assert isinstance(skill, Skill)


def test_the_probe_answers_with_the_memorys_own_type(memory):
    ans = MemoryProbe(memory).query(Context("pick-up", "box", "top", "reach"), "gmm")
    assert isinstance(ans, QueryResult) and ans.fitted_from
    assert ans.to_json()["skill_id"] == memory.query(ans.key, "gmm").skill_id


def test_old_names_warn_and_alias():
    with pytest.warns(DeprecationWarning, match="QueryResult"):
        assert ex.ProbeAnswer is QueryResult
    with pytest.warns(DeprecationWarning, match="TargetFilter"):
        assert ex.TargetTrack is TargetFilter
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert "ProbeAnswer" not in ex.__all__


def test_one_phase_enumeration():
    assert PHASES.values == tuple(Phase) == ("approach", "reach", "manipulation")
