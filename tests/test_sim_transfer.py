"""benchmarks/sim_transfer.py: every engine pair meets the same valve episodes."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

_DIR = Path(__file__).resolve().parents[1] / "benchmarks"


@pytest.fixture
def transfer(monkeypatch):
    monkeypatch.syspath_prepend(str(_DIR))  # the script imports _blocks from beside itself
    spec = importlib.util.spec_from_file_location("sim_transfer_under_test", _DIR / "sim_transfer.py")
    mod = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, "sim_transfer_under_test", mod)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.parametrize("attempts", [2, 4, 6])
def test_specs_are_attempts_per_level_and_distinct_worlds(transfer, attempts):
    levels = ("none", "moderate", "high")
    specs = transfer._specs(800, attempts, levels)
    assert [sp["level"] for sp in specs] == [lv for lv in levels for _ in range(attempts)]
    assert len({sp["world_seed"] for sp in specs}) == len(specs)
    assert {sp["strategy"] for sp in specs} == {"pdmp"} and all("engine" not in sp for sp in specs)
    assert {(sp["world_seed"] - 10_000) // 1000 for sp in specs} == {800}  # campaign seed 800's worlds
    assert transfer._specs(800, attempts, levels) == specs  # the same episodes for every engine pair


def test_failures_are_counted_by_level_and_reason(transfer):
    res = [
        {"level": "high", "success": False, "reason": "timeout"},
        {"level": "high", "success": False, "reason": "timeout"},
        {"level": "none", "success": False, "reason": "slip", "error": "boom"},
        {"level": "none", "success": True, "reason": "success"},
    ]
    assert transfer._failures(res) == {"high:timeout": 2, "none:error": 1}


def test_attempts_below_one_are_refused_before_any_world(transfer, tmp_path, monkeypatch):
    monkeypatch.setenv("COGSKILLS_EVALUATION_BLOCKS", str(tmp_path / "blocks.json"))
    with pytest.raises(SystemExit, match="--attempts"):
        transfer.main(["--first-seed", "800", "--attempts", "0"])
    assert not (tmp_path / "blocks.json").exists()


def test_pick_specs_are_attempts_per_cell_in_distinct_worlds(transfer):
    cells = transfer._cells(None)
    specs = transfer._pick_specs(802, 2, cells)
    assert [(sp["action"], sp["object"], sp["grasp"]) for sp in specs] == [c for c in cells for _ in range(2)]
    assert len({sp["world_seed"] for sp in specs}) == len(specs)
    assert all(sp["task"] == "pick" and "engine" not in sp for sp in specs)
    assert transfer._pick_specs(802, 2, cells) == specs  # the same episodes for every engine pair
    assert transfer._cells("pick-up/box/top,push/stone/front") == [
        ("pick-up", "box", "top"),
        ("push", "stone", "front"),
    ]


def test_pick_failures_are_counted_by_cell_and_reason(transfer):
    res = [
        {
            "task": "pick",
            "action": "pick-up",
            "object": "stone",
            "grasp": "front",
            "success": False,
            "reason": "timeout",
        },
        {"task": "pick", "action": "push", "object": "box", "grasp": "front", "success": True, "reason": "success"},
        {"task": "valve", "level": "none", "success": False, "reason": "slip"},
    ]
    assert transfer._failures(res) == {"pick-up/stone/front:timeout": 1, "none:slip": 1}


@pytest.mark.parametrize(
    "argv, match",
    [
        (["--tasks", "grasp"], "--tasks"),
        (["--pick-cells", "pick-up/stone/front"], "--pick-cells"),  # a cell the teacher does not demonstrate
        (["--pick-attempts", "0"], "--pick-attempts"),
    ],
)
def test_bad_pick_options_are_refused_before_any_world(transfer, tmp_path, monkeypatch, argv, match):
    monkeypatch.setenv("COGSKILLS_EVALUATION_BLOCKS", str(tmp_path / "blocks.json"))
    with pytest.raises(SystemExit, match=match):
        transfer.main(["--first-seed", "800", *argv])
    assert not (tmp_path / "blocks.json").exists()
