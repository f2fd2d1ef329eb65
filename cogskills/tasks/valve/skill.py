"""The valve-turning skill: p-DMP (or single DMP) approach and reach, torque-limited turning."""

from __future__ import annotations

import copy
import math
from enum import Enum
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ...execution._common import SafetyAbort, _world_to_body
from ...execution._config import ExecutorConfig
from ...execution._coupling import PhaseStopping, goal_shift
from ...execution._skill import Command, SkillBase, SkillContext
from ...geometry import rot_z, wrap_angle
from ...skills import AttractorDMP, ParametricDMP
from ...validation import ValidationError
from ._turn import (
    TARGET_ERROR_AT_REACH,
    TURN_COMPLIANCE,
    TURN_CONFIRM_BACK,
    TURN_FORCE_DEADBAND,
    TURN_HOLD_BAND,
    TURN_HOLD_GAIN,
    TURN_HOLD_SPEED,
    TURN_PUSH,
    turn_lateral,
)
from .config import ValveConfig
from .metrics import ValveFrameFit, ValveSwitches
from .state import ANGULAR, EE, EE_LATERAL, EE_ROLL, EE_X, VEHICLE, VEHICLE_YAW, ValveState

__all__ = [
    "HOLD_GAIN",
    "MISS_DEPTH",
    "PHASE_STOP_SCALE",
    "RECOVERY_BACKOFF",
    "RECOVERY_SPEED",
    "SLIP_MARGIN",
    "TURN_COMPLIANCE",
    "TURN_CONFIRM_BACK",
    "TURN_FORCE_DEADBAND",
    "TURN_HOLD_BAND",
    "TURN_HOLD_GAIN",
    "TURN_HOLD_SPEED",
    "TURN_PUSH",
    "TURN_RATE_GAIN",
    "TURN_RATE_MIN",
    "turn_lateral",
    "Recovery",
    "Turn",
    "ValveSkill",
]

#: model kinds the valve skill reproduces, by phase (manipulation is the turning controller)
_DMP_PHASES = ("approach", "reach")
#: the angular DoFs of the 8 (vehicle yaw, tool roll)
_ANGULAR = np.array(ANGULAR)
#: tracking error counted as one by the phase stopping, per DoF (m, rad): the vehicle's
#: position and yaw, the tool's position and roll
PHASE_STOP_SCALE = (0.05, 0.05, 0.05, 0.15, 0.02, 0.02, 0.02, 0.15)
#: recovery after a miss: the tool is this far past the bar face without contact, m: four
#: standard deviations of the fused target's error at the reach's range (``TARGET_ERROR_AT_REACH``)
MISS_DEPTH = 4.0 * TARGET_ERROR_AT_REACH
#: recovery: back straight off this far behind the bar face (m: as far again as a miss is past
#: it), at this speed (m/s: a quarter of the end-effector's safety limit, ``ExecutorConfig.ee_speed_limit``)
RECOVERY_BACKOFF = 2.0 * MISS_DEPTH
RECOVERY_SPEED = ExecutorConfig.ee_speed_limit / 4.0
#: the turn's rate: proportional to the angle left (gain 1/s, so the last radian slows it down) and
#: at least this (rad/s, so a turn never stalls short of the goal); its most is the skill's fitted
#: ``turn_rate`` (``ValveSwitches``, else ``ValveConfig.turn_rate``)
TURN_RATE_GAIN = 1.0
TURN_RATE_MIN = 0.05
#: a grip has slipped when the tool rolled this much more than the bar was seen to turn, and
#: this much since it last felt the valve's resistance (rad): the default of ``ValveConfig.slip_margin``
SLIP_MARGIN = ValveConfig.slip_margin
#: gain of the vehicle's pose hold while the tool turns or backs off (1/s): a fifth of the bandwidth
#: of the vehicle's velocity loop in surge (its gain and linear damping over its mass:
#: (300 + 20) N s/m / 140 kg = 2.3 rad/s), so the outer loop does not excite the inner one
HOLD_GAIN = 0.45


#: time the turned bar is held still before the sensed angle is trusted, s (about five detections)
_CONFIRM_TIME = 1.0
#: time constant of the running mean of the torque about the tool's axis (the grip's feel), s
_FEEL_TAU = 0.5


class Recovery(Enum):
    """Where the reach is: running its DMP, or recovering (after a slip or a miss)."""

    #: the reach's DMP runs
    NONE = "none"
    #: backing the tool straight off the bar
    BACK_OFF = "back off"
    #: holding still after asking for a new detection, until the track settles
    SETTLE = "settle"
    #: the grip slipped or the contact was lost in the turn: the next reach starts by backing off
    REGRASP = "regrasp"


class Turn(Enum):
    """Where the turn (manipulation) is."""

    #: the torque-limited controller turns the bar
    TURNING = "turning"
    #: the sensed bar is past the desired angle: held still until the estimate settles
    CONFIRMING = "confirming"
    #: turned: the tool backs off, then the task is done
    RETREATING = "retreating"


class ValveSkill(SkillBase):
    r"""Valve task: p-DMP (or single DMP) approach and reach, torque-limited turning.

    The approach and reach models come from the memory (``ValveConfig.kind_valve``):
    a :class:`~cogskills.skills.ParametricDMP` is reset for the regime of the robot's
    current estimate (:attr:`SkillContext.regime`; zero when the robot has none) and
    logs its influences; an :class:`~cogskills.skills.AttractorDMP` is reset to its
    own duration.  Any other model is refused.

    Approach and reach send the DMP's own velocities (vehicle and tool, in the valve
    frame built from the fused target estimate, so the goal follows the perceived
    valve), changed only by the general DMP extensions of
    :class:`~cogskills.execution.PhaseStopping` and by the safety layer: the roll DoF's goal
    follows the sensed bar angle (goal adaptation), the canonical system slows while
    the robot lags the DMP's commanded position (phase stopping, Ijspeert et al.,
    Neural Computation 2013), and the p-DMP takes the robot's current estimate at every
    tick it changes (eqs. 9-12 online, the phase kept).  ``ValveConfig.reach_mode``
    ``"dmp"`` runs the bare DMP instead (no goal adaptation, no phase stopping: the
    ablation of the extensions).  The approach hands over to the reach once the robot's
    sensed distance to the valve falls below the reach distance, and F/T contact (the
    force above the contact force) ends the reach: both switches are fitted from the
    demonstrations and stored with the skill (:class:`~cogskills.tasks.valve.ValveSwitches`
    in the leaf's metrics, ``cogskills.tasks.valve.switches``); a skill stored without
    them runs on ``ValveConfig.contact_force`` and ``reach_distance`` (logged as a
    "switch fallback" event).  A tool past the bar face
    without contact, a slip or a lost contact backs the tool straight off, asks the
    robot for a new detection of the target when it can give one, waits 1.5 s for the
    smoothed track and reaches again (at most ``max_regrasps`` times after a contact);
    those ticks are ``hand_written`` in the command's split (:attr:`Command.parts`), where
    the DMP's velocity from the sensed state is ``model`` and the goal adaptation's term
    (the same step from the adapted state, less that) ``coupling``; phase stopping paces
    the canonical system and adds no velocity term of its own, so its effect is in
    ``model``.

    Turning (manipulation): the torque-limited controller of Carrera et al. (the papers
    turn the valve with it, not with a learned model): the roll rate, at most the rate the
    demonstrations turned at (fitted and stored with the skill like the switches), drops
    to 0 as the sensed torque reaches ``torque_limit``, with a light push and the lateral law
    ``turn_lateral`` of ``cogskills.tasks.valve._turn`` (a compliance, and a hold on the contact
    point turned with the bar).
    The turn ends (held still ``1 s``, then the retreat) when the valve's estimated angle
    :math:`\hat\theta` reaches ``turn_angle`` :math:`\theta^*` (:meth:`turn_estimate`).  It
    fuses two references: the sensed bar angle :math:`\tilde\theta` now, and the valve's
    angle at the grasp plus the turn the arm's encoders measured since.  The first term of
    the second is the sensed bar averaged over the :math:`N` ticks :math:`t_j` it stood
    still before the grasp at :math:`t_g`, the second the tool's roll since the grasp,
    :math:`\phi - \phi_g`, times the turn ratio :math:`\hat\kappa` fitted from the
    demonstrations (stored with the switches, else ``ValveConfig.turn_ratio``); ``bar_weight``
    :math:`w` weighs them (1 after a regrasp: the bar may have turned in the slip):

    .. math::

        \hat\theta(t) = w\,\tilde\theta(t) + (1 - w)\left[\bar\theta_g
        + \hat\kappa\,(\phi(t) - \phi_g)\right], \qquad
        \bar\theta_g = \frac1N \sum_{t_j < t_g} \tilde\theta(t_j), \qquad
        \text{turned} \iff \hat\theta \ge \theta^*.

    The detector's orientation carries a slowly varying bias :math:`b` (Gauss-Markov, deviation
    :math:`\sigma_b`, time constant :math:`\tau`).  The sensed bar now is off by :math:`b(t)`
    (and the track's noise and lag); the grasp's angle by the bias's mean over the still bar's
    window of length :math:`T`, of variance

    .. math::

        \bar\sigma^2 = 2 \sigma_b^2 \frac{\tau}{T}
        \left[1 - \frac{\tau}{T}\left(1 - e^{-T/\tau}\right)\right] \le \sigma_b^2,

    and the encoders' roll by none of it, only by what the grip did not pass on to the valve
    beyond the compliance :math:`\hat\kappa` holds (a late engagement, a partial slip: it then
    reads the valve ahead).  For errors of deviations :math:`\sigma_1` (the bar now) and
    :math:`\sigma_2` (the grasp's angle plus the encoders' turn), correlated :math:`\rho`, the
    least-variance weight is :math:`w = (\sigma_2^2 - \rho\sigma_1\sigma_2) / (\sigma_1^2 +
    \sigma_2^2 - 2\rho\sigma_1\sigma_2)` (``ValveConfig.bar_weight``: 0, see there); a slip
    (the roll far past the bar's sensed change) is the slip logic's below.  ``bar_weight`` 1
    judges the end on the sensed bar alone (the ablation).
    A slip is judged by sight and by touch together: the tool has rolled
    ``slip_margin`` more than the bar was seen to turn, and has rolled that far since
    the F/T sensor last felt the valve's resistance (the running mean of the torque
    about the tool's axis at least ``slip_torque``).  The bar's track lags a
    turning bar, so sight alone calls a slip on a grip that holds.  The turn's command
    (and the vehicle's pose hold) is ``hand_written``.

    Parameters
    ----------
    config : ExecutorConfig
        The executor's settings (the control tick).
    valve : ValveConfig, optional
        The task's settings; by default ``config.tasks["valve-turn"]`` (or the defaults).
    """

    def __init__(self, config: ExecutorConfig, valve: ValveConfig | None = None) -> None:
        self.cfg = config
        self.valve = valve if valve is not None else config.task_settings("valve-turn", ValveConfig)
        self.dmp: ParametricDMP | AttractorDMP | None = None
        self.xd = np.zeros(8)
        self.contact: NDArray[np.float64] | None = None
        self.hold: NDArray[np.float64] | None = None
        self.theta0 = 0.0
        self.phi0 = 0.0
        self.felt = 0.0  # running mean of the torque about the tool's axis in the turn, N m
        self.roll_felt = 0.0  # the tool's roll when the grip was last felt, rad
        self.turn = Turn.TURNING
        self.retreat_until = 0.0  # end of the retreat (Turn.RETREATING), s
        self.confirm_until = 0.0  # end of holding the bar still to confirm the turn (Turn.CONFIRMING), s
        self.regrasps = 0
        self.recovery = Recovery.NONE
        self.no_contact = 0.0
        self.duration = 10.0
        self.settle_until = 0.0  # after a new detection: wait for the track until then (Recovery.SETTLE), s
        self._q: NDArray[np.float64] | None = None  # the regime the p-DMP runs with now
        self._roll_goal = 0.0  # the roll the DMP learned to end at (valve closed), rad
        self._x_cmd: NDArray[np.float64] | None = None  # the DMP's commanded position, last tick
        self.stopping = PhaseStopping(PHASE_STOP_SCALE, angular=_ANGULAR)
        self._rate = 1.0
        #: the DMP's velocity this tick from the sensed state (before the goal adaptation), (8,)
        self.xd_model: NDArray[np.float64] | None = None
        #: the switches in force: the stored skill's fitted ones, else the configured fallbacks
        self.contact_force = self.valve.contact_force
        self.reach_distance = self.valve.reach_distance
        self.turn_rate = self.valve.turn_rate
        self.turn_ratio = self.valve.turn_ratio
        #: the valve's angle at the grasp (the sensed bar averaged while it stood still), rad
        self.theta_grasp = 0.0
        self._bar_sum = 0.0  # sum of the sensed bar angle over the still bar's ticks, rad
        self._bar_n = 0
        self._frame_fit: ValveFrameFit | None = None  # the valve frame the trainer fitted, once read

    # ------------------------------------------------------------ the skill protocol
    @property
    def phase_rate(self) -> float:
        """Pace of the canonical system this tick (phase stopping; 1 without it), logged."""
        return self._rate

    def memory_kind(self, phase: str) -> str | None:
        """The configured DMP kind in the approach and the reach; no model to turn the valve."""
        return self.valve.kind_valve if phase in _DMP_PHASES else None

    def distance(self, ctx: SkillContext) -> float | None:
        """None: the network reads the robot's own distance to the valve."""
        return None

    def run_meta(self) -> dict[str, Any]:
        """The valve model kind the run uses (``ValveConfig.kind_valve``), for the run log."""
        return {"kind_valve": self.valve.kind_valve}

    def needs_target(self, phase: str) -> bool:
        """New detections are needed in the approach; near the panel the arm may hide the bar,
        and the reach and the turn run on the fused estimate and the F/T sensor."""
        return phase == "approach"

    def task_state(self, ctx: SkillContext) -> NDArray[np.float64]:
        """The 8 DoF in the valve frame built from the target estimate, shape (8,) (``ValveState``)."""
        o, R = self.frame(ctx)
        return ValveState.from_frame(ctx.obs.vehicle_pose, ctx.obs.ee_pose, o, R).as_array()

    def enter(self, phase: str, ctx: SkillContext) -> None:
        """Load the phase's DMP (approach, reach) or note the contact (manipulation)."""
        obs = ctx.obs
        if phase in _DMP_PHASES:
            self.dmp = self._model(ctx)
            self._read_switches(phase, ctx)
            self._reset_dmp(phase, ctx)
            # after a slip: back off first, then reach again
            self.recovery = Recovery.BACK_OFF if self.recovery is Recovery.REGRASP else Recovery.NONE
        if phase == "manipulation":
            self.contact = self.task_state(ctx)
            self.hold = np.array([*obs.vehicle_pose[:3], obs.vehicle_pose[5]])
            self.theta0 = self.bar_angle(ctx)
            self.theta_grasp = self._bar_sum / self._bar_n if self._bar_n else self.theta0
            self.phi0 = float(self.contact[EE_ROLL])
            self.felt = 0.0
            self.roll_felt = self.phi0
            self.no_contact = 0.0
            self.turn = Turn.TURNING

    # ------------------------------------------------------------ frame and models
    def frame(self, ctx: SkillContext) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Origin (3,) and rotation (3, 3) of the valve frame from the smoothed target estimate.

        The origin is the target point moved by :meth:`frame_offset` (the trainer's fit from
        the demonstrations, else ``ValveConfig.valve_frame_offset``)."""
        tr = ctx.target
        if tr.pos is None or tr.angles is None:
            raise SafetyAbort("target not seen: no valve frame")
        R = rot_z(float(tr.angles[2]))
        o = tr.pos + R @ self.frame_offset(ctx)
        return o, R

    def _fitted_frame(self, ctx: SkillContext) -> ValveFrameFit | None:
        """The valve frame stored with the memory's answer (kept once read: the turn has no model)."""
        fit = ValveFrameFit.of(getattr(ctx, "answer", None))
        if fit is not None:
            self._frame_fit = fit
        return self._frame_fit

    def frame_offset(self, ctx: SkillContext) -> NDArray[np.float64]:
        """Detected target point to valve-frame origin (3,), target frame, m: fitted from the
        demonstrations (:class:`ValveFrameFit`), or the configured fallback for older skills."""
        fit = self._fitted_frame(ctx)
        return np.asarray(self.valve.valve_frame_offset if fit is None else fit.offset, float)

    def bar_face(self, ctx: SkillContext) -> float:
        """Depth of the bar's face along the valve frame's x axis, m: the demonstrations' median
        contact depth, or ``-valve_frame_offset[0]`` for older skills."""
        fit = self._fitted_frame(ctx)
        return -float(self.valve.valve_frame_offset[0]) if fit is None else fit.contact_depth

    @staticmethod
    def bar_angle(ctx: SkillContext) -> float:
        """The sensed valve (bar) angle, rad."""
        angles = ctx.target.angles
        return 0.0 if angles is None else float(angles[0])

    def _model(self, ctx: SkillContext) -> ParametricDMP | AttractorDMP:
        ans = ctx.answer
        if ans is None:
            raise ValidationError("the valve skill needs a DMP from the memory in the approach and the reach")
        model = ans.model
        if isinstance(model, ParametricDMP):
            if self.valve.influence is not None and model.influence != self.valve.influence:
                model = copy.copy(model)
                model.set_params(influence=self.valve.influence)
            return model
        if isinstance(model, AttractorDMP):
            return model
        raise ValidationError(
            f"the memory's {ans.kind!r} skill {ans.skill_id} at {'/'.join(ans.key)} is a "
            f"{type(model).__name__}, not a ParametricDMP or AttractorDMP; re-train the valve skill"
        )

    def _read_switches(self, phase: str, ctx: SkillContext) -> None:
        """The switches stored with the phase's skill (fitted from its demonstrations), logged; a
        skill stored without them runs on ``ValveConfig.contact_force``, ``reach_distance`` and
        ``turn_rate``, ``turn_ratio`` (the turn keeps those of the reach before it: it has no model
        of its own)."""
        fitted = ValveSwitches.of(ctx.answer)
        names = ("contact_force", "reach_distance", "turn_rate", "turn_ratio")
        for name in names:
            v = getattr(fitted, name)
            setattr(self, name, v if v is not None else getattr(self.valve, name))
        missing = [k for k in names if getattr(fitted, k) is None]
        t = ctx.obs.time
        if missing:
            ctx.log.event(t, "switch fallback", phase=phase, missing=missing)
        ctx.log.event(t, "switches", phase=phase, **{k: getattr(self, k) for k in names})

    def _reset_dmp(self, phase: str, ctx: SkillContext) -> None:
        dmp = self.dmp
        if isinstance(dmp, ParametricDMP):  # the regime picks and blends the groups
            q = ctx.regime if ctx.regime is not None else np.zeros(dmp.params_.shape[1])
            dmp.reset(q)
            self._q = np.array(q, float)
            self.duration = float(dmp.blended_duration(q))
            ctx.log.event(ctx.obs.time, "influences", phase=phase, influences=[float(v) for v in dmp.influences(q)])
            self._roll_goal = float(np.sum([m * g.goal_[EE_ROLL] for m, g in zip(dmp.influences(q), dmp.dmps_)]))
        elif dmp is not None:
            dmp.reset()
            self.duration = float(dmp.duration_)
            self._roll_goal = float(dmp.goal_[EE_ROLL])
        self.xd = np.zeros(8)
        self._x_cmd = None
        self.stopping.reset()
        self._rate = 1.0

    def _follow_regime(self, ctx: SkillContext) -> None:
        """Eqs. 9-12 online: the p-DMP takes the robot's current estimate whenever it changes."""
        dmp = self.dmp
        q = ctx.regime
        if not isinstance(dmp, ParametricDMP) or q is None or self._q is None:
            return
        q = np.asarray(q, float)
        if q.shape == self._q.shape and np.array_equal(q, self._q):
            return
        dmp.set_parameter(q)  # the phase is kept: the blend changes as smoothly as the estimate
        self._q = q.copy()
        self.duration = float(dmp.blended_duration(q))

    def _dmp_velocity(
        self,
        x: NDArray[np.float64],
        dt: float,
        ctx: SkillContext | None = None,
        sensed: NDArray[np.float64] | None = None,
    ) -> NDArray[np.float64]:
        """The DMP's velocity (8,) from state ``x`` (the goal-adapted state); ``sensed``, the state
        before the goal adaptation, also gives :attr:`xd_model`: the velocity the same step
        gives without it (the goal adaptation's term is the difference)."""
        if self.dmp is None:
            raise ValidationError("the valve skill has no DMP: enter the approach or the reach first")
        if ctx is not None:
            self._follow_regime(ctx)
        self._rate = self.stopping.update(self._x_cmd, x, dt) if self._extended else 1.0
        self.xd_model = None
        if sensed is not None and not np.array_equal(sensed, x):
            ghost = copy.deepcopy(self.dmp)  # the same step from the state the DMP would see unadapted
            self.xd_model = np.asarray(ghost.step(sensed, self.xd, dt, phase_rate=self._rate)[1], float)
        x_cmd, xd = self.dmp.step(x, self.xd, dt, phase_rate=self._rate)
        self._x_cmd = np.asarray(x_cmd, float)
        self.xd = np.asarray(xd, float)
        return self.xd

    # ------------------------------------------------------------ set-points
    def _vehicle_cmd(self, ctx: SkillContext, v_frame: NDArray[np.float64], yaw_rate: float) -> NDArray[np.float64]:
        _, R = self.frame(ctx)
        v_body = _world_to_body(R @ v_frame, float(ctx.obs.vehicle_pose[5]))
        return np.array([v_body[0], v_body[1], v_body[2], yaw_rate])

    def _ee_cmd(self, ctx: SkillContext, v_frame: NDArray[np.float64], roll_rate: float) -> NDArray[np.float64]:
        _, R = self.frame(ctx)
        return np.array([*(R @ v_frame), roll_rate])

    def _hold_vehicle(self, ctx: SkillContext) -> NDArray[np.float64]:
        obs = ctx.obs
        hold = self.hold if self.hold is not None else np.array([*obs.vehicle_pose[:3], obs.vehicle_pose[5]])
        e = hold[:3] - obs.vehicle_pose[:3]
        ey = float(wrap_angle(hold[3] - obs.vehicle_pose[5]))
        v_body = _world_to_body(HOLD_GAIN * e, float(obs.vehicle_pose[5]))
        return np.array([*v_body, HOLD_GAIN * ey])

    def _look_again(self, ctx: SkillContext) -> None:
        """Ask the robot for a new detection of the target (a robot without one keeps its track)."""
        if ctx.redetect():
            ctx.log.event(ctx.obs.time, "redetect")
        # the smoothed track forgets the old detection in ~1.5 s (0.8 ** 15 < 4 %)
        self.recovery = Recovery.SETTLE
        self.settle_until = ctx.obs.time + 1.5

    def _reach(self, ctx: SkillContext, x: NDArray[np.float64], force: float, bar: float) -> Command:
        obs = ctx.obs
        dt = self.cfg.dt
        tgt = self.bar_face(ctx)  # the bar's face along the frame's x axis
        if self.recovery is not Recovery.NONE:
            # recovery (after a slip or a miss): back straight off, look again, reach again from there
            veh = self._hold_vehicle(ctx) if self.hold is not None else np.zeros(4)
            v = np.zeros(3)
            if self.recovery is Recovery.BACK_OFF:
                v[0] = -RECOVERY_SPEED
                if x[EE_X] < tgt - RECOVERY_BACKOFF:
                    self._look_again(ctx)
            elif self.recovery is Recovery.SETTLE and obs.time >= self.settle_until:
                self.recovery = Recovery.NONE
                self._reset_dmp("reach", ctx)  # the reach starts again from here
            return self._own(veh, self._ee_cmd(ctx, v, 0.0))
        xd = self._dmp_velocity(self._adapted(x, bar), dt, ctx, sensed=x)
        cmd = self._model_command(ctx, xd)
        if force > self.contact_force:
            cmd.next_phase = "manipulation"  # force-based termination (F/T contact)
        elif x[EE_X] > tgt + MISS_DEPTH:
            self.recovery = Recovery.BACK_OFF  # past the bar without contact: back off and look again
            self.hold = np.array([*obs.vehicle_pose[:3], obs.vehicle_pose[5]])
        return cmd

    def _felt_grip(self, torque: float, dt: float) -> bool:
        """Fold one F/T torque about the tool's axis (N m) into the running mean; True while
        the mean shows the valve's resistance (at least ``slip_torque``)."""
        a = 1.0 - math.exp(-dt / _FEEL_TAU)
        self.felt += a * (torque - self.felt)
        return self.valve.slip_torque > 0 and self.felt >= self.valve.slip_torque

    @property
    def _extended(self) -> bool:
        """The general DMP extensions are on (off in the bare-DMP ablation)."""
        return self.valve.reach_mode != "dmp"

    def _adapted(self, x: NDArray[np.float64], bar: float) -> NDArray[np.float64]:
        """Goal adaptation: the roll DoF's goal follows the sensed bar angle."""
        if self.dmp is None or not self._extended:
            return x
        return goal_shift(x, EE_ROLL, bar, self._roll_goal)

    def _setpoints(self, ctx: SkillContext, xd: NDArray[np.float64]) -> NDArray[np.float64]:
        """Velocities of the 8 DoF in the valve frame as vehicle and end-effector set-points (8,)."""
        veh = self._vehicle_cmd(ctx, xd[VEHICLE], float(xd[VEHICLE_YAW]))
        ee = self._ee_cmd(ctx, xd[EE], float(xd[EE_ROLL]))
        return np.concatenate([veh, ee])

    def _model_command(self, ctx: SkillContext, xd: NDArray[np.float64]) -> Command:
        """The DMP's velocities as set-points: the model's own, plus the goal adaptation's term
        (``coupling``: what the step gave more than from the unadapted state, :meth:`_dmp_velocity`)."""
        raw = self.xd_model if self.xd_model is not None else xd
        model = self._setpoints(ctx, np.asarray(raw, float))
        return Command.from_parts({"model": model, "coupling": self._setpoints(ctx, xd) - model})

    @staticmethod
    def _own(vehicle: NDArray[np.float64], ee: NDArray[np.float64], **fields: Any) -> Command:
        """A command of the skill's own laws (no model): all of it ``hand_written``."""
        return Command.from_parts({"hand_written": np.concatenate([vehicle, ee])}, **fields)

    def command(self, phase: str, ctx: SkillContext, tp: float) -> Command:
        """Set-points of the approach and reach (the DMPs) and of the turning controller."""
        obs = ctx.obs
        dt = self.cfg.dt
        x = self.task_state(ctx)
        force = float(np.linalg.norm(obs.wrench[:3]))
        bar = self.bar_angle(ctx)
        if phase != "manipulation" and ctx.target.angles is not None and not self.regrasps:
            self._bar_sum += bar  # the bar stands still until the grasp: its angle is averaged
            self._bar_n += 1
        if phase == "approach":
            xd = self._dmp_velocity(self._adapted(x, bar), dt, ctx, sensed=x)
            cmd = self._model_command(ctx, xd)
            T = self.duration
            d = obs.distance
            near = self.reach_distance is not None and np.isfinite(d) and d < self.reach_distance
            if near or (tp > 1.2 * T and np.linalg.norm(xd[VEHICLE]) < 0.01):
                cmd.next_phase = "reach"
            elif ctx.filtered_phase == "reach" and ctx.phase_confidence > 0.9 and tp > 0.8 * T:
                cmd.next_phase = "reach"
            return cmd
        if phase == "reach":
            return self._reach(ctx, x, force, bar)
        return self._turn(ctx, x, force, bar)

    def turn_estimate(self, bar: float, roll: float) -> float:
        r"""The valve's estimated angle in the turn, rad (see the class docstring).

        Parameters
        ----------
        bar : float
            The sensed bar angle now, rad.
        roll : float
            The tool's roll now (``EE_ROLL``, from the arm's encoders), rad.

        Returns
        -------
        float
            :math:`w \tilde\theta + (1 - w) [\bar\theta_g + \hat\kappa (\phi - \phi_g)]`,
            :math:`w` = ``ValveConfig.bar_weight`` (1 after a regrasp).
        """
        w = 1.0 if self.regrasps else self.valve.bar_weight  # after a slip: the sensed bar alone
        return w * float(bar) + (1.0 - w) * (self.theta_grasp + self.turn_ratio * (float(roll) - self.phi0))

    def _turn(self, ctx: SkillContext, x: NDArray[np.float64], force: float, bar: float) -> Command:
        """Manipulation: torque-limited turning to the desired angle, then retreat."""
        obs = ctx.obs
        dt = self.cfg.dt
        cfg = self.valve
        veh = self._hold_vehicle(ctx)
        if self.turn is Turn.RETREATING:
            if obs.time >= self.retreat_until:
                return self._own(veh, np.zeros(4), done=True)
            return self._own(veh, self._ee_cmd(ctx, np.array([-RECOVERY_SPEED, 0.0, 0.0]), 0.0))
        est = self.turn_estimate(bar, float(x[EE_ROLL]))
        # hold still before letting go (a noisy estimate's first crossing is early); turn on if it falls back
        if est >= cfg.turn_angle or (self.turn is Turn.CONFIRMING and est >= cfg.turn_angle - TURN_CONFIRM_BACK):
            report = {"angle": est, "bar": bar, "grasp": self.theta_grasp, "turned": float(x[EE_ROLL]) - self.phi0}
            if self.turn is not Turn.CONFIRMING:
                self.turn = Turn.CONFIRMING
                self.confirm_until = obs.time + _CONFIRM_TIME
                ctx.log.event(obs.time, "turn check", **report)
            if obs.time >= self.confirm_until:
                self.turn = Turn.RETREATING
                self.retreat_until = obs.time + 2.0
                ctx.log.event(obs.time, "turned", **report)
            return self._own(veh, self._ee_cmd(ctx, np.array([TURN_PUSH, 0.0, 0.0]), 0.0))
        self.turn = Turn.TURNING
        contact = self.contact if self.contact is not None else x
        torque = float(np.linalg.norm(obs.wrench[3:]))
        scale = float(np.clip((cfg.torque_limit - torque) / (cfg.torque_limit - cfg.torque_soft), 0.0, 1.0))
        rate = float(np.clip(TURN_RATE_GAIN * (cfg.turn_angle - est), TURN_RATE_MIN, self.turn_rate)) * scale
        # the grip point turns with the bar about the (estimated) valve axis, the frame's x axis
        c, s_ = math.cos(bar - self.theta0), math.sin(bar - self.theta0)
        p0 = contact[EE_LATERAL]
        p_set = np.array([c * p0[0] - s_ * p0[1], s_ * p0[0] + c * p0[1]])
        lateral = turn_lateral(p_set, x[EE_LATERAL], obs.wrench, obs.ee_pose[3:6], self.frame(ctx)[1])
        v = np.array([TURN_PUSH, *lateral])
        roll = float(x[EE_ROLL])
        turned = float(x[EE_ROLL] - self.phi0)
        self.no_contact = self.no_contact + dt if force < 0.3 else 0.0
        if self._felt_grip(float(obs.wrench[3]), dt):
            self.roll_felt = roll
        # the tool rolled well past the bar (seen) and turns without resistance (felt), or it
        # rolled past the whole turn
        seen = turned > (bar - self.theta0) + cfg.slip_margin
        unfelt = cfg.slip_torque <= 0 or roll - self.roll_felt > cfg.slip_margin
        slipped = (seen and unfelt) or turned > cfg.turn_angle + cfg.slip_margin
        if slipped or self.no_contact > 2.0:
            why = "grip slipped" if slipped else "contact lost"
            if self.regrasps >= cfg.max_regrasps:
                raise SafetyAbort(why)
            self.regrasps += 1
            ctx.log.event(obs.time, "regrasp", reason=why, count=self.regrasps, torque=round(self.felt, 3))
            self.recovery = Recovery.REGRASP
            back = np.array([-RECOVERY_SPEED, 0.0, 0.0])
            return self._own(veh, self._ee_cmd(ctx, back, 0.0), next_phase="reach")
        return self._own(veh, self._ee_cmd(ctx, v, rate))
