"""Test doubles shared by the executor's tests."""

from __future__ import annotations

import dataclasses

import numpy as np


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
