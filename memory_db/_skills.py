"""Skills: store one fitted model (arrays, sources, regime groups), load it back verified, list them.

A skill is a leaf of the index (its key ``(action, object, grasp, phase)``)
or a named model; a load is two indexed selects (the row joined with its
arrays, then its groups and sources), statements built once here.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import sqlalchemy as sa
from sqlalchemy import select
from sqlalchemy.engine import Connection
from sqlalchemy.orm import Session

from ._errors import MemoryDBError
from ._npy import blob_sha256, to_npy
from ._records import SKILL_COLS, SkillRecord, skill_record
from ._rows import as_str, text_of
from ._schema import DemonstrationRow, SkillArrayRow, SkillGroupRow, SkillRow, SkillSourceRow
from ._store import Store

__all__ = [
    "insert_skill",
    "load_skill",
    "lookup_skill_sql",
    "named_skill_id",
    "named_skills",
    "skill_index_rows",
]

# statements built once (SQLAlchemy caches their compiled form; values are bound)
# two statements per load: the row joined with its arrays, then its groups and sources
_Q_SKILL = (
    select(
        *SKILL_COLS,
        SkillArrayRow.id.label("array_id"),
        SkillArrayRow.name.label("array_name"),
        SkillArrayRow.data,
        SkillArrayRow.sha256,
    )
    .outerjoin(SkillArrayRow, SkillArrayRow.skill_id == SkillRow.id)
    .where(SkillRow.id == sa.bindparam("sid"))
)
_Q_LINKS = sa.union_all(
    select(
        sa.literal(1).label("what"),
        SkillGroupRow.idx.label("n"),
        text_of(SkillGroupRow.regime),
        text_of(SkillGroupRow.demo_ids),
        SkillGroupRow.id.label("row_id"),
    ).where(SkillGroupRow.skill_id == sa.bindparam("sid")),
    select(
        sa.literal(0),
        SkillSourceRow.demo_id,
        sa.cast(sa.null(), sa.Text),
        sa.cast(sa.null(), sa.Text),
        sa.cast(sa.null(), sa.Integer),
    ).where(SkillSourceRow.skill_id == sa.bindparam("sid")),
).order_by("what", "n")
_Q_LEAF = (
    select(SkillRow.id)
    .where(
        SkillRow.action == sa.bindparam("a"),
        SkillRow.object == sa.bindparam("o"),
        SkillRow.grasp == sa.bindparam("g"),
        SkillRow.phase == sa.bindparam("p"),
    )
    .order_by(SkillRow.id.desc())
    .limit(1)
)
_Q_LEAF_KIND = (
    select(SkillRow.id)
    .where(
        SkillRow.action == sa.bindparam("a"),
        SkillRow.object == sa.bindparam("o"),
        SkillRow.grasp == sa.bindparam("g"),
        SkillRow.phase == sa.bindparam("p"),
        SkillRow.kind == sa.bindparam("k"),
    )
    .order_by(SkillRow.id.desc())
    .limit(1)
)


def insert_skill(store: Store, rec: SkillRecord, replace_name: bool) -> int:
    """Store one skill in one transaction; its id (see :meth:`memory_db.Database.insert_skill`)."""
    if (rec.key is None) == (rec.name is None):
        raise MemoryDBError("a skill record needs exactly one of a leaf key or a name")
    arrays = [(n, to_npy(a)) for n, a in rec.arrays.items()]
    with store.faults("store a skill in"), store.session(write=True) as s:
        store.check_sizes(s, [(f"array {n!r} of the {rec.kind!r} model", b) for n, b in arrays])
        if rec.name is not None and replace_name:
            s.execute(sa.delete(SkillRow).where(SkillRow.name == rec.name))
        fitted = sorted(set(int(i) for i in rec.fitted_from))
        if fitted:
            have = set(s.execute(select(DemonstrationRow.id).where(DemonstrationRow.id.in_(fitted))).scalars())
            missing = [i for i in fitted if i not in have]
            if missing:
                raise MemoryDBError(
                    f"fitted_from names demonstrations {missing[:5]} that are not stored; "
                    f"register them first and pass the ids register() returned"
                )
        a, o, g, p = rec.key if rec.key is not None else (None, None, None, None)
        row = SkillRow(
            kind=rec.kind,
            name=rec.name,
            action=a,
            object=o,
            grasp=g,
            phase=p,
            schema_version=int(rec.schema_version),
            params=rec.params,
            metrics=rec.metrics,
        )
        s.add(row)
        s.flush()
        _insert_links(s, int(row.id), rec, arrays, fitted)
        return int(row.id)


def _insert_links(
    s: Session, skill_id: int, rec: SkillRecord, arrays: Sequence[tuple[str, bytes]], fitted: Sequence[int]
) -> None:
    """The rows that hang off a new skill row: its arrays, the demonstrations it was fitted from, its groups."""
    if arrays:
        s.execute(
            sa.insert(SkillArrayRow),
            [{"skill_id": skill_id, "name": n, "data": b, "sha256": blob_sha256(b)} for n, b in arrays],
        )
    if fitted:
        s.execute(sa.insert(SkillSourceRow), [{"skill_id": skill_id, "demo_id": i} for i in fitted])
    if rec.groups:
        s.execute(
            sa.insert(SkillGroupRow),
            [
                {
                    "skill_id": skill_id,
                    "idx": j,
                    "regime": [float(v) for v in g_.regime],
                    "demo_ids": [int(i) for i in g_.demo_ids],
                }
                for j, g_ in enumerate(rec.groups)
            ],
        )


def _load_skill(conn: Connection, skill_id: int) -> SkillRecord:
    p = {"sid": int(skill_id)}
    rows = conn.execute(_Q_SKILL, p).all()
    if not rows:
        raise MemoryDBError(f"no skill with id {skill_id} is stored")
    links = conn.execute(_Q_LINKS, p).all()
    return skill_record(rows, links)


def load_skill(store: Store, skill_id: int) -> SkillRecord:
    """One skill with its verified arrays, sources and groups (two indexed selects)."""
    with store.faults("read a skill from"):
        with store.engine.connect() as conn:
            return _load_skill(conn, skill_id)


def lookup_skill_sql(store: Store, key: tuple[str, str, str, str], kind: str | None) -> SkillRecord | None:
    """The newest skill at ``key`` found by an indexed SQL query alone (no in-memory index)."""
    p = {"a": key[0], "o": key[1], "g": key[2], "p": key[3]}
    stmt = _Q_LEAF
    if kind is not None:
        p["k"] = kind
        stmt = _Q_LEAF_KIND
    with store.faults("read a skill from"):
        with store.engine.connect() as conn:
            sid = conn.execute(stmt, p).scalar_one_or_none()
            return None if sid is None else _load_skill(conn, sid)


def skill_index_rows(
    store: Store, after: int, on_error: Callable[[int, MemoryDBError], None] | None
) -> list[tuple[int, str, str, str, str, str]]:
    """``(id, kind, action, object, grasp, phase)`` of every leaf skill with id > ``after``."""
    with store.faults("read the skill index from"):
        with store.engine.connect() as conn:
            rows = conn.execute(
                select(SkillRow.id, SkillRow.kind, SkillRow.action, SkillRow.object, SkillRow.grasp, SkillRow.phase)
                .where(SkillRow.name.is_(None), SkillRow.id > after)
                .order_by(SkillRow.id)
            ).all()
    out = []
    for r in rows:
        w = f"skills row {r.id}, column"
        try:
            out.append(
                (
                    r.id,
                    as_str(r.kind, f"{w} kind"),
                    as_str(r.action, f"{w} action"),
                    as_str(r.object, f"{w} object"),
                    as_str(r.grasp, f"{w} grasp"),
                    as_str(r.phase, f"{w} phase"),
                )
            )
        except MemoryDBError as exc:
            if on_error is None:
                raise
            on_error(int(r.id), exc)
    return out


def named_skill_id(store: Store, name: str) -> int | None:
    """Id of the skill stored under ``name``, if any."""
    with store.session() as s:
        return s.execute(select(SkillRow.id).where(SkillRow.name == name)).scalar_one_or_none()


def named_skills(store: Store) -> list[tuple[str, str, int]]:
    """``(name, kind, id)`` of every named skill, sorted by name."""
    with store.session() as s:
        rows = s.execute(
            select(SkillRow.name, SkillRow.kind, SkillRow.id).where(SkillRow.name.is_not(None)).order_by(SkillRow.name)
        ).all()
    return [
        (as_str(n, f"skills row {i}, column name"), as_str(k, f"skills row {i}, column kind"), i) for n, k, i in rows
    ]
