"""Demonstrations: store a batch once per content hash, read them back verified, in id order.

Reads go in batches of increasing id (a damaged B-tree that returns ids
out of order is reported, never read in a loop); every array is checked
against its SHA-256 and its ``.npy`` header before it is decoded.
"""

from __future__ import annotations

import datetime as _dt
import time
from collections.abc import Callable, Iterator, Sequence
from typing import Any

import sqlalchemy as sa
from sqlalchemy import select
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from ._errors import DamagedDatabaseError, MemoryDBError
from ._npy import blob_sha256, to_npy
from ._records import DEMO_COLS, SUMMARY_COLS, DemoRecord, DemoSummary, demo_fields, verified
from ._rows import ADVICE, as_count, as_list, as_str, json_value
from ._schema import DemoArrayRow, DemonstrationRow
from ._store import Store

__all__ = [
    "demonstration_ids",
    "demonstration_summaries",
    "insert_demonstrations",
    "iter_demonstrations",
]


def insert_demonstrations(store: Store, records: Sequence[DemoRecord], retries: int) -> list[tuple[int, bool]]:
    """Store a batch in one transaction (see :meth:`memory_db.Database.insert_demonstrations`)."""
    with store.faults("store demonstrations in"):
        for attempt in range(retries):
            try:
                return _insert_once(store, records)
            except IntegrityError:
                if attempt == retries - 1:
                    raise
                time.sleep(0.01 * (attempt + 1))
    raise AssertionError("unreachable")  # pragma: no cover


def _insert_once(store: Store, records: Sequence[DemoRecord]) -> list[tuple[int, bool]]:
    hashes = list(dict.fromkeys(r.content_hash for r in records))
    with store.session(write=True) as s:
        existing: dict[str, int] = {}
        for i in range(0, len(hashes), 500):
            chunk = hashes[i : i + 500]
            existing.update(
                s.execute(
                    select(DemonstrationRow.content_hash, DemonstrationRow.id).where(
                        DemonstrationRow.content_hash.in_(chunk)
                    )
                ).all()
            )
        fresh: dict[str, DemoRecord] = {}
        for r in records:
            if r.content_hash not in existing and r.content_hash not in fresh:
                fresh[r.content_hash] = r
        new_ids: dict[str, int] = {}
        if fresh:
            new_ids = _insert_fresh(store, s, fresh)
    out = []
    seen: set[str] = set()
    for r in records:
        h = r.content_hash
        if h in new_ids:
            out.append((new_ids[h], h not in seen))
        else:
            out.append((existing[h], False))
        seen.add(h)
    return out


def _insert_fresh(store: Store, s: Session, fresh: dict[str, DemoRecord]) -> dict[str, int]:
    """Insert the rows and arrays of the demonstrations not stored yet; their new ids by hash."""
    blobs = {h: [(name, to_npy(arr)) for name, arr in r.arrays.items()] for h, r in fresh.items()}
    store.check_sizes(
        s,
        [(f"array {n!r} of demonstration {r.source or h[:12]!r}", b) for h, r in fresh.items() for n, b in blobs[h]],
    )
    stamp = _dt.datetime.now(_dt.timezone.utc)
    rows = [
        {
            "content_hash": r.content_hash,
            "action": r.action,
            "object": r.object,
            "grasp": r.grasp,
            "regime": r.regime,
            "regime_level": r.regime_level,
            "dof_names": list(r.dof_names),
            "angular": [bool(a) for a in r.angular],
            "n_samples": int(r.n_samples),
            "labels": r.labels,
            "source": r.source,
            "created_at": stamp,
        }
        for r in fresh.values()
    ]
    got = s.execute(
        sa.insert(DemonstrationRow).returning(
            DemonstrationRow.id, DemonstrationRow.content_hash, sort_by_parameter_order=True
        ),
        rows,
    ).all()
    new_ids = {h: i for i, h in got}
    arrays = [
        {"demo_id": new_ids[h], "name": name, "data": blob, "sha256": blob_sha256(blob)}
        for h in fresh
        for name, blob in blobs[h]
    ]
    if arrays:
        s.execute(sa.insert(DemoArrayRow), arrays)
    return new_ids


def _demo_filter(
    action: str | None, object: str | None, grasp: str | None, ids: Sequence[int] | None = None
) -> list[Any]:
    cond = [
        col == val
        for col, val in (
            (DemonstrationRow.action, action),
            (DemonstrationRow.object, object),
            (DemonstrationRow.grasp, grasp),
        )
        if val is not None
    ]
    if ids is not None:
        cond.append(DemonstrationRow.id.in_([int(i) for i in ids]))
    return cond


def _advance(safe: str, rows: Sequence[Any], last: int, table: str) -> int:
    """The last id of a batch read after id ``last``; raises unless the ids increase.

    A damaged B-tree can return rows out of order; reading on from a
    smaller id would read the same rows again, without end.
    """
    prev = last
    for r in rows:
        rid = r.id
        if isinstance(rid, bool) or not isinstance(rid, int) or rid <= prev:
            raise DamagedDatabaseError(
                f"the {table} table of {safe} returned row id {rid!r:.40} after row id {prev}: "
                f"its B-tree is out of order, the database is damaged; {ADVICE['damaged']}"
            )
        prev = rid
    return prev


def iter_demonstrations(
    store: Store,
    action: str | None,
    object: str | None,
    grasp: str | None,
    *,
    ids: Sequence[int] | None,
    batch: int,
    on_error: Callable[[int, MemoryDBError], None] | None,
) -> Iterator[DemoRecord]:
    """Stored demonstrations with verified arrays (see :meth:`memory_db.Database.iter_demonstrations`)."""
    cond = _demo_filter(action, object, grasp, ids)
    last = 0
    while True:
        with store.faults("read demonstrations from"):
            with store.engine.connect() as conn:
                rows = conn.execute(
                    select(*DEMO_COLS)
                    .where(DemonstrationRow.id > last, *cond)
                    .order_by(DemonstrationRow.id)
                    .limit(batch)
                ).all()
                if not rows:
                    return
                nxt = _advance(store.safe_url, rows, last, "demonstrations")
                arr_rows = conn.execute(
                    select(
                        DemoArrayRow.id,
                        DemoArrayRow.demo_id,
                        DemoArrayRow.name,
                        DemoArrayRow.data,
                        DemoArrayRow.sha256,
                    ).where(DemoArrayRow.demo_id.in_([r.id for r in rows]))
                ).all()
        by_demo: dict[int, list[Any]] = {}
        for a in arr_rows:
            by_demo.setdefault(a.demo_id, []).append(a)
        for r in rows:
            try:
                f = demo_fields(r)
                arrays = {}
                for a in by_demo.get(r.id, []):
                    name = as_str(a.name, f"demo_arrays row {a.id}, column name")
                    arrays[name] = verified(
                        "demo_arrays", a.id, f"array {name!r} of demonstration {r.id}", a.data, a.sha256
                    )
            except MemoryDBError as exc:
                if on_error is None:
                    raise
                on_error(int(r.id), exc)
                continue
            yield DemoRecord(arrays=arrays, **f)
        last = nxt


def demonstration_summaries(
    store: Store, action: str | None, object: str | None, grasp: str | None, *, batch: int
) -> Iterator[DemoSummary]:
    """Stored demonstrations without their arrays (nothing is decoded), in id order."""
    cond = _demo_filter(action, object, grasp)
    last = 0
    while True:
        with store.faults("read demonstrations from"):
            with store.engine.connect() as conn:
                rows = conn.execute(
                    select(*SUMMARY_COLS)
                    .where(DemonstrationRow.id > last, *cond)
                    .order_by(DemonstrationRow.id)
                    .limit(batch)
                ).all()
        if not rows:
            return
        nxt = _advance(store.safe_url, rows, last, "demonstrations")
        for r in rows:
            yield _summary(r)
        last = nxt


def _summary(r: Any) -> DemoSummary:
    w = f"demonstrations row {r.id}, column"
    regime = as_list(json_value(r.regime, f"{w} regime"), f"{w} regime", "number", optional=True)
    return DemoSummary(
        id=r.id,
        action=as_str(r.action, f"{w} action"),
        object=as_str(r.object, f"{w} object"),
        grasp=as_str(r.grasp, f"{w} grasp"),
        n_samples=as_count(r.n_samples, f"{w} n_samples"),
        dof_names=tuple(as_list(json_value(r.dof_names, f"{w} dof_names"), f"{w} dof_names", "str")),
        source=as_str(r.source, f"{w} source"),
        regime=None if regime is None else tuple(float(v) for v in regime),
        regime_level=as_str(r.regime_level, f"{w} regime_level", optional=True),
    )


def demonstration_ids(store: Store, action: str | None, object: str | None, grasp: str | None) -> list[int]:
    """Ids of the stored demonstrations with these labels, in id order."""
    cond = _demo_filter(action, object, grasp)
    with store.session() as s:
        return list(s.execute(select(DemonstrationRow.id).where(*cond).order_by(DemonstrationRow.id)).scalars())
