"""Gymnasium environments over the scenario worlds (needs ``cogskills[gym]``).

Importing this module registers three ids in Gymnasium's registry:

* ``cogskills/ValveTurning-v0``: the world of ``scenarios.load("valve_turning")``;
  the action is the body velocity (4) and the tool velocity (4);
* ``cogskills/Pick-v0`` and ``cogskills/Push-v0``: the worlds of
  ``scenarios.load("pick")`` and ``scenarios.load("push")``; the action is the
  tool velocity (4) and the jaw (1);

so ``gymnasium.make("cogskills/ValveTurning-v0")`` works after ``import
scenarios.envs``, and ``gymnasium.make("scenarios.envs:cogskills/Pick-v0")``
works without it.  Keyword arguments of ``make`` go to the world
(``current="high"``, ``valve=2``, ``object="stone"``, ``grasp="lateral"``...).

The environments drive the world through the :class:`cogskills.execution.Robot`
protocol, the way the executor does:

* the **observation** is what the robot senses (:class:`~cogskills.execution.Observation`:
  the navigation estimate, the DVL and gyro, the encoders, the estimated tool pose,
  the F/T sensor, the laser, the newest target detection, the current estimate),
  never the world's truth; a quantity the robot does not have yet (no detection,
  no current estimate) reads zero with its flag at 0;
* the **action** is the executor's set-points scaled to [-1, 1] by its limits
  (:class:`~cogskills.execution.ExecutorConfig`): the body velocity (surge, sway,
  heave, yaw rate) and the tool velocity (vx, vy, vz, roll rate, world frame)
  for the valve; the tool velocity and the jaw (positive closes it) for the pick
  world, whose vehicle is held;
* one **step** is one control tick of the executor (0.1 s for the valve, 0.05 s
  for the pick world);
* the **reward** is 1 on the step the world judges the task accomplished
  (``Scenario.succeeded``), 0 otherwise; the episode **terminates** then, or when
  the world's rules make success impossible (a hull–panel collision); it is
  **truncated** at the world's time limit; ``info`` is the world's
  ``status()``;
* ``reset(seed=s)`` builds the world of ``scenarios.load(name, seed=s)``: the
  layout, the start pose, the current's gusts and every sensor's noise; a reset
  without a seed draws the next world seed from the environment's generator.

:class:`ResidualSkill` wraps an environment so that the executor's learned
skill (read from a skill memory) is the base policy and the agent's action a
residual added to it.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import gymnasium

from ._gym_envs import PickEnv, ScenarioEnv, ValveTurningEnv
from ._residual import ResidualSkill

__all__ = ["ENV_IDS", "PickEnv", "ResidualSkill", "ScenarioEnv", "ValveTurningEnv", "register_envs"]

#: the ids this module registers, with their entry points
ENV_IDS: Mapping[str, str] = {
    "cogskills/ValveTurning-v0": "scenarios.envs:ValveTurningEnv",
    "cogskills/Pick-v0": "scenarios.envs:PickEnv",
    "cogskills/Push-v0": "scenarios.envs:PickEnv",
}
_ENV_KWARGS: Mapping[str, Mapping[str, Any]] = {
    "cogskills/Pick-v0": {"action": "pick-up"},
    "cogskills/Push-v0": {"action": "push", "grasp": "front"},
}


def register_envs() -> None:
    """Register :data:`ENV_IDS` in Gymnasium's registry (done on import; idempotent)."""
    for env_id, entry_point in ENV_IDS.items():
        if env_id in gymnasium.registry:
            continue
        gymnasium.register(
            id=env_id,
            entry_point=entry_point,
            kwargs=dict(_ENV_KWARGS.get(env_id, {})),
            nondeterministic=False,
        )


register_envs()
