"""A gamepad as a teleoperation device, through pygame's joystick API, with rumble on contact.

The default :class:`GamepadMapping` follows the Linux layout of Xbox-style
pads (axes 0/1 left stick, 3/4 right stick; buttons A, B, X, Y, LB, RB,
Back, Start = 0..7):

==================  =========================================================
sticks, RB up       vehicle: left stick surge / sway, right stick heave / yaw
sticks, RB held     tool: left stick forward / left, right stick up / roll
LB held             fine motion (30 % of the full scale)
A / B               close / open the gripper
Start / Back        done (keep the attempt) / abort (throw it away)
==================  =========================================================

Each axis has a dead zone and a cubic response (fine control near the
centre, full speed at full deflection).  Where the pad supports it
(``pygame.joystick.Joystick.rumble``, pygame >= 2.0.2), a contact seen by the
monitor makes it rumble, as the vibro-tactile cue of Santos et al.

pygame is an optional dependency (``pip install 'cogskills[teleop]'``); it is
imported when a gamepad is started, not with this module.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any

import numpy as np

from cogskills.execution.robot import Observation
from cogskills.validation import ValidationError

from ._command import FULL_SCALE_TOOL, FULL_SCALE_VEHICLE, Command

__all__ = ["Gamepad", "GamepadMapping", "stick_response"]


@dataclass(frozen=True)
class GamepadMapping:
    """Which axis and button does what (indices of pygame's joystick API).

    ``*_sign`` flips an axis (pygame's stick y axes grow downwards: pushing a
    stick forward gives a negative value, hence the default -1).
    """

    left_x: int = 0
    left_y: int = 1
    right_x: int = 3
    right_y: int = 4
    left_x_sign: float = -1.0
    left_y_sign: float = -1.0
    right_x_sign: float = -1.0
    right_y_sign: float = -1.0
    close: int = 0
    open: int = 1
    fine: int = 4
    tool_mode: int = 5
    abort: int = 6
    done: int = 7
    deadzone: float = 0.12
    #: weight of the cubic term of the response curve (0: linear)
    expo: float = 0.6

    def check(self) -> GamepadMapping:
        """Validate the dead zone and the response curve."""
        if not 0 <= self.deadzone < 1:
            raise ValidationError(f"Expected a deadzone in [0, 1), got {self.deadzone!r}")
        if not 0 <= self.expo <= 1:
            raise ValidationError(f"Expected expo in [0, 1], got {self.expo!r}")
        return self


def stick_response(value: float, deadzone: float, expo: float) -> float:
    """Stick deflection in [-1, 1] to a command fraction in [-1, 1].

    Zero inside the dead zone, then rescaled so the response is continuous
    and reaches 1 at full deflection: ``u = (|a| - dz) / (1 - dz)``,
    ``f = sign(a) ((1 - expo) u + expo u^3)``.
    """
    a = float(np.clip(value, -1.0, 1.0))
    if abs(a) <= deadzone:
        return 0.0
    u = (abs(a) - deadzone) / (1.0 - deadzone)
    return float(np.sign(a) * ((1.0 - expo) * u + expo * u**3))


class Gamepad:
    """A gamepad (pygame joystick) driving the vehicle and the tool.

    Parameters
    ----------
    index : int
        Which connected joystick to use.
    mapping : GamepadMapping, optional
    joystick : object, optional
        An already opened joystick (anything with pygame's ``get_axis``,
        ``get_button``, ``get_numaxes``, ``get_numbuttons`` and optionally
        ``rumble``); pygame is then neither imported nor pumped.
    vehicle_scale, tool_scale : sequence of 4 float
        Velocities of a full deflection.
    rumble : tuple of (low, high, ms)
        Strength of the low- and high-frequency motors (0-1) and duration of
        the contact rumble.
    """

    name = "gamepad"

    def __init__(
        self,
        index: int = 0,
        *,
        mapping: GamepadMapping | None = None,
        joystick: Any = None,
        vehicle_scale: tuple[float, ...] = FULL_SCALE_VEHICLE,
        tool_scale: tuple[float, ...] = FULL_SCALE_TOOL,
        rumble: tuple[float, float, int] = (0.4, 0.9, 250),
    ) -> None:
        self.index = int(index)
        self.mapping = (mapping or GamepadMapping()).check()
        self.joystick = joystick
        self._pygame: Any = None
        self.scale = (np.asarray(vehicle_scale, float), np.asarray(tool_scale, float))
        self.rumble_args = (float(rumble[0]), float(rumble[1]), int(rumble[2]))
        self._buttons: dict[int, bool] = {}
        self._contact = False
        self.rumbles = 0

    def start(self, world: Any, dt: float) -> None:
        """Open the joystick (pygame) unless one was given."""
        self._buttons = {}
        self._contact = False
        if self.joystick is not None:
            self._check_joystick()
            return
        os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
        # the PyBullet window has the focus: let the pad's events through anyway
        os.environ.setdefault("SDL_JOYSTICK_ALLOW_BACKGROUND_EVENTS", "1")
        if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
            os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
        try:
            import pygame
        except ImportError:
            raise ValidationError(
                "gamepad input needs pygame: pip install 'cogskills[teleop]' (or pygame>=2.5)"
            ) from None
        pygame.display.init()
        pygame.joystick.init()
        count = pygame.joystick.get_count()
        if count == 0:
            raise ValidationError("no gamepad found; connect one (pygame sees 0 joysticks) or use --input keyboard")
        if not 0 <= self.index < count:
            raise ValidationError(f"gamepad index {self.index} is out of range; pygame sees {count} (0..{count - 1})")
        self._pygame = pygame
        self.joystick = pygame.joystick.Joystick(self.index)
        if hasattr(self.joystick, "init"):
            self.joystick.init()
        self._check_joystick()

    def _check_joystick(self) -> None:
        m = self.mapping
        axes = max(m.left_x, m.left_y, m.right_x, m.right_y)
        buttons = max(m.close, m.open, m.fine, m.tool_mode, m.abort, m.done)
        js = self.joystick
        if js.get_numaxes() <= axes or js.get_numbuttons() <= buttons:
            raise ValidationError(
                f"the gamepad has {js.get_numaxes()} axes and {js.get_numbuttons()} buttons; the mapping "
                f"needs axis {axes} and button {buttons} (pass a GamepadMapping for this pad)"
            )

    def _axis(self, i: int, sign: float) -> float:
        m = self.mapping
        return stick_response(sign * float(self.joystick.get_axis(i)), m.deadzone, m.expo)

    def _pressed(self, b: int) -> bool:
        now = bool(self.joystick.get_button(b))
        was = self._buttons.get(b, False)
        self._buttons[b] = now
        return now and not was

    def poll(self, t: float, obs: Observation, reading: Any) -> Command:
        """Read the sticks and buttons (button presses act once, on the press)."""
        if self.joystick is None:
            raise ValidationError("the gamepad was polled before start(); the session starts it")
        if self._pygame is not None:
            self._pygame.event.pump()
        m = self.mapping
        lx, ly = self._axis(m.left_x, m.left_x_sign), self._axis(m.left_y, m.left_y_sign)
        rx, ry = self._axis(m.right_x, m.right_x_sign), self._axis(m.right_y, m.right_y_sign)
        fine = 0.3 if self.joystick.get_button(m.fine) else 1.0
        sticks = np.array([ly, lx, ry, rx]) * fine  # forward, left, up, turn / roll
        vehicle, tool = np.zeros(4), np.zeros(4)
        if self.joystick.get_button(m.tool_mode):
            tool = sticks * self.scale[1]
        else:
            vehicle = sticks * self.scale[0]
        close, open_ = self._pressed(m.close), self._pressed(m.open)
        gripper = True if close else (False if open_ else None)
        done, abort = self._pressed(m.done), self._pressed(m.abort)
        return Command(vehicle, tool, gripper, done=done, abort=abort)

    def feedback(self, reading: Any) -> None:
        """Rumble once when a contact starts (where the pad supports it)."""
        contact = bool(getattr(reading, "contact", False))
        if contact and not self._contact and hasattr(self.joystick, "rumble"):
            low, high, ms = self.rumble_args
            if self.joystick.rumble(low, high, ms):
                self.rumbles += 1
        self._contact = contact

    def close(self) -> None:
        """Stop any rumble."""
        if self.joystick is not None and hasattr(self.joystick, "stop_rumble"):
            self.joystick.stop_rumble()
