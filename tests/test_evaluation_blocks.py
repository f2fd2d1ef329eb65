"""The record of evaluation blocks: a block is measured once, a used one refused unless in-sample."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import pytest

_PATH = Path(__file__).resolve().parents[1] / "benchmarks" / "_blocks.py"


@pytest.fixture
def blocks(tmp_path, monkeypatch):
    spec = importlib.util.spec_from_file_location("_blocks_under_test", _PATH)
    mod = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, "_blocks_under_test", mod)  # its dataclass looks itself up there
    spec.loader.exec_module(mod)
    monkeypatch.setenv("COGSKILLS_EVALUATION_BLOCKS", str(tmp_path / "blocks.json"))
    monkeypatch.setattr(sys, "argv", ["campaigns.py", "--seeds", "2"])
    return mod


def test_a_block_is_measured_once(blocks, tmp_path):
    assert blocks.next_free() == 10_000
    b = blocks.claim("campaigns", None)
    assert (b.first, b.last, b.evaluation, b.in_sample) == (10_000, 10_099, True, False)
    blocks.record(b, {"valve_pdmp": {"none": 1.0}})
    rec = json.loads((tmp_path / "blocks.json").read_text())["blocks"]
    assert rec[0]["first"] == 10_000 and rec[0]["figures"] == {"valve_pdmp": {"none": 1.0}}
    assert rec[0]["command"].startswith("campaigns.py") and rec[0]["date"]
    with pytest.raises(SystemExit, match="10050-10149 was measured already.*--in-sample"):
        blocks.claim("papers", 10_050)
    assert blocks.next_free() == 10_100
    again = blocks.claim("campaigns", 10_000, in_sample=True)
    assert again.in_sample and again.as_json() == {"evaluation_block": [10_000, 10_099], "in_sample": True}
    assert blocks.claim("campaigns", None).first == 10_100


def test_development_seeds_are_neither_checked_nor_recorded(blocks, tmp_path):
    b = blocks.claim("campaigns", 7)
    assert not b.evaluation and b.as_json()["evaluation_block"] is None
    blocks.record(b, {"x": 1})
    assert not (tmp_path / "blocks.json").exists()


def test_seeds_outside_the_block_are_refused(blocks):
    with pytest.raises(SystemExit, match="outside the evaluation block"):
        blocks.claim("campaigns", 10_000, range(10_000, 10_150))
    assert blocks.claim("interpretation_sim", 20_000, [20_700], size=750).last == 20_749


def test_the_record_is_never_written_through_a_link(blocks, tmp_path):
    victim = tmp_path / "victim.txt"
    victim.write_text("keep\n")
    (tmp_path / "blocks.json").symlink_to(victim)
    with pytest.raises(SystemExit, match="symbolic link"):
        blocks.record(blocks.Block("sim", 10_000, 10_099, True, False), {})
    assert victim.read_text() == "keep\n"


def test_the_project_record_holds_the_spent_blocks():
    rec = json.loads(_PATH.with_name("evaluation_blocks.json").read_text())["blocks"]
    spent = {(b["first"], b["last"]) for b in rec}
    assert (10_000, 10_099) in spent and all(b["in_sample"] for b in rec if b["first"] == 10_000)
