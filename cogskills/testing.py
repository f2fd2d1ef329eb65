"""Test doubles for code built on cogskills: a kinematic robot and synthetic demonstrations.

Nothing here needs a simulator.  :class:`KinematicRobot` implements the
:class:`~cogskills.execution.Robot` protocol with ideal kinematics, so a skill,
an executor configuration or a trainer can be tested in milliseconds; the
demonstration makers give labelled pick and valve demonstrations with seeded
variability, shaped like the scripted experts' (phases labelled by the
distance to the target, the features the interpretation network reads).

Examples
--------
>>> import numpy as np
>>> from cogskills.testing import KinematicRobot, demo_set
>>> robot = KinematicRobot(target=(0.0, 0.0, 0.0))
>>> robot.command_vehicle(np.array([0.1, 0.0, 0.0, 0.0]))
>>> obs = robot.advance(1.0)
>>> round(float(obs.vehicle_pose[0]), 3)
-1.4
>>> len(demo_set(seed=0, n=1))
4
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .data import Demonstration
from .execution import Observation
from .labels import Phase

__all__ = ["DT", "KinematicRobot", "demo_set", "pick_demo", "valve_demo"]

#: sample period of the synthetic demonstrations, s
DT = 0.05


class KinematicRobot:
    """A robot with ideal kinematics that implements :class:`~cogskills.execution.Robot`.

    The vehicle integrates its body-velocity set-point, the end effector its
    world-velocity set-point (the arm is ideal), the tool roll its roll rate.
    A wall (the valve panel) stands at ``x = wall_x``: pressing past it gives a
    contact force ``200 N/m * depth``; while in contact the valve follows the
    tool roll (less the roll at contact), so the target's roll reports the
    valve angle.  Closing the gripper within 2 cm of the target holds it.

    Parameters
    ----------
    target : array-like, shape (3,), default=(0, 0, 0)
        Target position (world), m.
    vehicle : array-like, shape (4,), default=(-1.5, 0.2, 0, 0)
        Start pose of the vehicle ``(x, y, z, yaw)``.
    ee_offset : array-like, shape (3,), default=(0.6, 0, 0)
        End effector's start offset from the vehicle (world), m.
    wall_x : float, optional
        Position of the panel; None: no panel.
    drift : array-like, shape (3,), default=(0, 0, 0)
        Velocity a current adds to the vehicle (world), m/s.
    nan_at : float, optional
        From this time on the vehicle pose reads NaN (a navigation fault).
    target_lost_at : float, optional
        From this time on no target is detected.
    slip_first_grip : bool, default=False
        The first grip on the valve slips (the valve does not follow).
    current : array-like, shape (3,), optional
        The current estimate the robot reports (``Observation.current``), N.

    Attributes
    ----------
    commands : list of (str, ndarray)
        Every vehicle and end-effector set-point received, in order.
    current : ndarray of shape (3,) or None
        The current estimate the robot reports (``Observation.current``).
    """

    def __init__(
        self,
        target: ArrayLike = (0.0, 0.0, 0.0),
        *,
        vehicle: ArrayLike = (-1.5, 0.2, 0.0, 0.0),
        ee_offset: ArrayLike = (0.6, 0.0, 0.0),
        wall_x: float | None = None,
        drift: ArrayLike = (0.0, 0.0, 0.0),
        nan_at: float | None = None,
        target_lost_at: float | None = None,
        slip_first_grip: bool = False,
        current: ArrayLike | None = None,
    ) -> None:
        self.slip_first_grip = slip_first_grip
        self.target0 = np.asarray(target, float)
        self.vehicle0 = np.asarray(vehicle, float)
        self.ee_offset = np.asarray(ee_offset, float)
        self.wall_x = wall_x
        self.drift = np.asarray(drift, float)
        self.nan_at = nan_at
        self.target_lost_at = target_lost_at
        self.current: NDArray[np.float64] | None = None if current is None else np.asarray(current, float)
        self.commands: list[tuple[str, NDArray[np.float64]]] = []
        self.reset()

    def reset(self, seed: int | None = None) -> Observation:
        """Back to the start (``seed`` is accepted for the protocol; nothing here is random)."""
        self._t = 0.0
        self.veh = self.vehicle0.copy()
        self.ee = self.veh[:3] + self.ee_offset
        self.roll = 0.0
        self.valve = 0.0
        self.v_cmd = np.zeros(4)
        self.ee_cmd = np.zeros(4)
        self.gripper = False
        self.contact_roll: float | None = None
        self.target = self.target0.copy()
        self.held = False
        return self.sense()

    @property
    def time(self) -> float:
        """Time since the last reset, s."""
        return self._t

    def _force(self) -> float:
        if self.wall_x is None:
            return 0.0
        depth = float(self.ee[0] - self.wall_x)
        return 200.0 * depth if depth > 0 else 0.0

    def sense(self) -> Observation:
        """The robot's state as an :class:`~cogskills.execution.Observation` (exact, no noise)."""
        pose = np.array([*self.veh[:3], 0.0, 0.0, self.veh[3]])
        ee = np.array([*self.ee, self.roll, 0.0, 0.0])
        if self.nan_at is not None and self._t >= self.nan_at:
            pose = pose * np.nan
        f = self._force()
        tp: NDArray[np.float64] | None = np.array([*self.target, self.valve, 0.0, 0.0])
        if self.target_lost_at is not None and self._t >= self.target_lost_at:
            tp = None
        return Observation(
            time=self._t,
            vehicle_pose=pose,
            vehicle_velocity=np.zeros(6),
            joint_positions=np.zeros(4),
            joint_velocities=np.zeros(4),
            ee_pose=ee,
            wrench=np.array([-f, 0, 0, 0, 0, 0.0]),
            laser=None,
            target_pose=tp,
            distance=float(np.linalg.norm(self.target - self.ee)),
            current=None if self.current is None else self.current.copy(),
        )

    def set_current_estimate(self, force: NDArray[np.float64] | None) -> None:
        """The current estimate to report from now on (N, shape (3,)), or None (the
        :class:`~cogskills.execution.CurrentInput` port)."""
        self.current = None if force is None else np.asarray(force, float)

    def command_vehicle(self, velocity: NDArray[np.float64]) -> None:
        """Body velocity set-point ``(surge, sway, heave, yaw rate)``."""
        self.v_cmd = np.asarray(velocity, float)
        self.commands.append(("vehicle", self.v_cmd.copy()))

    def command_arm(self, velocity: NDArray[np.float64]) -> None:
        """Joint velocities: this robot's arm is ideal, so they stop the end effector."""
        self.ee_cmd = np.zeros(4)

    def command_end_effector(self, velocity: NDArray[np.float64]) -> None:
        """World velocity of the end effector and its roll rate ``(vx, vy, vz, roll rate)``."""
        self.ee_cmd = np.asarray(velocity, float)[:4]
        self.commands.append(("ee", self.ee_cmd.copy()))

    def command_gripper(self, closed: bool) -> None:
        """Close (hold the target when within 2 cm) or open the gripper."""
        if closed and not self.gripper and np.linalg.norm(self.target - self.ee) < 0.02:
            self.held = True
        self.gripper = bool(closed)

    def advance(self, duration: float) -> Observation:
        """Integrate the set-points over ``duration`` s in steps of 0.05 s; the new observation."""
        for _ in range(max(1, int(round(duration / 0.05)))):
            dt = 0.05
            c, s = math.cos(self.veh[3]), math.sin(self.veh[3])
            u, v, w, r = self.v_cmd
            dv = np.array([c * u - s * v, s * u + c * v, w]) * dt + self.drift * dt
            self.veh[:3] += dv
            self.veh[3] += r * dt
            self.ee += self.ee_cmd[:3] * dt + dv
            if self.wall_x is not None and self.ee[0] > self.wall_x + 0.03:
                self.ee[0] = self.wall_x + 0.03  # the panel is stiff
            self.roll += self.ee_cmd[3] * dt
            if self._force() > 1.0:
                if self.contact_roll is None:
                    self.contact_roll = self.roll - self.valve
                if self.slip_first_grip:  # the first grip slips: the valve does not follow
                    self.contact_roll = self.roll - self.valve
                self.valve = max(self.valve, self.roll - self.contact_roll)
            elif self.contact_roll is not None and self.ee[0] < (self.wall_x or 0.0) - 0.05:
                self.slip_first_grip = False  # backed off: the next grip holds
                self.contact_roll = None
            if self.held:
                self.target = self.ee.copy()
            self._t += dt
        return self.sense()

    def close(self) -> None:
        """Nothing to release."""


def _mj(p0: ArrayLike, p1: ArrayLike, n: int) -> NDArray[np.float64]:
    """Minimum-jerk segment from ``p0`` to ``p1`` in ``n`` samples, shape (n, D)."""
    tau = np.linspace(0.0, 1.0, n)[:, None]
    s = tau**3 * (10 - 15 * tau + 6 * tau**2)
    a0 = np.asarray(p0, float)
    return a0 + (np.asarray(p1, float) - a0) * s  # type: ignore[no-any-return]


def _phases(d: NDArray[np.float64], far: float, near: float) -> NDArray[np.str_]:
    idx = np.maximum.accumulate(np.where(d > far, 0, np.where(d > near, 1, 2)))
    return np.array([p.value for p in Phase])[idx]


def pick_demo(
    rng: np.random.Generator,
    *,
    obj: str = "box",
    grasp: str = "top",
    action: str = "pick-up",
    g: Sequence[float] = (0.6, 0.0, -0.4),
    side: float = 1.0,
) -> Demonstration:
    """A synthetic pick demonstration: start -> 15 cm above the grasp point -> grasp -> lift 20 cm.

    Parameters
    ----------
    rng : numpy.random.Generator
        Source of the jitter (grasp point ±1 cm, segment lengths).
    obj, grasp, action : str
        Labels; the laser feature's level tells the objects apart (1, 2, 3 m).
    g : sequence of 3 float, default=(0.6, 0, -0.4)
        Grasp point, m.
    side : float, default=1.0
        ``meta["side"]`` (+1 port, -1 starboard).
    """
    gp = np.asarray(g, float) + rng.normal(0, 0.01, 3)
    start = np.array([0.55, 0.0, 0.0]) + rng.normal(0, 0.01, 3)
    pre = gp + np.array([0.0, 0.0, 0.15])
    n1, n2, n3, n4 = int(rng.integers(50, 70)), int(rng.integers(35, 45)), 10, int(rng.integers(35, 45))
    ee = np.vstack(
        [_mj(start, pre, n1), _mj(pre, gp, n2)[1:], np.repeat(gp[None], n3, 0), _mj(gp, gp + [0, 0, 0.2], n4)[1:]]
    )
    n = ee.shape[0]
    tgt = np.vstack([np.repeat(gp[None], n1 + n2 - 1 + n3, 0), ee[n1 + n2 - 1 + n3 :]])
    d = np.linalg.norm(ee - tgt, axis=1)
    theta = np.column_stack([ee[:, 1], ee[:, 2] * 0.5, -ee[:, 0], np.zeros(n)])
    laser = {"box": 1.0, "stone": 2.0, "vessel": 3.0}[obj] + rng.normal(0, 0.05, (n, 8))
    return Demonstration(
        np.arange(n) * DT,
        np.hstack([theta, ee]),
        action=action,
        object=obj,
        grasp=grasp,
        dof_names=("slew", "elevation", "elbow", "roll", "ee_x", "ee_y", "ee_z"),
        angular=(True, True, True, True, False, False, False),
        phase=_phases(d, 0.15, 0.025),
        features={"theta": theta, "laser": laser, "distance": d[:, None], "current": np.zeros((n, 3))},
        source="synthetic",
        meta={"success": True, "side": side, "regime_level": "none"},
    )


def valve_demo(rng: np.random.Generator, level: str = "none") -> Demonstration:
    """A synthetic valve demonstration in the valve frame: approach, reach the bar, a quarter turn.

    The ``"high"`` current level approaches at a yaw of 0.5 rad against a
    sideways force of about 8.5 N (the papers' angled strategy); ``"none"`` head on.
    """
    yaw = 0.5 if level == "high" else 0.0
    force = (np.array([0.0, -8.5, 0.0]) if level == "high" else np.zeros(3)) + rng.normal(0, 0.2, 3)
    offset = np.array([0.6, 0.0, 0.0])  # tip ahead of the vehicle (the kinematic robot's arm)
    bar = np.array([-0.0125, 0.0, 0.0])  # bar face in the valve frame
    v0 = np.array([-2.4 + rng.uniform(-0.1, 0.1), rng.uniform(-0.2, 0.2), rng.uniform(-0.05, 0.05)])
    stand = bar - np.array([0.12, 0, 0]) - offset
    n1, n2, n3 = int(rng.integers(120, 150)), 100, 130
    veh = np.vstack([_mj(v0, stand, n1), np.repeat(stand[None], n2 + n3, 0)])
    vyaw = np.concatenate([np.linspace(0.0, yaw, n1), np.full(n2 + n3, yaw)])
    reach = offset + np.array([0.135, 0, 0])
    ee_rel = np.vstack([np.repeat(offset[None], n1, 0), _mj(offset, reach, n2), np.repeat(reach[None], n3, 0)])
    ee = veh + ee_rel
    roll = np.concatenate([np.zeros(n1 + n2), np.linspace(0.0, 1.56, n3)])
    n = n1 + n2 + n3
    d = np.linalg.norm(ee - bar, axis=1)
    theta = np.column_stack([np.full(n, -yaw), np.ones(n), -np.ones(n), roll])
    laser = 1.5 + rng.normal(0, 0.05, (n, 6))
    return Demonstration(
        np.arange(n) * DT,
        np.column_stack([veh, vyaw, ee, roll]),
        action="valve-turn",
        object="valve",
        grasp="front",
        dof_names=("vehicle_x", "vehicle_y", "vehicle_z", "vehicle_yaw", "ee_x", "ee_y", "ee_z", "ee_roll"),
        angular=(False, False, False, True, False, False, False, True),
        phase=_phases(d, 0.20, 0.025),
        regime=force,
        features={"theta": theta, "laser": laser, "distance": d[:, None], "current": np.repeat(force[None], n, 0)},
        source="synthetic",
        meta={"success": True, "regime_level": level},
    )


def demo_set(seed: int = 0, n: int = 4) -> list[Demonstration]:
    """``n`` box and ``n`` stone pick-ups, ``n`` calm and ``n`` high-current valve demonstrations."""
    rng = np.random.default_rng(seed)
    out = [pick_demo(rng) for _ in range(n)]
    out += [pick_demo(rng, obj="stone", g=(0.6, 0.0, -0.42)) for _ in range(n)]
    out += [valve_demo(rng, "none") for _ in range(n)] + [valve_demo(rng, "high") for _ in range(n)]
    return out
