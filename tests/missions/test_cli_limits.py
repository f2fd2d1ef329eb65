"""Counts, seeds and labels from the command line are checked against the limit table before any work.

Each case runs the installed ``cogskills`` console script in a subprocess with
no skill memory at all: a refused input must exit 2 with one line naming the
flag and the limit, at once and in little memory, before the memory is opened,
a spec is built or a world is made, and create nothing.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from tests.io._io_inputs import COGSKILLS, run_measured

MB = 1 << 20
NO_DB = ["--db", "sqlite:///nowhere/m.db"]


def _listing(folder: Path) -> list[str]:
    return sorted(p for p in os.listdir(folder) if p not in (".out", ".err", ".rss"))


def _refused(tmp_path: Path, argv: list[str], *needles: str) -> str:
    before = _listing(tmp_path)
    rc, out, err, peak = run_measured([str(COGSKILLS), *argv], tmp_path, env={"MPLBACKEND": "Agg"}, timeout=60)
    assert rc == 2, (rc, out[-500:], err[-2000:])
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])
    assert peak < 250 * MB, peak / MB
    assert _listing(tmp_path) == before
    return lines[0]


CASES = [
    # grew 300 MB/s building the episode list before the first episode
    (["run", "pick", "--attempts", "100000000", *NO_DB], ["--attempts 100000000", "MAX_REPEATS"]),
    (["run", "valve", "--turns", "100000000", *NO_DB], ["--turns 100000000", "MAX_REPEATS"]),
    (["run", "valve", "--seeds", "0-999", "--turns", "1000", *NO_DB], ["MAX_EPISODES"]),
    # started one process per episode
    (["run", "pick", "--workers", "1000", *NO_DB], ["--workers 1000", "max_workers()"]),
    (["autonomy", "--workers", "1000", "--out", "res"], ["--workers 1000", "max_workers()"]),
    # a traceback per episode, exit 1
    (["run", "pick", "--cells", "pick-up/unicorn/top", *NO_DB], ["--cells 'pick-up/unicorn/top'", "unicorn"]),
    (["run", "pick", "--cells", "valve-turn/box/top", *NO_DB], ["pick-up or push"]),
    (["run", "pick", "--seeds", "0,4294967296", *NO_DB], ["MAX_SEED"]),
    # exit 1 from the simulator's seeding
    (["record", "pick", "--seed", "-5", "--no-register"], ["--seed must be >= 0", "MAX_SEED"]),
    (["record", "valve", "--seed", "4294967295", "--attempts", "2", "--no-register"], ["MAX_SEED"]),
    (["record", "pick", "--attempts", "5000", "--no-register"], ["MAX_REPEATS"]),
    # passed 1.8 GB before anything was reported
    (["report", "confusion", "--synthetic", "1000000000"], ["--synthetic 1000000000", "MAX_SYNTHETIC_STREAMS"]),
    (["report", "confusion", "--synthetic", "3", "--seed", "-1"], ["--seed must be >= 0"]),
    (["teleop", "pick", "--input", "simulated", "--attempts", "5000", "--no-register"], ["MAX_REPEATS"]),
    (["teleop", "pick", "--input", "simulated", "--seed", "-1", "--no-register"], ["--seed must be >= 0"]),
]


@pytest.mark.parametrize("argv, needles", CASES, ids=[" ".join(c[0][:4]) for c in CASES])
def test_counts_are_bounded_before_any_work(tmp_path, argv, needles):
    _refused(tmp_path, argv, *needles)


def test_an_output_folder_that_cannot_be_made_is_refused_before_the_work(tmp_path):
    """``report confusion --out`` failed with exit 1 after fitting and reporting; ``report run --out`` too."""
    (tmp_path / "afile").write_text("x")
    _refused(tmp_path, ["report", "confusion", "--synthetic", "30", "--out", "afile"], "--out afile is a file")
    _refused(tmp_path, ["report", "confusion", "--synthetic", "30", "--out", "afile/sub"], "cannot write there")
    assert (tmp_path / "afile").read_text() == "x"


def test_teleop_out_is_checked_before_the_attempt(tmp_path):
    """A simulated attempt ran to its end before ``--out`` under a file failed with exit 1."""
    (tmp_path / "afile").write_text("x")
    _refused(
        tmp_path, ["teleop", "pick", "--input", "simulated", "--no-register", "--out", "afile/npz"], "--out afile/npz"
    )
