"""The open-scene figures against tables computed by hand."""

from __future__ import annotations

from missions.campaigns import scene_metrics, scene_targets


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


def _sub(sub, n, wins, **kw):
    """``n`` episodes of sub-cell ``sub``, the first ``wins`` successful, seeds 0.. (distinct scenes)."""
    return [_r(subcell=sub, seed=k, world_seed=k, level="none", success=k < wins, **kw) for k in range(n)]


def _campaign(pick1_wins=19, fallback_wins=3):
    rows = _sub("pick-up_1", 20, pick1_wins) + _sub("pick-up_3", 20, 17, objects=3)
    rows += _sub("push", 10, 9, action="push", decided_grasp="front", teacher_grasp="front")
    rows += _sub("moderate", 10, 8, objects=2)
    cell = ["pick-up", "box", "top"]
    rows += _sub("fallback", 4, fallback_wins, empty_cell=cell, fallback_used=True)
    return rows


def test_each_success_target_counts_its_own_sub_cell():
    t = scene_targets(_campaign())
    assert (t["pick_up_one_object"]["k"], t["pick_up_one_object"]["n"]) == (19, 20)
    assert t["pick_up_one_object"]["count"] == "19/20" and t["pick_up_one_object"]["met"] is True  # 95 % >= 90 %
    assert t["pick_up_three_objects"]["value"] == 17 / 20 and t["pick_up_three_objects"]["met"] is True
    assert t["push"]["value"] == 0.9 and t["moderate_current"]["value"] == 0.8
    assert t["moderate_current"]["met"] is True  # exactly on the bound
    lo, hi = t["pick_up_one_object"]["ci95"]
    assert lo < 0.95 < hi and round(lo, 4) == 0.7639  # Wilson 95 % of 19/20 (SciPy)


def test_a_target_missed_flips_met():
    t = scene_targets(_campaign(pick1_wins=17))  # 85 % < 90 %
    assert t["pick_up_one_object"]["value"] == 0.85 and t["pick_up_one_object"]["met"] is False
    assert t["pick_up_three_objects"]["met"] is True  # the other sub-cell untouched


def test_the_fallback_figure_counts_only_the_fallback_scenes():
    rows = _campaign(fallback_wins=3)
    t = scene_targets(rows)
    assert (t["fallback"]["k"], t["fallback"]["n"]) == (3, 4) and t["fallback"]["met"] is True
    assert t["fallback"]["decided_empty_cell"] == {"k": 4, "n": 4}  # every one decided into the empty cell
    assert t["fallback"]["fallback_used"] == {"k": 4, "n": 4}
    # a successful fallback-used episode of another sub-cell does not count for the fallback
    more = scene_targets([*rows, _r(subcell="pick-up_1", seed=99, world_seed=99, success=True, fallback_used=True)])
    assert (more["fallback"]["k"], more["fallback"]["n"]) == (3, 4)
    missed = scene_targets(_campaign(fallback_wins=2))
    assert missed["fallback"]["value"] == 0.5 and missed["fallback"]["met"] is False


def test_pooled_targets_wrong_object_target_right_and_grasp():
    rows = _campaign()
    t = scene_targets(rows)
    n = len(rows)
    assert t["wrong_object"]["k"] == 0 and t["wrong_object"]["met"] is True
    assert t["target_right"]["n"] == n and t["grasp_agreement"]["n"] == n and t["grasp_agreement"]["met"] is True
    rows[0]["wrong_object"] = "stone"
    rows[1]["wrong_object"] = "vessel"
    rows[2]["decided_grasp"] = "front"  # the teacher chose top
    t = scene_targets(rows)
    assert t["wrong_object"]["k"] == 2 and t["wrong_object"]["met"] is False  # 2 / 64 > 2 %
    assert t["grasp_agreement"]["k"] == n - 1
    rows[3]["target_right"] = False
    assert scene_targets(rows)["target_right"]["met"] is True  # 63 / 64 >= 98 %
    rows[4]["target_right"] = False
    assert scene_targets(rows)["target_right"]["met"] is False  # 62 / 64 < 98 %


def test_the_context_gap_pairs_the_same_scenes():
    inferred = _campaign()
    given = [{**r, "context_mode": "given", "success": True} for r in inferred]
    t = scene_targets(inferred, given)
    k_inf = sum(r["success"] for r in inferred)
    assert t["context_gap"]["n"] == len(inferred)
    assert t["context_gap"]["value"] == (k_inf - len(inferred)) / len(inferred)  # negative: given better
    assert t["context_gap"]["met"] is False  # 8 points apart
    assert t["context_gap"]["given"]["value"] == 1.0
    same = scene_targets(inferred, [dict(r) for r in inferred])
    assert same["context_gap"]["value"] == 0.0 and same["context_gap"]["met"] is True
    # a scene the given run does not hold is left out of the pair
    part = scene_targets(inferred, [dict(r) for r in inferred[1:]])
    assert part["context_gap"]["n"] == len(inferred) - 1


def test_no_scene_episode_gives_no_target_verdict():
    t = scene_targets([])
    assert t["push"]["value"] is None and t["push"]["met"] is None and t["push"]["ci95"] is None
    assert t["context_gap"]["met"] is None
