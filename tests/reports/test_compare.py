"""``cogskills report compare A B``: two results folders side by side, run as a user runs it."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from cogskills.reports import success_rate
from tests.memory._cli import cli, refused


def _results(folder: Path, *, valve_high: list[bool], commit: str, errors: int = 0, lasa_rmse: float = 3.0) -> Path:
    """A results folder as ``cogskills pipeline --autonomy`` writes it (its two JSON files)."""
    folder.mkdir(parents=True)
    calm = [True] * 6
    counts: dict[str, Any] = {
        "valve": {"pdmp": {"none": success_rate(calm), "high": success_rate(valve_high)}},
        "pick": {
            "cells": {"pick-up/box/top": success_rate([True, True, False])},
            "demonstrated": success_rate([True, True, False]),
            "fallback": None,
        },
        "precision_per_frame": {"object": {"successes": 950, "trials": 1000, "rate": 0.95, "ci95": None, "streams": 4}},
        "precision_filtered": {},
    }
    autonomy = {
        "valve": {"pdmp": {lv: e["rate"] for lv, e in counts["valve"]["pdmp"].items()}},
        "pick": {"cells": {"pick-up/box/top": 2 / 3}, "demonstrated": 2 / 3, "fallback": None},
        "precision_per_frame": {"object": 0.95},
        "precision_filtered": {},
        "episodes": 12,
        "errors": errors,
        "episodes_per_minute": 4.0,
        "demonstrations": {"registered": 8},
        "counts": counts,
        "provenance": {
            "version": "0.1.0",
            "commit": commit,
            "dirty": False,
            "date": "2026-01-02T03:04:05+00:00",
            "seeds": {"base": 0},
            "versions": {"cogskills": "0.1.0"},
        },
    }
    summary = {"job": "lasa", "seed": 0, "metrics": {"gmr": {"median_rmse": lasa_rmse, "median_final": 0.3}}}
    (folder / "autonomy.json").write_text(json.dumps(autonomy))
    (folder / "summary.json").write_text(json.dumps(summary))
    return folder


def test_two_folders_side_by_side_with_counts_intervals_and_the_difference(tmp_path: Path) -> None:
    a = _results(tmp_path / "a", valve_high=[True] * 5 + [False], commit="a" * 40)
    b = _results(tmp_path / "b", valve_high=[True] * 6, commit="b" * 40, errors=1, lasa_rmse=2.5)
    p = cli("report", "compare", str(a), str(b))
    assert p.returncode == 0, p.stderr
    out = p.stdout
    assert f"A = {a}: commit aaaaaaaaaaaa" in out and f"B = {b}: commit bbbbbbbbbbbb" in out
    row = next(line for line in out.splitlines() if line.startswith("pdmp, high current"))
    assert "83.3 % (5 / 6; 95 % CI 43.6-97.0 %)" in row
    assert "100.0 % (6 / 6; 95 % CI 61.0-100.0 %)" in row
    assert row.rstrip().endswith("+16.7 pp")
    assert "+0.0 pp" in next(line for line in out.splitlines() if line.startswith("pdmp, none current"))
    assert "95.0 % (950 / 1000)" in out, "frame precisions show their counts"
    errors = next(line for line in out.splitlines() if line.startswith("episodes ended in an error"))
    assert errors.split()[-1] == "+1"
    assert next(line for line in out.splitlines() if line.startswith("GMR mean error")).split()[-1] == "-0.5"

    p = cli("report", "compare", str(a), str(b), "--json")
    assert p.returncode == 0, p.stderr
    doc = json.loads(p.stdout)
    valve = next(t for t in doc["tables"] if t["title"].startswith("Valve"))
    high = next(r for r in valve["rows"] if r["metric"] == "pdmp, high current")
    assert (high["a"]["successes"], high["a"]["trials"], high["b"]["successes"]) == (5, 6, 6)
    assert abs(high["difference"] - 1 / 6) < 1e-12


def test_the_comparison_pages_are_written_and_escaped(tmp_path: Path) -> None:
    evil = "<script>alert(1)</script>"
    a = _results(tmp_path / "a", valve_high=[True, False], commit=evil)
    b = _results(tmp_path / "b", valve_high=[True, True], commit="b" * 40)
    doc = json.loads((a / "autonomy.json").read_text())
    doc["counts"]["pick"]["cells"][evil] = success_rate([True])
    (a / "autonomy.json").write_text(json.dumps(doc))
    out = tmp_path / "cmp"
    p = cli("report", "compare", str(a), str(b), "--out", str(out))
    assert p.returncode == 0, p.stderr
    page = (out / "compare.html").read_text()
    assert "<script>" not in page and "&lt;script&gt;" in page
    assert "http://" not in page and "https://" not in page, "the page loads nothing"
    assert "50.0 % (1 / 2; 95 % CI" in page and "+50.0 pp" in page
    assert "<script>" not in (out / "compare.md").read_text()
    assert json.loads((out / "compare.json").read_text())["b"]["commit"] == "b" * 40


def test_results_without_counts_are_compared_by_their_fractions(tmp_path: Path) -> None:
    a = _results(tmp_path / "a", valve_high=[True, False], commit="a" * 40)
    doc = json.loads((a / "autonomy.json").read_text())
    del doc["counts"], doc["provenance"]
    (a / "autonomy.json").write_text(json.dumps(doc))
    b = _results(tmp_path / "b", valve_high=[True, True], commit="b" * 40)
    p = cli("report", "compare", str(a), str(b))
    assert p.returncode == 0, p.stderr
    row = next(line for line in p.stdout.splitlines() if line.startswith("pdmp, high current"))
    assert row.split()[3:5] == ["50.0", "%"] and row.rstrip().endswith("+50.0 pp")
    assert f"A = {a}: cogskills ?, date not recorded, seed 0" in p.stdout


def test_a_folder_that_is_not_a_results_folder_is_refused_in_one_line(tmp_path: Path) -> None:
    good = _results(tmp_path / "good", valve_high=[True], commit="a" * 40)
    empty = tmp_path / "empty"
    empty.mkdir()
    out = tmp_path / "never"
    refused(cli("report", "compare", str(good), str(empty), "--out", str(out)), str(empty), "not a results folder")
    refused(cli("report", "compare", str(tmp_path / "missing"), str(good)), "not a results folder")
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "autonomy.json").write_text("{not json")
    refused(cli("report", "compare", str(good), str(bad)), "autonomy.json", "not readable as JSON")
    (bad / "autonomy.json").write_text(json.dumps({"valve": ["not", "a", "table"]}))
    refused(cli("report", "compare", str(bad), str(good)), str(bad), "layout cogskills pipeline writes")
    assert not out.exists(), "nothing is written when an input is refused"
