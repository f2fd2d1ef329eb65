"""The :class:`Database`: the facade of the store, composed of its parts by role.

Only arrays and JSON cross this layer; it knows nothing of model classes.
The parts: :mod:`._url` (URLs), :mod:`._store` (the engines, faults, units of
work, the quick check), :mod:`._ownership` and :mod:`._migrate` (whose
database, its layout on open), :mod:`._demos`, :mod:`._skills` and
:mod:`._outcomes` (the records), :mod:`._check` (the full check), :mod:`._backup` and
:mod:`._stats`.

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

import os
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from typing import Any

from sqlalchemy.engine import Engine
from sqlalchemy.orm import Session

from . import _demos, _outcomes, _skills
from ._backup import backup as _backup
from ._check import CheckReport, run_checks
from ._errors import MemoryDBError
from ._migrate import open_schema
from ._migrate import schema_version as _schema_version
from ._records import DemoRecord, DemoSummary, GroupRecord, SkillRecord
from ._stats import dump as _dump
from ._stats import stats as _stats
from ._store import BUSY_TIMEOUT_S, Store
from ._url import DEFAULT_URL, DatabaseURL, describe_url, resolve_url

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
        self._store = Store(url, create=create, readonly=readonly, busy_timeout_s=busy_timeout_s)
        try:
            open_schema(self._store, create)
        except BaseException:
            self._store.engine.dispose()
            raise

    # ------------------------------------------------------------ lifecycle
    def close(self) -> None:
        """Checkpoint the SQLite write-ahead log into the main file, then release connections.

        The checkpoint does not wait for other processes: a reader still
        holding an old snapshot leaves the rest of the log to a later close.
        """
        self._store.close()

    def __enter__(self) -> Database:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def url(self) -> str:
        """The URL as given, else ``$COGSKILLS_DB``, else :data:`DEFAULT_URL`."""
        return self._store.url

    @property
    def dialect(self) -> str:
        """The back-end: ``"sqlite"``, ``"postgresql"``..."""
        return self._store.dialect

    @property
    def readonly(self) -> bool:
        """Opened for reading only (asked for, or by the URL's ``?mode=ro``)."""
        return self._store.readonly

    @property
    def engine(self) -> Engine:
        """The SQLAlchemy engine of the database."""
        return self._store.engine

    @property
    def safe_url(self) -> str:
        """The URL with any password hidden."""
        return self._store.safe_url

    @property
    def schema_version(self) -> int:
        """The layout version stored in the database."""
        return _schema_version(self._store)

    # ------------------------------------------------------- integrity
    def quick_check(self) -> list[str]:
        """Problems found by SQLite's ``PRAGMA quick_check`` (empty when sound).

        PostgreSQL has no quick equivalent; its pages carry checksums when
        the cluster enables them, and :meth:`check_report` runs ``amcheck``.
        """
        return self._store.quick_check()

    # --------------------------------------------------------- units of work
    @contextmanager
    def session(self, *, write: bool = False) -> Iterator[Session]:
        """One unit of work: a Session in a transaction, committed on success.

        A write session first runs the quick check (once per object).
        """
        with self._store.session(write=write) as s:
            yield s

    # ------------------------------------------------------- demonstrations
    def insert_demonstrations(self, records: Sequence[DemoRecord], *, retries: int = 20) -> list[tuple[int, bool]]:
        """Store a batch in one transaction, skipping hashes already stored.

        Returns ``(id, is_new)`` per record, in order; a record whose hash
        repeats an earlier one of the batch gets the same id. All or nothing:
        any error rolls the whole batch back. A unique-hash conflict with a
        concurrent writer (PostgreSQL) restarts the transaction.
        """
        return _demos.insert_demonstrations(self._store, records, retries)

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
        return _demos.iter_demonstrations(self._store, action, object, grasp, ids=ids, batch=batch, on_error=on_error)

    def demonstration_summaries(
        self, action: str | None = None, object: str | None = None, grasp: str | None = None, *, batch: int = 1000
    ) -> Iterator[DemoSummary]:
        """Stored demonstrations without their arrays (nothing is decoded), in id order."""
        return _demos.demonstration_summaries(self._store, action, object, grasp, batch=batch)

    def demonstration_ids(
        self, action: str | None = None, object: str | None = None, grasp: str | None = None
    ) -> list[int]:
        """Ids of the stored demonstrations with these labels, in id order."""
        return _demos.demonstration_ids(self._store, action, object, grasp)

    # ---------------------------------------------------------------- skills
    def insert_skill(self, rec: SkillRecord, *, replace_name: bool = True) -> int:
        """Store one skill (arrays, sources, groups) in one transaction; returns its id.

        A skill stored under a ``name`` already in use replaces the old one.
        """
        return _skills.insert_skill(self._store, rec, replace_name)

    def load_skill(self, skill_id: int) -> SkillRecord:
        """One skill with its verified arrays, sources and groups (two indexed selects).

        Raises
        ------
        CorruptRecordError
            A row or array of the skill cannot be read back; the message names it.
        """
        return _skills.load_skill(self._store, skill_id)

    def lookup_skill_sql(self, key: tuple[str, str, str, str], kind: str | None = None) -> SkillRecord | None:
        """The newest skill at ``key`` found by an indexed SQL query alone (no in-memory index)."""
        return _skills.lookup_skill_sql(self._store, key, kind)

    def skill_index_rows(
        self, after: int = 0, *, on_error: Callable[[int, MemoryDBError], None] | None = None
    ) -> list[tuple[int, str, str, str, str, str]]:
        """``(id, kind, action, object, grasp, phase)`` of every leaf skill with id > ``after``.

        A row whose key or kind is not text raises :class:`CorruptRecordError`,
        or with ``on_error`` is passed to it as ``(id, error)`` and left out.
        """
        return _skills.skill_index_rows(self._store, after, on_error)

    def named_skill_id(self, name: str) -> int | None:
        """Id of the skill stored under ``name``, if any."""
        return _skills.named_skill_id(self._store, name)

    def named_skills(self) -> list[tuple[str, str, int]]:
        """``(name, kind, id)`` of every named skill, sorted by name."""
        return _skills.named_skills(self._store)

    # -------------------------------------------------------------- outcomes
    def insert_outcome(
        self, action: str, object: str, grasp: str, success: bool, *, reason: str = "", source: str = "run"
    ) -> int:
        """Store one attempt of a skill at the cell ``(action, object, grasp)``; returns its row id.

        One transaction; a label that is not 1 to 64 characters of text, a
        ``success`` that is not a bool, or a ``reason``/``source`` that is not
        text raises :class:`MemoryDBError` before anything is written.
        """
        return _outcomes.insert_outcome(self._store, action, object, grasp, success, reason, source)

    def outcome_counts(self, action: str, object: str) -> dict[str, tuple[int, int]]:
        """``{grasp: (successes, failures)}`` of the attempts at ``(action, object)``; {} when none.

        One indexed, grouped select: O(log N + k) for k attempts at the pair.
        """
        return _outcomes.outcome_counts(self._store, action, object)

    def outcome_cells(self) -> dict[tuple[str, str, str], tuple[int, int]]:
        """``{(action, object, grasp): (successes, failures)}`` of every cell with an attempt."""
        return _outcomes.outcome_cells(self._store)

    # ------------------------------------------------------------ inspection
    def stats(self) -> dict[str, Any]:
        """Counts: demonstrations, samples, skills per kind, leaves, named models, outcomes."""
        return _stats(self._store)

    def dump(self) -> dict[str, list[tuple[Any, ...]]]:
        """Every row of every table, sorted (for before/after comparisons in tests)."""
        return _dump(self._store)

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
        return run_checks(self._store, batch)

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
        return _backup(self._store, dest)
