"""A learned skill as the base policy of a Gymnasium environment, with a residual policy on top.

Run with ``python examples/residual_skill.py [DB_URL]`` (needs ``cogskills[gym]``; about half a minute).

1. The scripted expert records two valve demonstrations in calm water and the
   trainers fit the skill memory from them (skipped when ``DB_URL`` already
   holds a trained memory).
2. :class:`scenarios.envs.ResidualSkill` wraps ``cogskills/ValveTurning-v0``: at
   every step the executor reads the robot's observation and answers with the
   learned skill's set-points (the base action); the agent's action is a
   residual added to them.
3. One episode with a zero residual (the learned skill alone), then one with a
   residual policy as a residual reinforcement-learning agent starts: a linear
   policy of the flattened observation, its weights at zero, plus seeded
   exploration noise.
"""

from __future__ import annotations

import sys

import gymnasium
import numpy as np

import scenarios.envs  # noqa: F401  (registers the cogskills/... environments)
import trainers
from cogskills.execution import MANIFEST_NAME
from cogskills.memory import SkillMemory
from scenarios.envs import ResidualSkill
from scenarios.expert import record_valve


def trained_memory(url: str) -> SkillMemory:
    """The memory at ``url``, recorded and trained first when it holds no trained skills."""
    memory = SkillMemory(url)
    try:
        memory.load_named(MANIFEST_NAME)
        print("memory: trained skills found, reused")
    except LookupError:
        demos = record_valve(2, current="none", seed=0)
        memory.register(demos)
        report = trainers.train(memory, n_gaussians=8)
        print(f"memory: {len(report.models)} models trained from {len(demos)} scripted demonstrations")
    return memory


class LinearResidual:
    """``W @ observation + noise``: an untrained residual policy (W = 0) exploring around the skill."""

    def __init__(self, observation_space: gymnasium.Space, action_space: gymnasium.Space, noise: float, seed: int):
        self.flat_space = gymnasium.spaces.flatten_space(observation_space)
        self.observation_space = observation_space
        self.weights = np.zeros((action_space.shape[0], self.flat_space.shape[0]), np.float32)
        self.noise = noise
        self.rng = np.random.default_rng(seed)

    def __call__(self, observation: dict) -> np.ndarray:
        x = gymnasium.spaces.flatten(self.observation_space, observation).astype(np.float32)
        explore = self.rng.normal(0.0, self.noise, self.weights.shape[0]).astype(np.float32)
        return self.weights @ x + explore


def episode(env: ResidualSkill, policy, seed: int) -> tuple[bool, float, int, float]:
    """Run one episode; (success, return, steps, attempt seconds)."""
    observation, info = env.reset(seed=seed)
    total, steps = 0.0, 0
    while True:
        observation, reward, terminated, truncated, info = env.step(policy(observation))
        total += float(reward)
        steps += 1
        if terminated or truncated:
            return bool(info["success"]), total, steps, float(info["time"])


def main(url: str = "sqlite:///residual_skills.db", seed: int = 3) -> int:
    memory = trained_memory(url)
    try:
        env = ResidualSkill(gymnasium.make("cogskills/ValveTurning-v0"), memory)
        try:
            zero = np.zeros(env.action_space.shape, np.float32)
            ok, ret, steps, t = episode(env, lambda _obs: zero, seed)
            print(f"learned skill alone: success={ok} return={ret:g} steps={steps} ({t:.1f} s)")
            residual = LinearResidual(env.observation_space, env.action_space, noise=0.05, seed=seed)
            ok, ret, steps, t = episode(env, residual, seed)
            print(f"skill + residual (exploration noise 0.05): success={ok} return={ret:g} steps={steps} ({t:.1f} s)")
        finally:
            env.close()
    finally:
        memory.close()
    return 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:]))
