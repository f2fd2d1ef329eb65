"""The ``teleop`` command: live (simulated) attempt -> recording, memory, NPZ; replay; bad input stores nothing."""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from cogskills.io import load as load_file
from cogskills.memory import SkillMemory
from missions._teleop_cli import add_commands, main


def _run(capsys, *argv):
    code = main(["teleop", *argv])
    out, err = capsys.readouterr()
    return code, out, err


def _count(url: str) -> int:
    with SkillMemory(url) as m:
        return len(m.demonstration_ids())


def test_add_commands_registers_teleop_valve_and_pick():
    parser = argparse.ArgumentParser(prog="cogskills")
    add_commands(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["teleop", "valve", "--input", "keyboard", "--current", "high", "--valve", "2"])
    assert (args.task, args.input, args.current, args.valve) == ("valve", "keyboard", "high", 2)
    args = parser.parse_args(["teleop", "pick", "--replay", "a.jsonl", "--replay", "b.jsonl", "--object", "stone"])
    assert args.task == "pick" and args.replay == ["a.jsonl", "b.jsonl"] and args.object == "stone"


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("teleop_cli")
    url = f"sqlite:///{tmp / 'skills.db'}"
    rec, out = tmp / "pick.jsonl", tmp / "npz"
    code = main(
        [
            "teleop",
            "pick",
            "--input",
            "simulated",
            "--seed",
            "3",
            "--operator",
            "ana",
            "--record",
            str(rec),
            "--db",
            url,
            "--out",
            str(out),
        ]
    )
    return code, tmp, url, rec, out


def test_a_live_attempt_is_recorded_stored_and_written(recorded, capsys):
    code, tmp, url, rec, out = recorded
    assert code == 0
    assert rec.exists() and json.loads(rec.read_text().splitlines()[0])["world"]["seed"] == 3
    with SkillMemory(url) as m:
        (stored,) = list(m.iter_demonstrations())
    assert stored.meta["operator"] == "ana" and stored.meta["input"] == "simulated"
    (npz,) = out.glob("*.npz")
    (from_file,) = load_file(npz)
    assert from_file == stored  # the NPZ round-trips through the importer
    readings = json.loads((out / (npz.stem + "_monitor.json")).read_text())
    assert len(readings["phase"]) == stored.n_samples and readings["phase"] == stored.phase.tolist()


def test_replaying_the_recording_gives_the_demonstration_already_stored(recorded, capsys):
    _, tmp, url, rec, _ = recorded
    capsys.readouterr()
    code, out, _ = _run(capsys, "pick", "--replay", str(rec), "--db", url)
    assert code == 0
    res = json.loads(out.strip().splitlines()[-1])
    (r,) = res["results"]
    assert r["kept"] and r["success"] and r["phases"] == ["approach", "reach", "manipulation"]
    assert r["registered"]["new"] == 0 and r["registered"]["duplicates"] == 1
    assert _count(url) == 1


@pytest.mark.parametrize(
    "argv,match",
    [
        (["valve", "--replay", "{rec}"], "was recorded in the pick world; replay it with cogskills teleop pick"),
        (["pick", "--replay", "{rec}", "--seed", "5"], "--seed 5 differs from the recording's seed 3"),
        (["pick", "--replay", "{rec}", "--record", "x.jsonl"], "--record writes a live input"),
        (["pick", "--replay", "{bad}"], "bad.jsonl:2: tool must be 4 finite numbers"),
        (["pick", "--replay", "{missing}"], "no such input script"),
        (["pick", "--input", "simulated", "--object", "rock"], "unknown object 'rock'"),
        (["valve", "--input", "simulated", "--valve", "7"], "Expected --valve between 0 and 3, got 7"),
        (["pick", "--input", "simulated", "--time-limit", "-1"], "Expected a positive --time-limit"),
        (["pick", "--replay", "{rec}", "--engine", "ode"], "--engine: the pick world has no 'ode' engine"),
        (["pick", "--replay", "{rec}", "--engine", "mujoco", "--gui"], "--gui: the mujoco pick world is headless"),
        (["pick", "--input", "gamepad", "--engine", "mujoco"], "--input gamepad drives the PyBullet GUI"),
        (["pick", "--input", "simulated", "--engine", "mujoco", "--screenshot", "x.png"], "set MUJOCO_GL=egl"),
    ],
)
def test_bad_input_exits_2_with_one_line_and_stores_nothing(recorded, capsys, monkeypatch, argv, match):
    for var in ("MUJOCO_GL", "DISPLAY", "WAYLAND_DISPLAY"):  # a headless machine
        monkeypatch.delenv(var, raising=False)
    _, tmp, url, rec, _ = recorded
    bad = tmp / "bad.jsonl"
    bad.write_text('{"t": 0}\n{"t": 0.1, "tool": [1, 2]}\n')
    before = _count(url)
    capsys.readouterr()
    args = [a.format(rec=rec, bad=bad, missing=tmp / "missing.jsonl") for a in argv]
    code, out, err = _run(capsys, *args, "--db", url)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("cogskills teleop: error: ")
    assert match in lines[0]
    assert _count(url) == before


@pytest.mark.parametrize("device", ["gamepad", "keyboard"])
def test_live_input_without_a_display_says_what_to_do(capsys, monkeypatch, tmp_path, device):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    code, _, err = _run(capsys, "pick", "--input", device, "--db", f"sqlite:///{tmp_path / 'm.db'}")
    assert code == 2 and f"--input {device} needs a display" in err and "--input simulated" in err


def test_module_entry_point_exits_2_on_bad_input(tmp_path):
    res = subprocess.run(
        [
            sys.executable,
            "-m",
            "missions._teleop_cli",
            "teleop",
            "pick",
            "--replay",
            str(tmp_path / "none.jsonl"),
            "--no-register",
        ],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert res.returncode == 2, res.stderr
    assert res.stderr.strip().splitlines()[-1].startswith("cogskills teleop: error: ")


SCRIPT = shutil.which("cogskills", path=str(Path(sys.executable).parent)) or shutil.which("cogskills")


@pytest.mark.skipif(SCRIPT is None, reason="the cogskills console script is not installed")
def test_a_pybullet_recording_replays_in_the_mujoco_world(recorded, tmp_path):
    """The installed script replays the operator's PyBullet input in the MuJoCo pick world: the same
    commands, another engine's physics, so another demonstration (stored as new, not a duplicate)."""
    pytest.importorskip("mujoco")
    _, _, _, rec, _ = recorded
    url = f"sqlite:///{tmp_path / 'mj.db'}"
    env = {**os.environ, "MPLBACKEND": "Agg"}
    env.pop("COGSKILLS_DB", None)
    argv = [str(SCRIPT), "teleop", "pick", "--replay", str(rec), "--engine", "mujoco", "--db", url]
    proc = subprocess.run(argv, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600, check=False)
    assert proc.returncode == 0, proc.stderr[-2000:]
    (r,) = json.loads(proc.stdout.strip().splitlines()[-1])["results"]
    assert r["seed"] == 3 and r["samples"] > 100
    assert r["kept"] and r["registered"]["new"] == 1
    with SkillMemory(url) as m_mj, SkillMemory(recorded[2]) as m_pb:
        (mj,) = list(m_mj.iter_demonstrations())
        (pb,) = list(m_pb.iter_demonstrations())
    assert mj != pb  # the same script in another engine's world: not the same demonstration
