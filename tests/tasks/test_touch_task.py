"""A new task is one package and one registry line: touch the marker, end to end on a kinematic robot."""

from __future__ import annotations

import numpy as np
import pytest

from cogskills import tasks
from cogskills.data import Demonstration
from cogskills.execution import Executor, ExecutorConfig, skill_for
from cogskills.memory import SkillMemory
from cogskills.testing import KinematicRobot
from tests.tasks import _touch
from tests.tasks._touch.state import DOF_NAMES

MARKER = (0.3, 0.1, -0.2)


@pytest.fixture
def touch_task():
    before = tasks.get("push")
    tasks.register(_touch.TASK, replace=True)  # the one registry line
    yield _touch.TASK
    tasks.register(before, replace=True)


def _demos(n: int = 6) -> list[Demonstration]:
    rng = np.random.default_rng(0)
    out = []
    for _ in range(n):
        start = np.array([-0.3, -0.1, 0.2]) + rng.normal(0.0, 0.02, 3)
        t = np.linspace(0.0, 3.0, 61)
        s = t / t[-1]
        b = 10 * s**3 - 15 * s**4 + 6 * s**5
        x = start[None, :] * (1.0 - b)[:, None]
        out.append(
            Demonstration(
                t,
                x,
                action="push",
                object="box",
                grasp="front",
                dof_names=DOF_NAMES,
                phase=np.full(t.size, "reach"),
                source="touch",
            )
        )
    return out


def test_the_registry_gives_the_touch_task_for_its_action(touch_task):
    assert tasks.get("push") is touch_task
    assert isinstance(skill_for("push", ExecutorConfig()), _touch.TouchSkill)


def test_after_the_test_push_is_the_pick_task_again():
    assert tasks.get("push").name == "pick" and tasks.get("pick-up") is tasks.get("push")


def test_the_robot_touches_the_marker(touch_task, tmp_path):
    demos = _demos()
    with SkillMemory(f"sqlite:///{tmp_path / 'm.db'}") as m:
        m.register(demos)
        ids = list(m.demonstration_ids())
        skipped: list[str] = []
        for _, job in tasks.get("push").fit_jobs(demos, ids, random_state=0, skipped=skipped):
            for fm in job():
                m.store(fm.model, fm.key, fitted_from=fm.fitted_from, metrics=fm.metrics)
        robot = KinematicRobot(target=MARKER, vehicle=(-0.5, 0.0, 0.0, 0.0))
        res = Executor(
            robot, m, action="push", object="box", grasp="front", config=ExecutorConfig(use_network=False)
        ).run()
    assert res.completed, res.reason
    (touched,) = [e for e in res.log.events if e["event"] == "touched"]
    assert touched["gap"] < _touch.TouchConfig().tolerance
    tip = res.log.arrays()["ee_pose"][-1, :3]
    assert np.linalg.norm(tip - np.asarray(MARKER)) < 0.015
