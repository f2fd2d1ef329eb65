"""The learned approach of open scenes: goal frames, GMR against gmr, fit, storage, errors."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from cogskills.data import Demonstration
from cogskills.skills import gmr_predict
from cogskills.tasks.scene import StanceModel, demo_flight, demo_frame, from_goal_frame, to_goal_frame
from cogskills.validation import ValidationError

gmr = pytest.importorskip("gmr")

finite = st.floats(-5.0, 5.0, allow_nan=False)
angle = st.floats(-math.pi, math.pi, allow_nan=False)

#: the synthetic cell's stance in the goal frame (x, y, z, yaw), side +1
STANCE = np.array([-1.4, 0.3, 0.7, 0.2])


def _flight(goal: np.ndarray, start: np.ndarray, side: float, n: int = 120) -> np.ndarray:
    """A flight in the navigation frame: up, across, down onto the goal-frame stance, then held."""
    end = from_goal_frame(STANCE, goal, side)
    s = np.linspace(0.0, 1.0, n)[:, None]
    path = start + (end - start) * (3 * s**2 - 2 * s**3)
    path[:, 2] += 0.5 * np.sin(np.pi * s[:, 0])  # the climb over the scene
    return np.vstack([path, np.repeat(end[None], 30, axis=0)])


def _demo(goal: np.ndarray, start: np.ndarray, side: float = 1.0, grasp: str = "lateral") -> Demonstration:
    v = _flight(goal, start, side)
    n = v.shape[0]
    phase = np.array(["approach"] * (n - 10) + ["reach"] * 10)
    return Demonstration(
        np.arange(n) * 0.05,
        np.zeros((n, 1)),
        action="pick-up",
        object="box",
        grasp=grasp,
        phase=phase,
        features={"vehicle": v, "object_pose": np.repeat(goal[None], n, axis=0)},
        meta={"side": side, "arrived": True, "admissible": [grasp]},
    )


def _demos(rng: np.random.Generator, k: int = 6) -> list[Demonstration]:
    out = []
    for i in range(k):
        goal = np.r_[rng.uniform(-1.5, 1.5, 2), rng.uniform(-0.5, 0.5), rng.uniform(-math.pi, math.pi)]
        b = rng.uniform(-math.pi, math.pi)
        start = np.r_[goal[:2] + 2.5 * np.array([math.cos(b), math.sin(b)]), goal[2] + 1.3, b + math.pi]
        out.append(_demo(goal, start, 1.0 if i % 2 == 0 else -1.0))
    return out


@pytest.fixture(scope="module")
def model() -> StanceModel:
    return StanceModel().fit(_demos(np.random.default_rng(3)))


# --------------------------------------------------------------------------- frames
@given(st.tuples(finite, finite, finite, angle), st.tuples(finite, finite, finite, angle), st.sampled_from([1.0, -1.0]))
def test_goal_frame_round_trip(pose, frame, side):
    p, f = np.array(pose), np.array(frame)
    rel = to_goal_frame(p, f, side)
    back = from_goal_frame(rel, f, side)
    np.testing.assert_allclose(back[:3], p[:3], atol=1e-9)
    assert abs(math.remainder(back[3] - p[3], 2 * math.pi)) < 1e-9
    # distances to the goal are kept, and the mirror flips the lateral offset only
    assert np.hypot(*rel[:2]) == pytest.approx(np.hypot(*(p[:2] - f[:2])), abs=1e-9)
    np.testing.assert_allclose(to_goal_frame(p, f, -side)[[0, 2]], rel[[0, 2]], atol=1e-12)


def test_goal_frame_axes():
    frame = np.array([1.0, 2.0, -0.5, math.pi / 2])
    # one metre along the frame's heading (world +y) is x = 1; world -x is to port (y = +1)
    np.testing.assert_allclose(to_goal_frame([1.0, 3.0, -0.5, math.pi / 2], frame), [1.0, 0.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(to_goal_frame([0.0, 2.0, 0.5, math.pi], frame), [0.0, 1.0, 1.0, math.pi / 2], atol=1e-12)
    np.testing.assert_allclose(
        to_goal_frame([0.0, 2.0, 0.5, math.pi], frame, -1.0), [0.0, -1.0, 1.0, -math.pi / 2], atol=1e-12
    )


# --------------------------------------------------------------------------- fit
def test_demo_flight_ends_where_the_vehicle_settles():
    goal = np.array([0.5, -0.2, 0.1, 0.4])
    d = _demo(goal, np.array([3.0, 0.0, 1.4, math.pi]))
    f = demo_flight(d)
    assert 100 < f.shape[0] <= 120  # the held samples after the arrival are not the flight
    np.testing.assert_allclose(to_goal_frame(f[-1], demo_frame(d)), STANCE, atol=1e-9)


def test_learned_stance_is_the_demonstrated_one_at_a_new_goal(model):
    goal = np.array([-0.7, 1.1, 0.3, 2.5])
    for side in (1.0, -1.0):
        p = model.path("pick-up", "box", "lateral", goal, side=side)
        assert p is not None and p.n_demos == 6
        np.testing.assert_allclose(p.stance, from_goal_frame(STANCE, goal, side), atol=0.02)
        np.testing.assert_allclose(p.reference([1.0])[0], p.stance, atol=1e-9)


def test_reference_blends_in_from_the_start_and_its_velocity_is_its_derivative(model):
    goal = np.array([0.2, 0.4, -0.1, -1.0])
    start = np.array([2.5, -1.0, 1.2, 2.0])
    p = model.path("pick-up", "box", "lateral", goal, start_pose4=start)
    s = np.linspace(0.0, 1.0, 201)
    r, v = p.reference(s, return_velocity=True)
    np.testing.assert_allclose(r[0, :3], start[:3], atol=1e-9)
    assert abs(math.remainder(r[0, 3] - start[3], 2 * math.pi)) < 1e-9
    np.testing.assert_allclose(r[-1], p.stance, atol=0.02)
    numeric = np.gradient(r, s, axis=0)
    np.testing.assert_allclose(v[5:-5], numeric[5:-5], atol=0.05 * np.abs(numeric).max())
    # the learned climb: the reference passes above the straight line from the start to the stance
    assert r[100, 2] > (start[2] + p.stance[2]) / 2 + 0.2


def test_reference_is_the_blend_plus_gmr_of_the_cell_mixture(model):
    cell = model.cells_[("pick-up", "box", "lateral")]
    peer = gmr.GMM(n_components=cell.priors.size, priors=cell.priors, means=cell.means, covariances=cell.covariances)
    s = np.linspace(0.0, 1.0, 23)
    p = model.path("pick-up", "box", "lateral", np.zeros(4))
    w = (10 * s**3 - 15 * s**4 + 6 * s**5)[:, None]
    blend = cell.start + w * (cell.stance - cell.start)
    rho = peer.predict(np.array([0]), s[:, None])
    rho -= rho[0] + w * (rho[-1] - rho[0])
    np.testing.assert_allclose(p.reference(s) - blend, rho, atol=1e-8)


def test_cell_mean_is_gmr_predict_to_the_last_bit(model):
    # the cell keeps its regression terms; every query must give what re-deriving them gives
    cell = model.cells_[("pick-up", "box", "lateral")]
    rng = np.random.default_rng(11)
    queries = [np.array([0.0, 1.0]), np.array([0.3]), rng.uniform(0.0, 1.0, 7), np.array([-0.2, 1.3])]
    for s in queries + [np.array([v]) for v in rng.uniform(-1e-4, 1.0 + 1e-4, 40)]:
        want = gmr_predict(cell.priors, cell.means, cell.covariances, [0], [1, 2, 3, 4], s[:, None])
        np.testing.assert_array_equal(cell.mean(s), want)
    np.testing.assert_array_equal(
        cell.ends, gmr_predict(cell.priors, cell.means, cell.covariances, [0], [1, 2, 3, 4], [[0.0], [1.0]])
    )


def test_candidates_cover_the_symmetric_headings_and_sides(model):
    goal = np.array([0.0, 0.0, 0.0, 0.3])
    cands = model.candidates("pick-up", "box", "lateral", goal)
    assert len(cands) == 4  # two ends of the box, two sides
    heads = sorted({round(math.remainder(c.frame[3], 2 * math.pi), 6) for c in cands})
    assert heads == sorted([round(0.3, 6), round(math.remainder(0.3 + math.pi, 2 * math.pi), 6)])
    # the two ends' stances lie on opposite sides of the goal
    xs = [c.stance[:2] @ np.array([math.cos(0.3), math.sin(0.3)]) for c in cands]
    assert min(xs) < -1.0 and max(xs) > 1.0


def test_missing_cell_is_none_and_falls_back_to_the_nearest(model):
    assert model.path("pick-up", "box", "top", np.zeros(4)) is None
    assert model.candidates("pick-up", "stone", "top", np.zeros(4)) == []
    assert model.nearest_cell("pick-up", "stone", "lateral") == ("pick-up", "box", "lateral")
    assert model.nearest_cell("push", "box", "lateral") is None


# --------------------------------------------------------------------------- storage
def test_json_round_trip(model):
    data = json.loads(json.dumps(model.to_json()))
    again = StanceModel.from_json(data)
    assert again.cells() == model.cells()
    goal = np.array([0.3, -0.2, 0.1, 1.0])
    a = model.path("pick-up", "box", "lateral", goal, side=-1.0)
    b = again.path("pick-up", "box", "lateral", goal, side=-1.0)
    s = np.linspace(0, 1, 9)
    np.testing.assert_array_equal(a.reference(s), b.reference(s))
    assert a.duration == b.duration


# --------------------------------------------------------------------------- errors
def test_validation_errors(model):
    with pytest.raises(ValidationError, match="n_components"):
        StanceModel(n_components=0).fit(_demos(np.random.default_rng(0), 2))
    with pytest.raises(ValidationError, match="arrived"):
        StanceModel().fit([])
    with pytest.raises(ValidationError, match="not fitted"):
        StanceModel().path("pick-up", "box", "top", np.zeros(4))
    with pytest.raises(ValidationError, match=r"shape \(4,\)"):
        model.path("pick-up", "box", "lateral", np.zeros(3))
    with pytest.raises(ValidationError, match="type, version 1"):
        StanceModel.from_json({"type": "GMMSkill"})
    bad = model.to_json()
    bad["cells"][0]["means"] = [[0.0, 1.0]]
    with pytest.raises(ValidationError, match="means"):
        StanceModel.from_json(bad)
    d = _demos(np.random.default_rng(0), 1)[0]
    no_vehicle = Demonstration(
        d.t, d.x, action=d.action, object=d.object, grasp=d.grasp, phase=d.phase,
        features={"object_pose": d.features["object_pose"]}, meta=d.meta,
    )  # fmt: skip
    with pytest.raises(ValidationError, match="vehicle"):
        StanceModel().fit([no_vehicle])
