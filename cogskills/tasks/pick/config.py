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
        The GMR path is tracked with its velocity plus this pull onto the path, 1/s: one fifth
        of the control tick's rate, ``1 / (5 dt)`` with ``ExecutorConfig.dt`` 0.1 s (the
        discrete loop's pole at 0.8: no overshoot, well inside the arm's servo).
    reach_speed : float, default 0.1
        The reach's speed limit, m/s: half of the end-effector's safety limit
        (``ExecutorConfig.ee_speed_limit``), so the tool nears the object slower than it may move.
    settled : float, default 0.0065
        A phase ends when its path is played and the tip is this close to its end, m (the
        hand camera's 0.006 m error at contact range, plus the tip's 0.5 mm encoder noise) ...
    reach_settle, settle : float, default 1.5, 0.8
        ... or after settling this long, s (the reach, then the other phases): three and 1.6
        time constants of the path's pull (``1 / path_gain``), 95 % and 80 % of the error closed.
    push_again : int, default 1
        A push that ends short of what its demonstrations did is made again from the
        approach, at most this often.
    """

    path_gain: float = 2.0
    reach_speed: float = 0.1
    settled: float = 0.0065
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
