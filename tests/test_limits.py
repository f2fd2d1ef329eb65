"""The limit table: its helpers, and the page in docs/ that shows it."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from cogskills import ValidationError, _limits
from cogskills._limits import (
    LIMITS,
    MAX_JSON_DEPTH,
    check_count,
    check_seed,
    check_time,
    check_workers,
    json_depth,
    loads_json,
    max_workers,
    read_bounded,
)

DOC = Path(__file__).parents[1] / "docs" / "limits.md"


def test_the_docs_page_lists_the_table_as_it_is():
    rows = re.findall(r"^\| `([^`]+)` \| ([^|]+) \| ([^|]+) \|$", DOC.read_text(), re.MULTILINE)
    assert [(n, v.strip(), a.strip()) for n, v, a in rows] == [
        (lim.name, lim.value, lim.applies.replace("$COGSKILLS_MAX_INPUT_BYTES", "`$COGSKILLS_MAX_INPUT_BYTES`"))
        for lim in LIMITS
    ]
    for lim in LIMITS:  # every row is a constant (or the function) of the module
        assert hasattr(_limits, lim.name.removesuffix("()")), lim.name
    assert "limits.md" in (DOC.parents[1] / "mkdocs.yml").read_text()


def test_the_importers_use_the_table():
    from cogskills.io import DEFAULT_MAX_BYTES, _common, _csv, _npz

    assert DEFAULT_MAX_BYTES == _limits.MAX_INPUT_BYTES and _common.MAX_BYTES_ENV == _limits.MAX_BYTES_ENV
    assert _npz.MAX_MEMBERS == _limits.MAX_MEMBERS and _csv.MAX_LINE_CHARS == _limits.MAX_LINE_CHARS


def test_json_depth_ignores_brackets_in_strings_and_is_linear():
    assert json_depth('{"a": "[[[{{{", "b": [[1]]}') == 3
    assert json_depth(r'["\"[[[", "\\", [2]]') == 2
    assert json_depth("[" * 200_000) == 200_000
    assert json_depth('"' + '\\"' * 100_000) == 0  # an unterminated string with escaped quotes: one pass
    assert json_depth("") == 0


def test_loads_json_bounds_depth_and_numbers():
    assert loads_json('{"t": 1.5, "x": [1, NaN]}')["t"] == 1.5
    nested = "[" * (MAX_JSON_DEPTH + 1) + "]" * (MAX_JSON_DEPTH + 1)
    with pytest.raises(ValidationError, match=r"nests 33 levels deep; the limit is 32 \(MAX_JSON_DEPTH\)"):
        loads_json(nested)
    assert loads_json(nested[1:-1]) == json.loads(nested[1:-1])
    with pytest.raises(ValidationError, match=r"a number of 5000 characters .* \(MAX_NUMBER_CHARS\)"):
        loads_json('{"t": ' + "1" * 5000 + "}")
    with pytest.raises(ValidationError, match="MAX_NUMBER_CHARS"):
        loads_json("[" + "1" * 200 + ".5]")
    with pytest.raises(json.JSONDecodeError):
        loads_json("{")


def test_counts_seeds_times_and_workers():
    assert check_count("--attempts", 1000, 1000, "MAX_REPEATS") == 1000
    with pytest.raises(ValidationError, match=r"--attempts 1001 is over the limit of 1000 \(MAX_REPEATS\)"):
        check_count("--attempts", 1001, 1000, "MAX_REPEATS")
    with pytest.raises(ValidationError, match="at least 1"):
        check_count("--synthetic", -3, 10, "MAX_SYNTHETIC_STREAMS")
    assert check_seed("--seed", 0) == 0 and check_seed("--seed", 2**32 - 4, span=4) == 2**32 - 4
    for bad, msg in ((-5, ">= 0"), (2**32, "MAX_SEED"), (1.5, "whole number"), (True, "whole number")):
        with pytest.raises(ValidationError, match=msg):
            check_seed("--seed", bad)
    with pytest.raises(ValidationError, match="MAX_SEED"):
        check_seed("--seed", 2**32 - 2, span=4)
    assert check_time("t", 3) == 3.0
    for bad in (-1, 1e300, float("nan"), float("inf"), 10**400, "1", None):
        with pytest.raises(ValidationError, match="t must be"):
            check_time("t", bad)
    assert max_workers() >= 2 and check_workers("--workers", max_workers()) == max_workers()
    with pytest.raises(ValidationError, match=r"--workers 1000 is over the limit of \d+ \(max_workers\(\)"):
        check_workers("--workers", 1000)


def test_read_bounded(tmp_path):
    p = tmp_path / "f"
    p.write_bytes(b"x" * 10)
    assert read_bounded(p, 10, "MAX_X") == b"x" * 10
    with pytest.raises(ValidationError, match=r"it holds 10 B; the limit is 9 B \(MAX_X\)"):
        read_bounded(p, 9, "MAX_X")
    with pytest.raises(ValidationError, match=r"more than 1.0 KiB, the limit \(MAX_Z\)"):
        read_bounded("/dev/zero", 1024, "MAX_Z")
