"""The pick task's settings: how the learned tip path is tracked and when a phase ends."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...validation import ValidationError, check_positive

__all__ = ["PickConfig"]


@dataclass(frozen=True)
class PickConfig:
    """Settings of the pick-up and push task (validated on construction).

    Attributes
    ----------
    path_gain : float, default 2.0
        The GMR path is tracked with its velocity plus this pull onto the path, 1/s.
    reach_speed : float, default 0.09
        The reach's speed limit, m/s: the tool nears the object slower than the safety limit.
    settled : float, default 0.007
        A phase ends when its path is played and the tip is this close to its end, m ...
    reach_settle, settle : float, default 1.5, 0.8
        ... or after settling this long, s (the reach, then the other phases).
    push_again : int, default 1
        A push that ends short of what its demonstrations did is made again from the
        approach, at most this often.
    """

    path_gain: float = 2.0
    reach_speed: float = 0.09
    settled: float = 0.007
    reach_settle: float = 1.5
    settle: float = 0.8
    push_again: int = 1

    def __post_init__(self) -> None:
        for name in ("path_gain", "reach_speed", "settled", "reach_settle", "settle"):
            check_positive(name, getattr(self, name))
        if isinstance(self.push_again, bool) or not isinstance(self.push_again, (int, np.integer)):
            raise ValidationError(f"push_again must be an int >= 0, got {self.push_again!r}")
        if self.push_again < 0:
            raise ValidationError(f"push_again must be an int >= 0, got {self.push_again!r}")
