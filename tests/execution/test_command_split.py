"""The command's split into named parts: the fractions' formula, the parts' sum, and episodes."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from cogskills.execution import (
    PARTS,
    SKILL_PARTS,
    Command,
    Executor,
    ExecutorConfig,
    RunLog,
    learned_share,
    part_fractions,
    stack_setpoints,
)
from cogskills.reports import command_split_table, run_html, run_markdown, run_summary
from cogskills.testing import KinematicRobot
from cogskills.validation import ValidationError

PICK_TARGET = (0.6, 0.0, -0.4)
#: the hand-written fraction measured in these kinematic worlds (none in the pick, whose learned
#: path is placed between the tip and its goal by the start-goal map, the coupling part; none in
#: the valve's DMP phases), each with a margin: the target is at most 10 % in the approach and
#: the reach
HAND_WRITTEN_PICK = {"approach": 0.01, "reach": 0.01, "manipulation": 0.01}
HAND_WRITTEN_VALVE = {"approach": 0.01, "reach": 0.01}
#: the same in the simulated world (box, top grasp, world seed 700, four expert recordings): none
#: (the blends onto the learned tip path and roll made 0.31 of the approach and 0.30 of the reach;
#: the lift's roll servo most of the lift's), with a margin
HAND_WRITTEN_SIM_PICK = {"approach": 0.01, "reach": 0.01, "manipulation": 0.01}


def _e(i, v):
    """An (8,) set-point vector with ``v`` at index ``i``."""
    out = np.zeros(8)
    out[i] = v
    return out


# --------------------------------------------------------------------------- closed form
def test_known_parts_give_known_fractions(tmp_path):
    log = RunLog()
    # approach, tick 1: model 0.3 (surge), tracking 0.1 (ee vx): fractions 3/4, 1/4
    log.tick(t=0.0, phase=0, part_model=_e(0, 0.3), part_tracking=_e(4, 0.1))
    # approach, tick 2: model (0.3, 0.4) = 0.5, hand-written 0.5: 1/2 each
    log.tick(t=0.1, phase=0, part_model=_e(0, 0.3) + _e(1, 0.4), part_hand_written=_e(7, -0.5))
    # approach, tick 3: at rest (norms sum to 0.004 < SHARE_EPS): left out
    log.tick(t=0.2, phase=0, part_model=_e(0, 0.002), part_safety=_e(0, -0.002))
    # reach: coupling 0.2, safety 0.2 (what the safety layer took off), model 0.6
    log.tick(t=0.3, phase=1, part_model=_e(5, 0.6), part_coupling=_e(7, 0.2), part_safety=_e(5, -0.2))
    # manipulation: all hand-written
    log.tick(t=0.4, phase=2, part_hand_written=_e(6, 0.05))
    want = {
        "approach": {"model": 0.625, "coupling": 0.0, "tracking": 0.125, "hand_written": 0.25, "safety": 0.0},
        "reach": {"model": 0.6, "coupling": 0.2, "tracking": 0.0, "hand_written": 0.0, "safety": 0.2},
        "manipulation": {"model": 0.0, "coupling": 0.0, "tracking": 0.0, "hand_written": 1.0, "safety": 0.0},
    }
    got = log.command_split()
    assert list(got) == list(want)
    for phase in want:
        assert got[phase] == pytest.approx(want[phase])
    assert log.learned_share() == pytest.approx({"approach": 0.625, "reach": 0.8, "manipulation": 0.0})
    log.save(tmp_path / "run")
    back = RunLog.load(tmp_path / "run")
    assert back.command_split() == got
    summary = run_summary(back)
    assert summary["phases"]["reach"]["command_split"] == pytest.approx(want["reach"])
    page = run_markdown(summary)
    assert "Command split" in page and "| reach | 60.0 % | 20.0 % | 0.0 % | 0.0 % | 20.0 % |" in page
    assert '<td>reach</td><td class="num">60.0 %</td><td class="num">20.0 %</td>' in run_html(summary)


def test_a_phase_at_rest_has_no_fractions():
    log = RunLog()
    log.tick(t=0.0, phase=2, part_hand_written=np.zeros(8))
    split = log.command_split()["manipulation"]
    assert all(math.isnan(v) for v in split.values())
    assert math.isnan(log.learned_share()["manipulation"])
    assert command_split_table([{"task": "valve", "command_split": {"manipulation": split}}]) == {}


def test_the_arrays_hold_every_tick_before_and_after_a_read_and_are_the_callers_own():
    log = RunLog()
    for k in range(3):
        log.tick(t=0.1 * k, phase=0, cmd_vehicle=[k, 0.0, 0.0, 0.0])
    first = log.arrays()
    assert first["t"][:, 0].tolist() == [0.0, 0.1, 0.2] and first["cmd_vehicle"].shape == (3, 4)
    first["cmd_vehicle"][:] = 9.0  # the caller's copy: the log keeps its values
    log.tick(t=0.3, phase=1, cmd_vehicle=[3.0, 0.0, 0.0, 0.0])
    again = log.arrays()
    assert again["cmd_vehicle"][:, 0].tolist() == [0.0, 1.0, 2.0, 3.0]
    assert again["phase"][:, 0].tolist() == [0.0, 0.0, 0.0, 1.0] and len(log) == 4
    assert log.arrays()["t"][:, 0].tolist() == again["t"][:, 0].tolist()
    one = RunLog()
    one.tick(t=0.0, phase=0)
    assert one.arrays()["t"].shape == (1, 1) and np.isnan(one.arrays()["cmd_ee"]).all()


def test_a_log_without_parts_is_split_from_its_model_channels():
    """A schema-1 log: the split from the model set-points and the rest; the share as it logged it."""
    log = RunLog()
    log.tick(t=0.0, phase=0, cmd_ee=[0.3, 0.0, 0.0, 0.0], model_ee=[0.2, 0.0, 0.0, 0.0], learned_share=0.5)
    split = log.command_split()["approach"]
    assert split["model"] == pytest.approx(2 / 3) and split["hand_written"] == pytest.approx(1 / 3)
    assert log.learned_share() == {"approach": 0.5}


def test_unknown_parts_are_refused():
    with pytest.raises(ValidationError, match="unknown command parts"):
        part_fractions({"learned": np.ones(8)})
    with pytest.raises(ValidationError, match="unknown command parts"):
        Command.from_parts({"safety": np.ones(8)})
    with pytest.raises(ValidationError, match="vehicle=False"):
        Command.from_parts({"model": np.ones(8)}, vehicle=False)


def test_the_campaign_table_means_every_part():
    a = {"model": 1.0, "coupling": 0.0, "tracking": 0.0, "hand_written": 0.0, "safety": 0.0}
    b = {"model": 0.5, "coupling": 0.1, "tracking": 0.1, "hand_written": 0.2, "safety": 0.1}
    res = [
        {"task": "pick", "command_split": {"reach": a, "approach": b}},
        {"task": "pick", "command_split": {"reach": b}},
        {"task": "pick", "error": "boom", "command_split": {"reach": b}},
    ]
    table = command_split_table(res)
    assert list(table["pick"]) == ["approach", "reach"]
    assert table["pick"]["reach"] == pytest.approx({k: (a[k] + b[k]) / 2 for k in a})


# --------------------------------------------------------------------------- the parts sum to the command
_part = arrays(np.float64, 8, elements=st.floats(-0.5, 0.5, allow_nan=False))


@settings(max_examples=60, deadline=None)
@given(st.dictionaries(st.sampled_from(SKILL_PARTS), _part, min_size=1), st.booleans())
def test_the_parts_sum_to_the_asked_command(parts, vehicle):
    if not vehicle:
        parts = {k: np.r_[np.zeros(4), v[4:]] for k, v in parts.items()}
    cmd = Command.from_parts(parts, vehicle=vehicle)
    split = cmd.split()
    assert set(split) == set(SKILL_PARTS)
    np.testing.assert_allclose(sum(split.values()), stack_setpoints(cmd.vehicle, cmd.ee), atol=1e-12)
    f = part_fractions(split)[0]
    if np.isfinite(f).all():
        assert f.sum() == pytest.approx(1.0)
        assert learned_share(split) == pytest.approx(f[0] + f[1])


_scaled_part = arrays(
    np.float64, 8, elements=st.one_of(st.floats(-1e3, 1e3, allow_nan=False), st.just(0.0), st.just(math.nan))
)


@settings(max_examples=200, deadline=None)
@given(st.dictionaries(st.sampled_from(PARTS), _scaled_part, min_size=1))
def test_a_ticks_learned_share_is_part_fractions_row_exactly(parts):
    # the per-tick share the executor logs is the sum of part_fractions' learned columns, to the bit
    f = part_fractions(parts)[0]
    expected = float(f[0] + f[1]) if np.isfinite(f).all() else 0.0
    assert learned_share(parts) == expected


def _sums_hold(log):
    """Every tick: the skill's parts sum to the asked command, and with safety to the one sent."""
    a = log.arrays()
    asked = sum(a[f"part_{k}"] for k in SKILL_PARTS)
    sent = np.nan_to_num(np.hstack([a["cmd_vehicle"], a["cmd_ee"]]), nan=0.0)
    np.testing.assert_allclose(asked + a["part_safety"], sent, atol=1e-9)
    for k in PARTS:
        assert np.all(np.isfinite(a[f"part_{k}"])), k


# --------------------------------------------------------------------------- episodes
def test_a_pick_episode_splits_every_phase(memory):
    robot = KinematicRobot(target=PICK_TARGET, vehicle=(0.0, 0.0, 0.0, 0.0))
    res = Executor(robot, memory, action="pick-up", object="box", grasp="top").run()
    assert res.completed, res.reason
    _sums_hold(res.log)
    split = res.log.command_split()
    assert set(split) == {"approach", "reach", "manipulation"}
    for phase, parts in split.items():
        assert sum(parts.values()) == pytest.approx(1.0), phase
    assert res.log.outcome["command_split"] == split
    # measured on this world: HAND_WRITTEN_PICK below
    for phase, bound in HAND_WRITTEN_PICK.items():
        assert split[phase]["hand_written"] <= bound, (phase, split[phase])


def test_a_pick_started_off_the_demonstrated_start_adapts_it_by_the_models_coupling(memory):
    """The tip starts 11 cm off where the first run started: the approach's start-goal adaptation
    (coupling) grows with the offset (measured 0.15 -> 0.29), the learned path's own velocity
    (model) carries the rest, and nothing is hand-written."""
    split = {}
    for key, ee in (("near", (0.6, 0.0, 0.0)), ("off", (0.6, 0.1, 0.05))):
        robot = KinematicRobot(target=PICK_TARGET, vehicle=(0.0, 0.0, 0.0, 0.0), ee_offset=ee)
        res = Executor(robot, memory, action="pick-up", object="box", grasp="top").run()
        assert res.completed, res.reason
        _sums_hold(res.log)
        split[key] = res.log.command_split()
    assert split["off"]["approach"]["coupling"] > split["near"]["approach"]["coupling"] + 0.1
    assert split["off"]["approach"]["model"] > 0.5
    for phase in ("approach", "reach", "manipulation"):
        assert split["off"][phase]["hand_written"] <= 0.01, (phase, split["off"][phase])


def test_a_valve_episode_splits_every_phase_and_the_turn_is_hand_written(memory):
    robot = KinematicRobot(target=(0.0, 0.0, 0.0), wall_x=0.0, vehicle=(-2.3, 0.1, 0.0, 0.0), current=(0, 0, 0))
    res = Executor(robot, memory, action="valve-turn", object="valve", grasp="front").run()
    assert res.completed, res.reason
    _sums_hold(res.log)
    split = res.log.command_split()
    assert set(split) == {"approach", "reach", "manipulation"}
    assert split["manipulation"]["hand_written"] == pytest.approx(1.0)
    assert res.log.learned_share()["manipulation"] == 0.0
    for phase, bound in HAND_WRITTEN_VALVE.items():
        assert split[phase]["hand_written"] <= bound, (phase, split[phase])


# --------------------------------------------------------------------------- the simulated world
@pytest.fixture(scope="module")
def sim_pick_url(tmp_path_factory):
    import trainers
    from cogskills.memory import SkillMemory
    from scenarios.expert_pick import record_pick

    url = f"sqlite:///{tmp_path_factory.mktemp('simpick') / 'sim.db'}"
    with SkillMemory(url) as m:
        m.register(record_pick("box", "top", 4, seed=3000))
        trainers.train(m)
    return url


def test_a_pick_up_in_the_world_turns_the_jaw_along_the_learned_roll(sim_pick_url):
    from cogskills.memory import SkillMemory
    from scenarios.pick import PickTask

    with SkillMemory(sim_pick_url, create=False) as m, PickTask(700, object="box", grasp="top") as task:
        res = Executor(task.robot, m, action="pick-up", object="box", grasp="top", config=ExecutorConfig(dt=0.05)).run(
            max_time=task.time_limit
        )
        ok = task.succeeded()
    assert res.completed and ok, res.reason
    _sums_hold(res.log)
    split = res.log.command_split()
    assert set(split) == {"approach", "reach", "manipulation"}
    a = res.log.arrays()
    approach = a["phase"][:, 0] == 0
    # the roll's learned course is the model's: the model part turns the jaw in the approach
    assert np.abs(a["part_model"][approach, 7]).max() > 0.01
    # and in the lift, where the jaw plays the learned roll from where it closed
    lift = a["phase"][:, 0] == 2
    assert np.abs(a["part_model"][lift, 7]).max() > 0.01
    assert np.all(a["part_hand_written"][lift, 7] == 0.0)
    for phase, bound in HAND_WRITTEN_SIM_PICK.items():
        assert split[phase]["hand_written"] <= bound, (phase, split[phase])
