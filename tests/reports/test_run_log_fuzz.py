"""Fuzzing the two readers of run logs: ``cogskills report run`` and ``cogskills export``.

Whatever the two files hold, each command either succeeds (exit 0; the export
is written) or refuses the log with one line on stderr (exit 2) and creates
nothing; it never fails with a traceback (exit 1).  As the ``register`` fuzz
tests do, the hypothesis tests call :func:`cogskills.cli.main` in-process for
speed; tests/reports/test_run_log_limits.py runs each kind of bad input through
the installed console script.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import tempfile
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from cogskills.cli import main
from cogskills.execution._log import CHANNELS

FUZZ = settings(
    max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large]
)
COMMANDS = ("report-run", "export-mcap", "export-rosbag2")


def checked(command: str, build) -> int:
    """Write a log with ``build(stem)``, run ``command`` on it, check the contract, return the exit code."""
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        stem = work / "logs" / "run"
        stem.parent.mkdir()
        build(stem)
        dest = work / "dest"
        dest.mkdir()
        if command == "report-run":
            argv, prefix = ["report", "run", str(stem), "--json"], "cogskills report: error: "
        else:
            fmt = command.split("-")[1]
            argv = ["export", str(stem), str(dest / ("o.mcap" if fmt == "mcap" else "bag")), "--format", fmt]
            prefix = "cogskills export: error: "
        out, err = io.StringIO(), io.StringIO()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # means of empty slices in a replay
            with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
                rc = main(argv)
        msg = err.getvalue()
        if rc == 0:
            if command == "report-run":
                json.loads(out.getvalue())
            else:
                assert len(list(dest.iterdir())) == 1, list(dest.iterdir())
        else:
            assert rc == 2, msg
            lines = msg.strip().splitlines()
            assert len(lines) == 1 and lines[0].startswith(prefix), msg
            assert list(dest.iterdir()) == []
        return rc


# ----------------------------------------------------------------- strategies
_JSON = st.recursive(
    st.none() | st.booleans() | st.integers(-(10**6), 10**6) | st.floats() | st.text(max_size=6),
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=5), inner, max_size=3),
    max_leaves=10,
)
_ODD = st.one_of(
    _JSON,
    st.sampled_from([None, -1, 1e300, float("nan"), float("inf"), "abc", [], {}, [1, 2], True, 10**30]),
)
_EVENT_KINDS = st.sampled_from(["phase", "memory", "abort", "influences", "context clear", "target hold"])
_DOC_FLAWS = ["schema", "meta", "events", "outcome", "event", "memory", "context", "text"]
_NPZ_FLAWS = ["missing_t", "width", "dtype", "length", "time", "phase", "nan", "junk", "bytes"]


@st.composite
def events(draw, t_end: float) -> list[dict[str, Any]]:
    out = []
    for _ in range(draw(st.integers(0, 5))):
        e: dict[str, Any] = {"t": draw(st.floats(0, max(t_end, 0.0) + 1)), "event": draw(_EVENT_KINDS)}
        if e["event"] == "phase":
            e["phase"] = draw(st.sampled_from(["approach", "reach", "manipulation"]))
        if e["event"] == "memory":
            e.update(
                requested=["pick-up", "box", "top", "approach"],
                key=["pick-up", "stone", "top", "approach"],
                kind="gmm",
                fallback=draw(st.booleans()),
                posterior={"object": {"box": 0.7, "stone": 0.3}},
            )
        out.append(e)
    return out


@st.composite
def run_logs(draw, doc_flaw: str | None, npz_flaw: str | None):
    """A function writing ``stem.json`` and ``stem.npz``: a plausible run log, with at most one flaw per file."""
    n = draw(st.integers(0, 12))
    t = np.cumsum(draw(st.lists(st.floats(0, 0.5), min_size=n, max_size=n))) if n else np.zeros(0)
    arrays: dict[str, np.ndarray] = {}
    for k in draw(st.lists(st.sampled_from(sorted(CHANNELS)), unique=True)):
        arrays[k] = np.asarray(
            draw(st.lists(st.floats(-5, 5) | st.just(math.nan), min_size=n * CHANNELS[k], max_size=n * CHANNELS[k]))
        ).reshape(n, CHANNELS[k])
    arrays["t"] = t[:, None]
    arrays["phase"] = np.sort(np.asarray(draw(st.lists(st.integers(0, 2), min_size=n, max_size=n)), float))[:, None]
    if "phase_filtered" in arrays:
        arrays["phase_filtered"] = np.asarray(
            draw(st.lists(st.sampled_from([0.0, 1.0, 2.0, math.nan, 7.0]), min_size=n, max_size=n))
        )[:, None]
    doc: dict[str, Any] = {
        "schema_version": 1,
        "meta": {"action": "pick-up", "object": draw(st.sampled_from(["box", None])), "grasp": None},
        "events": draw(events(float(t[-1]) if n else 0.0)),
        "outcome": {"completed": draw(st.booleans()), "reason": "time limit", "end_time": float(t[-1]) if n else 0.0},
        "phases": ["approach", "reach", "manipulation"],
    }
    if draw(st.booleans()):
        doc["outcome"]["context"] = {"mode": "inferred", "grasp": "top", "grasp_posterior": {"top": 0.9}}
    text: str | None = None
    if doc_flaw == "schema":
        doc["schema_version"] = draw(_ODD)
    elif doc_flaw in ("meta", "events", "outcome"):
        doc[doc_flaw] = draw(_ODD)
    elif doc_flaw == "event":
        doc["events"].append(draw(_ODD))
    elif doc_flaw == "memory":
        doc["events"].append(
            {
                "t": 0.0,
                "event": "memory",
                draw(st.sampled_from(["requested", "key", "posterior", "fallback"])): draw(_ODD),
            }
        )
    elif doc_flaw == "context":
        doc["outcome"]["context"] = draw(st.dictionaries(st.sampled_from(["grasp", "grasp_posterior", "mode"]), _ODD))
    elif doc_flaw == "text":
        raw = json.dumps(doc)
        text = raw[: draw(st.integers(0, len(raw)))] + draw(st.sampled_from(["", "[" * 40, "\x00", "}"]))
    if npz_flaw == "missing_t":
        del arrays["t"]
    elif npz_flaw == "width":
        k = draw(st.sampled_from(sorted(arrays)))
        arrays[k] = np.zeros((n, CHANNELS[k] + draw(st.sampled_from([-1, 1]))))
    elif npz_flaw == "dtype":
        k = draw(st.sampled_from(sorted(arrays)))
        arrays[k] = np.full((n, CHANNELS[k]), "x")
    elif npz_flaw == "length":
        k = draw(st.sampled_from(sorted(arrays)))
        arrays[k] = np.zeros((n + 1, CHANNELS[k]))
    elif npz_flaw == "time" and n:
        arrays["t"][draw(st.integers(0, n - 1)), 0] = draw(st.sampled_from([-1.0, 1e12, math.inf]))
    elif npz_flaw == "phase" and n:
        arrays["phase"][draw(st.integers(0, n - 1)), 0] = draw(st.sampled_from([3.0, -1.0, 0.5, math.nan]))
    elif npz_flaw == "nan" and n:
        arrays["t"][draw(st.integers(0, n - 1)), 0] = math.nan
    elif npz_flaw == "junk":
        arrays["junk"] = np.zeros(3)
    cut = draw(st.floats(0, 1))

    def build(stem: Path) -> None:
        stem.with_suffix(".json").write_text(json.dumps(doc) if text is None else text)
        np.savez_compressed(stem.with_suffix(".npz"), **arrays)
        if npz_flaw == "bytes":
            raw = stem.with_suffix(".npz").read_bytes()
            stem.with_suffix(".npz").write_bytes(raw[: int(cut * len(raw))])

    return build


# ----------------------------------------------------------------- the tests
@pytest.mark.parametrize("command", COMMANDS)
def test_random_bytes(command):
    @settings(FUZZ, max_examples=15)
    @given(js=st.binary(max_size=300), npz=st.binary(max_size=300))
    def check(js, npz):
        def build(stem: Path) -> None:
            stem.with_suffix(".json").write_bytes(js)
            stem.with_suffix(".npz").write_bytes(npz)

        assert checked(command, build) == 2

    check()


@pytest.mark.parametrize("command", COMMANDS)
@pytest.mark.parametrize("flaw", [None, *_DOC_FLAWS])
def test_valid_looking_json(command, flaw):
    @settings(FUZZ, max_examples=6)
    @given(build=run_logs(flaw, None))
    def check(build):
        rc = checked(command, build)
        event(f"exit {rc}")
        if flaw is None:
            assert rc == 0

    check()


@pytest.mark.parametrize("command", COMMANDS)
@pytest.mark.parametrize("flaw", _NPZ_FLAWS)
def test_valid_looking_npz(command, flaw):
    @settings(FUZZ, max_examples=6)
    @given(build=run_logs(None, flaw))
    def check(build):
        event(f"exit {checked(command, build)}")

    check()


def test_the_strategies_reach_both_outcomes():
    def good(stem: Path) -> None:
        stem.with_suffix(".json").write_text(json.dumps({"schema_version": 1, "meta": {}, "events": []}))
        np.savez(stem.with_suffix(".npz"), t=np.zeros((1, 1)), phase=np.zeros((1, 1)))

    def bad(stem: Path) -> None:
        good(stem)
        np.savez(stem.with_suffix(".npz"), t=np.zeros((1, 1)), phase=np.full((1, 1), 5.0))

    assert [checked(c, good) for c in COMMANDS] == [0, 0, 0]
    assert [checked(c, bad) for c in COMMANDS] == [2, 2, 2]
