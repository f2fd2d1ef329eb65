"""Driver faults as errors that say what happened and what to do.

A fault of the driver or the file system (read-only file, full disk,
damaged pages, a busy lock) becomes a :class:`DatabaseFaultError` (a
:class:`DamagedDatabaseError` for damaged pages) naming the database and
the action that failed, with the advice of :data:`._rows.ADVICE`.
"""

from __future__ import annotations

import logging
import sqlite3
from collections.abc import Iterator
from contextlib import contextmanager

import sqlalchemy as sa
from sqlalchemy.exc import IntegrityError

from ._errors import DamagedDatabaseError, DatabaseFaultError, MemoryDBError
from ._rows import ADVICE, reason

__all__ = ["fault", "faults"]

log = logging.getLogger(__name__)


def fault(safe: str, exc: BaseException, doing: str) -> DatabaseFaultError:
    """The error for the driver fault ``exc`` while trying to ``doing`` the database at ``safe``."""
    why, text = reason(exc)
    cls = DamagedDatabaseError if why == "damaged" else DatabaseFaultError
    return cls(f"cannot {doing} {safe} ({text}); {ADVICE[why]}", why)


@contextmanager
def faults(safe: str, doing: str, *, keep_integrity: bool = False) -> Iterator[None]:
    """Turn driver errors into :class:`DatabaseFaultError` saying what to do.

    Parameters
    ----------
    safe : str
        The URL of the database, password hidden (for the messages).
    doing : str
        What was being done, as in ``"cannot {doing} {safe}"``.
    keep_integrity : bool
        Let an :class:`~sqlalchemy.exc.IntegrityError` through unchanged (a
        caller that retries on it) instead of reporting a conflicting row.
    """
    try:
        yield
    except MemoryDBError:
        raise
    except IntegrityError as exc:
        if keep_integrity:
            raise
        raise MemoryDBError(
            f"cannot {doing} {safe}: a stored row conflicts ({reason(exc)[1]}); run `cogskills memory check`"
        ) from None
    except (sa.exc.DBAPIError, sqlite3.Error, UnicodeDecodeError) as exc:
        log.debug("database fault while trying to %s", doing, exc_info=True)
        raise fault(safe, exc, doing) from None
    except sa.exc.TimeoutError:
        raise DatabaseFaultError(f"cannot {doing} {safe}: no free connection; {ADVICE['busy']}", "busy") from None
