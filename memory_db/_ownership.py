"""Whose database is it: new, a cogskills memory, or another application's (refused unchanged).

The look at an SQLite file is read-only (a ``mode=ro`` URI, ``immutable=1``
on read-only media), so a foreign file stays byte-for-byte as it was.
"""

from __future__ import annotations

import sqlite3
from pathlib import Path
from typing import NoReturn

from ._errors import DamagedDatabaseError, DatabaseFaultError, ForeignDatabaseError, MemoryDBError
from ._faults import fault
from ._rows import SALVAGE, reason
from ._sqlite import NOT_SQLITE, header_problem, ro_uri

__all__ = ["OURS", "ownership", "probe_sqlite", "raise_empty"]

#: the tables that make a database a cogskills memory
OURS = frozenset({"schema_info", "alembic_version"})


def raise_empty(safe: str) -> NoReturn:
    """Refuse to read a database that holds no memory yet."""
    raise MemoryDBError(
        f"database {safe} holds no cogskills memory yet; register demonstrations first (cogskills register ...)"
    )


def ownership(safe: str, tables: set[str]) -> str:
    """``"new"`` (no tables) or ``"ours"``; raises :class:`ForeignDatabaseError` for any other tables."""
    tables = {t for t in tables if not t.startswith("sqlite_")}
    if not tables:
        return "new"
    if OURS <= tables:
        return "ours"
    shown = ", ".join(sorted(tables)[:6]) + (", ..." if len(tables) > 6 else "")
    raise ForeignDatabaseError(
        f"database {safe} is not a cogskills memory (it holds the tables {shown}); "
        f"it was left unchanged: pass another database (--db / COGSKILLS_DB), a new file "
        f"name creates a memory"
    )


def probe_sqlite(path: Path, safe: str, busy_timeout_s: float) -> tuple[str, bool]:
    """``("new" | "ours", immutable)`` from a read-only look, before any other connection.

    A read-only look changes nothing, so a foreign file stays exactly as it
    was.  A WAL database in a folder that cannot be written (read-only
    media) is read as immutable, unless its ``-wal`` file holds changes.
    """
    for immutable in (False, True):
        try:
            con = sqlite3.connect(ro_uri(path, immutable=immutable), uri=True, timeout=busy_timeout_s)
            try:
                tables = {r[0] for r in con.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
            finally:
                con.close()
        except (sqlite3.Error, UnicodeDecodeError) as exc:
            why, text = reason(exc)
            if not immutable and why in ("read-only", "cantopen"):
                wal = path.with_name(path.name + "-wal")
                if wal.exists() and wal.stat().st_size > 0:
                    raise DatabaseFaultError(
                        f"cannot open database {safe} ({text}): its -wal file holds "
                        f"changes that cannot be merged into a folder that is read-only; "
                        f"copy {path.name} and {wal.name} together to writable storage",
                        "read-only",
                    ) from None
                continue
            if why == "damaged":
                problem = header_problem(path)
                if problem is not None and problem.startswith(NOT_SQLITE):
                    raise DamagedDatabaseError(
                        f"cannot open database {safe}: {problem}, so it is no cogskills memory; "
                        f"pass the path of a memory (a new file name creates one)"
                    ) from None
                raise DamagedDatabaseError(
                    f"cannot open database {safe} ({text}): {problem or 'the file is damaged'}; {SALVAGE}"
                ) from None
            raise fault(safe, exc, "open database") from None
        return ownership(safe, tables), immutable
    raise AssertionError("unreachable")  # pragma: no cover
