"""The pick-up / push skill: GMR tip path per phase, re-targeted on the sensed grasp point."""
from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from ._common import _Command, _rz, _smooth
from ._frames import PICK_DOFS, euler_to_matrix, pick_side
from .robot import Observation

if TYPE_CHECKING:
    from ._executor import Executor


class _PickSkill:
    """Pick-up / push: GMR tip path per phase, re-targeted on the sensed grasp point."""

    def __init__(self, ex: "Executor") -> None:
        self.ex = ex
        self.cfg = ex.config
        self.ref: NDArray[np.float64] | None = None
        self.T = 1.0
        self.g = np.zeros(3)
        self.S = np.ones(3)
        self.p0 = np.zeros(3)
        self.wait = 0.0
        self.settle = 0.0
        self.pin_end = False

    def enter(self, phase: str, obs: Observation) -> None:
        ans = self.ex.probe_phase(phase, "gmm")
        skill = ans.model
        outs = list(skill.outputs_)
        idx = [outs.index(n) for n in PICK_DOFS]
        s = np.linspace(0.0, 1.0, 201)[:, None]
        self.ref = skill.predict(s)[:, idx]
        self.T = float((ans.metrics or {}).get("duration_mean", 3.0))
        if phase != "manipulation" or self.ex.task.action == "pick-up":
            self.g = np.array(self.ex.target.pos, float)
        yaw = float(obs.vehicle_pose[5])
        y_rel = float((_rz(yaw).T @ (self.g - obs.vehicle_pose[:3]))[1])
        self.S = np.array([1.0, pick_side(self.ex.task.grasp, self.ex.task.action, y_rel), 1.0])
        self.p0 = np.array(obs.ee_pose[:3], float)
        self.pin_end = phase == "reach"
        self.wait = 1.0 if (phase == "manipulation" and self.ex.task.action == "pick-up") else 0.0
        self.settle = 0.0

    def _ref(self, tp: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        n = self.ref.shape[0] - 1
        s = min(max(tp / self.T, 0.0), 1.0)
        f = s * n
        i = min(int(f), n - 1)
        a = f - i
        rel = (1 - a) * self.ref[i] + a * self.ref[i + 1]
        drel = (self.ref[i + 1] - self.ref[i]) * n / self.T if s < 1.0 else np.zeros(3)
        off = self.p0 - self.g - self.S * self.ref[0]
        b = _smooth(s)
        db = (30 * s * s * (1 - s) ** 2) / self.T if s < 1.0 else 0.0
        p = self.g + self.S * rel + off * (1 - b)
        v = self.S * drel - off * db
        if self.pin_end:  # the reach ends on the grasp point itself (d = 0)
            end = self.S * self.ref[-1]
            p = p - end * b
            v = v - end * db
        return p, v

    def _roll_rate(self, obs: Observation) -> float:
        """Turn the jaw so it closes across the target's narrow side (sensed target yaw)."""
        r_tip = euler_to_matrix(obs.ee_pose[3:])
        x_t, y_t = r_tip[:, 0], r_tip[:, 1]
        yaw = float(self.ex.target.angles[2])
        want = np.array([-math.sin(yaw), math.cos(yaw), 0.0])
        want = want - (want @ x_t) * x_t
        n = float(np.linalg.norm(want))
        if n < 1e-6:
            return 0.0
        want /= n
        if want @ y_t < 0:
            want = -want
        err = math.atan2(float(np.cross(y_t, want) @ x_t), float(y_t @ want))
        return float(np.clip(2.0 * err, -0.8, 0.8))

    def command(self, phase: str, obs: Observation, tp: float) -> _Command:
        act = self.ex.task.action
        grip = True if (act == "push" or phase == "manipulation") else False
        if self.wait > 0:
            self.wait -= self.cfg.dt
            self.p0 = np.array(obs.ee_pose[:3], float)
            self.ex.phase_t0 = obs.time  # the lift starts when the jaw has closed
            return _Command(ee=np.array([0, 0, 0, self._roll_rate(obs)]), gripper=grip)
        p, v = self._ref(tp)
        kp = 3.0
        vel = v + kp * (p - obs.ee_pose[:3])
        vmax = 0.08 if phase == "reach" else self.cfg.ee_speed_limit
        n = float(np.linalg.norm(vel))
        if n > vmax:
            vel *= vmax / n
        cmd = _Command(ee=np.array([*vel, self._roll_rate(obs)]), gripper=grip)
        err = float(np.linalg.norm(p - obs.ee_pose[:3]))
        if tp >= self.T:
            self.settle += self.cfg.dt
            if err < 0.006 or self.settle > (2.0 if phase == "reach" else 1.0):
                if phase == "manipulation":
                    cmd.done = True
                else:
                    cmd.next_phase = "reach" if phase == "approach" else "manipulation"
        return cmd
