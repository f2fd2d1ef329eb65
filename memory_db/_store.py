"""The open engine of one database: connection set-up, faults, units of work, the quick check.

:class:`Store` is what every part of :class:`~memory_db.Database` works
through: the engines (a write engine whose SQLite transactions begin with
``BEGIN IMMEDIATE``), the URL with its password hidden, the read-only
guards, the quick check before the first write and the size limit of one
value.  It creates nothing: the layout is made or migrated by
:mod:`._migrate`.
"""

from __future__ import annotations

import logging
import sqlite3
from collections.abc import Iterator, Sequence
from contextlib import AbstractContextManager, contextmanager
from pathlib import Path
from typing import Any, cast

import sqlalchemy as sa
from sqlalchemy import event
from sqlalchemy.engine import Connection, Engine
from sqlalchemy.orm import Session

from ._errors import DamagedDatabaseError, DatabaseFaultError, MemoryDBError
from ._faults import faults
from ._ownership import probe_sqlite, raise_empty
from ._rows import SALVAGE, check_rows, reason
from ._sqlite import header_problem, ro_uri
from ._url import DatabaseURL, describe_url, resolve_url

__all__ = ["BUSY_TIMEOUT_S", "Store"]

log = logging.getLogger(__name__)

#: seconds a writer waits for the SQLite write lock before failing
BUSY_TIMEOUT_S = 60.0
#: PostgreSQL's largest ``bytea`` value
_PG_MAX_VALUE = 2**30 - 1
#: bytes of an array row besides its blob (ids, name, hash), kept free under the value limit
_ROW_MARGIN = 1024


def _sqlite_setup(engine: Engine, busy_timeout_s: float, readonly: bool) -> None:
    @event.listens_for(engine, "connect")
    def _on_connect(dbapi_conn: Any, _rec: Any) -> None:
        # let SQLAlchemy's begin event emit BEGIN itself (the driver's own
        # transaction handling would defer it past the first SELECT)
        dbapi_conn.isolation_level = None
        cur = dbapi_conn.cursor()
        cur.execute(f"PRAGMA busy_timeout = {int(busy_timeout_s * 1000)}")
        cur.execute("PRAGMA foreign_keys = ON")
        if readonly:
            cur.execute("PRAGMA query_only = 1")
        else:
            cur.execute("PRAGMA journal_mode = WAL")
            cur.execute("PRAGMA synchronous = NORMAL")
            cur.execute("PRAGMA wal_autocheckpoint = 16384")
        # a 64 MiB page cache per connection: fewer system calls per lookup
        # (no mmap: an I/O error on a mapped file is a SIGBUS, not an exception)
        cur.execute("PRAGMA cache_size = -65536")
        cur.close()

    @event.listens_for(engine, "begin")
    def _on_begin(conn: Connection) -> None:
        if conn.get_execution_options().get("write"):
            conn.exec_driver_sql("BEGIN IMMEDIATE")
        else:
            conn.exec_driver_sql("BEGIN")


class Store:
    """The engines of one open database and the rules every unit of work follows.

    Parameters
    ----------
    url, create, readonly, busy_timeout_s
        As for :class:`~memory_db.Database`.

    Attributes
    ----------
    url : str
        The URL as resolved (``$COGSKILLS_DB`` or the default when None).
    dialect : str
        ``"sqlite"``, ``"postgresql"``...
    safe_url : str
        The URL with any password hidden (for messages).
    readonly : bool
        Opened for reading only (asked for, or by the URL's ``?mode=ro``).
    path : Path or None
        The SQLite file; None for servers and in-memory SQLite.
    engine, write_engine : sqlalchemy.engine.Engine
        The engine, and the same engine whose SQLite transactions take the
        write lock at ``BEGIN IMMEDIATE``.
    """

    def __init__(self, url: str | None, *, create: bool, readonly: bool, busy_timeout_s: float) -> None:
        self.url = resolve_url(url)
        target = describe_url(self.url)
        self.readonly = bool(readonly) or target.readonly
        self.ro_url = target.readonly  # read-only because the URL asks for it
        self.busy = float(busy_timeout_s)
        self.sound = False  # quick check passed (SQLite), set before the first write
        self.path: Path | None = None
        self.dialect = target.dialect
        self.safe_url = target.safe
        if target.transient and (self.readonly or not create):
            raise MemoryDBError(
                f"database URL {self.safe_url} is an in-memory SQLite database, which holds no memory to "
                f"read; pass the file of a memory, e.g. sqlite:///memory.db"
            )
        kwargs: dict[str, Any] = {}
        immutable = False
        if self.dialect == "sqlite":
            if target.path is not None:
                self.path = target.path
                immutable = self._look_at_file(target.path, create)
            kwargs["connect_args"] = {"timeout": self.busy}
        elif self.dialect == "postgresql" and self.readonly:
            kwargs["connect_args"] = {"options": "-c default_transaction_read_only=on"}
        self.engine = self._create_engine(target, kwargs, immutable)
        if self.dialect == "sqlite":
            _sqlite_setup(self.engine, self.busy, self.readonly)
        self.write_engine = self.engine.execution_options(write=True)

    def _look_at_file(self, path: Path, create: bool) -> bool:
        """Refuse a path that holds or can hold no memory; whether to read the file as immutable."""
        readonly = self.readonly
        if path.is_dir():
            raise MemoryDBError(
                f"database path {path} is a folder, not a file; pass a file in it, e.g. sqlite:///{path / 'memory.db'}"
            )
        if not path.exists():
            if self.ro_url:
                raise MemoryDBError(f"no memory database at {path}; a ?mode=ro URL opens an existing memory only")
            if readonly or not create:
                raise MemoryDBError(
                    f"no memory database at {path}; register demonstrations first or pass --db / COGSKILLS_DB"
                )
            if not path.parent.exists():
                raise MemoryDBError(f"directory {path.parent} of the database does not exist; create it first")
            if not path.parent.is_dir():
                raise MemoryDBError(f"{path.parent}, the folder of the database, is a file; pass a path in a folder")
            return False
        state, immutable = probe_sqlite(path, self.safe_url, self.busy)
        if state == "new" and (readonly or not create):
            raise_empty(self.safe_url)
        return immutable

    def _create_engine(self, target: DatabaseURL, kwargs: dict[str, Any], immutable: bool) -> Engine:
        parsed = target.url
        try:
            if self.path is not None and self.readonly:
                uri = ro_uri(self.path, immutable=immutable)
                timeout = self.busy

                def _connect() -> sqlite3.Connection:
                    return sqlite3.connect(uri, uri=True, timeout=timeout, check_same_thread=False)

                # the URL names the real file (engine.url stays meaningful); the
                # connections come from the read-only URI
                return sa.create_engine(parsed, creator=_connect, poolclass=sa.pool.QueuePool)
            return sa.create_engine(parsed, **kwargs)
        except (ImportError, sa.exc.NoSuchModuleError) as exc:
            raise DatabaseFaultError(
                f"no database driver for {parsed.drivername}:// URLs ({exc}); use "
                f"sqlite:///path/to/memory.db, or postgresql+psycopg://user@host/db after "
                f"pip install 'cogskills[postgres]'",
                reason="driver",
            ) from None
        except sa.exc.ArgumentError as exc:
            raise MemoryDBError(f"database URL {self.safe_url} cannot be used ({exc})") from None

    # ------------------------------------------------------------ lifecycle
    def close(self) -> None:
        """Checkpoint the SQLite write-ahead log into the main file, then release connections."""
        if self.dialect == "sqlite" and not self.readonly:
            try:
                raw = self.engine.raw_connection()
                try:
                    dbapi = raw.driver_connection
                    if dbapi is not None:
                        dbapi.execute("PRAGMA busy_timeout = 0")
                        dbapi.execute("PRAGMA wal_checkpoint(TRUNCATE)").fetchall()
                finally:
                    raw.invalidate()  # do not return a connection without busy timeout to the pool
            except (sqlite3.Error, sa.exc.DBAPIError) as exc:
                log.debug("WAL checkpoint on close of %s skipped: %s", self.safe_url, exc)
        self.engine.dispose()

    def faults(self, doing: str, *, keep_integrity: bool = False) -> AbstractContextManager[None]:
        """Driver errors while trying to ``doing`` this database as :class:`DatabaseFaultError`."""
        return faults(self.safe_url, doing, keep_integrity=keep_integrity)

    # ------------------------------------------------------- integrity
    def with_header(self, problems: list[str]) -> list[str]:
        """``problems`` led by what is wrong with the SQLite file's header, if anything."""
        if self.path is not None:
            return [*filter(None, [header_problem(self.path)]), *problems]
        return problems

    def quick_check(self) -> list[str]:
        """Problems found by SQLite's ``PRAGMA quick_check`` (empty when sound; [] for servers)."""
        if self.dialect != "sqlite":
            return []
        with self.faults("check"):
            with self.engine.connect() as conn:
                problems = quick_check_of(conn)
        if problems:
            problems = self.with_header(problems)
        return problems

    def require_sound(self, conn: Connection | None, doing: str) -> None:
        """Raise :class:`DamagedDatabaseError` unless SQLite's quick check passes (on ``conn`` when given)."""
        if self.dialect != "sqlite":
            return
        if conn is None:
            problems = self.quick_check()
        else:
            problems = quick_check_of(conn)
        if problems:
            problems = self.with_header(problems)
            raise DamagedDatabaseError(
                f"database {self.safe_url} fails SQLite's quick check ({problems[0]}); refusing to "
                f"{doing} it: {SALVAGE} (`cogskills memory check` lists every problem)"
            )

    def before_write(self) -> None:
        """Refuse to write into a read-only or damaged database (the quick check runs once)."""
        if self.ro_url:
            raise MemoryDBError(
                f"database {self.safe_url} is opened read-only, as its URL asks (?mode=ro); drop ?mode=ro to store into it"
            )
        if self.readonly:
            raise MemoryDBError(f"database {self.safe_url} was opened read-only; open it for writing to store")
        if not self.sound:
            self.require_sound(None, "write into")
            self.sound = True

    def _value_limit(self, s: Session) -> int:
        """The largest blob one value of this database can hold."""
        if self.dialect == "sqlite":
            dbapi = s.connection().connection.driver_connection
            try:
                return int(cast(sqlite3.Connection, dbapi).getlimit(sqlite3.SQLITE_LIMIT_LENGTH)) - _ROW_MARGIN
            except AttributeError:  # Python < 3.11: SQLite's compiled-in default
                return 1_000_000_000 - _ROW_MARGIN
        if self.dialect == "postgresql":
            return _PG_MAX_VALUE - _ROW_MARGIN
        return 2**62

    def check_sizes(self, s: Session, blobs: Sequence[tuple[str, bytes]]) -> None:
        """Refuse, before anything is stored, a blob larger than one value can hold."""
        if not blobs:
            return
        limit = self._value_limit(s)
        for what, blob in blobs:
            if len(blob) > limit:
                raise DatabaseFaultError(
                    f"{what} takes {len(blob)} bytes, more than the {limit} bytes one value of "
                    f"{self.safe_url} can hold; store it in smaller pieces (e.g. fewer samples per "
                    f"demonstration); nothing was stored",
                    "too-big",
                )

    # --------------------------------------------------------- units of work
    @contextmanager
    def session(self, *, write: bool = False) -> Iterator[Session]:
        """One unit of work: a Session in a transaction, committed on success."""
        if write:
            self.before_write()
        engine = self.write_engine if write else self.engine
        with self.faults("write to" if write else "read", keep_integrity=True):
            with Session(engine, expire_on_commit=False) as s:
                with s.begin():
                    yield s


def quick_check_of(conn: Connection) -> list[str]:
    """SQLite's ``PRAGMA quick_check(20)`` on ``conn``; a damaged file's error is the one problem."""
    try:
        return check_rows(conn.exec_driver_sql("PRAGMA quick_check(20)").scalars())
    except sa.exc.DBAPIError as exc:
        if reason(exc)[0] != "damaged":
            raise
        return [reason(exc)[1]]
