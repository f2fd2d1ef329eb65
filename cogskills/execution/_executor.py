r"""The phase-chain executor: T(a, o, g) = ω_approach → ω_reach → ω_manipulation (Santos et al., eq. 11).

Every control tick the executor

1. senses (one :class:`~cogskills.execution.Observation`) and checks the
   robot's clock (finite and increasing, the watchdog),
2. interprets it (filtered phase, object and regime from the interpretation
   network, when the memory holds one),
3. probes the memory when the phase changes (the memory falls back to a
   neighbouring leaf when the cell is empty) and hands the answer to the
   task's skill, chosen by action from the skill registry,
4. lets the skill synthesise set-points (GMR for the pick skills, the
   regime-blended p-DMP for the valve skill with the robot's current estimate
   as parameter, a torque-limited turning controller once the valve is gripped),
5. applies the safety layer (saturation, NaN guard, per-phase and total time
   limits, tick and wall-clock limits, abort rules) and sends the set-points
   through the Robot protocol.

Whatever ends a run (completion, a safety abort, an exception from the robot,
the memory or a skill), the robot is left with zero vehicle and end-effector
set-points and the log holds an outcome.  The reach ends on F/T contact for
the valve and at the grasp point for the pick task.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..data import Context
from ..labels import ACTIONS, GRASPS, OBJECTS, PHASES
from ..validation import ValidationError, check_array, check_positive
from ._common import SafetyAbort
from ._config import ExecutorConfig
from ._log import RunLog, learned_share
from ._probe import MemoryProbe, ProbeAnswer
from ._registry import skill_for
from ._skill import Command, SkillContext
from ._target import TargetFilter
from .robot import Observation, Redetecting, Robot

__all__ = ["Executor", "ExecutorConfig", "RunResult", "SafetyAbort"]

log = logging.getLogger(__name__)

_PHASE_INDEX = {p: i for i, p in enumerate(PHASES.values)}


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


# --------------------------------------------------------------------------- executor
class Executor:
    """Runs the phase chain of one task on a :class:`Robot`.

    Parameters
    ----------
    robot : Robot
        Anything implementing the protocol (the simulated I-AUV, a test double).
        Its current estimate (``Observation.current``) is the regime the p-DMP
        blends its groups for.
    memory : SkillMemory or MemoryProbe
        Where the skills come from (read through the trainers' manifest).
    action, grasp : str
        The task given by the operator; the action chooses the skill
        (:func:`~cogskills.execution.register_skill`).
    object : str, optional
        The object; interpreted from the sensed features each tick when omitted.
    config : ExecutorConfig, optional
    meta : dict, optional
        Copied into the log.

    Notes
    -----
    :meth:`run` returns a :class:`RunResult` when the chain completes or a
    safety rule aborts it (a robot failure: the reason says which).  Any other
    exception (the robot's I/O, a corrupt memory, a bug) propagates to the
    caller, after the robot has been stopped and the log (:attr:`log`) has been
    given an outcome with ``"error": True``.
    """

    def __init__(
        self,
        robot: Robot,
        memory: Any,
        *,
        action: str,
        grasp: str,
        object: str | None = None,
        config: ExecutorConfig | None = None,
        meta: Mapping[str, Any] | None = None,
    ) -> None:
        if not isinstance(robot, Robot):
            raise ValidationError(
                f"robot must implement cogskills.execution.Robot (sense, advance, command_*), "
                f"got {type(robot).__name__}"
            )
        ACTIONS.check(action)
        GRASPS.check(grasp)
        if object is not None:
            OBJECTS.check(object)
        self.robot = robot
        self.config = (config or ExecutorConfig()).check()
        self.skill = skill_for(action, self.config)
        self.probe = memory if isinstance(memory, MemoryProbe) else MemoryProbe(memory)
        self.given_object = object
        self.task = Context(action, object or "", grasp, "approach")
        self.network = self.probe.network_for(action) if self.config.use_network else None
        self.filter = None
        if self.network is not None:
            from ..interpretation import PhaseFilter

            self.filter = PhaseFilter(self.network, given={"action": action})
        self.log = RunLog(
            {
                "action": action,
                "grasp": grasp,
                "object": object,
                "regime": None,
                "kind_valve": self.config.kind_valve,
                **dict(meta or {}),
            }
        )
        self.target = TargetFilter()
        self._holding = False
        self.filtered_phase: str | None = None
        self.phase_confidence = 0.0
        self.interpreted: dict[str, str] = {}
        self.answers: list[dict[str, Any]] = []
        self.phase_t0 = 0.0
        self._post = [math.nan] * 3
        self._ctx: SkillContext | None = None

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

    def _enter(self, phase: str, ctx: SkillContext) -> None:
        kind = self.skill.memory_kind(phase)
        ctx.task = Context(self.task.action, self.task.object, self.task.grasp, phase)
        ctx.answer = None if kind is None else self.probe_phase(phase, kind)
        self.skill.enter(phase, ctx)

    def _redetect(self) -> bool:
        if isinstance(self.robot, Redetecting):
            self.robot.redetect()
            return True
        return False

    # ------------------------------------------------------------ sensing
    @staticmethod
    def _regime(obs: Observation) -> None:
        """Refuse a current estimate that is not a (3,) force (a broken robot interface)."""
        c = obs.current
        if c is None:
            return
        if np.shape(c) != (3,):
            try:
                check_array("regime", c, shape=(3,), finite=False)
            except ValidationError as exc:
                raise ValidationError(
                    f"{exc}; the regime is the robot's current estimate (Observation.current), "
                    f"a force (3,) in N, or None"
                ) from None
        if not np.all(np.isfinite(c)):
            raise SafetyAbort("NaN guard: sensed current is not finite")

    @staticmethod
    def _watch_time(obs: Observation, t_prev: float | None) -> float:
        """The observation's time, if it is finite and later than ``t_prev`` (the watchdog)."""
        t = obs.time
        try:
            t = float(t)
        except (TypeError, ValueError):
            raise SafetyAbort(f"watchdog: robot time is not a number ({t!r})") from None
        if not math.isfinite(t):
            raise SafetyAbort(f"watchdog: robot time is not finite ({t!r})")
        if t_prev is not None and not t > t_prev:
            raise SafetyAbort(f"watchdog: robot time did not advance ({t:g} s after {t_prev:g} s)")
        return t

    # ------------------------------------------------------------ interpretation
    def _interpret(self, obs: Observation) -> None:
        if self.filter is None or self.network is None:
            return
        ev: dict[str, Any] = {}
        dims = self.network.feature_dims
        if "theta" in dims:
            ev["theta"] = np.asarray(obs.joint_positions[: dims["theta"]], float)
        if "laser" in dims and obs.laser is not None and obs.laser.size == dims["laser"]:
            ev["laser"] = np.asarray(obs.laser, float)
        d = self._distance(obs)
        if "distance" in dims and np.isfinite(d):
            ev["distance"] = np.array([d])
        if "current" in dims and obs.current is not None:
            ev["current"] = np.asarray(obs.current, float)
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

    def _distance(self, obs: Observation) -> float:
        """``d`` for the network: the skill's own (e.g. to its grasp point), else the robot's."""
        fn = getattr(self.skill, "distance", None)
        if fn is not None and self._ctx is not None:
            self._ctx.obs = obs
            d = fn(self._ctx)
            if d is not None:
                return float(d)
        return float(obs.distance)

    def _needs_target(self, phase: str) -> bool:
        fn = getattr(self.skill, "needs_target", None)
        return True if fn is None else bool(fn(phase))

    def _acquire(self, obs: Observation) -> Observation:
        """Hold station until the first detection arrives (the detector's rate and latency)."""
        t0 = obs.time
        t_prev = t0
        while self.target.pos is None:
            if obs.time - t0 > self.config.target_lost_time:
                raise SafetyAbort(
                    f"target not seen at the start (no detection within "
                    f"{self.config.target_lost_time:g} s, target_lost_time)"
                )
            self._stop()
            obs = self.robot.advance(self.config.dt)
            t_prev = self._watch_time(obs, t_prev)
            self._regime(obs)
            self.target.update(obs)
        if obs.time > t0:
            self.log.event(obs.time, "target acquired", waited=obs.time - t0)
        return obs

    def _context(self, obs: Observation) -> SkillContext:
        ctx = self._ctx
        if ctx is None:
            ctx = self._ctx = SkillContext(obs, self.task, self.target, self.log, self._redetect)
        ctx.obs = obs
        ctx.interpreted = self.interpreted
        ctx.filtered_phase = self.filtered_phase
        ctx.phase_confidence = self.phase_confidence
        return ctx

    # ------------------------------------------------------------ safety
    def _saturate(self, cmd: Command) -> Command:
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
        if self._needs_target(phase) and obs.time - self.target.last_seen > self.config.target_lost_time:
            raise SafetyAbort(
                f"target lost for more than {self.config.target_lost_time:g} s "
                f"(no detection in phase {phase}, target_lost_time)"
            )
        if tp > self.config.phase_time_limit[phase]:
            raise SafetyAbort(f"time limit of phase {phase} ({self.config.phase_time_limit[phase]:g} s)")
        if (
            self.target.pos is not None
            and np.linalg.norm(obs.vehicle_pose[:3] - self.target.pos) > self.config.workspace_radius
        ):
            raise SafetyAbort(
                f"vehicle pushed out of the workspace (> {self.config.workspace_radius:g} m from the target)"
            )

    def _send(self, cmd: Command) -> None:
        if cmd.vehicle is not None:
            self.robot.command_vehicle(cmd.vehicle)
        if cmd.ee is not None:
            self.robot.command_end_effector(cmd.ee)
        if cmd.gripper is not None:
            self.robot.command_gripper(cmd.gripper)

    def _stop(self) -> bool:
        """Zero vehicle and end-effector set-points, each tried even if the other fails."""
        ok = True
        for send in (self.robot.command_vehicle, self.robot.command_end_effector):
            try:
                send(np.zeros(4))
            except Exception:
                log.exception("could not stop the robot (%s)", getattr(send, "__name__", "command"))
                ok = False
        return ok

    # ------------------------------------------------------------ the loop
    def run(self, max_time: float | None = None) -> RunResult:
        """Run the chain until it completes or aborts; returns the result with its log.

        Parameters
        ----------
        max_time : float, optional
            Robot seconds allowed for the whole run; the sum of the phase limits by default.

        Returns
        -------
        RunResult

        Raises
        ------
        Exception
            Whatever the robot, the memory or a skill raised (not a :class:`SafetyAbort`);
            the robot has been stopped and :attr:`log` has its outcome before it propagates.
        """
        cfg = self.config
        max_time = sum(cfg.phase_time_limit.values()) if max_time is None else check_positive("max_time", max_time)
        max_ticks = cfg.tick_limit(max_time)
        wall0 = time.monotonic()
        phase = "approach"
        times = {p: 0.0 for p in PHASES}
        reason = "completed"
        completed = False
        error = False
        ticks = 0
        t_last: float | None = None  # robot time of the last valid observation
        t0_phase: float | None = None  # start of the current phase, once the chain has started
        self._post = [math.nan] * 3
        try:
            obs = self.robot.sense()
            t_last = t_start = self._watch_time(obs, None)
            self._regime(obs)
            self.log.meta["regime"] = None if obs.current is None else [float(v) for v in obs.current]
            self.target.update(obs)
            obs = self._acquire(obs)
            t_last = obs.time
            self._interpret(obs)
            ctx = self._context(obs)
            self.phase_t0 = t0_phase = obs.time
            self.log.event(obs.time, "phase", phase=phase)
            self._enter(phase, ctx)
            while True:
                tp = obs.time - self.phase_t0
                self._check(obs, phase, tp)
                if obs.time - t_start > max_time:
                    raise SafetyAbort(f"total time limit ({max_time:g} s)")
                if self._needs_target(phase) and obs.time - self.target.last_seen > cfg.target_hold_time:
                    # no new detection for a while: hold station and look, the phase clock paused
                    if not self._holding:
                        self.log.event(obs.time, "target hold", phase=phase, since=obs.time - self.target.last_seen)
                    self._holding = True
                    self.phase_t0 += cfg.dt
                    cmd = Command(vehicle=np.zeros(4), ee=np.zeros(4))
                else:
                    if self._holding:
                        self.log.event(obs.time, "target regained", phase=phase)
                    self._holding = False
                    cmd = self.skill.command(phase, ctx, tp)
                if cmd.restart_clock:
                    self.phase_t0 = t0_phase = obs.time
                cmd = self._saturate(cmd)
                self._send(cmd)
                self._record(obs, phase, cmd, ctx)
                if cmd.done:
                    completed = True
                    break
                if cmd.next_phase is not None and cmd.next_phase != phase:
                    times[phase] += obs.time - self.phase_t0
                    phase = cmd.next_phase
                    self.phase_t0 = t0_phase = obs.time
                    self.log.event(obs.time, "phase", phase=phase, filtered=self.filtered_phase)
                    self._enter(phase, ctx)
                ticks += 1
                if ticks >= max_ticks:
                    raise SafetyAbort(
                        f"watchdog: {max_ticks} control ticks (max_ticks) without the robot "
                        f"clock reaching the time limit; check the robot's clock"
                    )
                if time.monotonic() - wall0 > cfg.wall_time_limit:
                    raise SafetyAbort(f"watchdog: wall-clock limit ({cfg.wall_time_limit:g} s, wall_time_limit)")
                obs = self.robot.advance(cfg.dt)
                t_last = self._watch_time(obs, t_last)
                self._regime(obs)
                self.target.update(obs)
                self._interpret(obs)
                ctx = self._context(obs)
        except SafetyAbort as exc:
            reason = exc.reason
            self.log.event(0.0 if t_last is None else t_last, "abort", reason=reason, phase=phase)
        except BaseException as exc:
            error = True
            completed = False
            reason = f"error: {type(exc).__name__}: {exc}"
            self.log.event(0.0 if t_last is None else t_last, "error", reason=reason, phase=phase)
            raise
        finally:
            if t0_phase is not None and t_last is not None:
                times[phase] += t_last - self.phase_t0
            stopped = self._stop()
            self.log.outcome = {
                "completed": completed,
                "reason": reason,
                "phase_times": times,
                "interpreted": self.interpreted,
                "error": error,
                "ticks": ticks,
                "stopped": stopped,
                "learned_share": self.log.learned_share(),
            }
        return RunResult(completed, reason, times, self.answers, self.log)

    def _record(self, obs: Observation, phase: str, cmd: Command, ctx: SkillContext) -> None:
        x = self.skill.task_state(ctx)
        # learned share: only in phases the skill runs a model in (ctx.answer holds it)
        model = cmd.model
        share = learned_share((cmd.vehicle, cmd.ee), model) if ctx.answer is not None else math.nan
        self.log.tick(
            t=obs.time,
            phase=_PHASE_INDEX[phase],
            phase_filtered=_PHASE_INDEX.get(self.filtered_phase, math.nan) if self.filtered_phase else math.nan,
            phase_posterior=self._post,
            vehicle_pose=obs.vehicle_pose,
            ee_pose=obs.ee_pose,
            joints=obs.joint_positions[:4],
            wrench=obs.wrench,
            distance=obs.distance,
            target=self.target.pos,
            x=x,
            cmd_vehicle=cmd.vehicle,
            cmd_ee=cmd.ee,
            cmd_gripper=None if cmd.gripper is None else float(cmd.gripper),
            model_vehicle=None if model is None else model[0],
            model_ee=None if model is None else model[1],
            learned_share=share,
            phase_rate=getattr(self.skill, "phase_rate", None),
        )
