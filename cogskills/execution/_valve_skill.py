"""The valve-turning skill: p-DMP (or single DMP) approach and reach, torque-limited turning."""

from __future__ import annotations

import copy
import math

import numpy as np
from numpy.typing import NDArray

from ..geometry import euler_to_matrix, rot_z, wrap_angle, yaw_of
from ..skills import AttractorDMP, ParametricDMP
from ..validation import ValidationError
from ._common import SafetyAbort, _world_to_body
from ._config import ExecutorConfig
from ._frames import tool_roll
from ._skill import Command, SkillContext

__all__ = ["ValveSkill"]

#: model kinds the valve skill reproduces, by phase (manipulation is the turning controller)
_DMP_PHASES = ("approach", "reach")


#: time the turned bar is held still before the sensed angle is trusted, s (about five detections)
_CONFIRM_TIME = 1.0


class ValveSkill:
    """Valve task: p-DMP (or single DMP) approach and reach, torque-limited turning.

    The approach and reach models come from the memory (``ExecutorConfig.kind_valve``):
    a :class:`~cogskills.skills.ParametricDMP` is reset for the regime of the robot's
    current estimate (:attr:`SkillContext.regime`; zero when the robot has none) and
    logs its influences; an :class:`~cogskills.skills.AttractorDMP` is reset to its
    own duration.  Any other model is refused.

    Reach (``ExecutorConfig.reach_mode``): ``"guarded"`` aligns the tip laterally and in
    roll with the sensed bar and moves forward only when aligned, the vehicle making up
    the forward speed a stretched arm does not give the tip; ``"dmp"`` sends the reach
    DMP's own tool velocities (the papers' reproduction).  Either ends on F/T contact.
    Turning: the roll rate of the torque-limited law, a light push, and a lateral hold
    whose set-point (the contact point) turns with the bar about the estimated valve
    axis.  A slip or a lost contact backs the tool off 8 cm, asks the robot for a new
    detection of the target when it can give one, waits 1.5 s for the smoothed track
    and reaches again (at most ``max_regrasps`` times).

    Parameters
    ----------
    config : ExecutorConfig
    """

    def __init__(self, config: ExecutorConfig) -> None:
        self.cfg = config
        self.dmp: ParametricDMP | AttractorDMP | None = None
        self.xd = np.zeros(8)
        self.contact: NDArray[np.float64] | None = None
        self.hold: NDArray[np.float64] | None = None
        self.theta0 = 0.0
        self.phi0 = 0.0
        self.retreat_until: float | None = None
        self.confirm_until: float | None = None  # holding the bar still to confirm the turn
        self.regrasps = 0
        self.retract = False
        self.no_contact = 0.0
        self.T = 10.0
        self._regrasp = False
        self.settle_until: float | None = None  # after a new detection: wait for the track
        self._x4_prev: float | None = None
        self.progress = 0.0  # smoothed forward speed of the tip in the reach, m/s

    # ------------------------------------------------------------ the skill protocol
    def memory_kind(self, phase: str) -> str | None:
        """The configured DMP kind in the approach and the reach; no model to turn the valve."""
        return self.cfg.kind_valve if phase in _DMP_PHASES else None

    def needs_target(self, phase: str) -> bool:
        """New detections are needed in the approach; near the panel the arm may hide the bar,
        and the reach and the turn run on the fused estimate and the F/T sensor."""
        return phase == "approach"

    def task_state(self, ctx: SkillContext) -> NDArray[np.float64]:
        """The 8 DoF in the valve frame built from the target estimate, shape (8,)."""
        obs = ctx.obs
        o, R = self.frame(ctx)
        fy = yaw_of(R)
        pv = R.T @ (obs.vehicle_pose[:3] - o)
        pe = R.T @ (obs.ee_pose[:3] - o)
        roll = tool_roll(euler_to_matrix(obs.ee_pose[3:]), R)
        return np.array([*pv, float(wrap_angle(obs.vehicle_pose[5] - fy)), *pe, roll])

    def enter(self, phase: str, ctx: SkillContext) -> None:
        """Load the phase's DMP (approach, reach) or note the contact (manipulation)."""
        obs = ctx.obs
        if phase in _DMP_PHASES:
            self.dmp = self._model(ctx)
            self._reset_dmp(phase, ctx)
            self.retract = self._regrasp  # after a slip: back off first, then reach again
            self._regrasp = False
            self.settle_until = None
            self._x4_prev = None
            self.progress = 0.0
        if phase == "manipulation":
            self.contact = self.task_state(ctx)
            self.hold = np.array([*obs.vehicle_pose[:3], obs.vehicle_pose[5]])
            self.theta0 = self.bar_angle(ctx)
            self.phi0 = float(self.contact[7])
            self.no_contact = 0.0
            self.confirm_until = None

    # ------------------------------------------------------------ frame and models
    def frame(self, ctx: SkillContext) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Origin (3,) and rotation (3, 3) of the valve frame from the smoothed target estimate."""
        tr = ctx.target
        if tr.pos is None or tr.angles is None:
            raise SafetyAbort("target not seen: no valve frame")
        R = rot_z(float(tr.angles[2]))
        o = tr.pos + R @ np.asarray(self.cfg.valve_frame_offset, float)
        return o, R

    @staticmethod
    def bar_angle(ctx: SkillContext) -> float:
        """The sensed valve (bar) angle, rad."""
        angles = ctx.target.angles
        return 0.0 if angles is None else float(angles[0])

    def _model(self, ctx: SkillContext) -> ParametricDMP | AttractorDMP:
        ans = ctx.answer
        if ans is None:
            raise ValidationError("the valve skill needs a DMP from the memory in the approach and the reach")
        model = ans.model
        if isinstance(model, ParametricDMP):
            if self.cfg.influence is not None and model.influence != self.cfg.influence:
                model = copy.copy(model)
                model.set_params(influence=self.cfg.influence)
            return model
        if isinstance(model, AttractorDMP):
            return model
        raise ValidationError(
            f"the memory's {ans.kind!r} skill {ans.skill_id} at {'/'.join(ans.key)} is a "
            f"{type(model).__name__}, not a ParametricDMP or AttractorDMP; re-train the valve skill"
        )

    def _reset_dmp(self, phase: str, ctx: SkillContext) -> None:
        dmp = self.dmp
        if isinstance(dmp, ParametricDMP):  # the regime picks and blends the groups
            q = ctx.regime if ctx.regime is not None else np.zeros(dmp.params_.shape[1])
            dmp.reset(q)
            self.T = float(dmp.blended_duration(q))
            ctx.log.event(ctx.obs.time, "influences", phase=phase, influences=[float(v) for v in dmp.influences(q)])
        elif dmp is not None:
            dmp.reset()
            self.T = float(dmp.duration_)
        self.xd = np.zeros(8)

    def _dmp_velocity(self, x: NDArray[np.float64], dt: float) -> NDArray[np.float64]:
        if self.dmp is None:
            raise ValidationError("the valve skill has no DMP: enter the approach or the reach first")
        _, xd = self.dmp.step(x, self.xd, dt)
        self.xd = np.asarray(xd, float)
        return self.xd

    # ------------------------------------------------------------ set-points
    def _vehicle_cmd(self, ctx: SkillContext, v_frame: NDArray[np.float64], yaw_rate: float) -> NDArray[np.float64]:
        _, R = self.frame(ctx)
        v_body = _world_to_body(R @ v_frame, float(ctx.obs.vehicle_pose[5]))
        return np.array([v_body[0], v_body[1], v_body[2], yaw_rate])

    def _ee_cmd(self, ctx: SkillContext, v_frame: NDArray[np.float64], roll_rate: float) -> NDArray[np.float64]:
        _, R = self.frame(ctx)
        return np.array([*(R @ v_frame), roll_rate])

    def _hold_vehicle(self, ctx: SkillContext) -> NDArray[np.float64]:
        obs = ctx.obs
        hold = self.hold if self.hold is not None else np.array([*obs.vehicle_pose[:3], obs.vehicle_pose[5]])
        e = hold[:3] - obs.vehicle_pose[:3]
        ey = float(wrap_angle(hold[3] - obs.vehicle_pose[5]))
        v_body = _world_to_body(0.4 * e, float(obs.vehicle_pose[5]))
        return np.array([*v_body, 0.6 * ey])

    def _look_again(self, ctx: SkillContext) -> None:
        """Ask the robot for a new detection of the target (a robot without one keeps its track)."""
        if ctx.redetect():
            ctx.log.event(ctx.obs.time, "redetect")
        # the smoothed track forgets the old detection in ~1.5 s (0.8 ** 15 < 4 %)
        self.settle_until = ctx.obs.time + 1.5

    @staticmethod
    def _align(x: NDArray[np.float64], tgt: NDArray[np.float64], mis: float) -> tuple[NDArray[np.float64], float]:
        """The guard servo: tool velocity (frame) with the lateral alignment on the bar, and the roll rate."""
        v = np.array([0.0, *np.clip(1.0 * (tgt[1:] - x[5:7]), -0.03, 0.03)])
        return v, float(np.clip(1.5 * mis, -0.3, 0.3))

    def _reach(self, ctx: SkillContext, x: NDArray[np.float64], force: float, bar: float) -> Command:
        obs = ctx.obs
        dt = self.cfg.dt
        tgt = np.array([-self.cfg.valve_frame_offset[0], 0.0, 0.0])  # target point, frame coords
        mis = float(wrap_angle(bar - x[7]))
        if self.retract or self.settle_until is not None:
            # back off (after a slip or a miss), look again, then reach again from there
            # (the same recovery in both reach modes: the tip kept aligned with the sensed bar)
            veh = self._hold_vehicle(ctx) if self.hold is not None else np.zeros(4)
            v, w = self._align(x, tgt, mis)
            if self.retract:
                v[0] = -0.03
                if x[4] < tgt[0] - 0.08:
                    self.retract = False
                    self._look_again(ctx)
            elif self.settle_until is not None and obs.time >= self.settle_until:
                self.settle_until = None
                self._reset_dmp("reach", ctx)  # the reach starts again from here
                self._x4_prev, self.progress = None, 0.0
            return Command(veh, self._ee_cmd(ctx, v, w))
        xd = self._dmp_velocity(x, dt)
        veh = self._vehicle_cmd(ctx, xd[:3], xd[3])
        if self.cfg.reach_mode == "dmp":
            # the papers' reproduction: the tool follows the DMP's own velocities
            cmd = Command(veh, self._ee_cmd(ctx, xd[4:7], float(xd[7])))
            if force > self.cfg.contact_force:
                cmd.next_phase = "manipulation"
            return cmd
        v, w = self._align(x, tgt, mis)
        if np.linalg.norm(tgt[1:] - x[5:7]) < 0.012 and abs(mis) < 0.08:
            v[0] = float(np.clip(xd[4], 0.015, 0.04))
        # the arm first, the vehicle makes up the forward speed the tip does not get
        # (an arm stretched to the edge of its workspace stalls the tip)
        if self._x4_prev is not None:
            self.progress += 0.1 * ((x[4] - self._x4_prev) / dt - self.progress)
        self._x4_prev = float(x[4])
        if v[0] > 0:
            veh = self._vehicle_cmd(
                ctx, np.array([xd[0] + float(np.clip(v[0] - self.progress, 0.0, 0.03)), xd[1], xd[2]]), xd[3]
            )
        cmd = Command(veh, self._ee_cmd(ctx, v, w))
        if force > self.cfg.contact_force:
            cmd.next_phase = "manipulation"
        elif x[4] > tgt[0] + 0.04:
            self.retract = True  # missed the bar: back off and look again
            self.hold = np.array([*obs.vehicle_pose[:3], obs.vehicle_pose[5]])
        return cmd

    def command(self, phase: str, ctx: SkillContext, tp: float) -> Command:
        """Set-points of the approach and reach (the DMPs) and of the turning controller."""
        obs = ctx.obs
        dt = self.cfg.dt
        x = self.task_state(ctx)
        force = float(np.linalg.norm(obs.wrench[:3]))
        bar = self.bar_angle(ctx)
        if phase == "approach":
            xd = self._dmp_velocity(x, dt)
            cmd = Command(self._vehicle_cmd(ctx, xd[:3], xd[3]), self._ee_cmd(ctx, xd[4:7], xd[7]))
            T = self.T
            d = obs.distance
            if (np.isfinite(d) and d < 0.20) or (tp > 1.2 * T and np.linalg.norm(xd[:3]) < 0.01):
                cmd.next_phase = "reach"
            elif ctx.filtered_phase == "reach" and ctx.phase_confidence > 0.9 and tp > 0.8 * T:
                cmd.next_phase = "reach"
            return cmd
        if phase == "reach":
            return self._reach(ctx, x, force, bar)
        # manipulation: torque-limited turning to the desired angle, then retreat
        veh = self._hold_vehicle(ctx)
        if self.retreat_until is not None:
            if obs.time >= self.retreat_until:
                return Command(veh, np.zeros(4), done=True)
            return Command(veh, self._ee_cmd(ctx, np.array([-0.03, 0.0, 0.0]), 0.0))
        if bar >= self.cfg.turn_angle:
            # the first crossing of a noisy estimate comes early: hold the bar still and let the
            # fused estimate settle on it before letting go (or turn on if it falls back)
            if self.confirm_until is None:
                self.confirm_until = obs.time + _CONFIRM_TIME
                ctx.log.event(obs.time, "turn check", angle=bar)
            if obs.time >= self.confirm_until:
                self.retreat_until = obs.time + 2.0
                ctx.log.event(obs.time, "turned", angle=bar)
            return Command(veh, self._ee_cmd(ctx, np.array([0.004, 0.0, 0.0]), 0.0))
        self.confirm_until = None
        contact = self.contact if self.contact is not None else x
        torque = float(np.linalg.norm(obs.wrench[3:]))
        scale = float(
            np.clip((self.cfg.torque_limit - torque) / (self.cfg.torque_limit - self.cfg.torque_soft), 0.0, 1.0)
        )
        rate = float(np.clip(1.0 * (self.cfg.turn_angle - bar), 0.05, 0.3)) * scale
        # the grip point turns with the bar about the (estimated) valve axis, the frame's x axis
        c, s_ = math.cos(bar - self.theta0), math.sin(bar - self.theta0)
        p0 = contact[5:7]
        p_set = np.array([c * p0[0] - s_ * p0[1], s_ * p0[0] + c * p0[1]])
        v = np.array([0.004, *np.clip(1.0 * (p_set - x[5:7]), -0.02, 0.02)])
        turned = float(x[7] - self.phi0)
        self.no_contact = self.no_contact + dt if force < 0.3 else 0.0
        slipped = turned > (bar - self.theta0) + 0.35 or turned > 1.9
        if slipped or self.no_contact > 2.0:
            why = "grip slipped" if slipped else "contact lost"
            if self.regrasps >= self.cfg.max_regrasps:
                raise SafetyAbort(why)
            self.regrasps += 1
            ctx.log.event(obs.time, "regrasp", reason=why, count=self.regrasps)
            self._regrasp = True
            return Command(veh, self._ee_cmd(ctx, np.array([-0.03, 0.0, 0.0]), 0.0), next_phase="reach")
        return Command(veh, self._ee_cmd(ctx, v, rate))
