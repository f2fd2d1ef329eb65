"""The touch task's settings."""

from __future__ import annotations

from dataclasses import dataclass

from cogskills.validation import check_positive


@dataclass(frozen=True)
class TouchConfig:
    """Settings of the touch task.

    Attributes
    ----------
    tolerance : float, default 0.01
        The marker is touched when the tip is this close to it, m.
    gain : float, default 2.0
        Pull onto the learned path, 1/s.
    """

    tolerance: float = 0.01
    gain: float = 2.0

    def __post_init__(self) -> None:
        check_positive("tolerance", self.tolerance)
        check_positive("gain", self.gain)
