"""A teleoperated attempt: the pilot's device drives the I-AUV, the attempt becomes a demonstration.

:class:`TeleopSession` builds the world (the valve panel or the pick
seabed, PyBullet GUI or DIRECT), prepares each attempt as the scripted
expert does (the valve task first estimates the current by station keeping),
then at every control tick

1. senses, updates the :class:`~missions.teleop.Monitor` and records the sample,
2. polls the :class:`~missions.teleop.InputDevice` for a
   :class:`~missions.teleop.Command` and passes the reading back
   (:meth:`~missions.teleop.InputDevice.feedback`, e.g. rumble on contact),
3. ends on done, abort or the world's time limit, else sends the command
   (saturated at the devices' full scale) and advances one tick.

The samples are labelled by the scripted experts' own recording code
(:class:`scenarios.expert.ValveExpert`, :class:`scenarios.expert_pick.PickExpert`):
the same state, features and phase thresholds, so a person's demonstrations
and the expert's train the same models.  Only ``source`` (``teleop:<world>``)
and ``meta`` (operator, input device, how the attempt ended, the monitor's
summary) tell them apart.
"""

from __future__ import annotations

import logging
import math
import os
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

import numpy as np

from cogskills.data import Demonstration
from cogskills.execution.robot import Observation
from cogskills.validation import ValidationError

from ._command import FULL_SCALE_TOOL, FULL_SCALE_VEHICLE, Command, InputDevice
from ._monitor import Monitor

__all__ = ["TASKS", "TeleopAttempt", "TeleopSession"]

log = logging.getLogger(__name__)

#: the teleoperated tasks
TASKS = ("valve", "pick")
_VALVE_OPTIONS = ("current", "valve", "friction", "start_distance", "noise", "current_direction", "gust_std")
_PICK_OPTIONS = ("object", "grasp", "action", "noise")
#: F/T force (N) of the valve recording's contact (the valve expert's, whose recording code is used)
CONTACT_FORCE = 3.0


@dataclass
class TeleopAttempt:
    """The outcome of one teleoperated attempt.

    Attributes
    ----------
    demonstration : Demonstration
        The labelled recording (also for an aborted attempt; see ``kept``).
    reason : str
        ``"done"``, ``"abort"`` or ``"time limit"``.
    success : bool
        The world's verdict.
    status : dict
        The world's JSON-able status at the end.
    monitor : dict of str to ndarray
        Every monitor reading (:meth:`Monitor.arrays`), one per sample.
    summary : dict
        The monitor's summary (peak force, time in contact, time per phase).
    screenshot : Path or None
        The GUI screenshot taken during the attempt, if one was asked for.
    """

    demonstration: Demonstration
    reason: str
    success: bool
    status: dict[str, Any]
    monitor: dict[str, np.ndarray]
    summary: dict[str, Any]
    screenshot: Path | None = None

    @property
    def kept(self) -> bool:
        """False when the pilot aborted: the attempt is not stored."""
        return self.reason != "abort"


def _json(d: Mapping[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in d.items():
        if isinstance(v, (np.generic,)):
            v = v.item()
        out[str(k)] = v
    return out


# --------------------------------------------------------------------------- tasks
class _ValveTask:
    """The valve world and the valve expert's recording code."""

    kind = "valve"

    def __init__(self, seed: int, gui: bool, options: dict[str, Any], engine: str = "pybullet") -> None:
        import scenarios
        from scenarios.estimator import CurrentEstimator
        from scenarios.expert import ValveExpert, phase_from_distance, regime_level

        options.setdefault("current", "none")
        options.setdefault("valve", 1)
        self.world = scenarios.load("valve_turning", seed=seed, engine=engine, gui=gui, **options)
        self.robot = self.world.robot
        self.recorder = ValveExpert(seed=seed)
        self.estimator = CurrentEstimator()
        self.label_phases = phase_from_distance
        self.current_level = regime_level
        self.time_limit = float(self.world.time_limit)
        self.force = np.zeros(3)
        self.rows: list[tuple[Any, ...]] = []

    def prepare(self, seed: int) -> Observation:
        from scenarios.estimator import begin_valve_attempt

        # the expert's protocol: calibrate once in calm water, estimate, publish, start the clock
        self.force = begin_valve_attempt(self.world, seed, self.estimator)
        self.rows = []
        self.contact: dict[str, list[float]] = {}  # the first contact (the trainer's valve-frame fit)
        return cast(Observation, self.robot.sense())

    def elapsed(self, obs: Observation) -> float:
        return float(self.world.attempt_time)

    def sample(self, obs: Observation, t: float) -> None:
        self.rows.append(self.recorder._row(self.world, obs, t))
        if not self.contact and obs.target_pose is not None and np.linalg.norm(obs.wrench[:3]) > CONTACT_FORCE:
            from scenarios.expert import contact_record

            a, b = contact_record(self.world, obs, np.asarray(obs.target_pose[:3], float))
            self.contact = {"contact_in_target": [float(v) for v in a], "contact_in_valve": [float(v) for v in b]}

    def distance(self, obs: Observation) -> float:
        """The distance the valve expert's recording labels the phases by."""
        return float(obs.distance)

    def progress(self) -> str:
        w = self.world
        return f"valve {math.degrees(w.valve_angle()):4.0f} deg{'  gripped' if w.engaged else ''}"

    def camera(self) -> dict[str, Any]:
        start = self.robot.start_pose
        mid = 0.5 * (np.asarray(start[:3]) + self.world.valve_origin)
        return {"cameraDistance": 3.2, "cameraYaw": -65.0, "cameraPitch": -22.0, "cameraTargetPosition": mid.tolist()}

    def demonstration(self, seed: int) -> Demonstration:
        from scenarios.expert import ANGLED_YAW

        demo = self.recorder._demo(self.world, self.rows, self.force, "perpendicular", seed, self.contact)
        reach = np.flatnonzero(demo.phase != "approach")
        yaw = float(demo.x[reach[0] if reach.size else -1, 3])
        strategy = "angled" if abs(yaw) > ANGLED_YAW / 2 else "perpendicular"
        return _relabel(demo, "teleop:valve_turning", {**demo.meta, "strategy": strategy})

    def succeeded(self) -> bool:
        return bool(self.world.succeeded())

    def status(self) -> dict[str, Any]:
        return _json(self.world.status())


class _PickTask:
    """The pick world and the pick expert's recording code."""

    kind = "pick"

    def __init__(self, seed: int, gui: bool, options: dict[str, Any], engine: str = "pybullet") -> None:
        import scenarios
        from scenarios.expert import regime_level
        from scenarios.expert_pick import phases_from_distance

        options = dict(options)
        name = "push" if options.pop("action", "pick-up") == "push" else "pick"
        self.world = scenarios.load(name, seed=seed, engine=engine, gui=gui, **options)
        self.robot = self.world.robot
        self.label_phases = phases_from_distance
        self.current_level = regime_level
        self.time_limit = float(getattr(self.world, "time_limit", 60.0))
        self.recorder: Any = None
        self.t0 = 0.0

    def prepare(self, seed: int) -> Observation:
        from scenarios.expert_pick import PickExpert

        self.world.reset(seed)
        # the expert's recorder senses once and keeps that first sample
        self.recorder = PickExpert(self.world, np.random.default_rng([seed, 17]))
        obs = cast(Observation, self.recorder.obs)
        self.t0 = float(obs.time)
        return obs

    def elapsed(self, obs: Observation) -> float:
        return float(obs.time) - self.t0

    def sample(self, obs: Observation, t: float) -> None:
        if obs is not self.recorder.obs:
            self.recorder._record(obs)
            self.recorder.obs = obs

    def distance(self, obs: Observation) -> float:
        """The distance the pick expert's recording labels the phases by (to the grasp point on the
        detected object)."""
        return float(self.recorder._sensed_distance(obs))

    def progress(self) -> str:
        w = self.world
        if w.action == "push":
            return f"pushed {w.pushed():.3f} m"
        jaw = "closed" if w.robot.arm.jaw_closed else "open"
        lift = w.lifted()
        return f"lift {0.0 if abs(lift) < 5e-4 else lift:.3f} m   jaw {jaw}"

    def camera(self) -> dict[str, Any]:
        return {
            "cameraDistance": 1.8,
            "cameraYaw": 75.0,
            "cameraPitch": -20.0,
            "cameraTargetPosition": self.world.world.start_positions[self.world.object].tolist(),
        }

    def demonstration(self, seed: int) -> Demonstration:
        ok = self.succeeded()
        demo: Demonstration = self.recorder.demonstration(ok, seed, label_by="sensed")  # what the pilot saw
        return _relabel(demo, f"teleop:{self.world.name or 'pick'}", dict(demo.meta))

    def succeeded(self) -> bool:
        return bool(self.world.succeeded())

    def status(self) -> dict[str, Any]:
        return _json(self.world.status())


def _relabel(demo: Demonstration, source: str, meta: Mapping[str, Any]) -> Demonstration:
    labels = {**demo.labels_json(), "source": source, "meta": dict(meta)}
    return Demonstration.from_parts(labels, demo.arrays())


# --------------------------------------------------------------------------- session
class TeleopSession:
    """A teleoperation session in one world: attempts driven by an input device.

    Parameters
    ----------
    task : {"valve", "pick"}
        The valve panel under a current (``scenarios.valve.ValveTurning``)
        or the pick seabed (``scenarios.pick.PickTask``, the vehicle held).
    seed : int
        World seed (the valve's start pose, the pick layout, the sensors).
    gui : bool
        Open the PyBullet GUI (when a display exists) and draw the monitor.
    operator : str
        Who demonstrates (kept in each demonstration's ``meta``).
    contact_force : float
        Force (N) the monitor shows as a contact.
    time_limit : float, optional
        Seconds per attempt; the world's own limit by default.
    engine : {"pybullet", "mujoco"}
        The world's physics engine (:func:`scenarios.engines`; the registry refuses one the
        task's world is not built on); a MuJoCo world is headless and refuses ``gui`` (a
        replayed script or the simulated operator drives it).
    **world_options
        Valve: ``current`` (none / moderate / high), ``valve`` (0-3), ``friction``...;
        pick: ``object``, ``grasp``, ``action``.

    Examples
    --------
    >>> from missions.teleop import ScriptedInput, TeleopSession
    >>> with TeleopSession("pick", seed=3, object="box", grasp="top") as s:  # doctest: +SKIP
    ...     attempt = s.run(ScriptedInput.from_file("pick.jsonl"))
    """

    def __init__(
        self,
        task: str,
        *,
        seed: int = 0,
        gui: bool = False,
        operator: str = "",
        contact_force: float = 3.0,
        time_limit: float | None = None,
        engine: str = "pybullet",
        **world_options: Any,
    ) -> None:
        if task not in TASKS:
            raise ValidationError(f"unknown teleoperation task {task!r}; expected one of {', '.join(TASKS)}")
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
            raise ValidationError(f"Expected seed as an integer, got {seed!r}")
        allowed = _VALVE_OPTIONS if task == "valve" else _PICK_OPTIONS
        unknown = sorted(set(world_options) - set(allowed))
        if unknown:
            raise ValidationError(f"unknown {task} world options {unknown}; expected some of {', '.join(allowed)}")
        if time_limit is not None and not (time_limit > 0 and math.isfinite(time_limit)):
            raise ValidationError(f"Expected a positive, finite time_limit in s, got {time_limit!r}")
        self.task_name = task
        self.seed = int(seed)
        self.operator = str(operator)
        self.world_options = {k: v for k, v in world_options.items() if k != "noise"}
        opts = dict(world_options)
        self.engine = str(engine)
        self._task: _ValveTask | _PickTask = (_ValveTask if task == "valve" else _PickTask)(
            self.seed, gui, opts, self.engine
        )
        self.world = self._task.world
        self.robot = self._task.robot
        self.gui = bool(getattr(self.robot.pb, "gui", False))
        self.dt = float(self.robot.control_dt)
        self.time_limit = float(time_limit) if time_limit is not None else self._task.time_limit
        self.monitor = Monitor(
            self._task.label_phases,
            self._task.current_level,
            contact_force=contact_force,
            client=self.robot.pb if self.gui else None,
        )
        if self.gui:
            self._setup_view()

    def _setup_view(self) -> None:
        pb = self.robot.pb
        import pybullet

        for flag in (
            pybullet.COV_ENABLE_GUI,
            pybullet.COV_ENABLE_KEYBOARD_SHORTCUTS,
            pybullet.COV_ENABLE_RGB_BUFFER_PREVIEW,
            pybullet.COV_ENABLE_DEPTH_BUFFER_PREVIEW,
            pybullet.COV_ENABLE_SEGMENTATION_MARK_PREVIEW,
        ):
            pb.configureDebugVisualizer(flag, 0)
        pb.resetDebugVisualizerCamera(**self._task.camera())

    def header(self) -> dict[str, Any]:
        """What a recording of this session needs to rebuild the world: task, seed, options."""
        world = {"seed": self.seed, **{k: v for k, v in self.world_options.items()}}
        return {"task": self.task_name, "world": world, "operator": self.operator, "engine": self.engine}

    # ------------------------------------------------------------------ attempt
    def run(
        self,
        device: InputDevice,
        *,
        seed: int | None = None,
        realtime: bool | None = None,
        screenshot: str | os.PathLike[str] | None = None,
        screenshot_at: float | None = None,
    ) -> TeleopAttempt:
        """One attempt driven by ``device``; the recording as a labelled demonstration.

        Parameters
        ----------
        device : InputDevice
        seed : int, optional
            Seed of this attempt (the valve's start pose, the sensors'
            noise); the session's seed by default.
        realtime : bool, optional
            Pace the simulation to the wall clock (default: in GUI mode).
        screenshot : path, optional
            Save a PNG of the GUI window (or of the scene in DIRECT mode)
            at ``screenshot_at`` seconds into the attempt, else at its end.

        Returns
        -------
        TeleopAttempt
        """
        if not isinstance(device, InputDevice):
            raise ValidationError(
                f"device must implement missions.teleop.InputDevice (name, start, poll, feedback, close), "
                f"got {type(device).__name__}"
            )
        seed = self.seed if seed is None else int(seed)
        realtime = self.gui if realtime is None else bool(realtime)
        task, dt = self._task, self.dt
        if task.kind == "valve":
            self.monitor.notice("estimating the current (station keeping)...")
        obs = task.prepare(seed)
        self.monitor.reset()
        device.start(self.world, dt)
        reason, shot = self._drive(device, obs, realtime, screenshot, screenshot_at)
        if screenshot is not None and shot is None:
            shot = self._screenshot(screenshot)
        demo = task.demonstration(seed)
        summary = self.monitor.summary()
        meta = {**demo.meta, "operator": self.operator, "input": device.name, "reason": reason, "monitor": summary}
        demo = _relabel(demo, demo.source, meta)
        log.info(
            "teleop %s attempt (seed %d): %s, success=%s, %d samples",
            self.task_name,
            seed,
            reason,
            demo.meta.get("success"),
            demo.n_samples,
        )
        return TeleopAttempt(demo, reason, task.succeeded(), task.status(), self.monitor.arrays(), summary, shot)

    def _drive(
        self,
        device: InputDevice,
        obs: Observation,
        realtime: bool,
        screenshot: str | os.PathLike[str] | None,
        screenshot_at: float | None,
    ) -> tuple[str, Path | None]:
        """The attempt's control loop, tick by tick until done, abort or the time limit.

        Returns why it ended (``"done"``, ``"abort"``, ``"time limit"``) and the
        screenshot taken at ``screenshot_at`` (None when none was taken yet).
        """
        task, robot, dt = self._task, self.robot, self.dt
        shot: Path | None = None
        reason = "time limit"
        hold_vehicle = bool(getattr(robot, "hold_vehicle", False))
        vlim, tlim = np.asarray(FULL_SCALE_VEHICLE), np.asarray(FULL_SCALE_TOOL)
        wall0 = time.perf_counter()
        try:
            while True:
                t = task.elapsed(obs)
                reading = self.monitor.update(obs, t, task.progress(), task.distance(obs))
                task.sample(obs, t)
                cmd = device.poll(t, obs, reading)
                device.feedback(reading)
                if screenshot is not None and shot is None and screenshot_at is not None and t >= screenshot_at:
                    shot = self._screenshot(screenshot)
                if cmd.abort:
                    reason = "abort"
                    break
                if cmd.done:
                    reason = "done"
                    break
                if t >= self.time_limit - 0.5 * dt:  # the tick closest to the limit ends it
                    break
                self._send(cmd, obs, hold_vehicle, vlim, tlim)
                obs = robot.advance(dt)
                if realtime:
                    lag = wall0 + task.elapsed(obs) - time.perf_counter()
                    if lag > 0:
                        time.sleep(lag)
        finally:
            robot.command_vehicle(np.zeros(4))
            robot.command_arm(np.zeros(4))
            device.close()
        return reason, shot

    def _send(self, cmd: Command, obs: Observation, hold_vehicle: bool, vlim: np.ndarray, tlim: np.ndarray) -> None:
        """Saturate ``cmd`` at the full scale and send it through the robot protocol.

        The tool velocity is along the vehicle's axes: turned into the world
        frame by the sensed heading.  With the tool input at zero the arm's
        joints hold still (the tool rides with the vehicle).
        """
        robot = self.robot
        if not hold_vehicle:
            robot.command_vehicle(np.clip(cmd.vehicle, -vlim, vlim))
        tool = np.clip(cmd.tool, -tlim, tlim)
        if np.any(tool != 0.0):
            yaw = float(obs.vehicle_pose[5])
            c, s = math.cos(yaw), math.sin(yaw)
            robot.command_end_effector(
                np.array([c * tool[0] - s * tool[1], s * tool[0] + c * tool[1], tool[2], tool[3]])
            )
        else:
            robot.command_arm(np.zeros(4))
        if cmd.gripper is not None:
            robot.command_gripper(bool(cmd.gripper))

    def _screenshot(self, path: str | os.PathLike[str]) -> Path:
        from ._screen import screenshot

        cam = self._task.camera()
        if self.engine != "pybullet":  # the world's own renderer, the same camera
            return Path(
                self.world.snapshot(
                    path,
                    target=cam["cameraTargetPosition"],
                    distance=cam["cameraDistance"],
                    yaw=cam["cameraYaw"],
                    pitch=cam["cameraPitch"],
                )
            )
        return screenshot(self.robot.pb, path, camera=cam)

    def close(self) -> None:
        """Release the world."""
        self.world.close()

    def __enter__(self) -> TeleopSession:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
