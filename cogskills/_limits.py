"""The limits on every input: sizes, counts, nesting depth and numeric ranges.

One table (:data:`LIMITS`) for every boundary where data or numbers come in:
the importers (:mod:`cogskills.io`), run logs (:class:`~cogskills.execution.RunLog`,
:func:`~cogskills.reports.read_run_log`), teleoperation input scripts and the
counts given on the command line.  Each limit is checked before memory or work
is given to what it bounds, and every error names the limit (its constant's
name here), so the message says what was refused and what the bound is.
docs/limits.md lists the same table for users.

The helpers below apply the limits the same way everywhere:
:func:`check_count` and :func:`check_seed` for numbers from the command line,
:func:`loads_json` for JSON text (depth and number length bounded before and
while it is parsed), :func:`read_bounded` for a whole file of bounded size.
"""

from __future__ import annotations

import json
import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .validation import ValidationError, format_bytes

__all__ = [
    "LIMITS",
    "MAX_BYTES_ENV",
    "MAX_COLUMNS",
    "MAX_EPISODES",
    "MAX_INPUT_BYTES",
    "MAX_JSON_BYTES",
    "MAX_JSON_DEPTH",
    "MAX_LINE_CHARS",
    "MAX_MEMBERS",
    "MAX_NUMBER_CHARS",
    "MAX_REPEATS",
    "MAX_SCRIPT_BYTES",
    "MAX_SCRIPT_INPUTS",
    "MAX_SCRIPT_LINE_CHARS",
    "MAX_SEED",
    "MAX_SEEDS",
    "MAX_SYNTHETIC_STREAMS",
    "MAX_TIME_S",
    "Limit",
    "check_count",
    "check_seed",
    "check_time",
    "check_workers",
    "json_depth",
    "loads_json",
    "max_workers",
    "read_bounded",
]

# ----------------------------------------------------------------- sizes
#: Decoded array data one input file (a demonstration, a run log's NPZ) may hold: 1 GiB
MAX_INPUT_BYTES = 1 << 30
#: Environment variable that raises or lowers :data:`MAX_INPUT_BYTES` (a byte count)
MAX_BYTES_ENV = "COGSKILLS_MAX_INPUT_BYTES"
#: Members one NPZ archive may list
MAX_MEMBERS = 4096
#: Columns (DoFs, feature components) one array of an imported file may have
MAX_COLUMNS = 65_536
#: Characters of one CSV line
MAX_LINE_CHARS = 1 << 22
#: Bytes of a run log's JSON file (meta, events, outcome): 64 MiB
MAX_JSON_BYTES = 64 << 20
#: Bytes of one teleoperation input script: 16 MiB
MAX_SCRIPT_BYTES = 16 << 20
#: Characters of one line of an input script
MAX_SCRIPT_LINE_CHARS = 1 << 16
#: Timed inputs of one input script (a line is written only when the command changes)
MAX_SCRIPT_INPUTS = 100_000

# ----------------------------------------------------------------- structure and numbers
#: Nesting of arrays and objects in any JSON read (run logs, input scripts)
MAX_JSON_DEPTH = 32
#: Characters of one number in JSON (a float64 needs at most 24, an int64 20)
MAX_NUMBER_CHARS = 100
#: Largest time in a run log or an input script, s (116 days; nanosecond stamps fit int64)
MAX_TIME_S = 1e7
#: Largest seed (``--seed``, ``--seeds``, a script's world seed); seeds are >= 0
MAX_SEED = 2**32 - 1

# ----------------------------------------------------------------- counts from the command line
#: Seeds one campaign accepts (``--seeds``)
MAX_SEEDS = 1000
#: Repetitions of one cell: ``--attempts`` (record, run, teleop) and ``--turns`` (run valve)
MAX_REPEATS = 1000
#: Episodes one campaign may hold (seeds x cells x attempts; 1 000 seeds of the valve protocol are 72 000)
MAX_EPISODES = 100_000
#: Synthetic streams of ``report confusion --synthetic``
MAX_SYNTHETIC_STREAMS = 10_000


def max_workers() -> int:
    """Most local worker processes (``--workers``): the machine's CPU cores, at least 2."""
    return max(2, os.cpu_count() or 1)


@dataclass(frozen=True)
class Limit:
    """One row of the limit table.

    Attributes
    ----------
    name : str
        The constant (or function) in this module.
    value : str
        The bound as a user reads it.
    applies : str
        What it bounds, and where.
    """

    name: str
    value: str
    applies: str


#: the whole table, as docs/limits.md shows it
LIMITS: tuple[Limit, ...] = (
    Limit(
        "MAX_INPUT_BYTES", "1 GiB", f"decoded arrays of one NPZ file: demonstrations and run logs (${MAX_BYTES_ENV})"
    ),
    Limit("MAX_MEMBERS", f"{MAX_MEMBERS}", "members of one NPZ archive"),
    Limit("MAX_COLUMNS", f"{MAX_COLUMNS}", "columns of one array of an imported file"),
    Limit("MAX_LINE_CHARS", f"{MAX_LINE_CHARS}", "characters of one CSV line"),
    Limit("MAX_JSON_BYTES", "64 MiB", "a run log's JSON file"),
    Limit("MAX_SCRIPT_BYTES", "16 MiB", "one teleoperation input script"),
    Limit("MAX_SCRIPT_LINE_CHARS", f"{MAX_SCRIPT_LINE_CHARS}", "characters of one line of an input script"),
    Limit("MAX_SCRIPT_INPUTS", f"{MAX_SCRIPT_INPUTS}", "timed inputs of one input script"),
    Limit("MAX_JSON_DEPTH", f"{MAX_JSON_DEPTH}", "nesting of arrays and objects in a run log or a script line"),
    Limit("MAX_NUMBER_CHARS", f"{MAX_NUMBER_CHARS}", "characters of one number in a run log or a script line"),
    Limit("MAX_TIME_S", "1e7 s", "every time in a run log (ticks, events) and in an input script; times are >= 0"),
    Limit("MAX_SEED", f"{MAX_SEED}", "a seed: --seed, --seeds, a script's world seed; seeds are >= 0"),
    Limit("MAX_SEEDS", f"{MAX_SEEDS}", "seeds of one campaign (--seeds)"),
    Limit("MAX_REPEATS", f"{MAX_REPEATS}", "--attempts (record, run, teleop) and --turns (run valve)"),
    Limit("MAX_EPISODES", f"{MAX_EPISODES}", "episodes of one campaign (run), counted before any is built"),
    Limit("MAX_SYNTHETIC_STREAMS", f"{MAX_SYNTHETIC_STREAMS}", "report confusion --synthetic"),
    Limit("max_workers()", "the CPU cores, at least 2", "--workers (run, autonomy, pipeline)"),
)


# ----------------------------------------------------------------- checks
def check_count(flag: str, value: int, limit: int, name: str, *, minimum: int = 1) -> int:
    """``value`` when ``minimum <= value <= limit``, else a ValidationError naming ``flag`` and the limit ``name``."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise ValidationError(f"{flag} must be a whole number, got {value!r}")
    if value < minimum:
        raise ValidationError(f"{flag} must be at least {minimum}, got {value}")
    if value > limit:
        raise ValidationError(f"{flag} {value} is over the limit of {limit} ({name}); give at most {limit}")
    return int(value)


def check_seed(flag: str, value: Any, *, span: int = 1) -> int:
    """A seed in ``[0, MAX_SEED]``; with ``span`` seeds used from it, the last one too."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise ValidationError(f"{flag} must be a whole number from 0 to {MAX_SEED} (MAX_SEED), got {value!r}")
    if value < 0:
        raise ValidationError(f"{flag} must be >= 0 (seeds are 0 to {MAX_SEED}, MAX_SEED), got {value}")
    if value + max(span, 1) - 1 > MAX_SEED:
        raise ValidationError(f"{flag} {value} is over the limit of {MAX_SEED} (MAX_SEED) for {span} seed(s)")
    return int(value)


def check_time(what: str, value: Any) -> float:
    """A finite time in ``[0, MAX_TIME_S]`` s, else a ValidationError naming ``what``."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValidationError(f"{what} must be a number of seconds, got {type(value).__name__}")
    try:
        v = float(value)
    except OverflowError:
        v = float("inf")
    if not (0.0 <= v <= MAX_TIME_S):  # also refuses NaN
        raise ValidationError(f"{what} must be a time from 0 to {MAX_TIME_S:g} s (MAX_TIME_S), got {v!r}")
    return v


def check_workers(flag: str, value: int) -> int:
    """``--workers``: from 1 to :func:`max_workers`."""
    limit = max_workers()
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ValidationError(f"{flag} must be a whole number >= 1, got {value!r}")
    if value > limit:
        raise ValidationError(
            f"{flag} {value} is over the limit of {limit} (max_workers(): this machine's CPU cores, at least 2); "
            f"use --ray ADDRESS for more"
        )
    return int(value)


# ----------------------------------------------------------------- JSON
# a JSON string up to its closing quote or the end of the text: the pattern matches from every quote, so
# stripping strings is one pass (a lone quote takes the rest of the text, which is not JSON anyway)
_STRING = re.compile(r'"(?:[^"\\]++|\\(?s:.)|\\\Z)*+(?:"|\Z)')
_CHUNK = 1 << 20


def json_depth(text: str) -> int:
    """The deepest nesting of arrays and objects in ``text`` (brackets inside strings not counted).

    Linear in the text and bounded in memory (counted 1 MiB at a time); the
    text need not be valid JSON.
    """
    raw = np.frombuffer(_STRING.sub("", text).encode("utf-8", "replace"), dtype=np.uint8)
    deepest, level = 0, 0
    for start in range(0, raw.size, _CHUNK):
        chunk = raw[start : start + _CHUNK]
        step = ((chunk == 0x5B) | (chunk == 0x7B)).astype(np.int32) - ((chunk == 0x5D) | (chunk == 0x7D))
        if not step.any():
            continue
        run = np.cumsum(step) + level
        deepest = max(deepest, int(run.max()))
        level = int(run[-1])
    return deepest


def _number(kind: type[int] | type[float]) -> Any:
    def parse(text: str) -> Any:
        if len(text) > MAX_NUMBER_CHARS:
            raise ValidationError(
                f"a number of {len(text)} characters ({text[:12]}...) is over the limit of "
                f"{MAX_NUMBER_CHARS} (MAX_NUMBER_CHARS)"
            )
        return kind(text)

    return parse


_PARSE_INT, _PARSE_FLOAT = _number(int), _number(float)


def loads_json(text: str, *, max_depth: int = MAX_JSON_DEPTH) -> Any:
    """Parse ``text`` as JSON with bounded nesting and number lengths.

    Raises
    ------
    ValidationError
        When the text nests deeper than ``max_depth`` (:data:`MAX_JSON_DEPTH`)
        or holds a number longer than :data:`MAX_NUMBER_CHARS`; checked before
        (depth) and while (numbers) it is parsed.
    json.JSONDecodeError
        When the text is not JSON.
    """
    depth = json_depth(text)
    if depth > max_depth:
        raise ValidationError(f"it nests {depth} levels deep; the limit is {max_depth} (MAX_JSON_DEPTH)")
    return json.loads(text, parse_int=_PARSE_INT, parse_float=_PARSE_FLOAT)


def read_bounded(path: str | os.PathLike[str], limit: int, name: str) -> bytes:
    """The bytes of ``path`` when there are at most ``limit`` of them (the limit ``name``), read at most once.

    The declared size of a regular file is checked first; any file (a pipe,
    a device) is then read up to one byte past the limit.

    Raises
    ------
    ValidationError
        Over the limit.
    OSError
        When the file cannot be read.
    """
    p = Path(path)
    with open(p, "rb") as fh:
        size = os.fstat(fh.fileno()).st_size
        if size > limit:
            raise ValidationError(f"it holds {format_bytes(size)}; the limit is {format_bytes(limit)} ({name})")
        data = fh.read(limit + 1)
    if len(data) > limit:
        raise ValidationError(f"it holds more than {format_bytes(limit)}, the limit ({name})")
    return data
