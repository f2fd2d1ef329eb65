"""The simulation-speed benchmark (benchmarks/sim.py): its open-scene figures and its JSON line."""

from __future__ import annotations

import importlib.util
import json
import math
from pathlib import Path

import pytest

pytest.importorskip("pybullet")

_PATH = Path(__file__).resolve().parents[2] / "benchmarks" / "sim.py"


def _bench():
    spec = importlib.util.spec_from_file_location("sim_benchmark", _PATH)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_scene_realtime_factor_beside_its_floor():
    b = _bench()
    # a development seed with one object and one rock (a short attempt)
    out = b.scene_realtime_factor(3, repeats=1, candidates=1, floor_seconds=5.0)
    assert out["skipped"] == {"pick-up": [], "push": []}
    assert out["seeds"] == {"pick-up": [3], "push": [3]}
    rtf, floor = out["realtime_factor"], out["physics_only"]
    assert math.isfinite(rtf) and rtf > 0.5  # the whole attempt, seconds simulated per wall second
    assert set(out["by_action"]) == {"pick-up", "push"} and all(v > 0.5 for v in out["by_action"].values())
    assert out["realtime_factor_cpu"] > 0.5
    # the controller, sensors and teacher cost time on top of PyBullet's stepping
    assert floor > rtf and out["overhead_ratio"] == pytest.approx(floor / rtf)
    assert out["robot"] is None  # no scene memory: the robot's episodes are not run


def test_scene_without_an_admissible_grasp_is_no_figure():
    b = _bench()
    # development seed 4: the teacher's rule admits no grasp in either scene
    out = b.scene_realtime_factor(4, repeats=1, candidates=1)
    assert out["seeds"] == {"pick-up": [], "push": []} and out["skipped"] == {"pick-up": [4], "push": [4]}
    assert out["realtime_factor"] is None and out["physics_only"] is None and out["overhead_ratio"] is None
    assert out["by_action"] == {"pick-up": None, "push": None}


@pytest.mark.slow
def test_the_robots_own_scene_episode_is_timed_from_the_world_ready(tmp_path):
    from missions.campaigns import build_scene_memory
    from scenarios.expert_scene import record_scene

    url = f"sqlite:///{tmp_path / 'scene.db'}"
    build_scene_memory(url, record_scene("pick-up", 4, seed=600, objects=1))
    sim, wall, cpu = _bench()._robot_scene_episode(3, "pick-up", url)
    # the survey alone looks for seconds; the episode ends within the scene's time limit
    assert 5.0 < sim <= 130.0 and wall > 0.0 and cpu > 0.0
    assert _bench()._robot_scene_episode(3, "pick-up", f"sqlite:///{tmp_path / 'none.db'}") is None


@pytest.mark.slow
def test_quick_run_prints_the_scene_in_its_last_json_line(tmp_path, capsys, monkeypatch):
    # a development run: were it an evaluation run, it would record its block here, never in the project's
    monkeypatch.setenv("COGSKILLS_EVALUATION_BLOCKS", str(tmp_path / "blocks.json"))
    _bench().main(["--quick", "--first-seed", "700"])
    out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert out["repeats"] == 2 and out["evaluation_block"] is None
    assert out["scene_realtime_factor"] > 0 and out["physics_only_realtime_factor"]["scene"] > 0
    assert set(out["scene_realtime_factor_by_action"]) == {"pick-up", "push"}
    assert len(out["seeds"]["scene"]["pick-up"]) == 2 and len(out["seeds"]["scene"]["push"]) == 2
    assert all(730 <= s < 760 for a in ("pick-up", "push") for s in out["seeds"]["scene"][a])
    assert out["overhead_ratio"]["scene"] > 1
    assert out["robot_scene_realtime_factor"] is None and out["robot_scene_realtime_factor_cpu"] is None
    assert not (tmp_path / "blocks.json").exists()  # a development run is not recorded
