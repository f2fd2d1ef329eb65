"""The tasks' named states and typed fit records: one formula, old records load."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cogskills.geometry import euler_to_matrix, rot_z, wrap_angle
from cogskills.tasks.pick import PickMetrics, PickState
from cogskills.tasks.valve import ValveMetrics, ValveState
from cogskills.tasks.valve.metrics import DMPFit
from cogskills.tasks.valve.state import DOF_NAMES, EE_ROLL, VEHICLE_YAW
from cogskills.validation import ValidationError


def test_the_valve_state_is_the_valve_frame_of_the_poses():
    R = rot_z(0.4)
    o = np.array([1.0, -0.5, 0.2])
    veh = np.array([0.2, 0.3, -0.1, 0.0, 0.0, 2.9])
    ee = np.array([0.8, -0.2, 0.1, 0.3, -0.2, 1.1])
    st = ValveState.from_frame(veh, ee, o, R)
    x = st.as_array()
    assert x.shape == (len(DOF_NAMES),)
    np.testing.assert_allclose(x[:3], R.T @ (veh[:3] - o))
    assert x[VEHICLE_YAW] == pytest.approx(float(wrap_angle(2.9 - 0.4)))
    z = R.T @ euler_to_matrix(ee[3:])[:, 2]
    assert x[EE_ROLL] == pytest.approx(math.atan2(-z[1], z[2]))
    back = ValveState.from_array(x)
    np.testing.assert_array_equal(back.as_array(), x)


def test_the_pilot_and_the_skill_share_the_formula():
    """scenarios.expert records its rows with ValveState, as the skill logs its task state."""
    from scenarios import expert

    assert expert.DOF_NAMES == DOF_NAMES and expert.ValveState is ValveState


def test_the_pick_state_is_joints_then_tip():
    st = PickState.from_sensed([0.1, 0.2, 0.3, 0.4, 9.0], [1.0, 2.0, 3.0, 0.0, 0.0, 0.0])
    np.testing.assert_array_equal(st.as_array(), [0.1, 0.2, 0.3, 0.4, 1.0, 2.0, 3.0])
    np.testing.assert_array_equal(PickState.from_array(st.as_array()).tip, [1.0, 2.0, 3.0])
    np.testing.assert_array_equal(PickState.stack([[0, 1, 2, 3]], [[4, 5, 6]]), [[0, 1, 2, 3, 4, 5, 6]])


#: a pick record as the trainers have always stored it
_OLD_PICK = {
    "n_demos": 4,
    "n_components": 3,
    "outputs": ["distance", "theta[0]", "rel_x", "rel_y", "rel_z"],
    "rmse_per_output": [0.01, 0.02, 0.003, 0.004, 0.005],
    "duration_mean": 4.25,
    "duration_std": 0.5,
    "grasp_in_object": [0.0, 0.01, 0.05],
    "grasp_in_object_std": [0.001, 0.002, 0.003],
    "grasp_n": 4,
    "push_advance": 0.26,
    "push_advance_min": 0.24,
    "object_extent": [0.1, 0.2],
}


def test_an_old_pick_record_loads_and_writes_back_the_same():
    m = PickMetrics.from_json(_OLD_PICK)
    assert m.duration_mean == 4.25 and m.grasp_in_object == (0.0, 0.01, 0.05) and m.push_advance_min == 0.24
    assert m.to_json() == _OLD_PICK and list(m.to_json()) == list(_OLD_PICK)
    short = {k: _OLD_PICK[k] for k in ("n_demos", "duration_mean")}
    assert PickMetrics.from_json(short).to_json() == short
    assert PickMetrics.from_json({**short, "note": "kept"}).to_json() == {**short, "note": "kept"}
    empty = PickMetrics.from_json(None)
    assert empty.duration_mean is None and empty.grasp_in_object is None and empty.to_json() == {}


@pytest.mark.parametrize(
    "record,match",
    [
        ({"grasp_in_object": [0.0, 1.0]}, "grasp_in_object must be 3 finite numbers"),
        ({"push_advance": -0.1}, "push_advance must be a positive number"),
        ({"push_advance_min": True}, "push_advance_min must be a positive number"),
    ],
)
def test_a_bad_pick_record_is_refused(record, match):
    with pytest.raises(ValidationError, match=match):
        PickMetrics.from_json(record)


def test_a_pick_leaf_without_its_duration_replays_in_the_default():
    from cogskills.tasks.pick.skill import DEFAULT_DURATION

    assert DEFAULT_DURATION == 3.0


_FIT = {"n_demos": 3, "rollout_rmse_median": 0.02, "final_error_median": 0.01, "duration_mean": 12.5}


def test_old_valve_records_load_and_write_back_the_same():
    single = {"level": "none", **_FIT}
    assert ValveMetrics.from_json(single).to_json() == single
    assert ValveMetrics.from_json(single).fit == DMPFit(3, 0.02, 0.01, 12.5)
    pdmp = {"groups": {"none": _FIT, "high": _FIT}, "levels": ["none", "high"], "regimes": [[0, 0, 0], [0, 8.5, 0]]}
    m = ValveMetrics.from_json(pdmp)
    assert m.levels == ("none", "high") and m.regimes[1] == (0.0, 8.5, 0.0)
    assert m.to_json() == pdmp
    with pytest.raises(ValidationError, match="lacks 'rollout_rmse_median'"):
        ValveMetrics.from_json({"level": "none", "n_demos": 3})
    with pytest.raises(ValidationError, match="either groups"):
        ValveMetrics()
