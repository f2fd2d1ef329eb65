"""Open pick scenes: seeded layouts, the free vehicle, the teacher's grasp rule, anonymous detections, monitors."""

from __future__ import annotations

import math
from itertools import combinations

import numpy as np
import pybullet as pb
import pytest

import scenarios
from cogskills.execution import Detection
from cogskills.validation import ValidationError
from scenarios._bullet import BulletClient
from scenarios._detector import default_cameras
from scenarios._pick_world import OBJECT_SPECS, ObjectSpec, make_object_body
from scenarios._scene_detector import SceneDetector, WatchedBody
from scenarios._scene_layout import (
    MIN_SPACING,
    OBSTACLE_GAP,
    START_DISTANCE,
    WORK_AREA,
    Obstacle,
    SceneLayout,
    SceneMission,
    SceneObject,
    draw_layout,
    footprint,
    overlaps,
)
from scenarios._scene_rule import pick_stances, teacher_grasp
from scenarios.pick import _GRASP_CONFIG, PUSH_DISTANCE
from scenarios.pick_scene import PickScene
from scenarios.sensors import SensorNoise

# ---------------------------------------------------------------- layouts


def test_layout_is_seeded_and_deterministic():
    a, b = draw_layout(17), draw_layout(17)
    assert a == b
    assert draw_layout(18) != a
    # the same seed, pick-up or push: the same objects and obstacles (the mission never lays them out)
    push = draw_layout(17, action="push")
    assert push.objects == a.objects and push.obstacles == a.obstacles and push.goal == a.goal
    assert push.mission.direction is not None and a.mission.direction is None
    assert math.hypot(*push.mission.direction) == pytest.approx(1.0)


def _footprint(o):
    return footprint(o.xy, o.yaw, o.spec.size[0], o.spec.size[1])


@pytest.mark.parametrize("objects", [1, 2, 3, None])
def test_layout_keeps_spacing_area_and_start_distance(objects):
    counts = set()
    for seed in range(40):
        lay = draw_layout(seed, objects=objects)
        counts.add(len(lay.objects))
        if objects is not None:
            assert len(lay.objects) == objects
        assert len({o.kind for o in lay.objects}) == len(lay.objects)
        for o in lay.objects:
            assert max(abs(o.xy[0]), abs(o.xy[1])) <= WORK_AREA
        for p, q in combinations(lay.objects, 2):
            assert math.dist(p.xy, q.xy) >= MIN_SPACING
        for ob in lay.obstacles:
            assert not any(overlaps(_footprint(ob), _footprint(o), OBSTACLE_GAP) for o in lay.objects)
        d = math.dist(lay.start_pose[:2], lay.goal_object.xy)
        assert START_DISTANCE[0] <= d <= START_DISTANCE[1]
        assert lay.mission.object == lay.goal_object.kind
    if objects is None:
        assert counts == {1, 2, 3}


def test_layout_rejects_bad_options():
    with pytest.raises(ValidationError, match="objects"):
        draw_layout(0, objects=4)
    with pytest.raises(ValidationError, match="action"):
        draw_layout(0, action="turn")


def test_scene_records_validate_their_fields():
    with pytest.raises(ValidationError, match="SceneObject.kind"):
        SceneObject("barrel", (0.0, 0.0), 0.0)
    with pytest.raises(ValidationError, match="Obstacle.kind"):
        Obstacle("reef", (0.0, 0.0), 0.0, OBJECT_SPECS["box"])
    with pytest.raises(ValidationError, match="direction"):
        SceneMission("push", "box")
    with pytest.raises(ValidationError, match="unit"):
        SceneMission("push", "box", (1.0, 1.0))
    with pytest.raises(ValidationError, match="action"):
        SceneMission("turn", "box")


def test_some_layouts_have_obstacles_of_both_kinds():
    kinds = [ob.kind for seed in range(30) for ob in draw_layout(seed).obstacles]
    assert "rock" in kinds and "wall" in kinds


# ---------------------------------------------------------------- the teacher's rule


def _rock(xy, height=0.25):
    return Obstacle("rock", xy, 0.0, ObjectSpec("rock", "hull", (0.4, 0.3, height), 0.0, 0.9, (0.4, 0.4, 0.4, 1.0)))


def _wall(xy, yaw=math.pi / 2, height=0.7):
    return Obstacle("wall", xy, yaw, ObjectSpec("wall", "box", (1.0, 0.12, height), 0.0, 0.8, (0.5, 0.5, 0.5, 1.0)))


def _scene(obstacles=(), yaw=0.0, kind="box", others=(), action="pick-up", direction=None):
    objs = (SceneObject(kind, (0.0, 0.0), yaw), *others)
    return SceneLayout(0, 0.0, objs, tuple(obstacles), 0, SceneMission(action, kind, direction), (-2.5, 0.0, 1.3, 0.0))


def test_rule_open_seabed_admits_every_grasp():
    d = teacher_grasp(_scene())
    assert set(d.admissible) == {"top", "front", "lateral"}
    assert d.chosen == "top" and not d.excluded
    # of the two top stances, the one nearer the vehicle's start (-2.5, 0)
    assert d.stance is not None and d.stance.xy[0] < 0


def test_rule_low_rocks_under_the_low_hull_exclude_front_only():
    rocks = (_rock((-2.35, 0.0)), _rock((2.35, 0.0)))
    d = teacher_grasp(_scene(rocks))
    assert "front" not in d.admissible
    assert "under the vehicle" in d.excluded["front"]
    assert "top" in d.admissible  # the top stance hovers higher and further in
    # taller rocks reach the top stance's hull too
    tall = teacher_grasp(_scene((_rock((-1.5, 0.0), 0.6), _rock((1.5, 0.0), 0.6))))
    assert "top" not in tall.admissible and "front" not in tall.admissible


def test_rule_walls_across_both_ends_and_the_heading():
    walls = (_wall((-0.9, 0.0)), _wall((0.9, 0.0)))
    d = teacher_grasp(_scene(walls))
    assert "top" not in d.admissible and "front" not in d.admissible
    assert {"top", "front"} <= set(d.excluded)
    # the same walls, the box turned a quarter turn: its corridors run along y, clear of them
    turned = teacher_grasp(_scene(walls, yaw=math.pi / 2))
    assert {"top", "front"} <= set(turned.admissible)


def test_rule_one_blocked_end_leaves_the_other():
    d = teacher_grasp(_scene((_wall((-0.9, 0.0)),)))
    assert "front" in d.admissible and "top" in d.admissible
    assert d.stance is not None and d.stance.xy[0] > 0  # the free end, though farther from the start


def test_rule_another_object_in_the_corridor():
    stance = pick_stances(SceneObject("box", (0.0, 0.0), 0.0), "front")[0]
    mid = stance.corridor.mean(axis=0)
    other = SceneObject("stone", (float(mid[0]), float(mid[1])), 0.0)
    stance2 = pick_stances(SceneObject("box", (0.0, 0.0), 0.0), "front")[1]
    mid2 = stance2.corridor.mean(axis=0)
    other2 = SceneObject("vessel", (float(mid2[0]), float(mid2[1])), 0.0)
    d = teacher_grasp(_scene(others=(other, other2)))
    assert "front" not in d.admissible and "corridor" in d.excluded["front"]


def test_rule_push_needs_a_clear_path():
    free = teacher_grasp(_scene(action="push", direction=(1.0, 0.0)))
    assert free.chosen == "front" and set(free.admissible) == {"front", "lateral"}
    blocked = teacher_grasp(_scene((_rock((0.35, 0.0)),), action="push", direction=(1.0, 0.0)))
    assert blocked.admissible == () and blocked.chosen is None
    assert "path" in blocked.excluded["front"]


def test_rule_grasp_counts_vary_over_seeds():
    counts = [len(teacher_grasp(draw_layout(seed)).admissible) for seed in range(60)]
    assert sum(c >= 2 for c in counts) > 40  # most scenes offer a choice
    assert any(c < 3 for c in counts) and any(c == 3 for c in counts)


# ---------------------------------------------------------------- the detector


def _bodies(client, xs_ys, seabed=-1.0, yaw=0.3):
    spec = OBJECT_SPECS["box"]
    out = []
    for xy in xs_ys:
        b = make_object_body(client.id, spec, xy, yaw, seabed, static=True)
        out.append(WatchedBody(b, spec.shape, spec.size, spec.size[2] / 2))
    return out


def _detect(client, bodies, seed=0):
    noise = SensorNoise()
    det = SceneDetector(client, noise, seed, default_cameras("jaw"), bodies)
    rot = np.eye(3)
    frames = {"base": (np.zeros(3), rot), "tip": (np.zeros(3), rot)}
    det.capture(0.0, frames, frames)
    return det.poll(noise.detector_latency, np.zeros(3))


@pytest.fixture
def bare():
    c = BulletClient()
    yield c
    c.close()


def test_detector_reports_each_visible_body_and_fewer_when_one_is_hidden(bare):
    # the jaw camera hangs 0.55 m under the hull, looking ahead and 0.2 rad down
    bodies = _bodies(bare, [(2.0, -0.6), (2.0, 0.0), (2.0, 0.6)])
    seen = _detect(bare, bodies)
    assert len(seen) == 3
    # a slab between the camera and the middle box hides it
    col = bare.createCollisionShape(pb.GEOM_BOX, halfExtents=[0.02, 0.15, 0.3])
    bare.createMultiBody(0.0, col, -1, basePosition=[1.0, 0.0, -0.8])
    hidden = _detect(bare, bodies)
    assert len(hidden) == 2
    ys = sorted(float(cd.pose[1]) for cd, _ in hidden)
    assert ys[0] < -0.3 and ys[1] > 0.3


def test_detector_extent_comes_from_the_visible_part(bare):
    bodies = _bodies(bare, [(2.0, 0.0)], yaw=math.pi / 2)  # its long side across the view
    full = _detect(bare, bodies)[0][0].extent
    true_side = max(OBJECT_SPECS["box"].size[:2])
    assert 0.5 * true_side < full[1] < 1.3 * true_side
    # a slab hides the box's left half: the side it measures shrinks
    col = bare.createCollisionShape(pb.GEOM_BOX, halfExtents=[0.02, 0.3, 0.3])
    bare.createMultiBody(0.0, col, -1, basePosition=[1.5, 0.3, -0.8])
    part = _detect(bare, bodies)
    assert len(part) == 1
    assert part[0][0].extent[1] < 0.8 * full[1]


def test_scene_detections_are_anonymous_and_seeded():
    with PickScene(3, objects=3) as a, PickScene(3, objects=3) as b:
        oa, ob = a.advance(1.0), b.advance(1.0)
        assert len(oa.detections) >= 1
        assert len(oa.detections) <= len(a.object_ids) + len(a.obstacle_ids)
        for d in oa.detections:
            assert type(d) is Detection  # stamp, pose, extent, covariance, new: no identity
        assert [tuple(d.pose) for d in oa.detections] == [tuple(d.pose) for d in ob.detections]
        dist = [float(np.linalg.norm(d.pose[:3] - oa.vehicle_pose[:3])) for d in oa.detections]
        assert dist == sorted(dist)  # ordered by what the robot measured, not by body
        assert oa.target_pose is None  # no target is handed to the robot


# ---------------------------------------------------------------- the free vehicle and the monitors


def test_objects_rest_on_the_seabed_where_laid_out():
    with PickScene(24, objects=3) as s:
        s.advance(2.0)
        for body, o in zip(s.object_ids, s.layout.objects):
            lo, _ = s.client.getAABB(body)
            pos, _ = s.client.getBasePositionAndOrientation(body)
            assert abs(lo[2] - s.layout.seabed_z) < 0.01
            assert math.dist(pos[:2], o.xy) < 0.02


@pytest.mark.parametrize("seed", [31, 24, 43])  # top, front, lateral
def test_the_rule_stance_puts_the_simulated_jaw_on_the_goal(seed):
    """The rule's stances come from the pick world's arm formula; the URDF's arm must agree."""
    with PickScene(seed, objects=3) as s:
        st = s.teacher_decision().stance
        elev, pitch = _GRASP_CONFIG[st.grasp]
        slew = math.remainder(math.atan2(st.approach[1], st.approach[0]) - st.yaw, 2 * math.pi)
        robot = s.robot
        z = s.layout.seabed_z + st.clearance + 0.5
        quat = robot.pb.getQuaternionFromEuler([0.0, 0.0, st.yaw])
        robot.pb.resetBasePositionAndOrientation(robot.body, [float(st.xy[0]), float(st.xy[1]), z], quat)
        robot.arm.reset(np.array([slew if st.grasp == "lateral" else 0.0, elev, pitch - elev, 0.0]))
        tip, _ = robot.arm.tip_pose()
        goal = s.layout.goal_object
        sx, _, sz = goal.spec.size
        if st.grasp == "top":
            want = np.array([*goal.xy, s.layout.seabed_z + sz - min(0.03, 0.4 * sz)])
        else:
            grip = np.asarray(goal.xy) - st.approach * (sx / 2 - min(0.045, 0.35 * sx))
            want = np.array([*grip, s.layout.seabed_z + max(0.04, min(sz / 2, 0.10))])
        assert np.linalg.norm(tip - want) < 0.03


def test_vehicle_is_not_held_and_drifts_in_a_current():
    with PickScene(5, current="moderate", current_direction=(0.0, 1.0, 0.0)) as s:
        s.robot.set_thrusters(False)
        start = s.robot.true_pose()
        s.advance(10.0)
        moved = s.robot.true_pose()[:2] - start[:2]
        assert moved[1] > 0.2  # carried along the current
    with PickScene(5, current="none") as calm:
        calm.robot.set_thrusters(False)
        start = calm.robot.true_pose()
        calm.advance(10.0)
        assert np.linalg.norm(calm.robot.true_pose()[:2] - start[:2]) < 0.05


def test_registry_and_mission():
    with scenarios.load("push_scene", seed=11, objects=2) as s:
        assert s.mission.action == "push" and s.mission.direction is not None
        assert s.mission.object in {o.kind for o in s.layout.objects}
        assert "pick_scene" in scenarios.names() and "push_scene" in scenarios.names()
    with pytest.raises(ValidationError, match="current"):
        PickScene(0, current="high")


def _move(scene, body, dxy, dz=0.0):
    pos, orn = scene.client.getBasePositionAndOrientation(body)
    scene.client.resetBasePositionAndOrientation(body, [pos[0] + dxy[0], pos[1] + dxy[1], pos[2] + dz], orn)


def test_push_success_and_wrong_object():
    with PickScene(11, objects=3, action="push") as s:
        d = np.asarray(s.mission.direction)
        _move(s, s.goal_id, -0.25 * d)
        s.advance(0.1)
        assert not s.succeeded() and s.pushed() < 0
        _move(s, s.goal_id, 0.5 * d)
        s.advance(0.1)
        assert s.pushed() >= PUSH_DISTANCE and s.succeeded()
        # pushing another object fails the attempt for good
        other = next(b for b in s.object_ids if b != s.goal_id)
        _move(s, other, (0.05, 0.0))
        s.advance(0.1)
        assert s.failure() == "wrong object" and not s.succeeded()
        s.reset()
        assert s.failure() is None


def test_touching_another_object_is_the_wrong_object():
    with PickScene(11, objects=3) as s:
        k = next(i for i, b in enumerate(s.object_ids) if b != s.goal_id)
        hull = s.robot.true_pose()[:3]
        # the other object put against the hull's bottom, and its rest there (no displacement)
        under = hull - np.array([0.0, 0.0, 0.5 + OBJECT_SPECS["vessel"].size[2] / 2 - 0.005])
        s.client.resetBasePositionAndOrientation(s.object_ids[k], under.tolist(), [0, 0, 0, 1])
        s._rest[k] = s.client.getBasePositionAndOrientation(s.object_ids[k])
        assert s.disturbance(k) == 0.0
        s.advance(0.05)
        assert s.status()["wrong_object"] == s.layout.objects[k].kind


def test_pick_success_needs_lift_and_hold():
    with PickScene(11, objects=3) as s:
        _move(s, s.goal_id, (0.0, 0.0), dz=0.3)
        assert s.lifted() >= 0.2
        assert not s.succeeded()  # lifted but not in the jaw
        assert not s.held()
