"""``cogskills record``: the expert's demonstrations reach the memory and NPZ files."""

from __future__ import annotations

import json

import pytest

from cogskills.cli import main


def test_record_valve_registers_and_writes_npz(tmp_path, capsys):
    db = f"sqlite:///{tmp_path / 'mem.db'}"
    rc = main(
        [
            "record",
            "valve",
            "--attempts",
            "1",
            "--seed",
            "5",
            "--db",
            db,
            "--out",
            str(tmp_path / "out"),
            "--no-progress",
        ]
    )
    assert rc == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert summary["attempts"] == 1 and summary["registered"]["new"] == 1
    from cogskills.io import load
    from cogskills.memory import SkillMemory

    demo = load(summary["files"][0])[0]
    assert demo.action == "valve-turn" and demo.n_dofs == 8
    with SkillMemory(db) as mem:
        stored = list(mem.iter_demonstrations(action="valve-turn"))
    assert len(stored) == 1 and stored[0] == demo


@pytest.mark.parametrize(
    "argv, match",
    [
        (["record", "valve", "--current", "storm"], "unknown regime"),
        (["record", "valve", "--strategy", "sideways"], "unknown strategy"),
        (["record", "valve", "--valve", "9"], "--valve"),
        (["record", "pick", "--object", "rock"], "unknown object"),
        (["record", "pick", "--action", "valve-turn"], "pick-up or push"),
    ],
)
def test_record_bad_input_exits_2(argv, match, capsys):
    assert main(argv + ["--no-register", "--no-progress"]) == 2
    assert match in capsys.readouterr().err


def test_record_attempts_must_be_positive(capsys):
    with pytest.raises(SystemExit):
        main(["record", "valve", "--attempts", "0"])


def test_record_pick_runs_the_pick_expert(tmp_path, capsys):
    pytest.importorskip("scenarios.expert_pick")
    rc = main(
        [
            "record",
            "pick",
            "--object",
            "box",
            "--grasp",
            "top",
            "--attempts",
            "1",
            "--out",
            str(tmp_path),
            "--no-register",
            "--no-progress",
        ]
    )
    assert rc == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert summary["attempts"] == 1 and len(summary["files"]) == 1
