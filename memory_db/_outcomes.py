"""The outcome record: store one attempt of a skill, count a cell's successes and failures.

A row is one attempt at a cell ``(action, object, grasp)`` with the
robot's own verdict; the counts are one indexed, grouped select
(``ix_skill_outcomes_cell``).  The labels are checked as text here; their
vocabularies are checked by :mod:`cogskills.memory`, which calls this.
"""

from __future__ import annotations

from typing import TypeGuard

import sqlalchemy as sa
from sqlalchemy import func, select

from ._errors import MemoryDBError
from ._schema import LABEL, OutcomeRow
from ._store import Store

__all__ = ["insert_outcome", "is_label", "outcome_cells", "outcome_counts"]

_WINS = func.coalesce(func.sum(sa.case((OutcomeRow.success == sa.true(), 1), else_=0)), 0)
_Q_COUNTS = (
    select(OutcomeRow.grasp, _WINS, func.count(OutcomeRow.id))
    .where(OutcomeRow.action == sa.bindparam("a"), OutcomeRow.object == sa.bindparam("o"))
    .group_by(OutcomeRow.grasp)
    .order_by(OutcomeRow.grasp)
)
_Q_CELLS = (
    select(OutcomeRow.action, OutcomeRow.object, OutcomeRow.grasp, _WINS, func.count(OutcomeRow.id))
    .group_by(OutcomeRow.action, OutcomeRow.object, OutcomeRow.grasp)
    .order_by(OutcomeRow.action, OutcomeRow.object, OutcomeRow.grasp)
)


def is_label(value: object) -> TypeGuard[str]:
    """True for text of 1 to ``LABEL`` characters (a label column's contents)."""
    return isinstance(value, str) and 0 < len(value) <= LABEL


def _label(field: str, value: object) -> str:
    if not is_label(value):
        raise MemoryDBError(f"{field} of an outcome must be a label of 1 to {LABEL} characters, got {value!r:.80}")
    return value


def insert_outcome(store: Store, action: str, object: str, grasp: str, success: bool, reason: str, source: str) -> int:
    """Store one attempt in one transaction; its row id (see :meth:`memory_db.Database.insert_outcome`)."""
    row = OutcomeRow(
        action=_label("action", action),
        object=_label("object", object),
        grasp=_label("grasp", grasp),
        success=_flag(success),
        reason=_text("reason", reason),
        source=_text("source", source),
    )
    with store.faults("store an outcome in"), store.session(write=True) as s:
        s.add(row)
        s.flush()
        return int(row.id)


def _flag(value: object) -> bool:
    if not isinstance(value, bool):
        raise MemoryDBError(f"success of an outcome must be True or False, got {value!r:.80}")
    return value


def _text(field: str, value: object) -> str:
    if not isinstance(value, str):
        raise MemoryDBError(f"{field} of an outcome must be text, got {value!r:.80}")
    return value


def outcome_counts(store: Store, action: str, object: str) -> dict[str, tuple[int, int]]:
    """``{grasp: (successes, failures)}`` of the attempts at ``(action, object)``; {} when none."""
    with store.session() as s:
        rows = s.execute(_Q_COUNTS, {"a": action, "o": object}).all()
    return {str(g): (int(w), int(n) - int(w)) for g, w, n in rows}


def outcome_cells(store: Store) -> dict[tuple[str, str, str], tuple[int, int]]:
    """``{(action, object, grasp): (successes, failures)}`` of every cell with an attempt."""
    with store.session() as s:
        rows = s.execute(_Q_CELLS).all()
    return {(str(a), str(o), str(g)): (int(w), int(n) - int(w)) for a, o, g, w, n in rows}
