"""Person -> memory -> autonomous run: replayed teleoperation recordings train a skill the executor runs."""

from __future__ import annotations

import numpy as np

import trainers
from cogskills.execution import Executor, ExecutorConfig
from cogskills.memory import SkillMemory
from missions.teleop import InputRecorder, ScriptedInput, SimulatedOperator, TeleopSession
from scenarios.pick import PickTask

#: (world seed, operator style): three pilots of different pace and steadiness, and one slow,
#: hesitant pilot who takes a roundabout way (the outlier: about twice as long)
PILOTS = [
    (21, {}),
    (22, {"speed": 1.2, "tremor": 0.04}),
    (23, {"speed": 0.9, "delay": 0.3}),
    (24, {"speed": 0.5, "pauses": 3, "detour": 0.12, "tremor": 0.05}),
]
CELL = {"object": "box", "grasp": "top"}


def test_replayed_teleop_recordings_train_a_pick_skill_the_executor_runs(tmp_path):
    scripts = []
    for seed, style in PILOTS:
        path = tmp_path / f"pilot_{seed}.jsonl"
        with TeleopSession("pick", seed=seed, operator=f"pilot{seed}", **CELL) as s:
            s.run(InputRecorder(SimulatedOperator(seed, **style), path, {**s.header(), "attempt_seed": seed}))
        scripts.append((seed, path))
    demos = []
    for seed, path in scripts:  # the memory is filled from the replays, headless
        with TeleopSession("pick", seed=seed, **CELL) as s:
            attempt = s.run(ScriptedInput.from_file(path))
        assert attempt.success, (seed, attempt.status)
        demos.append(attempt.demonstration)
    durations = np.array([d.duration for d in demos])
    assert durations[-1] > 1.6 * np.median(durations[:-1]), durations  # differently timed
    url = f"sqlite:///{tmp_path / 'skills.db'}"
    with SkillMemory(url) as m:
        assert len(m.register(demos).new) == len(PILOTS)
        report = trainers.train(m)
    leaves = {r["key"]: r for r in report.models if r["kind"] == "gmm"}
    assert set(leaves) == {f"pick-up/box/top/{p}" for p in ("approach", "reach", "manipulation")}
    for leaf in leaves.values():
        assert leaf["metrics"]["n_demos"] == len(PILOTS)  # the outlier is used, not dropped
    with SkillMemory(url, create=False) as m, PickTask(77, action="pick-up", **CELL) as task:
        ex = Executor(task.robot, m, action="pick-up", grasp="top", object="box", config=ExecutorConfig(dt=0.05))
        res = ex.run(max_time=60.0)
        assert res.completed, res.reason
        assert task.succeeded(), task.status()


#: valve pilots in calm water (attempt seeds of one session); the last one slow, hesitant, roundabout
#: (its seed one whose attempt loses the grip once, as measured: 45.2 s and two engagements)
VALVE_PILOTS = [(40, {}), (41, {"speed": 1.2}), (52, {"speed": 0.7, "pauses": 2, "detour": 0.3})]


def test_replayed_teleop_recordings_train_a_valve_skill_the_executor_runs(tmp_path):
    import scenarios
    from scenarios.estimator import begin_valve_attempt

    scripts = []
    with TeleopSession("valve", seed=40, valve=1) as s:
        for seed, style in VALVE_PILOTS:
            path = tmp_path / f"valve_{seed}.jsonl"
            s.run(
                InputRecorder(SimulatedOperator(seed, **style), path, {**s.header(), "attempt_seed": seed}), seed=seed
            )
            scripts.append(path)
    with TeleopSession("valve", seed=40, valve=1) as s:
        attempts = [
            s.run(ScriptedInput.from_file(p), seed=ScriptedInput.from_file(p).header["attempt_seed"]) for p in scripts
        ]
    assert all(a.success for a in attempts), [a.status for a in attempts]
    demos = [a.demonstration for a in attempts]
    durations = np.array([d.duration for d in demos])
    assert durations[-1] > 1.6 * np.median(durations[:-1]), durations
    assert attempts[-1].status["engagements"] >= 2  # the outlier lost its grip once and tried again
    url = f"sqlite:///{tmp_path / 'skills.db'}"
    with SkillMemory(url) as m:
        m.register(demos)
        report = trainers.train(m)
    kinds = {(r["kind"], r["key"]) for r in report.models}
    assert {("pdmp", "valve-turn/valve/front/approach"), ("pdmp", "valve-turn/valve/front/reach")} <= kinds
    world = scenarios.load("valve_turning", seed=90, current="none", valve=1)
    try:
        begin_valve_attempt(world, 90)
        with SkillMemory(url, create=False) as m:
            res = Executor(world.robot, m, action="valve-turn", object="valve", grasp="front").run(
                max_time=world.time_limit
            )
        assert res.completed, res.reason
        assert world.succeeded(), world.status()
    finally:
        world.close()
