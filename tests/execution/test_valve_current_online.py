"""The current followed during an attempt: the switching current and the online estimator."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

import scenarios
from cogskills.validation import ValidationError
from scenarios._pilot import PoseController
from scenarios.current import SwitchingCurrent, WaterCurrent, switch_at_reach
from scenarios.estimator import CurrentEstimator, OnlineCurrentEstimator, begin_valve_attempt


def test_switching_current_changes_level_once_and_reset_brings_the_first_back():
    cur = SwitchingCurrent("none", "high", seed=3)
    np.testing.assert_allclose(cur.steady, 0.0)
    cur.switch(12.5)
    high = WaterCurrent.from_level("high", direction=(0.0, -1.0, 0.0))
    np.testing.assert_allclose(cur.steady, high.steady)
    assert cur.level == "high" and cur.switched and cur.switch_time == 12.5
    assert cur.sigma == pytest.approx(high.sigma) and np.linalg.norm(cur.velocity() - cur.steady) > 0
    cur.switch(20.0)  # once per attempt
    assert cur.switch_time == 12.5
    cur.reset(3)
    np.testing.assert_allclose(cur.steady, 0.0)
    assert not cur.switched and cur.level == "none"
    down = SwitchingCurrent("high", "none")
    down.switch()
    np.testing.assert_allclose(down.velocity(), 0.0)  # no gusts in still water


def test_the_switch_happens_when_the_tool_nears_the_valve():
    hooks = []
    tip = {"p": np.array([-1.0, 0.0, 0.0])}
    robot = SimpleNamespace(
        add_control_hook=hooks.append,
        arm=SimpleNamespace(tip_pose=lambda: (tip["p"], np.eye(3))),
        time=0.0,
    )
    world = SimpleNamespace(robot=robot, to_valve_frame=lambda p: np.asarray(p, float))
    cur = SwitchingCurrent("none", "high")
    switch_at_reach(world, cur, distance=0.3)
    (hook,) = hooks
    hook(robot)
    assert not cur.switched
    tip["p"] = np.array([-0.25, 0.05, 0.0])
    robot.time = 7.0
    hook(robot)
    assert cur.switched and cur.switch_time == 7.0
    with pytest.raises(ValidationError, match="distance"):
        switch_at_reach(world, cur, distance=0.0)


def _hold(world, seconds):
    robot = world.robot
    pose = PoseController()
    obs = robot.sense()
    target = np.array([*obs.vehicle_pose[:3], obs.vehicle_pose[5]])
    out = []
    for _ in range(int(round(seconds / robot.control_dt))):
        robot.command_vehicle(pose(obs.vehicle_pose, target))
        obs = robot.advance(robot.control_dt)
        out.append(np.array(robot.current_estimate, float))
    return np.array(out)


def test_online_estimate_follows_a_switch_of_the_current():
    cur = SwitchingCurrent("high", "none")
    world = scenarios.load("valve_turning", seed=11, current=cur, valve=1)
    try:
        est = CurrentEstimator(hold_time=6.0, settle_time=3.0)
        once = begin_valve_attempt(world, 11, est)
        assert abs(once[1]) > 5.0  # the papers' high current, about 8.5 N sideways
        OnlineCurrentEstimator(est, tau=2.0).attach(world.robot)
        before = _hold(world, 8.0)
        # holding station in the same current: the online estimate agrees with the one made before
        assert np.linalg.norm(before[-20:].mean(axis=0) - once) < 2.0
        cur.switch(world.robot.time)
        after = _hold(world, 15.0)
        assert np.linalg.norm(after[-20:].mean(axis=0)) < 2.0  # the current is gone, and so is the estimate
        # it changes smoothly: no jump larger than a tenth of the step between two control periods
        steps = np.linalg.norm(np.diff(np.vstack([before, after]), axis=0), axis=1)
        assert steps.max() < 0.1 * np.linalg.norm(once)
    finally:
        world.close()


def test_online_estimator_needs_a_calibration():
    with pytest.raises(ValidationError, match="calibrated"):
        OnlineCurrentEstimator(CurrentEstimator())
    est = CurrentEstimator()
    est.calibration_ = np.zeros(3)
    with pytest.raises(ValidationError, match="tau"):
        OnlineCurrentEstimator(est, tau=0.0)


def test_switching_cell_runs_both_estimates_in_the_same_worlds():
    from missions.campaigns import valve_switching_specs

    specs = valve_switching_specs([0, 1], valves=(0, 2), turns=1)
    assert len(specs) == 2 * 2 * 2 * 2
    by_world: dict[int, set] = {}
    for s in specs:
        by_world.setdefault(s["world_seed"], set()).add(s["estimate"])
        assert s["strategy"] == "pdmp" and s["level"] == s["switch"].split(">")[0]
    assert all(v == {"online", "once"} for v in by_world.values())
    assert len(by_world) == 8
    with pytest.raises(ValidationError, match="valve index"):
        valve_switching_specs([0], valves=(5,))


def test_a_switching_episode_switches_and_reports_its_share(trained_url, tmp_path):
    from missions.campaigns import valve_switching_specs
    from missions.campaigns._episodes import run_episode

    spec = next(s for s in valve_switching_specs([0], valves=(1,)) if s["estimate"] == "online")
    res = run_episode(spec, trained_url, log_dir=str(tmp_path))
    assert not res.get("error"), res["reason"]
    assert res["switch_time"] is not None  # the tool came near the valve: the current changed
    assert set(res["learned_share"]) >= {"approach"}
    assert all(0.0 <= v <= 1.0 for v in res["learned_share"].values())
    assert any(p.name.endswith("_nonetohigh_online_none_s0_v1_t0.json") for p in tmp_path.iterdir())
