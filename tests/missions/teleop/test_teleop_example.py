"""examples/teleop_replay.py runs as a user would run it: record, replay, register, train, run."""

from __future__ import annotations

import runpy
import sys
from pathlib import Path

import pytest

EXAMPLE = Path(__file__).resolve().parents[3] / "examples" / "teleop_replay.py"


def test_the_teleop_example_goes_from_recordings_to_an_autonomous_pick(tmp_path, capsys, monkeypatch):
    url = f"sqlite:///{tmp_path / 'skills.db'}"
    monkeypatch.setattr(sys, "argv", [str(EXAMPLE), url])
    with pytest.raises(SystemExit) as exit_info:
        runpy.run_path(str(EXAMPLE), run_name="__main__")
    out = capsys.readouterr().out
    assert exit_info.value.code == 0, out
    assert out.count("done, success=True") == 2
    assert "registered 2 new, 0 already stored" in out
    assert "pick-up/box/top/reach" in out
    assert "autonomous run in world 77: completed, success=True" in out
