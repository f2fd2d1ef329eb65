"""memory_db: the SQL persistence layer of the skill memory.

SQLAlchemy 2.x tables for demonstrations, their sample arrays, fitted skill
records (JSON parameters + ``.npy`` arrays), regime groups and the schema
version; Alembic migrations applied on open.  It stores arrays and JSON and
knows nothing of model classes (:mod:`cogskills.memory` converts).

SQLite (``sqlite:///./cogskills.db`` by default, WAL, busy timeout, foreign
keys) and PostgreSQL (``postgresql+psycopg://...``) are both supported.
"""
from __future__ import annotations

from ._database import DEFAULT_URL, Database, DemoRecord, GroupRecord, SkillRecord, resolve_url
from ._errors import CorruptRecordError, MemoryDBError, SchemaTooNewError
from ._npy import from_npy, to_npy
from ._schema import SCHEMA_VERSION

__all__ = [
    "CorruptRecordError",
    "DEFAULT_URL",
    "Database",
    "DemoRecord",
    "GroupRecord",
    "MemoryDBError",
    "SCHEMA_VERSION",
    "SchemaTooNewError",
    "SkillRecord",
    "from_npy",
    "resolve_url",
    "to_npy",
]
