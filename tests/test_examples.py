"""The examples run as a user would run them."""

from __future__ import annotations

import runpy
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def test_quickstart_runs_twice_idempotently(tmp_path, capsys, monkeypatch):
    url = f"sqlite:///{tmp_path / 'skills.db'}"
    monkeypatch.setattr(sys, "argv", ["quickstart.py", url])
    for expected in ("6 new, 0 already stored", "0 new, 6 already stored"):
        with pytest.raises(SystemExit) as exit_info:
            runpy.run_path(str(EXAMPLES / "quickstart.py"), run_name="__main__")
        assert exit_info.value.code == 0
        out = capsys.readouterr().out
        assert expected in out
        assert "fallback=True, differs=('phase',)" in out


def test_residual_skill_runs_the_learned_skill_as_the_base_policy(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(sys, "argv", ["residual_skill.py", f"sqlite:///{tmp_path / 'skills.db'}"])
    with pytest.raises(SystemExit) as exit_info:
        runpy.run_path(str(EXAMPLES / "residual_skill.py"), run_name="__main__")
    assert exit_info.value.code == 0
    out = capsys.readouterr().out
    assert "models trained from 2 scripted demonstrations" in out
    assert "learned skill alone: success=True return=1" in out
    assert "skill + residual (exploration noise 0.05): success=" in out
