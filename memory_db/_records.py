"""Rows as records: the dataclasses crossing the layer and the decoding of each row.

Every column a query returns is checked here for its type (see :mod:`._rows`),
so a malformed value raises :class:`CorruptRecordError` naming the table,
row and column; every array is verified against its SHA-256 before it is
decoded.  Both :class:`~memory_db.Database` and the checks of
:mod:`._check` decode rows through these functions.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from numpy.typing import NDArray

from ._errors import CorruptRecordError, DamagedDatabaseError, SchemaTooNewError
from ._npy import blob_sha256, from_npy
from ._rows import as_count as _as_count
from ._rows import as_dict as _dict
from ._rows import as_int as _int
from ._rows import as_list as _list
from ._rows import as_str as _str
from ._rows import corrupt as _corrupt
from ._rows import json_value as _json
from ._rows import text_of as _text
from ._schema import SCHEMA_VERSION, DemonstrationRow, SkillRow

__all__ = [
    "DEMO_COLS",
    "SKILL_COLS",
    "SUMMARY_COLS",
    "DemoRecord",
    "DemoSummary",
    "GroupRecord",
    "SkillRecord",
    "check_version",
    "demo_fields",
    "skill_record",
    "verified",
]


@dataclass
class DemoRecord:
    """A demonstration as data: labels, JSON and named arrays."""

    content_hash: str
    action: str
    object: str
    grasp: str
    labels: dict[str, Any]
    arrays: dict[str, NDArray[Any]]
    dof_names: list[str]
    angular: list[bool]
    n_samples: int
    regime: list[float] | None = None
    regime_level: str | None = None
    source: str = ""
    id: int | None = None


@dataclass(frozen=True)
class DemoSummary:
    """A stored demonstration without its arrays (for listings)."""

    id: int
    action: str
    object: str
    grasp: str
    n_samples: int
    dof_names: tuple[str, ...]
    source: str
    regime: tuple[float, ...] | None = None
    regime_level: str | None = None


@dataclass
class GroupRecord:
    """A regime group of a parametric skill."""

    regime: list[float]
    demo_ids: list[int] = field(default_factory=list)


@dataclass
class SkillRecord:
    """A fitted model as data: kind, layout version, JSON params, arrays."""

    kind: str
    schema_version: int
    params: dict[str, Any]
    arrays: dict[str, NDArray[Any]]
    key: tuple[str, str, str, str] | None = None
    name: str | None = None
    metrics: dict[str, Any] | None = None
    fitted_from: list[int] = field(default_factory=list)
    groups: list[GroupRecord] = field(default_factory=list)
    id: int | None = None


DEMO_COLS = (
    DemonstrationRow.id,
    DemonstrationRow.content_hash,
    DemonstrationRow.action,
    DemonstrationRow.object,
    DemonstrationRow.grasp,
    _text(DemonstrationRow.regime),
    DemonstrationRow.regime_level,
    _text(DemonstrationRow.dof_names),
    _text(DemonstrationRow.angular),
    DemonstrationRow.n_samples,
    _text(DemonstrationRow.labels),
    DemonstrationRow.source,
)
SUMMARY_COLS = (
    DemonstrationRow.id,
    DemonstrationRow.action,
    DemonstrationRow.object,
    DemonstrationRow.grasp,
    DemonstrationRow.n_samples,
    _text(DemonstrationRow.dof_names),
    DemonstrationRow.source,
    _text(DemonstrationRow.regime),
    DemonstrationRow.regime_level,
)


SKILL_COLS = (
    SkillRow.id,
    SkillRow.kind,
    SkillRow.name,
    SkillRow.action,
    SkillRow.object,
    SkillRow.grasp,
    SkillRow.phase,
    SkillRow.schema_version,
    _text(SkillRow.params),
    _text(SkillRow.metrics),
)


def demo_fields(r: Any) -> dict[str, Any]:
    """The fields of one demonstrations row, each checked for its type."""
    row_id = r.id
    w = f"demonstrations row {row_id}, column"
    return {
        "id": row_id,
        "content_hash": _str(r.content_hash, f"{w} content_hash"),
        "action": _str(r.action, f"{w} action"),
        "object": _str(r.object, f"{w} object"),
        "grasp": _str(r.grasp, f"{w} grasp"),
        "regime": _list(_json(r.regime, f"{w} regime"), f"{w} regime", "number", optional=True),
        "regime_level": _str(r.regime_level, f"{w} regime_level", optional=True),
        "dof_names": _list(_json(r.dof_names, f"{w} dof_names"), f"{w} dof_names", "str"),
        "angular": _list(_json(r.angular, f"{w} angular"), f"{w} angular", "bool"),
        "n_samples": _as_count(r.n_samples, f"{w} n_samples"),
        "labels": _dict(_json(r.labels, f"{w} labels"), f"{w} labels"),
        "source": _str(r.source, f"{w} source"),
    }


def verified(table: str, row_id: Any, what: str, data: Any, digest: Any) -> NDArray[Any]:
    """One stored array, its SHA-256 and its header checked before decoding."""
    where = f"{table} row {row_id}"
    if not isinstance(data, (bytes, memoryview, bytearray)):
        raise CorruptRecordError(
            f"stored {what} is corrupted ({where} holds no bytes); delete the record and store it again"
        )
    blob = bytes(data)
    if not isinstance(digest, str) or blob_sha256(blob) != digest:
        raise CorruptRecordError(
            f"stored {what} is corrupted (its bytes do not match the SHA-256 stored with "
            f"them, {where}); delete the record and store it again, or restore the "
            f"database from a backup"
        )
    return from_npy(blob, what=f"{what} ({where})")


def skill_record(rows: Sequence[Any], links: Sequence[Any]) -> SkillRecord:
    """A skill from its row joined with its arrays (``rows``) and its groups and sources (``links``)."""
    row = rows[0]
    sid = row.id
    w = f"skills row {sid}, column"
    kind = _str(row.kind, f"{w} kind")
    name = _str(row.name, f"{w} name", optional=True)
    key_parts = [_str(getattr(row, c), f"{w} {c}", optional=True) for c in ("action", "object", "grasp", "phase")]
    if name is None and any(k is None for k in key_parts):
        raise _corrupt(f"skills row {sid}", "has neither a name nor a complete leaf key")
    key: tuple[str, str, str, str] | None = None
    if key_parts[0] is not None:
        key = (key_parts[0], key_parts[1], key_parts[2], key_parts[3])
    version = _int(row.schema_version, f"{w} schema_version")
    params = _dict(_json(row.params, f"{w} params"), f"{w} params")
    metrics = _dict(_json(row.metrics, f"{w} metrics"), f"{w} metrics", optional=True)
    arrays = {}
    for r in rows:
        if r.array_id is None:
            continue
        aname = _str(r.array_name, f"skill_arrays row {r.array_id}, column name")
        arrays[aname] = verified("skill_arrays", r.array_id, f"array {aname!r} of skill {sid}", r.data, r.sha256)
    groups, fitted = [], []
    for what, n, reg, ids, gid in links:
        if what == 1:
            gw = f"skill_groups row {gid}, column"
            groups.append(
                GroupRecord(
                    list(_list(_json(reg, f"{gw} regime"), f"{gw} regime", "number")),
                    list(_list(_json(ids, f"{gw} demo_ids"), f"{gw} demo_ids", "int")),
                )
            )
        else:
            fitted.append(_int(n, f"skill_sources row of skill {sid}, column demo_id"))
    return SkillRecord(
        kind=kind,
        schema_version=version,
        params=params,
        arrays=arrays,
        key=key,
        name=name,
        metrics=metrics,
        fitted_from=fitted,
        groups=groups,
        id=sid,
    )


def check_version(version: Any, url: str) -> None:
    """Raise unless ``version`` (the ``schema_info`` rows) holds a layout version this code reads."""
    if not version:
        raise DamagedDatabaseError(
            f"the schema_info table of {url} is empty, so the layout version of the "
            f"memory is unknown: the database is damaged; restore it from a backup "
            f"(cogskills memory backup) or register into a new file"
        )
    try:
        v = int(version[0])
    except (TypeError, ValueError):
        raise DamagedDatabaseError(
            f"the schema_info table of {url} holds {version[0]!r:.40} instead of a "
            f"layout version: the database is damaged; restore it from a backup"
        ) from None
    if v > SCHEMA_VERSION:
        raise SchemaTooNewError(
            f"database {url} has schema version {v}, this cogskills writes version {SCHEMA_VERSION}; upgrade cogskills"
        )
