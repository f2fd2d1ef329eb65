"""Backups of SQLite memories through SQLite's online backup API.

The copy is written beside its destination and renamed into place only
after it passes a quick check, so the destination is complete or absent.
"""

from __future__ import annotations

import os
import sqlite3
import uuid
from pathlib import Path
from typing import Any

from ._errors import DamagedDatabaseError, DatabaseFaultError, MemoryDBError
from ._rows import SALVAGE, check_rows, reason
from ._store import Store

__all__ = ["backup"]


def backup(store: Store, dest: str | os.PathLike[str]) -> dict[str, Any]:
    """Copy the whole database to the new SQLite file ``dest`` (see :meth:`memory_db.Database.backup`)."""
    safe = store.safe_url
    if store.dialect != "sqlite" or store.path is None:
        if store.dialect == "postgresql":
            raise MemoryDBError(
                f"backup copies SQLite memories; for PostgreSQL use its own tools, e.g. "
                f"pg_dump --format=custom --file=memory.dump '{safe}'"
            )
        raise MemoryDBError(f"backup copies SQLite memory files; {safe} is not one")
    target = Path(dest)
    if target.exists() or target.is_symlink():
        raise MemoryDBError(f"backup destination {target} exists; choose a new file name")
    if not target.parent.is_dir():
        raise MemoryDBError(f"folder {target.parent} of the backup does not exist; create it first")
    part = target.with_name(f".{target.name}.{uuid.uuid4().hex[:8]}.part")
    try:
        fd = os.open(part, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
    except OSError as exc:
        raise MemoryDBError(
            f"cannot write the backup into folder {target.parent} ({exc.strerror}); choose a folder "
            f"you can write to; {safe} was not changed"
        ) from None
    os.close(fd)
    try:
        pages = _backup_into(store, part, target)
        os.replace(part, target)
    except BaseException:
        part.unlink(missing_ok=True)
        raise
    return {"source": safe, "dest": str(target), "bytes": target.stat().st_size, "pages": pages}


def _backup_into(store: Store, part: Path, target: Path) -> int:
    """Copy every page into the new file ``part``; its page count. Faults name the side at fault."""
    with store.faults("back up"):
        raw = store.engine.raw_connection()
        try:
            source = raw.driver_connection
            if not isinstance(source, sqlite3.Connection):
                raise MemoryDBError(f"backup needs the sqlite3 driver, not {source!r}")
            try:
                copy = sqlite3.connect(str(part))
                try:
                    source.backup(copy)
                    copy.execute("PRAGMA journal_mode = DELETE")
                    rows = check_rows(r[0] for r in copy.execute("PRAGMA quick_check(5)"))
                    pages = int(copy.execute("PRAGMA page_count").fetchone()[0])
                finally:
                    copy.close()
            except sqlite3.Error as exc:
                why, text = reason(exc)
                if why in ("read-only", "full", "io", "cantopen", "too-big"):
                    raise DatabaseFaultError(
                        f"cannot write the backup {target} ({text}); "
                        + (
                            f"the disk of {target.parent} is full: free space or back up to another disk"
                            if why == "full"
                            else f"choose a folder you can write to; {store.safe_url} was not changed"
                        ),
                        why,
                    ) from None
                raise
        finally:
            raw.close()
    if rows:
        rows = store.with_header(rows)
        raise DamagedDatabaseError(
            f"database {store.safe_url} is damaged ({rows[0]}), so no backup was written (a backup "
            f"copies the pages as they are, and the copy failed SQLite's quick check); {SALVAGE}"
        )
    return pages
