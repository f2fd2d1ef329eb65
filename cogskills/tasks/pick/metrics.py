"""The pick task's fit record: what the trainers store beside each leaf GMM, and the skill reads."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ...validation import ValidationError

__all__ = ["PickMetrics"]

#: the keys of the record, in the order the trainers write them
_KEYS = (
    "n_demos",
    "n_components",
    "outputs",
    "rmse_per_output",
    "duration_mean",
    "duration_std",
    "grasp_in_object",
    "grasp_in_object_std",
    "grasp_n",
    "push_advance",
    "push_advance_min",
    "object_extent",
)


def _floats(v: Any) -> tuple[float, ...] | None:
    return None if v is None else tuple(float(x) for x in v)


def _grasp(v: Any) -> tuple[float, ...] | None:
    if v is None:
        return None
    arr = np.asarray(v, float)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise ValidationError(
            f"the pick skill's grasp_in_object must be 3 finite numbers, got {v!r}; re-train the pick skills"
        )
    return tuple(float(x) for x in arr)


def _advance(name: str, v: Any) -> float | None:
    if v is None:
        return None
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
        raise ValidationError(
            f"the push skill's {name} must be a positive number of metres, got {v!r}; re-train the push skills"
        )
    return float(v)


@dataclass(frozen=True)
class PickMetrics:
    """The fit record of a pick or push leaf GMM (every field optional: old records load).

    Attributes
    ----------
    n_demos, n_components : int or None
        Demonstrations of the leaf and the mixture's components.
    outputs : tuple of str or None
        The GMM's outputs.
    rmse_per_output : tuple of float or None
        In-sample RMS error per output.
    duration_mean, duration_std : float or None
        The demonstrated phase's mean and spread of duration, s.
    grasp_in_object, grasp_in_object_std : tuple of 3 float or None
        The demonstrated grasp point in the object's frame (canonical side) and its spread, m.
    grasp_n : int or None
        Demonstrations that gave it.
    push_advance, push_advance_min : float or None
        The object's mean and least advance along the pushed line (a push), m.
    object_extent : tuple of 2 float or None
        The measured height and longer side of the cell's object, m.
    extra : mapping
        Any other key of the stored record, kept as it was.
    """

    n_demos: int | None = None
    n_components: int | None = None
    outputs: tuple[str, ...] | None = None
    rmse_per_output: tuple[float, ...] | None = None
    duration_mean: float | None = None
    duration_std: float | None = None
    grasp_in_object: tuple[float, ...] | None = None
    grasp_in_object_std: tuple[float, ...] | None = None
    grasp_n: int | None = None
    push_advance: float | None = None
    push_advance_min: float | None = None
    object_extent: tuple[float, ...] | None = None
    extra: Mapping[str, Any] = field(default_factory=dict)

    @classmethod
    def from_json(cls, record: Mapping[str, Any] | None) -> PickMetrics:
        """Read a stored record (None or ``{}``: nothing known); raises ValidationError on a bad value."""
        r = dict(record or {})
        n_demos, n_comp, grasp_n = r.get("n_demos"), r.get("n_components"), r.get("grasp_n")
        dm, ds = r.get("duration_mean"), r.get("duration_std")
        outputs = r.get("outputs")
        return cls(
            n_demos=None if n_demos is None else int(n_demos),
            n_components=None if n_comp is None else int(n_comp),
            outputs=None if outputs is None else tuple(str(o) for o in outputs),
            rmse_per_output=_floats(r.get("rmse_per_output")),
            duration_mean=None if dm is None else float(dm),
            duration_std=None if ds is None else float(ds),
            grasp_in_object=_grasp(r.get("grasp_in_object")),
            grasp_in_object_std=_floats(r.get("grasp_in_object_std")),
            grasp_n=None if grasp_n is None else int(grasp_n),
            push_advance=_advance("push_advance", r.get("push_advance")),
            push_advance_min=_advance("push_advance_min", r.get("push_advance_min")),
            object_extent=_floats(r.get("object_extent")),
            extra={k: v for k, v in r.items() if k not in _KEYS},
        )

    @classmethod
    def of(cls, answer: object) -> PickMetrics:
        """The record of a memory answer (its ``metrics``; empty without an answer or metrics)."""
        return cls.from_json(getattr(answer, "metrics", None))

    def to_json(self) -> dict[str, Any]:
        """The stored form: the known fields that are set, in the trainers' order, then :attr:`extra`."""
        out: dict[str, Any] = {}
        for k in _KEYS:
            v = getattr(self, k)
            if v is None:
                continue
            out[k] = list(v) if isinstance(v, tuple) else v
        out.update(self.extra)
        return out
