"""The one input interface of teleoperation: a command per tick, and recorded input scripts.

A device (gamepad, keyboard, recorded script, simulated operator) turns what
the pilot does into a :class:`Command` at every control tick.  An
:class:`InputRecorder` wraps a live device and writes what it produced into a
script of timed inputs (JSON lines); :class:`ScriptedInput` plays such a
script back, so a whole demonstration replays headless.

Script format (UTF-8 JSON lines)
--------------------------------
The first line may be a header ``{"format": "cogskills-teleop", "version": 1,
"task": "valve", "world": {"seed": 0, ...}, "device": "gamepad", "dt": 0.1,
"operator": "..."}`` naming the world the recording was made in.  Every other
line is one timed input::

    {"t": 2.5, "vehicle": [0.1, 0, 0, 0], "tool": [0, 0, 0, 0],
     "gripper": null, "done": false, "abort": false}

``t`` (s since the attempt started, non-decreasing) is required; the other
keys default to zero velocities, no gripper change and no end.  Velocities
hold until the next line (zero-order hold, as a stick held still); the
gripper, done and abort act once, on the tick the line takes effect.  A line
takes effect on the first tick at most half a tick before its time.  When the
last line has taken effect and the script says neither done nor abort, the
recording has ended and the script reports done.
"""

from __future__ import annotations

import io
import json
import os
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from cogskills._limits import (
    MAX_SCRIPT_BYTES,
    MAX_SCRIPT_INPUTS,
    MAX_SCRIPT_LINE_CHARS,
    MAX_TIME_S,
    loads_json,
)
from cogskills.execution.robot import Observation
from cogskills.validation import ValidationError, format_bytes

__all__ = [
    "FULL_SCALE_TOOL",
    "FULL_SCALE_VEHICLE",
    "SCRIPT_FORMAT",
    "SCRIPT_VERSION",
    "Command",
    "InputDevice",
    "InputRecorder",
    "ScriptedInput",
    "TimedCommand",
    "is_script_file",
    "read_script",
    "write_script",
]

#: value of the header's ``format`` key
SCRIPT_FORMAT = "cogskills-teleop"
#: version of the script format this module writes and reads
SCRIPT_VERSION = 1
#: vehicle velocity of a full stick deflection (surge, sway, heave m/s, yaw rate rad/s); the
#: session saturates every command here
FULL_SCALE_VEHICLE: tuple[float, float, float, float] = (0.25, 0.15, 0.15, 0.25)
#: tool velocity of a full deflection (forward, left, up m/s, roll rate rad/s); the session
#: saturates every command here
FULL_SCALE_TOOL: tuple[float, float, float, float] = (0.1, 0.1, 0.1, 0.5)
_LINE_KEYS = ("t", "vehicle", "tool", "gripper", "done", "abort")
_ZERO4 = (0.0, 0.0, 0.0, 0.0)


def _vector4(name: str, value: Any) -> NDArray[np.float64]:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        arr = np.empty(0)
    if arr.shape != (4,) or not np.all(np.isfinite(arr)):
        raise ValidationError(f"{name} must be 4 finite numbers, got {value!r}")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class Command:
    """What the pilot asks for during one control tick.

    Parameters
    ----------
    vehicle : array-like, shape (4,)
        Body velocity set-point ``(surge, sway, heave, yaw rate)``, m/s and
        rad/s (ignored when the vehicle is held, as in the pick task).
    tool : array-like, shape (4,)
        Tool-tip velocity ``(forward, left, up)`` along the vehicle's axes,
        m/s, and the tool's roll rate, rad/s.  The arm cancels the vehicle's
        own motion; with the tool input at zero the arm's joints hold still.
    gripper : bool or None
        Close (True) or open (False) the jaw; None keeps it as it is.
    done : bool
        The pilot ends the attempt (it becomes a demonstration).
    abort : bool
        The pilot throws the attempt away.
    """

    vehicle: NDArray[np.float64] = field(default_factory=lambda: _vector4("vehicle", _ZERO4))
    tool: NDArray[np.float64] = field(default_factory=lambda: _vector4("tool", _ZERO4))
    gripper: bool | None = None
    done: bool = False
    abort: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "vehicle", _vector4("vehicle", self.vehicle))
        object.__setattr__(self, "tool", _vector4("tool", self.tool))
        if self.gripper is not None and not isinstance(self.gripper, (bool, np.bool_)):
            raise ValidationError(f"gripper must be true, false or null, got {self.gripper!r}")
        for name in ("done", "abort"):
            if not isinstance(getattr(self, name), (bool, np.bool_)):
                raise ValidationError(f"{name} must be true or false, got {getattr(self, name)!r}")

    @classmethod
    def idle(cls) -> Command:
        """Sticks released: zero velocities, no gripper change."""
        return cls()

    def same_motion(self, other: Command) -> bool:
        """True when both hold the same velocities and neither changes the gripper or ends."""
        return (
            np.array_equal(self.vehicle, other.vehicle)
            and np.array_equal(self.tool, other.tool)
            and self.gripper is None
            and other.gripper is None
            and not (self.done or self.abort or other.done or other.abort)
        )

    def to_json(self, t: float) -> dict[str, Any]:
        """The script line of this command at time ``t``."""
        return {
            "t": float(t),
            "vehicle": [float(v) for v in self.vehicle],
            "tool": [float(v) for v in self.tool],
            "gripper": None if self.gripper is None else bool(self.gripper),
            "done": bool(self.done),
            "abort": bool(self.abort),
        }

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Command):
            return NotImplemented
        return (
            np.array_equal(self.vehicle, other.vehicle)
            and np.array_equal(self.tool, other.tool)
            and self.gripper == other.gripper
            and self.done == other.done
            and self.abort == other.abort
        )

    __hash__ = None  # type: ignore[assignment]


@dataclass(frozen=True)
class TimedCommand:
    """One line of an input script: a :class:`Command` taking effect at ``t`` seconds."""

    t: float
    command: Command


@runtime_checkable
class InputDevice(Protocol):
    """Anything that turns a pilot's actions into one :class:`Command` per tick.

    The session calls :meth:`start` once per attempt, then at every control
    tick :meth:`poll` (with the attempt time, the robot's observation and the
    monitor's reading, what the pilot sees) and :meth:`feedback` (e.g. rumble
    on contact), and :meth:`close` when the attempt ends.
    """

    name: str

    def start(self, world: Any, dt: float) -> None:
        """Get ready for an attempt in ``world`` with control ticks of ``dt`` s."""
        ...

    def poll(self, t: float, obs: Observation, reading: Any) -> Command:
        """The command for the tick at attempt time ``t`` s."""
        ...

    def feedback(self, reading: Any) -> None:
        """React to the monitor's reading (haptic cues); may do nothing."""
        ...

    def close(self) -> None:
        """Release the device for this attempt."""
        ...


# --------------------------------------------------------------------------- scripts
def _parse_line(where: str, obj: Any) -> TimedCommand:
    if not isinstance(obj, dict):
        raise ValidationError(f"{where}: expected a JSON object with key 't', got {type(obj).__name__}")
    unknown = sorted(set(obj) - set(_LINE_KEYS))
    if unknown:
        raise ValidationError(f"{where}: unknown keys {unknown}; an input line has {', '.join(_LINE_KEYS)}")
    if "t" not in obj:
        raise ValidationError(f"{where}: the input has no time 't' (seconds since the attempt started)")
    t = obj["t"]
    if isinstance(t, bool) or not isinstance(t, (int, float)) or not 0 <= t <= MAX_TIME_S:
        raise ValidationError(f"{where}: 't' must be a time from 0 to {MAX_TIME_S:g} s (MAX_TIME_S), got {t!r}")
    try:
        cmd = Command(
            vehicle=obj.get("vehicle", _ZERO4),
            tool=obj.get("tool", _ZERO4),
            gripper=obj.get("gripper"),
            done=obj.get("done", False),
            abort=obj.get("abort", False),
        )
    except ValidationError as exc:
        raise ValidationError(f"{where}: {exc}") from None
    return TimedCommand(float(t), cmd)


def _read_lines(fh: IO[str], name: str, inputs: list[TimedCommand]) -> dict[str, Any]:
    """Parse the lines of ``fh`` one at a time into ``inputs``; returns the header.

    Every line is read with a bound (``MAX_SCRIPT_LINE_CHARS``), the text in
    all and the inputs are counted (``MAX_SCRIPT_BYTES``, ``MAX_SCRIPT_INPUTS``)
    and each line's JSON is parsed with bounded nesting and numbers, so no
    file (a huge one, ``/dev/zero``) takes more memory than the limits allow.
    """
    header: dict[str, Any] = {}
    chars = 0
    lineno = 0
    while True:
        raw = fh.readline(MAX_SCRIPT_LINE_CHARS + 1)
        if not raw:
            break
        lineno += 1
        where = f"{name}:{lineno}"
        if len(raw) > MAX_SCRIPT_LINE_CHARS:
            raise ValidationError(
                f"{where}: the line is longer than {MAX_SCRIPT_LINE_CHARS} characters (MAX_SCRIPT_LINE_CHARS); "
                f"each line is one timed input"
            )
        chars += len(raw)
        if chars > MAX_SCRIPT_BYTES:
            raise ValidationError(
                f"{where}: the script is longer than {format_bytes(MAX_SCRIPT_BYTES)} (MAX_SCRIPT_BYTES)"
            )
        line = raw.strip()
        if not line:
            continue
        try:
            obj = loads_json(line)
        except json.JSONDecodeError as exc:
            raise ValidationError(f"{where}: not JSON ({exc.msg}); each line is one JSON object") from None
        except ValidationError as exc:
            raise ValidationError(f"{where}: {exc}") from None
        if isinstance(obj, dict) and "format" in obj:
            if inputs or header:
                raise ValidationError(f"{where}: a header may only be the first line")
            if obj["format"] != SCRIPT_FORMAT:
                raise ValidationError(f"{where}: format {obj['format']!r} is not {SCRIPT_FORMAT!r}")
            if obj.get("version") != SCRIPT_VERSION:
                raise ValidationError(
                    f"{where}: script version {obj.get('version')!r}; this cogskills reads version {SCRIPT_VERSION}"
                )
            world = obj.get("world", {})
            if not isinstance(world, dict):
                raise ValidationError(f"{where}: header 'world' must be an object of world options")
            header = dict(obj)
            continue
        item = _parse_line(where, obj)
        if inputs and item.t < inputs[-1].t:
            raise ValidationError(
                f"{where}: t={item.t!r} comes before the previous line's t={inputs[-1].t!r}; sort the inputs by time"
            )
        if len(inputs) >= MAX_SCRIPT_INPUTS:
            raise ValidationError(
                f"{where}: the script holds more than {MAX_SCRIPT_INPUTS} inputs (MAX_SCRIPT_INPUTS); "
                f"split the recording"
            )
        inputs.append(item)
    return header


def read_script(source: str | os.PathLike[str] | IO[str]) -> tuple[dict[str, Any], list[TimedCommand]]:
    """Read an input script: its header (``{}`` when it has none) and its timed commands.

    Parameters
    ----------
    source : path or text file
        JSON lines as described in the module documentation.

    Returns
    -------
    header : dict
    inputs : list of TimedCommand
        In file order, times non-decreasing.

    Raises
    ------
    ValidationError
        Naming the file, the line and the field for any malformed input.
    """
    header: dict[str, Any] = {}
    inputs: list[TimedCommand] = []
    if isinstance(source, (str, os.PathLike)):
        path = Path(source)
        name = str(path)
        try:
            with open(path, encoding="utf-8") as fh:
                if os.fstat(fh.fileno()).st_size > MAX_SCRIPT_BYTES:
                    raise ValidationError(
                        f"{path}: the script holds {format_bytes(os.fstat(fh.fileno()).st_size)}; the limit is "
                        f"{format_bytes(MAX_SCRIPT_BYTES)} (MAX_SCRIPT_BYTES)"
                    )
                header = _read_lines(fh, name, inputs)
        except FileNotFoundError:
            raise ValidationError(f"{path}: no such input script") from None
        except (OSError, UnicodeDecodeError) as exc:
            raise ValidationError(f"{path}: cannot read the input script ({exc})") from None
    else:
        name = getattr(source, "name", "<script>")
        header = _read_lines(source, name, inputs)
    if not inputs:
        raise ValidationError(f'{name}: the script holds no inputs; add lines like {{"t": 0.0, "tool": [0, 0, 0, 0]}}')
    return header, inputs


def is_script_file(path: Path) -> bool:
    """Whether ``path`` is an input script (its first line is a header of this format)."""
    from cogskills._atomic import is_jsonl_header

    return is_jsonl_header(path, "format", SCRIPT_FORMAT)


def write_script(
    dest: str | os.PathLike[str] | IO[str],
    header: Mapping[str, Any],
    inputs: Iterable[TimedCommand],
    *,
    overwrite: bool = False,
) -> None:
    """Write ``header`` (the format keys are added) and ``inputs`` as JSON lines.

    A path is written beside itself and renamed into place
    (the file-writing rule of `docs/reliability.md`): never through a symbolic link, and an
    existing file is replaced only with ``overwrite`` and only when it is
    an input script (:func:`is_script_file`).
    """
    head = {"format": SCRIPT_FORMAT, "version": SCRIPT_VERSION, **dict(header)}
    lines = [json.dumps(head, sort_keys=True)] + [json.dumps(i.command.to_json(i.t)) for i in inputs]
    text = "\n".join(lines) + "\n"
    if isinstance(dest, (str, os.PathLike)):
        from cogskills._atomic import write_text

        write_text(dest, text, overwrite=overwrite, is_ours=is_script_file, what="an input script")
    else:
        dest.write(text)


class ScriptedInput:
    """Plays a recorded input script back, tick by tick (headless replay).

    Parameters
    ----------
    inputs : sequence of TimedCommand
        Sorted by time (as :func:`read_script` returns them).
    header : dict, optional
        The script's header (the world it was recorded in).

    Examples
    --------
    >>> dev = ScriptedInput.from_file("attempt.jsonl")  # doctest: +SKIP
    """

    name = "script"

    def __init__(self, inputs: Iterable[TimedCommand], header: Mapping[str, Any] | None = None) -> None:
        self.inputs = list(inputs)
        if not self.inputs:
            raise ValidationError("inputs is empty; a script needs at least one timed input")
        for a, b in zip(self.inputs, self.inputs[1:]):
            if b.t < a.t:
                raise ValidationError(f"inputs must be sorted by time; t={b.t!r} follows t={a.t!r}")
        self.header = dict(header or {})
        self._next = 0
        self._held = Command.idle()
        self._tol = 0.0

    @classmethod
    def from_file(cls, path: str | os.PathLike[str]) -> ScriptedInput:
        """Read a script written by :class:`InputRecorder` (or by hand)."""
        header, inputs = read_script(path)
        return cls(inputs, header)

    def start(self, world: Any, dt: float) -> None:
        """Rewind to the first input; inputs take effect within half a tick of ``dt``."""
        self._next = 0
        self._held = Command.idle()
        self._tol = 0.5 * float(dt)

    def poll(self, t: float, obs: Observation, reading: Any) -> Command:
        """The held velocities, with the gripper and end events of the inputs due by ``t``."""
        gripper: bool | None = None
        done = abort = False
        while self._next < len(self.inputs) and self.inputs[self._next].t <= t + self._tol:
            c = self.inputs[self._next].command
            self._held = c
            if c.gripper is not None:
                gripper = c.gripper
            done, abort = done or c.done, abort or c.abort
            self._next += 1
        if self._next >= len(self.inputs) and not abort:
            done = True  # the recording has ended
        return Command(self._held.vehicle, self._held.tool, gripper, done, abort)

    def feedback(self, reading: Any) -> None:
        """A script feels nothing."""

    def close(self) -> None:
        """Nothing to release."""


class InputRecorder:
    """Wraps a live device and writes what it produced into an input script.

    Only the ticks where the command changes are written (velocities hold
    until the next line), so replaying the script with :class:`ScriptedInput`
    gives the same command at every tick.

    Parameters
    ----------
    device : InputDevice
        The live device (gamepad, keyboard, simulated operator).
    path : path
        The ``.jsonl`` file written when the attempt ends (:meth:`close`).
    header : dict, optional
        Extra header keys (the session adds the task and the world).
    overwrite : bool
        Replace an existing script at ``path`` (never another kind of
        file); without it an existing file is refused when the attempt
        ends, so check it before the attempt starts.
    """

    def __init__(
        self,
        device: InputDevice,
        path: str | os.PathLike[str],
        header: Mapping[str, Any] | None = None,
        *,
        overwrite: bool = False,
    ) -> None:
        self.device = device
        self.path = Path(path)
        self.overwrite = overwrite
        self._written = False
        self.header: dict[str, Any] = dict(header or {})
        self.inputs: list[TimedCommand] = []
        self.name = device.name
        self._last: TimedCommand | None = None

    def start(self, world: Any, dt: float) -> None:
        """Start the wrapped device; forget inputs of an earlier attempt."""
        self.inputs = []
        self._last = None
        self.header.setdefault("device", self.device.name)
        self.header["dt"] = float(dt)
        self.device.start(world, dt)

    def poll(self, t: float, obs: Observation, reading: Any) -> Command:
        """The wrapped device's command, noted when it differs from the last one noted."""
        cmd = self.device.poll(t, obs, reading)
        self._last = TimedCommand(float(t), cmd)
        if not self.inputs or not cmd.same_motion(self.inputs[-1].command):
            self.inputs.append(self._last)
        return cmd

    def feedback(self, reading: Any) -> None:
        """Pass the monitor's reading to the wrapped device."""
        self.device.feedback(reading)

    def close(self) -> None:
        """Close the wrapped device and write the script.

        When the attempt went on after the last change (it ended on the time
        limit, say), a last line holds the command until the last tick, so
        the replay lasts as long.
        """
        self.device.close()
        last = self._last
        if last is not None and self.inputs and self.inputs[-1].t < last.t:
            self.inputs.append(TimedCommand(last.t, Command(last.command.vehicle, last.command.tool)))
        if self.inputs:  # a later attempt of the same recorder replaces its own script
            write_script(self.path, self.header, self.inputs, overwrite=self.overwrite or self._written)
            self._written = True

    def script(self) -> str:
        """The script recorded so far, as text."""
        buf = io.StringIO()
        write_script(buf, self.header, self.inputs)
        return buf.getvalue()
