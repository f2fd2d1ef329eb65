"""``memory check``: every page, row, array and hash of a memory, read-only, in bounded time.

In order, on one read transaction (one snapshot):

* SQLite: ``PRAGMA integrity_check`` first (it follows every page once and
  stops after 50 problems); when it finds damaged pages no row is read,
  since rows read from damaged pages cannot be trusted, and the report says
  how to restore or salvage the file.  PostgreSQL: ``amcheck``'s
  ``bt_index_check`` on every B-tree index of the memory and
  ``verify_heapam`` on its tables when the extension is installed (otherwise
  a note says so);
* every row's columns decode and have their types; no orphan rows; every
  stored JSON value is finite;
* every outcome row has its three labels as text and its verdict as a
  boolean;
* every array's bytes match their stored SHA-256 and their ``.npy`` header
  matches their length; every demonstration has ``t`` of its sample count and
  ``x`` of its DoFs.

Every table is read by one scan in the database's own id order, never by
restarting from the last id seen; a scan stops, with a problem naming the
table, at the first id that does not increase or after more rows than the
table counted at the start, so a damaged table can never be read twice.
Problems are collected, not raised, and name the table and row.
"""

from __future__ import annotations

import sqlite3
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import sqlalchemy as sa
from sqlalchemy import func, select
from sqlalchemy.engine import Connection, Engine

from ._errors import CorruptRecordError, MemoryDBError
from ._npy import blob_sha256, npy_header
from ._outcomes import is_label
from ._records import DEMO_COLS, SKILL_COLS, check_version, demo_fields, skill_record
from ._rows import ADVICE, SALVAGE, as_list, json_value, reason, text_of
from ._schema import (
    MEMORY_TABLES,
    DemoArrayRow,
    DemonstrationRow,
    OutcomeRow,
    SchemaInfo,
    SkillArrayRow,
    SkillGroupRow,
    SkillRow,
    SkillSourceRow,
)
from ._sqlite import NOT_SQLITE, header_problem, integrity_problems, ro_uri

__all__ = ["CheckReport", "CheckTarget", "check_sqlite_file", "run_checks"]


class CheckTarget(Protocol):
    """What the checks read of a database: its engine, back-end and URL (password hidden)."""

    @property
    def engine(self) -> Engine: ...

    @property
    def dialect(self) -> str: ...

    @property
    def safe_url(self) -> str: ...


@dataclass
class CheckReport:
    """What :meth:`Database.check_report` found.

    Attributes
    ----------
    problems : list of str
        Each problem found, naming the table and row; empty when sound.
    notes : list of str
        What was and was not checked (e.g. PostgreSQL without ``amcheck``).
    counts : dict of str to int
        Rows and arrays verified, per kind.
    damaged : bool
        The file itself is damaged (SQLite found damaged pages, or it is no
        SQLite file): no row was read.
    fix : str or None
        What to do about the file as a whole (restore or salvage it); None
        when each problem says its own fix.
    """

    problems: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    counts: dict[str, int] = field(default_factory=dict)
    damaged: bool = False
    fix: str | None = None

    @property
    def ok(self) -> bool:
        """True when no problem was found."""
        return not self.problems

    def to_json(self) -> dict[str, Any]:
        """The report as JSON-able data."""
        return {
            "ok": self.ok,
            "damaged": self.damaged,
            "fix": self.fix,
            "problems": list(self.problems),
            "notes": list(self.notes),
            "counts": dict(self.counts),
        }


class _Stop(Exception):
    """A driver fault ended the check; the problem is already in the report."""


def _advice(why: str) -> str:
    if why in ("damaged", "database"):
        return "the database is damaged; " + SALVAGE
    return ADVICE[why]


@contextmanager
def _problems(rep: CheckReport, url: str, doing: str) -> Iterator[None]:
    """Record a bad row as a problem; record a driver fault as one and stop the check."""
    try:
        yield
    except MemoryDBError as exc:
        rep.problems.append(str(exc))
    except (sa.exc.DBAPIError, sqlite3.Error, UnicodeDecodeError) as exc:
        why, text = reason(exc)
        rep.problems.append(f"cannot {doing} {url} ({text}); {_advice(why)}")
        if why == "damaged":
            rep.damaged, rep.fix = True, SALVAGE
        raise _Stop from None


def run_checks(db: CheckTarget, batch: int = 200) -> CheckReport:
    """Every check, in order: pages, demonstrations, skills, outcomes (see the module docstring).

    Parameters
    ----------
    db : CheckTarget
        The open database: the store a :class:`~memory_db.Database` is
        composed over (any object with its engine, back-end and safe URL).
    batch : int
        Rows fetched from the driver at a time.
    """
    rep = CheckReport()
    url = db.safe_url
    try:
        with db.engine.connect() as conn:
            if db.dialect == "postgresql":
                conn = conn.execution_options(isolation_level="REPEATABLE READ")
            with conn.begin():
                with _problems(rep, url, "check the pages of"):
                    _check_pages(db.dialect, conn, rep, url)
                if rep.damaged:
                    rep.fix = SALVAGE
                    rep.notes.append(
                        "rows not read: SQLite found damaged pages, so rows read from them cannot be trusted"
                    )
                    return rep
                with _problems(rep, url, "check the demonstrations of"):
                    _check_demos(conn, rep, batch)
                with _problems(rep, url, "check the skills of"):
                    _check_skills(conn, rep, batch)
                with _problems(rep, url, "check the outcomes of"):
                    _check_outcomes(conn, rep, batch)
    except _Stop:
        rep.notes.append("the check stopped at the first fault of the database; the rest was not read")
    except (sa.exc.DBAPIError, sqlite3.Error, UnicodeDecodeError) as exc:
        why, text = reason(exc)
        rep.problems.append(f"cannot check {url} ({text}); {_advice(why)}")
        if why == "damaged":
            rep.damaged, rep.fix = True, SALVAGE
    return rep


def check_sqlite_file(path: str | Path, url: str | None = None) -> CheckReport:
    """SQLite's page check of a file that cannot be opened as a memory, read-only.

    For a file whose tables cannot even be listed: its header, then
    ``PRAGMA integrity_check`` through a read-only connection.  No row is
    read; nothing is written.
    """
    path = Path(path)
    url = url or f"sqlite:///{path}"
    rep = CheckReport()
    rep.notes.append("SQLite integrity_check of every page and index")
    problem = header_problem(path)
    if problem is not None:
        rep.problems.append(f"{url}: {problem}")
        if problem.startswith(NOT_SQLITE):
            rep.damaged, rep.fix = True, "pass the path of a memory (a new file name creates one)"
            rep.notes.append("rows not read: the file is no SQLite database")
            return rep
    for immutable in (False, True):
        try:
            con = sqlite3.connect(ro_uri(path, immutable=immutable), uri=True)
        except sqlite3.Error as exc:
            if not immutable:
                continue
            rep.problems.append(f"cannot open {url} ({reason(exc)[1]}); {_advice(reason(exc)[0])}")
            break
        try:
            rep.problems += [f"SQLite integrity check: {r}" for r in integrity_problems(con)]
        except (sqlite3.Error, UnicodeDecodeError) as exc:
            if not immutable and reason(exc)[0] in ("read-only", "cantopen"):
                continue
            rep.problems.append(f"cannot check {url} ({reason(exc)[1]}); {_advice(reason(exc)[0])}")
        finally:
            con.close()
        break
    rep.damaged = bool(rep.problems)
    rep.fix = SALVAGE if rep.damaged else None
    rep.notes.append("rows not read: the file cannot be opened as a memory")
    return rep


def _check_pages(dialect: str, conn: Connection, rep: CheckReport, url: str) -> None:
    if dialect == "sqlite":
        rep.notes.append("SQLite integrity_check of every page and index")
        rows = integrity_problems(conn)
        if rows:
            rep.damaged = True
            path = conn.engine.url.database
            problem = header_problem(Path(path)) if path else None
            if problem is not None:
                rep.problems.append(f"{url}: {problem}")
            rep.problems += [f"SQLite integrity check: {r}" for r in rows]
            return
        rep.counts["pages"] = int(conn.exec_driver_sql("PRAGMA page_count").scalar() or 0)
    elif dialect == "postgresql":
        _pg_pages(conn, rep)
    version = conn.execute(select(sa.cast(SchemaInfo.version, sa.Text))).scalars().all()
    try:
        check_version(version, url)
    except MemoryDBError as exc:
        rep.problems.append(str(exc))


def _pg_pages(conn: Connection, rep: CheckReport) -> None:
    have = conn.execute(sa.text("SELECT extversion FROM pg_extension WHERE extname = 'amcheck'")).scalar_one_or_none()
    if have is None:
        rep.notes.append(
            "PostgreSQL amcheck extension not installed: index and heap pages not verified "
            "(a superuser can run CREATE EXTENSION amcheck); rows and hashes were checked"
        )
        return
    tables = sorted(t for t in sa.inspect(conn).get_table_names() if t in MEMORY_TABLES)
    indexes = (
        conn.execute(
            sa.text(
                "SELECT c.relname FROM pg_index i JOIN pg_class c ON c.oid = i.indexrelid "
                "JOIN pg_class t ON t.oid = i.indrelid JOIN pg_am a ON a.oid = c.relam "
                "JOIN pg_namespace n ON n.oid = t.relnamespace "
                "WHERE a.amname = 'btree' AND n.nspname = current_schema() "
                "AND t.relname = ANY(:tables) ORDER BY c.relname"
            ),
            {"tables": tables},
        )
        .scalars()
        .all()
    )
    for idx in indexes:
        try:
            with conn.begin_nested():
                conn.execute(sa.text("SELECT bt_index_check(CAST(:idx AS regclass), true)"), {"idx": idx})
        except sa.exc.DBAPIError as exc:
            rep.problems.append(f"PostgreSQL amcheck: index {idx}: {reason(exc)[1]}")
    heap = conn.execute(sa.text("SELECT 1 FROM pg_proc WHERE proname = 'verify_heapam'")).first() is not None
    for table in tables if heap else ():
        bad: Sequence[Any]
        try:
            with conn.begin_nested():
                bad = conn.execute(
                    sa.text("SELECT blkno, offnum, msg FROM verify_heapam(CAST(:t AS regclass))"), {"t": table}
                ).all()
        except sa.exc.DBAPIError as exc:
            bad = [(None, None, reason(exc)[1])]
        rep.problems += [f"PostgreSQL amcheck: table {table} block {b} item {o}: {m}" for b, o, m in bad]
    rep.counts["indexes"] = len(indexes)
    rep.notes.append(
        f"PostgreSQL amcheck {have}: {len(indexes)} B-tree indexes"
        + (f" and {len(tables)} tables" if heap else "")
        + " verified"
    )


class _Scan:
    """One read of a table in id order, stopping at the first id that does not increase.

    Also stops after more rows than ``bound`` (the table's row count, read
    once at the start of the transaction).  ``complete`` is False when it
    stopped early, so checks across tables are not made on a partial read.
    """

    def __init__(self, conn: Connection, rep: CheckReport, table: str, stmt: Any, bound: int, batch: int) -> None:
        self._conn, self._rep, self._table, self._stmt = conn, rep, table, stmt
        self._bound, self._batch = bound, batch
        self.complete = True

    def __iter__(self) -> Iterator[Any]:
        result = self._conn.execution_options(yield_per=self._batch).execute(self._stmt)
        try:
            prev: int | None = None
            n = 0
            for r in result:
                rid = r.id
                if isinstance(rid, bool) or not isinstance(rid, int) or (prev is not None and rid <= prev):
                    self._stop(
                        f"the {self._table} table returned row id {rid!r:.40} after row id {prev}: its "
                        f"B-tree is out of order (damaged); the scan stopped there"
                    )
                    return
                n += 1
                if n > self._bound:
                    self._stop(
                        f"the {self._table} table returned more rows than the {self._bound} it counts: "
                        f"it is damaged; the scan stopped there"
                    )
                    return
                prev = rid
                yield r
        finally:
            result.close()

    def _stop(self, problem: str) -> None:
        self.complete = False
        self._rep.problems.append(f"{problem}; {SALVAGE}")


def _count(conn: Connection, table: Any) -> int:
    return int(conn.execute(select(func.count()).select_from(table)).scalar_one())


def _check_demos(conn: Connection, rep: CheckReport, batch: int) -> None:
    shape: dict[int, tuple[int, int] | None] = {}
    scan = _Scan(
        conn,
        rep,
        "demonstrations",
        select(*DEMO_COLS).order_by(DemonstrationRow.id),
        _count(conn, DemonstrationRow),
        batch,
    )
    for r in scan:
        try:
            f = demo_fields(r)
            shape[int(r.id)] = (f["n_samples"], len(f["dof_names"]))
        except MemoryDBError as exc:
            rep.problems.append(str(exc))
            shape[int(r.id)] = None
    rep.counts["demonstrations"] = len(shape)
    names: dict[int, set[str]] = {}
    arrays = _Arrays(conn, rep, batch, DemoArrayRow, DemoArrayRow.demo_id, "demonstration", names, shape)
    rep.counts["demo_arrays"] = arrays.run()
    if not (scan.complete and arrays.complete):
        return
    for demo_id, sh in shape.items():
        missing = {"t", "x"} - names.get(demo_id, set())
        if missing and sh is not None:
            rep.problems.append(f"demonstration {demo_id} lacks arrays {sorted(missing)}")
    orphan = sorted(set(names) - set(shape))
    if orphan:
        rep.problems.append(f"demo_arrays rows of missing demonstrations {orphan[:5]}")


class _Arrays:
    """The scan of one array table: each blob against its SHA-256, its header and its owner's shape."""

    def __init__(
        self,
        conn: Connection,
        rep: CheckReport,
        batch: int,
        table: Any,
        owner_col: Any,
        owner: str,
        names: dict[int, set[str]],
        shape: dict[int, tuple[int, int] | None] | None,
    ) -> None:
        self._rep, self._table, self._owner, self._names, self._shape = rep, table, owner, names, shape
        stmt = select(table.id, owner_col.label("owner"), table.name, table.data, table.sha256).order_by(table.id)
        self._scan = _Scan(conn, rep, table.__tablename__, stmt, _count(conn, table), batch)

    @property
    def complete(self) -> bool:
        """True when every row of the table was read."""
        return self._scan.complete

    def run(self) -> int:
        """Check every row; the number read."""
        n = 0
        for r in self._scan:
            n += 1
            try:
                self._one(r)
            except MemoryDBError as exc:
                self._rep.problems.append(str(exc))
        return n

    def _one(self, r: Any) -> None:
        owner, rep = self._owner, self._rep
        name = r.name if isinstance(r.name, str) else repr(r.name)
        self._names.setdefault(r.owner, set()).add(name)
        what = f"array {name!r} of {owner} {r.owner}"
        where = f"{self._table.__tablename__} row {r.id}"
        data = r.data
        if not isinstance(data, (bytes, memoryview, bytearray)):
            raise CorruptRecordError(f"stored {what} is corrupted ({where} holds no bytes)")
        blob = bytes(data)
        if not isinstance(r.sha256, str) or blob_sha256(blob) != r.sha256:
            raise CorruptRecordError(
                f"stored {what} is corrupted (its bytes do not match the SHA-256 stored with them, {where})"
            )
        _dtype, shp, _f, _o = npy_header(blob, what=f"{what} ({where})")
        sh = None if self._shape is None else self._shape.get(r.owner)
        if sh is not None:
            ns, nd = sh
            if name == "t" and shp != (ns,):
                rep.problems.append(f"{owner} {r.owner}: t has shape {shp}, not ({ns},) ({where})")
            if name == "x" and shp != (ns, nd):
                rep.problems.append(f"{owner} {r.owner}: x has shape {shp}, not ({ns}, {nd}) ({where})")


def _check_skills(conn: Connection, rep: CheckReport, batch: int) -> None:
    skill_ids: set[int] = set()
    scan = _Scan(conn, rep, "skills", select(*SKILL_COLS).order_by(SkillRow.id), _count(conn, SkillRow), batch)
    for r in scan:
        skill_ids.add(r.id)
        try:
            skill_record([_NoArrays(r)], [])
        except MemoryDBError as exc:
            rep.problems.append(str(exc))
    rep.counts["skills"] = len(skill_ids)
    names: dict[int, set[str]] = {}
    arrays = _Arrays(conn, rep, batch, SkillArrayRow, SkillArrayRow.skill_id, "skill", names, None)
    rep.counts["skill_arrays"] = arrays.run()
    group_scan = _Scan(
        conn,
        rep,
        "skill_groups",
        select(
            SkillGroupRow.id, SkillGroupRow.skill_id, text_of(SkillGroupRow.regime), text_of(SkillGroupRow.demo_ids)
        ).order_by(SkillGroupRow.id),
        _count(conn, SkillGroupRow),
        batch,
    )
    groups: list[Sequence[Any]] = []
    for gid, sid, reg, ids in group_scan:
        groups.append((gid, sid))
        gw = f"skill_groups row {gid}, column"
        try:
            as_list(json_value(reg, f"{gw} regime"), f"{gw} regime", "number")
            as_list(json_value(ids, f"{gw} demo_ids"), f"{gw} demo_ids", "int")
        except MemoryDBError as exc:
            rep.problems.append(str(exc))
    rep.counts["skill_groups"] = len(groups)
    n_sources = _count(conn, SkillSourceRow)
    sources = conn.execute(select(SkillSourceRow.skill_id, SkillSourceRow.demo_id).limit(n_sources)).all()
    demo_ids = set(conn.execute(select(DemonstrationRow.id).limit(_count(conn, DemonstrationRow))).scalars())
    if not (scan.complete and arrays.complete and group_scan.complete):
        return
    for tname, owners in (
        ("skill_arrays", set(names)),
        ("skill_groups", {g[1] for g in groups}),
        ("skill_sources", {s_[0] for s_ in sources}),
    ):
        bad = sorted(owners - skill_ids)
        if bad:
            rep.problems.append(f"{tname} rows of missing skills {bad[:5]}")
    bad_src = sorted({s_[1] for s_ in sources} - demo_ids)
    if bad_src:
        rep.problems.append(f"skill_sources name missing demonstrations {bad_src[:5]}")


def _check_outcomes(conn: Connection, rep: CheckReport, batch: int) -> None:
    """Every outcome row: three labels of text, a boolean verdict, reason and source as text."""
    raw = [sa.type_coerce(OutcomeRow.success, sa.types.NullType()).label("success")]
    cols = [OutcomeRow.id, OutcomeRow.action, OutcomeRow.object, OutcomeRow.grasp, *raw]
    stmt = select(*cols, OutcomeRow.reason, OutcomeRow.source).order_by(OutcomeRow.id)
    n = 0
    for r in _Scan(conn, rep, "skill_outcomes", stmt, _count(conn, OutcomeRow), batch):
        n += 1
        where = f"skill_outcomes row {r.id}, column"
        for name in ("action", "object", "grasp"):
            value = getattr(r, name)
            if not is_label(value):
                rep.problems.append(f"{where} {name} holds {value!r:.60}, not a label; delete the row")
        if r.success not in (0, 1) or not isinstance(r.success, int):  # bool is an int
            rep.problems.append(f"{where} success holds {r.success!r:.60}, not a boolean; delete the row")
        for name in ("reason", "source"):
            if not isinstance(getattr(r, name), str):
                rep.problems.append(f"{where} {name} holds {getattr(r, name)!r:.60}, not text; delete the row")
    rep.counts["skill_outcomes"] = n


class _NoArrays:
    """A skills row seen by :func:`skill_record` without its arrays."""

    def __init__(self, row: Any) -> None:
        self._row = row
        self.array_id = None

    def __getattr__(self, name: str) -> Any:
        return getattr(self._row, name)
