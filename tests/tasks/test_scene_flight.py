"""The open-scene flight: the transit floor over the tallest track and the stance chosen anew."""

from __future__ import annotations

import math
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from cogskills.data import Context
from cogskills.execution import Command, ExecutorConfig
from cogskills.tasks.scene import SceneConfig, SceneSkill, StanceModel, pose_command
from cogskills.tasks.scene._turned import TurnedTarget, grasp_frame_yaw
from cogskills.validation import ValidationError

from .test_scene_stance import _demos

pytest.importorskip("gmr")

GOAL = np.array([0.0, 0.0, 0.3, 0.0])
EXTENT = np.array([0.1, 0.2])  # (height, longer side): the seabed at z 0.25


class _Tips:
    """Descent poses without a learned stance: the flight ends at the path's own stance."""

    def stance_at(self, *args: Any) -> np.ndarray:
        raise ValidationError("no stance learned")

    def tip_offset(self, *args: Any) -> np.ndarray:
        return np.array([0.8, 0.0, -0.6])


class _Log:
    def __init__(self) -> None:
        self.events: list[tuple[str, dict[str, Any]]] = []

    def event(self, t: float, name: str, **kw: Any) -> None:
        self.events.append((name, kw))


def _track(i: int, pos: Any, yaw: float, extent: Any) -> SimpleNamespace:
    return SimpleNamespace(id=i, pos=np.asarray(pos, float), yaw=yaw, extent=np.asarray(extent, float))


@pytest.fixture(scope="module")
def stance_model() -> StanceModel:
    return StanceModel().fit(_demos(np.random.default_rng(3)))


def _skill(stance_model: StanceModel, tracks: list[SimpleNamespace]) -> tuple[SceneSkill, SimpleNamespace]:
    runtime: Any = SimpleNamespace(
        config=SceneConfig(), goal_object="box", tracker=SimpleNamespace(confirmed=tracks), goal=lambda: tracks[0]
    )
    models: Any = SimpleNamespace(stance_model=stance_model, tips=_Tips())
    skill = SceneSkill(ExecutorConfig(dt=0.05, use_network=False), runtime, models)
    start = np.array([3.0, 0.5, 0.9, 0.0, 0.0, math.pi])
    ctx = SimpleNamespace(
        obs=SimpleNamespace(vehicle_pose=start, time=3.0, ee_pose=np.r_[start[:3], 0.0, 0.0, 0.0]),
        task=Context("pick-up", "box", "lateral", "approach"),
        log=_Log(),
        target=SimpleNamespace(pos=None),
    )
    skill._plan(ctx, tracks[0])
    return skill, ctx


def test_the_transit_floor_lifts_the_path_over_the_tallest_track_and_lands_on_the_stance(stance_model):
    wall = _track(2, [1.5, 0.4, 0.65], 0.3, [0.8, 1.2])
    skill, _ = _skill(stance_model, [_track(1, GOAL[:3], 0.0, EXTENT), wall])
    # the seabed at the goal's foot (0.25) + the wall's 0.8 + the margin + half the hull
    assert skill.floor == pytest.approx(0.25 + 0.8 + 0.3 + 0.5)
    s = np.linspace(0.0, 1.0, 201)
    refs = np.array([skill._reference(float(v))[0] for v in s])
    learned = np.array([skill._bent(float(v))[0] for v in s])
    far = np.linalg.norm(refs[:, :2] - skill.stance[:2], axis=1) > 2 * skill.scene.descent_radius
    assert far.any() and (learned[far, 2] < skill.floor - 0.05).any()  # the learned path alone flies lower
    assert np.all(refs[far, 2] >= skill.floor - 1e-9)
    np.testing.assert_allclose(refs[:, [0, 1, 3]], learned[:, [0, 1, 3]])  # the floor moves the height alone
    np.testing.assert_allclose(refs[-1], skill.stance, atol=1e-9)  # ... and comes down onto the stance
    # the height's derivative per unit progress is the lifted height's (a kink where the floor
    # takes over leaves one sample off)
    vz = np.array([skill._reference(float(v))[1][2] for v in s])
    dz = np.gradient(refs[:, 2], s)
    off = np.abs(vz - dz)[1:-1] > 0.05 * np.abs(vz).max()
    assert np.abs(vz).max() > 0.1 and int(off.sum()) <= 2


def test_without_the_goals_extent_the_path_is_the_learned_one(stance_model):
    goal = _track(1, GOAL[:3], 0.0, [np.nan, np.nan])
    skill, _ = _skill(stance_model, [goal])
    assert skill.floor is None
    ref, vel = skill._reference(0.4)
    np.testing.assert_allclose(ref, skill._bent(0.4)[0])
    np.testing.assert_allclose(vel, skill._bent(0.4)[1])


def test_a_track_seen_in_flight_that_blocks_the_stance_makes_the_flight_choose_anew(stance_model):
    tracks = [_track(1, GOAL[:3], 0.0, EXTENT)]
    skill, ctx = _skill(stance_model, tracks)
    first = skill.stance.copy()
    assert not skill._review_stance(ctx)  # nothing new seen
    # a wall standing on the planned stance (out of view during the survey)
    tracks.append(_track(2, [float(first[0]), float(first[1]), 0.65], float(first[3]), [0.8, 1.6]))
    assert skill._review_stance(ctx)
    assert skill.replans == 1
    assert float(np.linalg.norm(skill.stance[:2] - first[:2])) > 0.5
    name, ev = [e for e in ctx.log.events if e[0] == "stance replanned"][0]
    assert ev["planned"]["hull_clearance"] < ev["chosen"]["hull_clearance"]
    assert skill.s == 0.0 and skill.path is not None
    # the same tracks again: no new choice
    assert not skill._review_stance(ctx)
    assert skill.replans == 1


def test_a_track_away_from_the_stance_keeps_the_plan(stance_model):
    tracks = [_track(1, GOAL[:3], 0.0, EXTENT)]
    skill, ctx = _skill(stance_model, tracks)
    first = skill.stance.copy()
    far = -3.0 * (first[:2] - GOAL[:2])
    tracks.append(_track(2, [float(far[0]), float(far[1]), 0.4], 0.0, [0.3, 0.5]))
    assert not skill._review_stance(ctx)
    np.testing.assert_allclose(skill.stance, first)


def test_the_transit_settings_are_validated():
    with pytest.raises(ValidationError, match="transit_margin"):
        SceneConfig(transit_margin=float("nan"))
    with pytest.raises(ValidationError, match="descent_radius"):
        SceneConfig(descent_radius=0.0)


@pytest.mark.parametrize(
    ("yaw", "heading", "symmetry", "want"),
    [
        (0.1, math.pi, 2, math.pi + 0.1),  # a box's other end: the branch of the grasp frame
        (0.1, 0.0, 2, 0.1),
        (2.0, 0.3, 8, 0.3),  # a vessel: its detected heading is noise, the grasp frame is the stance's
        (2.0, 0.3, 1, 2.0),  # no symmetry: the detection itself
    ],
)
def test_the_targets_heading_is_read_on_the_grasp_frames_branch(yaw, heading, symmetry, want):
    got = grasp_frame_yaw(yaw, heading, symmetry)
    assert math.remainder(got - want, 2 * math.pi) == pytest.approx(0.0, abs=1e-12)


def test_the_turned_target_reports_the_grasp_frames_heading_in_the_stance_frame():
    inner: Any = SimpleNamespace(angles=np.array([0.0, 0.0, 0.1]), pos=np.array([1.0, 0.0, 0.3]))
    psi = 0.5
    plain = TurnedTarget(inner, psi)
    branch = TurnedTarget(inner, psi, heading=math.pi, symmetry=2)
    assert plain.angles[2] == pytest.approx(0.1 - psi)
    assert math.remainder(branch.angles[2] - (math.pi + 0.1 - psi), 2 * math.pi) == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose(branch.pos, plain.pos)  # the position is untouched


def test_the_station_keeping_takes_out_a_steady_drift(stance_model):
    """A vehicle whose velocity loop leaves a steady drift (a current): the proportional hold
    alone stays off by drift / kp, the station's integral action brings it onto the stance."""
    skill, _ = _skill(stance_model, [_track(1, GOAL[:3], 0.0, EXTENT)])
    skill.stance = np.array([0.0, 0.0, 1.0, 0.3])
    drift = np.array([0.03, -0.04, 0.0, 0.0])  # world frame, m/s
    dt = skill.cfg.dt

    def settle(integral: bool) -> float:
        pose = np.array([0.2, -0.1, 1.0, 0.0, 0.0, 0.3])
        skill.hold_i = np.zeros(4)
        for _ in range(int(120.0 / dt)):
            if integral:
                cmd = skill._hold(pose)
            else:
                cmd = pose_command(pose, skill.stance, skill.scene.kp, skill.scene.hold_vmax)
            c, s = math.cos(pose[5]), math.sin(pose[5])
            pose[:2] += dt * (np.array([c * cmd[0] - s * cmd[1], s * cmd[0] + c * cmd[1]]) + drift[:2])
            pose[5] += dt * cmd[3]
        return float(np.linalg.norm(pose[:2] - skill.stance[:2]))

    assert settle(False) > 0.1  # 0.05 m/s / 0.4 1/s
    assert settle(True) < 0.005
    assert np.all(np.abs(skill.hold_i) <= np.r_[0.2, 0.2, 0.2, 0.3] + 1e-12)


def test_the_pose_command_adds_its_bias_in_the_body_frame():
    pose = np.array([0.0, 0.0, 0.0, 0.0, 0.0, math.pi / 2])
    v = pose_command(pose, pose[[0, 1, 2, 5]], (1.0,) * 4, (1.0,) * 4, bias=np.array([0.1, 0.0, 0.05, 0.0]))
    np.testing.assert_allclose(v, [0.0, -0.1, 0.05, 0.0], atol=1e-12)  # world +x is starboard when facing +y


def _tip_lift(skill: SceneSkill, ctx: SimpleNamespace) -> float:
    """The flight tick's hand-written tip heave (the tuck and the floor over tracks), m/s."""
    cmd = skill._flight_tick(ctx)
    return float(cmd.split()["hand_written"][6])


def test_in_the_flight_the_tip_keeps_above_a_track_under_its_descent_pose(stance_model):
    # the tip's descent pose hangs 0.8 m ahead of and 0.6 m below the vehicle: (2.2, 0.5, 0.3)
    goal = _track(1, GOAL[:3], 0.0, EXTENT)
    bare, ctx = _skill(stance_model, [goal])
    tuck = _tip_lift(bare, ctx)
    assert tuck == pytest.approx(0.3, abs=0.02)  # far from the stance: raised to the slew axis
    for offset, raised in ((0.1, True), (0.35, False)):  # the wall's line 0.1 m, then 0.35 m, from the tip
        wall = _track(2, [2.2, 0.5 + offset, 0.65], 0.0, [0.8, 1.0])  # its top at 1.05
        skill, ctx = _skill(stance_model, [goal, wall])
        assert skill._tip_floor(np.array([2.2, 0.5])) == (pytest.approx(1.15) if raised else -math.inf)
        # raised to the wall's top and the margin: 1.15 - (0.3 + 0.3) higher than the tuck's
        assert _tip_lift(skill, ctx) == pytest.approx(tuck + 0.55 if raised else tuck, abs=0.02)
    # the goal's own footprint does not hold the tip up (the arm's approach comes down onto it)
    under = _track(1, [2.2, 0.5, 0.3], 0.0, EXTENT)
    skill, _ = _skill(stance_model, [under])
    assert skill._tip_floor(np.array([2.2, 0.5])) == -math.inf


def test_in_the_flight_the_tip_keeps_above_a_track_under_where_it_is(stance_model):
    # the descent pose (2.2, 0.5) is 0.35 m from the wall's line; the tip, lagging it in a turn,
    # hangs 0.05 m from the line: the floor under the tip holds it up, not only the one under its pose
    goal = _track(1, GOAL[:3], 0.0, EXTENT)
    wall = _track(2, [2.2, 0.85, 0.65], 0.0, [0.8, 1.0])  # its top at 1.05
    skill, ctx = _skill(stance_model, [goal, wall])
    assert skill._tip_floor(np.array([2.2, 0.5])) == -math.inf
    tuck = _tip_lift(skill, ctx)  # the tip at the vehicle's start, far from the wall
    ctx.obs.ee_pose = np.array([2.2, 0.8, 0.3, 0.0, 0.0, 0.0])
    assert skill._tip_floor(ctx.obs.ee_pose[:2]) == pytest.approx(1.15)
    assert _tip_lift(skill, ctx) == pytest.approx(tuck + 0.55, abs=0.02)


def test_off_its_stance_the_vehicle_comes_no_lower_than_its_tucked_tip_can_keep_the_floor(stance_model):
    goal = _track(1, GOAL[:3], 0.0, EXTENT)
    skill, ctx = _skill(stance_model, [goal])
    st = skill.stance.copy()
    c, s_ = math.cos(st[3]), math.sin(st[3])
    # the vehicle 0.3 m to port of its stance at its height, the flight's reference there (s = 1)
    pose = np.r_[st[:2] + 0.3 * np.array([-s_, c]), st[2], 0.0, 0.0, st[3]]
    want = pose[:3] + np.array([0.8 * c, 0.8 * s_, -0.6])  # the tip's descent pose (_Tips)
    # a wall 0.1 m to port of the descent pose along the vehicle's axis, its top 0.5 m over it:
    # the tip's floor is 0.6 m over the pose, the vehicle kept 0.6 + 0.3 (the slew axis) higher
    # than the stance's height less the tip's 0.6 m drop: at least want z + 0.6 + 0.3
    wall = _track(2, np.r_[want[:2] + 0.1 * np.array([-s_, c]), want[2] + 0.1], st[3], [0.8, 1.0])
    skill.runtime.tracker.confirmed.append(wall)
    skill._seen.add(2)  # seen when the stance was chosen: no review of it
    skill.s = 1.0
    ctx.obs.vehicle_pose, ctx.obs.ee_pose = pose, np.r_[want, 0.0, 0.0, 0.0]
    assert skill._tip_floor(want[:2]) == pytest.approx(float(want[2]) + 0.6)
    zmin = float(want[2]) + 0.6 + 0.3
    assert zmin > st[2]
    bias = skill.hold_i.copy()
    parts = skill._flight_tick(ctx).split()
    sc = skill.scene
    lim = np.asarray(sc.hold_vmax, float)
    onto = pose_command(pose, st, sc.kp, lim, bias=skill.hold_i)
    raised = pose_command(pose, np.r_[st[:2], zmin, st[3]], sc.kp, lim, bias=skill.hold_i)
    assert not np.array_equal(skill.hold_i, bias)  # the integral follows the raised stance
    np.testing.assert_allclose(parts["tracking"][:4], onto, atol=1e-12)
    np.testing.assert_allclose(parts["tracking"][:4] + parts["hand_written"][:4], raised, atol=1e-12)
    assert float(parts["hand_written"][2]) > 0.0  # up, and said to be written by hand
    # over its stance (within ``close``) the vehicle comes down onto it whatever the floor
    pose = np.r_[st[:2] + 0.05 * np.array([-s_, c]), st[2] + 0.3, 0.0, 0.0, st[3]]
    lag = pose[:3] + np.array([0.8 * c, 0.8 * s_, -0.6]) + 0.25 * np.array([-s_, c, 0.0])  # the tip lags by the wall
    ctx.obs.vehicle_pose, ctx.obs.ee_pose = pose, np.r_[lag, 0.0, 0.0, 0.0]
    assert skill._tip_floor(lag[:2]) > -math.inf
    over = skill._flight_tick(ctx).split()
    assert float(over["hand_written"][2]) == 0.0 and float(over["tracking"][2]) < 0.0


# --------------------------------------------------------------------------- the grasp revised
#: a second cell's stance in the goal frame: the vehicle over the goal (a top grasp's)
TOP_STANCE = np.array([-0.2, 0.0, 1.0, 0.0])


def _top_demo(goal: np.ndarray, start: np.ndarray) -> Any:
    from cogskills.data import Demonstration
    from cogskills.tasks.scene import from_goal_frame

    end = from_goal_frame(TOP_STANCE, goal, 1.0)
    s = np.linspace(0.0, 1.0, 120)[:, None]
    v = np.vstack([start + (end - start) * (3 * s**2 - 2 * s**3), np.repeat(end[None], 30, axis=0)])
    n = v.shape[0]
    return Demonstration(
        np.arange(n) * 0.05,
        np.zeros((n, 1)),
        action="pick-up",
        object="box",
        grasp="top",
        phase=np.array(["approach"] * (n - 10) + ["reach"] * 10),
        features={"vehicle": v, "object_pose": np.repeat(goal[None], n, axis=0)},
        meta={"side": 1.0, "arrived": True, "admissible": ["top"]},
    )


@pytest.fixture(scope="module")
def two_grasps() -> StanceModel:
    from .test_scene_stance import _demos as lateral_demos

    rng = np.random.default_rng(5)
    tops = []
    for _ in range(6):
        goal = np.r_[rng.uniform(-1.5, 1.5, 2), rng.uniform(-0.5, 0.5), rng.uniform(-math.pi, math.pi)]
        b = rng.uniform(-math.pi, math.pi)
        tops.append(_top_demo(goal, np.r_[goal[:2] + 2.5 * np.array([math.cos(b), math.sin(b)]), goal[2] + 1.3, b]))
    return StanceModel().fit(lateral_demos(np.random.default_rng(3)) + tops)


class _Freest:
    """A decider that prefers the grasp whose stance is freest (the network's part is tested
    apart): what the skill asks and when is what these tests are about."""

    def __init__(self) -> None:
        self.asked: list[dict[str, Any]] = []

    def posterior(self, action: str, obj: str, feats: Any, outcomes: Any = None) -> dict[str, float]:
        from cogskills.tasks.scene._decision import stance_clearance

        self.asked.append(dict(feats))
        best = max(feats, key=lambda g: stance_clearance(feats[g]))
        return {g: (0.9 if g == best else 0.1 / max(len(feats) - 1, 1)) for g in feats}


def _walls_at_lateral_stances(skill: SceneSkill, stance_model: StanceModel) -> list[SimpleNamespace]:
    """Tall walls across every candidate stance of the lateral cell, none near the top stance."""
    paths = stance_model.candidates("pick-up", "box", "lateral", GOAL)
    return [
        _track(10 + k, [float(p.stance[0]), float(p.stance[1]), 0.65], float(p.stance[3]) + math.pi / 2, [0.8, 1.0])
        for k, p in enumerate(paths)
    ]


@pytest.mark.parametrize("given", [False, True], ids=["decided", "given"])
def test_tracks_seen_in_flight_that_block_every_stance_of_the_grasp_revise_the_grasp(two_grasps, given):
    tracks = [_track(1, GOAL[:3], 0.0, EXTENT)]
    skill, ctx = _skill(two_grasps, tracks)
    skill.models.decider = _Freest()
    skill.decision = {"grasp": "lateral", "posterior": {"lateral": 0.7, "top": 0.3}, "given": given}
    walls = _walls_at_lateral_stances(skill, two_grasps)
    assert len(walls) >= 2
    tracks.extend(walls)
    revised = skill._review_stance(ctx)
    events = [name for name, _ in ctx.log.events]
    if given:  # the operator's grasp stays: the flight keeps to it
        assert not revised or "grasp revised" not in events
        assert ctx.task.grasp == "lateral" and skill._regrasp is None and skill.revisions == 0
        return
    assert revised and skill.revisions == 1
    assert ctx.task.grasp == "top" and skill._regrasp == "top"
    assert skill.decision["grasp"] == "top" and skill.decision["revised_from"] == "lateral"
    _, ev = [e for e in ctx.log.events if e[0] == "grasp revised"][0]
    assert ev["old"] == "lateral" and ev["new"] == "top"
    # the flight goes to the top cell's stance: over the goal
    assert float(np.linalg.norm(skill.stance[:2] - GOAL[:2])) < 0.4
    # once only
    tracks.append(_track(30, [float(skill.stance[0]), float(skill.stance[1]), 0.65], 0.0, [1.2, 1.6]))
    skill._review_stance(ctx)
    assert skill.revisions == 1 and ctx.task.grasp == "top"


def test_a_track_that_leaves_another_stance_of_the_grasp_clear_does_not_revise_it(two_grasps):
    tracks = [_track(1, GOAL[:3], 0.0, EXTENT)]
    skill, ctx = _skill(two_grasps, tracks)
    skill.models.decider = _Freest()
    skill.decision = {"grasp": "lateral", "posterior": {"lateral": 0.7, "top": 0.3}, "given": False}
    first = skill.stance.copy()
    tracks.append(_track(2, [float(first[0]), float(first[1]), 0.65], float(first[3]), [0.8, 1.6]))
    assert skill._review_stance(ctx)  # the stance chosen anew within the grasp
    assert ctx.task.grasp == "lateral" and skill.revisions == 0 and skill._regrasp is None
    assert not skill.models.decider.asked


def test_a_stalled_flight_with_no_clear_stance_of_its_grasp_keeps_its_grasp(two_grasps):
    tracks = [_track(1, GOAL[:3], 0.0, EXTENT)]
    skill, ctx = _skill(two_grasps, tracks)
    skill.models.decider = _Freest()
    skill.decision = {"grasp": "lateral", "posterior": {"lateral": 0.7, "top": 0.3}, "given": False}
    tracks.extend(_walls_at_lateral_stances(skill, two_grasps))
    skill._seen = {int(t.id) for t in tracks}  # confirmed before the plan: no review, a stall
    assert not skill._review_stance(ctx)
    assert not skill._unblock(ctx, 0.3)
    assert ctx.task.grasp == "lateral" and skill.revisions == 0 and not skill.models.decider.asked


def _arm_station(skill: SceneSkill, ctx: SimpleNamespace, phase: str, point: np.ndarray) -> dict[str, np.ndarray]:
    """The station's command in the arm's ``phase`` with the pick skill's grasp point at ``point``
    (navigation frame), the pick skill's own command zero: the vehicle parts (4,) by name."""
    skill.stage, skill.psi = "arm", float(skill.stance[3])
    c, s = math.cos(skill.psi), math.sin(skill.psi)
    skill.pick.grasp_target = np.array([c * point[0] + s * point[1], -s * point[0] + c * point[1], point[2]])
    cmd = skill._with_station(Command.from_parts({"tracking": np.zeros(8)}), ctx, phase)
    return {k: v[:4] for k, v in cmd.split().items()}


def test_the_station_moves_toward_a_grasp_point_beyond_reach_and_says_the_move_is_hand_written(stance_model):
    from cogskills.tasks.scene import VehicleGeometry

    skill, ctx = _skill(stance_model, [_track(1, GOAL[:3], 0.0, EXTENT)])
    st = skill.stance
    pose = np.r_[st[:3], 0.0, 0.0, st[3]]
    ctx.obs = SimpleNamespace(vehicle_pose=pose, time=30.0, ee_pose=np.r_[st[:3], 0.0, 0.0, 0.0])
    fwd = np.array([math.cos(st[3]), math.sin(st[3]), 0.0])
    g = VehicleGeometry()
    reach = g.slew_axis[0] + g.shoulder + g.max_reach  # level with the elevation joint: at the stretch
    far = st[:3] + fwd * (reach + 0.04) + np.array([0.0, 0.0, g.slew_axis[2]])
    parts = _arm_station(skill, ctx, "reach", far)
    np.testing.assert_allclose(skill.reach_shift, 0.04 * fwd[:2], atol=1e-9)
    sc = skill.scene
    onto = pose_command(pose, st, sc.kp, sc.hold_vmax, bias=skill.hold_i)
    shifted = st.copy()
    shifted[:2] += skill.reach_shift
    np.testing.assert_allclose(parts["tracking"], onto, atol=1e-12)
    np.testing.assert_allclose(
        parts["tracking"] + parts["hand_written"],
        pose_command(pose, shifted, sc.kp, sc.hold_vmax, bias=skill.hold_i),
        atol=1e-12,
    )
    assert parts["hand_written"][0] > 0.0  # surge toward the point
    # once the jaw closes the move is kept: a grasp point seen nearer no longer changes it
    kept = skill.reach_shift.copy()
    _arm_station(skill, ctx, "manipulation", st[:3] + fwd * 1.0)
    np.testing.assert_array_equal(skill.reach_shift, kept)
    # a point within reach takes the move back out; then the station is all tracking
    parts = _arm_station(skill, ctx, "reach", st[:3] + fwd * (reach - 0.1) + np.array([0.0, 0.0, g.slew_axis[2]]))
    np.testing.assert_array_equal(skill.reach_shift, np.zeros(2))
    np.testing.assert_array_equal(parts["hand_written"], np.zeros(4))
    # a push never moves the station so: its arm works along the push's line
    ctx.task = Context("push", "box", "front", "reach")
    _arm_station(skill, ctx, "reach", far)
    np.testing.assert_array_equal(skill.reach_shift, np.zeros(2))
