"""The regime blend the executor runs (a ParametricDMP weighting groups by 1/d^2), frames and the canonical pick form."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from cogskills import Demonstration, ValidationError, model_from_data
from cogskills.execution import canonical_pick_demo, euler_to_matrix, tool_roll
from cogskills.skills import AttractorDMP, ParametricDMP
from cogskills.skills._pdmp import influence_weights
from cogskills.testing import pick_demo, valve_demo

vec = st.lists(st.floats(-20, 20), min_size=3, max_size=3)


def influences(q, regimes):
    """Influences of the groups at ``regimes (J, P)`` for ``q (P,)``, weighted by 1/d^2."""
    d = np.linalg.norm(np.asarray(regimes, float) - np.asarray(q, float)[None, :], axis=1)
    return influence_weights(d, "inverse_square")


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


def test_influences_validation(groups):
    with pytest.raises(ValidationError, match="Expected q with 3 elements"):
        _blend(groups).influences([1.0, 2.0])


def _at(slices, regime):
    """The slices with their regime set to ``regime`` (the group's parameter exactly)."""
    return [
        Demonstration(
            s.t,
            s.x,
            action=s.action,
            object=s.object,
            grasp=s.grasp,
            dof_names=s.dof_names,
            angular=s.angular,
            phase=s.phase,
            regime=regime,
        )
        for s in slices
    ]


@pytest.fixture(scope="module")
def groups():
    rng = np.random.default_rng(0)
    calm = _at([valve_demo(rng, "none").phase_slice("approach") for _ in range(3)], [0.0, 0.0, 0.0])
    high = _at([valve_demo(rng, "high").phase_slice("approach") for _ in range(3)], [0.0, -8.5, 0.0])
    return calm, high


def _blend(groups, labels=("none", "high")):
    calm, high = groups
    return ParametricDMP(dmp=AttractorDMP(8), influence="inverse_square").fit(
        [*calm, *high], groups=[labels[0]] * len(calm) + [labels[1]] * len(high)
    )


def test_blend_of_one_group_is_that_dmp(groups):
    """Oracle: a one-group blend steps exactly like the group's own DMP."""
    a = AttractorDMP(8).fit(groups[0])
    model = ParametricDMP(dmp=AttractorDMP(8), influence="inverse_square").fit(groups[0])
    x0 = a.mu_[0] + 0.05
    got = model.rollout(x0, [5.0, 1.0, 0.0], dt=0.05, horizon=3.0)
    a.reset(a.duration_)
    x, xd, ref = x0.copy(), np.zeros_like(x0), [x0.copy()]
    for _ in range(60):
        _, xd = a.step(x, xd, 0.05)
        x = x + xd * 0.05
        ref.append(x.copy())
    np.testing.assert_allclose(got, np.array(ref), atol=1e-12)


def test_blended_velocities_are_the_blended_accelerations(groups):
    """Oracle: the influence-weighted sum of every group DMP's velocity set-point, each stepped
    from the same measured state over the blended duration, is the p-DMP's set-point."""
    model = _blend(groups)
    solo = [AttractorDMP(8).fit(g) for g in groups]
    q = np.array([0.0, -5.0, 0.0])
    m = model.influences(q)
    T = float(m @ [d.duration_ for d in solo])
    model.reset(q)
    for d in solo:
        d.reset(T)
    x = np.array([-2.4, 0.1, 0.0, 0.0, -1.8, 0.1, 0.0, 0.0])
    xd = np.zeros(8)
    for _ in range(150):
        _, v = model.step(x, xd, 0.1)
        v_sum = sum(w * d.step(x, xd, 0.1)[1] for w, d in zip(m, solo))
        np.testing.assert_allclose(v, v_sum, atol=1e-12)
        x, xd = x + 0.9 * v * 0.1, 0.9 * v  # a robot that lags its set-point: closed loop
    assert 0.05 < m[0] < 0.95


def test_blend_follows_the_nearest_group(groups):
    model = _blend(groups)
    x0 = np.array([-2.4, 0.1, 0.0, 0.0, -1.8, 0.1, 0.0, 0.0])
    calm = model.rollout(x0, [0, 0, 0], horizon=12.0)
    high = model.rollout(x0, [0, -8.5, 0], horizon=12.0)
    assert abs(calm[-1, 3]) < 0.05 and high[-1, 3] > 0.4  # vehicle yaw: perpendicular vs angled
    assert model.blended_duration([0, -8.5, 0]) == pytest.approx(AttractorDMP(8).fit(groups[1]).duration_, rel=1e-6)


def test_round_trip_gives_the_same_rollout(groups):
    model = _blend(groups)
    back = model_from_data(model.to_data())
    x0 = np.array([-2.4, 0.1, 0.0, 0.0, -1.8, 0.1, 0.0, 0.0])
    np.testing.assert_array_equal(model.rollout(x0, [0, -4, 0], horizon=5.0), back.rollout(x0, [0, -4, 0], horizon=5.0))
    assert list(back.groups_) == ["none", "high"] and back.influence == "inverse_square"


def test_blend_validation(groups):
    with pytest.raises(ValidationError, match="at least one"):
        ParametricDMP(dmp=AttractorDMP(8), influence="inverse_square").fit([], groups=[])
    with pytest.raises(ValidationError, match="one per demo"):
        ParametricDMP(dmp=AttractorDMP(8), influence="inverse_square").fit([*groups[0], *groups[1]], groups=["none"])


def test_canonical_pick_mirrors_lateral_side():
    rng = np.random.default_rng(1)
    d = pick_demo(rng, grasp="lateral", side=-1.0)
    c = canonical_pick_demo(d)
    assert c.dof_names == ("rel_x", "rel_y", "rel_z")
    i0 = int(np.flatnonzero(d.phase == "manipulation")[0])
    ee = d.x[:, 4:7]
    np.testing.assert_allclose(c.x[:, 1], -(ee[:, 1] - ee[np.argmin(d.features["distance"][i0 : i0 + 20, 0]) + i0, 1]))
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
