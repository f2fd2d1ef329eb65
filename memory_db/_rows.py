"""Reading rows back: driver faults as advice, and column values checked for their types.

Every value a query returns passes through one of the checkers here, which
raise :class:`CorruptRecordError` naming the table, row and column; driver
errors become a reason (``"read-only"``, ``"full"``...) and a sentence of
what to do.
"""

from __future__ import annotations

import json
import math
import sqlite3
from typing import Any

import sqlalchemy as sa

from ._errors import CorruptRecordError

__all__ = [
    "ADVICE",
    "SALVAGE",
    "reason",
    "text_of",
    "corrupt",
    "json_value",
    "as_count",
    "as_int",
    "as_str",
    "as_dict",
    "as_list",
    "check_rows",
]

_SQLITE_REASONS = (
    ("SQLITE_READONLY", "read-only"),
    ("SQLITE_PERM", "read-only"),
    ("SQLITE_FULL", "full"),
    ("SQLITE_IOERR", "io"),
    ("SQLITE_CORRUPT", "damaged"),
    ("SQLITE_NOTADB", "damaged"),
    ("SQLITE_TOOBIG", "too-big"),
    ("SQLITE_BUSY", "busy"),
    ("SQLITE_LOCKED", "busy"),
    ("SQLITE_CANTOPEN", "cantopen"),
)
_TEXT_REASONS = (
    ("readonly database", "read-only"),
    ("read-only", "read-only"),
    ("disk is full", "full"),
    ("no space left", "full"),
    ("disk i/o error", "io"),
    ("malformed", "damaged"),
    ("not a database", "damaged"),
    ("too big", "too-big"),
    ("is locked", "busy"),
    ("unable to open", "cantopen"),
    ("connection", "connect"),
    ("could not connect", "connect"),
)
_PG_REASONS = {
    "25006": "read-only",
    "53100": "full",
    "53000": "full",
    "54000": "too-big",
    "XX001": "damaged",
    "XX002": "damaged",
    "55P03": "busy",
    "40P01": "busy",
    "3D000": "connect",
}
#: the fix of a damaged SQLite memory, as the end of a message
SALVAGE = (
    "restore the database from a backup, or save its readable rows into a new file with "
    "the sqlite3 shell (sqlite3 DAMAGED.db .recover | sqlite3 NEW.db)"
)
ADVICE = {
    "read-only": "the database (its file or folder) cannot be written; read-only commands "
    "(memory stats, memory ls, memory check, query) still work, copy it to "
    "writable storage to change it",
    "full": "the disk is full; free space and run the command again",
    "io": "the disk failed, is full, or the file reached a size limit; free space or move "
    "the database, then run the command again",
    "damaged": "the database is damaged (`cogskills memory check` lists the damage); " + SALVAGE,
    "too-big": "a value is larger than the database accepts; store smaller arrays",
    "busy": "another process holds the database lock; run the command again when it is done",
    "cantopen": "check that the file and its folder exist and can be read",
    "connect": "check the URL and that the server is running",
    "database": "check the database with `cogskills memory check`",
}


def reason(exc: BaseException) -> tuple[str, str]:
    """``(reason, first line of the driver's message)`` of a driver error."""
    orig = getattr(exc, "orig", None) or exc
    if isinstance(orig, UnicodeDecodeError):  # the driver could not decode a stored text (or its own message)
        return "damaged", "a text stored in the file, or its schema, is not valid UTF-8"
    text = str(orig).strip()
    text = text.splitlines()[0] if text else type(orig).__name__
    name = getattr(orig, "sqlite_errorname", None)
    if isinstance(name, str):
        for prefix, reason in _SQLITE_REASONS:
            if name.startswith(prefix):
                return reason, text
    state = getattr(orig, "sqlstate", None) or getattr(orig, "pgcode", None)
    if isinstance(state, str):
        if state in _PG_REASONS:
            return _PG_REASONS[state], text
        if state[:2] in ("08", "28", "57"):
            return "connect", text
    low = text.lower()
    for needle, reason in _TEXT_REASONS:
        if needle in low:
            return reason, text
    if type(orig).__name__ == "OperationalError" and not isinstance(orig, sqlite3.Error):
        return "connect", text  # a server driver's failure to reach or use the server
    return "database", text


def text_of(col: Any) -> Any:
    """A JSON column read as its text, so that this module decodes (and names) it."""
    return sa.cast(col, sa.Text).label(col.key)


def corrupt(where: str, why: str) -> CorruptRecordError:
    return CorruptRecordError(
        f"{where} {why}; delete the row (or restore the database from a backup) and store it again"
    )


class _NotFinite(ValueError):
    def __init__(self, text: str) -> None:
        super().__init__(text)
        self.text = text


def _finite(text: str) -> float:
    v = float(text)
    if not math.isfinite(v):
        raise _NotFinite(text)
    return v


def _not_finite(text: str) -> Any:
    raise _NotFinite(text)


def json_value(value: Any, where: str) -> Any:
    """A JSON column's text decoded; a value that is not JSON, or holds NaN or Infinity, names ``where``."""
    if value is None:
        return None
    if isinstance(value, (bytes, memoryview)):
        try:
            value = bytes(value).decode("utf-8")
        except UnicodeDecodeError:
            raise corrupt(where, "is not UTF-8 text") from None
    if not isinstance(value, str):
        raise corrupt(where, f"holds a {type(value).__name__}, not JSON text")
    try:
        return json.loads(value, parse_float=_finite, parse_constant=_not_finite)
    except _NotFinite as exc:
        raise corrupt(
            where, f"holds the number {exc.text:.40}, which is not finite (JSON has no NaN or Infinity)"
        ) from None
    except RecursionError:
        raise corrupt(where, "holds JSON nested too deeply to read") from None
    except ValueError as exc:
        raise corrupt(where, f"is not valid JSON ({exc})") from None


def as_count(value: Any, where: str) -> int:
    """An integer of at least 1 (a sample count)."""
    n = as_int(value, where)
    if n < 1:
        raise corrupt(where, f"holds {n}, not a sample count (a whole number of at least 1)")
    return n


def as_int(value: Any, where: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise corrupt(where, f"holds {value!r:.60}, not an integer")
    return value


def as_str(value: Any, where: str, *, optional: bool = False) -> Any:
    if value is None and optional:
        return None
    if not isinstance(value, str):
        raise corrupt(where, f"holds {value!r:.60}, not a string")
    return value


def as_dict(value: Any, where: str, *, optional: bool = False) -> Any:
    if value is None and optional:
        return None
    if not isinstance(value, dict):
        raise corrupt(where, f"holds a JSON {type(value).__name__}, not a JSON object")
    return value


def as_list(value: Any, where: str, item: str, *, optional: bool = False) -> Any:
    if value is None and optional:
        return None
    ok = isinstance(value, list)
    if ok and item == "str":
        ok = all(isinstance(v, str) for v in value)
    elif ok and item == "bool":
        ok = all(isinstance(v, bool) for v in value)
    elif ok and item == "int":
        ok = all(isinstance(v, int) and not isinstance(v, bool) for v in value)
    elif ok and item == "number":
        ok = all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in value)
    if not ok:
        raise corrupt(where, f"holds {json.dumps(value, default=str)[:60]}, not a list of {item}s")
    return value


def check_rows(rows: Any) -> list[str]:
    """The problems of an SQLite ``integrity_check``/``quick_check`` answer, one line each."""
    lines = [ln.strip() for r in rows for ln in str(r).splitlines()]
    lines = [ln for ln in lines if ln and not (ln.startswith("***") and ln.endswith("***"))]
    return [] if lines == ["ok"] else lines
