"""The :class:`Database`: engine set-up, migrations on open, units of work.

Only arrays and JSON cross this layer; it knows nothing of model classes.
Every statement is an SQLAlchemy construct with bound parameters (the only
literal SQL are the fixed ``PRAGMA``/``BEGIN`` lines of the SQLite set-up).
"""
from __future__ import annotations

import datetime as _dt
import logging
import os
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator, Sequence

import sqlalchemy as sa
from numpy.typing import NDArray
from sqlalchemy import event, func, select
from sqlalchemy.engine import Connection, Engine, make_url
from sqlalchemy.exc import IntegrityError, OperationalError
from sqlalchemy.orm import Session

from ._errors import MemoryDBError, SchemaTooNewError
from ._npy import from_npy, to_npy
from ._schema import (
    SCHEMA_VERSION,
    DemoArrayRow,
    DemonstrationRow,
    SchemaInfo,
    SkillArrayRow,
    SkillGroupRow,
    SkillRow,
    SkillSourceRow,
)

__all__ = [
    "DEFAULT_URL",
    "Database",
    "DemoRecord",
    "SkillRecord",
    "GroupRecord",
    "resolve_url",
]

log = logging.getLogger(__name__)

DEFAULT_URL = "sqlite:///./cogskills.db"
#: seconds a writer waits for the SQLite write lock before failing
BUSY_TIMEOUT_S = 60.0
_MIGRATION_LOCK_KEY = 0x636F6773  # "cogs", the PostgreSQL advisory lock of migrations
_MIGRATIONS = Path(__file__).resolve().parent / "migrations"


def resolve_url(url: str | None) -> str:
    """``url``, else ``$COGSKILLS_DB``, else :data:`DEFAULT_URL`."""
    return url or os.environ.get("COGSKILLS_DB") or DEFAULT_URL


@dataclass
class DemoRecord:
    """A demonstration as data: labels, JSON and named arrays."""

    content_hash: str
    action: str
    object: str
    grasp: str
    labels: dict[str, Any]
    arrays: dict[str, NDArray[Any]]
    dof_names: list[str]
    angular: list[bool]
    n_samples: int
    regime: list[float] | None = None
    regime_level: str | None = None
    source: str = ""
    id: int | None = None


@dataclass
class GroupRecord:
    """A regime group of a parametric skill."""

    regime: list[float]
    demo_ids: list[int] = field(default_factory=list)


@dataclass
class SkillRecord:
    """A fitted model as data: kind, layout version, JSON params, arrays."""

    kind: str
    schema_version: int
    params: dict[str, Any]
    arrays: dict[str, NDArray[Any]]
    key: tuple[str, str, str, str] | None = None
    name: str | None = None
    metrics: dict[str, Any] | None = None
    fitted_from: list[int] = field(default_factory=list)
    groups: list[GroupRecord] = field(default_factory=list)
    id: int | None = None


def _sqlite_setup(engine: Engine, busy_timeout_s: float) -> None:
    @event.listens_for(engine, "connect")
    def _on_connect(dbapi_conn: Any, _rec: Any) -> None:
        # let SQLAlchemy's begin event emit BEGIN itself (the driver's own
        # transaction handling would defer it past the first SELECT)
        dbapi_conn.isolation_level = None
        cur = dbapi_conn.cursor()
        cur.execute(f"PRAGMA busy_timeout = {int(busy_timeout_s * 1000)}")
        cur.execute("PRAGMA foreign_keys = ON")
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


class Database:
    """An open skill-memory database.

    Parameters
    ----------
    url : str, optional
        Any SQLAlchemy URL (``sqlite:///path.db``, ``postgresql+psycopg://...``);
        ``$COGSKILLS_DB`` or ``sqlite:///./cogskills.db`` by default.
    create : bool
        Create a missing SQLite file (True) or refuse to (False).
    busy_timeout_s : float
        How long a SQLite writer waits for the write lock.

    Notes
    -----
    Opening applies the Alembic migrations up to the newest revision this
    code ships (under a lock, so concurrent openers migrate once) and refuses
    a database written by a newer schema with :class:`SchemaTooNewError`.
    SQLite runs in WAL mode with foreign keys on; writers take the write lock
    at ``BEGIN IMMEDIATE`` so a check-then-insert cannot interleave.
    """

    def __init__(self, url: str | None = None, *, create: bool = True,
                 busy_timeout_s: float = BUSY_TIMEOUT_S) -> None:
        self.url = resolve_url(url)
        try:
            parsed = make_url(self.url)
        except sa.exc.ArgumentError:
            raise MemoryDBError(
                f"database URL {self.url!r} is not a valid SQLAlchemy URL; "
                f"use e.g. sqlite:///path/to/memory.db or postgresql+psycopg://user@host/db"
            ) from None
        self.dialect = parsed.get_backend_name()
        kwargs: dict[str, Any] = {}
        if self.dialect == "sqlite":
            db = parsed.database or ""
            if db and db != ":memory:" and not db.startswith("file:"):
                path = Path(db)
                if not path.exists() and not create:
                    raise MemoryDBError(
                        f"no memory database at {path}; register demonstrations first "
                        f"or pass --db / COGSKILLS_DB"
                    )
                if not path.parent.exists():
                    raise MemoryDBError(
                        f"directory {path.parent} of the database does not exist; create it first"
                    )
            kwargs["connect_args"] = {"timeout": busy_timeout_s}
        self.engine = sa.create_engine(parsed, **kwargs)
        if self.dialect == "sqlite":
            _sqlite_setup(self.engine, busy_timeout_s)
        self._write_engine = self.engine.execution_options(write=True)
        try:
            self._migrate()
        except Exception:
            self.engine.dispose()
            raise

    # ------------------------------------------------------------ lifecycle
    def close(self) -> None:
        """Release every pooled connection."""
        self.engine.dispose()

    def __enter__(self) -> "Database":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def safe_url(self) -> str:
        """The URL with any password hidden."""
        return make_url(self.url).render_as_string(hide_password=True)

    def _alembic_config(self, conn: Connection) -> Any:
        from alembic.config import Config

        cfg = Config()
        cfg.set_main_option("script_location", str(_MIGRATIONS))
        cfg.attributes["connection"] = conn
        return cfg

    def _migrate(self) -> None:
        from alembic import command
        from alembic.runtime.migration import MigrationContext
        from alembic.script import ScriptDirectory

        try:
            with self._write_engine.connect() as conn:
                with conn.begin():
                    if self.dialect == "postgresql":
                        conn.execute(select(func.pg_advisory_xact_lock(_MIGRATION_LOCK_KEY)))
                    cfg = self._alembic_config(conn)
                    script = ScriptDirectory.from_config(cfg)
                    known = {rev.revision for rev in script.walk_revisions()}
                    heads = MigrationContext.configure(conn).get_current_heads()
                    newer = [h for h in heads if h not in known]
                    if newer:
                        raise SchemaTooNewError(
                            f"database {self.safe_url} has schema revision {newer[0]}, newer than "
                            f"this cogskills understands (up to {script.get_current_head()}); "
                            f"upgrade cogskills to open it"
                        )
                    if set(heads) != {script.get_current_head()}:
                        log.info("migrating %s from %s to %s", self.safe_url, heads,
                                 script.get_current_head())
                        command.upgrade(cfg, "head")
                    version = conn.execute(select(SchemaInfo.version)).scalar_one_or_none()
                    if version is None or version > SCHEMA_VERSION:
                        raise SchemaTooNewError(
                            f"database {self.safe_url} has schema version {version}, this "
                            f"cogskills writes version {SCHEMA_VERSION}; upgrade cogskills"
                        )
        except OperationalError as exc:
            raise MemoryDBError(
                f"cannot open database {self.safe_url} ({str(exc.orig).splitlines()[0]}); "
                f"check the URL and that the server is running"
            ) from None
        except sa.exc.DatabaseError as exc:
            raise MemoryDBError(
                f"cannot open database {self.safe_url} ({str(exc.orig).splitlines()[0]}); "
                f"is it a cogskills memory database?"
            ) from None

    @property
    def schema_version(self) -> int:
        """The layout version stored in the database."""
        with self.session() as s:
            return int(s.execute(select(SchemaInfo.version)).scalar_one())

    # --------------------------------------------------------- units of work
    @contextmanager
    def session(self, *, write: bool = False) -> Iterator[Session]:
        """One unit of work: a Session in a transaction, committed on success."""
        engine = self._write_engine if write else self.engine
        with Session(engine, expire_on_commit=False) as s:
            with s.begin():
                yield s

    # ------------------------------------------------------- demonstrations
    def insert_demonstrations(self, records: Sequence[DemoRecord], *,
                              retries: int = 20) -> list[tuple[int, bool]]:
        """Store a batch in one transaction, skipping hashes already stored.

        Returns ``(id, is_new)`` per record, in order; a record whose hash
        repeats an earlier one of the batch gets the same id. All or nothing:
        any error rolls the whole batch back. A unique-hash conflict with a
        concurrent writer (PostgreSQL) restarts the transaction.
        """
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
                chunk = hashes[i:i + 500]
                existing.update(
                    s.execute(
                        select(DemonstrationRow.content_hash, DemonstrationRow.id)
                        .where(DemonstrationRow.content_hash.in_(chunk))
                    ).all()
                )
            fresh: dict[str, DemoRecord] = {}
            for r in records:
                if r.content_hash not in existing and r.content_hash not in fresh:
                    fresh[r.content_hash] = r
            new_ids: dict[str, int] = {}
            if fresh:
                stamp = _dt.datetime.now(_dt.timezone.utc)
                rows = [
                    {
                        "content_hash": r.content_hash, "action": r.action, "object": r.object,
                        "grasp": r.grasp, "regime": r.regime, "regime_level": r.regime_level,
                        "dof_names": list(r.dof_names), "angular": [bool(a) for a in r.angular],
                        "n_samples": int(r.n_samples), "labels": r.labels, "source": r.source,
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
                    {"demo_id": new_ids[h], "name": name, "data": to_npy(arr)}
                    for h, r in fresh.items() for name, arr in r.arrays.items()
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

    def iter_demonstrations(self, action: str | None = None, object: str | None = None,
                            grasp: str | None = None, *, ids: Sequence[int] | None = None,
                            batch: int = 200) -> Iterator[DemoRecord]:
        """Stored demonstrations (with arrays) in id order, optionally filtered."""
        cond = []
        for col, val in ((DemonstrationRow.action, action), (DemonstrationRow.object, object),
                         (DemonstrationRow.grasp, grasp)):
            if val is not None:
                cond.append(col == val)
        if ids is not None:
            cond.append(DemonstrationRow.id.in_(list(ids)))
        last = 0
        while True:
            with self.session() as s:
                rows = s.execute(
                    select(DemonstrationRow).where(DemonstrationRow.id > last, *cond)
                    .order_by(DemonstrationRow.id).limit(batch)
                ).scalars().all()
                if not rows:
                    return
                arr_rows = s.execute(
                    select(DemoArrayRow.demo_id, DemoArrayRow.name, DemoArrayRow.data)
                    .where(DemoArrayRow.demo_id.in_([r.id for r in rows]))
                ).all()
            by_demo: dict[int, dict[str, NDArray[Any]]] = {}
            for demo_id, name, data in arr_rows:
                by_demo.setdefault(demo_id, {})[name] = from_npy(
                    data, what=f"array {name!r} of demonstration {demo_id}"
                )
            for r in rows:
                yield DemoRecord(
                    content_hash=r.content_hash, action=r.action, object=r.object, grasp=r.grasp,
                    labels=dict(r.labels), arrays=by_demo.get(r.id, {}), dof_names=list(r.dof_names),
                    angular=list(r.angular), n_samples=r.n_samples, regime=r.regime,
                    regime_level=r.regime_level, source=r.source, id=r.id,
                )
            last = rows[-1].id

    def demonstration_ids(self, action: str | None = None, object: str | None = None,
                          grasp: str | None = None) -> list[int]:
        """Ids of the stored demonstrations with these labels, in id order."""
        cond = [col == val for col, val in ((DemonstrationRow.action, action),
                                            (DemonstrationRow.object, object),
                                            (DemonstrationRow.grasp, grasp)) if val is not None]
        with self.session() as s:
            return list(s.execute(
                select(DemonstrationRow.id).where(*cond).order_by(DemonstrationRow.id)
            ).scalars())

    # ---------------------------------------------------------------- skills
    def insert_skill(self, rec: SkillRecord, *, replace_name: bool = True) -> int:
        """Store one skill (arrays, sources, groups) in one transaction; returns its id.

        A skill stored under a ``name`` already in use replaces the old one.
        """
        if (rec.key is None) == (rec.name is None):
            raise MemoryDBError("a skill record needs exactly one of a leaf key or a name")
        arrays = [(n, to_npy(a)) for n, a in rec.arrays.items()]
        with self.session(write=True) as s:
            if rec.name is not None and replace_name:
                s.execute(sa.delete(SkillRow).where(SkillRow.name == rec.name))
            fitted = sorted(set(int(i) for i in rec.fitted_from))
            if fitted:
                have = set(s.execute(
                    select(DemonstrationRow.id).where(DemonstrationRow.id.in_(fitted))
                ).scalars())
                missing = [i for i in fitted if i not in have]
                if missing:
                    raise MemoryDBError(
                        f"fitted_from names demonstrations {missing[:5]} that are not stored; "
                        f"register them first and pass the ids register() returned"
                    )
            a, o, g, p = rec.key if rec.key is not None else (None, None, None, None)
            row = SkillRow(kind=rec.kind, name=rec.name, action=a, object=o, grasp=g, phase=p,
                           schema_version=int(rec.schema_version), params=rec.params,
                           metrics=rec.metrics)
            s.add(row)
            s.flush()
            if arrays:
                s.execute(sa.insert(SkillArrayRow),
                          [{"skill_id": row.id, "name": n, "data": b} for n, b in arrays])
            if fitted:
                s.execute(sa.insert(SkillSourceRow),
                          [{"skill_id": row.id, "demo_id": i} for i in fitted])
            if rec.groups:
                s.execute(sa.insert(SkillGroupRow), [
                    {"skill_id": row.id, "idx": j, "regime": [float(v) for v in g_.regime],
                     "demo_ids": [int(i) for i in g_.demo_ids]}
                    for j, g_ in enumerate(rec.groups)
                ])
            return int(row.id)

    _SKILL_COLS = (SkillRow.id, SkillRow.kind, SkillRow.name, SkillRow.action, SkillRow.object,
                   SkillRow.grasp, SkillRow.phase, SkillRow.schema_version, SkillRow.params,
                   SkillRow.metrics)
    # statements built once (SQLAlchemy caches their compiled form; values are bound)
    # two statements per load: the row joined with its arrays, then its groups and sources
    _Q_SKILL = (
        select(*_SKILL_COLS, SkillArrayRow.name.label("array_name"), SkillArrayRow.data)
        .outerjoin(SkillArrayRow, SkillArrayRow.skill_id == SkillRow.id)
        .where(SkillRow.id == sa.bindparam("sid"))
    )
    _Q_LINKS = sa.union_all(
        select(sa.literal(1).label("what"), SkillGroupRow.idx.label("n"), SkillGroupRow.regime,
               SkillGroupRow.demo_ids).where(SkillGroupRow.skill_id == sa.bindparam("sid")),
        select(sa.literal(0), SkillSourceRow.demo_id, sa.null(), sa.null())
        .where(SkillSourceRow.skill_id == sa.bindparam("sid")),
    ).order_by("what", "n")
    _Q_LEAF = select(SkillRow.id).where(
        SkillRow.action == sa.bindparam("a"), SkillRow.object == sa.bindparam("o"),
        SkillRow.grasp == sa.bindparam("g"), SkillRow.phase == sa.bindparam("p"),
    ).order_by(SkillRow.id.desc()).limit(1)
    _Q_LEAF_KIND = select(SkillRow.id).where(
        SkillRow.action == sa.bindparam("a"), SkillRow.object == sa.bindparam("o"),
        SkillRow.grasp == sa.bindparam("g"), SkillRow.phase == sa.bindparam("p"),
        SkillRow.kind == sa.bindparam("k"),
    ).order_by(SkillRow.id.desc()).limit(1)

    def load_skill(self, skill_id: int) -> SkillRecord:
        """One skill with its arrays, sources and groups (a few indexed selects)."""
        with self.engine.connect() as conn:
            return self._load_skill(conn, skill_id)

    def _load_skill(self, conn: Connection, skill_id: int) -> SkillRecord:
        p = {"sid": int(skill_id)}
        rows = conn.execute(self._Q_SKILL, p).all()
        if not rows:
            raise MemoryDBError(f"no skill with id {skill_id} is stored")
        row = rows[0]
        arrays = {
            r.array_name: from_npy(r.data, what=f"array {r.array_name!r} of skill {skill_id}")
            for r in rows if r.array_name is not None
        }
        groups, fitted = [], []
        for what, n, reg, ids in conn.execute(self._Q_LINKS, p):
            if what == 1:
                groups.append(GroupRecord(list(reg), list(ids)))
            else:
                fitted.append(int(n))
        key = None if row.action is None else (row.action, row.object, row.grasp, row.phase)
        params = row.params
        if not isinstance(params, dict):
            from ._errors import CorruptRecordError

            raise CorruptRecordError(f"stored parameters of skill {skill_id} are not a JSON object")
        return SkillRecord(kind=row.kind, schema_version=row.schema_version, params=params,
                           arrays=arrays, key=key, name=row.name, metrics=row.metrics,
                           fitted_from=fitted, groups=groups, id=row.id)

    def lookup_skill_sql(self, key: tuple[str, str, str, str], kind: str | None = None) -> SkillRecord | None:
        """The newest skill at ``key`` found by an indexed SQL query alone (no in-memory index)."""
        p = {"a": key[0], "o": key[1], "g": key[2], "p": key[3]}
        stmt = self._Q_LEAF
        if kind is not None:
            p["k"] = kind
            stmt = self._Q_LEAF_KIND
        with self.engine.connect() as conn:
            sid = conn.execute(stmt, p).scalar_one_or_none()
            return None if sid is None else self._load_skill(conn, sid)

    def skill_index_rows(self, after: int = 0) -> list[tuple[int, str, str, str, str, str]]:
        """``(id, kind, action, object, grasp, phase)`` of every leaf skill with id > ``after``."""
        with self.engine.connect() as conn:
            return [tuple(r) for r in conn.execute(  # type: ignore[misc]
                select(SkillRow.id, SkillRow.kind, SkillRow.action, SkillRow.object,
                       SkillRow.grasp, SkillRow.phase)
                .where(SkillRow.name.is_(None), SkillRow.id > after).order_by(SkillRow.id)
            )]

    def named_skill_id(self, name: str) -> int | None:
        """Id of the skill stored under ``name``, if any."""
        with self.session() as s:
            return s.execute(select(SkillRow.id).where(SkillRow.name == name)).scalar_one_or_none()

    def named_skills(self) -> list[tuple[str, str, int]]:
        """``(name, kind, id)`` of every named skill, sorted by name."""
        with self.session() as s:
            return [tuple(r) for r in s.execute(  # type: ignore[misc]
                select(SkillRow.name, SkillRow.kind, SkillRow.id)
                .where(SkillRow.name.is_not(None)).order_by(SkillRow.name)
            )]

    # ------------------------------------------------------------ inspection
    def stats(self) -> dict[str, Any]:
        """Counts: demonstrations, samples, skills per kind, leaves, named models."""
        with self.session() as s:
            n_demos, n_samples = s.execute(
                select(func.count(DemonstrationRow.id), func.coalesce(func.sum(DemonstrationRow.n_samples), 0))
            ).one()
            by_kind = dict(s.execute(
                select(SkillRow.kind, func.count(SkillRow.id)).group_by(SkillRow.kind)
            ).all())
            leaves = s.execute(
                select(func.count()).select_from(
                    select(SkillRow.action, SkillRow.object, SkillRow.grasp, SkillRow.phase)
                    .where(SkillRow.name.is_(None)).distinct().subquery()
                )
            ).scalar_one()
            named = s.execute(select(func.count(SkillRow.id)).where(SkillRow.name.is_not(None))).scalar_one()
            version = s.execute(select(SchemaInfo.version)).scalar_one()
        return {
            "url": self.safe_url, "backend": self.dialect, "schema_version": int(version),
            "demonstrations": int(n_demos), "samples": int(n_samples),
            "skills": int(sum(by_kind.values())), "skills_by_kind": {k: int(v) for k, v in sorted(by_kind.items())},
            "leaves": int(leaves), "named": int(named),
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
        """Consistency problems of the stored rows (empty when sound).

        Every demonstration has ``t`` and ``x`` arrays that decode with the
        stored sample count; no orphan rows; every skill has a key or a name.
        """
        problems: list[str] = []
        with self.session() as s:
            names = s.execute(select(DemoArrayRow.demo_id, DemoArrayRow.name)).all()
            have: dict[int, set[str]] = {}
            for d, n in names:
                have.setdefault(d, set()).add(n)
            for demo_id, n_samples in s.execute(
                select(DemonstrationRow.id, DemonstrationRow.n_samples)
            ):
                missing = {"t", "x"} - have.get(demo_id, set())
                if missing:
                    problems.append(f"demonstration {demo_id} lacks arrays {sorted(missing)}")
                    continue
                t = s.execute(select(DemoArrayRow.data).where(
                    DemoArrayRow.demo_id == demo_id, DemoArrayRow.name == "t")).scalar_one()
                try:
                    if from_npy(t).shape != (n_samples,):
                        problems.append(f"demonstration {demo_id}: t does not have {n_samples} samples")
                except MemoryDBError as exc:
                    problems.append(f"demonstration {demo_id}: {exc}")
            demo_ids = set(s.execute(select(DemonstrationRow.id)).scalars())
            orphan = set(have) - demo_ids
            if orphan:
                problems.append(f"arrays of missing demonstrations {sorted(orphan)[:5]}")
            skill_ids = set(s.execute(select(SkillRow.id)).scalars())
            for table, col in ((SkillArrayRow, SkillArrayRow.skill_id),
                               (SkillGroupRow, SkillGroupRow.skill_id),
                               (SkillSourceRow, SkillSourceRow.skill_id)):
                bad = set(s.execute(select(col)).scalars()) - skill_ids
                if bad:
                    problems.append(f"{table.__tablename__} rows of missing skills {sorted(bad)[:5]}")
            bad_src = set(s.execute(select(SkillSourceRow.demo_id)).scalars()) - demo_ids
            if bad_src:
                problems.append(f"skill_sources name missing demonstrations {sorted(bad_src)[:5]}")
        return problems


def _freeze(v: Any) -> Any:
    if isinstance(v, dict):
        return tuple(sorted((k, _freeze(x)) for k, x in v.items()))
    if isinstance(v, list):
        return tuple(_freeze(x) for x in v)
    if isinstance(v, memoryview):
        return bytes(v)
    return v
