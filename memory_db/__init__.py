"""memory_db: the SQL persistence layer of the skill memory.

SQLAlchemy 2.x tables for demonstrations, their sample arrays, fitted skill
records (JSON parameters + ``.npy`` arrays with their SHA-256), regime
groups, the outcome record (one row per attempt at a cell) and the schema
version; Alembic migrations applied when a memory is
created or opened for writing.  It stores arrays and JSON and knows nothing
of model classes (:mod:`cogskills.memory` converts).

SQLite (``sqlite:///./cogskills.db`` by default, WAL, busy timeout, foreign
keys) and PostgreSQL (``postgresql+psycopg://...``) are both supported.
"""

from __future__ import annotations

from ._check import CheckReport, CheckTarget, check_sqlite_file
from ._database import (
    DEFAULT_URL,
    Database,
    DatabaseURL,
    DemoRecord,
    DemoSummary,
    GroupRecord,
    SkillRecord,
    describe_url,
    resolve_url,
)
from ._errors import (
    CorruptRecordError,
    DamagedDatabaseError,
    DatabaseFaultError,
    ForeignDatabaseError,
    MemoryDBError,
    SchemaTooNewError,
)
from ._npy import blob_sha256, from_npy, npy_header, to_npy
from ._rows import SALVAGE
from ._schema import SCHEMA_VERSION

__all__ = [
    "CheckReport",
    "CheckTarget",
    "CorruptRecordError",
    "DEFAULT_URL",
    "DamagedDatabaseError",
    "Database",
    "DatabaseURL",
    "DatabaseFaultError",
    "DemoRecord",
    "DemoSummary",
    "ForeignDatabaseError",
    "GroupRecord",
    "MemoryDBError",
    "SALVAGE",
    "SCHEMA_VERSION",
    "SchemaTooNewError",
    "SkillRecord",
    "blob_sha256",
    "check_sqlite_file",
    "describe_url",
    "from_npy",
    "npy_header",
    "resolve_url",
    "to_npy",
]
