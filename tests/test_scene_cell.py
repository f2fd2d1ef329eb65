"""The campaigns benchmark's open-scene cell: its sub-cells' sizes, seeds and specs (no episode run)."""

from __future__ import annotations

import importlib
from pathlib import Path

import pytest

_BENCH = Path(__file__).resolve().parents[1] / "benchmarks"


@pytest.fixture
def cell(monkeypatch):
    monkeypatch.syspath_prepend(str(_BENCH))
    return importlib.import_module("_scene_cell")


def _args(cell, *argv):
    import argparse

    ap = argparse.ArgumentParser()
    cell.add_arguments(ap)
    return ap.parse_args(list(argv))


def test_each_sub_cell_is_sized_by_its_flag_or_the_scene_seeds(cell):
    counts = cell.scene_counts(_args(cell, "--scene-seeds", "4", "--scene-moderate", "2", "--scene-fallback", "0"))
    assert counts == {"pick1": 4, "pick3": 4, "push": 4, "moderate": 2, "fallback": 0}
    assert set(cell.scene_counts(_args(cell)).values()) == {0}  # the cell skipped by default
    with pytest.raises(SystemExit):
        cell.scene_counts(_args(cell, "--scene-push", "-1"))


def test_the_plan_marks_every_spec_and_fixes_the_object_counts(cell):
    counts = {"pick1": 3, "pick3": 2, "push": 2, "moderate": 2, "fallback": 2}
    seeds = cell.scene_seeds(counts, 700)  # development seeds
    plan = cell.scene_plan(seeds)
    assert [sp["seed"] for sp in plan["pick-up_1"]] == [700, 701, 702]
    assert {sp["objects"] for sp in plan["pick-up_1"]} == {1} and {sp["objects"] for sp in plan["pick-up_3"]} == {3}
    assert {sp["action"] for sp in plan["push"]} == {"push"} and "objects" not in plan["push"][0]
    assert sorted((sp["action"], sp["level"]) for sp in plan["moderate"]) == [
        ("pick-up", "moderate"),
        ("pick-up", "moderate"),
        ("push", "moderate"),
        ("push", "moderate"),
    ]
    assert all(sp["subcell"] == sub for sub, specs in plan.items() for sp in specs)
    assert all(sp["context"] == "inferred" for specs in plan.values() for sp in specs)


def test_the_fallback_scenes_lead_to_the_empty_cells(cell):
    from scenarios._scene_layout import draw_layout
    from scenarios._scene_rule import teacher_grasp

    seeds = cell.scene_seeds({"pick1": 0, "pick3": 0, "push": 0, "moderate": 0, "fallback": 3}, 700)
    fb = cell.scene_plan(seeds)["fallback"]
    assert len(fb) == 3 * len(cell.SCENE_EMPTY_CELLS)
    for sp in fb:
        lay = draw_layout(sp["seed"], objects=sp["objects"], action=sp["action"])
        assert [sp["action"], lay.mission.object, teacher_grasp(lay).chosen] == sp["empty_cell"]
    # the first such seeds of the block: a skipped seed does not lead there
    first = seeds["fallback"]["pick-up/box/top"]
    skipped = [s for s in range(700, first[-1]) if s not in first]
    assert skipped and not any(cell.leads_to(s, cell.SCENE_EMPTY_CELLS[0]) for s in skipped)


def test_the_campaigns_benchmark_takes_the_cell_flags(cell):
    campaigns = importlib.import_module("campaigns")
    args = campaigns._parser().parse_args(["--scene-seeds", "5", "--scene-pick3", "7"])
    assert cell.scene_counts(args)["pick3"] == 7 and cell.scene_counts(args)["push"] == 5
