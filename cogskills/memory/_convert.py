"""Conversions between the skill memory's objects and :mod:`memory_db` records.

Demonstrations become :class:`memory_db.DemoRecord` and come back through
:meth:`cogskills.Demonstration.from_parts`; models go in as
:class:`cogskills.ModelData` (``model.to_data()``) and come back through
:func:`cogskills.model_from_data`, so no skill class is imported here.  A
record that cannot be rebuilt raises
:class:`~cogskills.memory.CorruptRecordError` naming its table and row.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

import memory_db
from memory_db import DemoRecord, GroupRecord, SkillRecord

from .._serial import ModelData, model_from_data
from ..data import Context, Demonstration
from ..labels import ACTIONS, GRASPS, OBJECTS, PHASES, REGIMES
from ..validation import ValidationError, check_array
from ._errors import CorruptRecordError, as_validation_error
from ._results import RegimeGroup

__all__ = [
    "VOCABS",
    "as_context",
    "demo_record",
    "group_records",
    "hash_mismatch",
    "json_mapping",
    "model_record",
    "outcome_fields",
    "rebuild_demo",
    "rebuild_model",
]

VOCABS = (ACTIONS, OBJECTS, GRASPS, PHASES)


def as_context(context: Context | Sequence[str], name: str = "context") -> Context:
    """``context`` as a validated :class:`Context` (4 labels or a Context)."""
    if isinstance(context, Context):
        ctx = context
    else:
        parts = tuple(context)
        if len(parts) != 4:
            raise ValidationError(f"Expected {name} with 4 elements (action, object, grasp, phase), got {len(parts)}")
        ctx = Context(*(str(p) for p in parts))
    return ctx.validated()


def outcome_fields(
    action: object, object: object, grasp: object, success: object, reason: object, source: object
) -> bool:
    """Check one outcome's fields (labels in the skill keys' vocabularies); its verdict as a bool."""
    for vocab, value in zip(VOCABS[:3], (action, object, grasp)):
        vocab.check(value)
    if not isinstance(success, (bool, np.bool_)):
        raise ValidationError(f"success must be True or False (the robot's verdict), got {success!r:.80}")
    for field, text in (("reason", reason), ("source", source)):
        if not isinstance(text, str):
            raise ValidationError(f"{field} must be a string, got {type(text).__name__}; pass text or leave it out")
    return bool(success)


# ------------------------------------------------------------ demonstrations
def demo_record(i: int, d: object) -> DemoRecord:
    """The record of ``demonstrations[i]``, its labels checked; raises for anything else."""
    if not isinstance(d, Demonstration):
        raise ValidationError(
            f"demonstrations[{i}] is a {type(d).__name__}, expected a "
            f"cogskills.Demonstration (load files with cogskills.io.load)"
        )
    for vocab, value in zip(VOCABS[:3], (d.action, d.object, d.grasp)):
        vocab.check(value)
    level = d.meta.get("regime_level") if isinstance(d.meta, Mapping) else None
    if level is not None:
        REGIMES.check(level)
    labels = d.labels_json()
    try:
        labels = json.loads(json.dumps(labels, allow_nan=False))
    except (TypeError, ValueError) as exc:
        raise ValidationError(
            f"demonstrations[{i}].meta is not JSON-able ({exc}); keep meta to numbers, strings, lists and dicts"
        ) from None
    return DemoRecord(
        content_hash=d.content_hash(),
        action=d.action,
        object=d.object,
        grasp=d.grasp,
        labels=labels,
        arrays=dict(d.arrays()),
        dof_names=list(d.dof_names),
        angular=[bool(a) for a in d.angular],
        n_samples=d.n_samples,
        regime=None if d.regime is None else [float(v) for v in d.regime],
        regime_level=level,
        source=d.source,
    )


def rebuild_demo(rec: DemoRecord) -> Demonstration:
    """A stored demonstration as a :class:`Demonstration`; a bad row names itself."""
    missing = {"t", "x"} - set(rec.arrays)
    if missing:
        raise CorruptRecordError(
            f"stored demonstration {rec.id} lacks arrays {sorted(missing)} (demonstrations row "
            f"{rec.id}); the database is damaged, register it again"
        )
    try:
        return Demonstration.from_parts(rec.labels, rec.arrays)
    except (ValidationError, KeyError, TypeError, ValueError, IndexError, AttributeError) as exc:
        raise CorruptRecordError(
            f"stored demonstration {rec.id} cannot be rebuilt (demonstrations row {rec.id}: "
            f"{type(exc).__name__}: {exc}); delete it and register it again"
        ) from None


def hash_mismatch(demo_id: int | None) -> str:
    """The message for a demonstration whose content no longer hashes to its stored hash."""
    return (
        f"demonstration {demo_id}: its arrays and labels no longer hash to the content hash stored "
        f"with it (demonstrations row {demo_id}), so they were changed outside cogskills; delete it "
        f"and register it again, or restore the database from a backup"
    )


# -------------------------------------------------------------------- models
def model_record(model: Any, **kw: Any) -> SkillRecord:
    """The :class:`memory_db.SkillRecord` of ``model`` (anything with ``to_data()``, or ModelData)."""
    to_data = getattr(model, "to_data", None)
    if to_data is None:
        raise ValidationError(
            f"cannot store a {type(model).__name__}: it has no to_data(); store fitted cogskills models (or ModelData)"
        )
    data = to_data() if not isinstance(model, ModelData) else model
    if not isinstance(data, ModelData):
        raise ValidationError(f"{type(model).__name__}.to_data() returned {type(data).__name__}, expected ModelData")
    params = json.loads(data.params_json())
    arrays = {}
    for name, arr in data.arrays.items():
        a = np.asarray(arr)
        if a.dtype.hasobject:
            raise ValidationError(
                f"array {name!r} of the {data.kind!r} model has dtype object; store numeric or str arrays only"
            )
        arrays[str(name)] = a
    return SkillRecord(kind=data.kind, schema_version=int(data.schema_version), params=params, arrays=arrays, **kw)


def group_records(groups: Sequence[Any] | None) -> list[GroupRecord]:
    """Regime groups (vectors ``(P,)``, ``(regime, demo_ids)`` pairs or :class:`RegimeGroup`) as records."""
    out = []
    for j, g in enumerate(groups or ()):
        if isinstance(g, RegimeGroup):
            reg, ids = g.regime, g.demo_ids
        elif isinstance(g, tuple) and len(g) == 2 and np.ndim(g[0]) == 1:
            reg, ids = g
        else:
            reg, ids = g, ()
        arr = check_array(f"groups[{j}].regime", reg, ndim=1)
        if arr.size == 0:
            raise ValidationError(f"groups[{j}].regime is empty; give the group's regime vector (P,)")
        out.append(GroupRecord([float(v) for v in arr], [int(i) for i in ids]))
    if out and len({len(g.regime) for g in out}) != 1:
        raise ValidationError("every regime group needs a regime vector of the same length P")
    return out


def rebuild_model(rec: SkillRecord) -> Any:
    """The model of a stored skill record; a record its class cannot read names its row."""
    data = ModelData(rec.kind, rec.schema_version, rec.params, rec.arrays)
    try:
        return model_from_data(data)
    except memory_db.MemoryDBError as exc:
        raise as_validation_error(exc) from None
    except ValidationError as exc:
        text = str(exc)
        if text.startswith("unknown model kind") or "upgrade cogskills" in text:
            raise ValidationError(f"skills row {rec.id}: {text}") from None
        raise CorruptRecordError(
            f"stored {rec.kind!r} skill {rec.id} cannot be rebuilt (skills row {rec.id}: {exc})"
        ) from None
    except (KeyError, TypeError, ValueError, IndexError, AttributeError, RecursionError) as exc:
        raise CorruptRecordError(
            f"stored {rec.kind!r} skill {rec.id} cannot be rebuilt (skills row {rec.id}: "
            f"{type(exc).__name__}: {exc}); delete the row and store the model again"
        ) from None


def json_mapping(name: str, m: Mapping[str, Any] | None) -> dict[str, Any] | None:
    """``m`` round-tripped through strict JSON (no NaN); None stays None."""
    if m is None:
        return None
    try:
        return dict(json.loads(json.dumps(dict(m), allow_nan=False)))
    except (TypeError, ValueError) as exc:
        raise ValidationError(f"{name} is not JSON-able ({exc}); use numbers, strings, lists, dicts") from None
