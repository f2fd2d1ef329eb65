"""Teleoperation input scripts are read line by line within the limit table, and fuzzed.

The console-script cases run the installed ``cogskills`` in a subprocess: a
hostile script is refused with exit 2 and one line naming the limit, before a
world is built, in bounded memory.  The fuzz tests feed :func:`read_script`
random and almost-valid scripts: it returns the inputs or raises a
ValidationError naming the line, nothing else.
"""

from __future__ import annotations

import io
import json
import os
from pathlib import Path

import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from cogskills import ValidationError
from missions.teleop import _command
from missions.teleop._command import SCRIPT_FORMAT, SCRIPT_VERSION, read_script
from tests.io._io_inputs import COGSKILLS, run_measured

MB = 1 << 20
HEADER = {"format": SCRIPT_FORMAT, "version": SCRIPT_VERSION, "task": "pick", "world": {"seed": 3}}


def _script(path: Path, *lines: object) -> Path:
    path.write_text("".join((x if isinstance(x, str) else json.dumps(x)) + "\n" for x in lines))
    return path


def _refused(tmp_path: Path, script: Path | str, *needles: str) -> str:
    before = sorted(p for p in os.listdir(tmp_path) if p not in (".out", ".err", ".rss"))
    rc, out, err, peak = run_measured(
        [str(COGSKILLS), "teleop", "pick", "--replay", str(script), "--no-register"], tmp_path, timeout=60
    )
    assert rc == 2, (rc, err[-2000:])
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])
    assert peak < 250 * MB, peak / MB
    assert sorted(p for p in os.listdir(tmp_path) if p not in (".out", ".err", ".rss")) == before
    return lines[0]


def test_a_script_over_its_size_limit_is_refused_unread(tmp_path):
    """A 38 MB script took 1.57 GB; anything over MAX_SCRIPT_BYTES is refused on its size."""
    big = tmp_path / "big.jsonl"
    line = json.dumps({"t": 0.0, "vehicle": [0.1, 0, 0, 0]}) + "\n"
    with open(big, "w") as fh:
        fh.write(line * ((17 * MB) // len(line) + 1))
    _refused(tmp_path, big, "MAX_SCRIPT_BYTES", "16.0 MiB")


def test_an_endless_file_is_refused_on_its_first_line(tmp_path):
    """/dev/zero ran until killed: it is one line longer than MAX_SCRIPT_LINE_CHARS."""
    _refused(tmp_path, "/dev/zero", "/dev/zero:1", "MAX_SCRIPT_LINE_CHARS")


@pytest.mark.parametrize(
    "line, needle",
    [
        pytest.param("[" * 30_000 + "]" * 30_000, "MAX_JSON_DEPTH", id="nested-30000-deep"),
        pytest.param('{"t": ' + "1" * 5000 + "}", "MAX_NUMBER_CHARS", id="5000-digit-number"),
        pytest.param('{"t": 0, "tool": [' + "9" * 5000 + ", 0, 0, 0]}", "MAX_NUMBER_CHARS", id="5000-digit-tool"),
        pytest.param('{"t": 1e300}', "MAX_TIME_S", id="t-1e300"),
    ],
)
def test_bad_lines_exit_2(tmp_path, line, needle):
    _refused(tmp_path, _script(tmp_path / "s.jsonl", HEADER, {"t": 0.0}, line), "s.jsonl:3", needle)


def test_a_header_seed_out_of_range_exits_2(tmp_path):
    """A header seed of -1 exited 1 from the simulator's seeding."""
    s = _script(tmp_path / "s.jsonl", {**HEADER, "world": {"seed": -1}}, {"t": 0.0, "done": True})
    _refused(tmp_path, s, "world seed", "MAX_SEED")
    s = _script(tmp_path / "s.jsonl", {**HEADER, "attempt_seed": 2**40}, {"t": 0.0, "done": True})
    _refused(tmp_path, s, "attempt_seed", "MAX_SEED")


def test_too_many_inputs_are_refused(monkeypatch):
    monkeypatch.setattr(_command, "MAX_SCRIPT_INPUTS", 5)
    text = "".join(json.dumps({"t": 0.1 * k}) + "\n" for k in range(6))
    with pytest.raises(ValidationError, match=r"<script>:6: the script holds more than 5 inputs \(MAX_SCRIPT_INPUTS\)"):
        read_script(io.StringIO(text))
    header, inputs = read_script(io.StringIO(text.rsplit("{", 1)[0]))
    assert header == {} and len(inputs) == 5


# ----------------------------------------------------------------- fuzz
FUZZ = settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large]
)
_JSON_VALUES = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=8),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=6), inner, max_size=4),
    max_leaves=12,
)
_FIELD_VALUES = st.one_of(
    _JSON_VALUES,
    st.lists(st.floats(-2, 2), min_size=4, max_size=4),
    st.sampled_from([True, False, None, 0, -1, 1e300, float("nan"), "0", [0, 0, 0], [[0, 0, 0, 0]]]),
)


@st.composite
def scripts(draw) -> str:
    """A script: maybe a header, then lines that are mostly valid inputs, some with one flawed field."""
    lines: list[str] = []
    if draw(st.booleans()):
        head = dict(HEADER)
        if draw(st.booleans()):
            head[draw(st.sampled_from(["format", "version", "world", "task"]))] = draw(_FIELD_VALUES)
        lines.append(json.dumps(head))
    t = 0.0
    for _ in range(draw(st.integers(0, 8))):
        t += draw(st.floats(0, 1))
        line = {"t": t, "vehicle": [0.1, 0, 0, 0], "tool": [0, 0, 0.05, 0], "gripper": None}
        if draw(st.integers(0, 3)) == 0:
            line[draw(st.sampled_from(["t", "vehicle", "tool", "gripper", "done", "abort", "extra"]))] = draw(
                _FIELD_VALUES
            )
        lines.append(json.dumps(line))
    if draw(st.integers(0, 4)) == 0 and lines:
        i = draw(st.integers(0, len(lines) - 1))
        raw = lines[i]
        lines[i] = raw[: draw(st.integers(0, len(raw)))]  # a line cut short
    return "\n".join(lines) + draw(st.sampled_from(["", "\n", "\r\n"]))


def _read(text: str) -> str:
    try:
        header, inputs = read_script(io.StringIO(text))
    except ValidationError as exc:
        msg = str(exc)
        assert "\n" not in msg and msg.startswith("<script>"), msg
        return "refused"
    assert isinstance(header, dict) and inputs
    assert all(b.t >= a.t for a, b in zip(inputs, inputs[1:]))
    assert all(0 <= i.t <= 1e7 for i in inputs)
    return "read"


@FUZZ
@given(text=st.text(max_size=400))
def test_random_text_is_read_or_refused(text):
    event(_read(text))


@FUZZ
@given(text=scripts())
def test_almost_valid_scripts_are_read_or_refused(text):
    event(_read(text))


@FUZZ
@given(lines=st.lists(_JSON_VALUES.map(json.dumps), max_size=6))
def test_any_json_lines_are_read_or_refused(lines):
    event(_read("\n".join(lines)))


def test_the_fuzz_strategies_reach_both_outcomes():
    assert _read(json.dumps(HEADER) + '\n{"t": 0.0}\n{"t": 0.5, "done": true}\n') == "read"
    assert _read('{"t": -1}\n') == "refused"


@FUZZ
@given(text=scripts())
def test_scripts_read_from_a_file_behave_alike(tmp_path_factory, text):
    path = tmp_path_factory.mktemp("s") / "s.jsonl"
    path.write_text(text, encoding="utf-8")
    try:
        read_script(path)
    except ValidationError as exc:
        assert str(exc).startswith(str(path)) and "\n" not in str(exc)
