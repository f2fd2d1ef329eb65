"""``--engine`` on the main job: every world of the loop on one engine, its Engines rows on the other."""

from __future__ import annotations

import json
import subprocess
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from cogskills.validation import ValidationError
from missions.campaigns import JOB_WORLDS, PipelineState, check_job_engine, other_engine, run_autonomy
from missions.campaigns._state import _on_engine
from scenarios.expert import _held_distance
from tests._script import needs_script, run_script


def _script(*argv: str, cwd: Path, timeout: float = 120) -> subprocess.CompletedProcess[str]:
    return run_script(*argv, cwd=cwd, timeout=timeout)


def test_the_job_engine_is_one_every_world_of_the_loop_is_built_on() -> None:
    import scenarios

    for engine in ("pybullet", "mujoco"):
        assert all(engine in scenarios.engines(w) for w in JOB_WORLDS)
        assert check_job_engine(engine) == engine
    with pytest.raises(ValidationError, match=r"^--engine: the main job's worlds have no 'bullet' engine; expected"):
        check_job_engine("bullet", "--engine")
    with pytest.raises(ValidationError, match="pybullet or mujoco"):
        check_job_engine(None)


def test_the_engines_stage_goes_the_other_way() -> None:
    assert other_engine("pybullet") == "mujoco" and other_engine("mujoco") == "pybullet"


def test_the_loop_engine_goes_into_every_episode_spec_but_pybullet_leaves_them_as_they_were(tmp_path: Path) -> None:
    specs = [{"task": "valve", "seed": 0}, {"task": "pick", "seed": 1}]
    assert _on_engine(PipelineState(out=tmp_path), specs) == specs
    on = _on_engine(PipelineState(out=tmp_path, engine="mujoco"), specs)
    assert [s["engine"] for s in on] == ["mujoco", "mujoco"] and "engine" not in specs[0], "a copy, not the input"


def test_a_bad_engine_fails_before_the_output_folder_is_made(tmp_path: Path) -> None:
    with pytest.raises(ValidationError, match="engine: the main job's worlds have no 'physx' engine"):
        run_autonomy(tmp_path / "out", engine="physx")
    assert not (tmp_path / "out").exists()


def test_frames_the_camera_missed_hold_the_last_measured_distance() -> None:
    nan = np.nan
    d = np.array([nan, nan, 1.0, nan, nan, 0.5, 0.4, nan])
    held = _held_distance(d)
    np.testing.assert_array_equal(held, [1.0, 1.0, 1.0, 1.0, 1.0, 0.5, 0.4, 0.4])
    assert np.isnan(d).sum() == 5, "the input is left as it was"
    whole = np.array([0.3, 0.2])
    assert _held_distance(whole) is whole
    assert np.isnan(_held_distance(np.array([nan, nan]))).all(), "nothing measured: nothing made up"


@needs_script
@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (
            ("autonomy", "--engine", "bullet"),
            "autonomy: error: --engine: the main job's worlds have no 'bullet' engine",
        ),
        (
            ("pipeline", "--autonomy", "--engine", "ode"),
            "pipeline: error: --engine: the main job's worlds have no 'ode'",
        ),
        (
            ("pipeline", "--engine", "mujoco"),
            "pipeline: error: --engine: the LASA models build no world; add --autonomy",
        ),
    ],
)
def test_the_installed_script_refuses_a_bad_job_engine_in_one_line(
    tmp_path: Path, argv: tuple[str, ...], message: str
) -> None:
    proc = _script(*argv, "--out", str(tmp_path / "out"), "--no-progress", cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr[-2000:]
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], proc.stderr
    assert not (tmp_path / "out").exists(), "refused before any work"


@pytest.mark.slow
@needs_script
def test_the_installed_script_runs_the_quick_job_on_mujoco(tmp_path: Path) -> None:
    pytest.importorskip("mujoco")
    out = tmp_path / "results"
    proc = _script(
        "pipeline", "--out", str(out), "--quick", "--autonomy", "--engine", "mujoco", cwd=tmp_path, timeout=1800
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    s = json.loads((out / "autonomy.json").read_text())
    assert s["engine"] == "mujoco" and s["provenance"]["engine"] == "mujoco" and s["errors"] == 0
    episodes = json.loads((out / "episodes.json").read_text())
    # every campaign episode ran in a MuJoCo world; the three Engines rows' episodes in PyBullet's
    by_engine = Counter(r["engine"] for r in episodes)
    assert by_engine["pybullet"] == 3 and by_engine["mujoco"] == len(episodes) - 3
    logs = [p.name for p in (out / "logs").glob("*.json") if not p.name.endswith(".scene.json")]
    assert sum("_mujoco_" in name for name in logs) == by_engine["mujoco"]
    assert s["demonstrations"]["successful"] > 0 and s["valve"]["pdmp"] and s["pick"]["demonstrated"] is not None
    rows = {r["task"]: r for r in s["engines"]}
    assert set(rows) == {"valve", "pick", "scene"}
    for task, row in rows.items():
        assert row["engine"] == "pybullet" and row["learned_in"] == "mujoco", row
        assert row["ran"] and not row.get("error"), row
        assert "skills learned in MuJoCo" in row["what"]
        assert row["log"] and (out / row["log"]).exists() and "_mujoco" not in row["log"], task
    page = (out / "index.html").read_text()
    assert "worlds on MuJoCo" in page and "skills learned in MuJoCo executed on PyBullet" in page
