"""The open-scene flight that stalls short of its stance, and the arm tucked in transit."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cogskills.tasks.scene import SceneConfig, StanceModel
from cogskills.tasks.scene._decision import VehicleGeometry, _stance_features, stance_clearance
from cogskills.tasks.scene._stall import LEAST_CLEARANCE, StallWatch, same_stance, unblocked_choice
from cogskills.validation import ValidationError

from .test_scene_flight import EXTENT, GOAL, _skill, _track
from .test_scene_stance import _demos

pytest.importorskip("gmr")


@pytest.fixture(scope="module")
def stance_model() -> StanceModel:
    return StanceModel().fit(_demos(np.random.default_rng(3)))


def _watch(speed: float, phase_rate: float = 0.0, t_end: float = 20.0) -> list[float]:
    """The times (s) a watch of 8 s / 0.05 m calls a flight stalled that closes at ``speed`` m/s."""
    w = StallWatch(8.0, 0.05)
    w.start(0.0)
    out = []
    for k in range(int(t_end / 0.05)):
        t = 0.05 * k
        if w.stalled(t, min(phase_rate * t, 1.0), 1.0 - speed * t, 0.3):
            out.append(t)
    return out


def test_a_flight_that_stands_still_is_stalled_after_the_window():
    times = _watch(0.0)
    assert times and times[0] == pytest.approx(8.0, abs=0.06)


@pytest.mark.parametrize("speed", [0.01, 0.04])
def test_a_flight_that_creeps_faster_than_the_progress_is_not_stalled(speed):
    assert _watch(speed) == []  # 1 cm/s: 8 cm in 8 s; 4 cm/s: the sway saturated in a current


def test_a_flight_whose_phase_advances_is_not_stalled():
    assert _watch(0.0, phase_rate=0.01) == []  # the reference moves on: the vehicle follows


def _settling(watch: StallWatch, d0: float, tau: float, t_end: float, close: float = 0.1) -> list[float]:
    """The times (s) ``watch`` calls stalled a vehicle at the end of its path (phase 1, its lag
    the distance) that settles as ``d0 exp(-t / tau)`` m onto its stance, farther than ``close``."""
    watch.start(0.0)
    out = []
    for k in range(int(t_end / 0.05)):
        t = 0.05 * k
        d = d0 * math.exp(-t / tau)
        if d >= close and watch.stalled(t, 1.0, d, d):
            out.append(t)
    return out


def test_a_vehicle_still_settling_onto_its_stance_is_not_stalled():
    """Settling with a 20 s time constant (a vehicle held back near its stance: a third of the
    distance gained in 8 s) from 0.3 m down to ``close``: the fixed 0.05 m rule gives the stance
    up once the vehicle is within 0.15 m of it, the progress scaled with the distance never does."""
    scaled = StallWatch(8.0, 0.05, share=0.25, floor=0.01)
    assert _settling(scaled, 0.3, 20.0, 30.0) == []
    fixed = _settling(StallWatch(8.0, 0.05), 0.3, 20.0, 30.0)
    assert fixed and 0.3 * math.exp(-fixed[0] / 20.0) < 0.16


def test_a_vehicle_held_near_its_stance_is_still_stalled():
    """Held 0.12 m off (its estimate jittering by 3 mm): stalled after the window, as before."""
    w = StallWatch(8.0, 0.05, share=0.25, floor=0.01)
    w.start(0.0)
    rng = np.random.default_rng(0)
    times = [
        0.05 * k for k in range(int(12.0 / 0.05)) if w.stalled(0.05 * k, 1.0, *(0.12 + rng.uniform(-0.003, 0.003, 2)))
    ]
    assert times and times[0] == pytest.approx(8.0, abs=0.06)


def test_the_progress_asked_scales_with_the_distance_within_its_bounds():
    w = StallWatch(8.0, 0.05, share=0.25, floor=0.01)
    assert w.asked(1.5) == pytest.approx(0.05)  # far off: the fixed rule
    assert w.asked(0.12) == pytest.approx(0.03)
    assert w.asked(0.02) == pytest.approx(0.01)
    assert StallWatch(8.0, 0.05).asked(0.12) == pytest.approx(0.05)
    with pytest.raises(ValidationError, match="floor"):
        StallWatch(8.0, 0.05, share=0.25, floor=0.1)
    with pytest.raises(ValidationError, match="share"):
        StallWatch(8.0, 0.05, share=0.0)
    with pytest.raises(ValidationError, match="stall_floor"):
        SceneConfig(stall_floor=0.2)


def test_a_stall_watch_needs_a_positive_window_and_finite_measurements():
    with pytest.raises(ValidationError, match="window"):
        StallWatch(0.0, 0.05)
    with pytest.raises(ValidationError, match="finite"):
        StallWatch(8.0, 0.05).stalled(0.0, 0.5, float("nan"), 0.1)
    with pytest.raises(ValidationError, match="stall_time"):
        SceneConfig(stall_time=-1.0)


def test_the_same_stance_is_the_same_side_and_a_near_heading():
    blocked = [(3.1, 1.0)]
    assert same_stance(-3.1, 1.0, blocked)  # across the wrap
    assert not same_stance(-3.1, -1.0, blocked)
    assert not same_stance(0.0, 1.0, blocked)


def _fly(skill, ctx, seconds: float) -> None:
    dt = skill.cfg.dt
    for _ in range(int(seconds / dt)):
        ctx.obs.time += dt
        skill._flight_tick(ctx)


def test_a_flight_held_off_its_stance_flies_to_another_candidate(stance_model):
    """The vehicle does not move (a wall no track holds, caught on its hull): after
    ``stall_time`` the stance is given up and another candidate of the grasp is flown to,
    long before the patience would end the run."""
    skill, ctx = _skill(stance_model, [_track(1, GOAL[:3], 0.0, EXTENT)])
    first, head, side = skill.stance.copy(), float(skill.path.frame[3]), float(skill.path.side)
    _fly(skill, ctx, skill.scene.stall_time + 2.0)
    names = [e[0] for e in ctx.log.events]
    assert "stance blocked" in names
    assert skill.blocked == [(head, side)]
    assert float(np.linalg.norm(skill.stance - first)) > 0.3
    assert not same_stance(float(skill.path.frame[3]), float(skill.path.side), skill.blocked)
    assert skill.flight_t0 > 3.0 + skill.scene.stall_time and skill.s < 0.5  # the new flight starts here


def test_a_flight_that_follows_its_reference_is_never_taken_as_stalled(stance_model):
    """The vehicle moves as asked (a first-order velocity loop): the flight reaches its stance
    without giving it up."""
    skill, ctx = _skill(stance_model, [_track(1, GOAL[:3], 0.0, EXTENT)])
    dt = skill.cfg.dt
    pose, vel = ctx.obs.vehicle_pose.copy(), np.zeros(4)
    for _ in range(int(80.0 / dt)):
        ctx.obs.time += dt
        ctx.obs.vehicle_pose = pose.copy()
        err = skill.stance - np.r_[pose[:3], pose[5]]
        if skill.s >= 1.0 and float(np.linalg.norm(err[:3])) < skill.scene.arrived:
            break
        parts = skill._flight_tick(ctx).split()
        ask = (parts["model"] + parts["tracking"])[:4]
        vel += (ask - vel) * dt / 0.5
        c, s = math.cos(pose[5]), math.sin(pose[5])
        pose[:3] += dt * np.array([c * vel[0] - s * vel[1], s * vel[0] + c * vel[1], vel[2]])
        pose[5] += dt * vel[3]
    assert skill.s >= 1.0 and float(np.linalg.norm(skill.stance[:3] - pose[:3])) < skill.scene.arrived
    assert "stance blocked" not in [e[0] for e in ctx.log.events]


def test_the_arm_is_tucked_in_transit_and_at_its_descent_pose_near_the_stance(stance_model):
    """The tip's set-point in the vehicle frame: no lower than the slew axis far from the stance
    (a top grasp's descent pose hangs below the hull and caught walls), the descent pose itself
    within ``descent_radius`` of it."""
    skill, ctx = _skill(stance_model, [_track(1, GOAL[:3], 0.0, EXTENT)])
    tip = skill.models.tips.tip_offset()
    pose = ctx.obs.vehicle_pose

    def tip_z_asked() -> tuple[float, float]:
        ctx.obs.ee_pose = np.r_[pose[:3], 0.0, 0.0, 0.0]
        split = skill._flight_tick(ctx).split()
        ee = (split["tracking"][4:7] + split["hand_written"][4:7]) / skill.scene.arm_gain
        # the set-point less the vehicle's position: the tip's height offset; and the tuck's share of it
        return float(ee[2]), float(split["hand_written"][6] / skill.scene.arm_gain)

    assert float(np.linalg.norm(pose[:2] - skill.stance[:2])) > 2 * skill.scene.descent_radius
    asked, tucked = tip_z_asked()
    assert asked == pytest.approx(-0.30, abs=1e-6)  # the slew axis' height, not tip[2]
    assert tip[2] < -0.5
    assert tucked == pytest.approx(-0.30 - float(tip[2]), abs=1e-6)  # the rule's lift is hand-written
    skill.s = 1.0
    ctx.obs.vehicle_pose = pose = np.r_[skill.stance[:3], 0.0, 0.0, skill.stance[3]]
    assert tip_z_asked() == pytest.approx((float(tip[2]), 0.0), abs=1e-6)


def _beside_the_goal() -> object:
    """A tall track 0.05 m from the goal's centre: every candidate's arm corridor, which ends
    at the goal's centre, passes within 0.05 m of it."""
    return _track(2, [GOAL[0] + 0.05, GOAL[1], 0.5], 0.0, [0.5, 0.02])


def test_a_replacement_stance_must_be_clear_of_the_tracks(stance_model):
    """The candidates other than the one given up, each with its arm 0.05 m from a track: none
    is taken (the rule before took the freest of them, as clear as the stance given up)."""
    cands = stance_model.candidates("pick-up", "box", "lateral", GOAL, start_pose4=np.array([3.0, 0.5, 0.9, math.pi]))
    wall = _beside_the_goal()
    others = [(np.r_[wall.pos, wall.yaw], wall.extent)]
    here = np.array([3.0, 0.5, 0.9, math.pi])
    seabed = float(GOAL[2] - EXTENT[0] / 2)
    feats = [_stance_features(p, GOAL, seabed, float(EXTENT[0]), others, here, VehicleGeometry()) for p in cands]
    assert len(cands) > 1 and all(0.0 < stance_clearance(f) < LEAST_CLEARANCE for f in feats)
    blocked = [(float(cands[0].frame[3]), float(cands[0].side))]
    assert unblocked_choice(cands, blocked, GOAL, EXTENT, others, here) is None
    assert unblocked_choice(cands, blocked, GOAL, EXTENT, others, here, least=0.0) is not None  # the old rule
    assert unblocked_choice(cands, blocked, GOAL, EXTENT, [], here) is not None  # nothing near: clear
    with pytest.raises(ValidationError, match="least"):
        unblocked_choice(cands, blocked, GOAL, EXTENT, [], here, least=-0.1)


def test_a_stalled_flight_with_no_clear_candidate_keeps_to_its_stance(stance_model):
    """Held off its stance with every other candidate's arm beside a track: the flight keeps its
    stance, which is not counted as given up (a later stall may still find a clear one)."""
    skill, ctx = _skill(stance_model, [_track(1, GOAL[:3], 0.0, EXTENT), _beside_the_goal()])
    first = skill.stance.copy()
    _fly(skill, ctx, skill.scene.stall_time + 2.0)
    events = [e for e in ctx.log.events if e[0] == "stance blocked"]
    assert events and events[0][1]["chosen"] is None
    assert skill.blocked == []
    np.testing.assert_allclose(skill.stance, first)
    assert skill.flight_t0 == pytest.approx(3.0)  # the same flight
