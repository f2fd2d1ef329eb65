"""The keyboard as a teleoperation device, through PyBullet's GUI keyboard events.

Keys (held keys move at full scale; hold Shift for a fine, 30 % motion):

=================  ====================================================
vehicle            arrows: surge (up/down) and sway (left/right);
                   Page Up / Page Down: heave; ``q`` / ``e``: yaw left / right
tool               ``i`` / ``k``: forward / back; ``j`` / ``l``: left / right;
                   ``u`` / ``o``: up / down; ``z`` / ``x``: roll + / -
gripper            ``c`` closes, ``v`` opens
attempt            Return: done (keep it); Backspace: abort (throw it away)
=================  ====================================================

PyBullet's own keyboard shortcuts (wireframe, shadows...) are switched off
by the session so that these keys reach the pilot's commands.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
import pybullet

from cogskills.execution.robot import Observation
from cogskills.validation import ValidationError

from ._command import FULL_SCALE_TOOL, FULL_SCALE_VEHICLE, Command

__all__ = ["KEYS", "Keyboard"]

#: (group, axis) -> (key for +, key for -); group 0 is the vehicle, 1 the tool
KEYS: dict[tuple[int, int], tuple[int, int]] = {
    (0, 0): (pybullet.B3G_UP_ARROW, pybullet.B3G_DOWN_ARROW),
    (0, 1): (pybullet.B3G_LEFT_ARROW, pybullet.B3G_RIGHT_ARROW),
    (0, 2): (pybullet.B3G_PAGE_UP, pybullet.B3G_PAGE_DOWN),
    (0, 3): (ord("q"), ord("e")),
    (1, 0): (ord("i"), ord("k")),
    (1, 1): (ord("j"), ord("l")),
    (1, 2): (ord("u"), ord("o")),
    (1, 3): (ord("z"), ord("x")),
}
_CLOSE, _OPEN = ord("c"), ord("v")
_DONE, _ABORT = pybullet.B3G_RETURN, pybullet.B3G_BACKSPACE
_FINE = pybullet.B3G_SHIFT
#: fraction of the full scale with Shift held
FINE_SCALE = 0.3


class Keyboard:
    """Keyboard teleoperation in the PyBullet GUI.

    Parameters
    ----------
    events : callable, optional
        Returns PyBullet's key-event dict (key code -> ``KEY_IS_DOWN`` /
        ``KEY_WAS_TRIGGERED`` / ``KEY_WAS_RELEASED`` flags); by default the
        world's GUI client's ``getKeyboardEvents``.
    vehicle_scale, tool_scale : sequence of 4 float
        Velocities of a held key (full scale).
    """

    name = "keyboard"

    def __init__(
        self,
        events: Callable[[], Mapping[int, int]] | None = None,
        *,
        vehicle_scale: tuple[float, ...] = FULL_SCALE_VEHICLE,
        tool_scale: tuple[float, ...] = FULL_SCALE_TOOL,
    ) -> None:
        self._events = events
        self._given = events is not None
        self.scale = (np.asarray(vehicle_scale, float), np.asarray(tool_scale, float))
        for name, s in zip(("vehicle_scale", "tool_scale"), self.scale):
            if s.shape != (4,) or np.any(s < 0):
                raise ValidationError(f"{name} must be 4 non-negative speeds, got {s.tolist()}")

    def start(self, world: Any, dt: float) -> None:
        """Read the keys of ``world``'s GUI window (a GUI is needed unless ``events`` was given)."""
        if self._given:
            return
        pb = world.robot.pb
        if not getattr(pb, "gui", False):
            raise ValidationError(
                "keyboard input needs the PyBullet GUI, and no display was found; set DISPLAY "
                "(or run under Xvfb) or replay a recorded script instead"
            )
        self._events = pb.getKeyboardEvents

    def command_from(self, keys: Mapping[int, int]) -> Command:
        """The command of one key-event dict (pure: used by :meth:`poll`)."""

        def down(k: int) -> bool:
            flags = keys.get(k, 0) | keys.get(_upper(k), 0)
            return bool(flags & (pybullet.KEY_IS_DOWN | pybullet.KEY_WAS_TRIGGERED))

        def pressed(k: int) -> bool:
            return bool((keys.get(k, 0) | keys.get(_upper(k), 0)) & pybullet.KEY_WAS_TRIGGERED)

        out = [np.zeros(4), np.zeros(4)]
        for (group, axis), (plus, minus) in KEYS.items():
            out[group][axis] = float(down(plus)) - float(down(minus))
        fine = FINE_SCALE if down(_FINE) else 1.0
        gripper = True if pressed(_CLOSE) else (False if pressed(_OPEN) else None)
        return Command(
            out[0] * self.scale[0] * fine,
            out[1] * self.scale[1] * fine,
            gripper,
            done=pressed(_DONE),
            abort=pressed(_ABORT),
        )

    def poll(self, t: float, obs: Observation, reading: Any) -> Command:
        """The command of the keys held and pressed since the last tick."""
        if self._events is None:
            raise ValidationError("the keyboard was polled before start(); the session starts it")
        return self.command_from(self._events())

    def feedback(self, reading: Any) -> None:
        """A keyboard has no haptic feedback."""

    def close(self) -> None:
        """Nothing to release."""


def _upper(k: int) -> int:
    return ord(chr(k).upper()) if 97 <= k <= 122 else k
