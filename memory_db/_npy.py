"""A tiny ``.npy`` (de)serialiser: arrays as bytes without pickle.

memory_db must not import cogskills, so it carries its own pair of
functions.  Reading always uses ``allow_pickle=False``: an object array or a
damaged blob raises :class:`CorruptRecordError`, never executes code.
"""
from __future__ import annotations

import io
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ._errors import CorruptRecordError

__all__ = ["to_npy", "from_npy"]


def to_npy(a: NDArray[Any]) -> bytes:
    """``a`` as ``.npy`` bytes; object arrays are refused with ``TypeError``."""
    arr = np.asarray(a)
    if arr.dtype.hasobject:
        raise TypeError("object arrays cannot be stored; convert to a numeric or str dtype")
    buf = io.BytesIO()
    np.save(buf, arr, allow_pickle=False)
    return buf.getvalue()


def from_npy(blob: bytes, *, what: str = "array") -> NDArray[Any]:
    """Inverse of :func:`to_npy`; a damaged blob raises :class:`CorruptRecordError`."""
    try:
        arr = np.load(io.BytesIO(bytes(blob)), allow_pickle=False)
    except (ValueError, OSError, EOFError, TypeError) as exc:
        raise CorruptRecordError(
            f"stored {what} is corrupted ({exc}); delete the record and store it again"
        ) from None
    if not isinstance(arr, np.ndarray):  # pragma: no cover - np.load of .npy gives arrays
        raise CorruptRecordError(f"stored {what} is not a single .npy array")
    return arr
