"""The valve task's fit records: what the trainers store beside each valve DMP."""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from ...validation import ValidationError

__all__ = ["DMPFit", "VALVE_FRAME_KEY", "ValveFrameFit", "ValveMetrics", "ValveSwitches"]

log = logging.getLogger(__name__)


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


def _positive(record: Mapping[str, Any], name: str) -> float | None:
    v = record.get(name)
    if v is None:
        return None
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
        raise ValidationError(f"the valve skill's fitted {name} must be a positive number, got {v!r}; re-train it")
    return float(v)


@dataclass(frozen=True)
class ValveSwitches:
    """The valve skill's switches fitted from the demonstrations (``cogskills.tasks.valve.switches``).

    Attributes
    ----------
    contact_force : float or None
        F/T force that ends the reach, N (None: not fitted; the skill uses
        ``ValveConfig.contact_force``).
    reach_distance : float or None
        Sensed distance to the valve below which the approach hands over to the reach, m
        (None: not fitted; the skill uses ``ValveConfig.reach_distance``).
    turn_rate : float or None
        The tool's top roll rate in the turn, rad/s (None: not fitted; the skill uses
        ``ValveConfig.turn_rate``).
    turn_ratio : float or None
        The valve's turn per radian of the tool's roll while the grip holds (None: not
        fitted; the skill uses ``ValveConfig.turn_ratio``).
    n_contacts, n_reaches, n_turns, n_ratios : int
        Demonstrations each was fitted from.
    """

    contact_force: float | None = None
    reach_distance: float | None = None
    turn_rate: float | None = None
    n_contacts: int = 0
    n_reaches: int = 0
    n_turns: int = 0
    turn_ratio: float | None = None
    n_ratios: int = 0

    def to_json(self) -> dict[str, Any]:
        """The stored form (the fitted values that are set, with their counts)."""
        out: dict[str, Any] = {}
        if self.contact_force is not None:
            out.update(contact_force=self.contact_force, n_contacts=self.n_contacts)
        if self.reach_distance is not None:
            out.update(reach_distance=self.reach_distance, n_reaches=self.n_reaches)
        if self.turn_rate is not None:
            out.update(turn_rate=self.turn_rate, n_turns=self.n_turns)
        if self.turn_ratio is not None:
            out.update(turn_ratio=self.turn_ratio, n_ratios=self.n_ratios)
        return out

    @classmethod
    def from_json(cls, record: Mapping[str, Any] | None) -> ValveSwitches:
        """Read a stored record (None or ``{}``: nothing fitted); raises ValidationError on a bad value."""
        r = dict(record or {})
        return cls(
            contact_force=_positive(r, "contact_force"),
            reach_distance=_positive(r, "reach_distance"),
            turn_rate=_positive(r, "turn_rate"),
            turn_ratio=_positive(r, "turn_ratio"),
            n_contacts=int(r.get("n_contacts", 0)),
            n_reaches=int(r.get("n_reaches", 0)),
            n_turns=int(r.get("n_turns", 0)),
            n_ratios=int(r.get("n_ratios", 0)),
        )

    @classmethod
    def of(cls, answer: object) -> ValveSwitches:
        """The switches stored with a memory answer's skill (``metrics["switches"]``).

        A skill stored before the switches were fitted has none: the result is empty
        (every field None) and a warning is logged, and the skill runs on its configured
        fallbacks (``ValveConfig.contact_force``, ``reach_distance``, ``turn_rate``,
        ``turn_ratio``).
        """
        metrics = getattr(answer, "metrics", None) or {}
        record = metrics.get("switches") if isinstance(metrics, Mapping) else None
        if record is None:
            log.warning(
                "the valve skill %s was stored without fitted switches; it runs on the configured ones "
                "(re-train it to fit them from its demonstrations)",
                getattr(answer, "skill_id", "?"),
            )
            return cls()
        if not isinstance(record, Mapping):
            raise ValidationError(f"the valve skill's switches must be a mapping, got {record!r}; re-train it")
        return cls.from_json(record)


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
    switches : ValveSwitches or None
        The skill's switches fitted from the demonstrations (None in records stored before).
    """

    groups: Mapping[str, DMPFit] | None = None
    levels: tuple[str, ...] = ()
    regimes: tuple[tuple[float, ...], ...] = ()
    level: str | None = None
    fit: DMPFit | None = None
    switches: ValveSwitches | None = None

    def __post_init__(self) -> None:
        if (self.groups is None) == (self.fit is None):
            raise ValidationError("ValveMetrics needs either groups (a p-DMP) or fit (a single DMP)")

    def to_json(self) -> dict[str, Any]:
        """The stored form: ``{"groups", "levels", "regimes"}`` or ``{"level", **fit}``, and ``"switches"``."""
        extra = {} if self.switches is None else {"switches": self.switches.to_json()}
        if self.groups is not None:
            return {
                "groups": {lv: g.to_json() for lv, g in self.groups.items()},
                "levels": list(self.levels),
                "regimes": [list(r) for r in self.regimes],
                **extra,
            }
        fit = self.fit
        if fit is None:  # pragma: no cover - refused on construction
            raise ValidationError("ValveMetrics needs either groups (a p-DMP) or fit (a single DMP)")
        return {"level": self.level, **fit.to_json(), **extra}

    @classmethod
    def from_json(cls, record: Mapping[str, Any]) -> ValveMetrics:
        """Read a stored record (either form); raises ValidationError naming a missing field."""
        sw = record.get("switches")
        switches = None if sw is None else ValveSwitches.from_json(sw)
        if "groups" in record:
            groups = record["groups"]
            if not isinstance(groups, Mapping):
                raise ValidationError(f"the p-DMP's groups must be a mapping of level to fit, got {groups!r}")
            return cls(
                groups={str(lv): DMPFit.from_json(g) for lv, g in groups.items()},
                levels=tuple(str(v) for v in record.get("levels", groups)),
                regimes=tuple(tuple(float(v) for v in r) for r in record.get("regimes", ())),
                switches=switches,
            )
        level = record.get("level")
        return cls(level=None if level is None else str(level), fit=DMPFit.from_json(record), switches=switches)


# --------------------------------------------------------------------------------------------
# The valve frame fitted from the demonstrations (stored beside the valve DMPs' fit records
# under the key ``"valve_frame"``; the records above ignore it, so either reads the other).
# --------------------------------------------------------------------------------------------

#: the key of the fitted valve frame in a valve DMP's metrics
VALVE_FRAME_KEY = "valve_frame"


@dataclass(frozen=True)
class ValveFrameFit:
    """Where the valve frame sits relative to the detected target, fitted from demonstrations.

    At the contact of each demonstration the tool tip is known twice: in the frame of the
    detected target (the robot's own estimate then) and in the valve frame the
    demonstration was recorded in.  Their difference is the offset from the detected
    target point to the valve frame's origin, in the target frame; its median over the
    demonstrations is :attr:`offset`.  :attr:`contact_depth` is the median depth of the
    tip along the valve axis at contact (the bar's face as the demonstrations met it).

    Attributes
    ----------
    offset : tuple of 3 float
        Detected target point to valve-frame origin, target frame, m.
    contact_depth : float
        Tool tip along the valve frame's x axis at contact, m (negative: in front of the axis).
    n_contacts : int
        Demonstrations with a recorded contact the fit used.
    """

    offset: tuple[float, float, float]
    contact_depth: float
    n_contacts: int

    def __post_init__(self) -> None:
        import math

        vals = (*self.offset, self.contact_depth)
        if len(self.offset) != 3 or not all(isinstance(v, float) and math.isfinite(v) for v in vals):
            raise ValidationError(
                f"ValveFrameFit needs a finite offset (3 floats) and contact_depth, got {self.offset!r}, "
                f"{self.contact_depth!r}; re-train the valve skill"
            )
        if isinstance(self.n_contacts, bool) or not isinstance(self.n_contacts, int) or self.n_contacts < 1:
            raise ValidationError(f"ValveFrameFit.n_contacts must be an int >= 1, got {self.n_contacts!r}")

    def to_json(self) -> dict[str, Any]:
        """The stored form."""
        return {"offset": list(self.offset), "contact_depth": self.contact_depth, "n_contacts": self.n_contacts}

    @classmethod
    def from_json(cls, record: Mapping[str, Any]) -> ValveFrameFit:
        """Read a stored record; raises ValidationError naming a missing or wrong field."""
        off = record.get("offset")
        if not isinstance(off, (list, tuple)) or len(off) != 3:
            raise ValidationError(f"the fitted valve frame's offset must be 3 numbers, got {off!r}")
        return cls(
            (float(off[0]), float(off[1]), float(off[2])),
            _number(record, "contact_depth"),
            int(_number(record, "n_contacts")),
        )

    @classmethod
    def of(cls, answer: object) -> ValveFrameFit | None:
        """The fitted frame stored with a memory answer's model, or None (an older skill, no answer)."""
        metrics = getattr(answer, "metrics", None)
        if not isinstance(metrics, Mapping) or not isinstance(metrics.get(VALVE_FRAME_KEY), Mapping):
            return None
        return cls.from_json(metrics[VALVE_FRAME_KEY])
