"""``--engine`` on ``cogskills record`` and ``cogskills run``: the world's physics engine, never the robot's."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest

from cogskills.cli import main
from tests._script import SCRIPT, run_script


def _script(*argv: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return run_script(*argv, cwd=cwd)


@pytest.mark.skipif(SCRIPT is None, reason="the cogskills console script is not installed")
def test_installed_script_records_a_mujoco_valve_demonstration(tmp_path: Path) -> None:
    pytest.importorskip("mujoco")
    from cogskills.io import load
    from scenarios.expert import record_valve

    proc = _script(
        "record", "valve", "--engine", "mujoco", "--attempts", "1", "--seed", "3",
        "--out", str(tmp_path / "out"), "--no-register", "--no-progress", cwd=tmp_path,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-2000:]
    summary = json.loads(proc.stdout.strip().splitlines()[-1])
    assert summary["attempts"] == 1 and summary["successes"] == 1
    demo = load(summary["files"][0])[0]
    assert demo.action == "valve-turn" and demo.n_dofs == 8
    # the same seed on PyBullet is another recording: the file came from the MuJoCo world
    bullet = record_valve(1, seed=3)[0]
    same_length = demo.x.shape == bullet.x.shape
    assert not (same_length and np.allclose(demo.x, bullet.x))


@pytest.mark.skipif(SCRIPT is None, reason="the cogskills console script is not installed")
def test_installed_script_records_a_mujoco_pick_demonstration(tmp_path: Path) -> None:
    pytest.importorskip("mujoco")
    from cogskills.io import load
    from scenarios.expert_pick import record_pick

    proc = _script(
        "record", "pick", "--engine", "mujoco", "--object", "vessel", "--grasp", "top", "--attempts", "1",
        "--seed", "2", "--out", str(tmp_path / "out"), "--no-register", "--no-progress", cwd=tmp_path,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-2000:]
    summary = json.loads(proc.stdout.strip().splitlines()[-1])
    assert summary["attempts"] == 1 and summary["successes"] == 1
    demo = load(summary["files"][0])[0]
    assert demo.action == "pick-up" and demo.object == "vessel" and demo.grasp == "top"
    bullet = record_pick("vessel", "top", 1, 2)[0]  # the same seed on PyBullet is another recording
    assert not (demo.x.shape == bullet.x.shape and np.allclose(demo.x, bullet.x))


@pytest.mark.skipif(SCRIPT is None, reason="the cogskills console script is not installed")
def test_installed_script_refuses_an_unknown_engine_in_one_line(tmp_path: Path) -> None:
    proc = _script("record", "valve", "--engine", "ode", "--no-register", "--no-progress", cwd=tmp_path)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "--engine" in lines[0] and "mujoco" in lines[0], proc.stderr


@pytest.mark.parametrize(
    "argv, match",
    [
        (["record", "valve", "--engine", "ode", "--no-register"], "--engine"),
        (["record", "valve", "--engine", "mujoco", "--gui", "--no-register"], "--gui"),
        (["run", "pick", "--engine", "ode"], "--engine"),
        (["record", "pick", "--engine", "mujoco", "--gui", "--no-register"], "--gui"),
        (["record", "pick", "--engine", "bullet", "--no-register"], "--engine"),
        (["run", "valve", "--engine", "Mujoco"], "--engine"),
    ],
)
def test_engine_errors_exit_2_naming_the_flag(argv: list[str], match: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert main([*argv, "--no-progress"]) == 2
    assert match in capsys.readouterr().err


def test_run_puts_the_engine_in_the_world_spec_only() -> None:
    import argparse

    from missions._cli import _run_specs
    from missions.campaigns import ROBOT_KNOWS, episode_stem, robot_meta

    args = argparse.Namespace(
        task="valve", turns=1, strategies="pdmp", valves="1", levels="none", reach_mode="guarded",
        context="inferred", engine="mujoco",
    )  # fmt: skip
    (spec,) = _run_specs(args, [7])
    assert spec["engine"] == "mujoco"
    assert "engine" not in ROBOT_KNOWS and "engine" not in robot_meta(spec)
    bullet = {**spec, "engine": "pybullet"}
    assert episode_stem(spec) != episode_stem(bullet)
    assert episode_stem(bullet) == episode_stem({k: v for k, v in spec.items() if k != "engine"})


def test_run_pick_puts_the_engine_in_the_world_spec_only() -> None:
    import argparse

    from missions._cli import _run_specs
    from missions.campaigns import ROBOT_KNOWS, episode_stem, robot_meta

    args = argparse.Namespace(
        task="pick", attempts=1, cells="pick-up/box/top", swapped=False, context="inferred", engine="mujoco"
    )
    (spec,) = _run_specs(args, [7])
    assert spec["engine"] == "mujoco" and "engine" not in robot_meta(spec) and "engine" not in ROBOT_KNOWS
    bullet = {**spec, "engine": "pybullet"}
    assert episode_stem(spec) != episode_stem(bullet)
    assert episode_stem(bullet) == episode_stem({k: v for k, v in spec.items() if k != "engine"})


def test_record_valve_refuses_an_unknown_engine_before_any_world() -> None:
    from cogskills.validation import ValidationError
    from scenarios.expert import record_valve

    with pytest.raises(ValidationError, match="engine"):
        record_valve(1, engine="bullet")
