"""Errors of the persistence layer (plain ``ValueError`` subclasses)."""
from __future__ import annotations

__all__ = ["MemoryDBError", "SchemaTooNewError", "CorruptRecordError"]


class MemoryDBError(ValueError):
    """A problem with the database contents or its schema; the message says the fix."""


class SchemaTooNewError(MemoryDBError):
    """The database was written by a newer schema than this code understands."""


class CorruptRecordError(MemoryDBError):
    """A stored record (array or JSON) cannot be read back."""
