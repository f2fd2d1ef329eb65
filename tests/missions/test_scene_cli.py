"""``cogskills record scene`` and ``cogskills run scene``, run the way a user runs them.

The end-to-end test records teacher demonstrations in open scenes into a new
SQLite memory and runs the robot in an open scene against it, each step a fresh
``cogskills`` process; bad input ends with exit code 2 and one line naming the option.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from cogskills.cli import main

SCRIPT = shutil.which("cogskills", path=str(Path(sys.executable).parent)) or shutil.which("cogskills")
needs_script = pytest.mark.skipif(SCRIPT is None, reason="the cogskills console script is not installed")

#: development seeds: the scenes the teacher records (one-object goals a vessel and a stone), and the
#: scene the robot runs (a lone vessel, whose cells the demonstrations hold)
DEMO_SEED, RUN_SEED = 100, 611


def cogskills(*argv: str, cwd: Path, check: int = 0) -> subprocess.CompletedProcess[str]:
    """The console script in a fresh process; ``check`` is the exit code expected."""
    env = {**os.environ, "MPLBACKEND": "Agg"}
    env.pop("COGSKILLS_DB", None)
    assert SCRIPT is not None
    proc = subprocess.run(
        [SCRIPT, *argv], cwd=cwd, env=env, capture_output=True, text=True, timeout=600, stdin=subprocess.DEVNULL
    )
    assert proc.returncode == check, f"cogskills {' '.join(argv)} -> {proc.returncode}\n{proc.stderr[-2000:]}"
    assert "Traceback" not in proc.stderr, proc.stderr[-2000:]
    return proc


def _errors(stderr: str) -> list[str]:
    """The lines of stderr the command wrote (a library's deprecation warnings left out)."""
    return [ln for ln in stderr.splitlines() if ln.startswith("cogskills ")]


def _record_and_run(tmp_path: Path, attempts: int, action: str) -> None:
    """Record ``attempts`` scenes per action into a new memory, then run ``action`` (or both) on one scene."""
    db = f"sqlite:///{tmp_path / 'scene.db'}"
    rec = json.loads(
        cogskills(
            "record", "scene", "--attempts", str(attempts), "--seed", str(DEMO_SEED), "--objects", "1", "--db", db,
            "--out", "npz", "--no-progress", "--json", cwd=tmp_path,
        ).stdout.strip().splitlines()[-1]
    )  # fmt: skip
    assert rec["attempts"] == 2 * attempts and set(rec["by_action"]) == {"pick-up", "push"}
    for c in rec["by_action"].values():
        assert c["scenes"] == attempts and c["demonstrations"] + c["skipped"] == attempts
        assert c["successes"] <= c["demonstrations"] and c["reached_stance"] <= c["demonstrations"]
    assert rec["demonstrations"] == sum(c["demonstrations"] for c in rec["by_action"].values()) >= 1
    assert len(rec["files"]) == rec["demonstrations"] and all(Path(tmp_path, f).is_file() for f in rec["files"])
    mem = rec["memory"]
    assert mem["registered"] == sum(c["reached_stance"] for c in rec["by_action"].values()) >= 1
    assert Path(mem["scene_models"]).is_file() and (tmp_path / "scene.db").is_file()
    assert all(c.split("/")[0] in ("pick-up", "push") and len(c.split("/")) == 3 for c in mem["cells"])

    again = cogskills("record", "scene", "--attempts", "1", "--db", db, "--no-progress", cwd=tmp_path, check=2)
    (line,) = again.stderr.strip().splitlines()
    assert "--db" in line and "exists" in line

    out = tmp_path / "run.json"
    run = cogskills(
        "run", "scene", "--action", action, "--seeds", str(RUN_SEED), "--objects", "1", "--db", db,
        "--workers", "2", "--logs", "logs", "--out", str(out), "--record-outcomes", "--no-progress", "--json",
        cwd=tmp_path,
    )  # fmt: skip
    actions = ["pick-up", "push"] if action == "both" else [action]
    res = json.loads(run.stdout.strip().splitlines()[-1])
    eps, table = res["episodes"], res["table"]
    assert res["errors"] == 0 and table["errors"] == 0 and table["n"] == len(eps) == len(actions)
    assert sorted(e["action"] for e in eps) == actions
    assert all(e["seed"] == RUN_SEED and e["objects"] == 1 and e["context"] == "inferred" for e in eps)
    assert all(isinstance(e["reason"], str) and e["reason"] for e in eps)
    wins = sum(bool(e["success"]) for e in eps)
    assert table["success"] == {"n": len(eps), "success": wins, "rate": wins / len(eps)}
    assert set(table["by_cell"]) == {f"{e['action']}/{e['goal_object']}" for e in eps}
    assert table["by_objects"]["1"]["n"] == len(eps) and set(table["by_objects"]) == {"1"}
    assert table["wrong_object"]["n"] == len(eps)
    assert table["wrong_object"]["true"] == sum(e["wrong_object"] is not None for e in eps)
    saved = json.loads(out.read_text())
    assert saved["table"] == table and [e["reason"] for e in saved["episodes"]] == [e["reason"] for e in eps]
    stems = {p.name.split(".")[0] for p in (tmp_path / "logs").iterdir()}
    assert stems == {f"scene_{a}_none_s{RUN_SEED}_w{RUN_SEED}" for a in actions}
    # the outcome record: one row per decided episode, the robot's own verdict (completed), not the world's
    full = {(e["action"], e["seed"]): e for e in saved["episodes"]}
    want: dict[tuple[str, str, str], list[int]] = {}
    for e in full.values():
        if e.get("decided_grasp"):
            want.setdefault((e["action"], e["goal_object"], e["decided_grasp"]), [0, 0])[
                0 if e["completed"] else 1
            ] += 1
    stats = json.loads(cogskills("memory", "stats", "--db", db, "--json", cwd=tmp_path).stdout.strip().splitlines()[-1])
    got = {(c["action"], c["object"], c["grasp"]): [c["successes"], c["failures"]] for c in stats["outcome_cells"]}
    assert want, "no episode decided a grasp: the record would be checked empty"
    assert got == want and stats["outcomes"] == sum(map(sum, want.values()))


@needs_script
def test_record_scenes_then_run_a_pick_up(tmp_path: Path) -> None:
    """The short version: one scene per action taught, one pick-up run."""
    _record_and_run(tmp_path, 1, "pick-up")


@needs_script
@pytest.mark.slow
def test_record_then_run_open_scenes(tmp_path: Path) -> None:
    """Two scenes per action taught, both actions run (over two minutes on two shared cores)."""
    _record_and_run(tmp_path, 2, "both")


@needs_script
@pytest.mark.parametrize(
    ("argv", "flag"),
    [
        (["record", "scene", "--objects", "7"], "--objects"),
        (["run", "scene", "--action", "fly"], "--action"),
    ],
)
def test_bad_input_from_the_shell_is_one_line_and_exit_2(tmp_path: Path, argv: list[str], flag: str) -> None:
    proc = cogskills(*argv, "--db", f"sqlite:///{tmp_path / 'none.db'}", "--no-progress", cwd=tmp_path, check=2)
    (line,) = proc.stderr.strip().splitlines()
    assert line.startswith(f"cogskills {argv[0]}: error: {flag} ")
    assert not (tmp_path / "none.db").exists()


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (["record", "scene", "--action", "fly"], "--action must be pick-up, push or both"),
        (["record", "scene", "--objects", "0"], "--objects must be 1, 2 or 3"),
        (["record", "scene", "--current", "high"], "--current must be none or moderate"),
        (["record", "scene", "--track-seeds", "9-3"], "--track-seeds range '9-3' is reversed"),
        (["record", "scene", "--db", "sqlite://"], "in-memory SQLite"),
        (["run", "scene", "--objects", "4"], "--objects must be 1, 2 or 3"),
        (["run", "scene", "--level", "high"], "--level must be none or moderate"),
        (["run", "scene", "--cells", "pick-up/box/top"], "options of `run pick`"),
        (["run", "scene", "--engine", "ode"], "--engine: the open scenes have no 'ode' engine"),
        (["record", "scene", "--engine", "bullet"], "--engine: the open scenes have no 'bullet' engine"),
        (["run", "scene", "--seeds", "3-1"], "--seeds range '3-1' is reversed"),
        (["run", "valve", "--level", "moderate"], "takes --levels"),
        (["run", "pick", "--objects", "2"], "option of `run scene`"),
        (["run", "pick", "--record-outcomes"], "--record-outcomes is an option of `run scene`"),
    ],
)
def test_bad_scene_input_exits_2(
    tmp_path: Path, argv: list[str], match: str, capsys: pytest.CaptureFixture[str]
) -> None:
    db = [] if "--db" in argv else ["--db", f"sqlite:///{tmp_path / 'none.db'}"]
    assert main([*argv, *db, "--no-progress"]) == 2
    err = _errors(capsys.readouterr().err)
    assert len(err) == 1 and match in err[0], err
    assert not (tmp_path / "none.db").exists()


def test_record_scene_refuses_an_existing_memory_before_recording(tmp_path: Path, capsys) -> None:
    (tmp_path / "scene.scene.json").write_text("{}")
    assert main(["record", "scene", "--db", f"sqlite:///{tmp_path / 'scene.db'}", "--no-progress"]) == 2
    (line,) = _errors(capsys.readouterr().err)
    assert "scene.scene.json exists" in line and "--db sqlite:///" in line
    assert not (tmp_path / "scene.db").exists()


def test_run_scene_wants_a_scene_memory(tmp_path: Path, capsys) -> None:
    from cogskills.memory import SkillMemory

    url = f"sqlite:///{tmp_path / 'plain.db'}"
    SkillMemory(url).close()  # a memory without a training run
    assert main(["run", "scene", "--db", url, "--no-progress"]) == 2
    (line,) = _errors(capsys.readouterr().err)
    assert "no trained pick-up or push skills" in line and "cogskills record scene" in line


def test_the_scene_table_prints_every_figure(capsys) -> None:
    from missions._scene_cli import _print_scene_table
    from missions.campaigns import scene_metrics

    rows = [
        {"action": "pick-up", "goal_object": "box", "objects": 1, "success": True, "target_right": True,
         "decided_grasp": "top", "teacher_grasp": "top", "fallback_used": False, "wrong_object": None},
        {"action": "push", "goal_object": "stone", "objects": 3, "success": False, "target_right": False,
         "decided_grasp": "front", "teacher_grasp": "lateral", "fallback_used": True, "wrong_object": "box"},
        {"action": "push", "objects": 3, "success": False, "error": "OSError: disk"},
    ]  # fmt: skip
    args = argparse.Namespace(context="inferred", level=None)
    _print_scene_table(args, scene_metrics(rows), [5, 6])
    text = capsys.readouterr().out
    assert text.splitlines()[0] == "scene campaign (inferred context, none current): 3 episodes, seeds 5,6"
    for label, value in [
        ("all", " 50.0% (1/2)"),
        ("pick-up/box", "100.0% (1/1)"),
        ("push/stone", "  0.0% (0/1)"),
        ("1 object", "100.0% (1/1)"),
        ("3 objects", "  0.0% (0/1)"),
        ("target right", " 50.0% (1/2)"),
        ("wrong object touched", " 50.0% (1/2)"),
        ("grasp agrees with teacher", " 50.0% (1/2)"),
        ("fallback leaves used", " 50.0% (1/2)"),
    ]:
        assert f"  {label:<28} {value}" in text.splitlines(), (label, text)


def test_run_scene_puts_the_engine_in_the_world_spec_only(tmp_path: Path) -> None:
    from missions._scene_cli import _scene_specs
    from missions.campaigns import ROBOT_KNOWS, episode_stem, robot_meta

    args = argparse.Namespace(context="inferred", objects=None, engine="mujoco")
    (spec,) = _scene_specs(args, [7], ("push",), "none", tmp_path / "m.scene.json")
    assert spec["engine"] == "mujoco" and "engine" not in ROBOT_KNOWS and "engine" not in robot_meta(spec)
    bullet = {**spec, "engine": "pybullet"}
    assert episode_stem(spec) == episode_stem(bullet).replace("scene_push_", "scene_push_mujoco_")
    assert episode_stem(bullet) == episode_stem({k: v for k, v in spec.items() if k != "engine"})


def test_run_scene_writes_a_phase_never_run_as_null(tmp_path: Path, monkeypatch, capsys) -> None:
    # an episode whose manipulation never ran has a NaN share of it; --out and --json must still
    # write strict JSON (null), not fail after the campaign has run
    import missions._scene_cli as scene_cli
    import missions.campaigns as campaigns

    def episodes(specs, url, **kw):
        return [
            {**sp, "task": "scene", "success": False, "reason": "stance not reached", "error": None}
            | {"learned_share": {"approach": 0.9, "manipulation": float("nan")}, "objects": 1, "goal_object": "box"}
            for sp in specs
        ]

    monkeypatch.setattr(campaigns, "run_episodes", episodes)
    monkeypatch.setattr(scene_cli, "_scene_memory", lambda args: ("sqlite:///unused.db", tmp_path / "m.scene.json"))
    out = tmp_path / "run.json"
    code = main(
        ["run", "scene", "--seeds", "1005", "--action", "pick-up", "--out", str(out), "--json", "--no-progress"]
    )
    assert code == 0
    doc = json.loads(out.read_text())
    assert doc["episodes"][0]["learned_share"] == {"approach": 0.9, "manipulation": None}
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1])["episodes"][0]["seed"] == 1005
