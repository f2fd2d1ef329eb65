r"""The pick-up / push skill: GMR tip path per phase, re-targeted on the sensed grasp point.

Pick-up: the GMR mean tip path of each phase (relative to the grasp point,
mirrored to the task's side) is replayed in ``duration_mean`` seconds from
the current tip, blended onto the sensed grasp point.

Push (``docs/autonomy.md``, "pick skill: push"): the reach and the push are
turned onto the sensed object's axis and the push is closed on the tracked
target.

* *Axis*: the target of a push is a point on the object's centre line behind
  the face to push, and the target pose carries the object's orientation; of
  the object's horizontal axes :math:`\pm x_o, \pm y_o` the one nearest the
  asked direction :math:`n` (forward or to the side) is the push axis
  :math:`u`, and the demonstrated reach and push paths are rotated by the
  angle :math:`\psi` from :math:`n` to :math:`u` (|ψ| ≤ 0.45 rad) about the
  target, so the jaw pushes through the object's centre and not past it.
  :math:`\psi` is sensed when the reach starts, before the jaw touches the
  object (the contact can turn a stone by 0.1 rad).
* *No sideways servo on the target*: the target point lies behind the
  object, so when the object turns the point swings to the side that
  pushing on turns it further; following it is positive feedback (measured:
  stones spun away).  The jaw holds the turned path instead.
* *Roll*: a push servoes the roll joint on the GMR of ``theta[3]`` (the
  demonstrated roll, θ_i = f(t) of Santos eq. 2, mirrored to the side); the
  jaw's roll changes how it meets a round stone.
* *Distance*: the demonstrated push length :math:`D` is the GMR path's
  largest advance along :math:`n`.  When the path reaches that point the
  phase clock holds and the jaw keeps pushing along :math:`u` at the
  demonstrated mean speed until the sensed target has moved
  :math:`D - g` along :math:`u` (:math:`g`: the tip's free travel before the
  target started to move, measured at run time), or the push has been
  extended by :math:`D/2`, or the arm stalls (the tip lags the set-point by
  more than 5 cm).  Then the clock resumes (the demonstrated rise).
"""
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

#: largest turn of a push path onto the sensed object axis, rad
PUSH_MAX_TURN = 0.45
#: sensed target displacement that counts as "the object started to move", m
PUSH_MOVED = 0.01
#: the push is extended by at most this fraction of the demonstrated push length
PUSH_MAX_EXTENSION = 0.5
#: the push extension stops when the tip lags its set-point by more than this, m
PUSH_STALL = 0.05


def push_axis(target_angles: NDArray[np.float64], nominal: NDArray[np.float64]) -> NDArray[np.float64]:
    r"""The object's horizontal axis (3,) nearest the asked push direction.

    Parameters
    ----------
    target_angles : ndarray, shape (3,)
        Sensed roll, pitch, yaw of the target (the object's frame).
    nominal : ndarray, shape (3,)
        Horizontal unit vector of the asked push direction (world).

    Returns
    -------
    ndarray, shape (3,)
        Horizontal unit vector, one of :math:`\pm x_o, \pm y_o` projected on
        the horizontal plane, with the largest dot product with ``nominal``.
    """
    r = euler_to_matrix(np.asarray(target_angles, float))
    best, score = np.asarray(nominal, float), -math.inf
    for col in (0, 1):
        a = np.array([r[0, col], r[1, col], 0.0])
        n = float(np.linalg.norm(a))
        if n < 1e-6:
            continue
        a /= n
        for sgn in (1.0, -1.0):
            c = float(sgn * a @ nominal)
            if c > score:
                best, score = sgn * a, c
    return best


def signed_angle(a: NDArray[np.float64], b: NDArray[np.float64]) -> float:
    """Angle (rad) turning horizontal vector ``a`` onto ``b`` about +z."""
    return math.atan2(float(a[0] * b[1] - a[1] * b[0]), float(a[0] * b[0] + a[1] * b[1]))


class _PushState:
    """Book-keeping of one closed-loop push (manipulation phase of a push)."""

    def __init__(self, tip: NDArray[np.float64], target: NDArray[np.float64], axis: NDArray[np.float64],
                 length: float, s_end: float, speed: float) -> None:
        self.tip0 = np.array(tip, float)
        self.target0 = np.array(target, float)
        self.axis = np.array(axis, float)
        self.length = float(length)        # demonstrated push length D, m
        self.s_end = float(s_end)          # phase fraction where the demonstrated push ends
        self.speed = float(speed)          # demonstrated mean push speed, m/s
        self.gap: float | None = None      # free travel before the target moved, m
        self.extension = 0.0               # extra push along the axis, m
        self.finished = False              # the push part is over (the rise follows)
        self.stop_reason = ""

    def moved(self, target: NDArray[np.float64]) -> float:
        """Sensed target displacement along the push axis, m."""
        return float((np.asarray(target, float) - self.target0) @ self.axis)

    def travelled(self, tip: NDArray[np.float64]) -> float:
        """Tip travel along the push axis, m."""
        return float((np.asarray(tip, float) - self.tip0) @ self.axis)

    def goal(self) -> float:
        """Target displacement that ends the push: ``D - gap`` (``D`` before contact is seen)."""
        return self.length - (self.gap if self.gap is not None else 0.0)

    def observe(self, tip: NDArray[np.float64], target: NDArray[np.float64]) -> None:
        """Note the free travel when the target first moves."""
        if self.gap is None and self.moved(target) >= PUSH_MOVED:
            self.gap = max(0.0, self.travelled(tip) - self.moved(target))

    def should_extend(self, tip: NDArray[np.float64], target: NDArray[np.float64],
                      setpoint: NDArray[np.float64]) -> bool:
        """The stopping rule, asked once the demonstrated push is played: push on?"""
        if self.finished:
            return False
        if self.moved(target) >= self.goal():
            self.stop_reason = "distance"
        elif self.extension >= PUSH_MAX_EXTENSION * self.length:
            self.stop_reason = "extension limit"
        elif self.extension > 0 and float(np.linalg.norm(np.asarray(setpoint) - tip)) > PUSH_STALL:
            self.stop_reason = "stalled"
        else:
            return True
        self.finished = True
        return False


class _PickSkill:
    """Pick-up / push: GMR tip path per phase, re-targeted on the sensed grasp point."""

    def __init__(self, ex: "Executor") -> None:
        self.ex = ex
        self.cfg = ex.config
        self.ref: NDArray[np.float64] | None = None
        self.T = 1.0
        self.g = np.zeros(3)
        self.S = np.ones(3)
        self.R = np.eye(3)
        self.p0 = np.zeros(3)
        self.wait = 0.0
        self.settle = 0.0
        self.pin_end = False
        self.clock = 0.0
        self.push: _PushState | None = None
        self.roll_ref: NDArray[np.float64] | None = None
        self.psi: float | None = None  # turn of a push path onto the object axis, rad

    # ------------------------------------------------------------ push geometry
    def _nominal(self, obs: Observation) -> NDArray[np.float64]:
        """Asked push direction (world, horizontal): forward, or to the task's side."""
        local = np.array([1.0, 0.0, 0.0]) if self.ex.task.grasp == "front" else np.array([0.0, self.S[1], 0.0])
        return _rz(float(obs.vehicle_pose[5])) @ local

    def _axis(self, obs: Observation) -> NDArray[np.float64]:
        return push_axis(self.ex.target.angles, self._nominal(obs))

    def enter(self, phase: str, obs: Observation) -> None:
        ans = self.ex.probe_phase(phase, "gmm")
        skill = ans.model
        outs = list(skill.outputs_)
        idx = [outs.index(n) for n in PICK_DOFS]
        s = np.linspace(0.0, 1.0, 201)[:, None]
        pred = skill.predict(s)
        self.ref = pred[:, idx]
        # the demonstrated roll joint angle (canonical side), held by a push
        self.roll_ref = pred[:, outs.index("theta[3]")] if "theta[3]" in outs else None
        self.T = float((ans.metrics or {}).get("duration_mean", 3.0))
        is_push = self.ex.task.action == "push"
        if phase != "manipulation" or not is_push:
            self.g = np.array(self.ex.target.pos, float)
        yaw = float(obs.vehicle_pose[5])
        y_rel = float((_rz(yaw).T @ (self.g - obs.vehicle_pose[:3]))[1])
        self.S = np.array([1.0, pick_side(self.ex.task.grasp, self.ex.task.action, y_rel), 1.0])
        self.p0 = np.array(obs.ee_pose[:3], float)
        self.pin_end = phase == "reach"
        self.wait = 1.0 if (phase == "manipulation" and not is_push) else 0.0
        self.settle = 0.0
        self.clock = 0.0
        self.R = np.eye(3)
        self.push = None
        if is_push and phase in ("reach", "manipulation"):
            nominal = self._nominal(obs)
            if phase == "reach" or self.psi is None:  # sensed before the jaw touches the object
                axis = self._axis(obs)
                self.psi = float(np.clip(signed_angle(nominal, axis), -PUSH_MAX_TURN, PUSH_MAX_TURN))
            psi = self.psi
            self.R = _rz(psi)
            if phase == "manipulation":
                self.g = self.p0 - self.S * self.ref[0]  # the path starts at the contact, here
                adv = (self.S * (self.ref - self.ref[0])) @ nominal
                i_end = int(np.argmax(adv))
                length = float(adv[i_end])
                s_end = i_end / (self.ref.shape[0] - 1)
                speed = length / max(s_end * self.T, self.cfg.dt)
                self.push = _PushState(self.p0, self.ex.target.pos, self.R @ nominal, length, s_end, speed)
                self.ex.log.event(obs.time, "push", axis_turn=psi, length=length, speed=speed)

    def _ref(self, tp: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        n = self.ref.shape[0] - 1
        s = min(max(tp / self.T, 0.0), 1.0)
        f = s * n
        i = min(int(f), n - 1)
        a = f - i
        rel = (1 - a) * self.ref[i] + a * self.ref[i + 1]
        drel = (self.ref[i + 1] - self.ref[i]) * n / self.T if s < 1.0 else np.zeros(3)
        R = self.R
        off = self.p0 - self.g - R @ (self.S * self.ref[0])
        b = _smooth(s)
        db = (30 * s * s * (1 - s) ** 2) / self.T if s < 1.0 else 0.0
        p = self.g + R @ (self.S * rel) + off * (1 - b)
        v = R @ (self.S * drel) - off * db
        if self.pin_end:  # the reach ends on the grasp point itself (d = 0)
            end = R @ (self.S * self.ref[-1])
            p = p - end * b
            v = v - end * db
        return p, v

    def _push_roll_rate(self, obs: Observation, t_path: float) -> float:
        """A push holds the jaw at the demonstrated roll joint angle (GMR of theta[3] over s)."""
        if self.roll_ref is None or obs.joint_positions.size < 4:
            return 0.0
        n = self.roll_ref.shape[0] - 1
        want = self.S[1] * float(np.interp(min(max(t_path / self.T, 0.0), 1.0) * n, np.arange(n + 1), self.roll_ref))
        return float(np.clip(2.0 * (want - float(obs.joint_positions[3])), -0.8, 0.8))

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

    def _push_setpoint(self, obs: Observation) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Set-point and feed-forward velocity of the closed-loop push."""
        ps = self.push
        tip = np.asarray(obs.ee_pose[:3], float)
        tgt = np.asarray(self.ex.target.pos, float)
        ps.observe(tip, tgt)
        hold = self.clock >= ps.s_end * self.T and not ps.finished
        if hold:
            p, _ = self._ref(ps.s_end * self.T)
            p = p + ps.axis * ps.extension
            if ps.should_extend(tip, tgt, p):
                ps.extension += ps.speed * self.cfg.dt
                return p + ps.axis * ps.speed * self.cfg.dt, ps.axis * ps.speed
            self.ex.log.event(obs.time, "push end", reason=ps.stop_reason, moved=ps.moved(tgt),
                              goal=ps.goal(), extension=ps.extension)
        p, v = self._ref(self.clock)
        self.clock += self.cfg.dt
        return p + ps.axis * ps.extension, v

    def command(self, phase: str, obs: Observation, tp: float) -> _Command:
        act = self.ex.task.action
        grip = True if (act == "push" or phase == "manipulation") else False
        if self.wait > 0:
            self.wait -= self.cfg.dt
            self.p0 = np.array(obs.ee_pose[:3], float)
            self.ex.phase_t0 = obs.time  # the lift starts when the jaw has closed
            return _Command(ee=np.array([0, 0, 0, self._roll_rate(obs)]), gripper=grip)
        kp = 3.0
        tip = np.asarray(obs.ee_pose[:3], float)
        if self.push is not None:
            p, v = self._push_setpoint(obs)
            t_path = self.clock
        else:
            p, v = self._ref(tp)
            t_path = tp
        vel = v + kp * (p - tip)
        vmax = 0.08 if phase == "reach" else self.cfg.ee_speed_limit
        n = float(np.linalg.norm(vel))
        if n > vmax:
            vel *= vmax / n
        w = self._push_roll_rate(obs, t_path) if act == "push" else self._roll_rate(obs)
        cmd = _Command(ee=np.array([*vel, w]), gripper=grip)
        err = float(np.linalg.norm(p - tip))
        if t_path >= self.T:
            self.settle += self.cfg.dt
            if err < 0.006 or self.settle > (2.0 if phase == "reach" else 1.0):
                if phase == "manipulation":
                    cmd.done = True
                else:
                    cmd.next_phase = "reach" if phase == "approach" else "manipulation"
        return cmd
