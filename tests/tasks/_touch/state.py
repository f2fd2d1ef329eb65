"""The touch task's state: the tool tip relative to the marker, m."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

#: names of the state's columns
DOF_NAMES = ("rel_x", "rel_y", "rel_z")


@dataclass(frozen=True)
class TouchState:
    """The tip relative to the marker (3,), m."""

    rel: NDArray[np.float64]

    @classmethod
    def from_positions(cls, tip: ArrayLike, marker: ArrayLike) -> TouchState:
        """The state of a tip at ``tip`` (3,) and a marker at ``marker`` (3,), world frame."""
        return cls(np.asarray(tip, float)[:3] - np.asarray(marker, float)[:3])

    def as_array(self) -> NDArray[np.float64]:
        """The state (3,) in :data:`DOF_NAMES` order."""
        return np.array(self.rel, float)
