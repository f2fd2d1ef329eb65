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

import math
import queue
import threading
from collections.abc import Mapping
from typing import Any, ClassVar

import gymnasium
import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

import scenarios
from cogskills.execution import Executor, ExecutorConfig, Observation, RunResult
from cogskills.validation import ValidationError

from ._base import Scenario
from .estimator import CurrentEstimator, begin_valve_attempt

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
_SEED_SPAN = 2**31 - 1


def _vec(n: int, low: float = -np.inf, high: float = np.inf) -> spaces.Box:
    return spaces.Box(low=low, high=high, shape=(n,), dtype=np.float32)


def _f32(values: Any) -> NDArray[np.float32]:
    return np.array(values, dtype=np.float32)


class ScenarioEnv(gymnasium.Env[dict[str, Any], NDArray[np.float32]]):
    """A scenario world as a Gymnasium environment (the common part of the valve and pick ones).

    Subclasses set :attr:`scenario_name` and :attr:`action` and implement
    :meth:`_build`, :meth:`_start` and :meth:`_apply`.

    Parameters
    ----------
    dt : float
        Seconds of robot time per step (whole control periods of the robot).
    config : ExecutorConfig, optional
        Its speed limits scale the action (the executor's defaults when omitted); its
        ``dt`` must be the step's.
    **options
        Keyword arguments of the world (``scenarios.load(name, seed=..., **options)``).

    Attributes
    ----------
    scenario : Scenario or None
        The world of the current episode (None before the first reset and after :meth:`close`).
    last_observation : Observation or None
        The robot's newest :class:`~cogskills.execution.Observation` (what the
        observation dictionary was made from).
    episode_seed : int or None
        World seed of the current episode.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": []}
    #: the world's name in :func:`scenarios.load`
    scenario_name: str = ""
    #: the executor's action (the task of the world)
    action: str = ""

    def __init__(self, *, dt: float, config: ExecutorConfig | None = None, **options: Any) -> None:
        if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
            raise ValidationError(f"Expected dt as a positive number of seconds, got {dt!r}")
        self.dt = float(dt)
        self.config = (config or ExecutorConfig(dt=self.dt)).check()
        if abs(self.config.dt - self.dt) > 1e-9:
            raise ValidationError(
                f"config.dt ({self.config.dt:g} s) must equal the step dt ({self.dt:g} s): "
                "the executor of ResidualSkill ticks once per step"
            )
        self.options = dict(options)
        self.scenario: Scenario | None = None
        self.last_observation: Observation | None = None
        self.episode_seed: int | None = None
        self._t0 = 0.0
        # a probe world (seed 0) gives the sizes of the arm and the laser
        self.scenario = self._build(0)
        probe = self.scenario.sense()
        m, b = probe.joint_positions.size, probe.laser.size if probe.laser is not None else 0
        laser_max = float(getattr(self.scenario.robot.laser, "max_range", np.inf))
        self.observation_space = spaces.Dict(
            {
                "time": _vec(1, 0.0),
                "vehicle_pose": _vec(6),
                "vehicle_velocity": _vec(6),
                "joint_positions": _vec(m),
                "joint_velocities": _vec(m),
                "ee_pose": _vec(6),
                "wrench": _vec(6),
                "laser": _vec(b, 0.0, laser_max),
                "target_seen": spaces.Discrete(2),
                "target_pose": _vec(6),
                "target_age": _vec(1, 0.0),
                "distance": _vec(1, 0.0),
                "current_known": spaces.Discrete(2),
                "current": _vec(3),
            }
        )
        self._scale = self._action_scale()
        self.action_space = spaces.Box(-1.0, 1.0, shape=self._scale.shape, dtype=np.float32)

    # ------------------------------------------------------------ the world's part
    def _build(self, seed: int) -> Scenario:
        """A new world for ``seed``."""
        return scenarios.load(self.scenario_name, seed=seed, **self.options)  # type: ignore[no-any-return]

    def _start(self, scenario: Scenario, seed: int) -> Observation:
        """Reset ``scenario`` for an episode of world seed ``seed``; its first observation."""
        return scenario.reset(seed)

    def _action_scale(self) -> NDArray[np.float64]:
        """Physical value of +1 for each action component."""
        raise NotImplementedError

    def _apply(self, command: NDArray[np.float64]) -> None:
        """Send the physical set-points ``command`` (``action * scale``) to the robot."""
        raise NotImplementedError

    def _elapsed(self, obs: Observation) -> float:
        return float(obs.time - self._t0)

    def _failed(self, status: Mapping[str, Any]) -> bool:
        """Whether the world's rules make success impossible for the rest of the episode."""
        return False

    # ------------------------------------------------------------ conversions
    def command_to_action(
        self,
        vehicle: NDArray[np.float64] | None = None,
        ee: NDArray[np.float64] | None = None,
        gripper: bool | None = None,
    ) -> NDArray[np.float32]:
        """The action (in [-1, 1]) that sends these physical set-points (None: zero, jaw open)."""
        raise NotImplementedError

    def _observe(self, obs: Observation) -> dict[str, Any]:
        seen = obs.target_pose is not None and bool(np.all(np.isfinite(obs.target_pose)))
        stamp = obs.extras.get("target_stamp") if seen else None
        known = obs.current is not None and bool(np.all(np.isfinite(obs.current)))
        laser = obs.laser if obs.laser is not None else np.zeros(0)
        return {
            "time": _f32([max(0.0, self._elapsed(obs))]),
            "vehicle_pose": _f32(obs.vehicle_pose),
            "vehicle_velocity": _f32(obs.vehicle_velocity),
            "joint_positions": _f32(obs.joint_positions),
            "joint_velocities": _f32(obs.joint_velocities),
            "ee_pose": _f32(obs.ee_pose),
            "wrench": _f32(obs.wrench),
            "laser": _f32(laser),
            "target_seen": int(seen),
            "target_pose": _f32(obs.target_pose if seen else np.zeros(6)),
            "target_age": _f32([max(0.0, obs.time - float(stamp)) if stamp is not None else 0.0]),
            "distance": _f32([obs.distance if seen and math.isfinite(obs.distance) else 0.0]),
            "current_known": int(known),
            "current": _f32(obs.current if known else np.zeros(3)),
        }

    # ------------------------------------------------------------ the Gymnasium API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, Any], dict[str, Any]]:
        """Start an episode; ``seed`` is the world seed (layout, start, current, every sensor).

        Returns
        -------
        observation : dict
        info : dict
            The world's ``status()``, with ``world_seed``.
        """
        super().reset(seed=seed)
        if seed is not None:
            world_seed = int(seed)
        else:
            world_seed = int(self.np_random.integers(0, _SEED_SPAN))
        # every episode in a world built for its seed: nothing of an earlier one (contact
        # caches, objects' rest) carries over, so a seed gives the same episode bit for bit
        if self.scenario is not None:
            self.scenario.close()
            self.scenario = None
        self.scenario = self._build(world_seed)
        self.episode_seed = world_seed
        obs = self._start(self.scenario, world_seed)
        self._t0 = float(obs.time)
        self.last_observation = obs
        return self._observe(obs), self._info()

    def step(self, action: NDArray[np.float32]) -> tuple[dict[str, Any], float, bool, bool, dict[str, Any]]:
        """One control tick under ``action``."""
        if self.scenario is None:
            raise RuntimeError("call reset() before step() (the environment has no world)")
        a = np.asarray(action, dtype=np.float64)
        if a.shape != self.action_space.shape or not np.all(np.isfinite(a)):
            raise ValidationError(
                f"Expected a finite action of shape {self.action_space.shape}, got {np.asarray(action).tolist()!r}"
            )
        self._apply(np.clip(a, -1.0, 1.0) * self._scale)
        obs = self.scenario.advance(self.dt)
        self.last_observation = obs
        status = self.scenario.status()
        success = bool(status["success"])
        reward = 1.0 if success else 0.0
        terminated = success or self._failed(status)
        truncated = not terminated and self._elapsed(obs) >= self.scenario.time_limit - 1e-9
        return self._observe(obs), reward, terminated, truncated, self._info(status)

    def _info(self, status: Mapping[str, Any] | None = None) -> dict[str, Any]:
        assert self.scenario is not None
        info = dict(status if status is not None else self.scenario.status())
        info["world_seed"] = self.episode_seed
        return info

    def close(self) -> None:
        """Release the world's PyBullet client (idempotent)."""
        if self.scenario is not None:
            self.scenario.close()
            self.scenario = None
        self.last_observation = None


class ValveTurningEnv(ScenarioEnv):
    """``cogskills/ValveTurning-v0``: a quarter turn of the target valve (the valve world).

    The reset protocol is the campaigns': the world is reset for the seed, the
    robot estimates the water current by station keeping (its estimate is the
    ``current`` of every observation), then the attempt's clock starts
    (``observation["time"]`` is the attempt's time; the world's ``time_limit``
    truncates it).

    Parameters
    ----------
    dt : float, default 0.1
        Seconds per step.
    estimate_current : bool, default True
        Estimate the current at each reset (the estimator is calibrated once per
        environment, in calm water, with its own seed); without it the
        observation's ``current`` stays unknown.
    config : ExecutorConfig, optional
    **options
        Of :class:`~scenarios.valve.ValveTurning` (``current``, ``valve``, ``friction``, ``time_limit``...).
    """

    scenario_name = "valve_turning"
    action = "valve-turn"

    def __init__(
        self,
        *,
        dt: float = 0.1,
        estimate_current: bool = True,
        config: ExecutorConfig | None = None,
        **options: Any,
    ) -> None:
        self.estimate_current = bool(estimate_current)
        self._estimator = CurrentEstimator()
        super().__init__(dt=dt, config=config, **options)

    def _start(self, scenario: Scenario, seed: int) -> Observation:
        world: Any = scenario
        if self.estimate_current:
            begin_valve_attempt(world, seed, self._estimator)
        else:
            world.reset(seed)
            world.start_attempt()
        return scenario.sense()

    def _elapsed(self, obs: Observation) -> float:
        return float(self.scenario.attempt_time) if self.scenario is not None else 0.0  # type: ignore[attr-defined]

    def _failed(self, status: Mapping[str, Any]) -> bool:
        return bool(status.get("collision"))

    def _action_scale(self) -> NDArray[np.float64]:
        c = self.config
        e, r = c.ee_speed_limit, c.roll_rate_limit
        return np.array([*c.vehicle_speed_limit, e, e, e, r], dtype=float)

    def _apply(self, command: NDArray[np.float64]) -> None:
        assert self.scenario is not None
        self.scenario.robot.command_vehicle(command[:4])
        self.scenario.robot.command_end_effector(command[4:8])

    def command_to_action(
        self,
        vehicle: NDArray[np.float64] | None = None,
        ee: NDArray[np.float64] | None = None,
        gripper: bool | None = None,
    ) -> NDArray[np.float32]:
        """The action of body velocity ``vehicle`` (4,) and tool velocity ``ee`` (4,) (the V-gripper is passive)."""
        v = np.zeros(4) if vehicle is None else np.asarray(vehicle, float)
        e = np.zeros(4) if ee is None else np.asarray(ee, float)
        return np.clip(np.concatenate([v, e]) / self._scale, -1.0, 1.0).astype(np.float32)


class PickEnv(ScenarioEnv):
    """``cogskills/Pick-v0`` and ``cogskills/Push-v0``: the pick world, its vehicle held.

    Parameters
    ----------
    action : {"pick-up", "push"}
    object : {"box", "stone", "vessel"}
    grasp : {"top", "lateral", "front"}
    dt : float, default 0.05
        Seconds per step (the pick world's controllers run at 20 Hz).
    config : ExecutorConfig, optional
    **options
        Of :class:`~scenarios.pick.PickTask` (``noise``).
    """

    def __init__(
        self,
        *,
        action: str = "pick-up",
        object: str = "box",
        grasp: str = "top",
        dt: float = 0.05,
        config: ExecutorConfig | None = None,
        **options: Any,
    ) -> None:
        if action not in ("pick-up", "push"):
            raise ValidationError(f"Expected action pick-up or push for the pick world, got {action!r}")
        self.action = action
        self.scenario_name = "pick" if action == "pick-up" else "push"
        self.object, self.grasp = object, grasp
        super().__init__(dt=dt, config=config, object=object, grasp=grasp, **options)

    def _action_scale(self) -> NDArray[np.float64]:
        c = self.config
        e, r = c.ee_speed_limit, c.roll_rate_limit
        return np.array([e, e, e, r, 1.0], dtype=float)

    def _apply(self, command: NDArray[np.float64]) -> None:
        assert self.scenario is not None
        self.scenario.robot.command_end_effector(command[:4])
        self.scenario.robot.command_gripper(bool(command[4] > 0.0))

    def command_to_action(
        self,
        vehicle: NDArray[np.float64] | None = None,
        ee: NDArray[np.float64] | None = None,
        gripper: bool | None = None,
    ) -> NDArray[np.float32]:
        """The action of tool velocity ``ee`` (4,) and the jaw (closed: +1, open: -1; the vehicle is held)."""
        e = np.zeros(4) if ee is None else np.asarray(ee, float)
        jaw = 1.0 if gripper else -1.0
        return np.clip(np.concatenate([e, [jaw]]) / self._scale, -1.0, 1.0).astype(np.float32)


# --------------------------------------------------------------------------- residual on a learned skill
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
        self.base_action = np.zeros(self.action_space.shape, dtype=np.float32)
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

    def step(self, action: NDArray[np.float32]) -> tuple[dict[str, Any], float, bool, bool, dict[str, Any]]:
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
