"""The open-scene figures against tables computed by hand."""

from __future__ import annotations

from missions.campaigns import scene_metrics


def _r(**kw):
    base = {
        "task": "scene",
        "success": False,
        "action": "pick-up",
        "goal_object": "box",
        "objects": 1,
        "wrong_object": None,
        "target_right": True,
        "decided_grasp": "top",
        "teacher_grasp": "top",
        "fallback_used": False,
        "track_classes": [],
        "context_mode": "inferred",
    }
    base.update(kw)
    return base


RESULTS = [
    _r(success=True, track_classes=[["box", "box"], ["obstacle", "obstacle"]]),
    _r(objects=2, goal_object="stone", decided_grasp="front", teacher_grasp="top", track_classes=[["stone", "box"]]),
    _r(
        success=True,
        action="push",
        objects=3,
        decided_grasp="front",
        teacher_grasp="front",
        fallback_used=True,
        track_classes=[["box", "box"], ["vessel", "vessel"], ["none", "obstacle"]],
    ),
    _r(objects=2, wrong_object="vessel", target_right=False, decided_grasp="lateral", teacher_grasp=None),
    _r(target_right=None, decided_grasp=None, context_mode="given"),
    _r(success=True, error="RuntimeError: boom", decided_grasp=None),  # not the robot's: counted apart
]


def test_success_per_cell_and_per_object_count():
    m = scene_metrics(RESULTS)
    assert m["n"] == 5 and m["errors"] == 1
    assert m["success"] == {"n": 5, "success": 2, "rate": 0.4}
    assert m["by_cell"] == {
        "pick-up/box": {"n": 3, "success": 1, "rate": 1 / 3},
        "pick-up/stone": {"n": 1, "success": 0, "rate": 0.0},
        "push/box": {"n": 1, "success": 1, "rate": 1.0},
    }
    assert m["by_objects"] == {
        "1": {"n": 2, "success": 1, "rate": 0.5},
        "2": {"n": 2, "success": 0, "rate": 0.0},
        "3": {"n": 1, "success": 1, "rate": 1.0},
    }


def test_target_wrong_object_fallback_and_context():
    m = scene_metrics(RESULTS)
    assert m["target_right"] == {"n": 4, "true": 3, "rate": 0.75}  # one episode never reached
    assert m["wrong_object"] == {"n": 5, "true": 1, "rate": 0.2}
    assert m["fallback_used"] == {"n": 5, "true": 1, "rate": 0.2}
    assert m["context"] == {"given": 1, "inferred": 4}


def test_grasp_agreement_and_the_decisions_table():
    m = scene_metrics(RESULTS)
    # both grasps known in three episodes, agreeing in two
    assert m["grasp_agreement"] == {"n": 3, "true": 2, "rate": 2 / 3}
    assert m["decisions"] == {
        "front": {"front": 1},
        "none": {"lateral": 1},  # the teacher's rule admitted no grasp
        "top": {"front": 1, "none": 1, "top": 1},  # one run never decided (it did not find its track)
    }


def test_the_track_confusion_table():
    m = scene_metrics(RESULTS)
    assert m["confusion"] == {
        "box": {"box": 2},
        "none": {"obstacle": 1},
        "obstacle": {"obstacle": 1},
        "stone": {"box": 1},
        "vessel": {"vessel": 1},
    }


def test_no_results_give_no_rates():
    m = scene_metrics([])
    assert m["n"] == 0 and m["success"]["rate"] is None and m["grasp_agreement"]["rate"] is None
