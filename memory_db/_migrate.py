"""The layout on open: create a new memory, migrate an older one, refuse a newer one.

Opening checks, in a read transaction, that the database is a memory of
the current layout; only when it must be created or migrated does it take
the write lock (SQLite ``BEGIN IMMEDIATE``, PostgreSQL an advisory lock)
and apply the Alembic migrations of ``memory_db/migrations``, so
concurrent openers migrate once.
"""

from __future__ import annotations

import functools
import logging
from pathlib import Path
from typing import Any

import sqlalchemy as sa
from sqlalchemy import func, select
from sqlalchemy.engine import Connection

from ._errors import MemoryDBError, SchemaTooNewError
from ._ownership import ownership, raise_empty
from ._records import check_version
from ._schema import SchemaInfo
from ._store import Store

__all__ = ["open_schema", "schema_version"]

log = logging.getLogger(__name__)

_MIGRATION_LOCK_KEY = 0x636F6773  # "cogs", the PostgreSQL advisory lock of migrations
_MIGRATIONS = Path(__file__).resolve().parent / "migrations"


@functools.lru_cache(maxsize=1)
def _revisions() -> tuple[str, frozenset[str]]:
    """The head revision of the shipped migrations and every revision they know."""
    from alembic.config import Config
    from alembic.script import ScriptDirectory

    cfg = Config()
    cfg.set_main_option("script_location", str(_MIGRATIONS))
    script = ScriptDirectory.from_config(cfg)
    return str(script.get_current_head()), frozenset(r.revision for r in script.walk_revisions())


def _alembic_config(conn: Connection) -> Any:
    from alembic.config import Config

    cfg = Config()
    cfg.set_main_option("script_location", str(_MIGRATIONS))
    cfg.attributes["connection"] = conn
    return cfg


def _inspect(safe: str, conn: Connection) -> tuple[str, set[str], Any]:
    """``(state, alembic heads, stored version rows)`` of the database behind ``conn``."""
    from alembic.runtime.migration import MigrationContext

    state = ownership(safe, set(sa.inspect(conn).get_table_names()))
    if state == "new":
        return state, set(), None
    heads = set(MigrationContext.configure(conn).get_current_heads())
    version = conn.execute(select(sa.cast(SchemaInfo.version, sa.Text))).scalars().all()
    return state, heads, version


def open_schema(store: Store, create: bool) -> None:
    """Check the layout of the database, creating or migrating it when it must (see the module docstring).

    Raises
    ------
    ForeignDatabaseError
        The database holds another application's tables.
    SchemaTooNewError
        A newer cogskills wrote it.
    MemoryDBError
        It holds no memory and ``create`` is False (or it is read-only), or
        it must be migrated but is opened read-only.
    """
    from alembic import command

    head, known = _revisions()
    safe = store.safe_url

    def newer_check(heads: set[str]) -> None:
        newer = sorted(h for h in heads if h not in known)
        if newer:
            raise SchemaTooNewError(
                f"database {safe} has schema revision {newer[0]}, newer than "
                f"this cogskills understands (up to {head}); upgrade cogskills to open it"
            )

    with store.faults("open database"):
        with store.engine.connect() as conn:
            with conn.begin():
                state, heads, version = _inspect(safe, conn)
        if state == "new" and (store.readonly or not create):
            raise_empty(safe)
        if state == "ours":
            newer_check(heads)
            if heads == {head}:
                check_version(version, safe)
                return
            if store.readonly:
                raise MemoryDBError(
                    f"database {safe} has the older layout {sorted(heads) or ['none']} "
                    f"(this cogskills reads {head}); upgrade it once with "
                    f"`cogskills memory migrate` (or any command that stores)"
                )
        with store.write_engine.connect() as conn:
            with conn.begin():
                if store.dialect == "postgresql":
                    conn.execute(select(func.pg_advisory_xact_lock(_MIGRATION_LOCK_KEY)))
                state, heads, version = _inspect(safe, conn)  # again, under the lock
                if state == "new" and not create:
                    raise_empty(safe)
                newer_check(heads)
                if heads != {head}:
                    if state == "ours":
                        store.require_sound(conn, "migrate")
                    log.info("migrating %s from %s to %s", safe, sorted(heads), head)
                    command.upgrade(_alembic_config(conn), "head")
                    version = conn.execute(select(sa.cast(SchemaInfo.version, sa.Text))).scalars().all()
                check_version(version, safe)


def schema_version(store: Store) -> int:
    """The layout version stored in the database."""
    with store.session() as s:
        version = s.execute(select(sa.cast(SchemaInfo.version, sa.Text))).scalars().all()
    check_version(version, store.safe_url)
    return int(version[0])
