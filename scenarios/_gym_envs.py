"""The worlds as Gymnasium environments: the common part, the valve one and the pick one.

The public face, with the registered ids, is :mod:`scenarios.envs`; every name
here is exported there.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

import scenarios
from cogskills.execution import ExecutorConfig, Observation
from cogskills.validation import ValidationError

from ._base import Scenario
from .estimator import CurrentEstimator, begin_valve_attempt

__all__ = ["PickEnv", "ScenarioEnv", "ValveTurningEnv"]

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

    metadata: dict[str, Any] = {"render_modes": []}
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
        stamp = obs.detections[-1].stamp if seen and obs.detections else None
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
