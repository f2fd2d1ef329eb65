"""cogskills.memory: the skill memory.

A B-tree index (:class:`sortedcontainers.SortedDict` over the leaf key
``(action, object, grasp, phase)``, Santos et al. §IV-A) kept in step with
the SQL records of :mod:`memory_db`; exact lookup, fallback to the leaves
sharing 3 of 4 states, prefix and regime queries, idempotent registration of
demonstrations, the outcome record (the robot's own verdict per attempt,
counted per grasp of an (action, object)), read-only opening, integrity
checks and online backups.
"""

from __future__ import annotations

from memory_db import CheckReport, DemoSummary

from ._errors import (
    CorruptRecordError,
    DamagedDatabaseError,
    DatabaseFaultError,
    ForeignDatabaseError,
    MemoryDatabaseError,
    SchemaTooNewError,
)
from ._index import FALLBACK_ORDER, FIELDS, SkillIndex, fallback_rank
from ._memory import (
    SCHEMA_VERSION,
    QueryResult,
    RegimeGroup,
    RegimeResult,
    RegisterResult,
    SkillEntry,
    SkillMemory,
    SkillNotFound,
)

__all__ = [
    "CheckReport",
    "CorruptRecordError",
    "DamagedDatabaseError",
    "DatabaseFaultError",
    "DemoSummary",
    "FALLBACK_ORDER",
    "FIELDS",
    "ForeignDatabaseError",
    "MemoryDatabaseError",
    "QueryResult",
    "RegimeGroup",
    "RegimeResult",
    "RegisterResult",
    "SCHEMA_VERSION",
    "SchemaTooNewError",
    "SkillEntry",
    "SkillIndex",
    "SkillMemory",
    "SkillNotFound",
    "fallback_rank",
]
