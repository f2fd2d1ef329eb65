"""The valve-turning skill: p-DMP (or single DMP) approach and reach, torque-limited turning."""
from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from ._common import SafetyAbort, _Command, _rz, _world_to_body
from ._frames import euler_to_matrix, tool_roll, wrap
from .robot import Observation

if TYPE_CHECKING:
    from ._executor import Executor


class _ValveSkill:
    """Valve task: p-DMP (or single DMP) approach and reach, torque-limited turning.

    Reach (``ExecutorConfig.reach_mode``): ``"guarded"`` aligns the tip laterally and in
    roll with the sensed bar and moves forward only when aligned, the vehicle making up
    the forward speed a stretched arm does not give the tip; ``"dmp"`` sends the reach
    DMP's own tool velocities (the papers' reproduction).  Either ends on F/T contact.
    Turning: the roll rate of the torque-limited law, a light push, and a lateral hold
    whose set-point (the contact point) turns with the bar about the estimated valve
    axis.  A slip or a lost contact backs the tool off 8 cm, asks the robot for a new
    detection of the target when it offers ``redetect()``, waits 1.5 s for the smoothed
    track and reaches again (at most ``max_regrasps`` times).
    """

    def __init__(self, ex: "Executor") -> None:
        self.ex = ex
        self.cfg = ex.config
        self.dmp: Any = None
        self.xd = np.zeros(8)
        self.contact: NDArray[np.float64] | None = None
        self.hold: NDArray[np.float64] | None = None
        self.theta0 = 0.0
        self.phi0 = 0.0
        self.retreat_until: float | None = None
        self.regrasps = 0
        self.retract = False
        self.no_contact = 0.0
        self.T = 10.0
        self._regrasp = False
        self.settle_until: float | None = None  # after a new detection: wait for the track
        self._x4_prev: float | None = None
        self.progress = 0.0  # smoothed forward speed of the tip in the reach, m/s

    # frame from the smoothed target estimate
    def frame(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        tr = self.ex.target
        R = _rz(float(tr.angles[2]))
        o = tr.pos + R @ np.asarray(self.cfg.valve_frame_offset, float)
        return o, R

    def state(self, obs: Observation) -> NDArray[np.float64]:
        o, R = self.frame()
        fy = math.atan2(R[1, 0], R[0, 0])
        pv = R.T @ (obs.vehicle_pose[:3] - o)
        pe = R.T @ (obs.ee_pose[:3] - o)
        roll = tool_roll(euler_to_matrix(obs.ee_pose[3:]), R)
        return np.array([*pv, float(wrap(obs.vehicle_pose[5] - fy)), *pe, roll])

    def bar_angle(self) -> float:
        return float(self.ex.target.angles[0])

    def _reset_dmp(self, phase: str, obs: Observation) -> None:
        if hasattr(self.dmp, "influences"):  # a parametric skill: the regime picks and blends groups
            groups = getattr(self.dmp, "params_", None)
            if groups is None:
                groups = self.dmp.regimes_
            q = self.ex.regime if self.ex.regime is not None else np.zeros(np.shape(groups)[1])
            self.dmp.reset(q)
            self.T = float(self.dmp.blended_duration(q) if hasattr(self.dmp, "blended_duration")
                           else self.dmp.duration(q))
            self.ex.log.event(obs.time, "influences", phase=phase,
                              influences=[float(v) for v in self.dmp.influences(q)])
        else:
            self.dmp.reset()
            self.T = float(self.dmp.duration_)
        self.xd = np.zeros(8)

    def enter(self, phase: str, obs: Observation) -> None:
        if phase in ("approach", "reach"):
            ans = self.ex.probe_phase(phase, self.cfg.kind_valve)
            self.dmp = ans.model
            self._reset_dmp(phase, obs)
            self.retract = self._regrasp  # after a slip: back off first, then reach again
            self._regrasp = False
            self.settle_until = None
            self._x4_prev = None
            self.progress = 0.0
        if phase == "manipulation":
            self.contact = self.state(obs)
            self.hold = np.array([*obs.vehicle_pose[:3], obs.vehicle_pose[5]])
            self.theta0 = self.bar_angle()
            self.phi0 = float(self.contact[7])
            self.no_contact = 0.0

    def _dmp_velocity(self, x: NDArray[np.float64], dt: float) -> NDArray[np.float64]:
        out = self.dmp.step(x, self.xd, dt)
        xd = np.asarray(out[1] if isinstance(out, tuple) else (np.asarray(out) - x) / dt, float)
        self.xd = xd
        return xd

    def _vehicle_cmd(self, v_frame: NDArray[np.float64], yaw_rate: float, obs: Observation) -> NDArray[np.float64]:
        _, R = self.frame()
        v_body = _world_to_body(R @ v_frame, float(obs.vehicle_pose[5]))
        return np.array([v_body[0], v_body[1], v_body[2], yaw_rate])

    def _ee_cmd(self, v_frame: NDArray[np.float64], roll_rate: float) -> NDArray[np.float64]:
        _, R = self.frame()
        return np.array([*(R @ v_frame), roll_rate])

    def _hold_vehicle(self, obs: Observation) -> NDArray[np.float64]:
        e = self.hold[:3] - obs.vehicle_pose[:3]
        ey = float(wrap(self.hold[3] - obs.vehicle_pose[5]))
        v_body = _world_to_body(0.4 * e, float(obs.vehicle_pose[5]))
        return np.array([*v_body, 0.6 * ey])

    def _look_again(self, obs: Observation) -> None:
        """Ask the robot for a new detection of the target (a robot without one keeps its track)."""
        redetect = getattr(self.ex.robot, "redetect", None)
        if callable(redetect):
            redetect()
            self.ex.log.event(obs.time, "redetect")
        # the smoothed track forgets the old detection in ~1.5 s (0.8 ** 15 < 4 %)
        self.settle_until = obs.time + 1.5

    @staticmethod
    def _align(x: NDArray[np.float64], tgt: NDArray[np.float64], mis: float) -> tuple[NDArray[np.float64], float]:
        """The guard servo: tool velocity (frame) with the lateral alignment on the bar, and the roll rate."""
        v = np.array([0.0, *np.clip(1.0 * (tgt[1:] - x[5:7]), -0.03, 0.03)])
        return v, float(np.clip(1.5 * mis, -0.3, 0.3))

    def _reach(self, obs: Observation, x: NDArray[np.float64], force: float, bar: float) -> _Command:
        dt = self.cfg.dt
        tgt = np.array([-self.cfg.valve_frame_offset[0], 0.0, 0.0])  # target point, frame coords
        mis = float(wrap(bar - x[7]))
        if self.retract or self.settle_until is not None:
            # back off (after a slip or a miss), look again, then reach again from there
            # (the same recovery in both reach modes: the tip kept aligned with the sensed bar)
            veh = self._hold_vehicle(obs) if self.hold is not None else np.zeros(4)
            v, w = self._align(x, tgt, mis)
            if self.retract:
                v[0] = -0.03
                if x[4] < tgt[0] - 0.08:
                    self.retract = False
                    self._look_again(obs)
            elif obs.time >= self.settle_until:
                self.settle_until = None
                self._reset_dmp("reach", obs)  # the reach starts again from here
                self._x4_prev, self.progress = None, 0.0
            return _Command(veh, self._ee_cmd(v, w))
        xd = self._dmp_velocity(x, dt)
        veh = self._vehicle_cmd(xd[:3], xd[3], obs)
        if self.cfg.reach_mode == "dmp":
            # the papers' reproduction: the tool follows the DMP's own velocities
            cmd = _Command(veh, self._ee_cmd(xd[4:7], float(xd[7])))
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
            veh = self._vehicle_cmd(np.array([xd[0] + float(np.clip(v[0] - self.progress, 0.0, 0.03)),
                                              xd[1], xd[2]]), xd[3], obs)
        cmd = _Command(veh, self._ee_cmd(v, w))
        if force > self.cfg.contact_force:
            cmd.next_phase = "manipulation"
        elif x[4] > tgt[0] + 0.04:
            self.retract = True  # missed the bar: back off and look again
            self.hold = np.array([*obs.vehicle_pose[:3], obs.vehicle_pose[5]])
        return cmd

    def command(self, phase: str, obs: Observation, tp: float) -> _Command:
        dt = self.cfg.dt
        x = self.state(obs)
        force = float(np.linalg.norm(obs.wrench[:3]))
        bar = self.bar_angle()
        if phase == "approach":
            xd = self._dmp_velocity(x, dt)
            cmd = _Command(self._vehicle_cmd(xd[:3], xd[3], obs), self._ee_cmd(xd[4:7], xd[7]))
            T = self.T
            d = obs.distance
            if (np.isfinite(d) and d < 0.20) or (tp > 1.2 * T and np.linalg.norm(xd[:3]) < 0.01):
                cmd.next_phase = "reach"
            elif self.ex.filtered_phase == "reach" and self.ex.phase_confidence > 0.9 and tp > 0.8 * T:
                cmd.next_phase = "reach"
            return cmd
        if phase == "reach":
            return self._reach(obs, x, force, bar)
        # manipulation: torque-limited turning to the desired angle, then retreat
        veh = self._hold_vehicle(obs)
        if self.retreat_until is not None:
            if obs.time >= self.retreat_until:
                return _Command(veh, np.zeros(4), done=True)
            return _Command(veh, self._ee_cmd(np.array([-0.03, 0.0, 0.0]), 0.0))
        if bar >= self.cfg.turn_angle:
            self.retreat_until = obs.time + 2.0
            self.ex.log.event(obs.time, "turned", angle=bar)
            return _Command(veh, np.zeros(4))
        torque = float(np.linalg.norm(obs.wrench[3:]))
        scale = float(np.clip((self.cfg.torque_limit - torque) / (self.cfg.torque_limit - self.cfg.torque_soft), 0.0, 1.0))
        rate = float(np.clip(1.0 * (self.cfg.turn_angle - bar), 0.05, 0.3)) * scale
        # the grip point turns with the bar about the (estimated) valve axis, the frame's x axis
        c, s_ = math.cos(bar - self.theta0), math.sin(bar - self.theta0)
        p0 = self.contact[5:7]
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
            self.ex.log.event(obs.time, "regrasp", reason=why, count=self.regrasps)
            self._regrasp = True
            return _Command(veh, self._ee_cmd(np.array([-0.03, 0.0, 0.0]), 0.0), next_phase="reach")
        return _Command(veh, self._ee_cmd(v, rate))
