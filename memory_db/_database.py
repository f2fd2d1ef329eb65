"""The :class:`Database`: engine set-up, ownership and migrations on open, units of work.

Only arrays and JSON cross this layer; it knows nothing of model classes.
Every statement is an SQLAlchemy construct with bound parameters (the only
literal SQL are fixed ``PRAGMA``/``BEGIN`` lines and the fixed catalogue
queries of the PostgreSQL check).

Reliability
-----------
* A database is created or migrated only when it is new (no tables) or
  already a cogskills memory; any other file or database (a rosbag2
  ``.db3``, another application's tables) is refused with
  :class:`ForeignDatabaseError` before anything is written to it.
* ``readonly=True`` opens SQLite through a ``mode=ro`` URI (``immutable=1``
  when the folder cannot be written, e.g. read-only media) and PostgreSQL
  with ``default_transaction_read_only``; nothing is created or migrated.
* Before its first write a :class:`Database` runs SQLite's
  ``PRAGMA quick_check`` and refuses to write into a damaged file.
* Every array row carries the SHA-256 of its bytes, verified on every load;
  ``.npy`` headers are checked against the blob length before any
  allocation; JSON columns are decoded here, so a malformed value raises
  :class:`CorruptRecordError` naming the table and row.
* Driver and file-system faults (read-only file, full disk, damaged pages,
  an oversized value, a missing driver) raise :class:`DatabaseFaultError`
  saying what happened and what to do; transactions leave the data as they
  were.
* :meth:`Database.close` checkpoints the SQLite write-ahead log into the
  main file; :meth:`Database.backup` copies a live database with SQLite's
  online backup API.
"""

from __future__ import annotations

import datetime as _dt
import functools
import logging
import os
import sqlite3
import time
import uuid
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NoReturn, cast

import sqlalchemy as sa
from sqlalchemy import event, func, select
from sqlalchemy.engine import Connection, Engine, make_url
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from ._check import CheckReport, run_checks
from ._errors import (
    DamagedDatabaseError,
    DatabaseFaultError,
    ForeignDatabaseError,
    MemoryDBError,
    SchemaTooNewError,
)
from ._npy import blob_sha256, to_npy
from ._records import (
    DEMO_COLS,
    SKILL_COLS,
    SUMMARY_COLS,
    DemoRecord,
    DemoSummary,
    GroupRecord,
    SkillRecord,
    check_version,
    demo_fields,
    skill_record,
    verified,
)
from ._rows import ADVICE as _ADVICE
from ._rows import SALVAGE
from ._rows import as_count as _as_count
from ._rows import as_list as _list
from ._rows import as_str as _str
from ._rows import check_rows as _check_rows
from ._rows import json_value as _json
from ._rows import reason as _reason
from ._rows import text_of as _text
from ._schema import (
    DemoArrayRow,
    DemonstrationRow,
    SchemaInfo,
    SkillArrayRow,
    SkillGroupRow,
    SkillRow,
    SkillSourceRow,
)
from ._sqlite import NOT_SQLITE, header_problem, ro_uri

__all__ = [
    "DEFAULT_URL",
    "Database",
    "DatabaseURL",
    "describe_url",
    "DemoRecord",
    "DemoSummary",
    "SkillRecord",
    "GroupRecord",
    "CheckReport",
    "resolve_url",
]

log = logging.getLogger(__name__)

DEFAULT_URL = "sqlite:///./cogskills.db"
#: seconds a writer waits for the SQLite write lock before failing
BUSY_TIMEOUT_S = 60.0
_MIGRATION_LOCK_KEY = 0x636F6773  # "cogs", the PostgreSQL advisory lock of migrations
_MIGRATIONS = Path(__file__).resolve().parent / "migrations"
#: PostgreSQL's largest ``bytea`` value
_PG_MAX_VALUE = 2**30 - 1
#: bytes of an array row besides its blob (ids, name, hash), kept free under the value limit
_ROW_MARGIN = 1024
_OURS = frozenset({"schema_info", "alembic_version"})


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


@functools.lru_cache(maxsize=1)
def _revisions() -> tuple[str, frozenset[str]]:
    """The head revision of the shipped migrations and every revision they know."""
    from alembic.config import Config
    from alembic.script import ScriptDirectory

    cfg = Config()
    cfg.set_main_option("script_location", str(_MIGRATIONS))
    script = ScriptDirectory.from_config(cfg)
    return str(script.get_current_head()), frozenset(r.revision for r in script.walk_revisions())


class Database:
    """An open skill-memory database.

    Parameters
    ----------
    url : str, optional
        Any SQLAlchemy URL (``sqlite:///path.db``, ``postgresql+psycopg://...``);
        ``$COGSKILLS_DB`` or ``sqlite:///./cogskills.db`` by default.
    create : bool
        Create a new memory (a missing SQLite file, or an empty database) when
        True; refuse to when False.  An existing memory of an older layout is
        migrated either way (unless ``readonly``).
    readonly : bool
        Open for reading only: never create, migrate or write; SQLite through
        a ``mode=ro`` URI.  Write methods raise :class:`MemoryDBError`.
    busy_timeout_s : float
        How long a SQLite writer waits for the write lock.

    Raises
    ------
    ForeignDatabaseError
        The database holds tables that are not a cogskills memory (it is left
        byte-for-byte unchanged).
    SchemaTooNewError
        It was written by a newer layout than this code understands.
    DatabaseFaultError
        No driver for the URL, the file cannot be opened, the server cannot
        be reached, or the file is damaged.

    Notes
    -----
    Opening checks, in a read transaction, that the database is a memory of
    the current layout; only when it must be created or migrated does it take
    the write lock (SQLite ``BEGIN IMMEDIATE``, PostgreSQL an advisory lock) and
    apply the Alembic migrations, so concurrent openers migrate once.  SQLite
    runs in WAL mode with foreign keys on; writers take the write lock at
    ``BEGIN IMMEDIATE`` so a check-then-insert cannot interleave.
    """

    def __init__(
        self,
        url: str | None = None,
        *,
        create: bool = True,
        readonly: bool = False,
        busy_timeout_s: float = BUSY_TIMEOUT_S,
    ) -> None:
        self.url = resolve_url(url)
        target = describe_url(self.url)
        parsed = target.url
        self.readonly = bool(readonly) or target.readonly
        self._ro_url = target.readonly  # read-only because the URL asks for it
        self._busy = float(busy_timeout_s)
        self._sound = False  # quick check passed (SQLite), set before the first write
        self._path: Path | None = None
        self.dialect = target.dialect
        self._safe = target.safe
        readonly = self.readonly
        if target.transient and (readonly or not create):
            raise MemoryDBError(
                f"database URL {self._safe} is an in-memory SQLite database, which holds no memory to "
                f"read; pass the file of a memory, e.g. sqlite:///memory.db"
            )
        kwargs: dict[str, Any] = {}
        immutable = False
        if self.dialect == "sqlite":
            if target.path is not None:
                path = target.path
                self._path = path
                if path.is_dir():
                    raise MemoryDBError(
                        f"database path {path} is a folder, not a file; pass a file in it, "
                        f"e.g. sqlite:///{path / 'memory.db'}"
                    )
                if not path.exists():
                    if self._ro_url:
                        raise MemoryDBError(
                            f"no memory database at {path}; a ?mode=ro URL opens an existing memory only"
                        )
                    if readonly or not create:
                        raise MemoryDBError(
                            f"no memory database at {path}; register demonstrations first or pass --db / COGSKILLS_DB"
                        )
                    if not path.parent.exists():
                        raise MemoryDBError(f"directory {path.parent} of the database does not exist; create it first")
                    if not path.parent.is_dir():
                        raise MemoryDBError(
                            f"{path.parent}, the folder of the database, is a file; pass a path in a folder"
                        )
                else:
                    state, immutable = self._probe_sqlite(path)
                    if state == "new" and (readonly or not create):
                        self._raise_empty()
            kwargs["connect_args"] = {"timeout": self._busy}
        elif self.dialect == "postgresql" and readonly:
            kwargs["connect_args"] = {"options": "-c default_transaction_read_only=on"}
        try:
            if self._path is not None and readonly:
                uri = ro_uri(self._path, immutable=immutable)
                timeout = self._busy

                def _connect() -> sqlite3.Connection:
                    return sqlite3.connect(uri, uri=True, timeout=timeout, check_same_thread=False)

                # the URL names the real file (engine.url stays meaningful); the
                # connections come from the read-only URI
                self.engine = sa.create_engine(parsed, creator=_connect, poolclass=sa.pool.QueuePool)
            else:
                self.engine = sa.create_engine(parsed, **kwargs)
        except (ImportError, sa.exc.NoSuchModuleError) as exc:
            raise DatabaseFaultError(
                f"no database driver for {parsed.drivername}:// URLs ({exc}); use "
                f"sqlite:///path/to/memory.db, or postgresql+psycopg://user@host/db after "
                f"pip install 'cogskills[postgres]'",
                reason="driver",
            ) from None
        except sa.exc.ArgumentError as exc:
            raise MemoryDBError(f"database URL {self._safe} cannot be used ({exc})") from None
        if self.dialect == "sqlite":
            _sqlite_setup(self.engine, self._busy, self.readonly)
        self._write_engine = self.engine.execution_options(write=True)
        try:
            self._open(create)
        except BaseException:
            self.engine.dispose()
            raise

    # ------------------------------------------------------------ lifecycle
    def close(self) -> None:
        """Checkpoint the SQLite write-ahead log into the main file, then release connections.

        The checkpoint does not wait for other processes: a reader still
        holding an old snapshot leaves the rest of the log to a later close.
        """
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
                log.debug("WAL checkpoint on close of %s skipped: %s", self._safe, exc)
        self.engine.dispose()

    def __enter__(self) -> Database:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def safe_url(self) -> str:
        """The URL with any password hidden."""
        return self._safe

    # ---------------------------------------------------------------- faults
    def _fault(self, exc: BaseException, doing: str) -> DatabaseFaultError:
        reason, text = _reason(exc)
        cls = DamagedDatabaseError if reason == "damaged" else DatabaseFaultError
        return cls(f"cannot {doing} {self._safe} ({text}); {_ADVICE[reason]}", reason)

    @contextmanager
    def _faults(self, doing: str, *, keep_integrity: bool = False) -> Iterator[None]:
        """Turn driver errors into :class:`DatabaseFaultError` saying what to do."""
        try:
            yield
        except MemoryDBError:
            raise
        except IntegrityError as exc:
            if keep_integrity:
                raise
            raise MemoryDBError(
                f"cannot {doing} {self._safe}: a stored row conflicts ({_reason(exc)[1]}); run `cogskills memory check`"
            ) from None
        except (sa.exc.DBAPIError, sqlite3.Error, UnicodeDecodeError) as exc:
            log.debug("database fault while trying to %s", doing, exc_info=True)
            raise self._fault(exc, doing) from None
        except sa.exc.TimeoutError:
            raise DatabaseFaultError(
                f"cannot {doing} {self._safe}: no free connection; {_ADVICE['busy']}", "busy"
            ) from None

    # ------------------------------------------------------- open, migrate
    def _raise_empty(self) -> NoReturn:
        raise MemoryDBError(
            f"database {self._safe} holds no cogskills memory yet; register demonstrations "
            f"first (cogskills register ...)"
        )

    def _ownership(self, tables: set[str]) -> str:
        tables = {t for t in tables if not t.startswith("sqlite_")}
        if not tables:
            return "new"
        if _OURS <= tables:
            return "ours"
        shown = ", ".join(sorted(tables)[:6]) + (", ..." if len(tables) > 6 else "")
        raise ForeignDatabaseError(
            f"database {self._safe} is not a cogskills memory (it holds the tables {shown}); "
            f"it was left unchanged: pass another database (--db / COGSKILLS_DB), a new file "
            f"name creates a memory"
        )

    def _probe_sqlite(self, path: Path) -> tuple[str, bool]:
        """``("new" | "ours", immutable)`` from a read-only look, before any other connection.

        A read-only look changes nothing, so a foreign file stays exactly as it
        was.  A WAL database in a folder that cannot be written (read-only
        media) is read as immutable, unless its ``-wal`` file holds changes.
        """
        for immutable in (False, True):
            try:
                con = sqlite3.connect(ro_uri(path, immutable=immutable), uri=True, timeout=self._busy)
                try:
                    tables = {r[0] for r in con.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
                finally:
                    con.close()
            except (sqlite3.Error, UnicodeDecodeError) as exc:
                reason, text = _reason(exc)
                if not immutable and reason in ("read-only", "cantopen"):
                    wal = path.with_name(path.name + "-wal")
                    if wal.exists() and wal.stat().st_size > 0:
                        raise DatabaseFaultError(
                            f"cannot open database {self._safe} ({text}): its -wal file holds "
                            f"changes that cannot be merged into a folder that is read-only; "
                            f"copy {path.name} and {wal.name} together to writable storage",
                            "read-only",
                        ) from None
                    continue
                if reason == "damaged":
                    problem = header_problem(path)
                    if problem is not None and problem.startswith(NOT_SQLITE):
                        raise DamagedDatabaseError(
                            f"cannot open database {self._safe}: {problem}, so it is no cogskills memory; "
                            f"pass the path of a memory (a new file name creates one)"
                        ) from None
                    raise DamagedDatabaseError(
                        f"cannot open database {self._safe} ({text}): {problem or 'the file is damaged'}; {SALVAGE}"
                    ) from None
                raise self._fault(exc, "open database") from None
            return self._ownership(tables), immutable
        raise AssertionError("unreachable")  # pragma: no cover

    def _alembic_config(self, conn: Connection) -> Any:
        from alembic.config import Config

        cfg = Config()
        cfg.set_main_option("script_location", str(_MIGRATIONS))
        cfg.attributes["connection"] = conn
        return cfg

    def _inspect(self, conn: Connection) -> tuple[str, set[str], Any]:
        from alembic.runtime.migration import MigrationContext

        state = self._ownership(set(sa.inspect(conn).get_table_names()))
        if state == "new":
            return state, set(), None
        heads = set(MigrationContext.configure(conn).get_current_heads())
        version = conn.execute(select(sa.cast(SchemaInfo.version, sa.Text))).scalars().all()
        return state, heads, version

    def _open(self, create: bool) -> None:
        from alembic import command

        head, known = _revisions()

        def newer_check(heads: set[str]) -> None:
            newer = sorted(h for h in heads if h not in known)
            if newer:
                raise SchemaTooNewError(
                    f"database {self._safe} has schema revision {newer[0]}, newer than "
                    f"this cogskills understands (up to {head}); upgrade cogskills to open it"
                )

        with self._faults("open database"):
            with self.engine.connect() as conn:
                with conn.begin():
                    state, heads, version = self._inspect(conn)
            if state == "new" and (self.readonly or not create):
                self._raise_empty()
            if state == "ours":
                newer_check(heads)
                if heads == {head}:
                    check_version(version, self._safe)
                    return
                if self.readonly:
                    raise MemoryDBError(
                        f"database {self._safe} has the older layout {sorted(heads) or ['none']} "
                        f"(this cogskills reads {head}); upgrade it once with "
                        f"`cogskills memory migrate` (or any command that stores)"
                    )
            with self._write_engine.connect() as conn:
                with conn.begin():
                    if self.dialect == "postgresql":
                        conn.execute(select(func.pg_advisory_xact_lock(_MIGRATION_LOCK_KEY)))
                    state, heads, version = self._inspect(conn)  # again, under the lock
                    if state == "new" and not create:
                        self._raise_empty()
                    newer_check(heads)
                    if heads != {head}:
                        if state == "ours":
                            self._require_sound(conn, "migrate")
                        log.info("migrating %s from %s to %s", self._safe, sorted(heads), head)
                        command.upgrade(self._alembic_config(conn), "head")
                        version = conn.execute(select(sa.cast(SchemaInfo.version, sa.Text))).scalars().all()
                    check_version(version, self._safe)

    @property
    def schema_version(self) -> int:
        """The layout version stored in the database."""
        with self.session() as s:
            version = s.execute(select(sa.cast(SchemaInfo.version, sa.Text))).scalars().all()
        check_version(version, self._safe)
        return int(version[0])

    # ------------------------------------------------------- integrity
    def quick_check(self) -> list[str]:
        """Problems found by SQLite's ``PRAGMA quick_check`` (empty when sound).

        PostgreSQL has no quick equivalent; its pages carry checksums when
        the cluster enables them, and :meth:`check_report` runs ``amcheck``.
        """
        if self.dialect != "sqlite":
            return []
        with self._faults("check"):
            with self.engine.connect() as conn:
                problems = self._quick_check(conn)
        if problems and self._path is not None:
            problems = [*filter(None, [header_problem(self._path)]), *problems]
        return problems

    @staticmethod
    def _quick_check(conn: Connection) -> list[str]:
        try:
            return _check_rows(conn.exec_driver_sql("PRAGMA quick_check(20)").scalars())
        except sa.exc.DBAPIError as exc:
            if _reason(exc)[0] != "damaged":
                raise
            return [_reason(exc)[1]]

    def _require_sound(self, conn: Connection | None, doing: str) -> None:
        if self.dialect != "sqlite":
            return
        if conn is None:
            problems = self.quick_check()
        else:
            problems = self._quick_check(conn)
        if problems:
            if self._path is not None:
                problems = [*filter(None, [header_problem(self._path)]), *problems]
            raise DamagedDatabaseError(
                f"database {self._safe} fails SQLite's quick check ({problems[0]}); refusing to "
                f"{doing} it: {SALVAGE} (`cogskills memory check` lists every problem)"
            )

    def _before_write(self) -> None:
        if self._ro_url:
            raise MemoryDBError(
                f"database {self._safe} is opened read-only, as its URL asks (?mode=ro); drop ?mode=ro to store into it"
            )
        if self.readonly:
            raise MemoryDBError(f"database {self._safe} was opened read-only; open it for writing to store")
        if not self._sound:
            self._require_sound(None, "write into")
            self._sound = True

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

    def _check_sizes(self, s: Session, blobs: Sequence[tuple[str, bytes]]) -> None:
        if not blobs:
            return
        limit = self._value_limit(s)
        for what, blob in blobs:
            if len(blob) > limit:
                raise DatabaseFaultError(
                    f"{what} takes {len(blob)} bytes, more than the {limit} bytes one value of "
                    f"{self._safe} can hold; store it in smaller pieces (e.g. fewer samples per "
                    f"demonstration); nothing was stored",
                    "too-big",
                )

    # --------------------------------------------------------- units of work
    @contextmanager
    def session(self, *, write: bool = False) -> Iterator[Session]:
        """One unit of work: a Session in a transaction, committed on success.

        A write session first runs the quick check (once per object).
        """
        if write:
            self._before_write()
        engine = self._write_engine if write else self.engine
        with self._faults("write to" if write else "read", keep_integrity=True):
            with Session(engine, expire_on_commit=False) as s:
                with s.begin():
                    yield s

    # ------------------------------------------------------- demonstrations
    def insert_demonstrations(self, records: Sequence[DemoRecord], *, retries: int = 20) -> list[tuple[int, bool]]:
        """Store a batch in one transaction, skipping hashes already stored.

        Returns ``(id, is_new)`` per record, in order; a record whose hash
        repeats an earlier one of the batch gets the same id. All or nothing:
        any error rolls the whole batch back. A unique-hash conflict with a
        concurrent writer (PostgreSQL) restarts the transaction.
        """
        with self._faults("store demonstrations in"):
            for attempt in range(retries):
                try:
                    return self._insert_demonstrations_once(records)
                except IntegrityError:
                    if attempt == retries - 1:
                        raise
                    time.sleep(0.01 * (attempt + 1))
        raise AssertionError("unreachable")  # pragma: no cover

    def _insert_demonstrations_once(self, records: Sequence[DemoRecord]) -> list[tuple[int, bool]]:
        hashes = list(dict.fromkeys(r.content_hash for r in records))
        with self.session(write=True) as s:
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
                blobs = {h: [(name, to_npy(arr)) for name, arr in r.arrays.items()] for h, r in fresh.items()}
                self._check_sizes(
                    s,
                    [
                        (f"array {n!r} of demonstration {r.source or h[:12]!r}", b)
                        for h, r in fresh.items()
                        for n, b in blobs[h]
                    ],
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

    @staticmethod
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

    def _advance(self, rows: Sequence[Any], last: int, table: str) -> int:
        """The last id of a batch read after id ``last``; raises unless the ids increase.

        A damaged B-tree can return rows out of order; reading on from a
        smaller id would read the same rows again, without end.
        """
        prev = last
        for r in rows:
            rid = r.id
            if isinstance(rid, bool) or not isinstance(rid, int) or rid <= prev:
                raise DamagedDatabaseError(
                    f"the {table} table of {self._safe} returned row id {rid!r:.40} after row id {prev}: "
                    f"its B-tree is out of order, the database is damaged; {_ADVICE['damaged']}"
                )
            prev = rid
        return prev

    def iter_demonstrations(
        self,
        action: str | None = None,
        object: str | None = None,
        grasp: str | None = None,
        *,
        ids: Sequence[int] | None = None,
        batch: int = 200,
        on_error: Callable[[int, MemoryDBError], None] | None = None,
    ) -> Iterator[DemoRecord]:
        """Stored demonstrations (with verified arrays) in id order, optionally filtered.

        Parameters
        ----------
        on_error : callable, optional
            Called with ``(demo_id, error)`` for a demonstration whose row or
            arrays cannot be read, which is then skipped; by default the
            :class:`CorruptRecordError` is raised.
        """
        cond = self._demo_filter(action, object, grasp, ids)
        last = 0
        while True:
            with self._faults("read demonstrations from"):
                with self.engine.connect() as conn:
                    rows = conn.execute(
                        select(*DEMO_COLS)
                        .where(DemonstrationRow.id > last, *cond)
                        .order_by(DemonstrationRow.id)
                        .limit(batch)
                    ).all()
                    if not rows:
                        return
                    nxt = self._advance(rows, last, "demonstrations")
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
                        name = _str(a.name, f"demo_arrays row {a.id}, column name")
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
        self, action: str | None = None, object: str | None = None, grasp: str | None = None, *, batch: int = 1000
    ) -> Iterator[DemoSummary]:
        """Stored demonstrations without their arrays (nothing is decoded), in id order."""
        cond = self._demo_filter(action, object, grasp)
        last = 0
        while True:
            with self._faults("read demonstrations from"):
                with self.engine.connect() as conn:
                    rows = conn.execute(
                        select(*SUMMARY_COLS)
                        .where(DemonstrationRow.id > last, *cond)
                        .order_by(DemonstrationRow.id)
                        .limit(batch)
                    ).all()
            if not rows:
                return
            nxt = self._advance(rows, last, "demonstrations")
            for r in rows:
                w = f"demonstrations row {r.id}, column"
                regime = _list(_json(r.regime, f"{w} regime"), f"{w} regime", "number", optional=True)
                yield DemoSummary(
                    id=r.id,
                    action=_str(r.action, f"{w} action"),
                    object=_str(r.object, f"{w} object"),
                    grasp=_str(r.grasp, f"{w} grasp"),
                    n_samples=_as_count(r.n_samples, f"{w} n_samples"),
                    dof_names=tuple(_list(_json(r.dof_names, f"{w} dof_names"), f"{w} dof_names", "str")),
                    source=_str(r.source, f"{w} source"),
                    regime=None if regime is None else tuple(float(v) for v in regime),
                    regime_level=_str(r.regime_level, f"{w} regime_level", optional=True),
                )
            last = nxt

    def demonstration_ids(
        self, action: str | None = None, object: str | None = None, grasp: str | None = None
    ) -> list[int]:
        """Ids of the stored demonstrations with these labels, in id order."""
        cond = self._demo_filter(action, object, grasp)
        with self.session() as s:
            return list(s.execute(select(DemonstrationRow.id).where(*cond).order_by(DemonstrationRow.id)).scalars())

    # ---------------------------------------------------------------- skills
    def insert_skill(self, rec: SkillRecord, *, replace_name: bool = True) -> int:
        """Store one skill (arrays, sources, groups) in one transaction; returns its id.

        A skill stored under a ``name`` already in use replaces the old one.
        """
        if (rec.key is None) == (rec.name is None):
            raise MemoryDBError("a skill record needs exactly one of a leaf key or a name")
        arrays = [(n, to_npy(a)) for n, a in rec.arrays.items()]
        with self._faults("store a skill in"), self.session(write=True) as s:
            self._check_sizes(s, [(f"array {n!r} of the {rec.kind!r} model", b) for n, b in arrays])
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
            if arrays:
                s.execute(
                    sa.insert(SkillArrayRow),
                    [{"skill_id": row.id, "name": n, "data": b, "sha256": blob_sha256(b)} for n, b in arrays],
                )
            if fitted:
                s.execute(sa.insert(SkillSourceRow), [{"skill_id": row.id, "demo_id": i} for i in fitted])
            if rec.groups:
                s.execute(
                    sa.insert(SkillGroupRow),
                    [
                        {
                            "skill_id": row.id,
                            "idx": j,
                            "regime": [float(v) for v in g_.regime],
                            "demo_ids": [int(i) for i in g_.demo_ids],
                        }
                        for j, g_ in enumerate(rec.groups)
                    ],
                )
            return int(row.id)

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
            _text(SkillGroupRow.regime),
            _text(SkillGroupRow.demo_ids),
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

    def load_skill(self, skill_id: int) -> SkillRecord:
        """One skill with its verified arrays, sources and groups (two indexed selects).

        Raises
        ------
        CorruptRecordError
            A row or array of the skill cannot be read back; the message names it.
        """
        with self._faults("read a skill from"):
            with self.engine.connect() as conn:
                return self._load_skill(conn, skill_id)

    def _load_skill(self, conn: Connection, skill_id: int) -> SkillRecord:
        p = {"sid": int(skill_id)}
        rows = conn.execute(self._Q_SKILL, p).all()
        if not rows:
            raise MemoryDBError(f"no skill with id {skill_id} is stored")
        links = conn.execute(self._Q_LINKS, p).all()
        return skill_record(rows, links)

    def lookup_skill_sql(self, key: tuple[str, str, str, str], kind: str | None = None) -> SkillRecord | None:
        """The newest skill at ``key`` found by an indexed SQL query alone (no in-memory index)."""
        p = {"a": key[0], "o": key[1], "g": key[2], "p": key[3]}
        stmt = self._Q_LEAF
        if kind is not None:
            p["k"] = kind
            stmt = self._Q_LEAF_KIND
        with self._faults("read a skill from"):
            with self.engine.connect() as conn:
                sid = conn.execute(stmt, p).scalar_one_or_none()
                return None if sid is None else self._load_skill(conn, sid)

    def skill_index_rows(
        self, after: int = 0, *, on_error: Callable[[int, MemoryDBError], None] | None = None
    ) -> list[tuple[int, str, str, str, str, str]]:
        """``(id, kind, action, object, grasp, phase)`` of every leaf skill with id > ``after``.

        A row whose key or kind is not text raises :class:`CorruptRecordError`,
        or with ``on_error`` is passed to it as ``(id, error)`` and left out.
        """
        with self._faults("read the skill index from"):
            with self.engine.connect() as conn:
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
                        _str(r.kind, f"{w} kind"),
                        _str(r.action, f"{w} action"),
                        _str(r.object, f"{w} object"),
                        _str(r.grasp, f"{w} grasp"),
                        _str(r.phase, f"{w} phase"),
                    )
                )
            except MemoryDBError as exc:
                if on_error is None:
                    raise
                on_error(int(r.id), exc)
        return out

    def named_skill_id(self, name: str) -> int | None:
        """Id of the skill stored under ``name``, if any."""
        with self.session() as s:
            return s.execute(select(SkillRow.id).where(SkillRow.name == name)).scalar_one_or_none()

    def named_skills(self) -> list[tuple[str, str, int]]:
        """``(name, kind, id)`` of every named skill, sorted by name."""
        with self.session() as s:
            rows = s.execute(
                select(SkillRow.name, SkillRow.kind, SkillRow.id)
                .where(SkillRow.name.is_not(None))
                .order_by(SkillRow.name)
            ).all()
        return [
            (_str(n, f"skills row {i}, column name"), _str(k, f"skills row {i}, column kind"), i) for n, k, i in rows
        ]

    # ------------------------------------------------------------ inspection
    def stats(self) -> dict[str, Any]:
        """Counts: demonstrations, samples, skills per kind, leaves, named models."""
        with self.session() as s:
            n_demos, n_samples = s.execute(
                select(func.count(DemonstrationRow.id), func.coalesce(func.sum(DemonstrationRow.n_samples), 0))
            ).one()
            by_kind = dict(s.execute(select(SkillRow.kind, func.count(SkillRow.id)).group_by(SkillRow.kind)).all())
            leaves = s.execute(
                select(func.count()).select_from(
                    select(SkillRow.action, SkillRow.object, SkillRow.grasp, SkillRow.phase)
                    .where(SkillRow.name.is_(None))
                    .distinct()
                    .subquery()
                )
            ).scalar_one()
            named = s.execute(select(func.count(SkillRow.id)).where(SkillRow.name.is_not(None))).scalar_one()
            version = s.execute(select(sa.cast(SchemaInfo.version, sa.Text))).scalars().all()
        check_version(version, self._safe)
        return {
            "url": self._safe,
            "backend": self.dialect,
            "schema_version": int(version[0]),
            "demonstrations": int(n_demos),
            "samples": int(n_samples),
            "skills": int(sum(by_kind.values())),
            "skills_by_kind": {str(k): int(v) for k, v in sorted(by_kind.items(), key=lambda kv: str(kv[0]))},
            "leaves": int(leaves),
            "named": int(named),
        }

    def dump(self) -> dict[str, list[tuple[Any, ...]]]:
        """Every row of every table, sorted (for before/after comparisons in tests)."""
        from ._schema import Base

        out: dict[str, list[tuple[Any, ...]]] = {}
        with self.session() as s:
            for table in Base.metadata.sorted_tables:
                rows = s.execute(select(table)).all()
                out[table.name] = sorted((tuple(_freeze(v) for v in r) for r in rows), key=repr)
        return out

    def check(self) -> list[str]:
        """Problems of the stored data (empty when sound); see :meth:`check_report`."""
        return self.check_report().problems

    def check_report(self, *, batch: int = 200) -> CheckReport:
        """Check the whole database, read-only: pages, rows, every array's hash and header.

        See ``memory_db._check``: SQLite's ``integrity_check`` (PostgreSQL:
        ``amcheck`` when installed), every row's columns and types, orphan
        rows, every array's SHA-256 and ``.npy`` header, the shapes of ``t``
        and ``x``.  Problems name the table and row.
        """
        return run_checks(self, batch)

    # --------------------------------------------------------------- backup
    def backup(self, dest: str | os.PathLike[str]) -> dict[str, Any]:
        """Copy the whole database to a new SQLite file with SQLite's online backup API.

        The copy is consistent (one snapshot, the write-ahead log included)
        while other processes keep reading and writing; it is written beside
        ``dest`` and renamed into place only after it passes a quick check,
        so ``dest`` is either complete or absent.

        Parameters
        ----------
        dest : path
            A file that does not exist yet, in an existing folder.

        Returns
        -------
        dict
            ``{"source", "dest", "bytes", "pages"}``.
        """
        if self.dialect != "sqlite" or self._path is None:
            if self.dialect == "postgresql":
                raise MemoryDBError(
                    f"backup copies SQLite memories; for PostgreSQL use its own tools, e.g. "
                    f"pg_dump --format=custom --file=memory.dump '{self._safe}'"
                )
            raise MemoryDBError(f"backup copies SQLite memory files; {self._safe} is not one")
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
                f"you can write to; {self._safe} was not changed"
            ) from None
        os.close(fd)
        try:
            pages = self._backup_into(part, target)
            os.replace(part, target)
        except BaseException:
            part.unlink(missing_ok=True)
            raise
        return {"source": self._safe, "dest": str(target), "bytes": target.stat().st_size, "pages": pages}

    def _backup_into(self, part: Path, target: Path) -> int:
        """Copy every page into the new file ``part``; its page count. Faults name the side at fault."""
        with self._faults("back up"):
            raw = self.engine.raw_connection()
            try:
                source = raw.driver_connection
                if not isinstance(source, sqlite3.Connection):
                    raise MemoryDBError(f"backup needs the sqlite3 driver, not {source!r}")
                try:
                    copy = sqlite3.connect(str(part))
                    try:
                        source.backup(copy)
                        copy.execute("PRAGMA journal_mode = DELETE")
                        rows = _check_rows(r[0] for r in copy.execute("PRAGMA quick_check(5)"))
                        pages = int(copy.execute("PRAGMA page_count").fetchone()[0])
                    finally:
                        copy.close()
                except sqlite3.Error as exc:
                    why, text = _reason(exc)
                    if why in ("read-only", "full", "io", "cantopen", "too-big"):
                        raise DatabaseFaultError(
                            f"cannot write the backup {target} ({text}); "
                            + (
                                f"the disk of {target.parent} is full: free space or back up to another disk"
                                if why == "full"
                                else f"choose a folder you can write to; {self._safe} was not changed"
                            ),
                            why,
                        ) from None
                    raise
            finally:
                raw.close()
        if rows:
            if self._path is not None:
                rows = [*filter(None, [header_problem(self._path)]), *rows]
            raise DamagedDatabaseError(
                f"database {self._safe} is damaged ({rows[0]}), so no backup was written (a backup "
                f"copies the pages as they are, and the copy failed SQLite's quick check); {SALVAGE}"
            )
        return pages


def _freeze(v: Any) -> Any:
    if isinstance(v, dict):
        return tuple(sorted((k, _freeze(x)) for k, x in v.items()))
    if isinstance(v, list):
        return tuple(_freeze(x) for x in v)
    if isinstance(v, memoryview):
        return bytes(v)
    return v
