"""What the robot may know: the executor sees the world only through the Robot protocol.

A full valve episode and a full pick episode run against a proxy robot that
lets through the :class:`cogskills.execution.Robot` protocol and its
documented optional capabilities (:meth:`Redetecting.redetect`, and
``Described.robot_description``: the robot's own model, its URDF) and nothing else:
any other attribute the executor or a skill reached for would fail the test.
The packages the robot runs (execution, interpretation) and the trainers
never import the worlds (``scenarios``), checked in a fresh interpreter.
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from cogskills.execution import Executor, ExecutorConfig, Redetecting, Robot
from cogskills.memory import SkillMemory
from cogskills.tasks.valve import ValveConfig

#: the Robot protocol and its documented optional capabilities
PROTOCOL = frozenset(
    {
        "reset",
        "sense",
        "command_vehicle",
        "command_arm",
        "command_end_effector",
        "command_gripper",
        "advance",
        "time",
        "close",
        "redetect",
        "robot_description",
    }
)


class ProtocolOnly:
    """A robot that exposes only :data:`PROTOCOL` of the robot it wraps; records what was used."""

    def __init__(self, inner: object) -> None:
        object.__setattr__(self, "_inner", inner)
        object.__setattr__(self, "used", set())
        object.__setattr__(self, "refused", [])

    def __getattribute__(self, name: str):
        if name.startswith("__") or name in ("_inner", "used", "refused"):
            return object.__getattribute__(self, name)
        if name not in PROTOCOL:
            object.__getattribute__(self, "refused").append(name)
            raise AttributeError(f"{name!r} is not part of the Robot protocol")
        object.__getattribute__(self, "used").add(name)
        return getattr(object.__getattribute__(self, "_inner"), name)

    def __setattr__(self, name: str, value: object) -> None:
        object.__getattribute__(self, "refused").append(f"set {name}")
        raise AttributeError(f"setting {name!r} on the robot is not part of the Robot protocol")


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


def test_a_valve_episode_runs_on_the_robot_protocol_alone(sim_memory):
    from scenarios.estimator import begin_valve_attempt
    from scenarios.valve import ValveTurning

    with ValveTurning(52, current="none", valve=1) as world:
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
