"""A tiny ``.npy`` (de)serialiser: arrays as bytes without pickle.

memory_db must not import cogskills, so it carries its own pair of
functions.  Reading always uses ``allow_pickle=False``: an object array or a
damaged blob raises :class:`CorruptRecordError`, never executes code.
"""
from __future__ import annotations

import io
import re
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


_HEADER = re.compile(
    rb"\{'descr': '([<>|=]?[a-zA-Z]\d*)', 'fortran_order': (True|False), 'shape': \(([0-9, ]*)\), \}"
)


def _fast(blob: bytes) -> NDArray[Any] | None:
    """The common case (format 1.0, a simple dtype) without np.load's generic machinery."""
    if blob[:8] != b"\x93NUMPY\x01\x00" or len(blob) < 10:
        return None
    hlen = int.from_bytes(blob[8:10], "little")
    m = _HEADER.match(blob, 10, 10 + hlen)
    if m is None:
        return None
    dtype = np.dtype(m.group(1).decode())
    if dtype.hasobject:
        return None
    shape = tuple(int(v) for v in m.group(3).split(b",") if v.strip())
    count = int(np.prod(shape, dtype=np.int64))
    offset = 10 + hlen
    if len(blob) - offset != count * dtype.itemsize:
        return None  # truncated or padded: let np.load report it
    arr = np.frombuffer(blob, dtype=dtype, count=count, offset=offset)
    order = "F" if m.group(2) == b"True" else "C"
    return arr.reshape(shape, order=order).copy()


def from_npy(blob: bytes, *, what: str = "array") -> NDArray[Any]:
    """Inverse of :func:`to_npy`; a damaged blob raises :class:`CorruptRecordError`.

    Simple dtypes are decoded straight from the header (a regular expression,
    no evaluation); anything else goes through ``np.load(allow_pickle=False)``.
    """
    blob = bytes(blob)
    try:
        fast = _fast(blob)
        if fast is not None:
            return fast
        arr = np.load(io.BytesIO(blob), allow_pickle=False)
    except (ValueError, OSError, EOFError, TypeError, SyntaxError) as exc:
        raise CorruptRecordError(
            f"stored {what} is corrupted ({exc}); delete the record and store it again"
        ) from None
    if not isinstance(arr, np.ndarray):  # pragma: no cover - np.load of .npy gives arrays
        raise CorruptRecordError(f"stored {what} is not a single .npy array")
    return arr
