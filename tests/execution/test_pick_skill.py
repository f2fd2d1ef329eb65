"""The push of the pick skill: the pushed line, the closed-loop stopping rule, a push in the world."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from cogskills.data import Demonstration
from cogskills.execution import Executor, ExecutorConfig, canonical_pick_demo
from cogskills.execution._frames import pick_side
from cogskills.memory import SkillMemory
from cogskills.tasks.pick import PickSkill
from cogskills.tasks.pick.skill import (
    PUSH_AGAIN,
    PUSH_CENTRE_GAIN,
    PUSH_CENTRE_MAX,
    PUSH_MAX_EXTENSION,
    PUSH_MOVED,
    REACH_SPEED,
    _PushState,
)
from cogskills.testing import KinematicRobot
from cogskills.validation import ValidationError
from tests._doubles import OffFromAfar

DT = 0.05
PUSH_TARGET = (0.6, 0.0, -0.4)
PUSH_LENGTH = 0.30


# --------------------------------------------------------------------------- the pushed line
def test_forward_pushes_are_mirrored_by_their_side():
    assert pick_side("front", "push", -0.4) == -1.0 and pick_side("front", "push", 0.4) == 1.0
    assert pick_side("front", "pick-up", -0.4) == 1.0
    d = push_demo(np.random.default_rng(0), side=-1.0)
    c = canonical_pick_demo(d)
    i0 = int(np.flatnonzero(d.phase == "manipulation")[0])
    np.testing.assert_allclose(c.x[:, 1], -(d.x[:, 5] - d.x[i0, 5]))


# --------------------------------------------------------------------------- the stopping rule
def _state(length=0.3):
    return _PushState(np.zeros(3), np.array([0.05, 0.0, 0.0]), np.array([1.0, 0.0, 0.0]), length, 0.7, 0.05)


def test_stopping_rule_measures_the_free_travel_and_stops_at_the_distance():
    ps = _state()
    ps.observe(np.array([0.02, 0, 0]), np.array([0.05, 0, 0]))  # not touching yet
    assert ps.gap is None and ps.goal() == pytest.approx(0.3)
    ps.observe(np.array([0.04, 0, 0]), np.array([0.05 + PUSH_MOVED, 0, 0]))  # it moves
    assert ps.gap == pytest.approx(0.04 - PUSH_MOVED)
    goal = 0.3 - ps.gap
    tip = np.array([0.3, 0, 0])
    assert ps.should_extend(tip, np.array([0.05 + goal - 0.01, 0, 0]), tip)
    ps.extension = 0.01
    assert not ps.should_extend(tip, np.array([0.05 + goal + 1e-6, 0, 0]), tip)
    assert ps.finished and ps.stop_reason == "distance"
    assert not ps.should_extend(tip, np.array([0.05, 0, 0]), tip), "a finished push stays finished"


@given(st.floats(-math.pi, math.pi), st.floats(0.02, 0.5), st.floats(-0.5, 0.5), st.floats(-0.5, 0.5))
def test_push_heading_is_the_direction_of_the_farthest_tip_travel(heading, dist, cx, cy):
    from cogskills.execution import push_heading

    c = np.array([cx, cy, 0.0])
    u = np.array([math.cos(heading), math.sin(heading), 0.0])
    s = np.linspace(0.0, 1.0, 30)[:, None]
    path = c + dist * s * u + np.array([0.0, 0.0, 0.05]) * s  # out along u, rising a little
    path = np.vstack([path, path[-1] - 0.3 * dist * u])  # and back a little at the end
    h = push_heading(path, c)
    assert math.cos(h - heading) == pytest.approx(1.0, abs=1e-9)
    assert push_heading(np.repeat(c[None], 5, 0), c, default=0.7) == 0.7  # no travel: the default


def test_a_learned_object_advance_is_the_goal_whatever_the_free_travel():
    """The demonstrated effect ends the push: the sensed object advance reaching it, not ``D - gap``
    (the free travel seen through a lagging estimate is centimetres too long, and the goal too short)."""
    ps = _PushState(np.zeros(3), np.zeros(3), np.array([1.0, 0.0, 0.0]), 0.3, 0.7, 0.05, advance=0.26)
    ps.observe(np.array([0.12, 0, 0]), np.array([PUSH_MOVED, 0, 0]))  # 11 cm of free travel seen
    assert ps.gap == pytest.approx(0.12 - PUSH_MOVED) and ps.goal() == pytest.approx(0.26)
    tip = np.array([0.3, 0, 0])
    assert ps.should_extend(tip, np.array([0.25, 0, 0]), tip)
    assert not ps.should_extend(tip, np.array([0.2601, 0, 0]), tip) and ps.stop_reason == "distance"


def test_the_demonstrated_push_advance_is_the_objects_travel_along_the_pushed_line():
    """Oracle: the object carried at 0.8 x the tip's travel from the contact on, then left where the
    push ended (the rise does not move it): its advance is 0.8 x 0.30 m along the pushed line."""
    import trainers

    rng = np.random.default_rng(5)
    demos = []
    for side in (1.0, -1.0):
        d = push_demo(rng, side=side)
        ee = d.x[:, 4:7]
        i0 = int(np.flatnonzero(d.phase == "manipulation")[0])
        travel = np.clip(ee[:, 0] - ee[i0, 0], 0.0, None)
        travel[np.argmax(travel) :] = travel.max()
        obj = np.zeros((d.n_samples, 4))
        obj[:, :3] = ee[i0] + np.array([0.05, 0.0, 0.0])
        obj[:, 0] += 0.8 * travel
        demos.append(dataclasses.replace(d, features={**d.features, "object_pose": obj}))
    canon = [canonical_pick_demo(d) for d in demos]
    want = [0.8 * float(np.max(d.x[:, 4] - d.x[int(np.flatnonzero(d.phase == "manipulation")[0]), 4])) for d in demos]
    for c, w in zip(canon, want):
        assert c.meta["push_advance"] == pytest.approx(w, abs=1e-9)
    metrics = trainers.mean_grasp_offset(canon)
    assert metrics["push_advance"] == pytest.approx(np.mean(want), abs=1e-9)
    assert metrics["push_advance_min"] == pytest.approx(min(want), abs=1e-9)
    assert metrics["push_advance_min"] < metrics["push_advance"]


def test_a_push_advance_that_is_not_a_distance_is_refused():
    from types import SimpleNamespace

    from cogskills.tasks.pick import PickSkill
    from cogskills.validation import ValidationError

    assert PickSkill._push_advance(SimpleNamespace(metrics={})) is None
    assert PickSkill._push_advance(SimpleNamespace(metrics={"push_advance": 0.25})) == 0.25
    for bad in (-0.1, 0.0, math.nan, "far", True):
        with pytest.raises(ValidationError, match="push_advance"):
            PickSkill._push_advance(SimpleNamespace(metrics={"push_advance": bad}))
        with pytest.raises(ValidationError, match="push_advance_min"):
            PickSkill._push_advance(SimpleNamespace(metrics={"push_advance_min": bad}), "push_advance_min")


def test_a_push_is_short_below_the_least_demonstrated_advance():
    """Stopped on the mean demonstrated advance (0.26 m), judged short only below the least one
    (0.22 m): an object moved within the demonstrations' range is moved as a demonstration moved it."""
    ps = _PushState(np.zeros(3), np.zeros(3), np.array([1.0, 0.0, 0.0]), 0.3, 0.7, 0.05, advance=0.26, least=0.22)
    tip = np.array([0.3, 0, 0])
    assert not ps.short(np.array([0.1, 0, 0])), "not short before the push is over"
    ps.extension = PUSH_MAX_EXTENSION * 0.3
    assert not ps.should_extend(tip, np.array([0.23, 0, 0]), tip) and ps.stop_reason == "extension limit"
    assert not ps.short(np.array([0.23, 0, 0]))
    assert ps.short(np.array([0.219, 0, 0]))
    ps.least = None
    assert ps.short(np.array([0.23, 0, 0])), "without the least advance: short of the goal"


def test_stopping_rule_limits_the_extension_and_stops_a_stalled_arm():
    ps = _state()
    ps.extension = PUSH_MAX_EXTENSION * 0.3
    assert not ps.should_extend(np.zeros(3), np.array([0.05, 0, 0]), np.zeros(3))
    assert ps.stop_reason == "extension limit"
    ps = _state()
    ps.extension = 0.02
    assert not ps.should_extend(np.zeros(3), np.array([0.05, 0, 0]), np.array([0.06, 0, 0]))
    assert ps.stop_reason == "stalled"


# --------------------------------------------------------------------------- a pushing test double
def _mj(p0, p1, n):
    tau = np.linspace(0.0, 1.0, n)[:, None]
    return p0 + (p1 - p0) * tau**3 * (10 - 15 * tau + 6 * tau**2)


def push_demo(rng, side=1.0):
    """Synthetic forward push: start -> above and behind -> contact -> push 0.30 m -> rise."""
    g = np.asarray(PUSH_TARGET, float) + rng.normal(0, 0.005, 3)
    g[1] *= side
    start = np.array([0.55, 0.0, 0.0]) + rng.normal(0, 0.005, 3)
    pre = g + np.array([-0.05, 0.0, 0.15])
    n1, n2, n3, n4 = int(rng.integers(50, 60)), int(rng.integers(35, 45)), int(rng.integers(95, 105)), 20
    push = _mj(g, g + [PUSH_LENGTH, 0, 0], n3)
    ee = np.vstack([_mj(start, pre, n1), _mj(pre, g, n2)[1:], push[1:], _mj(push[-1], push[-1] + [0, 0, 0.05], n4)[1:]])
    n = ee.shape[0]
    k = n1 + n2 - 1
    tgt = np.vstack([np.repeat(g[None], k, 0), np.vstack([push[1:], np.repeat(push[-1:], n4 - 1, 0)])])
    d = np.linalg.norm(ee - tgt, axis=1)
    idx = np.maximum.accumulate(np.where(d > 0.15, 0, np.where(d > 0.025, 1, 2)))
    theta = np.column_stack([ee[:, 1], ee[:, 2] * 0.5, -ee[:, 0], np.zeros(n)])
    return Demonstration(
        np.arange(n) * DT,
        np.hstack([theta, ee]),
        action="push",
        object="box",
        grasp="front",
        dof_names=("slew", "elevation", "elbow", "roll", "ee_x", "ee_y", "ee_z"),
        angular=(True, True, True, True, False, False, False),
        phase=np.array(["approach", "reach", "manipulation"])[idx],
        features={
            "theta": theta,
            "laser": 1.0 + rng.normal(0, 0.05, (n, 8)),
            "distance": d[:, None],
            "current": np.zeros((n, 3)),
        },
        source="synthetic",
        meta={"success": True, "side": side, "regime_level": "none"},
    )


@pytest.fixture(scope="module")
def push_url(tmp_path_factory):
    import trainers

    url = f"sqlite:///{tmp_path_factory.mktemp('push') / 'push.db'}"
    rng = np.random.default_rng(3)
    with SkillMemory(url) as m:
        m.register([push_demo(rng) for _ in range(4)])
        trainers.train(m, n_gaussians=10)
    return url


class PushRobot(KinematicRobot):
    """The kinematic robot with a pushable target: it moves ``slip`` x the tip's advance in contact.

    The target is the point behind the object's face (where the jaw meets it); the
    object's heading ``yaw`` is reported in the target pose; the object is pushed along
    its own x axis while the tip is within ``contact`` of the target. ``reach`` caps
    how far (world x) the ideal arm can go.
    """

    def __init__(self, *, slip=1.0, yaw=0.0, reach=math.inf, contact=0.2, **kw):
        self.slip, self.yaw, self.reach, self.contact = slip, yaw, reach, contact
        super().__init__(target=PUSH_TARGET, vehicle=(0.0, 0.0, 0.0, 0.0), **kw)
        self.start = self.target.copy()

    def sense(self):
        obs = super().sense()
        tp = None if obs.target_pose is None else np.array([*self.target, 0.0, 0.0, self.yaw])
        return dataclasses.replace(obs, target_pose=tp)

    def advance(self, duration):
        for _ in range(max(1, int(round(duration / DT)))):
            u = np.array([math.cos(self.yaw), math.sin(self.yaw), 0.0])
            before = self.ee.copy()
            self.ee = self.ee + self.ee_cmd[:3] * DT
            self.ee[0] = min(self.ee[0], self.reach)
            self.roll += self.ee_cmd[3] * DT
            rel = self.ee - self.target
            adv = float((self.ee - before) @ u)
            if self.gripper and np.linalg.norm(rel) < self.contact and rel @ u > -0.01 and adv > 0:
                self.target = self.target + self.slip * adv * u
            self._t += DT
        return self.sense()

    def pushed(self):
        u = np.array([math.cos(self.yaw), math.sin(self.yaw), 0.0])
        return float((self.target - self.start) @ u)


def _push(url, **kw):
    robot = PushRobot(**kw)
    with SkillMemory(url, create=False) as m:
        res = Executor(
            robot, m, action="push", object="box", grasp="front", config=ExecutorConfig(dt=DT, use_network=False)
        ).run()
    ends = [e for e in res.log.events if e["event"] == "push end"]
    return robot, res, ends


def test_a_faithful_push_plays_the_demonstrated_path(push_url):
    robot, res, ends = _push(push_url)
    assert res.completed
    assert ends and ends[0]["reason"] == "distance" and ends[0]["extension"] < 0.01
    assert robot.pushed() == pytest.approx(PUSH_LENGTH, abs=0.03)


def test_a_slipping_push_goes_on_until_the_target_moved_the_demonstrated_distance(push_url):
    robot, res, ends = _push(push_url, slip=0.8)
    assert res.completed
    (end,) = ends
    assert end["reason"] == "distance" and end["extension"] > 0.03
    assert end["moved"] >= end["goal"] >= PUSH_LENGTH - 0.05
    assert robot.pushed() >= 0.25, "without the extension 0.8 x 0.30 = 0.24 m"


def test_an_object_that_does_not_move_ends_the_push_at_the_extension_limit(push_url):
    robot, res, ends = _push(push_url, slip=0.0)
    assert res.completed and len(ends) == 1 + PUSH_AGAIN  # short every time: made again, then given up
    for end in ends:
        assert end["reason"] == "extension limit"
        assert end["extension"] == pytest.approx(PUSH_MAX_EXTENSION * PUSH_LENGTH, abs=0.03)


def test_an_arm_at_its_reach_ends_the_push_as_stalled(push_url):
    robot, res, ends = _push(push_url, slip=0.8, reach=PUSH_TARGET[0] + 0.31)
    assert res.completed and ends[0]["reason"] == "stalled"


def test_a_push_short_of_its_goal_is_made_again_from_the_approach(push_url):
    """The object slips under the jaw (0.5 x the tip's advance): the first push ends at its
    extension limit well short of the goal; the chain goes back to the approach and the second push, placed
    on the object where it is now seen, carries it on to the goal, counted from where it lay."""
    robot, res, ends = _push(push_url, slip=0.5)
    assert res.completed
    again = [e for e in res.log.events if e["event"] == "push again"]
    phases = [e["phase"] for e in res.log.events if e["event"] == "phase"]
    assert phases == ["approach", "reach", "manipulation"] * 2
    assert len(again) == 1 and again[0]["reason"] == "extension limit"
    assert again[0]["moved"] < again[0]["goal"] - 0.03
    assert [e["attempt"] for e in res.log.events if e["event"] == "push"] == [1, 2]
    (first, second) = ends
    assert second["reason"] == "distance" and second["moved"] >= second["goal"] == first["goal"]
    assert robot.pushed() >= second["goal"] - 0.01, "the advance counts from where the object first lay"
    assert robot.pushed() > first["moved"] + 0.05


def test_the_push_runs_along_the_asked_direction_whatever_the_objects_heading(push_url):
    """The teacher pushed along the asked direction (world x here); an object seen turned by 0.3 rad
    does not turn the path (pushing a round stone along its sensed axis made it spin off)."""
    robot, res, _ = _push(push_url, yaw=0.3)
    assert res.completed
    a = res.log.arrays()
    push = a["ee_pose"][a["phase"][:, 0] == 2, :3]
    i = int(np.argmax(np.linalg.norm(push[:, :2] - push[0, :2], axis=1) > 0.10))
    step = push[i] - push[0]
    # not turned by 0.3 rad; the centre-line shift follows the double's object, which slides along
    # its own axis, by a few millimetres
    assert abs(math.atan2(step[1], step[0])) < 0.1, "the first 10 cm of the push run along x"


class _HiddenOnceDriven(PushRobot):
    """The object drops out of the detector's view once the tip has pushed 0.2 m past its start."""

    def sense(self):
        obs = super().sense()
        if self.ee[0] > PUSH_TARGET[0] + 0.2:
            return dataclasses.replace(obs, target_pose=None)
        return obs


def test_a_push_short_where_last_seen_is_made_again_though_hidden_since(push_url):
    """The jaw hides the object once the tip is 0.2 m on: the push ends at its extension limit
    with the object short where it was last seen, and is made again on that sighting (the filter's
    prediction, carried on by the pushed object's speed, is not what is judged); the approach
    that comes round needs no fresh detection, and the second push carries the object on."""
    robot = _HiddenOnceDriven(slip=0.5)
    with SkillMemory(push_url, create=False) as m:
        res = Executor(
            robot, m, action="push", object="box", grasp="front", config=ExecutorConfig(dt=DT, use_network=False)
        ).run()
    assert res.completed and res.reason == "completed"
    (again,) = [e for e in res.log.events if e["event"] == "push again"]
    first, second = [e for e in res.log.events if e["event"] == "push end"]
    assert first["reason"] == "extension limit" and again["moved"] == pytest.approx(first["moved"])
    assert again["moved"] < 0.5 * again["goal"]
    assert [e["phase"] for e in res.log.events if e["event"] == "phase"] == ["approach", "reach", "manipulation"] * 2
    assert robot.pushed() > first["moved"] + 0.15, "the second push moved the object on"


class _CloserIsBetter(OffFromAfar, PushRobot):
    """A detector 4 cm off across until the tip is within 12 cm of the still object, exact after."""


def test_the_reach_of_a_push_follows_the_nearer_detections(push_url):
    """Goal adaptation: the push's reach places its goal on each new detection of the still object,
    so the jaw meets it where it is seen from close up, not 4 cm aside where it was seen from afar."""
    robot = _CloserIsBetter(slip=0.0)
    with SkillMemory(push_url, create=False) as m:
        res = Executor(
            robot, m, action="push", object="box", grasp="front", config=ExecutorConfig(dt=DT, use_network=False)
        ).run()
    a = res.log.arrays()
    first = int(np.flatnonzero(a["phase"][:, 0] == 2)[0])
    assert abs(a["ee_pose"][first, 1] - PUSH_TARGET[1]) < 0.01


# --------------------------------------------------------------------------- the simulated world
@pytest.fixture(scope="module")
def sim_push_url(tmp_path_factory):
    import trainers
    from scenarios.expert_pick import record_pick

    url = f"sqlite:///{tmp_path_factory.mktemp('simpush') / 'sim.db'}"
    with SkillMemory(url) as m:
        m.register(record_pick("box", "front", 3, seed=3140, action="push"))
        trainers.train(m)
    return url


def _sim_push(url, obj, seed):
    from scenarios.pick import PickTask

    with SkillMemory(url, create=False) as m, PickTask(seed, object=obj, grasp="front", action="push") as task:
        res = Executor(task.robot, m, action="push", object=obj, grasp="front", config=ExecutorConfig(dt=DT)).run(
            max_time=60.0
        )
        return res, task.pushed(), task.succeeded()


def test_autonomous_push_moves_the_box_in_the_world(sim_push_url):
    res, pushed, ok = _sim_push(sim_push_url, "box", 50070)
    assert res.completed and ok and pushed >= 0.2


@pytest.mark.slow
@pytest.mark.parametrize(
    "obj,seed",
    [("box", 51071), ("vessel", 51110), ("vessel", 50112), ("stone", 50081)],
)
def test_autonomous_push_in_the_world_slow(sim_push_url, obj, seed):
    """Stone and vessel answered from the box's skill (the memory's fallback); the two vessel
    worlds toppled the vessel 0.17-0.18 m on before a push short of its demonstrations was
    made again (docs/autonomy.md, "Pick skill: push")."""
    res, pushed, ok = _sim_push(sim_push_url, obj, seed)
    assert res.completed and ok and pushed >= 0.2


def test_a_faithful_push_is_the_models_command_and_an_extension_is_not(push_url):
    _, res, _ = _push(push_url)
    split = res.log.command_split()
    assert set(split) == {"approach", "reach", "manipulation"}
    # measured: 0.97 model, 0.03 tracking, 0.00 hand-written in a faithful push
    assert split["manipulation"]["model"] > 0.9 and split["manipulation"]["hand_written"] < 0.01
    # the approach starts off the demonstrated start: the path's start-goal map adapts it (coupling,
    # measured 0.16), nothing hand-written (a minimum-jerk blend made 0.19 of it before)
    assert split["approach"]["hand_written"] < 0.01
    assert split["approach"]["coupling"] > 0.05, split["approach"]
    # the skill's speed limit slows every part alike: the reach never exceeds it, the safety layer adds nothing
    a = res.log.arrays()
    reach = a["phase"][:, 0] == 1
    assert np.all(np.linalg.norm(a["cmd_ee"][reach, :3], axis=1) <= REACH_SPEED + 1e-9)
    assert np.all(a["part_safety"][reach] == 0.0)
    _, res_ext, (end, *_) = _push(push_url, slip=0.0)  # the object does not move: the push is extended
    assert end["reason"] == "extension limit"
    # the extension pushes past the demonstrated path: those ticks are the skill's, not the model's
    ext = res_ext.log.command_split()["manipulation"]
    assert ext["hand_written"] > 0.2  # measured 0.25
    assert res_ext.log.learned_share()["manipulation"] < res.log.learned_share()["manipulation"] - 0.3


@given(
    st.floats(-0.2, 0.2), st.floats(-0.2, 0.2), st.floats(-0.1, 0.1), st.floats(-math.pi, math.pi), st.integers(1, 400)
)
def test_the_push_path_follows_the_sensed_centre_line(ax, ay, az, heading, ticks):
    """Goal adaptation of the push: the shift integrates the across-axis offset, horizontal, clipped."""
    axis = np.array([math.cos(heading), math.sin(heading), 0.0])
    ps = _PushState(np.zeros(3), np.zeros(3), axis, 0.2, 0.7, 0.05)
    target = np.array([ax, ay, az])
    dt = 0.05
    for _ in range(ticks):  # the tip held still: the offset seen stays the same
        shift = ps.centre(np.zeros(3), target, dt)
    across = target.copy()
    across[2] = 0.0
    across -= (across @ axis) * axis
    want = PUSH_CENTRE_GAIN * dt * ticks * across
    n = float(np.linalg.norm(want))
    if n > PUSH_CENTRE_MAX:
        want *= PUSH_CENTRE_MAX / n
    np.testing.assert_allclose(shift, want, atol=1e-9)
    assert abs(shift @ axis) < 1e-9 and shift[2] == 0.0  # never along the push, never vertical


# --------------------------------------------------------------------------- another object's leaf
_sizes = st.tuples(st.floats(0.02, 0.3), st.floats(0.03, 0.3))


@given(
    st.tuples(st.floats(-0.15, 0.15), st.floats(-0.05, 0.05), st.floats(-0.1, 0.1)),
    st.sampled_from(["top", "front", "lateral"]),
    st.sampled_from(["pick-up", "push"]),
    _sizes,
    _sizes,
)
def test_a_grasp_point_carried_over_keeps_its_place_on_the_new_object(offset, grasp, action, leaf, now):
    """Oracle per anchor: a top grasp keeps its depth below the top, a side pick-up its fraction
    of the height, a push its height over the base; a side grasp or push keeps its distance from
    the face along x (unless that would cross the centre); y stays."""
    from cogskills.execution import carry_grasp_over

    o, le, e = np.array(offset), np.array(leaf), np.array(now)
    c = carry_grasp_over(o, grasp, le, e, action)
    assert c[1] == o[1]
    np.testing.assert_allclose(carry_grasp_over(o, grasp, le, le, action), o, atol=1e-15)  # the same object
    if grasp == "top":
        assert e[0] / 2 - c[2] == pytest.approx(le[0] / 2 - o[2], abs=1e-12)  # depth below the top
        assert c[0] == o[0]
    else:
        if action == "push":
            assert c[2] + e[0] / 2 == pytest.approx(o[2] + le[0] / 2, abs=1e-12)  # height over the base
        else:
            assert (c[2] + e[0] / 2) / e[0] == pytest.approx((o[2] + le[0] / 2) / le[0], abs=1e-12)  # fraction
        face = abs(o[0]) - le[1] / 2  # signed distance beyond the face the grasp is made at
        if o[0] == 0.0:
            assert c[0] == 0.0  # on the centre line: stays
        elif face + e[1] / 2 >= 0:
            assert abs(c[0]) - e[1] / 2 == pytest.approx(face, abs=1e-12)
            assert c[0] == 0 or np.sign(c[0]) == np.sign(o[0])
        else:
            assert c[0] == 0.0  # stops at the centre


def test_carry_grasp_over_validation():
    from cogskills.execution import carry_grasp_over
    from cogskills.validation import ValidationError

    with pytest.raises(ValidationError, match="leaf_extent"):
        carry_grasp_over(np.zeros(3), "top", np.array([0.1]), np.array([0.1, 0.1]))
    with pytest.raises(ValidationError, match="> 0"):
        carry_grasp_over(np.zeros(3), "top", np.array([0.0, 0.1]), np.array([0.1, 0.1]))
    with pytest.raises(ValidationError, match="action"):
        carry_grasp_over(np.zeros(3), "front", np.array([0.1, 0.1]), np.array([0.1, 0.1]), "valve-turn")


@pytest.mark.parametrize("fixed", [None, 1.0, -1.0])
def test_a_side_fixed_by_the_caller_is_the_side_the_push_runs_on(push_url, fixed):
    """The object lies 1 cm to starboard of the arm's axis: left to itself the skill takes the
    starboard side (``pick_side``); a caller that fixed the side (an open scene's stance) gets
    that side in every phase, whatever the object's sensed lateral place."""
    robot = PushRobot(slip=0.8)
    robot.target = robot.target + [0.0, -0.01, 0.0]
    robot.start = robot.target.copy()
    skill = PickSkill(ExecutorConfig(dt=DT, use_network=False), side=fixed)
    with SkillMemory(push_url, create=False) as m:
        res = Executor(robot, m, action="push", object="box", grasp="front", skill=skill, config=skill.cfg).run()
    assert res.completed
    assert skill.mirror[1] == (-1.0 if fixed is None else fixed)


@pytest.mark.parametrize("bad", [0.0, 0.5, 2])
def test_a_side_other_than_port_or_starboard_is_refused_by_name(bad):
    with pytest.raises(ValidationError, match="side"):
        PickSkill(ExecutorConfig(dt=DT), side=bad)
