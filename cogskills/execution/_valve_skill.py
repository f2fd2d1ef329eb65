"""The valve-turning skill, at its former path: it lives in ``cogskills.tasks.valve.skill``."""

from ..tasks.valve.skill import (
    HOLD_GAIN,
    MISS_DEPTH,
    PHASE_STOP_SCALE,
    RECOVERY_BACKOFF,
    RECOVERY_SPEED,
    SLIP_MARGIN,
    TURN_HOLD_GAIN,
    TURN_HOLD_SPEED,
    TURN_PUSH,
    ValveSkill,
)

__all__ = [
    "HOLD_GAIN",
    "MISS_DEPTH",
    "PHASE_STOP_SCALE",
    "RECOVERY_BACKOFF",
    "RECOVERY_SPEED",
    "SLIP_MARGIN",
    "TURN_HOLD_GAIN",
    "TURN_HOLD_SPEED",
    "TURN_PUSH",
    "ValveSkill",
]
