"""The general DMP extensions (phase stopping, goal adaptation) and the learned share."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cogskills import Demonstration
from cogskills.execution import PhaseStopping, RunLog, goal_shift, learned_share
from cogskills.reports import learned_share_table, run_markdown, run_summary
from cogskills.skills import AttractorDMP
from cogskills.validation import ValidationError


# --------------------------------------------------------------------------- phase stopping
def test_pace_is_ijspeerts_formula():
    ps = PhaseStopping([0.02, 0.1], gain=2.0)
    assert ps.update(None, [0.0, 0.0], 0.1) == 1.0  # nothing commanded yet
    e = math.hypot(0.01 / 0.02, 0.05 / 0.1)
    assert ps.update([0.01, 0.05], [0.0, 0.0], 0.1) == pytest.approx(1.0 / (1.0 + 2.0 * e * e))
    assert ps.update([0.3, 0.2], [0.3, 0.2], 0.1) == 1.0  # tracked: the learned pace again


@settings(max_examples=50, deadline=None)
@given(st.floats(0.0, 0.5), st.floats(0.0, 0.5))
def test_pace_falls_as_the_error_grows(a, b):
    ps = PhaseStopping([0.02])
    lo, hi = sorted((a, b))
    r_lo = ps.update([lo], [0.0], 0.1)
    r_hi = ps.update([hi], [0.0], 0.1)
    assert 0.0 < r_hi <= r_lo <= 1.0


def test_pace_wraps_angles_and_skips_infinite_scales():
    ps = PhaseStopping([0.1, math.inf], angular=[True, False])
    # 2 pi - 0.01 apart is 0.01 rad; the second DoF is left out whatever its error
    assert ps.error([2 * math.pi - 0.005, 5.0], [0.005, 0.0]) == pytest.approx(0.1, rel=1e-6)


def test_smoothing_filters_the_pace():
    ps = PhaseStopping([0.01], smoothing=1.0)
    r = ps.update([0.1], [0.0], 0.1)  # target pace 1/101, reached only after a few time constants
    assert r == pytest.approx(1.0 + (1.0 / 101.0 - 1.0) * (1.0 - math.exp(-0.1)))
    for _ in range(300):  # 30 time constants
        r = ps.update([0.1], [0.0], 0.1)
    assert r == pytest.approx(1.0 / 101.0, rel=1e-3)
    ps.reset()
    assert ps.rate == 1.0


@pytest.mark.parametrize(
    "kw, match",
    [
        ({"scale": [0.0]}, "scale must"),
        ({"scale": [[0.1]]}, "scale must"),
        ({"scale": [0.1], "gain": -1.0}, "gain"),
        ({"scale": [0.1], "smoothing": -1.0}, "smoothing"),
        ({"scale": [0.1, 0.1], "angular": [True]}, "angular"),
    ],
)
def test_bad_settings_are_refused(kw, match):
    with pytest.raises(ValidationError, match=match):
        PhaseStopping(**kw)


# --------------------------------------------------------------------------- goal adaptation
def test_goal_shift_moves_the_whole_movement_onto_the_sensed_goal():
    t = np.linspace(0.0, 4.0, 201)
    s = np.linspace(0.0, 1.0, 201)
    x = np.column_stack([s, 0.4 * (10 * s**3 - 15 * s**4 + 6 * s**5)])  # DoF 1 ends at 0.4
    dmp = AttractorDMP(8, 20.0, 100.0).fit(
        [Demonstration(t, x, action="push", object="box", grasp="front", dof_names=["a", "b"])]
    )
    sensed_goal = 0.9
    dmp.reset()
    pos, vel = np.zeros(2), np.zeros(2)
    for _ in range(int(2 * dmp.duration_ / 0.02)):
        seen = goal_shift(pos, 1, sensed_goal, float(dmp.goal_[1]))
        cmd, vel = dmp.step(seen, vel, 0.02)
        pos = pos + vel * 0.02  # a robot that follows the velocity set-point
    assert pos[1] == pytest.approx(sensed_goal, abs=0.02)
    assert pos[0] == pytest.approx(dmp.goal_[0], abs=0.02)
    with pytest.raises(ValidationError, match="index"):
        goal_shift(pos, 5, 0.0, 0.0)


# --------------------------------------------------------------------------- learned share
def test_learned_share_oracle():
    u = np.array([0.1, 0.0, 0.0, 0.0])
    assert learned_share((u, u), (u, u)) == 1.0
    # the older call: the model's set-points are "model", the rest of the command "hand_written"
    half = learned_share((0.5 * u, u), (u, u))  # |model| = 0.1 sqrt 2, |rest| = 0.05
    assert half == pytest.approx(0.1 * math.sqrt(2) / (0.1 * math.sqrt(2) + 0.05))
    assert learned_share((u, None), (u, None)) == 1.0  # a channel None on both sides is zeros
    assert learned_share((u, u), None) == 0.0  # not the model's command
    assert learned_share((-u, -u), (u, u)) == pytest.approx(1 / 3)  # |rest| = 2 |model|
    z = np.zeros(4)
    assert learned_share((z + 0.001, z), (z, z)) == 0.0  # at rest (below SHARE_EPS): no share
    # the parts: model and coupling are the learned share
    parts = {"model": np.r_[0.3, 0, 0, 0, 0, 0, 0, 0], "coupling": np.r_[0, 0.1, 0, 0, 0, 0, 0, 0]}
    parts["tracking"] = np.r_[0, 0, 0, 0, 0.0, 0.3, 0.4, 0]  # norm 0.5
    assert learned_share(parts) == pytest.approx(0.4 / 0.9)


def _log_with_share(shares):
    log = RunLog()
    for phase, s in shares:
        log.tick(t=len(log) * 0.1, phase=phase, learned_share=s)
    return log


def test_run_log_means_the_share_per_phase_and_survives_a_round_trip(tmp_path):
    log = _log_with_share([(0, 1.0), (0, 0.5), (1, 0.9), (1, 0.7), (2, math.nan)])
    assert log.learned_share() == pytest.approx({"approach": 0.75, "reach": 0.8})
    log.save(tmp_path / "run")
    back = RunLog.load(tmp_path / "run")
    assert back.learned_share() == pytest.approx({"approach": 0.75, "reach": 0.8})
    summary = run_summary(back)
    assert summary["phases"]["reach"]["learned_share"] == pytest.approx(0.8)
    assert math.isnan(summary["phases"]["manipulation"]["learned_share"])
    page = run_markdown(summary)
    assert "learned share" in page and "80.0 %" in page


def test_campaign_table_of_the_share():
    res = [
        {"task": "valve", "learned_share": {"approach": 1.0, "reach": 0.8}},
        {"task": "valve", "learned_share": {"reach": 0.6}},
        {"task": "pick", "learned_share": {"manipulation": 0.9, "approach": 0.95}},
        {"task": "pick", "error": "boom", "learned_share": {"approach": 0.0}},
        {"task": "pick"},
    ]
    table = learned_share_table(res)
    assert table == {
        "valve": pytest.approx({"approach": 1.0, "reach": 0.7}),
        "pick": pytest.approx({"approach": 0.95, "manipulation": 0.9}),
    }
    assert list(table["pick"]) == ["approach", "manipulation"]  # phases in chain order
