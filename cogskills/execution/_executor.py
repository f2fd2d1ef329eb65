r"""The phase-chain executor: T(a, o, g) = ω_approach → ω_reach → ω_manipulation (Santos et al., eq. 11).

Every control tick the executor

1. senses (one :class:`~cogskills.execution.Observation`) and checks the
   robot's clock (finite and increasing, the watchdog),
2. interprets it (filtered phase, object, grasp and regime from the
   interpretation network, when the memory holds one),
3. probes the memory when the phase changes or the inferred context changes
   (with hysteresis, :class:`~cogskills.execution.Hysteresis`; the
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
from ._context import SENSED_FEATURES, Hysteresis, decide_grasp, sensed_features
from ._log import RunLog, learned_share
from ._probe import MemoryProbe, ProbeAnswer
from ._registry import skill_for
from ._skill import Command, SkillContext
from ._target import TargetFilter
from .robot import Described, Observation, Redetecting, Robot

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
        Robot seconds spent per phase, from entering it to entering the next one
        or to the end of the run, looks and target holds included
        (:meth:`RunLog.phase_seconds <cogskills.execution.RunLog.phase_seconds>`,
        the computation the replay of the log uses).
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
    action : str
        The mission goal; it chooses the skill (:func:`~cogskills.execution.register_skill`).
    object : str, optional
        The object; inferred from the sensed features (the network's filtered MAP
        object, with hysteresis) when omitted.
    grasp : str, optional
        The grasp; decided by the robot when omitted: the grasp of highest
        ``p(g | action, inferred object, evidence)`` (see :class:`~cogskills.execution.Hysteresis` and the grasp decision).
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
        grasp: str | None = None,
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
        if grasp is not None:
            GRASPS.check(grasp)
        if object is not None:
            OBJECTS.check(object)
        self.robot = robot
        self.config = (config or ExecutorConfig()).check()
        self.skill = skill_for(action, self.config)
        self.probe = memory if isinstance(memory, MemoryProbe) else MemoryProbe(memory)
        self.given_object = object
        self.given_grasp = grasp
        self.context_mode = "given" if object is not None and grasp is not None else "inferred"
        self.task = Context(action, object or "", grasp or "", "approach")
        self.network = self.probe.network_for(action) if self.config.use_network else None
        self.filter = None
        if self.network is not None:
            from ..interpretation import PhaseFilter

            change = None
            if object is None and "object" in self.network.states_ and self.config.object_change > 0:
                change = {"object": self.config.object_change}
            self.filter = PhaseFilter(self.network, given={"action": action}, change=change)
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
        if isinstance(robot, Described):  # the model the world used, for the exports
            desc = robot.robot_description
            self.log.meta["robot_description"] = desc.to_meta()
            self.log.meta["joint_names"] = list(desc.joint_names)
        self.target = TargetFilter()
        self._holding = False
        self.filtered_phase: str | None = None
        self.phase_confidence = 0.0
        self.interpreted: dict[str, str] = {}
        self.answers: list[dict[str, Any]] = []
        self.phase_t0 = 0.0
        self._post = [math.nan] * 3
        self._ctx: SkillContext | None = None
        cfg = self.config
        self._hyst = {
            "object": Hysteresis(cfg.reprobe_margin, cfg.reprobe_dwell, floor=cfg.object_confidence),
            "phase": Hysteresis(cfg.reprobe_margin, cfg.reprobe_dwell),
        }
        self._committed = False  # the inferred context has passed the start gate
        self._layout_ll: np.ndarray | None = None  # sum over frames of log p(target | a, g), used as a mean
        self._layout_n = 0  # frames in that sum
        self._can: dict[tuple[str, str], bool] = {}  # (object, grasp) -> the memory has its skills
        self._grasp_prior: np.ndarray | None = None
        self._gate: tuple[tuple[str, str], float] | None = None  # (object, grasp) above threshold, since
        self.posteriors: dict[str, dict[str, float]] = {}
        self.grasp_posterior: dict[str, float] = {}
        self.object_at_reach: str | None = None
        self.reprobes = 0
        self.looks = 0

    # ------------------------------------------------------------ memory
    def probe_phase(self, phase: str, kind: str, trigger: str = "phase") -> ProbeAnswer:
        """Ask the memory for the current task's skill of ``phase`` (logged with its cause).

        The answer goes into :attr:`answers` and the run log with what caused the probe
        (``trigger``: ``"phase"`` or ``"object"``), the context mode and the
        posteriors the context was read from.
        """
        obj = self.task.object or self.given_object or self.interpreted.get("object")
        if not obj:
            raise SafetyAbort("object unknown: no object given and no interpretation network")
        if not self.task.grasp:
            raise SafetyAbort("grasp unknown: no grasp given and no interpretation network to decide it")
        ctx = Context(self.task.action, obj, self.task.grasp, phase)
        try:
            ans = self.probe.query(ctx, kind)
        except LookupError as exc:
            raise SafetyAbort(f"no skill: {str(exc).splitlines()[0]}") from None
        js = ans.to_json()
        js["trigger"] = trigger
        js["context"] = self.context_mode
        js["posterior"] = self._posterior_json()
        self.answers.append(js)
        self.log.event(self.robot.time, "memory", **js)
        return ans

    def _posterior_json(self) -> dict[str, dict[str, float]]:
        out = {k: {s: round(float(p), 6) for s, p in v.items()} for k, v in self.posteriors.items()}
        if self.grasp_posterior:
            out["grasp_decision"] = {s: round(float(p), 6) for s, p in self.grasp_posterior.items()}
        return out

    def _enter(self, phase: str, ctx: SkillContext) -> None:
        kind = self.skill.memory_kind(phase)
        ctx.task = self.task = Context(self.task.action, self.task.object, self.task.grasp, phase)
        ctx.answer = None if kind is None else self.probe_phase(phase, kind)
        if phase == "reach":
            self.object_at_reach = self.task.object
            self.log.event(
                self.robot.time, "object at reach", object=self.task.object, posterior=self._posterior_json()
            )
        self.skill.enter(phase, ctx)

    # ------------------------------------------------------------ the inferred context
    def _decide(self) -> tuple[bool, str]:
        """Read the context from the filter (before the start gate); (ready, why not)."""
        cfg = self.config
        if self.filter is None or self.network is None:
            return False, "no interpretation network in the memory to infer it from"
        if not self.posteriors:
            return False, "no interpretation yet"
        obj = self.given_object
        if obj is None:
            post = self.posteriors["object"]
            obj = max(post, key=lambda k: post[k])
            if post[obj] < cfg.object_confidence:
                self._gate = None
                return False, f"object {obj} at p={post[obj]:.2f} < object_confidence {cfg.object_confidence:g}"
        grasp = self.given_grasp
        if grasp is None:
            grasp, gp = self._grasp_for(obj)
            self.grasp_posterior = gp
            if gp[grasp] < cfg.grasp_confidence:
                self._gate = None
                return False, f"grasp {grasp} at p={gp[grasp]:.2f} < grasp_confidence {cfg.grasp_confidence:g}"
        # the same object and grasp above their thresholds for the dwell, not one lucky frame
        t = self.robot.time
        if self._gate is None or self._gate[0] != (obj, grasp):
            self._gate = ((obj, grasp), t)
        if t - self._gate[1] < cfg.reprobe_dwell and self.context_mode == "inferred":
            return False, f"object and grasp {obj}/{grasp} not yet held for reprobe_dwell {cfg.reprobe_dwell:g} s"
        self.task = Context(self.task.action, obj, grasp, self.task.phase)
        return True, ""

    def _grasp_for(self, obj: str) -> tuple[str, dict[str, float]]:
        """The grasp decision for ``obj``: P(G | A, O) times the layout evidence, over the
        grasps the memory has a skill for (:meth:`_answerable`).

        With a ``target`` evidence (where the detected object lies in the vehicle frame,
        given action and grasp) the layout evidence is that one alone, accumulated over
        the frames; the laser also depends on the grasp, but a scan unlike every
        demonstrated one favours the grasps never demonstrated with the object (their
        pooled likelihood), which says nothing about the layout.  Without it, the
        filter's joint of object and grasp.
        """
        if self.filter is None or self.network is None:
            raise SafetyAbort("grasp unknown: no interpretation network to decide it")
        st = self.network.states_
        # a grasp the memory has no skill for with this action and object, not even by its
        # fallback, cannot succeed: its expected success is zero whatever the network says
        allowed = [g for g in st["grasp"] if self._answerable(obj, g)] or None
        if self._layout_ll is None:
            return decide_grasp(self.filter.log_joint(("object", "grasp")), st["object"], st["grasp"], obj, allowed)
        prior = self.network.query({"action": self.task.action, "object": obj}).posteriors["grasp"]
        with np.errstate(divide="ignore"):
            # the mean over frames: each frame sees the same static layout through the same
            # fused estimate, one observation and not n independent ones
            row = np.log(np.array([prior[g] for g in st["grasp"]])) + self._layout_ll / max(self._layout_n, 1)
        lj = np.full((len(st["object"]), len(st["grasp"])), -np.inf)
        lj[list(st["object"]).index(obj)] = row
        return decide_grasp(lj, st["object"], st["grasp"], obj, allowed)

    def _answerable(self, obj: str, grasp: str) -> bool:
        """Whether the memory answers every phase of the chain for ``(action, obj, grasp)``
        with a skill of that action (its exact leaf, or its fallback to another object);
        the lookups once per pair.  A fallback to another action's skill does not count:
        it would make a different movement."""
        if (obj, grasp) not in self._can:
            self._can[(obj, grasp)] = self._lookup_all(obj, grasp)
        return self._can[(obj, grasp)]

    def _lookup_all(self, obj: str, grasp: str) -> bool:
        for phase in PHASES.values:
            kind = self.skill.memory_kind(phase)
            if kind is None:
                continue
            try:
                ans = self.probe.query(Context(self.task.action, obj, grasp, phase), kind)
            except LookupError:
                return False
            if ans.key.action != self.task.action or ans.key.grasp != grasp:
                return False
        return True

    def _track(self, t: float, phase: str) -> list[str]:
        """Fold this tick's posteriors into the hysteresis; the inferred fields that changed."""
        if not self._committed or not self.posteriors:
            return []
        changed = []
        if self.given_object is None and self._hyst["object"].update(t, self.posteriors["object"]):
            changed.append("object")
        if self._hyst["phase"].update(t, self.posteriors["phase"]):
            self.log.event(t, "filtered phase", phase=self._hyst["phase"].value, chain=phase)
        # the grasp is a decision, taken once at the start gate: the evidence for it after the
        # start is the robot's own motion towards it, so re-deciding on that would be circular
        return changed

    def _reprobe(self, t: float, phase: str, ctx: SkillContext, changed: list[str]) -> bool:
        """The inferred context changed: probe the memory again and re-plan the phase when the leaf moved.

        Returns True when the phase was re-planned (its clock restarts with the new path).
        """
        old = self.task
        obj = self._hyst["object"].value if "object" in changed else old.object
        self.task = Context(old.action, obj or old.object, old.grasp, phase)
        self.reprobes += 1
        self.log.event(t, "context change", phase=phase, changed=changed, old=list(old), new=list(self.task))
        kind = self.skill.memory_kind(phase)
        if kind is None:
            ctx.task = self.task
            return False
        prev = ctx.answer
        ans = self.probe_phase(phase, kind, trigger="+".join(changed))
        if phase != "approach":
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

    def _look(self, obs: Observation, ready: Any, what: str, limit: float | None = None) -> Observation:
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
            self._stop()
            obs = self.robot.advance(cfg.dt)
            t_prev = self._watch_time(obs, t_prev)
            self._regime(obs)
            self.target.update(obs)
            self._interpret(obs)
            ok, why = ready()
        self.phase_t0 += obs.time - t0
        if ok:
            self.log.event(obs.time, "context clear", what=what, waited=obs.time - t0)
        return obs

    def _start_gate(self, obs: Observation) -> Observation:
        """Before the chain starts: the object and the grasp from the robot's own sensing."""
        if self.context_mode == "given":
            self._committed = True
            return obs
        obs = self._look(obs, self._decide, "context")
        self._hyst["object"].reset(self.task.object, obs.time)
        self._committed = True
        self.log.event(
            obs.time,
            "context",
            object=self.task.object,
            grasp=self.task.grasp,
            inferred=[k for k, v in (("object", self.given_object), ("grasp", self.given_grasp)) if v is None],
            posterior=self._posterior_json(),
        )
        return obs

    def _phase_ready(self, old: str, new: str) -> Any:
        def ready() -> tuple[bool, str]:
            cfg = self.config
            post = self.posteriors.get("phase")
            if post is None:
                return True, ""
            p = max(post.get(old, 0.0), post.get(new, 0.0))
            if p >= cfg.phase_confidence:
                return True, ""
            return False, f"phase {old}->{new} at p={p:.2f} < phase_confidence {cfg.phase_confidence:g}"

        return ready

    def _object_ready(self) -> tuple[bool, str]:
        post = self.posteriors.get("object")
        if self.given_object is not None or post is None:
            return True, ""
        p = post.get(self.task.object, 0.0)
        if p >= self.config.object_confidence:
            return True, ""
        return False, f"object {self.task.object} at p={p:.2f} < object_confidence {self.config.object_confidence:g}"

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
        if any(k in dims for k in SENSED_FEATURES):
            for k, v in sensed_features(obs, target=self.target.pos, extent=self.target.extent).items():
                if k in dims and v.size == dims[k] and np.all(np.isfinite(v)):
                    ev[k] = v
        try:
            res = self.filter.update(ev)
        except ValidationError:
            self.filter.reset()
            return
        self.posteriors = {k: dict(v) for k, v in res.posteriors.items()}
        self.interpreted = dict(res.map)
        if "target" in ev and not self._committed:
            self._fold_layout(ev["target"])
        post = res.posteriors["phase"]
        self.filtered_phase = res.map["phase"]
        self.phase_confidence = float(post[self.filtered_phase])
        self._post = [float(post.get(p, np.nan)) for p in PHASES]

    def _fold_layout(self, target: Any) -> None:
        """Add this frame's log p(target | a, g) (up to a constant) to the layout evidence."""
        net = self.network
        if net is None:
            return
        grasps = net.states_["grasp"]
        if self._grasp_prior is None:
            pr = net.query({"action": self.task.action}).posteriors["grasp"]
            self._grasp_prior = np.array([pr[g] for g in grasps])
        post = net.query({"target": target, "action": self.task.action}).posteriors["grasp"]
        with np.errstate(divide="ignore"):
            ll = np.log(np.maximum([post[g] for g in grasps], 1e-300)) - np.log(self._grasp_prior)
        ll -= ll.max()
        self._layout_ll = ll if self._layout_ll is None else self._layout_ll + ll
        self._layout_n += 1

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
            obs = self._start_gate(obs)
            t_last = obs.time
            ctx = self._context(obs)
            self.phase_t0 = obs.time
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
                    self.phase_t0 = obs.time
                cmd = self._saturate(cmd)
                self._send(cmd)
                self._record(obs, phase, cmd, ctx)
                if cmd.done:
                    completed = True
                    break
                if cmd.next_phase is not None and cmd.next_phase != phase:
                    if self._committed and self.filter is not None:
                        obs = self._look(
                            obs, self._phase_ready(phase, cmd.next_phase), "phase", limit=cfg.phase_look_time
                        )
                        if cmd.next_phase != "manipulation":
                            obs = self._look(obs, self._object_ready, "object")
                        t_last = obs.time
                    phase = cmd.next_phase
                    self.phase_t0 = obs.time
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
                changed = self._track(obs.time, phase)
                if changed and self._reprobe(obs.time, phase, ctx, changed):
                    self.phase_t0 = obs.time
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
            # seconds per phase from the log (ticks and phase events), as the replay of the log computes them
            times = self.log.phase_seconds(end=t_last)
            stopped = self._stop()
            self.log.outcome = {
                "completed": completed,
                "reason": reason,
                "phase_times": times,
                "end_time": t_last,
                "interpreted": self.interpreted,
                "context": self.context_summary(),
                "error": error,
                "ticks": ticks,
                "stopped": stopped,
                "learned_share": self.log.learned_share(),
            }
        return RunResult(completed, reason, times, self.answers, self.log)

    def context_summary(self) -> dict[str, Any]:
        """What the robot went by: the context mode, the object and grasp it used, the
        object when the reach started, the grasp decision, re-probes and looks (JSON)."""
        reg = self.posteriors.get("regime")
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
            current=obs.current,
        )
