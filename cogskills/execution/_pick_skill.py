"""The pick-up / push skill, at its former path: it lives in ``cogskills.tasks.pick.skill``."""

from ..tasks.pick.skill import (
    PATH_GAIN,
    PUSH_AGAIN,
    PUSH_CENTRE_GAIN,
    PUSH_CENTRE_MAX,
    PUSH_END_TOL,
    PUSH_MAX_EXTENSION,
    PUSH_MOVED,
    PUSH_STALL,
    REACH_SETTLE,
    REACH_SPEED,
    ROLL_GAIN,
    ROLL_RATE,
    SETTLE,
    SETTLED,
    PickSkill,
    _PushState,
)

__all__ = [
    "PATH_GAIN",
    "PUSH_AGAIN",
    "PUSH_CENTRE_GAIN",
    "PUSH_CENTRE_MAX",
    "PUSH_END_TOL",
    "PUSH_MAX_EXTENSION",
    "PUSH_MOVED",
    "PUSH_STALL",
    "REACH_SETTLE",
    "REACH_SPEED",
    "ROLL_GAIN",
    "ROLL_RATE",
    "SETTLE",
    "SETTLED",
    "PickSkill",
    "_PushState",
]
