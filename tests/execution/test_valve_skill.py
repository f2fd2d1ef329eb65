"""The valve skill's reach modes, its look-again re-grasp and the grip point that turns with the bar.

The kinematic test robot (``_kinematic.KinematicRobot``) stands in for the I-AUV; a
scripted stand-in DMP replaces the stored reach skill where a test needs to know the
velocities the skill produced.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from cogskills import ValidationError
from cogskills.execution import Executor, ExecutorConfig
from cogskills.tasks.valve import ValveConfig, ValveSkill
from cogskills.tasks.valve.skill import (
    TURN_COMPLIANCE,
    TURN_FORCE_DEADBAND,
    TURN_HOLD_BAND,
    TURN_HOLD_GAIN,
    turn_lateral,
)
from cogskills.testing import KinematicRobot
from tests._doubles import (
    BarBiasedInTurn,
    ScriptedReachDMP,
    StoppedValveRobot,
    biased_valve_robot,
    valve_robot,
    vgrip_valve_robot,
)

_REACH = 1  # phase index of "reach" in the run log


def _executor(memory, robot, *, scripted=None, **cfg):
    ex = Executor(
        robot,
        memory,
        action="valve-turn",
        object="valve",
        grasp="front",
        config=ExecutorConfig(tasks={"valve-turn": ValveConfig(kind_valve="dmp", **cfg)}),
    )
    if scripted is not None:
        real = ex.probe_phase

        def probe(phase, kind):
            return SimpleNamespace(model=scripted) if phase == "reach" else real(phase, kind)

        ex.probe_phase = probe
    return ex


# --------------------------------------------------------------------------- validation
@pytest.mark.parametrize("mode", ["open-loop", "", "DMP"])
def test_reach_mode_is_validated(mode):
    with pytest.raises(ValidationError, match="reach_mode must be 'guarded' or 'dmp'"):
        ValveConfig(reach_mode=mode)


def test_reach_mode_default_is_guarded():
    assert ValveConfig().reach_mode == "guarded"
    assert ValveConfig(reach_mode="dmp").reach_mode == "dmp"


# --------------------------------------------------------------------------- reach modes
def _scripted_reach(memory, mode):
    """Run with a scripted reach DMP; the tool set-points sent in the reach and the DMP's outputs."""
    scripted = ScriptedReachDMP(lat=(0.01, 0.02), roll_rate=0.01)
    res = _executor(memory, valve_robot(), scripted=scripted, reach_mode=mode).run()
    arr = res.log.arrays()
    reach = arr["phase"][:, 0] == _REACH
    given = np.array(scripted.given)
    assert len(given) == int(reach.sum()) > 10
    return res, arr["cmd_ee"][reach], given


def test_dmp_mode_sends_the_dmps_own_tool_velocities(memory):
    res, sent, given = _scripted_reach(memory, "dmp")
    # the target's yaw is 0 in the test robot: frame and world axes agree
    np.testing.assert_allclose(sent[:, :3], given[:, 4:7], atol=1e-12)
    np.testing.assert_allclose(sent[:, 3], given[:, 7], atol=1e-12)
    assert res.completed, res.reason  # F/T contact ended the reach and the valve was turned
    assert any(e["event"] == "phase" and e["phase"] == "manipulation" for e in res.log.events)


def test_default_mode_sends_the_dmps_own_velocities_and_logs_the_share(memory):
    res, sent, given = _scripted_reach(memory, "guarded")
    # no guard servo: the tool goes where the model says (1 cm / 2 cm across), not to the bar's axis
    np.testing.assert_allclose(sent[:, :3], given[:, 4:7], atol=1e-12)
    np.testing.assert_allclose(sent[:, 3], given[:, 7], atol=1e-12)
    assert res.completed, res.reason
    share = res.log.learned_share()
    assert share["reach"] == pytest.approx(1.0)
    assert share["approach"] > 0.9
    # the turn is the torque-limited controller, not a model: all of it hand-written
    assert share["manipulation"] == 0.0
    split = res.log.command_split()
    assert split["manipulation"]["hand_written"] == pytest.approx(1.0)
    assert split["reach"]["model"] == pytest.approx(1.0)
    assert res.log.outcome["learned_share"] == share
    assert res.log.outcome["command_split"] == split


def test_the_reach_runs_the_dmp_at_the_coupled_pace(memory):
    scripted = ScriptedReachDMP(lat=(0.01, 0.02), roll_rate=0.01)
    _executor(memory, valve_robot(), scripted=scripted).run()
    rates = np.array(scripted.rates)
    assert np.all((rates > 0) & (rates <= 1))
    assert rates.max() == 1.0  # the first tick of a phase has no commanded position yet
    scripted_bare = ScriptedReachDMP(lat=(0.01, 0.02), roll_rate=0.01)
    _executor(memory, valve_robot(), scripted=scripted_bare, reach_mode="dmp").run()
    assert set(scripted_bare.rates) == {1.0}  # the bare DMP (the ablation) runs at the learned pace


def test_dmp_mode_with_the_stored_skill_reaches_contact(memory):
    robot = valve_robot()
    res = _executor(memory, robot, reach_mode="dmp").run()
    assert res.completed, res.reason
    assert robot.valve >= math.radians(88.0) - 0.05


# --------------------------------------------------------------------------- re-grasp
class _LookingRobot(KinematicRobot):
    """The test robot with a detector that can be asked to look again."""

    def __init__(self, **kw):
        super().__init__(**kw)
        self.detections = 0

    def redetect(self):
        self.detections += 1


def test_regrasp_backs_off_and_looks_again_before_reaching(memory):
    robot = _LookingRobot(
        target=(0.0, 0.0, 0.0), wall_x=0.0, vehicle=(-2.3, 0.1, 0.0, 0.0), slip_first_grip=True, current=(0, 0, 0)
    )
    res = _executor(memory, robot).run()
    assert res.completed, res.reason
    assert robot.detections == 1
    ev = [e["event"] for e in res.log.events if e["event"] in ("regrasp", "redetect", "phase")]
    i = ev.index("regrasp")
    assert ev[i : i + 3] == ["regrasp", "phase", "redetect"]  # back to reach, look again once backed off
    t_look = next(e["t"] for e in res.log.events if e["event"] == "redetect")
    arr = res.log.arrays()
    t = arr["t"][:, 0]
    x = arr["x"][:, 4]
    assert x[np.searchsorted(t, t_look)] < -0.0125 - 0.08 + 1e-9  # it looked from 8 cm back
    # the tool waits for the new detection (1.5 s) before it moves forward again
    wait = (t >= t_look) & (t < t_look + 1.4)
    assert np.all(arr["cmd_ee"][wait, 0] <= 1e-12)


def test_regrasp_without_a_detector_still_reaches_again(memory):
    robot = valve_robot(slip_first_grip=True)
    assert not hasattr(robot, "redetect")
    res = _executor(memory, robot).run()
    assert res.completed, res.reason
    assert not any(e["event"] == "redetect" for e in res.log.events)


# --------------------------------------------------------------------------- slip: seen and felt
class _LaggingRobot(KinematicRobot):
    """The test robot with a bar track that lags the turning bar and an F/T sensor that feels the turn.

    The track follows the valve angle through a first-order lag of ``tau`` s (0.45 rad
    behind a bar turning at 0.3 rad/s); while the valve follows the tool the sensor reads
    ``turn_torque`` N m about the tool's axis, and 8 N m once the valve is at its stop, a
    quarter turn.
    """

    def __init__(self, *, tau=1.5, turn_torque=1.5, **kw):
        self.tau, self.turn_torque = float(tau), float(turn_torque)
        super().__init__(target=(0.0, 0.0, 0.0), wall_x=0.0, vehicle=(-2.3, 0.1, 0.0, 0.0), current=(0, 0, 0), **kw)

    def reset(self, seed=None):
        self.seen, self._t_seen = 0.0, 0.0
        return super().reset(seed)

    def advance(self, duration):
        super().advance(duration)
        self.valve = min(self.valve, math.pi / 2)
        return self.sense()

    def sense(self):
        obs = super().sense()
        a = 1.0 - math.exp(-(self._t - self._t_seen) / self.tau) if self.tau > 0 else 1.0
        self.seen, self._t_seen = self.seen + a * (self.valve - self.seen), self._t
        if obs.target_pose is not None:
            obs.target_pose[3] = self.seen
        gripping = self._force() > 1.0 and self.contact_roll is not None and not self.slip_first_grip
        obs.wrench[3] = (8.0 if self.valve >= math.pi / 2 else self.turn_torque) if gripping else 0.0
        return obs


def _regrasps(res):
    return [e for e in res.log.events if e["event"] == "regrasp"]


def test_a_grip_that_is_felt_is_not_called_slipped_by_a_lagging_bar_track(memory):
    robot = _LaggingRobot()
    res = _executor(memory, robot).run()
    assert res.completed, res.reason
    assert robot.valve >= math.radians(88.0) - 0.05
    assert _regrasps(res) == []  # one grip turned the valve


def test_vision_alone_calls_a_slip_on_the_same_grip(memory):
    """``slip_torque=0`` is the sight-only rule: the lagging track makes a holding grip look slipped."""
    res = _executor(memory, _LaggingRobot(), slip_torque=0.0).run()
    assert [e["reason"] for e in _regrasps(res)][:1] == ["grip slipped"]


def test_a_grip_that_turns_nothing_and_feels_nothing_slips(memory):
    robot = _LaggingRobot(tau=0.0, slip_first_grip=True)
    res = _executor(memory, robot).run()
    assert res.completed, res.reason
    first = _regrasps(res)[0]
    assert first["reason"] == "grip slipped" and first["count"] == 1
    assert abs(first["torque"]) < 0.5  # nothing was felt


def test_slip_torque_is_validated():
    with pytest.raises(ValidationError, match="slip_torque must be finite and >= 0"):
        ValveConfig(slip_torque=-0.1)
    assert ValveConfig(slip_torque=0.0).slip_torque == 0.0


# --------------------------------------------------------------------------- turning
def _turn_rows(res):
    arr = res.log.arrays()
    manip = np.flatnonzero(arr["phase"][:, 0] == 2)
    turned = next(e for e in res.log.events if e["event"] == "turned")
    k = int(np.searchsorted(arr["t"][:, 0], turned["t"]))
    return arr["x"], manip[0], k


def test_grip_point_turns_with_the_bar(memory):
    """Gripped off the axis, the tip follows the bar's circle (closed form), not the contact point."""
    scripted = ScriptedReachDMP(lat=(0.0, 0.025))
    robot = vgrip_valve_robot()
    res = _executor(memory, robot, scripted=scripted, reach_mode="dmp").run()
    assert res.completed, res.reason
    x, m0, k = _turn_rows(res)
    p0 = x[m0, 5:7]
    assert np.linalg.norm(p0) > 0.02  # gripped 2.5 cm off the axis
    a = float(x[k, 7] - x[m0, 7])  # the bar turned with the tool
    want = np.array([math.cos(a) * p0[0] - math.sin(a) * p0[1], math.sin(a) * p0[0] + math.cos(a) * p0[1]])
    assert a > 1.2
    assert np.linalg.norm(x[k, 5:7] - want) < 0.006
    assert np.linalg.norm(x[k, 5:7] - p0) > 0.025


def test_a_grip_point_estimated_off_the_axis_does_not_pull_the_tool_off_the_bar(memory):
    """The detected valve 1.5 cm off its axis: the grip point turned about the estimated axis ends
    1.4 cm across the bar from where the V holds the tip; a stiff hold on it would drag the tool
    there, against the V.  The turn complies with the bar's force instead and keeps the tip on it."""
    scripted = ScriptedReachDMP(lat=(0.0, 0.025))
    robot = vgrip_valve_robot(axis=(0.0, 0.0), target=(0.0, 0.015, 0.0))  # detected 1.5 cm off in y
    res = _executor(memory, robot, scripted=scripted, reach_mode="dmp").run()
    assert res.completed, res.reason
    x, m0, k = _turn_rows(res)
    t = res.log.arrays()["t"][k, 0]
    _, valve, across = next(h for h in robot.held_at if h[0] >= t - 1e-9)  # the tip across the bar then
    a = float(x[k, 7] - x[m0, 7])
    assert a > 1.4 and valve > 1.4
    est = np.array([0.015, 0.0])  # the estimated axis (world y, z)
    p0 = x[m0, 5:7]
    on_arc = est + np.array([math.cos(a) * p0[0] - math.sin(a) * p0[1], math.sin(a) * p0[0] + math.cos(a) * p0[1]])
    assert abs(robot.across(on_arc, valve)) > 0.012  # the set-point on the estimated arc is off the bar
    assert abs(across) < 0.006  # the tip is held by the bar, not by the set-point


def test_turn_lateral_complies_inside_the_band_and_holds_beyond_it():
    """Across the V's groove, inside the band, only the sensed force moves the tool (with the bar's
    force on it: the reading is the holding force, its opposite); beyond the band, and at any
    distance along the groove (the bar's direction, which the V does not hold), the hold pulls
    toward the set-point."""
    frame, rpy = np.eye(3), np.zeros(3)  # the tool's y across the groove is the frame's y, its z the frame's z
    across = np.array([0.6 * TURN_HOLD_BAND, 0.0])
    assert np.allclose(turn_lateral(across, np.zeros(2), np.zeros(6), rpy, frame), 0.0)
    along = np.array([0.0, 0.01])
    assert turn_lateral(along, np.zeros(2), np.zeros(6), rpy, frame) == pytest.approx([0.0, TURN_HOLD_GAIN * 0.01])
    far = np.array([TURN_HOLD_BAND + 0.01, 0.0])
    assert turn_lateral(far, np.zeros(2), np.zeros(6), rpy, frame) == pytest.approx([TURN_HOLD_GAIN * 0.01, 0.0])
    w = np.array([0.0, TURN_FORCE_DEADBAND + 2.0, 0.0, 0.0, 0.0, 0.0])  # held toward +y: the bar pushes to -y
    assert turn_lateral(np.zeros(2), np.zeros(2), w, rpy, frame) == pytest.approx([-2.0 * TURN_COMPLIANCE, 0.0])
    rolled = np.array([math.pi / 2, 0.0, 0.0])  # rolled a quarter turn: the tool's y is the frame's z
    assert turn_lateral(np.zeros(2), np.zeros(2), w, rolled, frame) == pytest.approx([0.0, -2.0 * TURN_COMPLIANCE])
    weight = np.array([0.0, 0.9 * TURN_FORCE_DEADBAND, 2.0, 0.0, 0.0, 0.0])  # the tool's weight; along the groove
    assert np.allclose(turn_lateral(np.zeros(2), np.zeros(2), weight, rpy, frame), 0.0)
    assert np.allclose(turn_lateral(along, np.zeros(2), np.zeros(6), rolled, frame), 0.0)  # now across


def test_a_turn_held_against_the_valve_s_stop_is_confirmed_though_the_arm_gives_back(memory):
    """The valve stops 0.5 mrad past the turn's angle and the arm gives 3 mrad back while the tool
    holds still: the held estimate falls just below the angle, and the turn is still confirmed
    (not turned on and held again until the phase's time limit)."""
    cfg = ValveConfig()
    robot = StoppedValveRobot(
        stop=cfg.turn_angle + 0.001,
        target=(0.0, 0.0, 0.0),
        wall_x=0.0,
        vehicle=(-2.3, 0.1, 0.0, 0.0),
        current=(0, 0, 0),
    )
    res = _executor(memory, robot, scripted=ScriptedReachDMP(lat=(0.0, 0.0)), reach_mode="dmp").run()
    assert res.completed, res.reason
    turned = [e for e in res.log.events if e["event"] == "turned"]
    assert len(turned) == 1 and turned[0]["angle"] < cfg.turn_angle  # confirmed on a held estimate below it


# --------------------------------------------------------------------------- the turn's end
@pytest.mark.parametrize("w", [0.0, 0.5, 1.0])
def test_turn_estimate_weighs_the_bar_against_the_grasp_angle_plus_the_encoder_turn(w):
    """The closed form: w bar + (1 - w) (theta_g + kappa (phi - phi_g))."""
    skill = ValveSkill(ExecutorConfig(), ValveConfig(bar_weight=w))
    skill.theta_grasp, skill.phi0, skill.turn_ratio = 0.03, -0.2, 0.97
    want = w * 1.0 + (1.0 - w) * (0.03 + 0.97 * 1.5)
    assert skill.turn_estimate(bar=1.0, roll=1.3) == pytest.approx(want, abs=1e-12)
    assert skill.turn_estimate(bar=0.03, roll=-0.2) == pytest.approx(0.03, abs=1e-12)  # nothing turned yet
    skill.regrasps = 1  # after a slip: the sensed bar alone
    assert skill.turn_estimate(bar=1.0, roll=1.3) == 1.0


@pytest.mark.parametrize(
    ("field", "value", "match"),
    [
        ("bar_weight", 1.5, r"bar_weight must be a number in \[0, 1\]"),
        ("bar_weight", "half", r"bar_weight must be a number in \[0, 1\]"),
        ("turn_ratio", 0.0, "turn_ratio must be finite and > 0"),
    ],
)
def test_turn_end_settings_are_validated(field, value, match):
    with pytest.raises(ValidationError, match=match):
        ValveConfig(**{field: value})


def _biased_turn(memory, w):
    robot = biased_valve_robot()
    res = _executor(memory, robot, scripted=ScriptedReachDMP(lat=(0.0, 0.0)), bar_weight=w).run()
    assert res.completed, res.reason
    turned = next(e for e in res.log.events if e["event"] == "turned")
    return robot, turned


@pytest.mark.parametrize("w", [1.0, 0.5, 0.0])
def test_a_bar_angle_biased_in_the_turn_ends_it_short_by_the_bar_s_weight_times_the_bias(memory, w):
    """The detector reads the bar 4 degrees high once the tool met it.  Judged on the sensed bar
    alone (w = 1) the valve stops 4 degrees short of the mission's 88, below the world's 85; the
    grasp's angle (seen before the contact) plus the encoders' turn (w = 0) ends it at 88; the
    fused estimate short by w times the bias."""
    goal = ValveConfig().turn_angle
    robot, turned = _biased_turn(memory, w)
    # (to half a degree: the last tick's roll, and the skill's grasp roll a tick after the robot's contact)
    assert robot.valve == pytest.approx(goal - w * BarBiasedInTurn.BIAS, abs=math.radians(0.5))
    assert (robot.valve < math.radians(85.0)) == (w == 1.0)
    # the still bar's mean: its ticks before the contact are exact, the reach's last few (pressing
    # in from the robot's 1 N to the skill's contact force) read the bias
    assert 0.0 <= turned["grasp"] < 0.05 * BarBiasedInTurn.BIAS
    assert turned["bar"] - robot.valve == pytest.approx(BarBiasedInTurn.BIAS, abs=math.radians(0.5))
