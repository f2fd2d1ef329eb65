"""The :class:`SkillMemory` facade: demonstrations and skills over :mod:`memory_db`.

Models go in as :class:`cogskills.ModelData` (``model.to_data()``) and come
back through :func:`cogskills.model_from_data`; this module imports no skill
class.  The SQL rows are the truth; the in-memory :class:`SkillIndex`
(a B-tree over ``(action, object, grasp, phase)``) is rebuilt from them on
open and updated after every committed :meth:`SkillMemory.store`.

Everything read back is checked: arrays against their stored SHA-256 and
``.npy`` header, JSON columns for their types; a row that fails raises
:class:`~cogskills.memory.CorruptRecordError` naming the table and row, and
database faults raise :class:`~cogskills.memory.DatabaseFaultError`, both
:class:`~cogskills.ValidationError` subclasses.
"""

# Over 600 lines: the one public facade of the memory, each method a documented
# thin wrapper; the work is done in the private modules it calls.
from __future__ import annotations

import logging
import os
from collections.abc import Iterable, Iterator, Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

import memory_db
from memory_db import CheckReport, Database, DemoSummary, SkillRecord

from ..data import Context, Demonstration
from ..validation import ValidationError, check_array
from ._check import check_memory, index_problems
from ._convert import (
    VOCABS,
    as_context,
    demo_record,
    group_records,
    hash_mismatch,
    json_mapping,
    model_record,
    outcome_fields,
    rebuild_demo,
    rebuild_model,
)
from ._errors import CorruptRecordError, db_errors
from ._index import Key, SkillIndex
from ._results import QueryResult, RegimeGroup, RegimeResult, RegisterResult, SkillEntry, SkillNotFound
from ._search import find, select

__all__ = [
    "SkillMemory",
    "SkillNotFound",
    "QueryResult",
    "RegisterResult",
    "RegimeGroup",
    "RegimeResult",
    "SkillEntry",
]

log = logging.getLogger(__name__)


class SkillMemory:
    """The skill memory: registered demonstrations and fitted skills, indexed by context.

    Parameters
    ----------
    url : str, optional
        SQLAlchemy URL of the database; ``$COGSKILLS_DB`` or
        ``sqlite:///./cogskills.db`` by default. A memory of an older layout
        is migrated on open (unless ``readonly``).
    create : bool
        Create a new memory (a missing SQLite file or an empty database); with
        False a missing or empty database raises.
    readonly : bool
        Open for reading only (SQLite ``mode=ro``): nothing is created,
        migrated or written, so a database on read-only media can be queried;
        :meth:`register` and :meth:`store` raise.

    Raises
    ------
    ForeignDatabaseError
        The database is not a cogskills memory (it is left unchanged).
    DatabaseFaultError
        The database cannot be opened (no driver, unreachable server,
        damaged file...).

    Notes
    -----
    Santos et al. (2013, §IV-A): the memory is indexed by
    ``f(a, o, g, p)`` in a B-tree whose leaves hold the generalised
    parameters; an empty cell falls back to the leaves sharing at least 3 of
    the 4 states (ranking rule in :class:`~cogskills.memory.SkillIndex`).  Carrera
    et al. (2015): a parametric DMP keeps one group per regime, weighted
    by the distance of the current regime parameter to each group's.

    The index reflects the skills stored when it was opened plus those
    stored through this object; call :meth:`refresh` to pick up skills that
    other processes stored since.

    Examples
    --------
    Two synthetic box pick-ups registered, a skill of their reach stored at the box's
    leaf; a query for the stone finds it through the fallback:

    >>> import numpy as np
    >>> from cogskills.skills import GMMSkill
    >>> from cogskills.testing import pick_demo
    >>> rng = np.random.default_rng(0)
    >>> memory = SkillMemory("sqlite://")
    >>> reg = memory.register([pick_demo(rng), pick_demo(rng)])
    >>> len(reg.new)
    2
    >>> reach = [d.phase_slice("reach") for d in memory.iter_demonstrations()]
    >>> gmm = GMMSkill(1, inputs=("s",), outputs=("distance",)).fit(reach)
    >>> _ = memory.store(gmm, ("pick-up", "box", "top", "reach"), fitted_from=reg.ids)
    >>> hit = memory.query(("pick-up", "box", "top", "reach"))
    >>> hit.fallback, hit.fitted_from == reg.ids
    (False, True)
    >>> near = memory.query(("pick-up", "stone", "top", "reach"))
    >>> near.fallback, near.differs, tuple(near.key)
    (True, ('object',), ('pick-up', 'box', 'top', 'reach'))
    >>> memory.query(("push", "stone", "top", "approach"))
    Traceback (most recent call last):
    ...
    cogskills.memory._results.SkillNotFound: no skill at ...
    >>> memory.close()
    """

    def __init__(self, url: str | None = None, *, create: bool = True, readonly: bool = False) -> None:
        with db_errors():
            self._db = Database(url, create=create, readonly=readonly)
        self._index = SkillIndex()
        self._bad_rows: dict[int, str] = {}
        try:
            self._rebuild()
        except BaseException:
            self._db.close()
            raise

    # ------------------------------------------------------------ lifecycle
    @property
    def url(self) -> str:
        """The database URL (password hidden)."""
        return self._db.safe_url

    @property
    def readonly(self) -> bool:
        """True when opened read-only."""
        return self._db.readonly

    @property
    def db(self) -> Database:
        """The underlying :class:`memory_db.Database`."""
        return self._db

    def __len__(self) -> int:
        """Number of (leaf, kind) entries in the index."""
        return sum(len(kinds) for _, kinds in self._index.items())

    def close(self) -> None:
        """Close the database connections."""
        self._db.close()

    def __enter__(self) -> SkillMemory:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _rebuild(self) -> None:
        bad: dict[int, str] = {}

        def skip(sid: int, exc: Exception) -> None:
            bad[sid] = str(exc)
            log.warning("skill row %d left out of the index: %s", sid, exc)

        with db_errors():
            self._index.load(self._db.skill_index_rows(on_error=skip))
        self._bad_rows = bad

    def refresh(self) -> int:
        """Re-read the index from SQL, picking up skills other processes stored.

        Reads every leaf row again (ids from concurrent PostgreSQL writers may
        commit out of order, so "rows after the newest id seen" could miss
        one).  Returns the number of (leaf, kind) entries added or changed.
        """
        before = self._index.as_dict()
        self._rebuild()
        after = self._index.as_dict()
        return sum(1 for k, v in after.items() if before.get(k) != v)

    # ------------------------------------------------------ demonstrations
    def register(self, demonstrations: Iterable[Demonstration]) -> RegisterResult:
        """Store demonstrations, all of the batch in one transaction.

        Parameters
        ----------
        demonstrations : iterable of Demonstration
            Validated on construction; labels are checked again here.

        Returns
        -------
        RegisterResult
            Ids per demonstration; a demonstration whose content hash is
            already stored is not stored again (see
            :meth:`cogskills.Demonstration.content_hash`).

        Raises
        ------
        ValidationError
            For anything that is not a valid demonstration; nothing is stored.
        """
        records = [demo_record(i, d) for i, d in enumerate(demonstrations)]
        if not records:
            return RegisterResult((), (), ())
        with db_errors():
            got = self._db.insert_demonstrations(records)
        ids = tuple(i for i, _ in got)
        new = tuple(i for i, is_new in got if is_new)
        dups = tuple(k for k, (_, is_new) in enumerate(got) if not is_new)
        log.info("registered %d demonstrations (%d new)", len(ids), len(new))
        return RegisterResult(ids, new, dups)

    def iter_demonstrations(
        self,
        action: str | None = None,
        object: str | None = None,
        grasp: str | None = None,
        *,
        ids: Sequence[int] | None = None,
    ) -> Iterator[Demonstration]:
        """Stored demonstrations in registration order, optionally filtered by label.

        Each is rebuilt from verified arrays and its content hash recomputed:
        a demonstration whose labels or arrays no longer hash to the content
        hash stored with it (changed outside cogskills) raises
        :class:`~cogskills.memory.CorruptRecordError` naming its row, so
        nothing is ever fitted from it.
        """
        for vocab, value in zip(VOCABS[:3], (action, object, grasp)):
            if value is not None:
                vocab.check(value)
        with db_errors():
            for rec in self._db.iter_demonstrations(action, object, grasp, ids=ids):
                demo = rebuild_demo(rec)
                if demo.content_hash() != rec.content_hash:
                    raise CorruptRecordError(hash_mismatch(rec.id))
                yield demo

    def demonstration_ids(
        self, action: str | None = None, object: str | None = None, grasp: str | None = None
    ) -> list[int]:
        """Ids of the stored demonstrations with these labels."""
        with db_errors():
            return self._db.demonstration_ids(action, object, grasp)

    def list_demonstrations(
        self, action: str | None = None, object: str | None = None, grasp: str | None = None
    ) -> Iterator[DemoSummary]:
        """Stored demonstrations without their arrays (nothing is decoded), in id order.

        Yields :class:`memory_db.DemoSummary` (id, labels, sample count, DoF
        names, source, regime): a listing costs one small row per
        demonstration, whatever the size of its arrays.
        """
        for vocab, value in zip(VOCABS[:3], (action, object, grasp)):
            if value is not None:
                vocab.check(value)
        with db_errors():
            yield from self._db.demonstration_summaries(action, object, grasp)

    # --------------------------------------------------------------- skills
    def store(
        self,
        model: Any,
        key: Context | Sequence[str],
        *,
        fitted_from: Iterable[int] = (),
        metrics: Mapping[str, Any] | None = None,
        groups: Sequence[Any] | None = None,
    ) -> int:
        """Store a fitted model at leaf ``key``; returns its id.

        Parameters
        ----------
        model : object with ``to_data() -> ModelData``
            Any registered model kind (``"gmm"``, ``"dmp"``, ``"pdmp"``...).
        key : Context or 4 labels
            The leaf ``(action, object, grasp, phase)``.
        fitted_from : iterable of int
            Ids (from :meth:`register`) of the demonstrations it was fitted from.
        metrics : mapping, optional
            JSON-able fit metrics.
        groups : sequence, optional
            For a parametric skill: one regime vector ``(P,)`` per group (or
            ``(regime, demo_ids)`` pairs / :class:`RegimeGroup`), in the
            model's group order.  By default taken from a fitted model's
            ``params_`` array ``(J, P)`` (:class:`~cogskills.skills.ParametricDMP`),
            without demonstration ids.

        Notes
        -----
        A newer skill of the same kind at the same leaf supersedes the older
        one in queries; the older row stays in SQL as history.
        """
        ctx = as_context(key, "key")
        if groups is None:
            params = getattr(model, "params_", None)  # a fitted ParametricDMP: (J, P) regimes
            if isinstance(params, np.ndarray) and params.ndim == 2 and params.size:
                groups = list(params)
        rec = model_record(
            model,
            key=tuple(ctx),
            metrics=json_mapping("metrics", metrics),
            fitted_from=[int(i) for i in fitted_from],
            groups=group_records(groups),
        )
        with db_errors():
            sid = self._db.insert_skill(rec)
        self._index.add((ctx.action, ctx.object, ctx.grasp, ctx.phase), rec.kind, sid)
        return sid

    def store_named(
        self, name: str, model: Any, *, metrics: Mapping[str, Any] | None = None, fitted_from: Iterable[int] = ()
    ) -> int:
        """Store a model without a leaf key (the interpretation network, a task's p-DMP).

        Storing under a name already used replaces that model.
        """
        if not isinstance(name, str) or not name.strip() or len(name) > 200:
            raise ValidationError(f"name must be a non-empty string of at most 200 characters, got {name!r}")
        rec = model_record(
            model, name=name, metrics=json_mapping("metrics", metrics), fitted_from=[int(i) for i in fitted_from]
        )
        with db_errors():
            return self._db.insert_skill(rec)

    def load_named(self, name: str) -> Any:
        """The model stored under ``name``."""
        with db_errors():
            sid = self._db.named_skill_id(name)
            known = [] if sid is not None else [n for n, _, _ in self._db.named_skills()]
        if sid is None:
            raise SkillNotFound(
                f"no model named {name!r} is stored; stored names: {', '.join(known) or 'none'}",
                Context("", "", "", ""),
                (),
            )
        return self._load_at(sid)[0]

    def load(self, skill_id: int) -> tuple[Any, SkillRecord]:
        """The model stored as ``skill_id`` and its record.

        Its arrays are verified against their SHA-256 and its rows checked;
        a record that cannot be read raises
        :class:`~cogskills.memory.CorruptRecordError` naming the row, a model
        kind nobody defines a :class:`~cogskills.ValidationError`.
        """
        return self._load_at(int(skill_id))

    def record(self, skill_id: int) -> SkillRecord:
        """The stored record of ``skill_id`` (kind, schema, parameters, arrays, metrics), not rebuilt.

        Its arrays are verified against their SHA-256; the persistence layer's errors
        are translated as by every facade call (a damaged row raises
        :class:`~cogskills.memory.CorruptRecordError` naming it).
        """
        with db_errors():
            return self._db.load_skill(int(skill_id))

    def _load_at(self, sid: int) -> tuple[Any, SkillRecord]:
        with db_errors():
            rec = self._db.load_skill(sid)
        return rebuild_model(rec), rec

    def lookup(self, context: Context | Sequence[str], kind: str | None = None) -> tuple[int, Key, tuple[str, ...]]:
        """Index lookup only: ``(skill_id, key found, differing fields)``.

        Raises :class:`SkillNotFound` when neither the leaf nor a neighbour
        sharing 3 of its 4 states holds a skill (of ``kind``).
        """
        return find(self._index, as_context(context), kind)

    def query(self, context: Context | Sequence[str], kind: str | None = None) -> QueryResult:
        """The skill for ``context``, falling back to a neighbouring leaf.

        Parameters
        ----------
        context : Context or 4 labels
            ``(action, object, grasp, phase)``.
        kind : str, optional
            Only skills of this kind (``"gmm"``, ``"dmp"``, ``"pdmp"``...);
            by default the newest skill at the leaf.

        Returns
        -------
        QueryResult
            ``fallback`` and ``differs`` say whether and where the leaf found
            differs from the one asked for.

        Raises
        ------
        SkillNotFound
            When no leaf sharing at least 3 of the 4 states holds a skill.
        """
        ctx = as_context(context)
        sid, key, differs = self.lookup(ctx, kind)
        model, rec = self._load_at(sid)
        return QueryResult(
            model, Context(*key), ctx, rec.kind, sid, bool(differs), differs, rec.metrics, tuple(rec.fitted_from)
        )

    def query_regime(self, context: Context | Sequence[str], q: ArrayLike, kind: str = "pdmp") -> RegimeResult:
        """The parametric skill for ``context`` and its groups' influences for regime ``q``.

        Parameters
        ----------
        context : Context or 4 labels
        q : array-like, shape (P,)
            The current regime parameter (e.g. the estimated current force, N).
        kind : str
            Model kind of the parametric skill.

        Returns
        -------
        RegimeResult
            ``influences`` is ``model.influences(q)`` (Carrera et al., eq. 10:
            weights from the distance of ``q`` to each group's regime).
        """
        qv = check_array("q", q, ndim=1)
        res = self.query(context, kind)
        influences = getattr(res.model, "influences", None)
        if influences is None:
            raise ValidationError(
                f"the {res.kind!r} skill at {res.key} has no regime groups (no influences(q)); "
                f"query a parametric skill (kind='pdmp')"
            )
        with db_errors():
            rec = self._db.load_skill(res.skill_id)
        groups = tuple(RegimeGroup(np.asarray(g.regime, float), tuple(g.demo_ids)) for g in rec.groups)
        if groups and groups[0].regime.shape != qv.shape:
            raise ValidationError(
                f"Expected q with {groups[0].regime.size} elements (the groups' regime length), got {qv.size}"
            )
        w = np.asarray(influences(qv), dtype=float)
        return RegimeResult(res, groups, w)

    def sql_query(self, context: Context | Sequence[str], kind: str | None = None) -> Any:
        """The exact-leaf model found by a plain indexed SQL lookup (no in-memory index).

        For comparison with :meth:`query` (benchmarks, consistency checks);
        returns None on a miss.
        """
        ctx = as_context(context)
        with db_errors():
            rec = self._db.lookup_skill_sql(tuple(ctx), kind)  # type: ignore[arg-type]
        if rec is None:
            return None
        return rebuild_model(rec)

    def skills(
        self,
        action: str | None = None,
        object: str | None = None,
        grasp: str | None = None,
        phase: str | None = None,
        kind: str | None = None,
    ) -> list[SkillEntry]:
        """Index entries matching the given labels, in key order.

        The leading labels given (e.g. ``action`` alone, or action, object and
        grasp for "every phase of a task") select one contiguous range of the
        B-tree; labels after a gap filter that range.
        """
        return select(self._index, (action, object, grasp, phase), kind)

    def named(self) -> list[tuple[str, str, int]]:
        """``(name, kind, id)`` of the named models."""
        with db_errors():
            return self._db.named_skills()

    # ------------------------------------------------------------- outcomes
    def record_outcome(
        self, action: str, object: str, grasp: str, success: bool, *, reason: str = "", source: str = "run"
    ) -> int:
        """Record one attempt of a skill at the cell ``(action, object, grasp)``; returns its row id.

        Parameters
        ----------
        action, object, grasp : str
            The cell, in the vocabularies of the skill keys
            (:data:`cogskills.ACTIONS`, :data:`cogskills.OBJECTS`, :data:`cogskills.GRASPS`).
        success : bool
            The robot's own verdict on the attempt (what its executor
            concluded), never a simulator's truth.
        reason : str
            The run's outcome reason (e.g. ``"object lost"``).
        source : str
            Where the attempt was made (``"run"``, ``"teleop"``...).

        Returns
        -------
        int
            The id of the stored row.

        Raises
        ------
        ValidationError
            An unknown label (the message names the field), a ``success``
            that is not a bool, or a ``reason``/``source`` that is not text;
            nothing is written.

        Notes
        -----
        One transaction, one indexed insert: O(log N) for N recorded attempts.
        """
        verdict = outcome_fields(action, object, grasp, success, reason, source)
        with db_errors():
            return self._db.insert_outcome(action, object, grasp, verdict, reason=reason, source=source)

    def outcomes(self, action: str, object: str) -> dict[str, tuple[int, int]]:
        """The outcome record of ``(action, object)``: ``{grasp: (successes, failures)}``.

        Parameters
        ----------
        action, object : str
            Labels of the skill keys' vocabularies.

        Returns
        -------
        dict of str to (int, int)
            Per grasp with at least one recorded attempt, its successes and
            failures; ``{}`` when nothing is recorded for the pair.  Santos
            et al. weight each grasp of a cell by its expected success
            ``(s + 1) / (s + f + 2)`` (see
            :meth:`cogskills.tasks.scene.GraspDecider.posterior`).

        Raises
        ------
        ValidationError
            An unknown label; the message names the field.

        Notes
        -----
        One indexed, grouped select: O(log N + k) for k attempts at the pair.
        """
        for vocab, value in zip(VOCABS[:2], (action, object)):
            vocab.check(value)
        with db_errors():
            return self._db.outcome_counts(action, object)

    def outcome_cells(self) -> dict[tuple[str, str, str], tuple[int, int]]:
        """``{(action, object, grasp): (successes, failures)}`` of every cell with a recorded attempt.

        One grouped scan of the outcome table: O(N) for N recorded attempts.
        """
        with db_errors():
            return self._db.outcome_cells()

    def stats(self) -> dict[str, Any]:
        """Counts of demonstrations, samples, skills per kind, leaves, recorded outcomes."""
        with db_errors():
            return self._db.stats()

    def quick_check(self) -> list[str]:
        """Problems found by SQLite's ``PRAGMA quick_check`` (empty when sound or on PostgreSQL)."""
        with db_errors():
            return self._db.quick_check()

    def backup(self, dest: str | os.PathLike[str]) -> dict[str, Any]:
        """Copy the memory to a new SQLite file ``dest`` (SQLite's online backup API).

        See :meth:`memory_db.Database.backup`: the copy is one consistent
        snapshot, write-ahead log included, and ``dest`` is complete or absent.
        PostgreSQL memories are backed up with ``pg_dump``.
        """
        with db_errors():
            return self._db.backup(dest)

    # ---------------------------------------------------------------- check
    def check(self) -> CheckReport:
        """Check the whole memory; nothing is written.

        Adds to :meth:`memory_db.Database.check_report` (pages, rows, every
        array's SHA-256 and header): the index against the SQL rows, every
        demonstration's content hash recomputed from its arrays, and every
        stored skill rebuilt into its model.

        Returns
        -------
        memory_db.CheckReport
            ``ok``, the ``problems`` found (naming table and row), ``notes``
            and ``counts``.
        """
        return check_memory(self._db, self._index, self._bad_rows, self._load_at)

    # ------------------------------------------------------------ invariant
    def _check(self) -> None:
        """Raise :class:`ValidationError` unless the index and the SQL rows agree.

        Checks: the index holds exactly the newest skill id per (leaf, kind)
        of the SQL rows; every key has 4 valid labels; the index's rotations
        agree with its keys; the stored rows are sound
        (:meth:`memory_db.Database.check`).
        """
        with db_errors():
            problems = list(self._db.check())
        problems += self._index_problems()
        if problems:
            raise ValidationError("skill memory is inconsistent: " + "; ".join(problems))

    def _index_problems(self) -> list[str]:
        """Where the in-memory index and the SQL rows disagree (empty when they agree)."""
        return index_problems(self._db, self._index, self._bad_rows)


# keep the persistence layer's version visible beside the facade
SCHEMA_VERSION = memory_db.SCHEMA_VERSION
