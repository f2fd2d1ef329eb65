"""What the robot may know: the executor sees the world only through the Robot protocol.

Attribute access: a full valve episode and a full pick episode (the context
given, and the campaigns' own episodes with the context inferred and the
campaign's run log header) run against a proxy robot that lets through the
:class:`cogskills.execution.Robot` protocol and its documented optional
capabilities (:meth:`Redetecting.redetect`, and ``Described.robot_description``:
the robot's own model, its URDF) and nothing else: any other attribute the
executor or a skill reached for would fail the test.  The packages the robot
runs (execution, interpretation) and the trainers never import the worlds
(``scenarios``), checked in a fresh interpreter.

Values: a campaign episode's stream of observations is recorded and replayed
to a fresh executor through a robot that only gives those observations back;
its commands must be the same tick for tick.  Counterfactuals then change what
the robot cannot sense (the distractors' true poses, the other valves'
friction, a random stream that draws nothing, the spec's labels: the true
object, grasp, level, valve and world seed) and the commands must not move; a
deliberately leaking skill (reading the labels from the run log header, the
truth a robot slips into its observations, or the world's true valve angle) shows
the comparison catches a leak.  The valve episode runs to its end (approach, reach
and turn) on a skill learned from the valve world's demonstrations.
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from cogskills.execution import Executor, ExecutorConfig, Redetecting, Robot
from cogskills.memory import SkillMemory
from cogskills.tasks.valve import ValveConfig
from tests._robot_proxy import PROTOCOL, ProtocolOnly

from ._replay import Recorder, Replay, Tape, first_difference, first_differing_tick


@pytest.fixture(scope="module")
def sim_memory(tmp_path_factory):
    """A memory trained on a few scripted demonstrations of the worlds (calm valve, box top pick)."""
    import trainers
    from scenarios.expert import record_valve
    from scenarios.expert_pick import record_pick

    url = f"sqlite:///{tmp_path_factory.mktemp('flow') / 'flow.db'}"
    demos = record_valve(2, current="none", seed=40, valve=1)
    demos += record_pick("box", "top", 2, seed=41)
    with SkillMemory(url) as m:
        m.register(demos)
        trainers.train(m)
    return url


def _check(proxy: ProtocolOnly, res) -> None:
    assert proxy.refused == [], f"the executor reached past the Robot protocol: {proxy.refused}"
    assert {"sense", "advance", "command_vehicle", "command_end_effector"} <= proxy.used
    assert proxy.used <= PROTOCOL
    assert res.answers, "the memory was probed"
    assert res.phase_times["approach"] > 0


def test_the_proxy_refuses_what_the_protocol_does_not_have():
    class Inner:
        time = 0.0
        secret = 1

    p = ProtocolOnly(Inner())
    assert p.time == 0.0
    with pytest.raises(AttributeError):
        _ = p.secret
    assert p.refused == ["secret"]


@pytest.mark.parametrize("engine", ["pybullet", "mujoco"])
def test_a_valve_episode_runs_on_the_robot_protocol_alone(sim_memory, engine):
    import scenarios
    from scenarios.estimator import begin_valve_attempt

    if engine == "mujoco":
        pytest.importorskip("mujoco")
    with scenarios.load("valve_turning", seed=52, engine=engine, current="none", valve=1) as world:
        begin_valve_attempt(world, 52)  # the world publishes the robot's current estimate
        proxy = ProtocolOnly(world.robot)
        assert isinstance(proxy, Robot) and isinstance(proxy, Redetecting)
        with SkillMemory(sim_memory, create=False) as m:
            res = Executor(
                proxy,
                m,
                action="valve-turn",
                object="valve",
                grasp="front",
                config=ExecutorConfig(tasks={"valve-turn": ValveConfig(kind_valve="pdmp")}),
            ).run(max_time=world.time_limit)
        _check(proxy, res)
        assert res.phase_times["reach"] > 0, res.reason


def test_a_pick_episode_runs_on_the_robot_protocol_alone(sim_memory):
    from scenarios.pick import PickTask

    with PickTask(53, object="box", grasp="top") as task:
        proxy = ProtocolOnly(task.robot)
        with SkillMemory(sim_memory, create=False) as m:
            res = Executor(proxy, m, action="pick-up", object="box", grasp="top", config=ExecutorConfig(dt=0.05)).run(
                max_time=task.time_limit
            )
        _check(proxy, res)
        assert [a["key"][3] for a in res.answers] == ["approach", "reach", "manipulation"], res.reason
        # the grasp point came from the skill (learned in the object's frame), not from the world
        gp = [e for e in res.log.events if e["event"] == "grasp point"]
        assert gp and all(e["learned"] for e in gp)


def test_what_the_robot_runs_never_imports_the_worlds():
    """In a fresh interpreter: importing the executor, the interpretation and the trainers
    (with their fitting code) loads no module of ``scenarios``."""
    code = (
        "import sys, json\n"
        "import cogskills.execution, cogskills.interpretation, trainers, trainers._fit\n"
        "trainers.train\n"
        "print(json.dumps(sorted(m for m in sys.modules if m == 'scenarios' or m.startswith('scenarios.'))))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, check=True)
    assert json.loads(out.stdout.strip().splitlines()[-1]) == []


# --------------------------------------------------------------------------- campaign episodes
#: a development world of each task (the campaign's own spec, its world seed in the development range)
PICK_WORLD, VALVE_WORLD = 53, 52


def _pick_spec() -> dict:
    from missions.campaigns import pick_specs

    (spec,) = pick_specs([7], cells=[("pick-up", "box", "top")], attempts=1)
    return {**spec, "world_seed": PICK_WORLD}


def _valve_spec() -> dict:
    from missions.campaigns import valve_specs

    (spec,) = valve_specs([7], strategies=("pdmp",), valves=(1,), turns=1, levels=("none",))
    return {**spec, "world_seed": VALVE_WORLD}


def _episode(spec: dict, url: str, perturb=None, leak=None, log_dir=None) -> tuple[dict, Tape, ProtocolOnly]:
    """Run the campaign's episode with a recorder (under the protocol-only proxy) between
    the executor and the robot view; ``leak`` wraps the view before the recorder."""
    from missions.campaigns import run_episode

    seen: list = []

    def watch(view):
        rec = Recorder(view if leak is None else leak(view))
        seen.append((ProtocolOnly(rec), rec))
        return seen[-1][0]

    res = run_episode(spec, url, log_dir=None if log_dir is None else str(log_dir), watch=watch, perturb=perturb)
    assert not res.get("error"), res["reason"]
    ((proxy, rec),) = seen
    return res, rec.tape, proxy


def _replayed(spec: dict, tape: Tape, url: str, time_limit: float, leaking: bool = False) -> Tape | str:
    """The commands a fresh campaign executor for ``spec`` sends when it is given ``tape``'s
    answers (or what stopped it: it asked for what the tape does not hold)."""
    from missions.campaigns import episode_executor

    robot = Replay(tape)
    with SkillMemory(url, create=False, readonly=True) as m:
        ex = episode_executor(spec, robot, m)
        if leaking:
            _leak_the_header(ex)
        try:
            ex.run(max_time=time_limit)
        except AssertionError as exc:
            return str(exc)
    assert robot.exhausted, "the replayed executor stopped before the recorded one"
    return robot.tape


def _bias(skill, read) -> None:
    """Make ``skill`` leak: its end-effector command moves with ``read(ctx)`` (when not None)."""
    inner = skill.command

    def command(phase, ctx, tp):
        cmd = inner(phase, ctx, tp)
        v = read(ctx)
        if v is not None and cmd.ee is not None:
            cmd.ee = np.asarray(cmd.ee, float) + 1e-3 * float(v)
        if v is not None and cmd.vehicle is not None:
            cmd.vehicle = np.asarray(cmd.vehicle, float) + 1e-3 * float(v)
        return cmd

    skill.command = command


#: the labels of the world's truth a leaking skill looks for in the run log header
LABELS = ("object", "grasp", "level", "valve", "world_seed")


def _leak_the_header(ex) -> None:
    """A skill that reads the true labels (object, grasp, level, valve, world seed) from the
    run log header, when they are there."""

    def read(ctx):
        found = [ctx.log.meta.get(k) for k in LABELS]
        return None if all(v is None for v in found) else sum(map(ord, json.dumps(found))) % 97 + 1

    _bias(ex.skill, read)


def _relabelled(spec: dict) -> dict:
    """``spec`` with every label of the world's truth changed (the world itself is not rebuilt)."""
    if spec["task"] == "valve":
        return {**spec, "level": "high", "valve": 3, "world_seed": spec["world_seed"] + 1, "seed": 8, "turn": 2}
    return {
        **spec,
        "object": "vessel",
        "grasp": "lateral",
        "world_seed": spec["world_seed"] + 1,
        "seed": 8,
        "attempt": 2,
        "fallback_cell": True,
    }


@pytest.fixture(scope="module")
def pick_run(sim_memory, tmp_path_factory):
    logs = tmp_path_factory.mktemp("pick-logs")
    return (*_episode(_pick_spec(), sim_memory, log_dir=logs), logs)


@pytest.fixture(scope="module")
def valve_run(sim_memory, tmp_path_factory):
    """The campaign's valve attempt on the skill learned from the valve world's own demonstrations:
    it approaches, reaches, turns the valve and ends (a skill from other worlds' demonstrations
    loses the target in the approach, and a replay of it would stop there)."""
    logs = tmp_path_factory.mktemp("valve-logs")
    return (*_episode(_valve_spec(), sim_memory, log_dir=logs), logs)


def _check_campaign(spec: dict, res: dict, proxy: ProtocolOnly, logs) -> None:
    """The protocol alone was used, and the run log header holds what the robot may know only."""
    from cogskills.execution import RunLog
    from missions.campaigns import ROBOT_KNOWS, episode_stem

    assert proxy.refused == [], f"the executor reached past the Robot protocol: {proxy.refused}"
    assert {"sense", "advance", "command_vehicle", "command_end_effector"} <= proxy.used <= PROTOCOL
    assert res["answers"] and res["phase_times"]["approach"] > 0, res["reason"]
    meta = RunLog.load(logs / episode_stem(spec)).meta
    truth = set(spec) - set(ROBOT_KNOWS)
    assert truth >= {"world_seed", "seed"}
    # the header's object and grasp are the executor's own: none given
    assert truth & set(meta) <= {"object", "grasp"}, f"the header holds {truth & set(meta)}"
    assert meta["object"] is None and meta["grasp"] is None and meta["context"] == "inferred"
    assert all(res[k] == spec[k] for k in truth), "the result holds the spec"


def test_a_campaign_pick_runs_on_the_protocol_with_what_the_robot_may_know(pick_run):
    res, _, proxy, logs = pick_run
    _check_campaign(_pick_spec(), res, proxy, logs)
    assert res["inferred"]["object"] == "box" and res["completed"], res["reason"]


def test_a_campaign_valve_attempt_runs_on_the_protocol_with_what_the_robot_may_know(valve_run):
    res, _, proxy, logs = valve_run
    _check_campaign(_valve_spec(), res, proxy, logs)
    assert res["inferred"]["object"] == "valve", res["reason"]


def test_the_world_s_scene_is_kept_beside_the_run_log_not_in_it(valve_run, tmp_path):
    """The scene the export draws is the world's record, saved beside the robot's log: the log holds
    none of it, and the valve the robot turned is the one whose moves the scene recorded."""
    from cogskills.execution import RunLog
    from cogskills.reports import export_run
    from missions.campaigns import episode_stem
    from scenarios.scene_record import scene_path

    res, _, _, logs = valve_run
    stem = logs / episode_stem(_valve_spec())
    scene = json.loads(scene_path(stem).read_text())
    log = RunLog.load(stem)
    assert not {"scene", "shapes", "links", "moves"} & set(log.meta) and "panel" not in json.dumps(log.meta)
    names = {(s["body"], s["link"]): s["name"] for s in scene["shapes"]}
    moved = {names[(m["body"], m["link"])] for mv in scene["moves"] for m in mv["links"]}
    assert moved == {f"valve{_valve_spec()['valve']}"}, moved  # the turned valve alone (the panel is fixed)
    assert 0 < scene["moves"][0]["t"] <= float(log.arrays()["t"][-1, 0])
    out = export_run(stem, tmp_path / "run.mcap", "mcap")
    assert out.messages["/cogskills/scene"] == 1 + len(scene["moves"])


@pytest.mark.parametrize("task", ["pick", "valve"])
def test_a_replayed_observation_stream_gives_the_same_commands_tick_for_tick(task, request, sim_memory):
    res, tape, _, _ = request.getfixturevalue(f"{task}_run")
    spec, url = (_pick_spec(), sim_memory) if task == "pick" else (_valve_spec(), sim_memory)
    assert len(tape.commands) > 100 and len(tape.observations) > 50
    # the recorded episode ran every phase to its end: the replay covers the reach and the turn
    assert all(res["phase_times"][p] > 0 for p in ("approach", "reach", "manipulation")), res["phase_times"]
    assert res["completed"] and res["success"], res["reason"]
    replay = _replayed(spec, tape, url, res["time_limit"])
    assert isinstance(replay, Tape), replay
    assert first_difference(tape, replay) is None
    # the labels of the world's truth changed: the same observations, the same commands
    relabelled = _replayed(_relabelled(spec), tape, url, res["time_limit"])
    assert isinstance(relabelled, Tape) and first_difference(tape, relabelled) is None


@pytest.mark.parametrize("task", ["pick", "valve"])
def test_a_skill_reading_the_labels_from_the_header_is_caught(task, request, sim_memory, monkeypatch):
    """The negative control of the relabelling: the campaigns' old header (the whole spec) and a
    skill that reads it make the commands move with the labels; the header of what the robot
    may know leaves the same skill nothing to read."""
    from missions.campaigns import _episodes

    res, tape, _, _ = request.getfixturevalue(f"{task}_run")
    spec, url = (_pick_spec(), sim_memory) if task == "pick" else (_valve_spec(), sim_memory)
    honest = _replayed(_relabelled(spec), tape, url, res["time_limit"], leaking=True)
    assert isinstance(honest, Tape) and first_difference(tape, honest) is None
    monkeypatch.setattr(_episodes, "robot_meta", dict)  # the header as the whole spec
    # the executor itself reads nothing of the header: the same commands, whatever it says
    ignored = _replayed(_relabelled(spec), tape, url, res["time_limit"])
    assert isinstance(ignored, Tape) and first_difference(tape, ignored) is None
    a = _replayed(spec, tape, url, res["time_limit"], leaking=True)
    b = _replayed(_relabelled(spec), tape, url, res["time_limit"], leaking=True)
    assert isinstance(a, Tape) and isinstance(b, Tape), (a, b)
    assert first_difference(a, b) is not None, "a skill reading the labels from the header went unseen"


def _move_distractors(task) -> None:
    """Move and turn the two distractors on the seabed (still aside of the arm and the laser)."""
    import pybullet as pb

    for k, (name, body) in enumerate(sorted(task.world.body_ids.items())):
        if name == task.object:
            continue
        pos, _ = pb.getBasePositionAndOrientation(body, physicsClientId=task.world.client)
        moved = [pos[0] - 0.08, pos[1] + (0.1 if pos[1] > 0 else -0.1), pos[2]]
        turned = pb.getQuaternionFromEuler([0.0, 0.0, 1.0 + k])
        pb.resetBasePositionAndOrientation(body, moved, turned, physicsClientId=task.world.client)


def test_the_distractors_true_poses_do_not_move_the_pick_commands(pick_run, sim_memory):
    res, tape, _, _ = pick_run
    res2, moved, _ = _episode(_pick_spec(), sim_memory, perturb=_move_distractors)
    assert first_difference(tape, moved, "observations") is None, "the robot senses the distractors"
    assert first_difference(tape, moved) is None
    assert res2["success"] == res["success"]


def _unsensed_valve_changes(world) -> None:
    """The other valves' friction (the robot never turns them) and a reseeded gust stream
    of the calm current (its gusts are zero: it draws nothing that reaches the world)."""
    from scenarios.valve import _VELOCITY_CONTROL

    for i, j in enumerate(world.valve_joints):
        if i != world.valve:
            world.pb.setJointMotorControl2(
                world.panel, j, _VELOCITY_CONTROL, targetVelocity=0.0, force=world.pb.motor_force(9.0)
            )
    assert world.robot.current.sigma == 0.0, "the calm world's gusts are zero"
    world.robot.current.reset(seed=12345)


def test_what_the_valve_robot_cannot_sense_does_not_move_its_commands(valve_run, sim_memory):
    _, tape, _, _ = valve_run
    _, changed, _ = _episode(_valve_spec(), sim_memory, perturb=_unsensed_valve_changes)
    assert first_difference(tape, changed, "observations") is None
    assert first_difference(tape, changed) is None


def test_a_skill_reading_the_true_valve_angle_is_caught_by_the_replay(valve_run, sim_memory, monkeypatch):
    """The negative control of the valve replay: a skill that reads the world's true valve angle
    (past the robot, from the world itself) sends, replayed on the same observations, other
    commands once the valve turns; the approach and the reach, where the angle does not move,
    replay the same (so a replay that stopped before the turn would miss the leak)."""
    import missions.campaigns as campaigns
    from missions.campaigns import _episodes
    from scenarios.valve import ValveTurning

    _, honest, _, _ = valve_run
    real = _episodes.episode_executor
    worlds: list = []  # the world the leaking skill reads: the episode's, then a replay's stand-in
    turned: list[float] = []  # the times of the observations at which it read a turned valve

    def read(ctx):
        angle = worlds[-1].valve_angle()
        if angle != 0.0:
            turned.append(float(ctx.obs.time))
        return angle

    def leaking(spec, robot, memory, **kw):
        ex = real(spec, robot, memory, **kw)
        _bias(ex.skill, read)
        return ex

    monkeypatch.setattr(_episodes, "episode_executor", leaking)
    monkeypatch.setattr(campaigns, "episode_executor", leaking)
    res, tape, _ = _episode(_valve_spec(), sim_memory, perturb=worlds.append)
    assert res["success"], res["reason"]  # the leak's bias is small: the valve is turned all the same
    tick = first_differing_tick(honest, tape)
    assert tick is not None and turned, "the skill's reading of the true angle did not move its commands"
    # the valve stands still through the approach and the reach: the commands moved in the turn only
    assert tape.observations[tick - 1].time >= turned[0] and tick > len(tape.observations) // 2, tick
    with ValveTurning(VALVE_WORLD, current="none", valve=1) as still:  # a world that does not turn
        worlds.append(still)
        replay = _replayed(_valve_spec(), tape, sim_memory, res["time_limit"])
    assert not isinstance(replay, Tape) or first_difference(tape, replay) is not None, (
        "a skill reading the world's true valve angle went unseen by the replay"
    )


class _Slipping:
    """A robot that slips the world's truth ``truth()`` into its observations' extras."""

    def __init__(self, inner, truth) -> None:
        self._inner, self._truth = inner, truth

    def _slip(self, obs):
        from dataclasses import replace

        return replace(obs, extras={**obs.extras, "truth": self._truth()})

    def reset(self, seed=None):
        return self._slip(self._inner.reset(seed))

    def sense(self):
        return self._slip(self._inner.sense())

    def advance(self, duration):
        return self._slip(self._inner.advance(duration))

    def __getattr__(self, name):
        return getattr(self._inner, name)


def test_a_leak_of_the_distractors_poses_is_caught_and_the_view_closes_it(pick_run, sim_memory, monkeypatch):
    """The negative control of the distractor counterfactual: a robot that slips a distractor's
    true position into its observations, and a skill that reads it, move the commands with
    it; the same robot under the campaigns' robot view leaves the skill nothing to read."""
    from missions.campaigns import _episodes

    _, tape, _, _ = pick_run
    real = _episodes.episode_executor

    def leaking(spec, robot, memory, **kw):
        ex = real(spec, robot, memory, **kw)
        _bias(ex.skill, lambda ctx: ctx.obs.extras.get("truth"))
        return ex

    monkeypatch.setattr(_episodes, "episode_executor", leaking)
    worlds: list = []

    def distractor_x() -> float:
        w = worlds[-1].world
        return float(w.position(next(n for n in w.body_ids if n != w.target))[0])

    def keep(task, move=False):
        worlds.append(task)
        if move:
            _move_distractors(task)

    def slip_under_the_view(task):
        keep(task, move=True)
        task.robot = _Slipping(task.robot, distractor_x)

    _, closed, _ = _episode(_pick_spec(), sim_memory, perturb=slip_under_the_view)
    assert first_difference(tape, closed) is None, "the robot view lets the observations' extras through"

    def over(view):
        return _Slipping(view, distractor_x)

    _, leak_a, _ = _episode(_pick_spec(), sim_memory, perturb=keep, leak=over)
    _, leak_b, _ = _episode(_pick_spec(), sim_memory, perturb=lambda t: keep(t, move=True), leak=over)
    assert first_difference(leak_a, leak_b) is not None, "a leak of the distractors' poses went unseen"
