"""The canonical system's pace (``phase_rate``): the step the phase-stopping coupling term uses.

Oracle: eq. 8 evaluated directly (:meth:`AttractorDMP.acceleration`) at the
canonical time reached so far, integrated with the same semi-implicit Euler step.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cogskills import Demonstration
from cogskills.skills import AttractorDMP, ParametricDMP
from cogskills.validation import ValidationError


def _demos(goal=(1.0, 2.0), T=4.0, n=201, regime=None):
    t = np.linspace(0.0, T, n)
    s = np.linspace(0.0, 1.0, n)
    mj = 10 * s**3 - 15 * s**4 + 6 * s**5
    x = np.column_stack([mj * goal[0], mj * goal[1] + 0.3 * np.sin(np.pi * s)])
    return [Demonstration(t, x, action="push", object="box", grasp="front", dof_names=["a", "b"], regime=regime)]


@pytest.fixture(scope="module")
def dmp():
    return AttractorDMP(8, 20.0, 100.0, adapt_start=False).fit(_demos())


def _oracle(model, x0, rates, dt):
    x, xd, t = np.array(x0, float), np.zeros(2), 0.0
    out = []
    for r in rates:
        xd = xd + dt * model.acceleration(t, x, xd)
        x = x + dt * xd
        t += r * dt
        out.append(x.copy())
    return np.array(out)


@settings(max_examples=25, deadline=None)
@given(st.lists(st.floats(0.0, 1.0), min_size=5, max_size=60))
def test_scaled_steps_follow_eq_8_at_the_canonical_time_reached(rates):
    model = AttractorDMP(8, 20.0, 100.0, adapt_start=False).fit(_demos())
    dt = 0.05
    model.reset()
    x, xd = np.zeros(2), np.zeros(2)
    got = []
    for r in rates:
        x, xd = model.step(x, xd, dt, phase_rate=r)
        got.append(np.array(x))
    np.testing.assert_allclose(np.array(got), _oracle(model, np.zeros(2), rates, dt), atol=1e-9)


def test_rate_one_is_the_learned_pace_and_rate_zero_holds_the_phase(dmp):
    dt = 0.02
    a = dmp.rollout(np.zeros(2), dt=dt)
    dmp.reset()
    x, xd = np.zeros(2), np.zeros(2)
    for k in range(1, 60):
        x, xd = dmp.step(x, xd, dt, phase_rate=1.0)
        np.testing.assert_allclose(x, a[k], atol=1e-12)
    # held phase: the state settles on the attractors active now, far from the goal
    held = x.copy()
    for _ in range(3000):
        x, xd = dmp.step(x, xd, dt, phase_rate=0.0)
    assert np.linalg.norm(x - dmp.goal_) > 0.3
    assert np.linalg.norm(x - held) < 0.5
    # let go: the movement goes on and ends on the goal
    for _ in range(int(2 * dmp.duration_ / dt)):
        x, xd = dmp.step(x, xd, dt)
    np.testing.assert_allclose(x, dmp.goal_, atol=1e-2)


def test_slower_pace_takes_longer_to_the_same_goal(dmp):
    dt = 0.02

    def time_to_goal(rate):
        dmp.reset()
        x, xd = np.zeros(2), np.zeros(2)
        for k in range(20000):
            x, xd = dmp.step(x, xd, dt, phase_rate=rate)
            if np.linalg.norm(x - dmp.goal_) < 0.02:
                return k * dt
        return np.inf

    t1, t_half = time_to_goal(1.0), time_to_goal(0.5)
    assert np.isfinite(t_half)
    assert t_half > 1.6 * t1


def test_pdmp_shares_the_paced_phase_with_its_groups():
    demos = _demos(regime=[0.0]) + _demos(goal=(1.5, 2.5), regime=[8.0])
    p = ParametricDMP(dmp=AttractorDMP(8, 20.0, 100.0, adapt_start=False)).fit(demos, groups=["calm", "high"])
    single = AttractorDMP(8, 20.0, 100.0, adapt_start=False).fit(_demos(goal=(1.5, 2.5), regime=[8.0]))
    p.reset([8.0])  # exact match: all the weight on the high group
    single.reset()
    x1 = x2 = np.zeros(2)
    v1 = v2 = np.zeros(2)
    for r in np.linspace(1.0, 0.1, 80):
        x1, v1 = p.step(x1, v1, 0.05, phase_rate=float(r))
        x2, v2 = single.step(x2, v2, 0.05, phase_rate=float(r))
    np.testing.assert_allclose(x1, x2, atol=1e-9)


@pytest.mark.parametrize("bad", [-0.1, float("nan"), "fast", 1e4])
def test_bad_phase_rate_is_refused_naming_it(dmp, bad):
    dmp.reset()
    with pytest.raises(ValidationError, match="phase_rate"):
        dmp.step(np.zeros(2), np.zeros(2), 0.05, phase_rate=bad)


def test_a_slowed_step_after_regular_steps_with_an_angular_dof():
    """Phase stopping may start after regular closed-loop steps of a model with an angle."""
    t = np.linspace(0.0, 3.0, 151)
    s = t / 3.0
    mj = 10 * s**3 - 15 * s**4 + 6 * s**5
    x = np.column_stack([mj, 2.5 + 3.0 * mj])
    demo = Demonstration(
        t, x, action="push", object="box", grasp="front", dof_names=["a", "yaw"], angular=[False, True]
    )
    model = AttractorDMP(8, 20.0, 100.0).fit([demo])
    model.reset()
    x, xd = np.array([0.0, 2.5]), np.zeros(2)
    for k in range(60):
        x, xd = model.step(x, xd, 0.01, phase_rate=0.5 if 20 <= k < 40 else 1.0)
    assert np.all(np.isfinite(x)) and -np.pi <= x[1] < np.pi
