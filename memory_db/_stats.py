"""What a database holds, counted (:func:`stats`) or row by row (:func:`dump`, for comparisons)."""

from __future__ import annotations

from typing import Any

import sqlalchemy as sa
from sqlalchemy import func, select

from ._records import check_version
from ._schema import Base, DemonstrationRow, OutcomeRow, SchemaInfo, SkillRow
from ._store import Store

__all__ = ["dump", "stats"]


def stats(store: Store) -> dict[str, Any]:
    """Counts: demonstrations, samples, skills per kind, leaves, named models, recorded outcomes."""
    with store.session() as s:
        n_demos, n_samples = s.execute(
            select(func.count(DemonstrationRow.id), func.coalesce(func.sum(DemonstrationRow.n_samples), 0))
        ).one()
        by_kind = dict(s.execute(select(SkillRow.kind, func.count(SkillRow.id)).group_by(SkillRow.kind)).all())
        leaves = s.execute(
            select(func.count()).select_from(
                select(SkillRow.action, SkillRow.object, SkillRow.grasp, SkillRow.phase)
                .where(SkillRow.name.is_(None))
                .distinct()
                .subquery()
            )
        ).scalar_one()
        named = s.execute(select(func.count(SkillRow.id)).where(SkillRow.name.is_not(None))).scalar_one()
        outcomes = s.execute(select(func.count(OutcomeRow.id))).scalar_one()
        version = s.execute(select(sa.cast(SchemaInfo.version, sa.Text))).scalars().all()
    check_version(version, store.safe_url)
    return {
        "url": store.safe_url,
        "backend": store.dialect,
        "schema_version": int(version[0]),
        "demonstrations": int(n_demos),
        "samples": int(n_samples),
        "skills": int(sum(by_kind.values())),
        "skills_by_kind": {str(k): int(v) for k, v in sorted(by_kind.items(), key=lambda kv: str(kv[0]))},
        "leaves": int(leaves),
        "named": int(named),
        "outcomes": int(outcomes),
    }


def dump(store: Store) -> dict[str, list[tuple[Any, ...]]]:
    """Every row of every table, sorted (for before/after comparisons in tests)."""
    out: dict[str, list[tuple[Any, ...]]] = {}
    with store.session() as s:
        for table in Base.metadata.sorted_tables:
            rows = s.execute(select(table)).all()
            out[table.name] = sorted((tuple(_freeze(v) for v in r) for r in rows), key=repr)
    return out


def _freeze(v: Any) -> Any:
    if isinstance(v, dict):
        return tuple(sorted((k, _freeze(x)) for k, x in v.items()))
    if isinstance(v, list):
        return tuple(_freeze(x) for x in v)
    if isinstance(v, memoryview):
        return bytes(v)
    return v
