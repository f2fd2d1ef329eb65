"""CSV demonstrations: a header row, first column time (s), one column per DoF.

A column named ``phase`` (optional) holds the per-sample phase label.
Values must be plain decimal or exponent numbers (``-0.25``, ``1e-3``);
``1_000``, hexadecimal and non-ASCII digits are refused.  The file is read
as a stream, a block of rows at a time, so memory grows with the decoded
array (8 bytes per value), not with the text.
"""

from __future__ import annotations

import csv
from collections.abc import Iterator
from pathlib import Path
from typing import TextIO

import numpy as np
from numpy.typing import NDArray

from .. import _limits
from ..data import Demonstration
from ..labels import PHASES
from ..validation import ValidationError
from ._common import (
    MAX_COLUMNS,
    Budget,
    Labels,
    build,
    check_increasing,
    file_errors,
    is_plain_number,
    parse_numbers,
    resolve_max_bytes,
)

__all__ = ["load_csv", "MAX_LINE_CHARS"]

#: Longest line read (characters); a longer one is refused before it is held whole.
MAX_LINE_CHARS = _limits.MAX_LINE_CHARS
_BLOCK_ROWS = 16_384


def _lines(fh: TextIO) -> Iterator[str]:
    """The file's lines, refusing one longer than :data:`MAX_LINE_CHARS`."""
    n = 0
    while True:
        line = fh.readline(MAX_LINE_CHARS + 1)
        if not line:
            return
        n += 1
        if len(line) > MAX_LINE_CHARS:
            raise ValidationError(
                f"line {n} is longer than {MAX_LINE_CHARS} characters; a CSV demonstration has one "
                f"short row per sample (is this a CSV file?)"
            )
        yield line


def _first_bad(fields: list[str], lines: list[int], names: list[str]) -> ValidationError:
    """The error for the first field of a block that is not a plain number."""
    width = len(names)
    for k, text in enumerate(fields):
        if not is_plain_number(text):
            return ValidationError(
                f"line {lines[k // width]}: could not convert {text!r} (column {names[k % width]!r}) "
                f"to a number; every value must be a plain decimal number such as 0.25 or -1.5e-3"
            )
    return ValidationError("a value is not a number")  # pragma: no cover - parse_numbers said so


def _header(reader: Iterator[list[str]]) -> list[str]:
    """The header row of a CSV demonstration (the first row that is no comment and not blank), checked."""
    header: list[str] | None = None
    for row in reader:
        if row and not row[0].lstrip().startswith("#") and (len(row) > 1 or row[0].strip()):
            header = [h.strip() for h in row]
            break
    if header is None:
        raise ValidationError(
            "the file is empty; a CSV demonstration needs a header row (time, DoF names) and at least 2 samples"
        )
    if len(header) < 2:
        raise ValidationError(f"Expected a header with a time column and at least one DoF, got {header}")
    if len(header) > MAX_COLUMNS + 2:
        raise ValidationError(f"the header has {len(header)} columns; at most {MAX_COLUMNS} DoFs are supported")
    if all(is_plain_number(h) for h in header):
        raise ValidationError("the first row is numeric; the file needs a header row (t,<DoF names>)")
    return header


def _joined(blocks: list[NDArray[np.float64]], n_dof: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``(t, x)`` of the parsed blocks of rows, ``(n,)`` and ``(n, n_dof)``; empties ``blocks``."""
    n = sum(b.shape[0] for b in blocks)
    t_all = np.empty(n)
    x_all = np.empty((n, n_dof))
    i = 0
    while blocks:  # copy block by block, freeing each: the peak stays near one array
        b = blocks.pop(0)
        t_all[i : i + b.shape[0]] = b[:, 0]
        x_all[i : i + b.shape[0]] = b[:, 1:]
        i += b.shape[0]
    return t_all, x_all


# long by its docstring; the code is one pass over the rows, in blocks
def load_csv(path: str | Path, labels: Labels, *, max_bytes: int | None = None) -> list[Demonstration]:
    """One demonstration from a CSV file.

    Parameters
    ----------
    path : path
        ``t,<dof 1>,<dof 2>,...`` header then one row per sample (comma
        separated; lines starting with ``#`` and blank lines are ignored).
    labels : Labels
        Task labels (CSV files carry none).
    max_bytes : int, optional
        Limit on the decoded samples (8 bytes a value); see
        :func:`~cogskills.io.load`.

    Returns
    -------
    list of Demonstration
        One demonstration, ``x`` of shape (n, D).
    """
    path = Path(path)
    budget = Budget(resolve_max_bytes(max_bytes))
    with file_errors(path, UnicodeDecodeError, csv.Error):
        with open(path, newline="", encoding="utf-8-sig") as fh:
            reader = csv.reader(_lines(fh))
            header = _header(reader)
            phase_at = [i for i in range(1, len(header)) if header[i] == "phase"]
            if len(phase_at) > 1:
                raise ValidationError(f"the header has {len(phase_at)} 'phase' columns; keep one")
            phase_col = phase_at[0] if phase_at else None
            value_cols = [i for i in range(len(header)) if i != phase_col]
            names = [header[i] for i in value_cols]
            width = len(header)

            blocks: list[NDArray[np.float64]] = []
            codes: list[int] = []
            phase_table: dict[str, int] = {}
            fields: list[str] = []
            lines: list[int] = []
            last: tuple[float, int] | None = None  # (t, line) of the previous block's last row

            def flush() -> None:
                nonlocal last
                values = parse_numbers(fields)
                if values is None:
                    raise _first_bad(fields, lines, names)
                block = values.reshape(len(lines), len(names))
                t = block[:, 0]
                at = list(lines)
                if last is not None:
                    t = np.concatenate([[last[0]], t])
                    at.insert(0, last[1])
                check_increasing("t", t, where=lambda i: f"line {at[i]}", fix="sort the rows and drop duplicates")
                budget.take(
                    block.nbytes,
                    f"{sum(b.shape[0] for b in blocks) + block.shape[0]} samples of {len(names) - 1} DoF(s)",
                )
                blocks.append(block)
                last = (float(block[-1, 0]), lines[-1])
                fields.clear()
                lines.clear()

            for row in reader:
                if not row or row[0].lstrip().startswith("#"):
                    continue
                if len(row) != width:
                    if len(row) == 1 and not row[0].strip():
                        continue  # a line of blanks
                    raise ValidationError(f"line {reader.line_num} has {len(row)} fields, the header has {width}")
                if phase_col is not None:
                    label = row.pop(phase_col).strip()
                    code = phase_table.get(label)
                    if code is None:  # a label seen for the first time: checked once, where it is
                        try:
                            PHASES.check(label)
                        except ValidationError as exc:
                            raise ValidationError(f"line {reader.line_num}: {exc}") from None
                        code = phase_table[label] = len(phase_table)
                    codes.append(code)
                fields.extend(row)
                lines.append(reader.line_num)
                if len(lines) == _BLOCK_ROWS:
                    flush()
            if lines:
                flush()
        if not blocks:
            raise ValidationError("the file has a header but no samples; record at least 2 samples")
        t_all, x_all = _joined(blocks, len(names) - 1)
        phase = None
        if phase_col is not None:
            table = np.array(list(phase_table), dtype=np.str_)
            phase = table[np.asarray(codes, dtype=np.intp)]
        return [build(t_all, x_all, source=str(path), labels=labels, dof_names=names[1:], phase=phase)]
