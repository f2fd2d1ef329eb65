"""The scripted teacher of the open scenes: it flies to the stance, keeps station, picks or pushes,
and records the demonstration in the fixed-pose format."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cogskills.execution import canonical_pick_demo
from cogskills.validation import ValidationError
from scenarios._scene_layout import VEHICLE_SIZE
from scenarios.expert_pick import DOF_NAMES
from scenarios.expert_scene import TRANSIT_MARGIN, SceneExpert, record_scene, teach_scene
from scenarios.pick import grasp_geometry
from scenarios.pick_scene import PickScene

#: development seeds whose rule admits no grasp (three objects) / admits a top grasp of a box
#: with a wall behind it (the start configuration of the arm reached it on the way down)
_NO_GRASP, _TOP_BEHIND_WALL = 4, 12


def test_teacher_skips_a_scene_without_a_grasp_and_plans_its_flight_over_the_scene():
    with PickScene(_NO_GRASP, objects=3) as scene:
        assert scene.teacher_decision().chosen is None
        assert teach_scene(scene) is None
        with pytest.raises(ValidationError, match="skip"):
            SceneExpert(scene, np.random.default_rng(0))
    with PickScene(_TOP_BEHIND_WALL, objects=3) as scene:
        lay = scene.layout
        expert = SceneExpert(scene, np.random.default_rng(0))
        up, over, turned, down = expert.waypoints()
        tallest = max([o.spec.size[2] for o in lay.objects] + [ob.height for ob in lay.obstacles])
        # the hull's bottom flies clear of every body, then comes straight down onto the stance
        assert up[2] - VEHICLE_SIZE[2] / 2 - lay.seabed_z >= tallest + TRANSIT_MARGIN - 1e-9
        assert np.allclose(up[:2], lay.start_pose[:2]) and over[2] == up[2] == turned[2]
        assert np.allclose(over[:2], down[:2]) and np.allclose(down[:2], expert.stance.xy)
        assert down[2] - VEHICLE_SIZE[2] / 2 - lay.seabed_z == pytest.approx(expert.stance.clearance)
        # it flies bow first (surge is the fast axis) and turns to the stance's heading over it
        way = expert.stance.xy - np.asarray(lay.start_pose[:2])
        assert up[3] == over[3] == pytest.approx(math.atan2(way[1], way[0]))
        assert turned[3] == down[3] == expert.stance.yaw
        # a top grasp comes down with the jaw pointing down, not the start configuration reaching past the box
        assert expert.stance.grasp == "top" and expert.descent_pose()[2] < -1.7


def _phases_in_order(phase):
    order = {"approach": 0, "reach": 1, "manipulation": 2}
    idx = np.array([order[str(p)] for p in phase])
    assert np.all(np.diff(idx) >= 0), "phases go back"
    assert set(idx.tolist()) == {0, 1, 2}
    return idx


@pytest.mark.slow
@pytest.mark.parametrize(
    ("action", "seed", "objects", "current"),
    [
        ("pick-up", 3, 1, "none"),  # a stone, top grasp
        ("pick-up", _TOP_BEHIND_WALL, 3, "none"),  # a box, top grasp, a wall behind it
        ("pick-up", 0, 1, "moderate"),  # a vessel, front grasp, in the current
        ("push", 3, 1, "none"),  # a stone pushed sideways
    ],
)
def test_teacher_succeeds_and_records_the_fixed_pose_format(action, seed, objects, current):
    with PickScene(seed, objects=objects, action=action, current=current) as scene:
        decision = scene.teacher_decision()
        demo = teach_scene(scene)
        assert demo is not None
        status = scene.status()
    assert demo.meta["success"] and status["success"] and status["failure"] is None
    assert demo.meta["arrived"]
    assert (demo.action, demo.object, demo.grasp) == (action, scene.mission.object, decision.chosen)
    assert demo.dof_names == DOF_NAMES and demo.source == "expert_scene"
    assert demo.meta["regime_level"] == current
    idx = _phases_in_order(demo.phase)
    n = demo.n_samples
    for name in ("theta", "laser", "distance", "current", "object_pose", "target", "extent", "jaw", "load"):
        assert demo.features[name].shape[0] == n, name
    vehicle = demo.features["vehicle"]
    assert vehicle.shape == (n, 4)
    # the approach includes the vehicle's flight: it covers most of the 1.5-3 m to the stance,
    # and the recorded tip moves with it
    approach = idx == 0
    flown = float(np.linalg.norm(vehicle[approach][-1, :2] - vehicle[0, :2]))
    assert flown > 1.0
    ee = demo.x[:, 4:7]
    assert float(np.linalg.norm(ee[approach][-1, :2] - ee[0, :2])) > 0.8
    # the vehicle keeps station while the arm works: it moves less than 10 cm after the approach
    assert float(np.max(np.linalg.norm(vehicle[~approach, :2] - vehicle[~approach][0, :2], axis=1))) < 0.10
    # the sensed distance to the goal's grasp point comes from the goal's detections: it ends small
    d = demo.features["distance"][:, 0]
    assert float(np.min(d[idx == 2])) < 0.05 < float(d[0])
    if action == "pick-up":
        # what a trainer fits: the grasp point in the object's recorded frame, where the pick
        # world puts it (x along a side grasp's approach)
        g = np.array(canonical_pick_demo(demo).meta["grasp_in_object"])
        sx, _, sz = scene.layout.goal_object.spec.size
        depth, grip_h = grasp_geometry(demo.grasp, (sx, 0.0, sz))
        want = [0.0, 0.0, sz / 2 - depth] if demo.grasp == "top" else [-(sx / 2 - depth), 0.0, grip_h - sz / 2]
        assert np.linalg.norm(g - want) < 0.04, (g, want)


@pytest.mark.slow
def test_record_scene_skips_and_names_seeds():
    demos = record_scene("pick-up", 2, _NO_GRASP - 1, objects=3)
    # seed 3 is taught, seed 4 admits no grasp
    assert [d.meta["seed"] for d in demos] == [_NO_GRASP - 1]
    assert all(math.isfinite(d.meta["lift"]) for d in demos)
