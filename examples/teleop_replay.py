"""From a person to the memory to an autonomous run, headless.

A recorded teleoperation script (``cogskills teleop pick --record FILE``) is
replayed in the world it was recorded in; its demonstration goes into the
skill memory, the trainers fit the pick skill and the executor runs it in a
world the demonstrations never saw.  Without a script, a seeded simulated
pilot records a few first (a person at the gamepad does the same with
``--input gamepad``).

    python examples/teleop_replay.py [DB_URL] [SCRIPT.jsonl ...]
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import cogskills.tasks  # noqa: F401  (registers the built-in tasks' skills with the executor)
import trainers
from cogskills.execution import Executor, ExecutorConfig
from cogskills.memory import SkillMemory
from missions.teleop import InputRecorder, ScriptedInput, SimulatedOperator, TeleopSession
from scenarios.pick import PickTask


def record_with_a_simulated_pilot(folder: Path, seeds: list[int]) -> list[Path]:
    """Recordings of the stand-in pilot, one pick-up of the box from the top per seed."""
    paths = []
    for seed in seeds:
        path = folder / f"pick_{seed}.jsonl"
        with TeleopSession("pick", seed=seed, object="box", grasp="top", operator="simulated") as s:
            s.run(InputRecorder(SimulatedOperator(seed), path, {**s.header(), "attempt_seed": seed}))
        paths.append(path)
    return paths


def replay(path: Path):
    """The demonstration of one recording, replayed in its own world."""
    script = ScriptedInput.from_file(path)
    world = dict(script.header.get("world", {}))
    seed = int(world.pop("seed", 0))
    with TeleopSession(script.header.get("task", "pick"), seed=seed, **world) as s:
        attempt = s.run(script, seed=int(script.header.get("attempt_seed", seed)))
    print(
        f"{path.name}: {attempt.reason}, success={attempt.success}, {attempt.demonstration.n_samples} samples, "
        f"{attempt.demonstration.duration:.1f} s"
    )
    return attempt.demonstration


def main(argv: list[str]) -> int:
    tmp = Path(tempfile.mkdtemp(prefix="teleop_"))
    url = argv[0] if argv else f"sqlite:///{tmp / 'skills.db'}"
    scripts = [Path(p) for p in argv[1:]] or record_with_a_simulated_pilot(tmp, [3, 4])
    demos = [replay(p) for p in scripts]
    with SkillMemory(url) as memory:
        reg = memory.register(demos)
        print(f"registered {len(reg.new)} new, {len(reg.duplicates)} already stored")
        report = trainers.train(memory)
        print(
            f"trained generation {report.generation}: "
            + ", ".join(sorted(str(r["key"] or r["name"]) for r in report.models))
        )
        with PickTask(77, object="box", grasp="top") as task:
            result = Executor(
                task.robot, memory, action="pick-up", object="box", grasp="top", config=ExecutorConfig(dt=0.05)
            ).run(max_time=60.0)
            print(f"autonomous run in world 77: {result.reason}, success={task.succeeded()}")
            return 0 if task.succeeded() else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
