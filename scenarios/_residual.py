"""The executor's learned skill as the base policy of an environment, the agent's action a residual.

:class:`ResidualSkill` runs the :class:`cogskills.execution.Executor` on its own
thread, in lockstep with the environment's, through :class:`_HandOffRobot`;
exported by :mod:`scenarios.envs`.
"""

from __future__ import annotations

import math
import queue
import threading
from typing import Any, SupportsFloat, cast

import gymnasium
import numpy as np
from numpy.typing import NDArray

import cogskills.tasks  # noqa: F401  (registers the built-in tasks' skills with the executor)
from cogskills.execution import Executor, Observation, RunResult
from cogskills.validation import ValidationError

from ._gym_envs import PickEnv, ScenarioEnv

__all__ = ["ResidualSkill"]


class _Stop(Exception):
    """Raised inside the executor's thread to end its run (the episode ended first)."""


class _HandOffRobot:
    """The :class:`~cogskills.execution.Robot` the executor drives inside :class:`ResidualSkill`.

    It runs on the executor's thread, in lockstep with the environment's:
    set-points are kept, and each ``advance`` hands them to the environment and
    waits for the observation of the step the environment took with them.
    Only one of the two threads runs at any time.
    """

    def __init__(self, robot: Any, first: Observation) -> None:
        self._robot = robot
        self._obs = first
        self.vehicle: NDArray[np.float64] | None = None
        self.ee: NDArray[np.float64] | None = None
        self.gripper: bool | None = None
        self.inbox: queue.Queue[Observation | None] = queue.Queue(maxsize=1)
        self.outbox: queue.Queue[tuple[str, Any]] = queue.Queue(maxsize=1)

    # the Robot protocol
    def reset(self, seed: int | None = None) -> Observation:
        return self._obs

    def sense(self) -> Observation:
        return self._obs

    def command_vehicle(self, velocity: NDArray[np.float64]) -> None:
        self.vehicle = np.array(velocity, dtype=float)

    def command_arm(self, velocity: NDArray[np.float64]) -> None:
        raise ValidationError("ResidualSkill takes end-effector set-points only, not joint velocities")

    def command_end_effector(self, velocity: NDArray[np.float64]) -> None:
        self.ee = np.array(velocity, dtype=float)

    def command_gripper(self, closed: bool) -> None:
        self.gripper = bool(closed)

    def advance(self, duration: float) -> Observation:
        self.outbox.put(("command", (self.vehicle, self.ee, self.gripper)))
        obs = self.inbox.get()
        if obs is None:
            raise _Stop
        self._obs = obs
        return obs

    @property
    def time(self) -> float:
        return float(self._obs.time)

    def close(self) -> None:
        return None

    # the optional capability (Redetecting): the environment's thread is waiting meanwhile
    def redetect(self) -> None:
        if hasattr(self._robot, "redetect"):
            self._robot.redetect()


class ResidualSkill(gymnasium.Wrapper[dict[str, Any], NDArray[np.float32], dict[str, Any], NDArray[np.float32]]):
    """The executor's learned skill as the base policy; the agent's action is a residual on it.

    At each step the executor (on its own thread, in lockstep with this one)
    reads the robot's observation and answers with its set-points, exactly as
    in a campaign; the wrapper sends ``base + scale * residual`` (clipped to
    [-1, 1]) to the environment.  A zero residual runs the learned skill
    unchanged.  Once the executor's chain ends (completed or aborted) the base
    action holds the robot still.

    Parameters
    ----------
    env : ValveTurningEnv or PickEnv (or a wrapper of one)
    memory : SkillMemory or MemoryProbe
        Where the executor reads its skills (a trained memory).
    object, grasp : str, optional
        The task's object and grasp; the world's own by default.  Pass
        ``infer=True`` to let the robot infer them instead.
    infer : bool, default False
    scale : float, default 1.0
        Weight of the residual.

    Attributes
    ----------
    base_action : ndarray
        The executor's action for the coming step.
    result : RunResult or None
        The executor's outcome once its chain ended (None while it runs).
    """

    def __init__(
        self,
        env: gymnasium.Env[dict[str, Any], NDArray[np.float32]],
        memory: Any,
        *,
        object: str | None = None,
        grasp: str | None = None,
        infer: bool = False,
        scale: float = 1.0,
    ) -> None:
        super().__init__(env)
        inner = env.unwrapped
        if not isinstance(inner, ScenarioEnv):
            raise ValidationError(f"ResidualSkill wraps a cogskills environment, got {type(inner).__name__}")
        if not (math.isfinite(scale) and scale >= 0):
            raise ValidationError(f"Expected scale >= 0, got {scale!r}")
        self._inner = inner
        self.memory = memory
        self.scale = float(scale)
        if infer:
            self.task_object: str | None = None
            self.task_grasp: str | None = None
        elif isinstance(inner, PickEnv):
            self.task_object, self.task_grasp = object or inner.object, grasp or inner.grasp
        else:
            self.task_object, self.task_grasp = object or "valve", grasp or "front"
        # a Box: its shape is set
        self.base_action = np.zeros(cast("tuple[int, ...]", self.action_space.shape), dtype=np.float32)
        self.result: RunResult | None = None
        self._robot: _HandOffRobot | None = None
        self._thread: threading.Thread | None = None
        self._error: BaseException | None = None

    def _run(self, executor: Executor, robot: _HandOffRobot, max_time: float) -> None:
        try:
            result = executor.run(max_time=max_time)
        except _Stop:
            return
        except BaseException as exc:  # handed to the environment's thread, raised there
            robot.outbox.put(("error", exc))
            return
        robot.outbox.put(("done", result))

    def _receive(self) -> None:
        assert self._robot is not None
        kind, payload = self._robot.outbox.get()
        if kind == "command":
            vehicle, ee, gripper = payload
            self.base_action = self._inner.command_to_action(vehicle, ee, gripper)
            return
        gripper = self._robot.gripper
        if self._thread is not None:
            self._thread.join()  # it has handed over its last message
        self._thread = None
        self._robot = None
        if kind == "error":
            raise payload
        self.result = payload
        # the chain has ended: hold still, the jaw as the skill left it
        self.base_action = self._inner.command_to_action(None, None, gripper)

    def _stop_executor(self) -> None:
        if self._thread is not None and self._robot is not None:
            self._robot.inbox.put(None)
            self._thread.join()
        self._thread = None
        self._robot = None

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, Any], dict[str, Any]]:
        """Reset the environment and start a new run of the executor on it."""
        self._stop_executor()
        obs, info = self.env.reset(seed=seed, options=options)
        inner = self._inner
        assert inner.scenario is not None and inner.last_observation is not None
        self.result = None
        robot = _HandOffRobot(inner.scenario.robot, inner.last_observation)
        executor = Executor(
            robot,
            self.memory,
            action=inner.action,
            object=self.task_object,
            grasp=self.task_grasp,
            config=inner.config,
            meta={"world_seed": inner.episode_seed, "env": type(inner).__name__},
        )
        self._robot = robot
        self._thread = threading.Thread(
            target=self._run, args=(executor, robot, inner.scenario.time_limit), name="cogskills-executor", daemon=True
        )
        self._thread.start()
        self._receive()
        info["base_action"] = self.base_action.copy()
        return obs, info

    def step(self, action: NDArray[np.float32]) -> tuple[dict[str, Any], SupportsFloat, bool, bool, dict[str, Any]]:
        """Send ``base + scale * action``; the executor then answers for the next step."""
        residual = np.asarray(action, dtype=np.float32)
        sent = np.clip(self.base_action + self.scale * residual, -1.0, 1.0).astype(np.float32)
        obs, reward, terminated, truncated, info = self.env.step(sent)
        info["base_action"] = self.base_action.copy()
        info["action_sent"] = sent
        if terminated or truncated:
            self._stop_executor()
        elif self._robot is not None:
            assert self._inner.last_observation is not None
            self._robot.inbox.put(self._inner.last_observation)
            self._receive()
        return obs, reward, terminated, truncated, info

    def close(self) -> None:
        """Stop the executor's thread, then close the environment."""
        self._stop_executor()
        super().close()
