"""Integrity checks of a skill memory: its index against the SQL rows, and every record rebuilt.

Read-only: nothing here writes.  Problems are returned as messages naming
the table and row, for :meth:`cogskills.memory.SkillMemory.check` and the
invariant the tests hold the memory to.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

from memory_db import CheckReport, Database

from ..validation import ValidationError
from ._convert import VOCABS, hash_mismatch, rebuild_demo
from ._errors import CorruptRecordError, db_errors
from ._index import Key, SkillIndex

__all__ = ["check_memory", "index_problems"]


def index_problems(db: Database, index: SkillIndex, bad_rows: Mapping[int, str]) -> list[str]:
    """Where the in-memory index and the SQL rows disagree (empty when they agree)."""
    problems: list[str] = list(bad_rows.values())
    want: dict[tuple[Key, str], int] = {}
    try:
        with db_errors():
            rows = db.skill_index_rows(on_error=lambda sid, exc: None)
    except ValidationError as exc:
        return [str(exc)]
    for sid, kind, a, o, g, p in rows:
        k = ((a, o, g, p), kind)
        want[k] = max(want.get(k, 0), sid)
    have = index.as_dict()
    if want != have:
        only_sql = sorted(set(want.items()) - set(have.items()))[:5]
        only_idx = sorted(set(have.items()) - set(want.items()))[:5]
        problems.append(f"index and SQL disagree: only in SQL {only_sql}, only in index {only_idx}")
    for key, _kind in have:
        if len(key) != 4:
            problems.append(f"index key {key} does not have 4 states")
            continue
        for vocab, value in zip(VOCABS, key):
            if value not in vocab:
                problems.append(f"index key {key} has unknown {vocab.field} {value!r}")
    problems += index.check()
    return problems


def check_memory(
    db: Database, index: SkillIndex, bad_rows: Mapping[int, str], load: Callable[[int], Any]
) -> CheckReport:
    """The full check report of a memory; ``load(skill_id)`` rebuilds one stored skill.

    Adds to :meth:`memory_db.Database.check_report` the index against the
    SQL rows, every demonstration's content hash and every skill rebuilt.
    """
    with db_errors():
        rep = db.check_report()
    if rep.damaged:
        return rep  # rows read from damaged pages cannot be trusted: none was read
    rep.problems += index_problems(db, index, bad_rows)
    rep.counts["content_hashes"] = _check_demonstrations(db, rep.problems)
    rep.counts["skills_rebuilt"] = _check_skills(db, load, rep.problems)
    rep.problems = list(dict.fromkeys(rep.problems))
    return rep


def _check_demonstrations(db: Database, problems: list[str]) -> int:
    """Rebuild every demonstration and recompute its hash; returns how many rows were read."""
    n = 0

    def bad_demo(demo_id: int, exc: Exception) -> None:
        pass  # already reported by the row and array checks

    try:
        with db_errors():
            for rec in db.iter_demonstrations(on_error=bad_demo):
                n += 1
                try:
                    demo = rebuild_demo(rec)
                except ValidationError as exc:
                    problems.append(str(exc))
                    continue
                if demo.content_hash() != rec.content_hash:
                    problems.append(hash_mismatch(rec.id))
    except ValidationError as exc:
        problems.append(str(exc))
    return n


def _check_skills(db: Database, load: Callable[[int], Any], problems: list[str]) -> int:
    """Rebuild every indexed and named skill; returns how many were rebuilt."""
    rebuilt = 0
    try:
        with db_errors():
            ids = [r[0] for r in db.skill_index_rows(on_error=lambda sid, exc: None)]
            ids += [i for _, _, i in db.named_skills()]
    except ValidationError as exc:
        problems.append(str(exc))
        ids = []
    for sid in ids:
        try:
            load(sid)
            rebuilt += 1
        except ValidationError as exc:
            if not isinstance(exc, CorruptRecordError) or "SHA-256" not in str(exc):
                problems.append(str(exc))
    return rebuilt
