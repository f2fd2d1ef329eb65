"""The valve skill's switches: fitted from demonstrations (closed forms), stored with the skill, used by it."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from cogskills.data import Demonstration
from cogskills.execution import Executor, ExecutorConfig
from cogskills.memory import SkillMemory
from cogskills.tasks.valve import (
    ValveConfig,
    ValveMetrics,
    ValveSwitches,
    fit_contact_force,
    fit_reach_distance,
    fit_switches,
    fit_turn_rate,
    fit_turn_ratio,
)
from cogskills.tasks.valve.state import DOF_NAMES, EE_ROLL
from cogskills.tasks.valve.switches import BAND_Z, CONTACT_QUANTILE, NOISE_Z, contact_event
from cogskills.testing import demo_set
from cogskills.validation import ValidationError
from tests._doubles import ScriptedReachDMP, valve_robot

#: sample time of the synthetic recordings, s (the 0.3 s guard before the contact falls between samples)
DT = 0.08
#: a pre-contact force cycling 0.2 / 0.3 / 0.4 N: median 0.3 N, median absolute deviation 0.1 N
NOISE = (0.2, 0.3, 0.4)
SIGMA0 = 1.4826 * 0.1


def _demo(contact_level: float, *, i_r: int = 20, k: int = 50, n: int = 80, d_cross=(0.22, 0.18), roll_step=0.02):
    """A valve demonstration with a known reach start ``i_r`` and contact event ``k``.

    Approach until ``i_r`` (its last distance ``d_cross[0]``, the reach's first ``d_cross[1]``),
    the roll still until the contact, then rising by ``roll_step`` a sample; the force
    magnitude cycles 0.2 / 0.3 / 0.4 N before the contact and has the median ``contact_level``
    over the contact's first 0.5 s, with the impact's 40 N spike on the first sample.  The
    pre-contact samples (the reach's before 0.3 s ahead of the contact: 20-46) hold each
    noise value 9 times.
    """
    t = np.arange(n) * DT
    x = np.zeros((n, 8))
    x[k:, EE_ROLL] = roll_step * np.arange(n - k)
    dist = np.linspace(0.5, 0.0, n)
    dist[i_r - 1], dist[i_r] = d_cross
    phase = np.array(["approach"] * i_r + ["reach"] * (n - i_r), dtype="<U12")
    f = np.array([NOISE[j % 3] for j in range(n)])
    # the impact's spike, then the contact about its level (the median over the first 0.5 s: 7 samples)
    f[k : k + 7] = contact_level + np.array([40.0, 0.0, -1.0, 1.0, 0.0, -1.0, 1.0])
    f[k + 7 :] = contact_level + 3.0
    wrench = np.zeros((n, 6))
    wrench[:, 0] = -f  # the panel pushes back along the tool
    return Demonstration(
        t,
        x,
        action="valve-turn",
        object="valve",
        grasp="front",
        dof_names=DOF_NAMES,
        angular=(False, False, False, True, False, False, False, True),
        phase=phase,
        features={"distance": dist[:, None], "wrench": wrench},
        meta={"success": True, "regime_level": "none"},
    )


def test_the_contact_event_is_the_turn_onset_not_the_first_manipulation_label():
    d = _demo(5.0)
    assert contact_event(d) == (20, 50)


def test_contact_force_is_the_closed_form_of_the_contact_levels_and_the_noise():
    levels = [2.0, 4.0, 6.0, 8.0]
    demos = [_demo(c) for c in levels]
    force, n = fit_contact_force(demos)
    q = float(np.quantile(levels, CONTACT_QUANTILE))  # 3.5 N
    assert q == pytest.approx(3.5)
    assert n == 4
    assert force == pytest.approx(q - NOISE_Z * SIGMA0, rel=1e-9)  # 3.5 - 3 * 0.148 N
    assert force != pytest.approx(3.0, abs=0.01)  # the teacher's switch is not what comes out


def test_contact_force_never_falls_into_the_free_motion_band():
    """Contacts just above the band: the margin would take the switch into it; the band holds."""
    floor = 0.3 + BAND_Z * SIGMA0
    demos = [_demo(floor + 0.1) for _ in range(3)]
    force, _ = fit_contact_force(demos)
    assert force == pytest.approx(floor, rel=1e-9)


def test_contacts_within_the_noise_give_no_switch():
    quiet = []
    for d in (_demo(0.5) for _ in range(3)):  # no impact either: the force never leaves the free-motion band
        wrench = d.features["wrench"].copy()
        wrench[:, 0] = np.clip(wrench[:, 0], -0.6, 0.0)
        quiet.append(dataclasses.replace(d, features={**d.features, "wrench": wrench}))
    assert fit_contact_force(quiet) is None


def test_demonstrations_without_the_wrench_give_no_contact_force():
    d = _demo(5.0)
    bare = dataclasses.replace(d, features={"distance": d.features["distance"]})
    assert fit_contact_force([bare]) is None


def test_reach_distance_is_the_median_of_the_label_crossings():
    demos = [_demo(5.0, d_cross=(a, b)) for a, b in [(0.21, 0.19), (0.25, 0.19), (0.30, 0.18), (0.32, 0.20)]]
    dist, n = fit_reach_distance(demos)
    assert n == 4
    assert dist == pytest.approx(np.median([0.20, 0.22, 0.24, 0.26]))  # 0.23 m


def test_turn_rate_is_the_demonstrated_roll_rate():
    demos = [_demo(5.0, roll_step=s) for s in (0.01, 0.02, 0.04)]
    rate, n = fit_turn_rate(demos)
    assert (rate, n) == (pytest.approx(0.02 / DT), 3)


def _turned(d: Demonstration, start: float | None, end: float | None, **meta) -> Demonstration:
    """``d`` with the teacher's record of the valve's angles at the contact and at the end."""
    extra = {"engagements": 1, **meta}
    if start is not None:
        extra["valve_angle_at_contact"] = start
    if end is not None:
        extra["max_angle"] = end
    return dataclasses.replace(d, meta={**d.meta, **extra})


def test_turn_ratio_is_the_median_of_the_valve_s_turn_over_the_tool_s_roll():
    # the roll rises 0.02 a sample from the contact (sample 50) to the last (79): 0.58 rad
    rolled = 0.02 * 29
    demos = [_turned(_demo(5.0), 0.0, a) for a in (0.55, 0.56, 0.57)]
    demos.append(_turned(_demo(5.0), 0.1, 0.66))  # a valve already open by 0.1 rad turned 0.56
    ratio, n = fit_turn_ratio(demos)
    assert (ratio, n) == (pytest.approx(0.56 / rolled), 4)
    # a grip that slipped (engaged twice), a failure and a record without the angles are left out
    left_out = [
        _turned(_demo(5.0), 0.0, 0.2, engagements=2),
        _turned(_demo(5.0), 0.0, 0.2, success=False),
        _turned(_demo(5.0), None, 0.2),
        _demo(5.0),
    ]
    assert fit_turn_ratio(left_out) is None
    ratio, n = fit_turn_ratio(demos + left_out)
    assert (ratio, n) == (pytest.approx(0.56 / rolled), 4)


def test_switches_round_trip_through_their_record():
    sw = fit_switches([_turned(_demo(c), 0.0, 0.55) for c in (2.0, 4.0, 6.0, 8.0)])
    assert sw is not None and sw.n_contacts == 4 and sw.n_ratios == 4
    assert ValveSwitches.from_json(sw.to_json()) == sw
    m = ValveMetrics(level="none", fit=None, groups={}, switches=sw)
    assert ValveMetrics.from_json(m.to_json()).switches == sw
    with pytest.raises(ValidationError, match="contact_force"):
        ValveSwitches.from_json({"contact_force": -1.0})
    with pytest.raises(ValidationError, match="turn_ratio"):
        ValveSwitches.from_json({"turn_ratio": 0.0})


def test_a_record_without_switches_warns_and_is_empty(caplog):
    answer = type("A", (), {"metrics": {"level": "none"}, "skill_id": 7})()
    with caplog.at_level("WARNING", logger="cogskills.tasks.valve.metrics"):
        sw = ValveSwitches.of(answer)
    assert sw == ValveSwitches()
    assert "without fitted switches" in caplog.text


# --------------------------------------------------------------------------- stored with the skill
def _with_wrench(d: Demonstration, level: float) -> Demonstration:
    """A synthetic valve demonstration (``demo_set``) with an F/T record of a known contact level."""
    _, k = contact_event(d)
    f = np.array([NOISE[j % 3] for j in range(d.n_samples)])
    f[k:] = level
    wrench = np.zeros((d.n_samples, 6))
    wrench[:, 0] = -f
    return dataclasses.replace(d, features={**d.features, "wrench": wrench})


@pytest.fixture(scope="module")
def fitted_url(tmp_path_factory):
    import trainers

    levels = iter([3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0])
    demos = [_with_wrench(d, next(levels)) if d.action == "valve-turn" else d for d in demo_set(0)]
    url = f"sqlite:///{tmp_path_factory.mktemp('switches') / 'mem.db'}"
    with SkillMemory(url) as m:
        m.register(demos)
        trainers.train(m, n_gaussians=10)
    return url, [d for d in demos if d.action == "valve-turn"]


@pytest.mark.parametrize("kind", ["pdmp", "dmp"])
@pytest.mark.parametrize("phase", ["approach", "reach"])
def test_the_fitted_switches_are_stored_with_every_valve_skill(fitted_url, kind, phase):
    url, valve_demos = fitted_url
    with SkillMemory(url, create=False) as m:
        ans = m.query(("valve-turn", "valve", "front", phase), kind=kind)
    stored = ValveSwitches.of(ans)
    expected = fit_switches(valve_demos)
    assert stored == expected
    q = float(np.quantile([3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0], CONTACT_QUANTILE))  # 4.75 N
    assert q - NOISE_Z * SIGMA0 - 1e-9 <= stored.contact_force < q
    assert stored.reach_distance is not None and 0.15 < stored.reach_distance < 0.25


# --------------------------------------------------------------------------- the skill switches at them
def _run_reach(memory, switches):
    """Run the valve task with the scripted reach whose skill's metrics hold ``switches``."""
    robot = valve_robot()
    ex = Executor(
        robot,
        memory,
        action="valve-turn",
        object="valve",
        grasp="front",
        config=ExecutorConfig(tasks={"valve-turn": ValveConfig(kind_valve="dmp")}),
    )
    real = ex.probe_phase

    def probe(phase, kind, *args, **kwargs):
        ans = real(phase, kind, *args, **kwargs)
        metrics = {**(ans.metrics or {}), "switches": switches}
        if phase == "reach":
            return dataclasses.replace(ans, model=ScriptedReachDMP(lat=(0.0, 0.0)), metrics=metrics)
        return dataclasses.replace(ans, metrics=metrics)

    ex.probe_phase = probe
    res = ex.run()
    arr = res.log.arrays()
    phases = arr["phase"][:, 0]
    force = np.linalg.norm(arr["wrench"][:, :3], axis=1)
    reach = np.flatnonzero(phases == 1)
    last = int(reach[-1])
    assert phases[last + 1] == 2  # the reach handed over to the turn
    return res, force[reach[0] : last], float(force[last])


@pytest.fixture
def memory(fitted_url):
    with SkillMemory(fitted_url[0], create=False) as m:
        yield m


def test_a_skill_with_a_fitted_contact_force_switches_at_it_not_at_the_config(memory):
    fallback = ValveConfig().contact_force
    fitted = 4.3
    res, before, at = _run_reach(memory, {"contact_force": fitted, "reach_distance": 0.21})
    assert at > fitted
    assert np.all(before <= fitted)
    assert before.max() > fallback  # the configured value was passed without a switch
    ev = [e for e in res.log.events if e["event"] == "switches" and e["phase"] == "reach"]
    assert ev and ev[0]["contact_force"] == fitted
    fallback_ev = [e for e in res.log.events if e["event"] == "switch fallback" and e["phase"] == "reach"]
    assert [e["missing"] for e in fallback_ev] == [["turn_rate", "turn_ratio"]]  # the ones this record lacks


def test_a_skill_stored_without_switches_falls_back_to_the_config_and_says_so(memory):
    fallback = ValveConfig().contact_force
    res, before, at = _run_reach(memory, {})
    assert at > fallback and np.all(before <= fallback)
    ev = [e for e in res.log.events if e["event"] == "switch fallback" and e["phase"] == "reach"]
    assert ev and set(ev[0]["missing"]) == {"contact_force", "reach_distance", "turn_rate", "turn_ratio"}


def test_the_fitted_turn_angle_is_the_mission_s(memory):
    """The turn still ends at the mission's angle with the fitted turn rate."""
    res, _, _ = _run_reach(memory, {"contact_force": 4.3, "reach_distance": 0.21, "turn_rate": 0.2})
    assert res.completed, res.reason
    turned = [e for e in res.log.events if e["event"] == "turned"]
    assert turned and turned[0]["angle"] >= ValveConfig().turn_angle
    assert math.isclose(ValveConfig().turn_angle, math.radians(88.0))
