"""Pieces shared by the executor and its task skills: the abort, the watchdog's checks of an
observation and small frame helpers."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from ..geometry import rot_z
from ..labels import Phase
from ..validation import ValidationError, check_array
from ._log import RunLog
from .robot import Observation

if TYPE_CHECKING:
    from ._config import ExecutorConfig
    from ._skill import Command

__all__ = ["RunResult", "SafetyAbort"]


class SafetyAbort(Exception):
    """Raised inside a tick when the run must stop; ``reason`` says why."""

    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


def _smooth(s: float) -> float:
    """Minimum-jerk blend :math:`10 s^3 - 15 s^4 + 6 s^5` of ``s`` clipped to [0, 1]."""
    s = min(max(s, 0.0), 1.0)
    return s * s * s * (10 - 15 * s + 6 * s * s)


def _world_to_body(v_world: NDArray[np.float64], yaw: float) -> NDArray[np.float64]:
    """A world-frame vector (3,) in the body frame of a vehicle heading ``yaw``."""
    return rot_z(yaw).T @ v_world


def check_regime(obs: Observation) -> None:
    """Refuse a current estimate that is not a (3,) force (a broken robot interface)."""
    c = obs.current
    if c is None:
        return
    if np.shape(c) != (3,):
        try:
            check_array("regime", c, shape=(3,), finite=False)
        except ValidationError as exc:
            raise ValidationError(
                f"{exc}; the regime is the robot's current estimate (Observation.current), a force (3,) in N, or None"
            ) from None
    if not np.all(np.isfinite(c)):
        raise SafetyAbort("NaN guard: sensed current is not finite")


def watch_time(obs: Observation, t_prev: float | None) -> float:
    """The observation's time, if it is finite and later than ``t_prev`` (the watchdog)."""
    t = obs.time
    try:
        t = float(t)
    except (TypeError, ValueError):
        raise SafetyAbort(f"watchdog: robot time is not a number ({t!r})") from None
    if not math.isfinite(t):
        raise SafetyAbort(f"watchdog: robot time is not finite ({t!r})")
    if t_prev is not None and not t > t_prev:
        raise SafetyAbort(f"watchdog: robot time did not advance ({t:g} s after {t_prev:g} s)")
    return t


@dataclass
class RunResult:
    """Outcome of one run.

    Attributes
    ----------
    completed : bool
        The chain reached its end without an abort (the world decides success).
    reason : str
        ``"completed"`` or the abort reason.
    phase_times : dict of str to float
        Robot seconds spent per phase, from entering it to entering the next one
        or to the end of the run, looks and target holds included
        (:meth:`RunLog.phase_seconds <cogskills.execution.RunLog.phase_seconds>`,
        the computation the replay of the log uses).
    answers : list of dict
        The memory answers (JSON), in order.
    log : RunLog
    """

    completed: bool
    reason: str
    phase_times: dict[str, float]
    answers: list[dict[str, Any]]
    log: RunLog


@dataclass
class RunState:
    """What the loop has reached, read by the outcome whatever ended the run."""

    phase: str = Phase.APPROACH.value
    ticks: int = 0
    t_last: float | None = None  # robot time of the last valid observation


@dataclass(frozen=True)
class RunLimits:
    max_time: float  # robot seconds for the whole run
    max_ticks: int
    wall0: float  # time.monotonic() at the start


def saturate(cmd: Command, config: ExecutorConfig) -> Command:
    """The safety layer's saturation of a command (speed limits; a NaN guard), in place."""
    lim = np.asarray(config.vehicle_speed_limit, float)
    for name in ("vehicle", "ee"):
        v = getattr(cmd, name)
        if v is None:
            continue
        v = np.asarray(v, float)
        if not np.all(np.isfinite(v)):
            raise SafetyAbort(f"NaN guard: non-finite {name} set-point {v.tolist()}")
        if name == "vehicle":
            v = np.clip(v, -lim, lim)
        else:
            n = float(np.linalg.norm(v[:3]))
            if n > config.ee_speed_limit:
                v[:3] *= config.ee_speed_limit / n
            v[3] = float(np.clip(v[3], -config.roll_rate_limit, config.roll_rate_limit))
        setattr(cmd, name, v)
    return cmd
