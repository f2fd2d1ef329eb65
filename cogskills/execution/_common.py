"""Pieces shared by the executor and its task skills: the command record, frames, the abort."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ._frames import wrap
from .robot import Observation

__all__ = ["SafetyAbort"]


class SafetyAbort(Exception):
    """Raised inside a tick when the run must stop; ``reason`` says why."""

    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


@dataclass
class _Command:
    vehicle: NDArray[np.float64] | None = None
    ee: NDArray[np.float64] | None = None
    gripper: bool | None = None
    next_phase: str | None = None
    done: bool = False


# --------------------------------------------------------------------------- helpers
def _rz(yaw: float) -> NDArray[np.float64]:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _smooth(s: float) -> float:
    s = min(max(s, 0.0), 1.0)
    return s * s * s * (10 - 15 * s + 6 * s * s)


def _world_to_body(v_world: NDArray[np.float64], yaw: float) -> NDArray[np.float64]:
    return _rz(yaw).T @ v_world


class _TargetTrack:
    """Exponential smoothing of the sensed target pose, with the time it was last seen."""

    def __init__(self, alpha: float = 0.2) -> None:
        self.alpha = alpha
        self.pos: NDArray[np.float64] | None = None
        self.angles: NDArray[np.float64] | None = None
        self.last_seen = -math.inf

    def update(self, obs: Observation) -> None:
        tp = obs.target_pose
        if tp is None or not np.all(np.isfinite(tp)):
            return
        if self.pos is None:
            self.pos, self.angles = np.array(tp[:3], float), np.array(tp[3:], float)
        else:
            self.pos = (1 - self.alpha) * self.pos + self.alpha * tp[:3]
            self.angles = self.angles + self.alpha * wrap(tp[3:] - self.angles)
        self.last_seen = obs.time
