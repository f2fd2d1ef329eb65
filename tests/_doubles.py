"""Test doubles shared by the executor's and the commands' tests."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from cogskills.execution import RunLog


class OffFromAfar:
    """Mixin for a kinematic robot: its detector reads ``OFFSET`` (m, world) off until the tip is
    within ``NEAR`` of the still object, exact after (a detector that is better from close up)."""

    OFFSET = np.array([0.0, 0.04, 0.0, 0.0, 0.0, 0.0])
    NEAR = 0.12

    def sense(self):
        obs = super().sense()
        if obs.target_pose is None or np.linalg.norm(self.ee - self.target) < self.NEAR:
            return obs
        return dataclasses.replace(obs, target_pose=obs.target_pose + self.OFFSET)


def short_run_log() -> RunLog:
    """A six-tick run log whose filtered phase is NaN throughout (its summary holds values that are not numbers)."""
    log = RunLog({"action": "pick-up", "object": "box", "grasp": "top"})
    for k in range(6):
        log.tick(
            t=0.5 * k,
            phase=0 if k < 3 else 1,
            phase_filtered=math.nan,
            wrench=[0, 0, float(k), 0, 0, 0],
            cmd_vehicle=[0.1, 0, 0, 0],
            cmd_ee=[0, 0, 0.05, 0],
        )
    log.event(1.5, "phase", phase="reach")
    log.outcome = {"completed": False, "reason": "time limit"}
    return log
