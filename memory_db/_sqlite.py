"""The SQLite file itself: read-only URIs, its page check, and what its header says of damage.

Nothing here writes: a file is looked at through a ``mode=ro`` URI (or
``immutable=1`` on a folder that cannot be written) and its first 100
bytes, so a damaged or foreign file stays byte-for-byte as it was.
"""

from __future__ import annotations

import sqlite3
import urllib.parse
from pathlib import Path
from typing import Any

import sqlalchemy as sa

from ._rows import check_rows, reason

__all__ = ["NOT_SQLITE", "header_problem", "integrity_problems", "ro_uri"]

#: how :func:`header_problem` starts for a file that is no SQLite database
NOT_SQLITE = "the file is not an SQLite database"

_MAGIC = b"SQLite format 3\x00"


def ro_uri(path: Path, *, immutable: bool) -> str:
    """The ``file:`` URI that opens ``path`` read-only (``immutable=1``: no lock, no ``-wal``)."""
    query = "mode=ro&immutable=1" if immutable else "mode=ro"
    return f"file:{urllib.parse.quote(str(path.resolve()))}?{query}"


def header_problem(path: Path) -> str | None:
    """What the first 100 bytes of ``path`` say is wrong with it, or None when they look sound.

    An SQLite file starts with a 16-byte magic string and records its page
    size and (when the header is current) its page count; a file shorter
    than that was cut short, a file without the magic string is not SQLite's.
    """
    try:
        size = path.stat().st_size
        with open(path, "rb") as f:
            head = f.read(100)
    except OSError:
        return None
    if size == 0:
        return None
    if len(head) < len(_MAGIC):
        if _MAGIC.startswith(head):
            return f"the file holds only {size} bytes, less than an SQLite header: it was cut short"
        return f"{NOT_SQLITE} (its first bytes are not SQLite's header)"
    if head[: len(_MAGIC)] != _MAGIC:
        return f"{NOT_SQLITE} (its first bytes are not SQLite's header)"
    if len(head) < 100:
        return f"the file holds only {size} bytes, less than an SQLite header: it was cut short"
    page_size = int.from_bytes(head[16:18], "big")
    page_size = 65536 if page_size == 1 else page_size
    pages = int.from_bytes(head[28:32], "big")
    current = head[24:28] == head[92:96]
    if current and pages > 0 and size < pages * page_size:
        return (
            f"the file holds {size} bytes, {pages * page_size - size} fewer than the {pages} pages "
            f"of {page_size} bytes its header records: it was cut short, by an interrupted copy or a full disk"
        )
    return None


def integrity_problems(conn: Any, limit: int = 50) -> list[str]:
    """SQLite's ``PRAGMA integrity_check`` on ``conn`` (a DBAPI or SQLAlchemy connection), one line each.

    Empty when sound.  A file too damaged to be checked at all answers with
    the driver's own message.
    """
    run = getattr(conn, "exec_driver_sql", None) or conn.execute
    try:
        return check_rows(r[0] for r in run(f"PRAGMA integrity_check({int(limit)})"))
    except (sqlite3.Error, sa.exc.DBAPIError, UnicodeDecodeError) as exc:
        why, text = reason(exc)
        if why != "damaged":
            raise
        return [text]
