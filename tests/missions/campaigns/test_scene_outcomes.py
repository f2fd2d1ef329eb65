"""The open scenes' outcome record: which episodes a run or a practice stores, with the robot's verdict."""

from __future__ import annotations

import argparse
import importlib
from pathlib import Path

import pytest

from cogskills import ValidationError
from cogskills.memory import SkillMemory
from missions.campaigns import record_scene_outcomes

_BENCH = Path(__file__).resolve().parents[3] / "benchmarks"


def _result(grasp, completed, success, **extra):
    return {
        "action": "pick-up",
        "goal_object": "box",
        "decided_grasp": grasp,
        "completed": completed,
        "success": success,
        "reason": "completed" if completed else "stance not reached",
        **extra,
    }


@pytest.fixture
def url(tmp_path):
    u = f"sqlite:///{tmp_path / 'm.db'}"
    SkillMemory(u).close()
    return u


def test_the_robots_verdict_is_stored_not_the_worlds(url):
    results = [
        _result("top", True, False),  # the robot thought it done; the world disagrees: a success in the record
        _result("top", False, False),
        _result("front", False, True),  # ended by an abort although the object came up: a failure
        _result("lateral", True, True, error="RuntimeError: the world broke"),  # not the robot's doing
        _result(None, False, False),  # ended before a grasp was decided
    ]
    assert record_scene_outcomes(url, results, source="practice") == 3
    with SkillMemory(url, create=False) as memory:
        assert memory.outcomes("pick-up", "box") == {"top": (1, 1), "front": (0, 1)}
        assert memory.outcomes("push", "box") == {}


def test_a_bad_label_is_refused_by_name_and_the_earlier_episodes_kept(url):
    with pytest.raises(ValidationError, match="grasp"):
        record_scene_outcomes(url, [_result("top", True, True), _result("sideways", True, True)], source="run scene")
    with SkillMemory(url, create=False) as memory:
        assert memory.outcome_cells() == {("pick-up", "box", "top"): (1, 0)}


def test_the_practice_stores_its_scenes_outcomes_in_the_scene_memory(url, monkeypatch):
    monkeypatch.syspath_prepend(str(_BENCH))
    cell = importlib.import_module("_scene_cell")
    import missions.campaigns as campaigns

    ran = []

    def fake_run(specs, u, workers):  # the episodes themselves are run by the CLI tests; here the wiring
        ran.extend(specs)
        return [_result("top", i % 3 != 0, True, action=sp["action"]) for i, sp in enumerate(specs)]

    monkeypatch.setattr(campaigns, "run_episodes", fake_run)
    ap = argparse.ArgumentParser()
    cell.add_arguments(ap)
    ap.add_argument("--workers", type=int, default=1)  # the campaigns benchmark's own flag
    out = cell.practice(ap.parse_args(["--scene-practice", "3"]), url)
    assert [(sp["action"], sp["seed"]) for sp in ran] == [
        (a, cell.PRACTICE_SEED + i) for a in ("pick-up", "push") for i in range(3)
    ]
    assert all(sp["context"] == "inferred" and sp["level"] == "none" for sp in ran)
    assert out["outcomes_stored"] == 6 and out["seeds"] == [cell.PRACTICE_SEED, cell.PRACTICE_SEED + 2]
    with SkillMemory(url, create=False) as memory:
        assert memory.outcome_cells() == {("pick-up", "box", "top"): (2, 1), ("push", "box", "top"): (2, 1)}
    assert cell.practice(ap.parse_args([]), url) == {}
    with pytest.raises(SystemExit):
        cell.scene_counts(ap.parse_args(["--scene-practice", "-1"]))
