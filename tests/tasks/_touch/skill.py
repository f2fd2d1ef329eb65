"""The touch task's runtime: replay the learned reach toward the sensed marker until the tip touches it."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from cogskills.execution import Command, ExecutorConfig, SkillContext
from cogskills.skills import GMMSkill
from cogskills.validation import ValidationError

from .config import TouchConfig
from .metrics import TouchMetrics
from .state import TouchState


class TouchSkill:
    """Approach: none (the arm reaches from where it is); reach: the GMR path, blended from the tip onto the
    marker; manipulation: the touch, logged, ends the task."""

    def __init__(self, config: ExecutorConfig, touch: TouchConfig | None = None) -> None:
        self.cfg = config
        self.touch = touch if touch is not None else TouchConfig()
        self.path: NDArray[np.float64] = np.zeros((2, 3))
        self.duration = 1.0
        self.p0 = np.zeros(3)
        self.phase_rate = None

    def memory_kind(self, phase: str) -> str | None:
        return "gmm" if phase == "reach" else None

    def needs_target(self, phase: str) -> bool:
        return True

    def distance(self, ctx: SkillContext) -> float | None:
        return None

    def task_state(self, ctx: SkillContext) -> NDArray[np.float64] | None:
        if ctx.target.pos is None:
            return None
        return TouchState.from_positions(ctx.obs.ee_pose, ctx.target.pos).as_array()

    def enter(self, phase: str, ctx: SkillContext) -> None:
        if phase != "reach":
            return
        ans = ctx.answer
        if ans is None or not isinstance(ans.model, GMMSkill):
            raise ValidationError("the touch skill needs the reach's GMM from the memory")
        self.path = np.asarray(ans.model.predict(np.linspace(0.0, 1.0, 101)[:, None]), float)
        self.duration = TouchMetrics.from_json(ans.metrics).duration_mean
        self.p0 = np.array(ctx.obs.ee_pose[:3], float)

    def command(self, phase: str, ctx: SkillContext, tp: float) -> Command:
        tip = np.asarray(ctx.obs.ee_pose[:3], float)
        marker = np.asarray(ctx.target.pos, float)
        if phase == "approach":
            return Command(vehicle=np.zeros(4), ee=np.zeros(4), next_phase="reach")
        if phase == "manipulation":
            ctx.log.event(ctx.obs.time, "touched", gap=float(np.linalg.norm(marker - tip)))
            return Command(vehicle=np.zeros(4), ee=np.zeros(4), done=True)
        s = min(tp / self.duration, 1.0)
        n = self.path.shape[0] - 1
        rel = np.array([np.interp(s * n, np.arange(n + 1), self.path[:, j]) for j in range(3)])
        start = self.p0 - marker - self.path[0]  # blend the path's start onto the tip
        p = marker + rel + start * (1.0 - s)
        vel = self.touch.gain * (p - tip)
        ee = np.array([*vel, 0.0])
        cmd = Command(vehicle=np.zeros(4), ee=ee, model=(None, ee.copy()))
        if np.linalg.norm(marker - tip) < self.touch.tolerance:
            cmd.next_phase = "manipulation"
        return cmd
