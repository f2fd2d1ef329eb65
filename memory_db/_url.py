"""Database URLs as this layer reads them: the default, ``$COGSKILLS_DB``, SQLite's ``?mode=ro``.

A URL this layer cannot honour (a query parameter it would ignore, an
SQLite ``file:`` URI) is refused up front rather than half-read.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import sqlalchemy as sa
from sqlalchemy.engine import make_url

from ._errors import MemoryDBError

__all__ = ["DEFAULT_URL", "DatabaseURL", "describe_url", "resolve_url"]

DEFAULT_URL = "sqlite:///./cogskills.db"


def resolve_url(url: str | None) -> str:
    """``url``, else ``$COGSKILLS_DB``, else :data:`DEFAULT_URL`."""
    return url or os.environ.get("COGSKILLS_DB") or DEFAULT_URL


@dataclass(frozen=True)
class DatabaseURL:
    """A database URL as this layer reads it (see :func:`describe_url`).

    Attributes
    ----------
    url : sqlalchemy.engine.URL
        The URL the engine connects with (for SQLite without its ``?mode=ro``).
    dialect : str
        ``"sqlite"``, ``"postgresql"``...
    safe : str
        The URL as given, password hidden (for messages).
    path : Path or None
        The SQLite file; None for an in-memory SQLite database and servers.
    transient : bool
        An in-memory SQLite database (``sqlite://``, ``sqlite:///``,
        ``sqlite:///:memory:``): everything stored is gone when it is closed.
    readonly : bool
        The URL asks for read-only access (SQLite ``?mode=ro``).
    """

    url: sa.URL
    dialect: str
    safe: str
    path: Path | None
    transient: bool
    readonly: bool


def describe_url(url: str | None) -> DatabaseURL:
    """Parse a database URL (``url``, else ``$COGSKILLS_DB``, else :data:`DEFAULT_URL`).

    SQLite URLs name a file (``sqlite:///path/to/memory.db``), optionally
    with ``?mode=ro`` to open it read-only; any other query parameter, and an
    ``sqlite:///file:...`` URI, is refused rather than ignored.

    Raises
    ------
    MemoryDBError
        The URL cannot be parsed or holds a parameter this layer does not honour.
    """
    text = resolve_url(url)
    try:
        parsed = make_url(text)
    except sa.exc.ArgumentError:
        raise MemoryDBError(
            f"database URL {text!r} is not a valid SQLAlchemy URL; "
            f"use e.g. sqlite:///path/to/memory.db or postgresql+psycopg://user@host/db"
        ) from None
    dialect = parsed.get_backend_name()
    # an SQLite URL holds no password: shown as given (rendering would escape ':' in the path)
    safe = text if dialect == "sqlite" else parsed.render_as_string(hide_password=True)
    if dialect != "sqlite":
        return DatabaseURL(parsed, dialect, safe, None, False, False)
    query = dict(parsed.query)
    mode = query.pop("mode", None)
    if query:
        name = sorted(query)[0]
        raise MemoryDBError(
            f"database URL {safe}: the query parameter {name!r} is not understood for SQLite memories; "
            f"drop it (only ?mode=ro, to open the file read-only, is)"
        )
    if mode is not None and mode != "ro":
        raise MemoryDBError(
            f"database URL {safe}: mode={mode!r} is not understood; drop it, or give ?mode=ro to open "
            f"the file read-only"
        )
    db = parsed.database or ""
    if db.startswith("file:"):
        raise MemoryDBError(
            f"database URL {safe} names an SQLite URI ({db:.40}); give the file's path instead, e.g. "
            f"sqlite:///path/to/memory.db (add ?mode=ro to open it read-only)"
        )
    transient = db in ("", ":memory:")
    path = None if transient else Path(db)
    return DatabaseURL(parsed.set(query={}), dialect, safe, path, transient, mode == "ro")
