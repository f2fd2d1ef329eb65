r"""A simulated person at the gamepad: the stand-in pilot of headless tests, demos and CI.

Nobody sits at a gamepad in continuous integration, yet the path from a
person's input to the memory and on to an autonomous run has to be
exercised.  :class:`SimulatedOperator` is an :class:`InputDevice` that acts
like a person watching the screen: it sees what the monitor and the camera
show (the sensed target estimate, the distance, the contact), reacts after a
delay, moves the sticks within their full scale with a seeded tremor and
hesitates now and then.  Recorded through :class:`InputRecorder`, its input
becomes a script that replays exactly like a person's recording.

It is a pilot, not the scripted expert: it commands velocities through the
same :class:`Command` as a gamepad (no joint-space moves, no access to the
world's state beyond what a person sees), its paths are the ones a
proportional "move toward what I see" hand makes, and its style
(``speed``, ``tremor``, ``delay``, ``pauses``, ``detour``) makes slow,
hesitant or roundabout demonstrations, the outliers a real group of users
produces.

Valve: drive the vehicle perpendicular in front of the valve (arm as it
is), line the tool up with the bar, move in until the F/T contact, turn the
tool's roll until the bar reads a quarter turn, back off.  Pick-up: open
the jaw, bring it in front of the grasp point along the grasp's approach,
move onto it, close, lift.
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque
from typing import Any

import numpy as np
from numpy.typing import NDArray

from cogskills.execution import TargetFilter, jaw_roll_error
from cogskills.execution.robot import Observation
from cogskills.geometry import euler_to_matrix, rot_z, wrap_angle
from cogskills.validation import ValidationError

from ._command import FULL_SCALE_TOOL, FULL_SCALE_VEHICLE, Command

__all__ = ["SimulatedOperator"]

#: stick deflections below this are read as released (the pad's dead zone)
_DEADZONE = 0.04


def _cap(v: NDArray[np.float64], vmax: float) -> NDArray[np.float64]:
    n = float(np.linalg.norm(v))
    return v * (vmax / n) if n > vmax else v


class _View:
    """What a person makes of the camera picture: the target fused over time.

    A pilot does not jump to every new detection; the picture is watched
    for a while, a glitch is ignored.  The view is the robot's own
    :class:`~cogskills.execution.TargetFilter` over the detections the
    screen shows.
    """

    def __init__(self, obs: Observation) -> None:
        self.filter = TargetFilter()
        if obs.target_pose is not None:  # the picture on screen when the attempt starts
            self.filter.update(
                dataclasses.replace(obs, detections=tuple(dataclasses.replace(d, new=True) for d in obs.detections))
            )
        if self.filter.pos is None:
            raise ValidationError("the simulated operator cannot see the target at the start")

    def update(self, obs: Observation) -> None:
        self.filter.update(obs)

    @property
    def position(self) -> NDArray[np.float64]:
        return np.array(self.filter.pos, float)

    @property
    def angles(self) -> NDArray[np.float64]:
        return np.array(self.filter.angles, float)


class _Intent:
    """What the operator wants this tick: velocities (vehicle body, tool in the world), gripper, done."""

    __slots__ = ("vehicle", "tool_world", "roll", "gripper", "done")

    def __init__(self) -> None:
        self.vehicle = np.zeros(4)
        self.tool_world = np.zeros(3)
        self.roll = 0.0
        self.gripper: bool | None = None
        self.done = False


class _ValvePlan:
    """Perpendicular approach, aligned reach to contact, roll the bar a quarter turn, back off."""

    def __init__(self, world: Any, obs: Observation, speed: float, detour: float, rng: np.random.Generator) -> None:
        from scenarios._pilot import PoseController

        self.w = world
        self.speed = speed
        self.q0 = np.asarray(obs.joint_positions[:4], float).copy()
        self.view = _View(obs)
        self.target = self.view.position
        self.pose = PoseController()
        self.hold = PoseController(kp=(0.5, 0.5, 0.5, 0.8))
        self.state = "approach"
        self.settled = 0.0
        self.goal = self._standoff()
        start = np.array([*obs.vehicle_pose[:3], obs.vehicle_pose[5]])
        self.via: NDArray[np.float64] | None = None
        if detour > 0:
            self.via = 0.5 * (start + self.goal)
            self.via[1:3] += detour * rng.choice([-1.0, 1.0]) * np.array([1.0, 0.4])
        self.contact_p = np.zeros(3)
        self.roll0 = 0.0
        self.until = 0.0
        self.reach_speed = 0.025 * speed
        self.roll_rate = 0.25 * speed
        self.stall_p = np.zeros(3)
        self.stall_t = 0.0

    def _standoff(self) -> NDArray[np.float64]:
        from scenarios.expert import ValveExpert

        # the tip 8 cm in front of the bar: the arm reaches the rest without stretching out
        return ValveExpert.standoff(self.w, self.target, 0.0, self.q0, np.array([0.04, 0.0, 0.0]))

    def step(self, t: float, obs: Observation, reading: Any, dt: float) -> _Intent:
        w, out = self.w, _Intent()
        self.view.update(obs)
        self.target = self.view.position
        bar = float(self.view.angles[0])
        tip_v = w.to_valve_frame(obs.ee_pose[:3])
        tgt_v = w.to_valve_frame(self.target)
        phi = w.tool_roll(euler_to_matrix(obs.ee_pose[3:]))
        pose4 = np.array([*obs.vehicle_pose[:3], obs.vehicle_pose[5]])
        v_v = np.zeros(3)
        roll = 0.0
        if self.state == "approach":
            self.goal = self._standoff()
            aim = self.via if self.via is not None else self.goal
            if self.via is not None and np.linalg.norm(pose4[:3] - self.via[:3]) < 0.25:
                self.via = None
            out.vehicle = self.pose(obs.vehicle_pose, aim, self.speed)
            err = self.goal - pose4
            err[3] = wrap_angle(err[3])
            ok = self.via is None and np.linalg.norm(err[:3]) < 0.04 and abs(err[3]) < 0.05
            self.settled = self.settled + dt if ok else 0.0
            if self.settled >= 1.0:
                self.state, self.hold_pose = "reach", self.goal.copy()
            return out
        # the sticks drive the tool now; the pilot corrects the vehicle only when it has drifted
        drift = self.hold_pose - pose4
        drift[3] = wrap_angle(drift[3])
        if np.linalg.norm(drift[:3]) > 0.03 or abs(drift[3]) > 0.05:
            out.vehicle = self.hold(obs.vehicle_pose, self.hold_pose)
        if self.state == "reach":
            lat = tgt_v[1:] - tip_v[1:]
            v_v[1:] = np.clip(1.0 * lat, -0.03, 0.03)
            mis = wrap_angle(bar - phi)
            if np.linalg.norm(lat) < 0.012 and abs(mis) < 0.08:
                v_v[0] = self.reach_speed
            roll = float(np.clip(1.5 * mis, -0.3, 0.3))
            if reading.contact:
                self.state, self.contact_p, self.roll0 = "turn", tip_v.copy(), phi
            elif tip_v[0] > tgt_v[0] + 0.04:
                self.state = "retract"
            elif np.linalg.norm(tip_v - self.stall_p) > 0.005:
                self.stall_p, self.stall_t = tip_v.copy(), t
            elif t - self.stall_t > 1.5:
                # the arm does not get the tip there (the edge of its workspace): move the
                # vehicle by what is missing, as a pilot would
                miss = np.array([max(tgt_v[0] - tip_v[0] - 0.03, 0.0), *(tgt_v[1:] - tip_v[1:])])
                self.hold_pose[:3] += w.valve_rotation @ miss
                self.stall_t = t
        elif self.state == "turn":
            v_v = np.array([0.004, *np.clip(self.contact_p[1:] - tip_v[1:], -0.02, 0.02)])
            roll = self.roll_rate
            if bar >= math.radians(88.0):
                self.state, self.until = "retreat", t + 3.0
            elif phi - self.roll0 > bar + 0.35 or phi - self.roll0 > 1.9:
                self.state = "retract"  # the grip slipped: back off and reach again
        elif self.state == "retract":
            v_v[0] = -0.03
            roll = float(np.clip(1.5 * wrap_angle(bar - phi), -0.3, 0.3))
            if tip_v[0] < tgt_v[0] - 0.08:
                self.state = "reach"
        elif self.state == "retreat":
            v_v[0] = -0.03
            out.done = t >= self.until
        out.tool_world = w.valve_rotation @ v_v
        out.roll = roll
        return out


class _PickPlan:
    """Open, in front of the grasp point along the approach, onto it, close, lift."""

    def __init__(self, world: Any, obs: Observation, speed: float, detour: float, rng: np.random.Generator) -> None:
        if world.action != "pick-up":
            raise ValidationError(
                f"the simulated operator demonstrates pick-ups, not {world.action!r}; "
                f"use a gamepad or the keyboard for a push"
            )
        self.w = world
        self.speed = speed
        self.approach = np.asarray(world.approach, float)
        self.view = _View(obs)
        self.target = self.view.position
        self.back = 0.14 + float(rng.uniform(0.0, 0.03))
        self.lift = 0.2 + float(rng.uniform(0.0, 0.04))
        self.state = "open"
        self.t_state = 0.0
        self.via: NDArray[np.float64] | None = None
        if detour > 0:
            side = np.cross(self.approach, [0.0, 0.0, 1.0])
            norm = float(np.linalg.norm(side))
            side = side / norm if norm > 1e-6 else np.array([0.0, 1.0, 0.0])
            tip0 = np.asarray(obs.ee_pose[:3], float)
            self.via = 0.5 * (tip0 + self._pre()) + detour * (
                side * rng.choice([-1.0, 1.0]) + np.array([0.0, 0.0, 0.5])
            )
        self.goal = np.zeros(3)
        self.closed = False

    def _pre(self) -> NDArray[np.float64]:
        pre: NDArray[np.float64] = self.target - self.approach * self.back
        if self.w.grasp != "top":
            pre = pre + np.array([0.0, 0.0, 0.03])
        return pre

    def _roll(self, obs: Observation) -> float:
        """Turn the jaw so its fingers close across the object's narrow side (as it looks)."""
        err = jaw_roll_error(obs.ee_pose[3:6], float(self.view.angles[2]))
        return float(np.clip(2.0 * err, -0.5, 0.5))

    def step(self, t: float, obs: Observation, reading: Any, dt: float) -> _Intent:
        out = _Intent()
        if self.state in ("open", "via", "pre", "onto"):  # the jaw hides the object from then on
            self.view.update(obs)
            self.target = self.view.position
        tip = np.asarray(obs.ee_pose[:3], float)
        since = t - self.t_state

        def to(state: str) -> None:
            self.state, self.t_state = state, t

        vmax = 0.08 * self.speed
        if self.state == "open":
            out.gripper = False
            to("via" if self.via is not None else "pre")
            return out
        if self.state == "via":
            self.goal = self.via if self.via is not None else self._pre()
            if np.linalg.norm(self.goal - tip) < 0.03:
                to("pre")
        elif self.state == "pre":
            self.goal = self._pre()
            if np.linalg.norm(self.goal - tip) < 0.01 or since > 12.0 / self.speed:
                to("onto")
        elif self.state == "onto":
            self.goal = self.target
            vmax = 0.04 * self.speed
            if np.linalg.norm(self.goal - tip) < 0.006 or since > 8.0 / self.speed:
                to("close")
        elif self.state == "close":
            self.goal = tip
            if not self.closed:
                out.gripper = self.closed = True
            if since >= 1.0 / self.speed:
                self.goal = tip + np.array([0.0, 0.0, self.lift])
                to("lift")
        elif self.state == "lift":
            vmax = 0.06 * self.speed
            if np.linalg.norm(self.goal - tip) < 0.015 or since > 8.0 / self.speed:
                to("hold")
        elif self.state == "hold":
            out.done = since >= 0.6
            return out
        if self.state != "close":
            out.tool_world = _cap(2.5 * (self.goal - tip), vmax)
        out.roll = self._roll(obs)
        return out


class SimulatedOperator:
    """A seeded stand-in for a person at the gamepad (see the module documentation).

    Parameters
    ----------
    seed : int
        Seed of the tremor, the hesitations and the small choices.
    speed : float
        How fast the operator moves, relative to a confident pilot (1).
    tremor : float
        Standard deviation of the stick deflection's tremor (fraction of
        the full scale) while a stick is held.
    delay : float
        Reaction time, s: the operator acts on what was on screen this long ago.
    pauses : int
        Number of hesitations (0.5-1.5 s with the sticks released) in the
        first 30 s.
    detour : float
        Size of a roundabout first leg of the approach, m (0: straight).
    """

    name = "simulated"

    def __init__(
        self,
        seed: int = 0,
        *,
        speed: float = 1.0,
        tremor: float = 0.03,
        delay: float = 0.2,
        pauses: int = 1,
        detour: float = 0.0,
    ) -> None:
        if not speed > 0:
            raise ValidationError(f"Expected a positive speed, got {speed!r}")
        if tremor < 0 or delay < 0 or detour < 0:
            raise ValidationError(f"Expected tremor, delay and detour >= 0, got {tremor!r}, {delay!r}, {detour!r}")
        if isinstance(pauses, bool) or int(pauses) != pauses or pauses < 0:
            raise ValidationError(f"Expected pauses as a count >= 0, got {pauses!r}")
        self.seed = int(seed)
        self.speed, self.tremor, self.delay = float(speed), float(tremor), float(delay)
        self.pauses, self.detour = int(pauses), float(detour)
        self._plan: Any = None

    def start(self, world: Any, dt: float) -> None:
        """Look at the world: which task, where the target is; plan the hesitations."""
        self.world, self.dt = world, float(dt)
        self.rng = np.random.default_rng([self.seed, 29])
        at = np.sort(self.rng.uniform(2.0, 30.0, self.pauses))
        self._pauses = [(float(a), float(a + self.rng.uniform(0.5, 1.5))) for a in at]
        self._seen: deque[tuple[Observation, Any]] = deque(maxlen=max(1, int(round(self.delay / self.dt))) + 1)
        self._plan = None

    def _make_plan(self, obs: Observation) -> Any:
        kind = _ValvePlan if hasattr(self.world, "valve_origin") else _PickPlan
        return kind(self.world, obs, self.speed, self.detour, self.rng)

    def poll(self, t: float, obs: Observation, reading: Any) -> Command:
        """The sticks and buttons of this tick."""
        self._seen.append((obs, reading))
        seen, seen_reading = self._seen[0]
        if self._plan is None:
            self._plan = self._make_plan(seen)
        if any(a <= t < b for a, b in self._pauses) and self._plan.state not in ("open", "close", "turn"):
            return Command()
        want = self._plan.step(t, seen, seen_reading, self.dt)
        yaw = float(obs.vehicle_pose[5])
        tool = np.concatenate([rot_z(-yaw) @ want.tool_world, [want.roll]])
        vehicle = self._stick(want.vehicle, np.asarray(FULL_SCALE_VEHICLE))
        tool = self._stick(tool, np.asarray(FULL_SCALE_TOOL))
        return Command(vehicle, tool, want.gripper, done=want.done)

    def _stick(self, v: NDArray[np.float64], scale: NDArray[np.float64]) -> NDArray[np.float64]:
        """What a hand on a stick gives for the wanted velocity ``v``: bounded, trembling, dead-zoned."""
        a = np.clip(v / scale, -1.0, 1.0)
        held = np.abs(a) > 0
        a = np.where(held, a + self.rng.normal(0.0, self.tremor, a.shape), 0.0)
        a = np.clip(a, -1.0, 1.0)
        a[np.abs(a) < _DEADZONE] = 0.0
        return a * scale

    def feedback(self, reading: Any) -> None:
        """The operator sees the monitor through :meth:`poll`; nothing more to do."""

    def close(self) -> None:
        """Nothing to release."""
