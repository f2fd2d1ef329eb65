"""Shared pieces of the importers: labels, size limits, strict numbers, error wrapping."""

from __future__ import annotations

import os
import re
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._limits import MAX_BYTES_ENV, MAX_COLUMNS, MAX_INPUT_BYTES
from ..data import Demonstration
from ..validation import ValidationError, format_bytes, format_number

__all__ = [
    "DEFAULT_MAX_BYTES",
    "MAX_BYTES_ENV",
    "MAX_COLUMNS",
    "Budget",
    "Labels",
    "build",
    "check_increasing",
    "file_errors",
    "is_plain_number",
    "parse_numbers",
    "resolve_max_bytes",
]

#: Decoded array data one input file may hold (1 GiB) unless raised (``MAX_INPUT_BYTES`` of the limit table).
DEFAULT_MAX_BYTES = MAX_INPUT_BYTES

# The only number forms the importers accept: plain decimal or exponent notation
# (ASCII digits, optional sign, optional fraction, optional exponent), plus the
# words nan / inf / infinity so that the finiteness check can name them.  Python's
# float() also takes "1_000", non-ASCII digits and odd white space; those are refused.
_PLAIN = re.compile(
    r"[+-]?(?:(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?|nan|inf|infinity)",
    re.IGNORECASE | re.ASCII,
)
_BLANKS = " \t"


def is_plain_number(text: str) -> bool:
    """Whether ``text`` (spaces and tabs around it allowed) is a plain decimal or exponent number.

    Examples of accepted text: ``0``, ``-1.5``, ``.5``, ``2.``, ``1e-3``,
    ``+6.02E23``, ``nan``, ``inf``.  Refused: ``1_000``, ``0x10``, ``1,5``,
    non-ASCII digits, ``1e``, the empty string.
    """
    return _PLAIN.fullmatch(text.strip(_BLANKS)) is not None


def parse_numbers(fields: Sequence[str]) -> NDArray[np.float64] | None:
    """``fields`` as float64 when every one is a plain number (see :func:`is_plain_number`), else None.

    Vectorised: one NumPy conversion for all fields, checked for the forms
    NumPy (like :class:`float`) accepts but this grammar does not; only a
    chunk that fails that check is looked at field by field.

    Parameters
    ----------
    fields : sequence of str, length m

    Returns
    -------
    values : ndarray of float64, shape (m,), or None
        None when at least one field is not a plain number.
    """
    joined = "".join(fields)
    if joined.isascii() and "_" not in joined:
        try:
            values = np.array(fields, dtype=np.float64)
        except (ValueError, TypeError):
            return None
        # NumPy, like float(), strips any white space; the grammar allows only spaces and tabs
        if values.shape == (len(fields),) and not any(c in joined for c in "\n\r\v\f\x1c\x1d\x1e\x1f"):
            return values
    if all(is_plain_number(f) for f in fields):
        return np.array([float(f) for f in fields], dtype=np.float64)
    return None


def resolve_max_bytes(max_bytes: int | None) -> int:
    """The size limit for one input: ``max_bytes``, else ``$COGSKILLS_MAX_INPUT_BYTES``, else 1 GiB."""
    source = "max_bytes"
    value: Any = max_bytes
    if value is None:
        env = os.environ.get(MAX_BYTES_ENV)
        if env is None or not env.strip():
            return DEFAULT_MAX_BYTES
        source, value = MAX_BYTES_ENV, env.strip()
        if not value.isdigit():
            raise ValidationError(f"{MAX_BYTES_ENV} must be a whole number of bytes such as 4294967296, got {value!r}")
        value = int(value)
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value <= 0:
        raise ValidationError(f"{source} must be a positive whole number of bytes, got {format_number(value)}")
    return int(value)


class Budget:
    """Bytes of decoded arrays one file may still take; refuses before allocating.

    Parameters
    ----------
    limit : int
        Total bytes allowed (see :func:`resolve_max_bytes`).
    """

    def __init__(self, limit: int) -> None:
        self.limit = int(limit)
        self.used = 0

    def take(self, nbytes: int, what: str) -> None:
        """Account for ``nbytes`` more, or raise a ValidationError naming ``what``."""
        if nbytes < 0 or self.used + nbytes > self.limit:
            raise ValidationError(
                f"{what} needs {format_bytes(nbytes)}, which takes the file over the import limit of "
                f"{format_bytes(self.limit)} (MAX_INPUT_BYTES); if the file is genuine, raise the limit with "
                f"{MAX_BYTES_ENV}=<bytes> (or max_bytes=)"
            )
        self.used += nbytes


class Labels:
    """Labels given by the caller; missing ones may come from the file."""

    def __init__(
        self,
        action: str | None = None,
        object: str | None = None,
        grasp: str | None = None,
        regime: Any = None,
        angular: Sequence[str] = (),
        regime_level: str | None = None,
    ) -> None:
        self.action = action
        self.object = object
        self.grasp = grasp
        self.regime = regime
        self.angular = tuple(angular)
        self.regime_level = regime_level

    def resolve(self, source: str, from_file: Mapping[str, Any] | None = None) -> dict[str, Any]:
        """``action``, ``object``, ``grasp``: the caller's, else the file's, else an error."""
        out = {}
        f = from_file or {}
        for name in ("action", "object", "grasp"):
            value = getattr(self, name) or f.get(name)
            if not value:
                raise ValidationError(f"{source}: no {name} label; pass --{name} (or {name}=...) for this file")
            out[name] = str(value)
        return out


@contextmanager
def file_errors(path: str | Path, *extra: type[BaseException]) -> Iterator[None]:
    """Re-raise validation and reader errors as one ValidationError naming the file."""
    try:
        yield
    except ValidationError as exc:
        msg = str(exc)
        raise ValidationError(msg if msg.startswith(str(path)) else f"{path}: {msg}") from None
    except (OSError, *extra) as exc:  # type: ignore[misc]
        raise ValidationError(
            f"{path}: cannot read it ({type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}); "
            f"check that the file is complete and of the format given"
        ) from None


def check_increasing(
    name: str,
    t: NDArray[Any],
    *,
    where: Callable[[int], str] | None = None,
    fix: str = "sort the samples and drop duplicates",
) -> None:
    """Raise unless ``t`` is finite and strictly increasing, quoting the first offending pair.

    Parameters
    ----------
    name : str
        The variable, for the message (``"t"``).
    t : ndarray, shape (n,)
    where : callable, optional
        ``where(i)`` says where sample ``i`` is in the file (``"line 7"``); the
        message uses the index ``t[i]`` otherwise.  Called only on an error.
    fix : str
        What the user should do.
    """

    def at(i: int) -> str:
        v = format_number(t[i])
        return f"{name}[{i}]={v}" if where is None else f"{name}={v} on {where(i)}"

    finite = np.isfinite(t)
    if not finite.all():
        raise ValidationError(f"{name} must be finite; {at(int(np.argmin(finite)))} (every time must be a number)")
    if t.shape[0] > 1:
        bad = np.diff(t) <= 0
        if bad.any():
            i = int(np.argmax(bad))
            raise ValidationError(f"{name} must be strictly increasing; {at(i + 1)} follows {at(i)} ({fix})")


def build(
    t: Any,
    x: Any,
    *,
    source: str,
    labels: Labels,
    dof_names: Sequence[str],
    angular: Sequence[bool] | NDArray[np.bool_] | None = None,
    phase: Any = None,
    regime: Any = None,
    features: Mapping[str, Any] | None = None,
    file_labels: Mapping[str, Any] | None = None,
    meta: Mapping[str, Any] | None = None,
) -> Demonstration:
    """A validated Demonstration from parsed columns."""
    lab = labels.resolve(source, file_labels)
    names = list(dof_names)
    unknown = [a for a in labels.angular if a not in names]
    if unknown:
        raise ValidationError(f"angular names {unknown} are not DoFs of this file; its DoFs are {names}")
    ang = np.array([bool(a) for a in angular], bool) if angular is not None else np.zeros(len(names), bool)
    if ang.shape != (len(names),):
        raise ValidationError(f"Expected angular with {len(names)} elements (one per DoF), got shape {ang.shape}")
    ang = ang | np.isin(names, labels.angular)
    t_arr = np.asarray(t)
    if t_arr.ndim == 1 and t_arr.dtype.kind in "biuf":
        check_increasing("t", t_arr)
    m = dict(meta or {})
    if labels.regime_level:
        m["regime_level"] = labels.regime_level
    return Demonstration(
        t,
        x,
        dof_names=names,
        angular=ang,
        phase=phase,
        regime=labels.regime if labels.regime is not None else regime,
        features=features,
        source=source,
        meta=m,
        **lab,
    )
