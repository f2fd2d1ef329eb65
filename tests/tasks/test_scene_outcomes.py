"""The open scenes' grasp decision reads the memory's outcome record (a snapshot given to the skill)."""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from cogskills.execution import ExecutorConfig
from cogskills.memory import SkillMemory
from cogskills.tasks.scene import DecisionRecord, GraspDecider, SceneConfig, SceneSkill

_GRASPS = ("top", "front", "lateral")


def _records(rng: np.random.Generator, n: int) -> list[DecisionRecord]:
    """The rule: top when its hull is 0.3 m clear, else front when 0.2 m clear, else lateral."""
    out = []
    for _ in range(n):
        feats = {
            g: {"hull_clearance": float(rng.uniform(0, 1)), "arm_clearance": 3.0, "under_margin": 0.3} for g in _GRASPS
        }
        adm = tuple(g for g, t in (("top", 0.3), ("front", 0.2), ("lateral", 0.0)) if feats[g]["hull_clearance"] > t)
        out.append(DecisionRecord("pick-up", "box", feats, adm[0], adm))
    return out


@pytest.fixture(scope="module")
def decider() -> GraspDecider:
    return GraspDecider().fit(_records(np.random.default_rng(5), 300))


_CLEAR = {g: {"hull_clearance": 0.9, "arm_clearance": 3.0, "under_margin": 0.3} for g in _GRASPS}
_TOP_TIGHT = {**_CLEAR, "top": {"hull_clearance": 0.35, "arm_clearance": 3.0, "under_margin": 0.3}}
# the top grasp's hull at the learned rule's threshold: favoured, but not surely admissible
_TOP_MARGINAL = {**_CLEAR, "top": {"hull_clearance": 0.3, "arm_clearance": 3.0, "under_margin": 0.3}}


def _decide(decider: GraspDecider, feats: Any, outcomes: Any) -> tuple[Any, dict[str, float]]:
    """``decide_context`` of a scene skill whose survey found the box and measured ``feats``."""
    runtime: Any = SimpleNamespace(config=SceneConfig(), goal_object="box")
    models: Any = SimpleNamespace(decider=decider)
    skill = SceneSkill(ExecutorConfig(dt=0.05, use_network=False), runtime, models, outcomes=outcomes)
    got: dict[str, Any] = {}
    skill._survey = lambda ctx: object()  # type: ignore[method-assign]
    skill._scene_features = lambda ctx, track: feats  # type: ignore[method-assign]
    skill._decided = lambda ctx, grasp, post, given: got.update(post)  # type: ignore[method-assign]
    ctx: Any = SimpleNamespace(task=SimpleNamespace(action="pick-up", object="", grasp=""))
    return skill.decide_context(ctx), got


@pytest.mark.parametrize("feats", [_CLEAR, _TOP_TIGHT, {g: f for g, f in _CLEAR.items() if g != "top"}])
def test_an_empty_record_leaves_the_posterior_as_it_is(decider, feats):
    plain = decider.posterior("pick-up", "box", feats)
    assert decider.posterior("pick-up", "box", feats, outcomes={}) == pytest.approx(plain, rel=1e-12, abs=1e-15)
    base = _decide(decider, feats, None)
    for empty in ({}, {("pick-up", "box"): {}}, {("pick-up", "stone"): {"top": (0, 50)}}):
        assert _decide(decider, feats, empty) == base  # the very same numbers, not close ones
    assert base[0][1] == max(plain, key=lambda g: plain[g])


def test_a_recorded_failure_history_of_the_favoured_grasp_turns_the_decision(decider):
    with SkillMemory("sqlite://") as mem:
        for k in range(12):
            mem.record_outcome("pick-up", "box", "top", k == 0, reason="done" if k == 0 else "object lost")
        mem.record_outcome("pick-up", "box", "front", True, reason="done")
        mem.record_outcome("pick-up", "stone", "front", False)  # another object's cell reads nothing here
        record = {("pick-up", "box"): mem.outcomes("pick-up", "box")}
    assert record == {("pick-up", "box"): {"top": (1, 11), "front": (1, 0)}}
    (obj, before, post0), _ = _decide(decider, _TOP_MARGINAL, None)
    (obj, after, post1), logged = _decide(decider, _TOP_MARGINAL, record)
    assert obj == "box" and before == "top" and after == "front"
    assert 0.5 < post0["top"] < 0.9 and post1["top"] < post0["top"] and post1["front"] > post0["front"]
    # the skill weighs exactly as the decider does with the record
    want = decider.posterior("pick-up", "box", _TOP_MARGINAL, outcomes=record[("pick-up", "box")])
    assert post1 == pytest.approx(want) and logged == pytest.approx(want)
    # a dozen attempts do not outweigh features that show the top grasp clear
    assert _decide(decider, _CLEAR, record)[0][1] == "top"


def test_the_skill_keeps_its_own_copy_of_the_snapshot(decider):
    record = {("pick-up", "box"): {"top": (0, 30)}}
    runtime: Any = SimpleNamespace(config=SceneConfig(), goal_object="box")
    skill = SceneSkill(ExecutorConfig(dt=0.05, use_network=False), runtime, SimpleNamespace(), outcomes=record)
    record[("pick-up", "box")]["top"] = (30, 0)
    assert skill.outcomes == {("pick-up", "box"): {"top": (0, 30)}}
