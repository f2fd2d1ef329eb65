"""Test doubles shared by the executor's and the commands' tests."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from cogskills.execution import RunLog
from cogskills.skills import AttractorDMP
from cogskills.testing import KinematicRobot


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


class ScriptedReachDMP(AttractorDMP):
    """A reach 'DMP' whose velocities are known: servo the tip to ``lat`` across, then forward.

    Every velocity it returns is kept in ``given``, in order.
    """

    def __init__(self, lat=(0.0, 0.025), forward=0.02, roll_rate=0.0):
        super().__init__()
        self.lat = np.asarray(lat, float)
        self.forward = float(forward)
        self.roll_rate = float(roll_rate)
        self.duration_ = 8.0
        self.goal_ = np.zeros(8)
        self.given: list[np.ndarray] = []
        self.rates: list[float] = []

    def reset(self, duration=None):
        return self

    def step(self, x, xd, dt, phase_rate=1.0):
        self.rates.append(float(phase_rate))
        x = np.asarray(x, float)
        v = np.zeros(8)
        err = self.lat - x[5:7]
        v[5:7] = np.clip(1.0 * err, -0.03, 0.03)
        if np.linalg.norm(err) < 0.004:
            v[4] = self.forward
        v[7] = self.roll_rate
        self.given.append(v.copy())
        return x + v * dt, v


def valve_robot(**kw):
    """The kinematic valve robot the valve skill's tests run: the bar at the origin, the hull 2.3 m off."""
    return KinematicRobot(target=(0.0, 0.0, 0.0), wall_x=0.0, vehicle=(-2.3, 0.1, 0.0, 0.0), current=(0, 0, 0), **kw)


class BarBiasedInTurn:
    """Mixin for a kinematic valve robot: its detector reads the bar angle ``BIAS`` (rad) high once
    the tool has met the bar (a slowly varying orientation bias that drifted while the robot
    closed in: the angle seen before the grasp is exact)."""

    BIAS = math.radians(4.0)

    def sense(self):
        obs = super().sense()
        if obs.target_pose is None or self.contact_roll is None:
            return obs
        pose = np.array(obs.target_pose, float)
        pose[3] += self.BIAS
        return dataclasses.replace(obs, target_pose=pose)


def biased_valve_robot(**kw):
    """:func:`valve_robot` whose sensed bar angle is :attr:`BarBiasedInTurn.BIAS` high in the turn."""
    cls = type("BiasedValveRobot", (BarBiasedInTurn, KinematicRobot), {})
    return cls(target=(0.0, 0.0, 0.0), wall_x=0.0, vehicle=(-2.3, 0.1, 0.0, 0.0), current=(0, 0, 0), **kw)


class VGripValveRobot(KinematicRobot):
    """A kinematic valve robot whose V holds the bar: in contact, the bar pulls the tool's tip
    across itself (the V's plates; along the bar the tip is free) like a spring back to the
    offset it had at the grasp; the bar turns with the valve about the true axis ``axis`` (the
    world's y, z; the detected target may sit elsewhere).

    The F/T reading is the force holding the tool, as the simulated wrist reports it (the
    opposite of the bar's force on the tool), in the tool's frame (rolled with the tool).
    """

    def __init__(self, *, axis=(0.0, 0.0), stiffness=400.0, **kw):
        self.axis, self.stiffness = np.asarray(axis, float), float(stiffness)
        super().__init__(**kw)

    def reset(self, seed=None):
        self.c0: float | None = None
        self.c_grasp = 0.0  # the tip's offset across the bar at the last grasp, m
        self.held_at: list[tuple[float, float, float]] = []  # (t, valve, the tip's offset across the bar)
        return super().reset(seed)

    def across(self, p=None, valve=None):
        """The tip's (or the world point ``p``'s, y and z) offset across the bar (at ``valve``, rad;
        by default now) from the last grasp's, m."""
        th = self.valve if valve is None else float(valve)
        p = self.ee[1:3] if p is None else np.asarray(p, float)
        return float((p - self.axis) @ np.array([math.cos(th), math.sin(th)])) - self.c_grasp

    def sense(self):
        obs = super().sense()
        if self.contact_roll is None:
            self.c0 = None
            return obs
        if self.c0 is None:
            self.c_grasp = 0.0
            self.c0 = self.c_grasp = self.across()
        e = self.across()
        self.held_at.append((self.time, self.valve, e))
        wrench = np.array(obs.wrench, float)
        # the tool's y is the across-bar direction (the tool rolls with the bar)
        wrench[1:3] = [self.stiffness * e * math.cos(self.roll - self.valve), 0.0]
        return dataclasses.replace(obs, wrench=wrench)


def vgrip_valve_robot(*, axis=(0.0, 0.0), **kw):
    """:func:`valve_robot` with the V's hold on the bar (:class:`VGripValveRobot`); ``target`` in
    ``kw`` moves the detected valve off the true axis."""
    kw.setdefault("target", (0.0, 0.0, 0.0))
    return VGripValveRobot(axis=axis, wall_x=0.0, vehicle=(-2.3, 0.1, 0.0, 0.0), current=(0, 0, 0), **kw)


class StoppedValveRobot(KinematicRobot):
    """A kinematic valve robot whose valve stops ``stop`` rad past the grasp, holding the gripping
    tool's roll there too; while the tool is told to hold its roll, the arm gives ``give`` rad
    back against the stop (a motor that yields under the valve's reaction)."""

    def __init__(self, *, stop, give=0.003, **kw):
        self.stop, self.give = float(stop), float(give)
        super().__init__(**kw)

    def advance(self, duration):
        hold = self.contact_roll is not None and self.ee_cmd[3] == 0.0
        obs = super().advance(duration)
        if self.contact_roll is not None:
            top = self.contact_roll + self.stop
            if self.roll >= top - 0.001 and hold:  # pressed on the stop
                self.roll = top - self.give
            self.roll = min(self.roll, top)
            self.valve = min(self.valve, self.stop)
            obs = self.sense()
        return obs
