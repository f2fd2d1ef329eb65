"""The valve task's fit records: what the trainers store beside each valve DMP."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from ...validation import ValidationError

__all__ = ["DMPFit", "ValveMetrics"]


def _number(record: Mapping[str, Any], name: str) -> float:
    try:
        v = record[name]
    except KeyError:
        raise ValidationError(f"the valve DMP's fit record lacks {name!r}; re-train the valve skill") from None
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ValidationError(f"the valve DMP's {name} must be a number, got {v!r}")
    return float(v)


@dataclass(frozen=True)
class DMPFit:
    """How well one DMP reproduces its demonstrations (rolled out from each one's start).

    Attributes
    ----------
    n_demos : int
        Demonstrations it was fitted on.
    rollout_rmse_median : float
        Median over them of the rollout's RMS error (angles wrapped), m / rad.
    final_error_median : float
        Median of the rollout's error at the end, m / rad.
    duration_mean : float
        Mean duration of the demonstrated movement, s.
    """

    n_demos: int
    rollout_rmse_median: float
    final_error_median: float
    duration_mean: float

    def to_json(self) -> dict[str, Any]:
        """The stored form (keys in the order the trainers always wrote them)."""
        return {
            "n_demos": self.n_demos,
            "rollout_rmse_median": self.rollout_rmse_median,
            "final_error_median": self.final_error_median,
            "duration_mean": self.duration_mean,
        }

    @classmethod
    def from_json(cls, record: Mapping[str, Any]) -> DMPFit:
        """Read a stored record; raises ValidationError naming a missing or wrong field."""
        return cls(
            int(_number(record, "n_demos")),
            _number(record, "rollout_rmse_median"),
            _number(record, "final_error_median"),
            _number(record, "duration_mean"),
        )


@dataclass(frozen=True)
class ValveMetrics:
    """The fit record of a valve DMP: a p-DMP (its groups) or the single-strategy DMP (its level).

    Attributes
    ----------
    groups : mapping of str to DMPFit or None
        The p-DMP's fit per current level (None for a single DMP).
    levels : tuple of str
        The p-DMP's group labels, in its order (empty for a single DMP).
    regimes : tuple of tuple of float
        The p-DMP's regime parameter per group.
    level : str or None
        The current level of the single DMP's demonstrations (None for a p-DMP).
    fit : DMPFit or None
        The single DMP's fit (None for a p-DMP).
    """

    groups: Mapping[str, DMPFit] | None = None
    levels: tuple[str, ...] = ()
    regimes: tuple[tuple[float, ...], ...] = ()
    level: str | None = None
    fit: DMPFit | None = None

    def __post_init__(self) -> None:
        if (self.groups is None) == (self.fit is None):
            raise ValidationError("ValveMetrics needs either groups (a p-DMP) or fit (a single DMP)")

    def to_json(self) -> dict[str, Any]:
        """The stored form: ``{"groups", "levels", "regimes"}`` or ``{"level", **fit}``."""
        if self.groups is not None:
            return {
                "groups": {lv: g.to_json() for lv, g in self.groups.items()},
                "levels": list(self.levels),
                "regimes": [list(r) for r in self.regimes],
            }
        fit = self.fit
        if fit is None:  # pragma: no cover - refused on construction
            raise ValidationError("ValveMetrics needs either groups (a p-DMP) or fit (a single DMP)")
        return {"level": self.level, **fit.to_json()}

    @classmethod
    def from_json(cls, record: Mapping[str, Any]) -> ValveMetrics:
        """Read a stored record (either form); raises ValidationError naming a missing field."""
        if "groups" in record:
            groups = record["groups"]
            if not isinstance(groups, Mapping):
                raise ValidationError(f"the p-DMP's groups must be a mapping of level to fit, got {groups!r}")
            return cls(
                groups={str(lv): DMPFit.from_json(g) for lv, g in groups.items()},
                levels=tuple(str(v) for v in record.get("levels", groups)),
                regimes=tuple(tuple(float(v) for v in r) for r in record.get("regimes", ())),
            )
        level = record.get("level")
        return cls(level=None if level is None else str(level), fit=DMPFit.from_json(record))
