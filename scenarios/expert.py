"""The scripted pilot of the valve task: it solves it and records labelled demonstrations.

Strategies (Carrera et al. 2015, §V-A):

* ``"perpendicular"`` — in calm water the vehicle stays perpendicular in
  front of the panel while the arm goes to a forward configuration; then the
  valve is grasped and turned;
* ``"angled"`` — under a strong lateral current the vehicle cannot hold a
  perpendicular pose (sway is its weakest axis), so it faces the panel at
  about 45° with its bow into the current, and the arm is slewed sideways to
  reach the valve from the vehicle's side.

``strategy="auto"`` picks ``angled`` when the estimated lateral force
exceeds :data:`ANGLED_FORCE` (N), like a pilot who feels the current.

Each attempt is one :class:`~cogskills.data.Demonstration`: the 8 DoF in the
valve frame (vehicle x, y, z, yaw; end-effector x, y, z, roll), features
``theta`` (joint encoders), ``laser`` (ranges), ``distance`` (d), ``current``
(the estimate) and ``wrench`` (the F/T sensor, (n, 6): the robot fits its contact
switch from it), phases from distance thresholds
(:data:`PHASE_THRESHOLDS`), the estimated current as ``regime`` and
``meta`` with ``regime_level``, ``success``, ``strategy`` and the outcome.

Human-like variability (seeded per attempt): approach speed, a curved path
through a random via-point, hesitations (pauses), reach and turning speeds,
small stand-off offsets.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from cogskills.data import Demonstration
from cogskills.geometry import euler_to_matrix, rot_z, wrap_angle, yaw_of
from cogskills.labels import REGIMES
from cogskills.tasks.valve.config import TURN_ANGLE
from cogskills.tasks.valve.state import ANGULAR, DOF_NAMES, EE_ROLL, VEHICLE_YAW, ValveState
from cogskills.validation import ValidationError

from ._pilot import PoseController, joint_velocity_toward
from .arm import tip_in_vehicle
from .current import CURRENT_LEVELS
from .estimator import CurrentEstimator, begin_valve_attempt
from .valve import ValveTurning

__all__ = [
    "ANGLED_FORCE",
    "ANGLED_YAW",
    "DOF_NAMES",
    "PHASE_THRESHOLDS",
    "STRATEGIES",
    "ValveExpert",
    "choose_strategy",
    "navigated_valve_frame",
    "phase_from_distance",
    "regime_level",
    "record_valve",
]

log = logging.getLogger(__name__)

#: d above the first: approach; between: reach; below the second: manipulation (m)
PHASE_THRESHOLDS = (0.20, 0.025)
STRATEGIES = ("perpendicular", "angled")
ANGLED_YAW = math.radians(45.0)
#: estimated lateral force (N) above which the pilot takes the angled strategy
ANGLED_FORCE = 6.0
#: tip stand-off in front of the valve when the approach ends, m
STANDOFF = 0.12
#: the pilot's own switches and servo numbers (the robot fits or designs its own, never these):
#: |F| (N) that ends the reach; the reach's speed (m/s, before the seeded variation) and the
#: turn's roll rate (rad/s); the lateral centring (gain 1/s, clip m/s) and the tolerances
#: (m, rad) that let the tool go in; the roll servo (gain 1/s, clip rad/s); how far past the
#: bar a miss is (m); the retract (m/s, m behind the bar); the turn's push (m/s) and lateral
#: clip (m/s); the slip (rad more than the bar) and the overturn (rad); the retreat, s
_CONTACT_FORCE = 3.0
_REACH_SPEED = 0.025
_ROLL_RATE = 0.25
_CENTRING_GAIN = 1.0
_CENTRING_SPEED = 0.03
_CENTRED = 0.012
_ALIGNED = 0.08
_ROLL_GAIN = 1.5
_ROLL_SPEED = 0.3
_MISS_DEPTH = 0.04
_RETRACT_SPEED = 0.03
_RETRACT_BACKOFF = 0.08
_TURN_PUSH = 0.004
_TURN_HOLD_SPEED = 0.02
_SLIP = 0.35
_OVERTURN = 1.9
_RETREAT_TIME = 3.0


def _held_distance(d: NDArray[np.float64]) -> NDArray[np.float64]:
    """The distance stream ``d (n,)`` with each frame the camera missed (NaN) holding the last
    measured distance, and the frames before the first measurement the first one: the
    networks are fitted on finite features, and at run time a missed frame adds no evidence
    of the distance.  ``d`` itself when every frame is measured or none is."""
    seen = np.isfinite(d)
    if seen.all() or not seen.any():
        return d
    last = np.maximum.accumulate(np.where(seen, np.arange(len(d)), -1))
    return d[np.where(last < 0, int(np.argmax(seen)), last)]


def phase_from_distance(d: NDArray[np.float64], thresholds: tuple[float, float] = PHASE_THRESHOLDS) -> NDArray[np.str_]:
    """Per-sample phase from the end-effector distance ``d (n,)``."""
    far, near = thresholds
    d = np.asarray(d, float)
    out = np.full(d.shape, "reach", dtype="<U12")
    out[d > far] = "approach"
    out[d <= near] = "manipulation"
    return out


def regime_level(force: NDArray[np.float64]) -> str:
    """Nearest current level (none / moderate / high) to the magnitude of ``force (3,)``."""
    mag = float(np.linalg.norm(force))
    return min(CURRENT_LEVELS, key=lambda k: abs(CURRENT_LEVELS[k] - mag))


def choose_strategy(force: NDArray[np.float64]) -> str:
    """``angled`` when the lateral (valve-frame y) force exceeds :data:`ANGLED_FORCE`."""
    return "angled" if abs(float(force[1])) >= ANGLED_FORCE else "perpendicular"


@dataclass(frozen=True)
class _Plan:
    """One attempt's strategy and its seeded human-like variability."""

    strategy: str
    yaw: float
    q_ready: NDArray[np.float64]
    offset: NDArray[np.float64]
    speed: float
    reach_speed: float
    roll_rate: float
    hesitations: list[float]
    hes_len: NDArray[np.float64]
    via: NDArray[np.float64]


@dataclass
class _Pilot:
    """What the pilot keeps from tick to tick of one attempt."""

    target: NDArray[np.float64]
    goal: NDArray[np.float64]
    via_pt: NDArray[np.float64]
    hold: NDArray[np.float64]
    state: str = "approach"
    settled: float = 0.0
    use_via: bool = True
    contact_p: NDArray[np.float64] | None = None
    roll0: float = 0.0
    retreat_until: float | None = None
    stuck: float = 0.0
    #: the tool tip at the first contact: in the detected target's frame and in the valve frame
    contact_in_target: NDArray[np.float64] | None = None
    contact_in_valve: NDArray[np.float64] | None = None
    #: the valve's true angle at the first contact, rad (the turn ratio's fit reads it)
    angle_at_contact: float | None = None


class ValveExpert:
    """A seeded scripted pilot for :class:`~scenarios.valve.ValveTurning`.

    Parameters
    ----------
    strategy : {"auto", "perpendicular", "angled"}
    seed : int
        Seed of the pilot's variability (combined with each attempt's seed).
    sample_rate : float
        Recording rate, Hz (divides the 20 Hz control rate).
    estimator : CurrentEstimator, optional
        Calibrated once in calm water on first use.
    variability : float
        Scale of the human-like variability (0 gives a machine-like pilot).
    """

    def __init__(
        self,
        strategy: str = "auto",
        seed: int = 0,
        *,
        sample_rate: float = 10.0,
        estimator: CurrentEstimator | None = None,
        variability: float = 1.0,
    ) -> None:
        if strategy not in ("auto", *STRATEGIES):
            raise ValidationError(f"unknown strategy {strategy!r}; expected auto, {', '.join(STRATEGIES)}")
        if not sample_rate > 0:
            raise ValidationError(f"Expected a positive sample_rate in Hz, got {sample_rate!r}")
        if variability < 0:
            raise ValidationError(f"Expected variability >= 0, got {variability!r}")
        self.strategy = strategy
        self.seed = int(seed)
        self.sample_rate = float(sample_rate)
        self.estimator = estimator or CurrentEstimator()
        self.variability = float(variability)
        self.pose_ctl = PoseController()

    # ------------------------------------------------------------- planning
    @staticmethod
    def arm_pose(strategy: str, yaw: float) -> NDArray[np.float64]:
        """Arm joints for the stand-off: forward, or slewed to cancel the vehicle's yaw."""
        slew = -yaw if strategy == "angled" else 0.0
        return np.array([slew, 1.0, -1.0, 0.0])

    @staticmethod
    def standoff(
        scenario: ValveTurning,
        target: NDArray[np.float64],
        yaw: float,
        q: NDArray[np.float64],
        offset: NDArray[np.float64],
    ) -> NDArray[np.float64]:
        """World ``(x, y, z, yaw)`` of the hull that puts the tip (arm at ``q``) in front of ``target``."""
        rv = scenario.valve_rotation
        tip_goal = target + rv @ (np.array([-STANDOFF, 0.0, 0.0]) + offset)
        world_yaw = yaw + yaw_of(rv)
        p = tip_goal - rot_z(world_yaw) @ tip_in_vehicle(q)[0]
        return np.array([p[0], p[1], p[2], world_yaw])

    # -------------------------------------------------------------- attempt
    def _plan(self, force: NDArray[np.float64], rng: np.random.Generator) -> _Plan:
        """The attempt's strategy and its human-like variability (the seeded draws, in order)."""
        var = self.variability
        strategy = choose_strategy(force) if self.strategy == "auto" else self.strategy
        # the bow turns into the current: current pushing to -y -> yaw +45 deg
        yaw = 0.0
        if strategy == "angled":
            yaw = ANGLED_YAW if force[1] <= 0 else -ANGLED_YAW
        yaw += var * rng.normal(0.0, math.radians(2.0))
        q_ready = self.arm_pose(strategy, yaw)
        offset = var * rng.normal(0.0, [0.0, 0.008, 0.008])
        speed = 1.0 + var * rng.uniform(-0.25, 0.15)
        reach_speed = _REACH_SPEED * (1.0 + var * rng.uniform(-0.2, 0.3))
        roll_rate = _ROLL_RATE * (1.0 + var * rng.uniform(-0.2, 0.3))
        hesitations = sorted(rng.uniform(3.0, 35.0, rng.integers(0, 3) if var > 0 else 0))
        hes_len = rng.uniform(0.5, 1.5, len(hesitations)) * var
        via = np.array([var * rng.normal(0.0, 0.25), var * rng.normal(0.0, 0.1)])  # lateral, vertical bend
        return _Plan(strategy, yaw, q_ready, offset, speed, reach_speed, roll_rate, hesitations, hes_len, via)

    def attempt(self, scenario: ValveTurning, seed: int) -> Demonstration:
        """Reset the world with ``seed``, estimate the current, solve the task, return the recording."""
        rng = np.random.default_rng([self.seed, int(seed), 17])
        robot = scenario.robot
        force = begin_valve_attempt(scenario, seed, self.estimator)  # resets the world, starts the attempt
        plan = self._plan(force, rng)
        rec_every = max(1, int(round(1.0 / (self.sample_rate * robot.control_dt))))
        rows: list[tuple[Any, ...]] = []
        obs = robot.sense()
        if obs.target_pose is None:
            raise ValidationError("the valve world reported no target at the start of the attempt; check its detector")
        target = obs.target_pose[:3].copy()
        goal = self.standoff(scenario, target, plan.yaw, plan.q_ready, plan.offset)
        start = np.array([*obs.vehicle_pose[:3], obs.vehicle_pose[5]])
        via_pt = 0.5 * (start + goal)
        via_pt[1] += plan.via[0]
        via_pt[2] += plan.via[1]
        st = _Pilot(target=target, goal=goal, via_pt=via_pt, hold=goal)
        step = 0
        dt = robot.control_dt
        while True:
            t = scenario.attempt_time
            if step % rec_every == 0:
                rows.append(self._row(scenario, obs, t))
            if st.retreat_until is not None and t >= st.retreat_until:
                break
            if t > scenario.time_limit:
                break
            self._tick(scenario, obs, t, plan, st, dt)
            obs = robot.advance(dt)
            step += 1
        robot.command_vehicle(np.zeros(4))
        robot.command_arm(np.zeros(4))
        contact: dict[str, Any] = {}
        if st.contact_in_target is not None and st.contact_in_valve is not None:
            contact = {
                "contact_in_target": [float(v) for v in st.contact_in_target],
                "contact_in_valve": [float(v) for v in st.contact_in_valve],
            }
        if st.angle_at_contact is not None:
            contact["valve_angle_at_contact"] = float(st.angle_at_contact)
        return self._demo(scenario, rows, force, plan.strategy, seed, contact)

    def _tick(self, scenario: ValveTurning, obs: Any, t: float, plan: _Plan, st: _Pilot, dt: float) -> None:
        """One control tick of the pilot: sense, then the current state's commands and switch."""
        robot = scenario.robot
        paused = any(h <= t < h + l for h, l in zip(plan.hesitations, plan.hes_len))
        p_tip = obs.ee_pose[:3]
        r_tip = euler_to_matrix(obs.ee_pose[3:])
        tip_v = scenario.to_valve_frame(p_tip)
        if obs.target_pose is not None:
            st.target = 0.8 * st.target + 0.2 * obs.target_pose[:3]
        tgt_v = scenario.to_valve_frame(st.target)
        bar_est = float(obs.target_pose[3]) if obs.target_pose is not None else 0.0
        phi = scenario.tool_roll(r_tip)
        if st.state == "approach":
            self._approach(scenario, obs, t, plan, st, paused, dt)
        else:
            robot.command_vehicle(self.pose_ctl(obs.vehicle_pose, st.hold))
        if st.state == "reach":
            self._reach(scenario, obs, plan, st, paused, dt, tip_v, tgt_v, bar_est, phi)
        elif st.state == "turn":
            self._turn(scenario, plan, st, t, tip_v, bar_est, phi)
        elif st.state == "retract":
            mis = float(wrap_angle(bar_est - phi))
            robot.command_end_effector(
                np.concatenate(
                    [
                        scenario.valve_rotation @ np.array([-_RETRACT_SPEED, 0.0, 0.0]),
                        [float(np.clip(_ROLL_GAIN * mis, -_ROLL_SPEED, _ROLL_SPEED))],
                    ]
                )
            )
            if tip_v[0] < tgt_v[0] - _RETRACT_BACKOFF:
                robot.redetect()  # look again: a new detection
                st.state = "reach"
        elif st.state == "retreat":
            back = scenario.valve_rotation @ np.array([-_RETRACT_SPEED, 0.0, 0.0])
            robot.command_end_effector(np.concatenate([back, [0.0]]))
        if st.state != getattr(self, "_last_state", None):
            log.debug(
                "t=%.2f %s tip=%s tgt=%s F=%.1f phi=%.2f bar=%.2f status=%s",
                t,
                st.state,
                np.round(tip_v, 3),
                np.round(tgt_v, 3),
                float(np.linalg.norm(obs.wrench[:3])),
                phi,
                bar_est,
                scenario.status(),
            )
            self._last_state = st.state

    def _approach(
        self, scenario: ValveTurning, obs: Any, t: float, plan: _Plan, st: _Pilot, paused: bool, dt: float
    ) -> None:
        """Fly to the stand-off through the via-point, the arm to its ready pose; settle, then reach."""
        robot = scenario.robot
        q = obs.joint_positions[:4]
        goal = self.standoff(scenario, st.target, plan.yaw, plan.q_ready, plan.offset)
        aim = st.via_pt if st.use_via else goal
        if st.use_via and np.linalg.norm(obs.vehicle_pose[:3] - st.via_pt[:3]) < 0.3:
            st.use_via = False
        v = self.pose_ctl(obs.vehicle_pose, aim, plan.speed)
        robot.command_vehicle(np.zeros(4) if paused else v)
        robot.command_arm(joint_velocity_toward(q, plan.q_ready, 1.0, 0.3))
        err = goal - np.array([*obs.vehicle_pose[:3], obs.vehicle_pose[5]])
        err[3] = wrap_angle(err[3])
        ok = (
            not st.use_via
            and np.linalg.norm(err[:3]) < 0.04
            and abs(err[3]) < 0.04
            and np.max(np.abs(q - plan.q_ready)) < 0.04
        )
        st.settled = st.settled + dt if ok else 0.0
        # a pilot who cannot settle goes on anyway after a while
        if st.settled >= 1.0 or (t > 30.0 and not st.use_via and np.linalg.norm(err[:3]) < 0.12):
            st.state, st.hold = "reach", goal

    def _reach(
        self,
        scenario: ValveTurning,
        obs: Any,
        plan: _Plan,
        st: _Pilot,
        paused: bool,
        dt: float,
        tip_v: NDArray[np.float64],
        tgt_v: NDArray[np.float64],
        bar_est: float,
        phi: float,
    ) -> None:
        """Centre the tip on the valve, align the roll with the bar, push in until the F/T contact."""
        lat = tgt_v[1:] - tip_v[1:]
        v_v = np.zeros(3)
        v_v[1:] = np.clip(_CENTRING_GAIN * lat, -_CENTRING_SPEED, _CENTRING_SPEED)
        mis = float(wrap_angle(bar_est - phi))
        if np.linalg.norm(lat) < _CENTRED and abs(mis) < _ALIGNED:
            v_v[0] = plan.reach_speed
        w = float(np.clip(_ROLL_GAIN * mis, -_ROLL_SPEED, _ROLL_SPEED))
        if paused:
            v_v[:], w = 0.0, 0.0
        scenario.robot.command_end_effector(np.concatenate([scenario.valve_rotation @ v_v, [w]]))
        # the arm cannot centre the tip (workspace, drift): re-position the hull
        st.stuck = st.stuck + dt if np.linalg.norm(lat) > _CENTRED and not paused else 0.0
        if st.stuck > 5.0:
            st.state, st.settled, st.stuck = "approach", 0.0, 0.0
        elif np.linalg.norm(obs.wrench[:3]) > _CONTACT_FORCE:
            st.state, st.contact_p, st.roll0 = "turn", tip_v.copy(), phi
            if st.contact_in_target is None and obs.target_pose is not None:
                st.contact_in_target, st.contact_in_valve = contact_record(scenario, obs, st.target)
            if st.angle_at_contact is None:
                st.angle_at_contact = scenario.valve_angle()
        elif tip_v[0] > tgt_v[0] + _MISS_DEPTH:
            st.state = "retract"

    def _turn(
        self,
        scenario: ValveTurning,
        plan: _Plan,
        st: _Pilot,
        t: float,
        tip_v: NDArray[np.float64],
        bar_est: float,
        phi: float,
    ) -> None:
        """Turn at the pilot's roll rate holding the contact point; retreat when turned, retract on a slip."""
        contact_p = st.contact_p if st.contact_p is not None else tip_v
        hold = np.clip(_CENTRING_GAIN * (contact_p[1:] - tip_v[1:]), -_TURN_HOLD_SPEED, _TURN_HOLD_SPEED)
        v_v = np.array([_TURN_PUSH, *hold])
        scenario.robot.command_end_effector(np.concatenate([scenario.valve_rotation @ v_v, [plan.roll_rate]]))
        turned = phi - st.roll0
        # the mission's turn (named once; the robot reads the same value), judged on the valve's
        # true angle: the pilot's monitor shows the task's progress, and the camera's slowly
        # varying orientation bias left turns judged on the detected bar short of it
        if scenario.valve_angle() >= TURN_ANGLE:
            st.state, st.retreat_until = "retreat", t + _RETREAT_TIME
        elif turned > bar_est + _SLIP or turned > _OVERTURN:
            st.state = "retract"

    def _row(self, scenario: ValveTurning, obs: Any, t: float) -> tuple[Any, ...]:
        origin, rotation = navigated_valve_frame(scenario, obs)
        x = ValveState.from_frame(obs.vehicle_pose, obs.ee_pose, origin, rotation).as_array()
        return (t, x, obs.joint_positions[:4].copy(), obs.laser.copy(), obs.distance, obs.wrench.copy())

    def _demo(
        self,
        scenario: ValveTurning,
        rows: list[tuple[Any, ...]],
        force: NDArray[np.float64],
        strategy: str,
        seed: int,
        contact: dict[str, Any] | None = None,
    ) -> Demonstration:
        t = np.array([r[0] for r in rows])
        x = np.array([r[1] for r in rows])
        for j in (VEHICLE_YAW, EE_ROLL):
            x[:, j] = np.unwrap(x[:, j])
        d = _held_distance(np.array([r[4] for r in rows], float))
        status = scenario.status()
        level = scenario.current.level or regime_level(force)
        return Demonstration(
            t - t[0],
            x,
            action="valve-turn",
            object="valve",
            grasp="front",
            dof_names=DOF_NAMES,
            angular=ANGULAR,
            phase=phase_from_distance(d),
            regime=force,
            features={
                "theta": np.array([r[2] for r in rows]),
                "laser": np.array([r[3] for r in rows]),
                "distance": d[:, None],
                "current": np.repeat(force[None, :], len(rows), axis=0),
                "wrench": np.array([r[5] for r in rows]),
            },
            source="expert:valve_turning",
            meta={
                "regime_level": level,
                "estimated_level": regime_level(force),
                "success": bool(status["success"]),
                "strategy": strategy,
                "seed": int(seed),
                "valve": scenario.valve,
                "collision": bool(status["collision"]),
                "max_angle": float(status["max_angle"]),
                "success_time": status["success_time"],
                "engagements": int(status["engagements"]),
                **(contact or {}),
            },
        )


def navigated_valve_frame(scenario: ValveTurning, obs: Any) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The valve frame where the robot's navigation places it at ``obs``: origin (3,), rotation (3, 3).

    The navigation estimate is off the true pose by an offset of the whole navigation frame
    (its prior error and its drift), and the detections, placed in the world with the same
    estimate, carry that offset too: the valve the robot builds its frame from is the world's
    valve moved with the vehicle's navigation error.  The recording expresses the estimated
    poses in that frame (the true valve frame carried by the error between ``obs.vehicle_pose``
    and the vehicle's true pose, heading and position), so a demonstration holds the pose of
    the robot relative to the valve as the robot itself measures it, and not its navigation's
    error of that attempt: the executor's frame, built from its detections, has that error
    removed the same way.
    """
    true = scenario.robot.true_pose()
    est = np.asarray(obs.vehicle_pose, float)
    turn = rot_z(float(wrap_angle(est[5] - true[5])))
    origin: NDArray[np.float64] = est[:3] + turn @ (np.asarray(scenario.valve_origin, float) - true[:3])
    rotation: NDArray[np.float64] = turn @ scenario.valve_rotation
    return origin, rotation


def contact_record(
    scenario: ValveTurning, obs: Any, target: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """What the trainer fits the valve frame from (``fit_valve_frame``), at a contact.

    The robot's tip estimate relative to the detected target (``target`` (3,), the smoothed
    detected position, and the detected heading), and where the tip truly touched the bar in
    the valve frame (the teacher knows the world): the navigation error common to the tip
    estimate and the detection stays out of the fit, which is the detector's own offset.
    """
    in_target = rot_z(float(obs.target_pose[5])).T @ (np.asarray(obs.ee_pose[:3], float) - target)
    return in_target, scenario.to_valve_frame(scenario.robot.arm.tip_pose()[0])


def record_valve(
    attempts: int,
    *,
    current: str = "none",
    seed: int = 0,
    strategy: str = "auto",
    valve: int | None = None,
    progress: Callable[[Iterable[int]], Iterable[int]] | None = None,
    engine: str = "pybullet",
    **options: Any,
) -> list[Demonstration]:
    """Run ``attempts`` expert attempts in one valve world; a demonstration each.

    Attempt ``i`` uses world seed ``seed + i`` (and valve ``i % 4`` unless
    ``valve`` is given), so campaigns are reproducible.  ``engine`` is the
    world's physics engine (one of :data:`scenarios.ENGINES`; ``"mujoco"``
    needs the optional ``mujoco`` package).
    """
    from . import ENGINES, engines, load

    if attempts < 1:
        raise ValidationError(f"Expected attempts >= 1, got {attempts!r}")
    REGIMES.check(current)
    if engine not in engines("valve_turning"):
        raise ValidationError(f"engine: unknown engine {engine!r}; expected one of {', '.join(ENGINES)}")
    demos: list[Demonstration] = []
    expert = ValveExpert(strategy, seed=seed)
    idx: Iterable[int] = range(attempts)
    if progress is not None:
        idx = progress(idx)
    worlds: dict[int, ValveTurning] = {}
    try:
        for i in idx:
            v = (i % 4) if valve is None else valve
            if v not in worlds:
                worlds[v] = load("valve_turning", seed=seed + i, engine=engine, current=current, valve=v, **options)
            demos.append(expert.attempt(worlds[v], seed + i))
    finally:
        for w in worlds.values():
            w.close()
    return demos
