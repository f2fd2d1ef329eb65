r"""The phase-chain executor: T(a, o, g) = ω_approach → ω_reach → ω_manipulation (Santos et al., eq. 11).

Every control tick the executor

1. senses (one :class:`~cogskills.execution.Observation`) and checks the
   robot's clock (finite and increasing, the watchdog),
2. interprets it (filtered phase, object, grasp and regime from the
   interpretation network, when the memory holds one),
3. probes the memory when the phase changes, the inferred context changes
   (with hysteresis, :class:`~cogskills.execution.Hysteresis`) or a skill that
   decides its own context revises its grasp (``Command.regrasp``; the
   memory falls back to a neighbouring leaf when the cell is empty) and hands
   the answer to the task's skill, chosen by action from the skill registry,
4. lets the skill synthesise set-points (GMR for the pick skills, the
   regime-blended p-DMP for the valve skill with the robot's current estimate
   as parameter, a torque-limited turning controller once the valve is gripped),
5. applies the safety layer (saturation, NaN guard, per-phase and total time
   limits, tick and wall-clock limits, abort rules) and sends the set-points
   through the Robot protocol.

The mission goal (the action) is the only input the executor needs: the
object is the network's filtered MAP object and the grasp the robot's
decision (highest expected success, :func:`~cogskills.execution.decide_grasp`).
Before the chain starts, and before each phase switch, the executor gates on
confidence: while the object (or the decided grasp, or the filtered phase) is
below its threshold it holds station and looks again, asking the robot for a
new detection, and aborts with the reason "ambiguous context" after
``look_time``.  Given an object and a grasp, it uses them instead (the
"given context" ablation).

Whatever ends a run (completion, a safety abort, an exception from the robot,
the memory or a skill), the robot is left with zero vehicle and end-effector
set-points and the log holds an outcome.  The reach ends on F/T contact for
the valve and at the grasp point for the pick task.
"""

# Over 600 lines: the start gate, the looks and the loop read the same run state; they stay together.
from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from ..data import Context
from ..labels import ACTIONS, GRASPS, OBJECTS, PHASES, Phase
from ..memory import QueryResult, SkillMemory
from ..validation import ValidationError, check_positive
from ._common import RunLimits, RunResult, RunState, SafetyAbort, check_regime, saturate, watch_time
from ._config import ExecutorConfig
from ._context import ContextInference
from ._log import RunLog, learned_share, stack_setpoints
from ._probe import MemoryProbe, answer_json
from ._registry import skill_for
from ._skill import (
    Command,
    Skill,
    SkillContext,
    check_skill,
    context_decider,
    distance_of,
    gate_mover,
    needs_target,
    phase_rate,
    run_meta_of,
)
from ._target import TargetFilter, sensed_channels
from .robot import Described, Observation, Redetecting, Robot

__all__ = ["Executor", "ExecutorConfig", "RunResult", "SafetyAbort"]

log = logging.getLogger(__name__)

_PHASE_INDEX = {p: i for i, p in enumerate(PHASES.values)}


# --------------------------------------------------------------------------- executor
class Executor:
    """Runs the phase chain of one task on a :class:`Robot`.

    Parameters
    ----------
    robot : Robot
        Anything implementing the protocol (the simulated I-AUV, a test double); its
        ``Observation.current`` is the regime the p-DMP blends its groups for.
    memory : SkillMemory or MemoryProbe
        Where the skills come from (read through the trainers' manifest).
    action : str
        The mission goal; it names the memory's leaves and, without ``skill``, chooses the
        skill among the registered tasks' (``cogskills.tasks``, :func:`~cogskills.execution.register_skill`).
    object : str, optional
        The object; inferred when omitted (the network's filtered MAP object, with hysteresis).
    grasp : str, optional
        The grasp; decided by the robot when omitted: the grasp of highest
        ``p(g | action, inferred object, evidence)`` (see :class:`~cogskills.execution.Hysteresis` and the grasp decision).
    config : ExecutorConfig, optional
    meta : dict, optional
        Copied into the log.
    skill : Skill, optional
        The task's runtime for this run, handed to the executor (e.g.
        ``cogskills.tasks.get(action).build(config)``); found by ``action`` when omitted.

    Notes
    -----
    :meth:`run` returns a :class:`RunResult` when the chain completes or a safety rule
    aborts it (a robot failure: the reason says which).  Any other exception (the robot's
    I/O, a corrupt memory, a bug) propagates to the caller, after the robot has been
    stopped and the log (:attr:`log`) has been given an outcome with ``"error": True``.

    Examples
    --------
    A memory of one pick-up leaf per phase (a two-component GMM of two synthetic
    demonstrations each), run on the ideal kinematic robot with the pick task's skill
    handed to the executor:

    >>> import numpy as np
    >>> from cogskills import tasks
    >>> from cogskills.execution import ExecutorConfig, canonical_pick_demo
    >>> from cogskills.labels import PHASES
    >>> from cogskills.memory import SkillMemory
    >>> from cogskills.skills import GMMSkill
    >>> from cogskills.testing import KinematicRobot, pick_demo
    >>> rng = np.random.default_rng(0)
    >>> demos = [canonical_pick_demo(pick_demo(rng)) for _ in range(2)]
    >>> memory = SkillMemory("sqlite://")
    >>> for phase in PHASES:
    ...     parts = [d.phase_slice(phase) for d in demos]
    ...     outputs = ("distance", "rel_x", "rel_y", "rel_z")
    ...     gmm = GMMSkill(2, inputs=("s",), outputs=outputs, random_state=0).fit(parts)
    ...     _ = memory.store(gmm, ("pick-up", "box", "top", phase))
    >>> robot = KinematicRobot(target=(0.6, 0.0, -0.4), vehicle=(0.0, 0.0, 0.0, 0.0))
    >>> skill = tasks.get("pick-up").build(ExecutorConfig())
    >>> res = Executor(robot, memory, action="pick-up", object="box", grasp="top", skill=skill).run()
    >>> res.completed, res.reason, [a["key"][3] for a in res.answers]
    (True, 'completed', ['approach', 'reach', 'manipulation'])
    >>> memory.close()
    """

    def __init__(
        self,
        robot: Robot,
        memory: SkillMemory | MemoryProbe,
        *,
        action: str,
        grasp: str | None = None,
        object: str | None = None,
        config: ExecutorConfig | None = None,
        meta: Mapping[str, Any] | None = None,
        skill: Skill | None = None,
    ) -> None:
        if not isinstance(robot, Robot):
            raise ValidationError(
                f"robot must implement cogskills.execution.Robot (sense, advance, command_*), "
                f"got {type(robot).__name__}"
            )
        ACTIONS.check(action)
        if grasp is not None:
            GRASPS.check(grasp)
        if object is not None:
            OBJECTS.check(object)
        self.robot = robot
        self.config = (config or ExecutorConfig()).check()
        self.skill = skill_for(action, self.config) if skill is None else check_skill(skill, "skill")
        self.probe = memory if isinstance(memory, MemoryProbe) else MemoryProbe(memory)
        self.given_object = object
        self.given_grasp = grasp
        self.task = Context(action, object or "", grasp or "", Phase.APPROACH.value)
        network = self.probe.network_for(action) if self.config.use_network else None
        self.log = RunLog(
            {
                "action": action,
                "grasp": grasp,
                "object": object,
                "regime": None,
                **run_meta_of(self.skill),
                **dict(meta or {}),
            }
        )
        if isinstance(robot, Described):  # the model the world used, for the exports
            desc = robot.robot_description
            self.log.meta["robot_description"] = desc.to_meta()
            self.log.meta["joint_names"] = list(desc.joint_names)
        self.inference = ContextInference(
            network, action, self.config, self.log, self._answerable, object=object, grasp=grasp
        )
        self.context_mode = self.inference.mode
        self.target = TargetFilter()
        self._holding = False
        self._skill_distance = distance_of(self.skill)
        self._skill_decides = context_decider(self.skill)
        self._skill_gate = gate_mover(self.skill)  # the vehicle's set-point while the gate looks
        self._sensed: Observation | None = None  # the newest observation while the robot looks
        self.answers: list[dict[str, Any]] = []
        self.phase_t0 = 0.0
        self._ctx: SkillContext | None = None
        self.object_at_reach: str | None = None
        self.reprobes = 0
        self.looks = 0

    @property
    def grasp_posterior(self) -> dict[str, float]:
        """The grasp decision's posterior (empty when the grasp was given)."""
        return self.inference.grasp_posterior

    # ------------------------------------------------------------ memory
    def probe_phase(self, phase: str, kind: str, trigger: str = "phase") -> QueryResult:
        """Ask the memory for the current task's skill of ``phase`` (logged with its cause).

        The answer goes into :attr:`answers` and the run log with what caused the probe
        (``trigger``: ``"phase"`` or ``"object"``), the context mode and the
        posteriors the context was read from.
        """
        obj = self.task.object or self.given_object or self.inference.interpreted.get("object")
        if not obj:
            raise SafetyAbort("object unknown: no object given and no interpretation network")
        if not self.task.grasp:
            raise SafetyAbort("grasp unknown: no grasp given and no interpretation network to decide it")
        ctx = Context(self.task.action, obj, self.task.grasp, phase)
        try:
            ans = self.probe.query(ctx, kind)
        except LookupError as exc:
            raise SafetyAbort(f"no skill: {str(exc).splitlines()[0]}") from None
        js = answer_json(ans)
        js["trigger"] = trigger
        js["context"] = self.context_mode
        js["posterior"] = self.inference.posterior_json()
        self.answers.append(js)
        self.log.event(self.robot.time, "memory", **js)
        return ans

    def _enter(self, phase: str, ctx: SkillContext) -> None:
        kind = self.skill.memory_kind(phase)
        ctx.task = self.task = Context(self.task.action, self.task.object, self.task.grasp, phase)
        ctx.answer = None if kind is None else self.probe_phase(phase, kind)
        if phase == Phase.REACH:
            self.object_at_reach = self.task.object
            self.log.event(
                self.robot.time, "object at reach", object=self.task.object, posterior=self.inference.posterior_json()
            )
        self.skill.enter(phase, ctx)

    def _answerable(self, obj: str, grasp: str) -> bool:
        kinds = {p: self.skill.memory_kind(p) for p in PHASES.values}
        return self.probe.answers_chain(self.task.action, obj, grasp, kinds)

    def _change_context(self, t: float, phase: str, task: Context, changed: list[str]) -> str | None:
        """Take ``task`` as the run's context (logged as a context change of ``changed``, counted
        in :attr:`reprobes`) and return the memory kind ``phase`` asks for (None: none)."""
        old, self.task = self.task, task
        self.reprobes += 1
        self.log.event(t, "context change", phase=phase, changed=changed, old=list(old), new=list(task))
        return self.skill.memory_kind(phase)

    def _reprobe(self, t: float, phase: str, ctx: SkillContext, changed: list[str]) -> bool:
        """The inferred context changed: probe the memory again and re-plan the phase when the leaf moved.

        Returns True when the phase was re-planned (its clock restarts with the new path).
        """
        old = self.task
        obj = self.inference.hysteresis["object"].value if "object" in changed else old.object
        kind = self._change_context(t, phase, Context(old.action, obj or old.object, old.grasp, phase), changed)
        if kind is None:
            ctx.task = self.task
            return False
        prev = ctx.answer
        ans = self.probe_phase(phase, kind, trigger="+".join(changed))
        if phase != Phase.APPROACH:
            # in the reach the arm enters the laser's fans, in the manipulation the jaw holds the
            # object: the answer is logged, the motion is not re-planned on that evidence
            return False
        if prev is None or ans.skill_id != prev.skill_id:
            ctx.task = self.task
            ctx.answer = ans
            self.skill.enter(phase, ctx)
            self.log.event(t, "re-planned", phase=phase, skill_id=ans.skill_id)
            return True
        return False

    def _regrasp(self, t: float, phase: str, ctx: SkillContext, grasp: str) -> None:
        """The skill revised the grasp it decided (``Command.regrasp``): the task takes it and the
        memory is probed for ``phase`` anew (the skill is handed the answer)."""
        if self._skill_decides is None or self.given_grasp is not None:
            raise SafetyAbort(
                f"grasp revised to {grasp!r} by a skill that does not decide its context, or against a given grasp"
            )
        old = self.task
        kind = self._change_context(t, phase, Context(old.action, old.object, grasp, phase), ["grasp"])
        ctx.task = self.task
        if kind is not None:
            ctx.answer = self.probe_phase(phase, kind, trigger="grasp")
            self.skill.enter(phase, ctx)

    def _look(
        self, obs: Observation, ready: Callable[[], tuple[bool, str]], what: str, limit: float | None = None
    ) -> Observation:
        """Hold station and look (new detections asked) until ``ready()`` is (True, ...).

        After ``look_time`` the run aborts ("ambiguous context"); with a ``limit`` (s) the
        hold ends there instead and the run goes on (logged as "context unresolved").
        """
        cfg = self.config
        ok, why = ready()
        if ok:
            return obs
        t0 = t_prev = obs.time
        self.looks += 1
        self.log.event(obs.time, "look", what=what, why=why)
        asked = 0
        while not ok:
            if limit is not None and obs.time - t0 >= limit:
                self.log.event(obs.time, "context unresolved", what=what, why=why)
                break
            if obs.time - t0 > cfg.look_time:
                raise SafetyAbort(f"ambiguous context: {why} after looking {cfg.look_time:g} s (look_time)")
            if obs.time - t0 >= (asked + 1) * cfg.look_time / 3:
                asked += 1
                self._redetect()
            self._hold()
            obs = self._sensed = self.robot.advance(cfg.dt)
            t_prev = watch_time(obs, t_prev)
            check_regime(obs)
            self.target.update(obs)
            self._interpret(obs)
            ok, why = ready()
        self.phase_t0 += obs.time - t0
        if ok:
            self.log.event(obs.time, "context clear", what=what, waited=obs.time - t0)
        return obs

    def _start_gate(self, obs: Observation) -> Observation:
        """Before the chain starts: the object and the grasp from the robot's own sensing.

        A given context needs no look, except by a skill that decides its own: it still has to
        find what the operator named (an open scene's survey and search), and says so here.
        """
        if self.context_mode == "given" and self._skill_decides is None:
            self.inference.commit(self.task.object, obs.time)
            return obs
        self._sensed = obs
        obs = self._look(obs, self._decide, "context")
        self.inference.commit(self.task.object, obs.time)
        self.log.event(
            obs.time,
            "context",
            object=self.task.object,
            grasp=self.task.grasp,
            inferred=[k for k, v in (("object", self.given_object), ("grasp", self.given_grasp)) if v is None],
            posterior=self.inference.posterior_json(),
        )
        return obs

    def _decide(self) -> tuple[bool, str]:
        """The start gate's test: the inferred context is clear (it then becomes the task's); a
        skill that decides its own (``decide_context``: an open scene's survey) is asked instead."""
        if self._skill_decides is not None and self._sensed is not None:
            got = self._skill_decides(self._context(self._sensed))
            if got is None:
                return False, "the skill has not decided its object and grasp yet"
            obj, grasp, post = got
            self.inference.grasp_posterior = {k: float(v) for k, v in post.items()}
            self.task = Context(self.task.action, obj, grasp, self.task.phase)
            return True, ""
        ok, why, obj, grasp = self.inference.decide(self.robot.time)
        if ok:
            self.task = Context(self.task.action, obj, grasp, self.task.phase)
        return ok, why

    def _redetect(self) -> bool:
        if isinstance(self.robot, Redetecting):
            self.robot.redetect()
            return True
        return False

    def _interpret(self, obs: Observation) -> None:
        if self.inference.filter is not None:
            self.inference.interpret(obs, self._distance(obs), self.target)

    def _distance(self, obs: Observation) -> float:
        """``d`` for the network: the skill's own (e.g. to its grasp point), else the robot's."""
        fn = self._skill_distance
        if fn is not None and self._ctx is not None:
            self._ctx.obs = obs
            d = fn(self._ctx)
            if d is not None:
                return float(d)
        return float(obs.distance)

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
            t_prev = watch_time(obs, t_prev)
            check_regime(obs)
            self.target.update(obs)
        if obs.time > t0:
            self.log.event(obs.time, "target acquired", waited=obs.time - t0)
        return obs

    def _context(self, obs: Observation) -> SkillContext:
        ctx = self._ctx
        if ctx is None:
            ctx = self._ctx = SkillContext(obs, self.task, self.target, self.log, self._redetect)
        ctx.obs = obs
        ctx.interpreted = self.inference.interpreted
        ctx.filtered_phase = self.inference.filtered_phase
        ctx.phase_confidence = self.inference.phase_confidence
        return ctx

    # ------------------------------------------------------------ safety
    def _saturate(self, cmd: Command) -> Command:
        return saturate(cmd, self.config)

    def _check(self, obs: Observation, phase: str, tp: float) -> None:
        for name in ("vehicle_pose", "ee_pose", "joint_positions", "wrench"):
            if not np.all(np.isfinite(getattr(obs, name))):
                raise SafetyAbort(f"NaN guard: sensed {name} is not finite")
        if needs_target(self.skill, phase) and obs.time - self.target.last_seen > self.config.target_lost_time:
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

    def _hold(self) -> None:
        """The start gate's set-points: zero, or the vehicle's the skill gives while it looks."""
        v = None if self._skill_gate is None or self._sensed is None else self._skill_gate(self._context(self._sensed))
        if v is None:
            self._stop()
            return
        self._send(self._saturate(Command(vehicle=np.asarray(v, float), ee=np.zeros(4))))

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
        limits = RunLimits(max_time, cfg.tick_limit(max_time), time.monotonic())
        run = RunState()
        reason = "completed"
        completed = False
        error = False
        self.inference.phase_posterior = [math.nan] * 3
        try:
            obs, ctx, t_start = self._begin(run)
            completed = self._loop(run, obs, ctx, t_start, limits)
        except SafetyAbort as exc:
            reason = exc.reason
            self.log.event(0.0 if run.t_last is None else run.t_last, "abort", reason=reason, phase=run.phase)
        except BaseException as exc:
            error = True
            reason = f"error: {type(exc).__name__}: {exc}"
            self.log.event(0.0 if run.t_last is None else run.t_last, "error", reason=reason, phase=run.phase)
            raise
        finally:
            times = self._outcome(run, completed, reason, error)
        return RunResult(completed, reason, times, self.answers, self.log)

    def _begin(self, run: RunState) -> tuple[Observation, SkillContext, float]:
        """The first observation, the first detection, the start gate and the first phase."""
        obs = self.robot.sense()
        run.t_last = t_start = watch_time(obs, None)
        check_regime(obs)
        self.log.meta["regime"] = None if obs.current is None else [float(v) for v in obs.current]
        self.target.update(obs)
        # a skill that decides its own context finds its target in the gate (an open scene's
        # survey and search: the goal may be out of view at the start), given context or not,
        # so the target filter starts afresh on what it decided and the first detection is
        # awaited after the gate; otherwise before, since the gate reads the target
        finds_target = self._skill_decides is not None
        if not finds_target:
            obs = self._acquire(obs)
        run.t_last = obs.time
        self._interpret(obs)
        obs = self._start_gate(obs)
        if finds_target:
            self.target.reset()  # the gate's last observation showed the target of before the decision
            obs = self._acquire(obs)
        run.t_last = obs.time
        ctx = self._context(obs)
        self.phase_t0 = obs.time
        self.log.event(obs.time, "phase", phase=run.phase)
        self._enter(run.phase, ctx)
        return obs, ctx, t_start

    def _loop(self, run: RunState, obs: Observation, ctx: SkillContext, t_start: float, limits: RunLimits) -> bool:
        """The control ticks until the skill says the task is done (True) or a rule aborts."""
        cfg = self.config
        while True:
            phase = run.phase
            tp = obs.time - self.phase_t0
            self._check(obs, phase, tp)
            if obs.time - t_start > limits.max_time:
                raise SafetyAbort(f"total time limit ({limits.max_time:g} s)")
            cmd = self._command(obs, phase, ctx, tp)
            if cmd.regrasp is not None and cmd.regrasp != self.task.grasp:
                self._regrasp(obs.time, phase, ctx, cmd.regrasp)
            if cmd.restart_clock:
                self.phase_t0 = obs.time
            parts, asked = cmd.split(), stack_setpoints(cmd.vehicle, cmd.ee)  # before the safety layer
            cmd = self._saturate(cmd)
            self._send(cmd)
            parts["safety"] = stack_setpoints(cmd.vehicle, cmd.ee) - asked
            self._record(obs, phase, cmd, ctx, parts)
            if cmd.done:
                return True
            if cmd.next_phase is not None and cmd.next_phase != phase:
                obs = self._switch(run, obs, ctx, cmd.next_phase)
            run.ticks += 1
            if run.ticks >= limits.max_ticks:
                raise SafetyAbort(
                    f"watchdog: {limits.max_ticks} control ticks (max_ticks) without the robot "
                    f"clock reaching the time limit; check the robot's clock"
                )
            if time.monotonic() - limits.wall0 > cfg.wall_time_limit:
                raise SafetyAbort(f"watchdog: wall-clock limit ({cfg.wall_time_limit:g} s, wall_time_limit)")
            obs = self.robot.advance(cfg.dt)
            run.t_last = watch_time(obs, run.t_last)
            check_regime(obs)
            self.target.update(obs)
            self._interpret(obs)
            ctx = self._context(obs)
            changed = self.inference.track(obs.time, run.phase)
            if changed and self._reprobe(obs.time, run.phase, ctx, changed):
                self.phase_t0 = obs.time

    def _command(self, obs: Observation, phase: str, ctx: SkillContext, tp: float) -> Command:
        """The skill's command, or a station hold while no new detection comes."""
        cfg = self.config
        if needs_target(self.skill, phase) and obs.time - self.target.last_seen > cfg.target_hold_time:
            # no new detection for a while: hold station and look, the phase clock paused
            if not self._holding:
                self.log.event(obs.time, "target hold", phase=phase, since=obs.time - self.target.last_seen)
            self._holding = True
            self.phase_t0 += cfg.dt
            return Command.from_parts({"hand_written": np.zeros(8)})
        if self._holding:
            self.log.event(obs.time, "target regained", phase=phase)
        self._holding = False
        return self.skill.command(phase, ctx, tp)

    def _switch(self, run: RunState, obs: Observation, ctx: SkillContext, new: str) -> Observation:
        """Enter phase ``new``, once the inferred context backs the switch (a look otherwise)."""
        phase = run.phase
        if self.inference.committed and self.inference.filter is not None:
            ready = self.inference.phase_ready(phase, new)
            obs = self._look(obs, ready, "phase", limit=self.config.phase_look_time)
            if new != Phase.MANIPULATION:
                obs = self._look(obs, lambda: self.inference.object_ready(self.task.object), "object")
            run.t_last = obs.time
        run.phase = new
        self.phase_t0 = obs.time
        self.log.event(obs.time, "phase", phase=new, filtered=self.inference.filtered_phase)
        self._enter(new, ctx)
        return obs

    def _outcome(self, run: RunState, completed: bool, reason: str, error: bool) -> dict[str, float]:
        """Stop the robot and give the log its outcome; the seconds per phase."""
        # seconds per phase from the log (ticks and phase events), as the replay of the log computes them
        times = self.log.phase_seconds(end=run.t_last)
        stopped = self._stop()
        self.log.outcome = {
            "completed": completed,
            "reason": reason,
            "phase_times": times,
            "end_time": run.t_last,
            "interpreted": self.inference.interpreted,
            "context": self.context_summary(),
            "error": error,
            "ticks": run.ticks,
            "stopped": stopped,
            "learned_share": self.log.learned_share(),
            "command_split": self.log.command_split(),
        }
        return times

    def context_summary(self) -> dict[str, Any]:
        """What the robot went by: the context mode, the object and grasp it used, the
        object when the reach started, the grasp decision, re-probes and looks (JSON)."""
        reg = self.inference.posteriors.get("regime")
        return {
            "mode": self.context_mode,
            "object": self.task.object or None,
            "grasp": self.task.grasp or None,
            "object_at_reach": self.object_at_reach,
            "grasp_posterior": {k: float(v) for k, v in self.grasp_posterior.items()},
            "regime": None if not reg else max(reg, key=lambda k: reg[k]),
            "reprobes": self.reprobes,
            "looks": self.looks,
        }

    def _record(self, obs: Observation, phase: str, cmd: Command, ctx: SkillContext, parts: dict[str, Any]) -> None:
        filtered, model = self.inference.filtered_phase, cmd.learned()
        self.log.tick(
            t=obs.time,
            phase=_PHASE_INDEX[phase],
            phase_filtered=_PHASE_INDEX.get(filtered, math.nan) if filtered else math.nan,
            phase_posterior=self.inference.phase_posterior,
            vehicle_pose=obs.vehicle_pose,
            ee_pose=obs.ee_pose,
            joints=obs.joint_positions[:4],
            wrench=obs.wrench,
            distance=obs.distance,
            target=self.target.pos,
            x=self.skill.task_state(ctx),
            cmd_vehicle=cmd.vehicle,
            cmd_ee=cmd.ee,
            cmd_gripper=None if cmd.gripper is None else float(cmd.gripper),
            model_vehicle=None if model is None else model[0],
            model_ee=None if model is None else model[1],
            learned_share=learned_share(parts),
            phase_rate=phase_rate(self.skill),
            **sensed_channels(obs, self.target),
            **{f"part_{k}": v for k, v in parts.items()},
        )
