"""The valve DMP phases are cut at events, not at flickering per-sample labels."""

from __future__ import annotations

import numpy as np
import pytest

from cogskills import Demonstration
from cogskills.validation import ValidationError
from trainers._fit import TURN_ONSET, valve_segment

DOFS = ("vx", "vy", "vz", "vyaw", "ex", "ey", "ez", "eroll")


def _demo(phase, roll):
    n = len(phase)
    x = np.zeros((n, 8))
    x[:, 4] = np.linspace(-0.8, 0.0, n)
    x[:, 7] = roll
    return Demonstration(
        np.arange(n) * 0.1,
        x,
        action="valve-turn",
        object="valve",
        grasp="front",
        dof_names=DOFS,
        angular=[False, False, False, True, False, False, False, True],
        phase=np.asarray(phase),
    )


def _flickering():
    # approach, a flicker at the threshold, reach, a blip of manipulation, the turn, the retreat
    lab = ["approach"] * 20 + ["reach", "approach", "reach", "approach"] + ["reach"] * 16
    lab += ["manipulation", "reach"] * 5 + ["reach"] * 5 + ["approach"] * 10
    roll = np.zeros(len(lab))
    k0 = 45  # the turn starts here: 0.05 rad a sample, then held at the turned angle
    roll[k0:] = np.minimum(0.05 * np.arange(1, len(lab) - k0 + 1), 1.55)
    return _demo(lab, roll), k0


def test_approach_ends_at_the_first_label_that_is_not_approach():
    d, _ = _flickering()
    a = valve_segment(d, "approach")
    assert a.n_samples == 21
    np.testing.assert_allclose(a.t, d.t[:21])


def test_reach_ends_at_the_onset_of_the_turn_and_leaves_the_retreat_out():
    d, k0 = _flickering()
    r = valve_segment(d, "reach")
    assert r.t[0] == d.t[20]
    assert r.t[-1] == pytest.approx(d.t[k0 - 1])  # the last sample before the roll moved
    assert abs(r.x[-1, 7]) < TURN_ONSET
    assert set(r.phase.tolist()) == {"reach"}


def test_without_a_turn_the_reach_ends_at_the_first_manipulation_label():
    lab = ["approach"] * 10 + ["reach"] * 10 + ["manipulation"] * 5
    r = valve_segment(_demo(lab, np.zeros(len(lab))), "reach")
    assert r.t[-1] == pytest.approx(2.0)


def test_bad_inputs():
    d, _ = _flickering()
    with pytest.raises(ValidationError, match="approach and reach"):
        valve_segment(d, "manipulation")
    with pytest.raises(ValidationError, match="never leaves"):
        valve_segment(_demo(["approach"] * 5, np.zeros(5)), "reach")
    with pytest.raises(ValidationError, match="at least 3"):
        valve_segment(_demo(["approach", "reach", "manipulation"], np.zeros(3)), "reach")
