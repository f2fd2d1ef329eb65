"""Campaign episodes on the MuJoCo worlds keep their run log (the scene record is PyBullet's alone)."""

from __future__ import annotations

import pytest

pytest.importorskip("mujoco")

from cogskills.memory import SkillMemory
from missions.campaigns import pick_specs, run_episode, valve_specs


@pytest.fixture(scope="module")
def empty_memory(tmp_path_factory):
    url = f"sqlite:///{tmp_path_factory.mktemp('engines') / 'm.db'}"
    with SkillMemory(url):
        pass
    return url


@pytest.mark.parametrize("task", ["valve", "pick"])
def test_a_mujoco_episode_with_a_log_folder_ends_with_an_outcome_and_its_log(task, empty_memory, tmp_path):
    if task == "valve":
        spec = valve_specs([0], strategies=("pdmp",), valves=(0,), turns=1, levels=("none",))[0]
    else:
        spec = pick_specs([0], cells=[("pick-up", "box", "top")], attempts=1)[0]
    res = run_episode({**spec, "engine": "mujoco"}, empty_memory, log_dir=str(tmp_path))
    assert res.get("error") is None, res.get("error")
    assert res["success"] is False  # an empty memory answers no skill
    logs = sorted(p.name for p in tmp_path.iterdir())
    assert any("_mujoco" in n and n.endswith(".json") for n in logs), logs
    assert not any(n.endswith(".scene.json") for n in logs), logs
