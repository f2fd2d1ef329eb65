"""The executor against the kinematic test robot: the phase chain, memory answers, safety rules, logs."""

from __future__ import annotations

import hashlib
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from cogskills import ValidationError
from cogskills.execution import Command as _Command
from cogskills.execution import Executor, ExecutorConfig, RunLog
from cogskills.tasks.valve import ValveConfig
from cogskills.testing import KinematicRobot
from tests._doubles import OffFromAfar

PICK_TARGET = (0.6, 0.0, -0.4)


def _pick(memory, obj="box", **kw):
    robot = KinematicRobot(target=PICK_TARGET, vehicle=(0.0, 0.0, 0.0, 0.0), **kw)
    return robot, Executor(robot, memory, action="pick-up", object=obj, grasp="top").run()


#: the valve strategies: the p-DMP, the regime blend (the p-DMP weighting by 1/d^2), one DMP
KINDS = {
    "pdmp": {"kind_valve": "pdmp"},
    "blend": {"kind_valve": "pdmp", "influence": "inverse_square"},
    "dmp": {"kind_valve": "dmp"},
}


def _valve(memory, kind="pdmp", q=(0.0, -8.5, 0.0), **kw):
    robot = KinematicRobot(target=(0.0, 0.0, 0.0), wall_x=0.0, vehicle=(-2.3, 0.1, 0.0, 0.0), current=q, **kw)
    cfg = ExecutorConfig(tasks={"valve-turn": ValveConfig(**KINDS[kind])})
    return robot, Executor(robot, memory, action="valve-turn", object="valve", grasp="front", config=cfg).run()


def test_pick_chain_grasps_and_lifts(memory):
    robot, res = _pick(memory)
    assert res.completed and res.reason == "completed"
    assert [a["key"][3] for a in res.answers] == ["approach", "reach", "manipulation"]
    assert not any(a["fallback"] for a in res.answers)
    assert robot.held, "the jaw closed at the grasp point"
    assert robot.target[2] > PICK_TARGET[2] + 0.1, "the object was lifted by more than 10 cm"
    phases = res.log.arrays()["phase"][:, 0]
    assert np.all(np.diff(phases) >= 0), "phases only move forward"


def test_empty_cell_falls_back_to_a_neighbour(memory):
    robot, res = _pick(memory, obj="vessel")
    assert res.completed
    assert all(a["fallback"] and a["differs"] == ["object"] for a in res.answers)
    assert robot.held


def test_missing_skill_aborts_with_reason(memory):
    robot = KinematicRobot(target=PICK_TARGET, vehicle=(0.0, 0.0, 0.0, 0.0))
    res = Executor(robot, memory, action="push", object="vessel", grasp="lateral").run()
    assert not res.completed and res.reason.startswith("no skill")


@pytest.mark.parametrize(
    "kind,q,angled",
    [
        ("pdmp", (0.0, -8.5, 0.0), True),
        ("pdmp", (0.0, 0.0, 0.0), False),
        ("blend", (0.0, -8.5, 0.0), True),
        ("blend", (0.0, 0.0, 0.0), False),
        ("dmp", (0.0, -8.5, 0.0), False),
    ],
)
def test_valve_chain_turns_the_valve(memory, kind, q, angled):
    robot, res = _valve(memory, kind, q)
    assert res.completed, res.reason
    assert robot.valve >= math.radians(88.0) - 0.05
    # the p-DMP takes the strategy of the nearest regime group: angled under high current
    # (the high group's demos end at a yaw of 0.5 rad; the single strategy only knows 0)
    if angled:
        assert robot.veh[3] > 0.25
    else:
        assert abs(robot.veh[3]) < 0.05
    events = [e["event"] for e in res.log.events]
    assert events.count("memory") == 2 and "turned" in events
    if kind != "dmp":
        infl = [e["influences"] for e in res.log.events if e["event"] == "influences"]
        assert len(infl) == 2
        assert all(abs(sum(i) - 1) < 1e-12 for i in infl)


def test_slipped_grip_backs_off_and_regrasps(memory):
    robot, res = _valve(memory, slip_first_grip=True)
    assert res.completed, res.reason
    regrasps = [e for e in res.log.events if e["event"] == "regrasp"]
    assert len(regrasps) == 1 and regrasps[0]["reason"] == "grip slipped"
    x = res.log.arrays()["x"][:, 4]
    t_re = regrasps[0]["t"]
    after = res.log.arrays()["t"][:, 0] > t_re
    assert x[after].min() < -0.0125 - 0.08 + 0.01, "the tip backed off before the second reach"
    assert robot.valve >= math.radians(88.0) - 0.05


def test_slipping_every_time_aborts_after_the_allowed_regrasps(memory):
    robot = KinematicRobot(target=(0.0, 0.0, 0.0), wall_x=0.0, vehicle=(-2.3, 0.1, 0.0, 0.0), current=(0, 0, 0))
    robot.slip_forever = True
    orig = robot.advance

    def advance(d):
        robot.slip_first_grip = True
        return orig(d)

    robot.advance = advance
    res = Executor(robot, memory, action="valve-turn", object="valve", grasp="front").run()
    assert res.reason == "grip slipped"
    assert sum(e["event"] == "regrasp" for e in res.log.events) == ValveConfig().max_regrasps


def test_nan_guard_aborts(memory):
    _, res = _pick(memory, nan_at=1.0)
    assert res.reason.startswith("NaN guard")


def test_target_lost_aborts(memory):
    _, res = _pick(memory, target_lost_at=1.0)
    assert res.reason.startswith("target lost")


def test_phase_time_limit_aborts(memory):
    robot = KinematicRobot(target=PICK_TARGET, vehicle=(0.0, 0.0, 0.0, 0.0))
    cfg = ExecutorConfig(phase_time_limit={"approach": 1.0, "reach": 10.0, "manipulation": 10.0})
    res = Executor(robot, memory, action="pick-up", object="box", grasp="top", config=cfg).run()
    assert res.reason.startswith("time limit of phase approach")
    assert res.phase_times["approach"] == pytest.approx(1.1, abs=0.11)


def test_vehicle_pushed_out_of_workspace_aborts(memory):
    _, res = _valve(memory, drift=(-0.4, 0.0, 0.0))
    assert "workspace" in res.reason


def test_contact_never_made_aborts_in_reach(memory):
    robot = KinematicRobot(target=(0.0, 0.0, 0.0), wall_x=None, vehicle=(-2.3, 0.1, 0.0, 0.0), current=(0, 0, 0))
    cfg = ExecutorConfig(phase_time_limit={"approach": 60.0, "reach": 8.0, "manipulation": 10.0})
    res = Executor(robot, memory, action="valve-turn", object="valve", grasp="front", config=cfg).run()
    assert res.reason.startswith("time limit of phase reach")


def test_saturation_bounds_every_set_point(memory):
    ex = Executor(
        KinematicRobot(target=PICK_TARGET, vehicle=(0.0, 0.0, 0.0, 0.0)),
        memory,
        action="pick-up",
        object="box",
        grasp="top",
    )

    @given(st.lists(st.floats(-1e6, 1e6), min_size=8, max_size=8))
    def check(values):
        _check_saturation(ex, values)

    check()


def _check_saturation(ex, values):
    cmd = ex._saturate(_Command(vehicle=np.array(values[:4]), ee=np.array(values[4:])))
    lim = np.asarray(ex.config.vehicle_speed_limit)
    assert np.all(np.abs(cmd.vehicle) <= lim + 1e-12)
    assert np.linalg.norm(cmd.ee[:3]) <= ex.config.ee_speed_limit + 1e-9
    assert abs(cmd.ee[3]) <= ex.config.roll_rate_limit + 1e-12


def test_non_finite_set_point_is_refused(memory):
    from cogskills.execution import SafetyAbort

    ex = Executor(
        KinematicRobot(target=PICK_TARGET, vehicle=(0.0, 0.0, 0.0, 0.0)),
        memory,
        action="pick-up",
        object="box",
        grasp="top",
    )
    with pytest.raises(SafetyAbort, match="NaN guard"):
        ex._saturate(_Command(ee=np.array([np.nan, 0, 0, 0])))


def test_run_log_round_trips(memory, tmp_path):
    _, res = _pick(memory)
    npz, js = res.log.save(tmp_path / "run1")
    assert npz.exists() and js.exists()
    back = RunLog.load(tmp_path / "run1")
    a, b = res.log.arrays(), back.arrays()
    assert set(a) == set(b)
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])
    assert back.outcome["reason"] == "completed"
    assert [e["event"] for e in back.events] == [e["event"] for e in res.log.events]
    assert np.all(np.isfinite(b["cmd_ee"][:, :3]))
    with np.load(npz, allow_pickle=False) as z:
        assert "phase_posterior" in z.files


def test_run_log_load_errors(tmp_path):
    with pytest.raises(ValidationError, match="cannot read run log"):
        RunLog.load(tmp_path / "missing")


@pytest.mark.parametrize(
    "kw,match",
    [
        ({"dt": 0.0}, "dt must be finite and > 0"),
        ({"phase_time_limit": {"approach": 1.0}}, "phase_time_limit lacks phase 'reach'"),
        ({"vehicle_speed_limit": (1, 1, 1)}, "vehicle_speed_limit with 4 elements"),
    ],
)
def test_config_validation(kw, match):
    with pytest.raises(ValidationError, match=match):
        ExecutorConfig(**kw).check()


@pytest.mark.parametrize(
    "kw,match",
    [
        ({"torque_soft": 9.0}, "torque_soft < torque_limit"),
        ({"kind_valve": "spline"}, "kind_valve must be"),
    ],
)
def test_valve_config_validation(kw, match):
    with pytest.raises(ValidationError, match=match):
        ValveConfig(**kw)


def test_executor_validation(memory):
    robot = KinematicRobot(target=PICK_TARGET, vehicle=(0.0, 0.0, 0.0, 0.0))
    with pytest.raises(ValidationError, match="must implement cogskills.execution.Robot"):
        Executor(object(), memory, action="pick-up", grasp="top")
    with pytest.raises(ValidationError, match="unknown action"):
        Executor(robot, memory, action="juggle", grasp="top")
    bad = KinematicRobot(target=(0.0, 0.0, 0.0), wall_x=0.0, vehicle=(-2.3, 0.1, 0.0, 0.0), current=[1.0, 2.0])
    with pytest.raises(ValidationError, match="Expected regime with 3 elements"):
        Executor(bad, memory, action="valve-turn", object="valve", grasp="front").run()


class _NearerIsBetter(OffFromAfar, KinematicRobot):
    """A detector off by 4 cm across until the tip is within 12 cm of the still object, exact after."""


def test_the_reach_of_a_pick_up_follows_the_nearer_detections(memory):
    """Goal adaptation: the reach's goal moves with each new detection of the still object, so
    the jaw closes where the object is seen from close up, not where it was seen from afar."""
    robot = _NearerIsBetter(target=PICK_TARGET, vehicle=(0.0, 0.0, 0.0, 0.0))
    res = Executor(robot, memory, action="pick-up", object="box", grasp="top").run()
    assert res.completed
    assert robot.held, "the jaw closed on the object"
    assert robot.target[2] > PICK_TARGET[2] + 0.1


def test_a_described_robot_has_its_model_in_the_run_log(memory, tmp_path):
    """The Described capability reaches the log's meta (and survives save / load); others log no model."""
    from cogskills.execution import RobotDescription

    desc = RobotDescription(
        urdf='<robot name="r"><link name="base"/></robot>',
        name="r.urdf",
        joint_names=("j1", "j2", "j3", "j4"),
        base_link="base",
        tool_link="base",
        wrench_link="base",
    )

    class Described(KinematicRobot):
        robot_description = desc

    robot = Described(target=PICK_TARGET, vehicle=(0.0, 0.0, 0.0, 0.0))
    res = Executor(robot, memory, action="pick-up", object="box", grasp="top").run()
    res.log.save(tmp_path / "run")
    meta = RunLog.load(tmp_path / "run").meta
    assert meta["robot_description"] == desc.to_meta()
    assert meta["robot_description"]["sha256"] == hashlib.sha256(desc.urdf.encode()).hexdigest()
    assert meta["joint_names"] == ["j1", "j2", "j3", "j4"]
    _, plain = _pick(memory)
    assert "robot_description" not in plain.log.meta and "joint_names" not in plain.log.meta


def test_the_current_estimate_is_logged_every_tick(memory):
    """The robot's current estimate reaches the log (the exports plot it); a robot without one logs NaN."""
    _, res = _valve(memory, q=(0.0, -8.5, 0.0))
    cur = res.log.arrays()["current"]
    assert len(cur) == len(res.log) > 0
    np.testing.assert_array_equal(cur, np.tile([0.0, -8.5, 0.0], (len(cur), 1)))
    _, plain = _pick(memory)
    assert np.isnan(plain.log.arrays()["current"]).all()
