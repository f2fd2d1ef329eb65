"""The learned grasp decision of open scenes: features, network, storage, errors, dev agreement."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from cogskills.tasks.scene import (
    CLEAR,
    PUSH_TRAVEL,
    DecisionRecord,
    GraspDecider,
    SceneView,
    StanceModel,
    decision_records,
    demo_flight,
    demo_frame,
    fit_scene_models,
    scene_features,
    stance_for,
)
from cogskills.tasks.scene._grasp_network import bin_state, learn_cuts
from cogskills.validation import ValidationError

from ._scene_views import demo_view, layout_view

# goal-frame stances of a hand-made model: a top grasp hovers over the goal, a front one 1.7 m back
_STANCES = {"top": [-1.25, 0.0, 0.93, 0.0], "front": [-1.67, 0.0, 0.62, 0.0]}


def _model() -> StanceModel:
    cells = []
    for grasp, stance in _STANCES.items():
        cells.append(
            {
                "action": "pick-up",
                "object": "box",
                "grasp": grasp,
                "priors": [1.0],
                "means": [[0.5, 0.0, 0.0, 0.0, 0.0]],
                "covariances": [(np.eye(5) * 0.01).tolist()],
                "start": [-2.5, 0.0, 1.3, 0.0],
                "stance": stance,
                "spread": [0.0] * 4,
                "duration": 20.0,
                "n_demos": 1,
            }
        )
    return StanceModel.from_json({"type": "StanceModel", "version": 1, "params": {}, "cells": cells})


GOAL = np.array([0.0, 0.0, 0.045, 0.0])  # a box on the seabed at z = 0, its long side along x
EXTENT = np.array([0.09, 0.18])
VEHICLE = np.array([-3.0, 0.5, 1.4, 0.0])


def _feats(others):
    return scene_features("pick-up", "box", GOAL, EXTENT, others, VEHICLE, _model())


# --------------------------------------------------------------------------- features
def test_an_empty_scene_is_clear_for_every_grasp():
    f = _feats([])
    assert set(f) == {"top", "front"}
    for g in f.values():
        assert g["hull_clearance"] == CLEAR and g["arm_clearance"] == CLEAR
        assert g["along"] == pytest.approx(1.0)
    # of the free stances the one nearest the vehicle: the box's end toward it
    assert f["front"]["heading"] == 0.0
    assert f["front"]["distance"] == pytest.approx(math.hypot(3.0 - 1.67, 0.5))
    g = scene_features("pick-up", "box", GOAL, EXTENT, [], np.array([3.0, 0.5, 1.4, 0.0]), _model())
    assert abs(g["front"]["heading"]) == pytest.approx(math.pi)
    # the clearance under the hull: stance height less half the hull less the seabed
    assert f["top"]["under_margin"] == pytest.approx(0.93 + 0.045 - 0.5 - 0.0, abs=1e-9)
    assert f["front"]["under_margin"] == pytest.approx(0.62 + 0.045 - 0.5, abs=1e-9)


def test_a_wall_at_one_end_leaves_the_other_end_free():
    # a 1 m wall across x = -1.0 blocks the stances at -x; the model's other heading (pi) is free
    wall = (np.array([-1.0, 0.0, 0.35, math.pi / 2]), np.array([0.7, 1.0]))
    f = _feats([wall])
    assert abs(f["front"]["heading"]) == pytest.approx(math.pi)
    # the hull at +x spans 0.92-2.42 m, the arm's corridor ends at the goal's centre: 1 m from the wall
    assert f["front"]["hull_clearance"] == pytest.approx(1.67 - 0.75 + 1.0)
    assert f["front"]["arm_clearance"] == pytest.approx(1.0)
    # with walls at both ends every stance is blocked: under the hull, 0.13 m short of the arm's slew axis
    walls = [wall, (np.array([1.0, 0.0, 0.35, math.pi / 2]), np.array([0.7, 1.0]))]
    g = _feats(walls)
    assert g["front"]["hull_clearance"] == 0.0
    assert g["front"]["arm_clearance"] == pytest.approx(1.67 - 0.8 - 1.0 + 0.26)
    assert g["front"]["under_margin"] < 0.0  # the wall stands taller than the hull's clearance
    assert g["top"]["hull_clearance"] == 0.0


def test_a_low_rock_is_no_obstacle_to_a_high_stance():
    # a 0.2 m rock beside the box: the top grasp's hull clears it (0.47 m), the front one's (0.16 m) not
    rock = (np.array([-0.9, 0.3, 0.1, 0.0]), np.array([0.2, 0.3]))
    rocks = [rock, (np.array([0.9, -0.3, 0.1, 0.0]), np.array([0.2, 0.3]))]
    f = _feats(rocks)
    assert f["top"]["hull_clearance"] == CLEAR
    assert f["front"]["hull_clearance"] == 0.0


def _push_model() -> StanceModel:
    cell = {
        "action": "push",
        "object": "box",
        "grasp": "front",
        "priors": [1.0],
        "means": [[0.5, 0.0, 0.0, 0.0, 0.0]],
        "covariances": [(np.eye(5) * 0.01).tolist()],
        "start": [-2.5, 0.0, 1.3, 0.0],
        "stance": [-1.67, 0.0, 0.62, 0.0],
        "spread": [0.0] * 4,
        "duration": 20.0,
        "n_demos": 1,
    }
    return StanceModel.from_json({"type": "StanceModel", "version": 1, "params": {}, "cells": [cell]})


def _push_feats(others):
    return scene_features("push", "box", GOAL, EXTENT, others, VEHICLE, _push_model(), direction=np.array([1.0, 0.0]))


def test_the_sight_margin_is_the_line_of_sight_s_height_over_the_tracks_it_crosses():
    from cogskills.tasks.scene._decision import sight_margin

    cam, aim = np.array([0.0, 0.0, 1.0]), np.array([2.0, 0.0, 0.0])  # the line falls 0.5 m per metre

    def wall(top: float, y: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        return (np.array([1.0, y, top / 2, math.pi / 2]), np.array([top, 1.0]))  # across the line at x = 1

    # the line meets the wall widened by 0.15 m each side at x = 1.15 (z = 0.425) at its lowest
    assert sight_margin(cam, aim, [wall(0.3)]) == pytest.approx(0.125, abs=0.02)
    assert sight_margin(cam, aim, [wall(0.7)]) == pytest.approx(-0.275, abs=0.02)
    assert sight_margin(cam, aim, [wall(0.7, y=0.7)]) == CLEAR  # beside the line: not crossed
    assert sight_margin(cam, aim, []) == CLEAR
    # the width is taken as the longer side's half when that is less: a 0.1 m rock at x = 1.1
    rock = (np.array([1.1, 0.0, 0.3, 0.0]), np.array([0.6, 0.1]))
    assert sight_margin(cam, aim, [rock]) == pytest.approx(0.45 - 0.05 / 2 - 0.6, abs=0.03)


def test_of_equally_free_stances_one_that_sees_the_goal_comes_first():
    from cogskills.tasks.scene import VehicleGeometry

    # a camera to port of the bow; a rock on the line of sight from the stance at the box's -x
    # end (0.32 m from the arm's corridor) and its mirror image at the +x end, off that end's line
    geom = VehicleGeometry(camera=(0.55, 0.8, -0.55))
    rocks = [(np.array([x, 0.32, 0.1, 0.0]), np.array([0.2, 0.1])) for x in (-0.45, 0.45)]
    f = scene_features("pick-up", "box", GOAL, EXTENT, rocks, VEHICLE, _model(), grasps=["front"], geometry=geom)
    assert abs(f["front"]["heading"]) == pytest.approx(math.pi)  # the far end, which sees the box
    assert f["front"]["sight"] > 0.0
    assert f["front"]["arm_clearance"] == pytest.approx(0.32, abs=1e-6)  # as free as the near end
    # without the rocks the near end is taken, and it sees the box
    free = scene_features("pick-up", "box", GOAL, EXTENT, [], VEHICLE, _model(), grasps=["front"], geometry=geom)
    assert free["front"]["heading"] == 0.0 and free["front"]["sight"] == CLEAR
    # with the camera on the axis the rocks hide nothing: the near end is the nearer of equals
    axis = scene_features("pick-up", "box", GOAL, EXTENT, rocks, VEHICLE, _model(), grasps=["front"])
    assert axis["front"]["heading"] == 0.0 and axis["front"]["sight"] > 0.0


def test_a_stance_is_chosen_anew_when_freer_or_when_the_planned_one_does_not_see_the_goal():
    from cogskills.tasks.scene._decision import SIGHT_FREE, better_stance

    def f(clear: float, sight: float) -> dict[str, float]:
        return {"hull_clearance": CLEAR, "arm_clearance": clear, "sight": sight}

    assert better_stance(f(0.3, 1.0), f(0.45, 1.0), 0.1)  # freer by the gain
    assert not better_stance(f(0.3, 1.0), f(0.35, 1.0), 0.1)
    # the planned stance hidden: a seeing one at least SIGHT_FREE clear, even a less free one
    assert better_stance(f(0.45, -0.05), f(SIGHT_FREE, 0.2), 0.1)
    assert not better_stance(f(0.45, -0.05), f(SIGHT_FREE - 0.01, 0.2), 0.1)
    assert not better_stance(f(0.45, -0.05), f(0.5, -0.01), 0.1)  # no better sight: the clearance rule
    assert not better_stance(f(0.45, 0.1), f(0.5, 0.3), 0.1)  # the planned one sees the goal


def test_a_front_push_measures_the_hull_and_the_arm_where_the_push_takes_them():
    # the hull at the stance spans x -2.42 to -0.92; the vehicle follows the box PUSH_TRAVEL (0.2 m) on
    assert PUSH_TRAVEL == 0.2
    ahead = (np.array([-0.55, 0.4, 0.5, 0.0]), np.array([1.0, 0.1]))  # a tall post ahead of the bow
    f = _push_feats([ahead])["front"]
    assert f["hull_clearance"] == pytest.approx(0.12), "0.32 from the stance's hull, 0.12 from the push's end"
    assert f["arm_clearance"] == pytest.approx(0.4)
    nearer = (np.array([-0.8, 0.4, 0.5, 0.0]), np.array([1.0, 0.1]))  # 0.07 m ahead of the bow at the stance
    g = _push_feats([nearer])["front"]
    assert g["hull_clearance"] == 0.0 and g["under_margin"] < 0.0, "the push's end puts the hull over it"
    # the arm's corridor runs to where the push leaves the box: a rock 0.3 m on is 0.1 m from its end
    rock = (np.array([0.3, 0.0, 0.15, math.pi / 2]), np.array([0.3, 0.1]))
    h = _push_feats([rock])["front"]
    assert h["arm_clearance"] == pytest.approx(0.1) and h["hull_clearance"] == pytest.approx(1.02)
    # a pick-up from the same stance reaches the goal's centre only, its hull does not move
    pick = scene_features("pick-up", "box", GOAL, EXTENT, [ahead, rock], VEHICLE, _model(), grasps=["front"])
    assert pick["front"]["arm_clearance"] == pytest.approx(0.3), "from the goal's centre to the rock"


def test_stance_for_flies_to_the_freest_stance():
    wall = (np.array([-1.0, 0.0, 0.35, math.pi / 2]), np.array([0.7, 1.0]))
    f = _feats([wall])
    p = stance_for("pick-up", "box", "front", f, GOAL, _model(), start_pose4=VEHICLE)
    np.testing.assert_allclose(p.stance[:3], [1.67, 0.0, 0.665], atol=1e-9)  # the end away from the wall
    # a stone has no cell of its own: the box's is the nearest
    q = stance_for("pick-up", "stone", "front", f, GOAL, _model())
    assert (q.object, q.grasp) == ("box", "front")
    assert stance_for("pick-up", "box", "lateral", f, GOAL, _model()) is None


def test_scene_view_validates_its_parts():
    v = SceneView([0, 0, 0, 0], [0.1, 0.2], [([1, 0, 0, 0], [0.3, 0.5])], [2, 0, 1, 0])
    assert v.others[0][0].shape == (4,) and v.goal_pose4.dtype == float
    with pytest.raises(ValidationError, match="goal_extent"):
        SceneView(np.zeros(4), np.zeros(3), (), np.zeros(4))
    with pytest.raises(ValidationError, match="direction"):
        SceneView(np.zeros(4), np.ones(2), (), np.zeros(4), np.zeros(2))


def test_scene_view_from_the_robot_s_tracks():
    from cogskills.execution import Detection, MultiTargetTracker, Observation

    def obs(t):
        dets = (
            Detection(t, np.array([0.0, 0.0, 0.045, 0.0, 0.0, 0.3]), np.array([0.09, 0.18])),
            Detection(t, np.array([-1.0, 0.0, 0.35, 0.0, 0.0, 1.5]), np.array([0.7, 1.0])),
        )
        z = np.zeros(6)
        return Observation(t + 0.05, z, z, np.zeros(4), np.zeros(4), z, z, detections=dets)

    tracker = MultiTargetTracker()
    for k in range(6):
        tracker.update(obs(0.2 * k))
    tracks = sorted(tracker.confirmed, key=lambda tr: tr.pos[0], reverse=True)
    assert len(tracks) == 2
    v = SceneView.from_tracks(tracks[0], tracks[1:], VEHICLE)
    np.testing.assert_allclose(v.goal_pose4, [0.0, 0.0, 0.045, 0.3], atol=1e-6)
    np.testing.assert_allclose(v.goal_extent, [0.09, 0.18])
    np.testing.assert_allclose(v.others[0][1], [0.7, 1.0])


def test_feature_validation_errors():
    with pytest.raises(ValidationError, match="goal_extent"):
        scene_features("pick-up", "box", GOAL, np.zeros(3), [], VEHICLE, _model())
    with pytest.raises(ValidationError, match=r"others\[0\]"):
        scene_features("pick-up", "box", GOAL, EXTENT, [(np.zeros(3), np.ones(2))], VEHICLE, _model())


# --------------------------------------------------------------------------- the network
def _synthetic(rng: np.random.Generator, n: int) -> list[DecisionRecord]:
    """The rule: top when its hull is 0.3 m clear, else front when 0.2 m clear, else lateral."""
    out = []
    for _ in range(n):
        feats = {
            g: {"hull_clearance": float(rng.uniform(0, 1)), "arm_clearance": 3.0, "under_margin": 0.3}
            for g in ("top", "front", "lateral")
        }
        adm = tuple(g for g, t in (("top", 0.3), ("front", 0.2), ("lateral", 0.0)) if feats[g]["hull_clearance"] > t)
        out.append(DecisionRecord("pick-up", "box", feats, adm[0], adm))
    return out


def test_decider_learns_the_first_admissible_rule():
    rng = np.random.default_rng(0)
    dec = GraspDecider().fit(_synthetic(rng, 300))
    assert dec.order_[("pick-up", "box")] == ("top", "front", "lateral")
    test = _synthetic(rng, 300)
    agree = np.mean([dec.decide(r.action, r.object, r.features) == r.grasp for r in test])
    prior = np.mean([dec.decide(r.action, r.object) == r.grasp for r in test])
    assert agree > 0.95 and prior < 0.8
    post = dec.posterior("pick-up", "box", test[0].features)
    assert sum(post.values()) == pytest.approx(1.0)
    assert dec.posterior("pick-up", "box") == dec.prior("pick-up", "box")
    # an unseen object gets the action's grasps uniformly
    assert dec.prior("pick-up", "vessel") == {g: pytest.approx(1 / 3) for g in ("front", "lateral", "top")}


def test_the_decision_reads_the_feature_evidence():
    dec = GraspDecider().fit(_synthetic(np.random.default_rng(2), 300))
    base = {"arm_clearance": 3.0, "under_margin": 0.3}
    clear = {g: {**base, "hull_clearance": 0.9} for g in ("top", "front", "lateral")}
    top_blocked = {**clear, "top": {**base, "hull_clearance": 0.05}}
    both_blocked = {**top_blocked, "front": {**base, "hull_clearance": 0.05}}
    # one object, one action: only the measured clearances differ, and so does the decision
    assert dec.decide("pick-up", "box", clear) == "top"
    assert dec.decide("pick-up", "box", top_blocked) == "front"
    assert dec.decide("pick-up", "box", both_blocked) == "lateral"
    post = dec.posterior("pick-up", "box", top_blocked)
    assert post["front"] > 0.8 and post["top"] < 0.1
    assert dec.admissibility("pick-up", top_blocked)["top"] < 0.1 < 0.9 < dec.admissibility("pick-up", clear)["top"]
    # a grasp without features (no learned approach) is evidence that it cannot be taken
    assert dec.decide("pick-up", "box", {g: f for g, f in clear.items() if g != "top"}) == "front"


def test_outcomes_down_weight_a_cell_that_failed():
    dec = GraspDecider().fit(_synthetic(np.random.default_rng(3), 300))
    feats = {g: {"hull_clearance": 0.9, "arm_clearance": 3.0, "under_margin": 0.3} for g in ("top", "front", "lateral")}
    post = dec.posterior("pick-up", "box", feats)
    worse = dec.posterior("pick-up", "box", feats, outcomes={"top": (0, 200)})
    # weights (s + 1) / (s + f + 2): 1/202 for top, 1/2 for the grasps without a record
    w = {g: p * (1 / 202 if g == "top" else 1 / 2) for g, p in post.items()}
    assert worse == pytest.approx({g: v / sum(w.values()) for g, v in w.items()})
    assert worse["top"] < post["top"] - 0.2 and worse["front"] > post["front"]
    # a record as good as none (5 of 10, against the uniform prior's 1/2) leaves the posterior as it is
    assert dec.posterior("pick-up", "box", feats, outcomes={"top": (5, 5)}) == pytest.approx(post)


def test_learn_cuts_finds_the_rule_s_threshold_and_leaves_noise_alone():
    rng = np.random.default_rng(4)
    x = np.column_stack([rng.uniform(0, 1, 400), rng.uniform(0, 1, 400)])
    y = (x[:, 0] > 0.3).astype(np.int64)
    cuts = learn_cuts(x, y, np.zeros(400, np.int64), max_bins=4)
    assert len(cuts[0]) >= 1 and min(abs(c - 0.3) for c in cuts[0]) < 0.03
    assert cuts[1] == []
    assert bin_state(0.29, [0.3]) == "b0" and bin_state(0.3, [0.3]) == "b1"


def test_cpd_estimates_are_the_dirichlet_counts_of_the_records():
    rng = np.random.default_rng(5)
    recs = _synthetic(rng, 40)
    recs += [DecisionRecord("pick-up", "stone", r.features, r.grasp, r.admissible) for r in _synthetic(rng, 15)]
    alpha = 0.7
    net = GraspDecider(prior_count=alpha, max_bins=3).fit(recs).network_
    # the admissibility of top per bin of its hull clearance: (n_yes + alpha) / (n + 2 alpha)
    cuts = net.cuts["F:pick-up:top:hull_clearance"]
    assert len(cuts) >= 1
    x = net.cpds["X:pick-up:top"]
    for b in range(len(cuts) + 1):
        inbin = [r for r in recs if bin_state(r.features["top"]["hull_clearance"], cuts) == f"b{b}"]
        yes = sum("top" in r.admissible for r in inbin)
        ev = {p: f"b{b}" if p.endswith("hull_clearance") else "b0" for p in x.parents}
        assert x.column(ev)[x.states.index("yes")] == pytest.approx((yes + alpha) / (len(inbin) + 2 * alpha))
    # the choice given every grasp admissible: its own counts plus alpha per admissible grasp
    # shared as the choices pooled over both objects
    g = net.cpds["G"]
    adm = [r for r in recs if len(r.admissible) == 3]
    grasps = list(g.states)
    pooled = np.array([sum(r.grasp == k for r in adm) for k in grasps], float) + alpha
    for obj in ("box", "stone"):
        own = np.array([sum(r.grasp == k and r.object == obj for r in adm) for k in grasps], float)
        expect = own + 3 * alpha * pooled / pooled.sum()
        ev = {"A": "pick-up", "O": obj, **{p: "yes" for p in g.parents if p.startswith("X:")}}
        np.testing.assert_allclose(g.column(ev), expect / expect.sum())
    # and a choice no configuration admits gets no pseudo count: top when only front is admissible
    ev = {"A": "pick-up", "O": "box", "X:pick-up:top": "no", "X:pick-up:front": "yes", "X:pick-up:lateral": "no"}
    assert g.column(ev)[grasps.index("top")] == 0.0 and g.column(ev)[grasps.index("front")] == 1.0


def test_the_query_is_the_sum_over_admissibility_of_the_cpds():
    import itertools

    dec = GraspDecider().fit(_synthetic(np.random.default_rng(6), 200))
    net = dec.network_
    base = {"arm_clearance": 3.0, "under_margin": 0.3}
    feats = {"top": {**base, "hull_clearance": 0.25}, "front": {**base, "hull_clearance": 0.6}}
    ev = net.evidence("pick-up", "box", feats)
    assert ev["F:pick-up:lateral:hull_clearance"] == "none"
    g = net.cpds["G"]
    xs = [p for p in g.parents if p.startswith("X:")]
    total = np.zeros(len(g.states))
    for conf in itertools.product(("no", "yes"), repeat=len(xs)):
        x = dict(zip(xs, conf))
        w = np.prod([net.cpds[v].column(ev)[net.cpds[v].states.index(x[v])] for v in xs])
        total += w * g.column({**ev, **x})
    want = dict(zip(g.states, total / total.sum()))
    assert dec.posterior("pick-up", "box", feats) == pytest.approx(want)


def test_without_features_the_network_is_the_prior():
    recs = [DecisionRecord("pick-up", "box", {}, g, None) for g in ("top",) * 6 + ("front",) * 2]
    dec = GraspDecider(prior_count=1.0).fit(recs)
    assert set(dec.network_.cpds) == {"A", "O", "G"}
    # (n_g + pseudo count) / (n + 2): the pseudo counts 2 * (n_g + 1) / (n + 2) share the pooled choice
    pc = {"top": 2 * 7 / 10, "front": 2 * 3 / 10}
    want = {"top": (6 + pc["top"]) / 10, "front": (2 + pc["front"]) / 10}
    assert dec.prior("pick-up", "box") == pytest.approx(want)
    feats = {"top": {"hull_clearance": 0.0, "arm_clearance": 0.0, "under_margin": 0.0}}
    assert dec.posterior("pick-up", "box", feats) == pytest.approx(want)


def test_decider_json_round_trip():
    rng = np.random.default_rng(1)
    dec = GraspDecider(prior_count=1.0, max_bins=3).fit(_synthetic(rng, 100))
    data = json.loads(json.dumps(dec.to_json()))
    again = GraspDecider.from_json(data)
    for r in _synthetic(rng, 20):
        assert again.posterior(r.action, r.object, r.features) == dec.posterior(r.action, r.object, r.features)
    assert again.order_ == dec.order_
    assert (again.prior_count, again.max_bins) == (1.0, 3)
    assert "pickle" not in json.dumps(data)  # plain CPD tables and bins


def test_decider_validation_errors():
    with pytest.raises(ValidationError, match="features"):
        GraspDecider(features=("colour",)).fit(_synthetic(np.random.default_rng(0), 5))
    with pytest.raises(ValidationError, match="prior_count"):
        GraspDecider(prior_count=0.0).fit(_synthetic(np.random.default_rng(0), 5))
    with pytest.raises(ValidationError, match="max_bins"):
        GraspDecider(max_bins=0).fit(_synthetic(np.random.default_rng(0), 5))
    with pytest.warns(DeprecationWarning, match="prior_weight"):
        GraspDecider(prior_weight=0.1).fit(_synthetic(np.random.default_rng(0), 5))
    with pytest.raises(ValidationError, match="at least one"):
        GraspDecider().fit([])
    with pytest.raises(ValidationError, match="not fitted"):
        GraspDecider().posterior("pick-up", "box")
    dec = GraspDecider().fit(_synthetic(np.random.default_rng(0), 20))
    with pytest.raises(ValidationError, match="no demonstration of 'push'"):
        dec.prior("push", "box")
    with pytest.raises(ValidationError, match="outcomes"):
        dec.posterior("pick-up", "box", outcomes={"top": (-1, 0)})
    data = dec.to_json()
    cpd = next(c for c in data["network"]["cpds"] if c["variable"] == "G")
    cpd["values"] = cpd["values"][:1]
    with pytest.raises(ValidationError, match="values must have shape"):
        GraspDecider.from_json(data)
    with pytest.raises(ValidationError, match="version 2"):
        GraspDecider.from_json({**dec.to_json(), "version": 1})
    with pytest.raises(ValidationError, match="chosen grasp"):
        GraspDecider().fit([DecisionRecord("pick-up", "box", {"top": {}}, "front", ("front",))])


# --------------------------------------------------------------------------- a small dev recording
# dev seeds whose rule choices cover two cells per action (found by the rule on the layouts alone):
# a box's top and a stone's front pick-up, a box's lateral and a stone's front push
_PICK_SEEDS = (1, 6)
_PUSH_SEEDS = (101, 103)
#: held-out dev scenes (none recorded, none trained on) and the dev layouts the network trains on
_HELD_OUT, _TRAIN = range(600, 700), range(300, 450)


@pytest.fixture(scope="session")
def recording():
    """The teacher's scene demonstrations on four dev seeds (under a minute)."""
    from scenarios.expert_scene import record_scene

    demos = []
    for action, seeds in (("pick-up", _PICK_SEEDS), ("push", _PUSH_SEEDS)):
        for s in seeds:
            demos += record_scene(action, 1, s)
    return demos


def _layout_records(seeds, action, stance):
    """The rule's choice on each dev layout with the features measured on its robot-side view."""
    from scenarios._scene_layout import draw_layout
    from scenarios._scene_rule import teacher_grasp

    out = []
    for s in seeds:
        lay = draw_layout(s, action=action)
        rule = teacher_grasp(lay)
        if rule.chosen is None:
            continue
        v = layout_view(lay)
        f = scene_features(
            action, lay.mission.object, v.goal_pose4, v.goal_extent, v.others, v.vehicle_pose4, stance,
            direction=v.direction,
        )  # fmt: skip
        out.append(DecisionRecord(action, lay.mission.object, f, rule.chosen, rule.admissible))
    return out


def _agreement(decider, recs, *, features=True):
    return float(
        np.mean([decider.decide(r.action, r.object, r.features if features else None) == r.grasp for r in recs])
    )


def test_dev_recording_learns_stances_and_agrees_with_the_rule_on_held_out_dev_scenes(recording):
    demos = recording
    assert len(demos) == 4 and all(d.meta["arrived"] for d in demos)
    views = [demo_view(d) for d in demos]
    stance, decider = fit_scene_models(demos, views=views)
    assert set(stance.cells()) == {(d.action, d.object, d.grasp) for d in demos}
    # each learned stance is the one its single demonstration held
    for d in demos:
        frame = demo_frame(d)
        heading = np.array([math.cos(frame[3]), math.sin(frame[3])])  # a push's frame is its direction's
        p = stance.path(d.action, d.object, d.grasp, frame, direction=heading, side=d.meta["side"])
        np.testing.assert_allclose(p.stance[:3], demo_flight(d)[-1, :3], atol=1e-6)
    records = decision_records(demos, views, stance)
    assert all(r.grasp in r.features for r in records)
    for action in ("pick-up", "push"):
        held_out = _layout_records(_HELD_OUT, action, stance)
        # from the four demonstrations alone, on the 98 pick-up and 79 push held-out scenes.  A
        # kind the two demonstrations of an action did not show (a vessel's pick-up) is decided
        # as the shown kinds are (its preference, front first, is not learnable from them):
        # measured pick-up 0.510 in all (prior 0.755), 0.836 on the 55 scenes of a shown kind;
        # push 0.646 (prior 0.506)
        shown = {d.object for d in demos if d.action == action}
        seen = [r for r in held_out if r.object in shown]
        assert _agreement(decider, seen) >= {"pick-up": 0.80, "push": 0.62}[action]
        assert _agreement(decider, seen) > _agreement(decider, seen, features=False)
        if action == "push":
            assert _agreement(decider, held_out) > _agreement(decider, held_out, features=False) + 0.1
        # the teacher's choices on 150 more dev layouts (no flight needed) train the network further
        # (a choice of a grasp without a learned approach, e.g. a lateral pick-up here, cannot be
        # learned: left out of the training, counted as a disagreement when held out);
        # measured: pick-up 0.918 (prior 0.898), push 0.949 (prior 0.456; 0.899 before a front push's
        # hull and the arm's corridor were measured where the push takes them)
        dec = GraspDecider().fit([r for r in _layout_records(_TRAIN, action, stance) if r.grasp in r.features])
        assert _agreement(dec, held_out) >= {"pick-up": 0.90, "push": 0.93}[action]
        assert _agreement(dec, held_out) > _agreement(dec, held_out, features=False)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_counted_cpds_equal_pgmpys_dirichlet_estimate(seed):
    """GraspNetwork.estimate against pgmpy's DiscreteBayesianEstimator on random records with
    missing values and a pseudo-count table with structural zeros."""
    pd = pytest.importorskip("pandas")
    from pgmpy.models import DiscreteBayesianNetwork
    from pgmpy.parameter_estimator import DiscreteBayesianEstimator

    from cogskills.tasks.scene._grasp_network import GraspNetwork

    rng = np.random.default_rng(seed)
    states = {"A": ["p", "q"], "X": ["no", "yes"], "G": ["top", "front", "lateral"], "F": ["b0", "b1", "none"]}
    parents = {"A": [], "F": ["A"], "X": ["F"], "G": ["X", "A"]}
    rows = []
    for _ in range(60):
        r = {v: str(rng.choice(s)) for v, s in states.items()}
        if rng.random() < 0.2:
            r["X"] = None  # a record that does not say
        rows.append(r)
    table = rng.uniform(0.0, 1.0, (3, 4))
    table[0, 0] = 0.0  # a state the structure rules out
    pseudo = {"A": 0.5, "X": 0.5, "F": 0.5, "G": table}
    ours = GraspNetwork.estimate(rows, states, parents, {}, (), pseudo)
    model = DiscreteBayesianNetwork([(p, v) for v in states for p in parents[v]])
    data = pd.DataFrame([[r[v] for v in states] for r in rows], columns=list(states), dtype=object)
    data = data.where(data.notna(), np.nan)
    est = DiscreteBayesianEstimator(prior_type="dirichlet", pseudo_counts=pseudo, state_names=states).fit(model, data)
    for cpd in est.parameters_:
        t = ours.cpds[cpd.variable]
        assert t.parents == tuple(cpd.variables[1:])
        np.testing.assert_allclose(t.values, cpd.get_values(), rtol=0, atol=1e-12, err_msg=cpd.variable)
