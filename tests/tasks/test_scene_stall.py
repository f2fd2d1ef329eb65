"""The open-scene flight that stalls short of its stance, and the arm tucked in transit."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cogskills.tasks.scene import SceneConfig, StanceModel
from cogskills.tasks.scene._stall import StallWatch, same_stance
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
