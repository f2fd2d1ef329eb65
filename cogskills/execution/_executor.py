r"""The phase-chain executor: T(a, o, g) = ω_approach → ω_reach → ω_manipulation (002, eq. 11).

Every control tick the executor

1. senses (one :class:`~cogskills.execution.Observation`),
2. interprets it (filtered phase, object and regime from the interpretation
   network, when the memory holds one),
3. probes the memory again when the task or the phase changed (the memory
   falls back to a neighbouring leaf when the cell is empty),
4. synthesises set-points (GMR for the pick skills, the regime-blended p-DMP
   for the valve skill with the estimated current as parameter, a
   torque-limited turning controller once the valve is gripped),
5. applies the safety layer (saturation, NaN guard, per-phase time limit,
   abort rules) and sends the set-points through the Robot protocol.

The reach ends on F/T contact for the valve (001 §2.2.4) and at the grasp
point for the pick task.  Every run fills a :class:`RunLog`.
"""
from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validation import ValidationError, check_array, check_positive
from ..data import Context
from ..labels import ACTIONS, GRASPS, OBJECTS, PHASES
from ._frames import PICK_DOFS, euler_to_matrix, pick_side, tool_roll, wrap
from ._log import RunLog
from ._probe import MemoryProbe, ProbeAnswer
from .robot import Observation, Robot

__all__ = ["Executor", "ExecutorConfig", "RunResult", "SafetyAbort"]

log = logging.getLogger(__name__)

_PHASE_INDEX = {p: i for i, p in enumerate(PHASES.values)}


class SafetyAbort(Exception):
    """Raised inside a tick when the run must stop; ``reason`` says why."""

    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


@dataclass
class ExecutorConfig:
    """Tunable limits of the executor (the safety rules and the controllers' gains).

    Attributes
    ----------
    dt : float
        Control tick, s.
    phase_time_limit : dict of str to float
        Seconds allowed per phase before the run aborts.
    vehicle_speed_limit : tuple of 4 float
        Saturation of (surge, sway, heave, yaw rate) set-points.
    ee_speed_limit, roll_rate_limit : float
        Saturation of the end-effector set-point, m/s and rad/s.
    contact_force : float
        F/T force (N) that ends the valve reach.
    workspace_radius : float
        Abort when the vehicle is farther than this from the target, m.
    target_lost_time : float
        Abort when the target has not been seen for this long, s.
    turn_angle : float
        Desired valve angle, rad.
    torque_soft, torque_limit : float
        F/T torque (N m) where the turning rate starts to drop and reaches 0.
    max_regrasps : int
        Re-reaches allowed after the grip slipped or the contact was lost.
    kind_valve : str
        Model kind of the valve skill: ``"pdmp"`` (the skills package's ParametricDMP),
        ``"regime-dmp"`` (the trainers' blend of group DMPs) or ``"dmp"`` (single strategy).
    use_network : bool
        Interpret each tick with the stored network (logged; drives the object when not given).
    """

    dt: float = 0.1
    phase_time_limit: dict[str, float] = field(default_factory=lambda: {
        "approach": 60.0, "reach": 45.0, "manipulation": 45.0})
    vehicle_speed_limit: tuple[float, float, float, float] = (0.3, 0.2, 0.2, 0.3)
    ee_speed_limit: float = 0.2
    roll_rate_limit: float = 0.8
    contact_force: float = 3.0
    workspace_radius: float = 4.0
    target_lost_time: float = 3.0
    turn_angle: float = math.radians(88.0)
    torque_soft: float = 5.0
    torque_limit: float = 7.5
    max_regrasps: int = 2
    kind_valve: str = "pdmp"
    use_network: bool = True
    #: offset (target frame) from the sensed target point to the valve-frame origin, m
    valve_frame_offset: tuple[float, float, float] = (0.0125, 0.0, 0.0)

    def check(self) -> "ExecutorConfig":
        """Validate every field (raises ValidationError naming it)."""
        check_positive("dt", self.dt)
        for p in PHASES:
            if p not in self.phase_time_limit:
                raise ValidationError(f"phase_time_limit lacks phase {p!r}; give a limit in s for each phase")
            check_positive(f"phase_time_limit[{p!r}]", self.phase_time_limit[p])
        v = check_array("vehicle_speed_limit", self.vehicle_speed_limit, shape=(4,))
        if np.any(v <= 0):
            raise ValidationError("vehicle_speed_limit must be positive on every axis")
        for name in ("ee_speed_limit", "roll_rate_limit", "contact_force", "workspace_radius",
                     "target_lost_time", "turn_angle", "torque_limit"):
            check_positive(name, getattr(self, name))
        if not 0 <= self.torque_soft < self.torque_limit:
            raise ValidationError(
                f"Expected 0 <= torque_soft < torque_limit, got {self.torque_soft}, {self.torque_limit}")
        if self.kind_valve not in ("regime-dmp", "pdmp", "dmp"):
            raise ValidationError(f"kind_valve must be 'regime-dmp', 'pdmp' or 'dmp', got {self.kind_valve!r}")
        return self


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
        Seconds spent per phase.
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


# --------------------------------------------------------------------------- skills
class _ValveSkill:
    """Valve task: p-DMP (or single DMP) approach and guarded reach, torque-limited turning."""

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

    def enter(self, phase: str, obs: Observation) -> None:
        if phase in ("approach", "reach"):
            ans = self.ex.probe_phase(phase, self.cfg.kind_valve)
            self.dmp = ans.model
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
            self.retract = self._regrasp  # after a slip: back off first, then reach again
            self._regrasp = False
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
            xd = self._dmp_velocity(x, dt)
            veh = self._vehicle_cmd(xd[:3], xd[3], obs)
            tgt = np.array([-self.cfg.valve_frame_offset[0], 0.0, 0.0])  # target point, frame coords
            lat = tgt[1:] - x[5:7]
            mis = float(wrap(bar - x[7]))
            v = np.zeros(3)
            v[1:] = np.clip(1.0 * lat, -0.03, 0.03)
            if self.retract:
                v[0] = -0.03
                if x[4] < tgt[0] - 0.08:
                    self.retract = False
            elif np.linalg.norm(lat) < 0.012 and abs(mis) < 0.08:
                v[0] = float(np.clip(xd[4], 0.015, 0.04))
            w = float(np.clip(1.5 * mis, -0.3, 0.3))
            cmd = _Command(veh, self._ee_cmd(v, w))
            if force > self.cfg.contact_force and not self.retract:
                cmd.next_phase = "manipulation"
            elif x[4] > tgt[0] + 0.04:
                self.retract = True  # missed the bar: back off and look again
            return cmd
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
        v = np.array([0.004, *np.clip(1.0 * (self.contact[5:7] - x[5:7]), -0.02, 0.02)])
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


# --------------------------------------------------------------------------- executor
class Executor:
    """Runs the phase chain of one task on a :class:`Robot`.

    Parameters
    ----------
    robot : Robot
        Anything implementing the protocol (the simulated I-AUV, a test double).
    memory : SkillMemory or MemoryProbe
        Where the skills come from (read through the trainers' manifest).
    action, grasp : str
        The task given by the operator.
    object : str, optional
        The object; interpreted from the sensed features each tick when omitted.
    regime : array-like, shape (3,), optional
        Estimated current force (N), the p-DMP parameter.
    config : ExecutorConfig, optional
    meta : dict, optional
        Copied into the log.
    """

    def __init__(self, robot: Robot, memory: Any, *, action: str, grasp: str, object: str | None = None,
                 regime: ArrayLike | None = None, config: ExecutorConfig | None = None,
                 meta: Mapping[str, Any] | None = None) -> None:
        if not isinstance(robot, Robot):
            raise ValidationError(
                f"robot must implement cogskills.execution.Robot (sense, advance, command_*), "
                f"got {type(robot).__name__}")
        ACTIONS.check(action)
        GRASPS.check(grasp)
        if object is not None:
            OBJECTS.check(object)
        self.robot = robot
        self.probe = memory if isinstance(memory, MemoryProbe) else MemoryProbe(memory)
        self.config = (config or ExecutorConfig()).check()
        self.regime = None if regime is None else check_array("regime", regime, shape=(3,))
        self.given_object = object
        self.task = Context(action, object or "", grasp, "approach")
        self.network = self.probe.network_for(action) if self.config.use_network else None
        self.filter = None
        if self.network is not None:
            from ..interpretation import PhaseFilter

            self.filter = PhaseFilter(self.network, given={"action": action})
        self.log = RunLog({"action": action, "grasp": grasp, "object": object,
                           "regime": None if self.regime is None else self.regime.tolist(),
                           "kind_valve": self.config.kind_valve, **dict(meta or {})})
        self.target = _TargetTrack()
        self.filtered_phase: str | None = None
        self.phase_confidence = 0.0
        self.interpreted: dict[str, str] = {}
        self.answers: list[dict[str, Any]] = []
        self.skill = _ValveSkill(self) if action == "valve-turn" else _PickSkill(self)
        self.phase_t0 = 0.0

    # ------------------------------------------------------------ memory
    def probe_phase(self, phase: str, kind: str) -> ProbeAnswer:
        """Ask the memory for the current task's skill of ``phase`` (logged)."""
        obj = self.given_object or self.interpreted.get("object")
        if obj is None:
            raise SafetyAbort("object unknown: no object given and no interpretation network")
        ctx = Context(self.task.action, obj, self.task.grasp, phase)
        try:
            ans = self.probe.query(ctx, kind)
        except LookupError as exc:
            raise SafetyAbort(f"no skill: {str(exc).splitlines()[0]}") from None
        js = ans.to_json()
        self.answers.append(js)
        self.log.event(self.robot.time, "memory", **js)
        return ans

    # ------------------------------------------------------------ interpretation
    def _interpret(self, obs: Observation) -> None:
        if self.filter is None:
            return
        ev: dict[str, Any] = {}
        dims = self.network.feature_dims
        if "theta" in dims:
            ev["theta"] = np.asarray(obs.joint_positions[: dims["theta"]], float)
        if "laser" in dims and obs.laser is not None and obs.laser.size == dims["laser"]:
            ev["laser"] = np.asarray(obs.laser, float)
        if "distance" in dims and np.isfinite(obs.distance):
            ev["distance"] = np.array([obs.distance])
        if "current" in dims:
            c = obs.current if obs.current is not None else self.regime
            if c is not None:
                ev["current"] = np.asarray(c, float)
        try:
            res = self.filter.update(ev)
        except ValidationError:
            self.filter.reset()
            return
        self.interpreted = dict(res.map)
        post = res.posteriors["phase"]
        self.filtered_phase = res.map["phase"]
        self.phase_confidence = float(post[self.filtered_phase])
        self._post = [float(post.get(p, np.nan)) for p in PHASES]

    # ------------------------------------------------------------ safety
    def _saturate(self, cmd: _Command) -> _Command:
        lim = np.asarray(self.config.vehicle_speed_limit, float)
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
                if n > self.config.ee_speed_limit:
                    v[:3] *= self.config.ee_speed_limit / n
                v[3] = float(np.clip(v[3], -self.config.roll_rate_limit, self.config.roll_rate_limit))
            setattr(cmd, name, v)
        return cmd

    def _check(self, obs: Observation, phase: str, tp: float) -> None:
        for name in ("vehicle_pose", "ee_pose", "joint_positions", "wrench"):
            if not np.all(np.isfinite(getattr(obs, name))):
                raise SafetyAbort(f"NaN guard: sensed {name} is not finite")
        if obs.time - self.target.last_seen > self.config.target_lost_time:
            raise SafetyAbort(f"target lost for more than {self.config.target_lost_time:g} s")
        if tp > self.config.phase_time_limit[phase]:
            raise SafetyAbort(f"time limit of phase {phase} ({self.config.phase_time_limit[phase]:g} s)")
        if self.target.pos is not None and \
                np.linalg.norm(obs.vehicle_pose[:3] - self.target.pos) > self.config.workspace_radius:
            raise SafetyAbort(f"vehicle pushed out of the workspace (> {self.config.workspace_radius:g} m "
                              f"from the target)")

    def _send(self, cmd: _Command) -> None:
        if cmd.vehicle is not None:
            self.robot.command_vehicle(cmd.vehicle)
        if cmd.ee is not None:
            self.robot.command_end_effector(cmd.ee)
        if cmd.gripper is not None:
            self.robot.command_gripper(cmd.gripper)

    def _stop(self) -> None:
        try:
            self.robot.command_vehicle(np.zeros(4))
            self.robot.command_end_effector(np.zeros(4))
        except Exception:  # pragma: no cover - a failing robot at shutdown
            log.exception("could not stop the robot")

    # ------------------------------------------------------------ the loop
    def run(self, max_time: float | None = None) -> RunResult:
        """Run the chain until it completes or aborts; returns the result with its log."""
        cfg = self.config
        max_time = sum(cfg.phase_time_limit.values()) if max_time is None else check_positive("max_time", max_time)
        obs = self.robot.sense()
        t_start = obs.time
        self.target.update(obs)
        self._post = [math.nan] * 3
        self._interpret(obs)
        phase = "approach"
        times = {p: 0.0 for p in PHASES}
        reason = "completed"
        completed = False
        try:
            if self.target.pos is None:
                raise SafetyAbort("target not seen at the start")
            self.phase_t0 = obs.time
            self.log.event(obs.time, "phase", phase=phase)
            self.skill.enter(phase, obs)
            while True:
                tp = obs.time - self.phase_t0
                self._check(obs, phase, tp)
                if obs.time - t_start > max_time:
                    raise SafetyAbort(f"total time limit ({max_time:g} s)")
                cmd = self._saturate(self.skill.command(phase, obs, tp))
                self._send(cmd)
                self._record(obs, phase, cmd)
                if cmd.done:
                    completed = True
                    break
                if cmd.next_phase is not None and cmd.next_phase != phase:
                    times[phase] += obs.time - self.phase_t0
                    phase = cmd.next_phase
                    self.phase_t0 = obs.time
                    self.log.event(obs.time, "phase", phase=phase, filtered=self.filtered_phase)
                    self.skill.enter(phase, obs)
                obs = self.robot.advance(cfg.dt)
                self.target.update(obs)
                self._interpret(obs)
        except SafetyAbort as exc:
            reason = exc.reason
            self.log.event(obs.time, "abort", reason=reason, phase=phase)
        times[phase] += obs.time - self.phase_t0
        self._stop()
        self.log.outcome = {"completed": completed, "reason": reason, "phase_times": times,
                            "interpreted": self.interpreted}
        return RunResult(completed, reason, times, self.answers, self.log)

    def _record(self, obs: Observation, phase: str, cmd: _Command) -> None:
        x = self.skill.state(obs) if isinstance(self.skill, _ValveSkill) else None
        self.log.tick(
            t=obs.time, phase=_PHASE_INDEX[phase],
            phase_filtered=_PHASE_INDEX.get(self.filtered_phase, math.nan) if self.filtered_phase else math.nan,
            phase_posterior=self._post, vehicle_pose=obs.vehicle_pose, ee_pose=obs.ee_pose,
            joints=obs.joint_positions[:4], wrench=obs.wrench, distance=obs.distance,
            target=self.target.pos, x=x, cmd_vehicle=cmd.vehicle, cmd_ee=cmd.ee,
            cmd_gripper=None if cmd.gripper is None else float(cmd.gripper),
        )
