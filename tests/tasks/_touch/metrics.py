"""The touch task's fit record."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from cogskills.validation import ValidationError


@dataclass(frozen=True)
class TouchMetrics:
    """The reach GMM's record: demonstrations and their mean duration (s)."""

    n_demos: int
    duration_mean: float

    def to_json(self) -> dict[str, Any]:
        """The stored form."""
        return {"n_demos": self.n_demos, "duration_mean": self.duration_mean}

    @classmethod
    def from_json(cls, record: Mapping[str, Any] | None) -> TouchMetrics:
        """Read a stored record; raises ValidationError naming a missing field."""
        r = dict(record or {})
        for name in ("n_demos", "duration_mean"):
            if name not in r:
                raise ValidationError(f"the touch skill's record lacks {name!r}; re-train it")
        return cls(int(r["n_demos"]), float(r["duration_mean"]))
