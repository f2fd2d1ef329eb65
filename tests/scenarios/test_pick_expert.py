"""The pick/push task and its scripted expert: success, determinism, labels and features."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

import scenarios
from cogskills.data import Demonstration
from cogskills.execution.robot import Robot
from cogskills.validation import ValidationError
from scenarios.expert_pick import DOF_NAMES, PUSH_ADVANCE, PickExpert, phases_from_distance, record_pick
from scenarios.pick import LIFT_HEIGHT, PICK_OBJECTS, PUSH_DISTANCE, ObjectScanner, PickTask

GRASPS = ("top", "lateral", "front")


def _success_rate(demos: list[Demonstration]) -> float:
    return float(np.mean([d.meta["success"] for d in demos]))


# ------------------------------------------------------------ expert success
@pytest.mark.parametrize("obj,grasp", list(itertools.product(PICK_OBJECTS, GRASPS)))
def test_expert_picks_every_object_with_every_grasp(obj, grasp):
    (demo,) = record_pick(obj, grasp, 1, seed=500)
    assert demo.meta["success"], demo.meta
    assert demo.meta["lift"] >= LIFT_HEIGHT
    assert demo.meta["achieved_grasp"] == grasp
    assert (demo.action, demo.object, demo.grasp) == ("pick-up", obj, grasp)


@pytest.mark.slow
@pytest.mark.parametrize("obj,grasp", list(itertools.product(PICK_OBJECTS, GRASPS)))
def test_expert_pick_success_at_least_95_percent(obj, grasp):
    demos = record_pick(obj, grasp, 20, seed=1000)
    assert _success_rate(demos) >= 0.95


@pytest.mark.parametrize("obj,grasp", [("box", "front"), ("vessel", "lateral")])
def test_push_moves_the_object_the_asked_way(obj, grasp):
    (demo,) = record_pick(obj, grasp, 1, seed=600, action="push")
    assert demo.action == "push"
    assert demo.meta["success"]
    assert demo.meta["pushed"] >= PUSH_DISTANCE
    assert demo.meta["lift"] < 0.03  # pushed along the seabed, not carried


def test_a_push_is_labelled_manipulation_from_where_it_meets_the_object():
    """The manipulation starts at the contact, before the object moves, whatever its heading.

    A push's grasp point kept in the object's frame lay off the pushed line of a turned
    box, the tip never came within the threshold of it and the push was labelled reach.
    """
    demos = record_pick("box", "front", 2, seed=3160, action="push")
    for d in demos:
        assert d.meta["success"]
        i0 = int(np.argmax(d.phase == "manipulation"))
        assert d.phase[i0] == "manipulation"
        start = d.features["object_pose"][0, :2]
        moved = np.linalg.norm(d.features["object_pose"][:, :2] - start, axis=1)
        assert moved[i0] < 0.01, f"the object had moved {moved[i0]:.3f} m when manipulation began"
        assert moved[-1] - moved[i0] >= PUSH_DISTANCE


def test_a_stone_that_turns_on_the_jaw_is_pushed_on_to_the_advance_watched_for():
    """The teacher pushes until the object has advanced, steering onto its centre line.

    On this world an open-loop push of the tip's planned length let the stone spin off the
    jaw (it turned by 2.2 rad and advanced 0.12 m).
    """
    (demo,) = record_pick("stone", "front", 1, seed=2009, action="push")
    assert demo.meta["success"]
    assert demo.meta["pushed"] >= PUSH_ADVANCE
    yaw = demo.features["object_pose"][:, 3]
    assert np.ptp(yaw) < 1.0, "the stone spun on the jaw"


def test_phases_start_manipulation_at_the_first_contact():
    d = np.array([0.5, 0.3, 0.19, 0.1, 0.04, 0.035, 0.036, 0.02, 0.09])
    touch = np.array([False] * 5 + [True, False, False, False])
    assert list(phases_from_distance(d)) == ["approach"] * 2 + ["reach"] * 5 + ["manipulation"] * 2
    assert list(phases_from_distance(d, contact=touch)) == ["approach"] * 2 + ["reach"] * 3 + ["manipulation"] * 4
    with pytest.raises(ValidationError, match="contact"):
        phases_from_distance(d, contact=touch[:3])


@pytest.mark.slow
@pytest.mark.parametrize("obj,grasp", list(itertools.product(PICK_OBJECTS, ("front", "lateral"))))
def test_push_success_at_least_95_percent(obj, grasp):
    demos = record_pick(obj, grasp, 20, seed=2000, action="push")
    assert _success_rate(demos) >= 0.95


def test_push_direction_and_check_are_consistent():
    """A push that moved the object the other way is not a success."""
    with PickTask(3, object="box", grasp="lateral", action="push") as task:
        body = task.world.target_id
        pos, orn = task.client.getBasePositionAndOrientation(body)
        d = task.push_direction
        for sign, ok in ((-1.0, False), (1.0, True)):
            task.client.resetBasePositionAndOrientation(
                body, [pos[0] + sign * 0.25 * d[0], pos[1] + sign * 0.25 * d[1], pos[2]], orn
            )
            assert task.pushed() == pytest.approx(sign * 0.25, abs=1e-6)
            assert task.succeeded() is ok


def test_a_pick_with_the_wrong_grasp_is_not_a_success():
    """Lift a box with a top grasp in a task that asked for a front grasp."""
    with PickTask(5, object="box", grasp="front") as task:
        task.closing_axis = np.array([0.0, 0.0, -1.0])
        assert task.achieved_grasp() == "top"
        task.closing_axis = np.array([np.cos(0.9), np.sin(0.9), -0.3])
        assert task.achieved_grasp() == "lateral"
        task.closing_axis = np.array([np.cos(0.45), np.sin(0.45), -0.3])
        assert task.achieved_grasp() is None
        task.closing_axis = np.array([1.0, 0.05, -0.4])
        assert task.achieved_grasp() == "front"
        task.closing_axis = np.array([0.0, 0.0, -1.0])
        body = task.world.target_id
        pos, orn = task.client.getBasePositionAndOrientation(body)
        task.client.resetBasePositionAndOrientation(body, [pos[0], pos[1], pos[2] + 0.3], orn)
        assert task.world.lifted(LIFT_HEIGHT)
        assert not task.succeeded()  # not held, and not the asked grasp


def test_task_reset_restores_the_world():
    with PickTask(6, object="vessel", grasp="top") as task:
        start = task.world.position().copy()
        expert = PickExpert(task, np.random.default_rng(0))
        expert.pick_up()
        assert task.succeeded()
        obs = task.reset()
        assert obs.time == 0.0 and task.closing_axis is None
        np.testing.assert_allclose(task.world.position(), start, atol=1e-9)
        assert not task.succeeded()


def test_untouched_object_is_not_a_success():
    with PickTask(4, object="stone", grasp="top") as task:
        assert isinstance(task.robot, Robot)
        task.robot.advance(1.0)
        assert not task.held() and not task.succeeded()


# ------------------------------------------------------------- determinism
def test_same_seed_same_demonstration():
    a = record_pick("stone", "top", 1, seed=42)[0]
    b = record_pick("stone", "top", 1, seed=42)[0]
    assert a == b
    np.testing.assert_array_equal(a.x, b.x)
    assert a.meta == b.meta
    c = record_pick("stone", "top", 1, seed=43)[0]
    assert c != a


# ------------------------------------------------------- labels and features
def test_demonstration_layout():
    # the recording's layout, not perception: the privileged sensors, so the sensed distance
    # reaches the grasp point as the true one does (with the honest detector it stays cm off)
    from scenarios.sensors import SensorNoise

    (d,) = record_pick("vessel", "front", 1, seed=7, noise=SensorNoise.none())
    n = d.n_samples
    assert d.dof_names == DOF_NAMES
    assert d.x.shape == (n, 7)
    assert list(d.angular) == [True] * 4 + [False] * 3
    assert d.features["theta"].shape == (n, 4)
    np.testing.assert_array_equal(d.features["theta"], d.x[:, :4])
    assert d.features["laser"].shape[0] == n and d.features["laser"].shape[1] >= 16
    assert d.features["distance"].shape == (n, 1)
    np.testing.assert_array_equal(d.features["current"], np.zeros((n, 3)))
    # phases are ordered approach -> reach -> manipulation, each present
    order = {"approach": 0, "reach": 1, "manipulation": 2}
    idx = np.array([order[p] for p in d.phase])
    assert np.all(np.diff(idx) >= 0)
    assert set(d.phase) == set(order)
    # the distance falls to the grasp point before manipulation
    dist = d.features["distance"][:, 0]
    assert dist[0] > 0.3 and dist[idx == 2].min() < 0.025
    assert d.t[0] == 0.0 and np.all(np.diff(d.t) > 0)
    assert isinstance(d.meta["success"], bool)


def test_laser_features_tell_the_objects_apart():
    """Leave-one-out nearest centroid on the first laser scan classifies every object."""
    feats, labels = [], []
    for grasp in GRASPS:
        for obj in PICK_OBJECTS:
            for seed in range(4):
                with PickTask(seed, object=obj, grasp=grasp) as task:
                    feats.append((grasp, task.start_observation.laser.copy()))
                    labels.append(obj)
    for g in GRASPS:
        rows = [i for i, (gg, _) in enumerate(feats) if gg == g]
        x = np.array([feats[i][1] for i in rows])
        y = np.array([labels[i] for i in rows])
        for k in range(len(rows)):
            keep = np.arange(len(rows)) != k
            cents = {o: x[keep & (y == o)].mean(axis=0) for o in PICK_OBJECTS}
            pred = min(cents, key=lambda o: np.linalg.norm(x[k] - cents[o]))
            assert pred == y[k], (g, k)
        # and the object means are well apart relative to the seed-to-seed spread
        spread = max(np.linalg.norm(x[y == o] - x[y == o].mean(axis=0), axis=1).max() for o in PICK_OBJECTS)
        means = [x[y == o].mean(axis=0) for o in PICK_OBJECTS]
        gap = min(np.linalg.norm(a - b) for a, b in itertools.combinations(means, 2))
        assert gap > spread


def test_registered_scenarios():
    assert {"pick", "push"} <= set(scenarios.names())
    sc = scenarios.load("pick", seed=1, object="vessel", grasp="lateral")
    try:
        assert isinstance(sc, PickTask) and sc.action == "pick-up"
        assert sc.robot.tool == "jaw" and sc.robot.hold_vehicle
    finally:
        sc.close()
    sc = scenarios.load("push", seed=1, object="box")
    try:
        assert sc.action == "push" and sc.grasp == "front"
    finally:
        sc.close()


# ------------------------------------------------------------- validation
def test_phases_from_distance():
    d = [0.5, 0.25, 0.21, 0.1, 0.25, 0.02, 0.3, np.nan]
    assert list(phases_from_distance(d)) == [
        "approach",
        "approach",
        "approach",
        "reach",
        "reach",
        "manipulation",
        "manipulation",
        "manipulation",
    ]
    assert list(phases_from_distance([np.nan, 0.01])) == ["approach", "manipulation"]
    with pytest.raises(ValidationError, match="reach > manipulation > 0"):
        phases_from_distance([0.1], reach=0.01, manipulation=0.1)
    with pytest.raises(ValidationError, match="Expected d with 1 dimension"):
        phases_from_distance(np.zeros((2, 2)))


def test_record_pick_validation():
    with pytest.raises(ValidationError, match="Expected attempts as a positive integer"):
        record_pick("box", "top", 0, seed=0)
    with pytest.raises(ValidationError, match="Expected seed as an integer"):
        record_pick("box", "top", 1, seed=1.5)
    with pytest.raises(ValidationError, match="unknown object 'rock'"):
        record_pick("rock", "top", 1, seed=0)
    with pytest.raises(ValidationError, match="unknown grasp 'side'"):
        record_pick("box", "side", 1, seed=0)
    with pytest.raises(ValidationError, match="a push is made with grasp 'front'"):
        record_pick("box", "top", 1, seed=0, action="push")
    with pytest.raises(ValidationError, match="not a pick-world action"):
        record_pick("box", "top", 1, seed=0, action="valve-turn")


def test_scanner_validation():
    with PickTask(0, object="box", grasp="top") as task:
        with pytest.raises(ValidationError, match="even n_beams >= 16"):
            ObjectScanner(task.client, task.robot.body, (1.2, 0.0, -0.7), n_beams=15)
