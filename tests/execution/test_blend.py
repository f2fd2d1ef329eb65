"""Regime-blended DMPs (the p-DMP of the executor), frames and the canonical pick form."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from cogskills import ValidationError, model_from_data
from cogskills.execution import RegimeDMP, canonical_pick_demo, euler_to_matrix, influences, tool_roll
from cogskills.skills import AttractorDMP

from ._synthetic import pick_demo, valve_demo

vec = st.lists(st.floats(-20, 20), min_size=3, max_size=3)


@given(st.lists(vec, min_size=1, max_size=5), vec)
def test_influences_sum_to_one(regimes, q):
    m = influences(q, np.array(regimes))
    assert m.shape == (len(regimes),)
    assert np.all(m >= 0) and abs(m.sum() - 1.0) < 1e-9


def test_influences_exact_match_and_equal_distances():
    r = np.array([[0.0, 0, 0], [0, 8.5, 0]])
    assert influences([0, 8.5, 0], r)[1] > 1 - 1e-6
    np.testing.assert_allclose(influences([0, 4.25, 0], r), [0.5, 0.5])
    np.testing.assert_allclose(influences([3.0, 1, 2], r[:1]), [1.0])


def test_influences_validation():
    with pytest.raises(ValidationError, match="Expected q with 3 elements"):
        influences([1.0, 2.0], np.zeros((2, 3)))


@pytest.fixture(scope="module")
def groups():
    rng = np.random.default_rng(0)
    calm = [valve_demo(rng, "none").phase_slice("approach") for _ in range(3)]
    high = [valve_demo(rng, "high").phase_slice("approach") for _ in range(3)]
    return AttractorDMP(8).fit(calm), AttractorDMP(8).fit(high)


def test_blend_of_one_group_is_that_dmp(groups):
    """Oracle: a one-group blend steps exactly like the group's own DMP."""
    a = groups[0]
    model = RegimeDMP([a], [[0.0, 0.0, 0.0]])
    x0 = a.mu_[0] + 0.05
    got = model.rollout(x0, [5.0, 1.0, 0.0], dt=0.05, horizon=3.0)
    a.reset(a.duration_)
    x, xd, ref = x0.copy(), np.zeros_like(x0), [x0.copy()]
    for _ in range(60):
        _, xd = a.step(x, xd, 0.05)
        x = x + xd * 0.05
        ref.append(x.copy())
    np.testing.assert_allclose(got, np.array(ref), atol=1e-12)


def test_blend_follows_the_nearest_group(groups):
    model = RegimeDMP(list(groups), [[0.0, 0.0, 0.0], [0.0, -8.5, 0.0]], ["none", "high"])
    x0 = np.array([-2.4, 0.1, 0.0, 0.0, -1.8, 0.1, 0.0, 0.0])
    calm = model.rollout(x0, [0, 0, 0], horizon=12.0)
    high = model.rollout(x0, [0, -8.5, 0], horizon=12.0)
    assert abs(calm[-1, 3]) < 0.05 and high[-1, 3] > 0.4  # vehicle yaw: perpendicular vs angled
    assert model.duration([0, -8.5, 0]) == pytest.approx(groups[1].duration_, rel=1e-6)


def test_round_trip_gives_the_same_rollout(groups):
    model = RegimeDMP(list(groups), [[0.0, 0.0, 0.0], [0.0, -8.5, 0.0]], ["none", "high"])
    back = model_from_data(model.to_data())
    x0 = np.array([-2.4, 0.1, 0.0, 0.0, -1.8, 0.1, 0.0, 0.0])
    np.testing.assert_array_equal(model.rollout(x0, [0, -4, 0], horizon=5.0), back.rollout(x0, [0, -4, 0], horizon=5.0))
    assert back.labels == ["none", "high"]


def test_regime_dmp_validation(groups):
    with pytest.raises(ValidationError, match="at least one group"):
        RegimeDMP([], np.zeros((0, 3)))
    with pytest.raises(ValidationError, match="one per DMP"):
        RegimeDMP(list(groups), [[0.0, 0.0, 0.0]])


def test_canonical_pick_mirrors_lateral_side():
    rng = np.random.default_rng(1)
    d = pick_demo(rng, grasp="lateral", side=-1.0)
    c = canonical_pick_demo(d)
    assert c.dof_names == ("rel_x", "rel_y", "rel_z")
    i0 = int(np.flatnonzero(d.phase == "manipulation")[0])
    ee = d.x[:, 4:7]
    np.testing.assert_allclose(c.x[:, 1], -(ee[:, 1] - ee[np.argmin(d.features["distance"][i0:i0 + 20, 0]) + i0, 1]))
    np.testing.assert_allclose(c.features["theta"][:, 0], -d.features["theta"][:, 0])
    with pytest.raises(ValidationError, match="needs DoF 'ee_x'"):
        canonical_pick_demo(valve_demo(rng).__class__(d.t, d.x[:, :3], action="pick-up", object="box", grasp="top"))


@given(st.floats(-3.0, 3.0))
def test_tool_roll_inverts_a_pure_roll(r):
    assert tool_roll(euler_to_matrix(np.array([r, 0.0, 0.0])), np.eye(3)) == pytest.approx(r, abs=1e-9)


def test_canonical_push_uses_the_contact_where_manipulation_starts():
    rng = np.random.default_rng(2)
    d = pick_demo(rng, action="push", grasp="front")
    c = canonical_pick_demo(d)
    i0 = int(np.flatnonzero(d.phase == "manipulation")[0])
    np.testing.assert_allclose(c.x[i0], 0.0, atol=1e-12)
