"""Success rates carry their counts and a 95 % Wilson interval computed by SciPy."""

from __future__ import annotations

import json

import pytest

from cogskills.reports import pick_counts, rate_text, success_rate, valve_counts, wilson_interval


@pytest.mark.parametrize("k, n", [(5, 6), (0, 3), (3, 3), (1, 1), (47, 60)])
def test_the_interval_is_wilsons_as_statsmodels_computes_it(k: int, n: int) -> None:
    proportion = pytest.importorskip("statsmodels.stats.proportion")
    lo, hi = wilson_interval(k, n)
    ref_lo, ref_hi = proportion.proportion_confint(k, n, alpha=0.05, method="wilson")
    assert lo == pytest.approx(ref_lo, abs=1e-12) and hi == pytest.approx(ref_hi, abs=1e-12)
    assert 0.0 <= lo <= k / n <= hi <= 1.0


def test_five_of_six_is_shown_with_its_counts_and_interval() -> None:
    entry = success_rate([True, True, True, False, True, True])
    assert entry is not None
    assert (entry["successes"], entry["trials"]) == (5, 6) and entry["rate"] == pytest.approx(5 / 6)
    # Wilson 95 % for 5 / 6 (Newcombe 1998's method 3): 0.4365 to 0.9699
    assert entry["ci95"] == pytest.approx([0.43650, 0.96995], abs=5e-5)
    assert rate_text(entry) == "83.3 % (5 / 6; 95 % CI 43.6-97.0 %)"
    assert rate_text(entry, 0, interval=False) == "83 % (5 / 6)"
    json.dumps(entry, allow_nan=False)
    assert success_rate([]) is None and rate_text(None) == "-"


def test_campaign_counts_leave_errors_out_like_the_tables() -> None:
    valve = [
        {"strategy": "pdmp", "level": "high", "success": True},
        {"strategy": "pdmp", "level": "high", "success": False},
        {"strategy": "pdmp", "level": "high", "success": False, "error": "OSError: disk"},
        {"strategy": "pdmp", "level": "none", "success": False, "error": "x"},
    ]
    vc = valve_counts(valve)
    assert set(vc["pdmp"]) == {"high"}, "a level whose every episode failed to run has no rate"
    assert (vc["pdmp"]["high"]["successes"], vc["pdmp"]["high"]["trials"]) == (1, 2)
    cell = {"task": "pick", "action": "pick-up", "object": "box", "grasp": "top"}
    pick = [
        {**cell, "success": True},
        {**cell, "success": True, "fallback_cell": True},
        {**cell, "success": False, "error": "boom"},
    ]
    pc = pick_counts(pick)
    assert pc["cells"]["pick-up/box/top"]["trials"] == 2
    assert pc["demonstrated"]["trials"] == 1 and pc["fallback"]["trials"] == 1
    assert pick_counts([])["demonstrated"] is None
