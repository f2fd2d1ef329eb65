"""The robot's own streams scored against the teacher's labels of the same ticks (a recorded dev-seed episode)."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("pybullet")

from cogskills.execution import RunLog
from cogskills.labels import PHASES
from cogskills.memory import SkillMemory
from cogskills.reports import ROBOT_STREAM_EVENTS, robot_stream_precision
from missions.campaigns import episode_stem, pick_specs, run_episode


@pytest.fixture(scope="module")
def pick_episode(tmp_path_factory):
    """A memory trained on two box / top picks (development seeds) and one inferred-context episode."""
    import trainers
    from scenarios.expert_pick import record_pick

    tmp = tmp_path_factory.mktemp("robot-stream")
    url = f"sqlite:///{tmp / 'm.db'}"
    with SkillMemory(url) as m:
        m.register(record_pick("box", "top", 2, seed=41))
        trainers.train(m)
    (spec,) = pick_specs([7], cells=[("pick-up", "box", "top")], attempts=1)
    res = run_episode(spec, url, str(tmp / "logs"))
    return spec, res, RunLog.load(tmp / "logs" / episode_stem(spec))


def test_robot_stream_counts_match_a_brute_count_of_the_log(pick_episode):
    spec, res, log = pick_episode
    assert not res.get("error"), res.get("error")
    rs = res["robot_stream"]
    assert rs["family"] == "pick-up" and rs["truth"]["object"] == "box" and rs["truth"]["grasp"] == "top"
    est = log.arrays()["phase_filtered"][:, 0]
    lab = res["teacher_phase"]
    assert len(lab) == len(est) == len(log)
    # the teacher's pick rule: monotone, from the approach
    order = [PHASES.values.index(p) for p in lab]
    assert order[0] == 0 and all(b >= a for a, b in zip(order, order[1:]))
    right = sum(1 for e, p in zip(est, lab) if np.isfinite(e) and PHASES.values[int(e)] == p)
    assert rs["counts"]["phase"] == [right, len(est)]
    # measured 219 / 314 = 0.70 on this world: the robot's filtered phase holds the approach
    # longer than the teacher's distance rule and enters the manipulation later
    assert right / len(est) >= 0.6
    obj = [
        max(ev["posterior"]["object"], key=ev["posterior"]["object"].get) == "box"
        for ev in log.events
        if ev["event"] in ROBOT_STREAM_EVENTS and "object" in (ev.get("posterior") or {})
    ]
    assert obj and rs["counts"]["object"] == [sum(obj), len(obj)]
    fam = robot_stream_precision([res])["pick-up"]
    assert fam["precision"]["phase"] == pytest.approx(right / len(est))
    assert fam["left_out"] == sorted(v for v in ("grasp", "object", "regime") if v in rs["counts"])
