"""Teleoperated demonstrations: a person drives the I-AUV, each attempt becomes a demonstration.

After Santos et al. (pilots demonstrating with a gamepad, a 3D view and a
User Monitor) and Carrera et al. (teaching by teleoperation): a
:class:`TeleopSession` runs the valve or the pick world, an
:class:`InputDevice` turns the pilot's actions into one :class:`Command`
per control tick, the :class:`Monitor` shows the distance to the target, the
contact and force, the phase and the current level, and the attempt comes
out as a :class:`cogskills.data.Demonstration` labelled exactly as the
scripted expert's are.

Devices: :class:`Gamepad` (pygame, rumble on contact), :class:`Keyboard`
(PyBullet GUI key events), :class:`ScriptedInput` (a recorded input
script, replayed headless), :class:`InputRecorder` (writes what a live
device produced into such a script) and :class:`SimulatedOperator` (a
seeded stand-in person for headless runs).
"""

from ._command import (
    FULL_SCALE_TOOL,
    FULL_SCALE_VEHICLE,
    SCRIPT_FORMAT,
    SCRIPT_VERSION,
    Command,
    InputDevice,
    InputRecorder,
    ScriptedInput,
    TimedCommand,
    is_script_file,
    read_script,
    write_script,
)
from ._gamepad import Gamepad, GamepadMapping, stick_response
from ._keyboard import KEYS, Keyboard
from ._monitor import PHASE_COLORS, Monitor, MonitorReading
from ._operator import SimulatedOperator
from ._screen import decode_xwd, screenshot
from ._session import TASKS, TeleopAttempt, TeleopSession

__all__ = [
    "Command",
    "FULL_SCALE_TOOL",
    "FULL_SCALE_VEHICLE",
    "Gamepad",
    "GamepadMapping",
    "InputDevice",
    "InputRecorder",
    "KEYS",
    "Keyboard",
    "Monitor",
    "MonitorReading",
    "PHASE_COLORS",
    "SCRIPT_FORMAT",
    "SCRIPT_VERSION",
    "ScriptedInput",
    "SimulatedOperator",
    "TASKS",
    "TeleopAttempt",
    "TeleopSession",
    "TimedCommand",
    "decode_xwd",
    "read_script",
    "screenshot",
    "stick_response",
    "is_script_file",
    "write_script",
]
