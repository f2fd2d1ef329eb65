"""Precision per task family and on the robot's own streams (closed forms on small confusions)."""

from __future__ import annotations

import numpy as np
import pytest

from cogskills import ValidationError
from cogskills.reports import family_precision, robot_stream_counts, robot_stream_precision

PHASES = ("approach", "reach", "manipulation")


def _both(c):
    return {"per_frame": c, "filtered": c}


def test_family_precision_is_the_trace_over_the_frames_of_each_family():
    pick_obj = [[8, 2, 0], [1, 9, 0], [0, 3, 7]]  # 24 right of 30
    pick_phase_pf = [[5, 1, 0], [0, 4, 2], [0, 0, 8]]  # 17 of 20
    pick_phase_fl = [[6, 0, 0], [0, 6, 0], [0, 1, 7]]  # 19 of 20
    valve_regime = [[4, 0, 1], [0, 3, 2], [0, 0, 5]]  # 12 of 15
    out = family_precision(
        {
            "pick-up": {
                "object": _both(pick_obj),
                "phase": {"per_frame": pick_phase_pf, "filtered": pick_phase_fl},
            },
            "valve-turn": {"regime": _both(valve_regime), "object": _both([[15]]), "grasp": _both([[15]])},
        }
    )
    assert out["pick-up"]["per_frame"] == {"object": pytest.approx(24 / 30), "phase": pytest.approx(17 / 20)}
    assert out["pick-up"]["filtered"]["phase"] == pytest.approx(19 / 20)
    assert out["pick-up"]["counts"]["per_frame"]["object"] == [24, 30]
    assert out["pick-up"]["left_out"] == []
    assert out["valve-turn"]["per_frame"] == {"regime": pytest.approx(12 / 15)}
    # the valve's object and grasp have one state: nothing to tell apart, not scored
    assert out["valve-turn"]["left_out"] == ["grasp", "object"]
    # pooled as before, the valve's 30 trivially right frames would lift the object from 0.8 to 0.9
    assert (24 + 15) / (30 + 15) > out["pick-up"]["per_frame"]["object"] + 0.05


def test_a_variable_with_one_true_state_in_a_family_is_left_out_even_when_estimated_wrong():
    # every push frame's truth is "front"; a false "lateral" estimate still shows one true state
    out = family_precision({"push": {"grasp": _both([[7, 3], [0, 0]]), "action": _both([[10, 0], [0, 0]])}})
    assert out["push"]["left_out"] == ["action", "grasp"]
    assert out["push"]["per_frame"] == {} and out["push"]["filtered"] == {}
    # the given action is left out even with two states shown
    out = family_precision({"push": {"action": _both([[6, 1], [2, 5]]), "grasp": _both([[6, 1], [2, 5]])}})
    assert out["push"]["left_out"] == ["action"] and out["push"]["per_frame"]["grasp"] == pytest.approx(11 / 14)
    with pytest.raises(ValidationError, match="must be square"):
        family_precision({"push": {"grasp": _both([[1, 2, 3]])}})


def test_robot_stream_counts_ticks_and_logged_posteriors():
    est = [0, 0, np.nan, 1, 1, 2, 1]
    lab = ["approach", "approach", "approach", "approach", "reach", "manipulation", "manipulation"]
    events = [
        {"event": "context", "posterior": {"object": {"box": 0.7, "stone": 0.3}, "phase": {"approach": 1.0}}},
        {
            "event": "memory",
            "posterior": {
                "object": {"box": 0.2, "stone": 0.8},
                "grasp": {"top": 0.9, "lateral": 0.1},
                "grasp_decision": {"top": 0.3, "lateral": 0.7},
                "action": {"pick-up": 1.0},
            },
        },
        {"event": "phase", "posterior": {"object": {"stone": 1.0}}},  # not a context estimate
        {"event": "object at reach", "posterior": {"object": {"box": 0.9}}},
    ]
    c = robot_stream_counts(est, lab, events, {"object": "box", "grasp": "lateral", "action": "x"}, phases=PHASES)
    # ticks 0, 1, 4, 5 right; the NaN tick (no estimate) counts wrong
    assert c == {"phase": [4, 7], "object": [2, 3], "grasp": [1, 1]}
    with pytest.raises(ValidationError, match="label the same ticks"):
        robot_stream_counts(est[:3], lab, [], {}, phases=PHASES)


def test_robot_stream_precision_pools_episodes_per_family():
    def ep(fam, counts, truth, **kw):
        return {"robot_stream": {"family": fam, "counts": counts, "truth": truth}, **kw}

    eps = [
        ep("pick-up", {"phase": [80, 100], "object": [2, 3]}, {"object": "box", "regime": "none"}),
        ep("pick-up", {"phase": [50, 60], "object": [1, 1]}, {"object": "stone", "regime": "none"}),
        ep("valve-turn", {"phase": [9, 10], "object": [4, 4], "regime": [1, 4]}, {"object": "valve", "regime": "none"}),
        ep("valve-turn", {"phase": [5, 10], "object": [3, 3], "regime": [3, 3]}, {"object": "valve", "regime": "high"}),
        ep("valve-turn", {"phase": [0, 10]}, {}, error="boom"),  # not the robot's: skipped
        {"task": "valve"},  # no robot stream
    ]
    out = robot_stream_precision(eps)
    assert out["pick-up"]["precision"] == {"phase": pytest.approx(130 / 160), "object": pytest.approx(3 / 4)}
    assert out["pick-up"]["left_out"] == [] and out["pick-up"]["episodes"] == 2
    assert out["valve-turn"]["precision"] == {"phase": pytest.approx(14 / 20), "regime": pytest.approx(4 / 7)}
    assert out["valve-turn"]["left_out"] == ["object"] and out["valve-turn"]["counts"]["phase"] == [14, 20]
