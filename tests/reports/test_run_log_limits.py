"""Run logs are read within the limit table (cogskills._limits), as the importers read demonstrations.

Every case runs the installed ``cogskills`` console script in a subprocess, the
way a user meets it: a hostile log is refused with exit 2 and one line naming
the limit, within a bounded peak memory (measured per child process), and
nothing is created; a fault that is not the input's (a full disk) exits 1 and
leaves nothing behind.  ``export`` streams its messages to the writer, so its
memory does not grow with the length of the log.
"""

from __future__ import annotations

import json
import math
import os
import resource
import subprocess
from pathlib import Path

import numpy as np
import pytest

from cogskills.execution import RunLog
from cogskills.execution._log import CHANNELS
from cogskills.reports import run_markdown, run_summary
from tests.io._io_inputs import COGSKILLS, run_measured, write_lying_npz, write_npz_bomb

MB = 1 << 20
RUN_JSON = {"schema_version": 1, "meta": {"action": "valve-turn"}, "events": [], "outcome": {}}


def _json(stem: Path, doc: object | str) -> None:
    stem.with_suffix(".json").write_text(doc if isinstance(doc, str) else json.dumps(doc))


def _small_npz(stem: Path, n: int = 3) -> None:
    np.savez(stem.with_suffix(".npz"), t=np.arange(n, dtype=float)[:, None] * 0.1, phase=np.zeros((n, 1)))


def _listing(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name not in (".out", ".err", ".rss"))


def _refused(tmp_path: Path, argv: list[str], *needles: str, peak_mb: int = 300) -> str:
    """Run the console script: exit 2, one line holding every needle, bounded memory, nothing created."""
    before = _listing(tmp_path)
    rc, out, err, peak = run_measured([str(COGSKILLS), *argv], tmp_path, timeout=60)
    assert rc == 2, (rc, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])
    assert peak < peak_mb * MB, peak / MB
    assert _listing(tmp_path) == before
    return lines[0]


COMMANDS = [
    pytest.param(lambda stem, tmp: ["export", str(stem), str(tmp / "o.mcap")], id="export"),
    pytest.param(lambda stem, tmp: ["report", "run", str(stem)], id="report-run"),
]


@pytest.mark.parametrize("argv", COMMANDS)
def test_a_zip_bomb_run_log_is_refused_before_inflating(tmp_path, argv):
    """2 MB on disk, 2 GiB inflated: both readers went to 2.8 GB and exit 1 (MemoryError)."""
    stem = tmp_path / "bomb"
    write_npz_bomb(stem.with_suffix(".npz"), 2048)
    _json(stem, RUN_JSON)
    _refused(tmp_path, argv(stem, tmp_path), "array x (2.0 MiB in the archive) needs 2.0 GiB", "MAX_INPUT_BYTES")


@pytest.mark.parametrize("argv", COMMANDS)
def test_a_lying_npy_header_in_a_run_log_is_a_clear_error(tmp_path, argv):
    """A header claiming 2**40 rows: exit 1 "Unable to allocate 16 TiB" before."""
    stem = tmp_path / "lie"
    write_lying_npz(stem.with_suffix(".npz"), (2**40, 2))
    _json(stem, RUN_JSON)
    _refused(tmp_path, argv(stem, tmp_path), "array x is damaged: its header declares shape (1099511627776, 2)")


BAD_JSON = [
    pytest.param("[" * 100_000 + "]" * 100_000, "MAX_JSON_DEPTH", id="nested-100000-deep"),
    pytest.param(json.dumps(RUN_JSON).replace("{}", "[" * 33 + "]" * 33), "MAX_JSON_DEPTH", id="nested-34-deep"),
    pytest.param({**RUN_JSON, "schema_version": "abc"}, "schema_version must be a whole number", id="schema-abc"),
    pytest.param({**RUN_JSON, "events": [{"t": 1e300, "event": "phase"}]}, "MAX_TIME_S", id="event-at-1e300"),
    pytest.param(
        json.dumps(RUN_JSON).replace('"events": []', '"events": [{"t": ' + "1" * 4000 + ', "event": "x"}]'),
        "MAX_NUMBER_CHARS",
        id="4000-digit-time",
    ),
    pytest.param(
        json.dumps(RUN_JSON).replace('"meta": {', '"meta": {"n": ' + "9" * 5000 + ", "),
        "MAX_NUMBER_CHARS",
        id="5000-digit-number",
    ),
    pytest.param({**RUN_JSON, "outcome": [1, 2]}, "is not a run log", id="outcome-not-an-object"),
]


@pytest.mark.parametrize("doc, needle", BAD_JSON)
@pytest.mark.parametrize("argv", COMMANDS)
def test_bad_run_log_json_exits_2(tmp_path, argv, doc, needle):
    stem = tmp_path / "run"
    _small_npz(stem)
    _json(stem, doc)
    _refused(tmp_path, argv(stem, tmp_path), needle)


def test_a_run_log_json_over_its_size_limit_is_refused_unread(tmp_path):
    stem = tmp_path / "big"
    _small_npz(stem)
    with open(stem.with_suffix(".json"), "wb") as fh:
        fh.truncate(65 * MB)  # sparse: 65 MiB declared, nothing written
    _refused(tmp_path, ["report", "run", str(stem)], "MAX_JSON_BYTES", "64.0 MiB")


def test_tick_times_beyond_the_limit_are_refused(tmp_path):
    stem = tmp_path / "far"
    np.savez(stem.with_suffix(".npz"), t=np.array([[0.0], [1e12]]), phase=np.zeros((2, 1)))
    _json(stem, RUN_JSON)
    _refused(tmp_path, ["export", str(stem), str(tmp_path / "o.mcap")], "MAX_TIME_S")


def test_channels_of_the_wrong_width_or_dtype_are_refused(tmp_path):
    stem = tmp_path / "w"
    np.savez(stem.with_suffix(".npz"), t=np.zeros((2, 1)), vehicle_pose=np.zeros((2, 2)))
    _json(stem, RUN_JSON)
    _refused(tmp_path, ["export", str(stem), str(tmp_path / "o.mcap")], "channel 'vehicle_pose'", "(ticks, 6)")
    np.savez(stem.with_suffix(".npz"), t=np.zeros((2, 1)), phase=np.array([["a"], ["b"]]))
    _refused(tmp_path, ["report", "run", str(stem)], "channel 'phase'")


def test_an_existing_out_is_refused_before_the_log_is_read(tmp_path):
    """The OUT check comes first: a long or broken log is never read for an export that cannot be written."""
    stem = tmp_path / "run"
    np.savez(stem.with_suffix(".npz"), t=np.array([[0.0], [2.0], [1.0]]), phase=np.zeros((3, 1)))
    _json(stem, RUN_JSON)
    (tmp_path / "o.mcap").write_bytes(b"mine")
    _refused(tmp_path, ["export", str(stem), str(tmp_path / "o.mcap")], "OUT", "o.mcap exists")
    (tmp_path / "afile").write_text("x")
    _refused(tmp_path, ["export", str(stem), str(tmp_path / "afile" / "o.mcap")], "cannot write there")
    assert (tmp_path / "o.mcap").read_bytes() == b"mine"


# ---------------------------------------------------------------- streaming
def _long_log(stem: Path, n: int) -> None:
    """A saved log of ``n`` ticks with every channel filled."""
    rng = np.random.default_rng(0)
    log = RunLog({"action": "valve-turn"})
    for k, w in CHANNELS.items():
        log._rows[k] = [rng.normal(size=(n, w))]
    log._rows["t"] = [np.arange(n, dtype=float)[:, None] * 0.1]
    log._rows["phase"] = [np.repeat([0.0, 1.0, 2.0], -(-n // 3))[:n, None]]
    log._rows["phase_filtered"] = [np.zeros((n, 1))]
    log.save(stem)


def test_export_streams_its_messages(tmp_path):
    """14 kB a tick were held before the first was written (a 0.5 MB log took 1.56 GB); now a
    tenfold longer log costs little more than its arrays."""
    peaks = {}
    for n in (1_500, 15_000):
        stem = tmp_path / f"long{n}"
        _long_log(stem, n)
        rc, _, err, peak = run_measured(
            [str(COGSKILLS), "export", str(stem), str(tmp_path / f"o{n}.mcap")], tmp_path, timeout=300
        )
        assert rc == 0, err
        peaks[n] = peak
    grew = peaks[15_000] - peaks[1_500]
    assert grew < 60 * MB, (grew / MB, {k: v / MB for k, v in peaks.items()})


@pytest.mark.parametrize("fmt, out", [("rosbag2", "bag"), ("mcap", "o.mcap")])
def test_a_full_disk_is_not_the_inputs_fault(tmp_path, fmt, out):
    """Writing fails part way (RLIMIT_FSIZE stands in for a full disk): exit 1, one line saying why,
    nothing partial left beside OUT."""
    stem = tmp_path / "logs" / "run"
    stem.parent.mkdir()
    _long_log(stem, 1_500)
    dest = tmp_path / "dest"
    dest.mkdir()

    def small_files() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (256 * 1024, 256 * 1024))

    p = subprocess.run(
        [str(COGSKILLS), "export", str(stem), str(dest / out), "--format", fmt],
        capture_output=True,
        text=True,
        timeout=300,
        preexec_fn=small_files,
        env={**os.environ, "PYTHONDONTWRITEBYTECODE": "1"},
    )
    assert p.returncode == 1, (p.returncode, p.stderr)
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in p.stderr, p.stderr
    assert lines[0].startswith("cogskills export: failed: ") and "writing failed" in lines[0], lines[0]
    assert list(dest.iterdir()) == []


# ---------------------------------------------------------------- the replay agrees with the run
def _valve_like_log() -> RunLog:
    """Approach, then a look of 1 s before the reach (no ticks while looking), then the reach until
    an abort one tick after the last tick."""
    log = RunLog({"action": "valve-turn", "object": None, "grasp": None})
    log.event(0.0, "phase", phase="approach")
    for k in range(11):
        log.tick(t=0.1 * k, phase=0)
    log.event(2.0, "phase", phase="reach")
    for k in range(10):
        log.tick(t=2.1 + 0.1 * k, phase=1)
    log.event(3.1, "abort", reason="time limit", phase="reach")
    log.outcome = {"completed": False, "reason": "time limit", "end_time": 3.1}
    return log


def test_the_replay_and_the_outcome_give_the_same_phase_times(tmp_path):
    log = _valve_like_log()
    s = run_summary(log)
    assert log.phase_seconds() == {
        "approach": pytest.approx(2.0),
        "reach": pytest.approx(1.1),
        "manipulation": 0,
    }
    assert {k: v["seconds"] for k, v in s["phases"].items()} == {
        "approach": pytest.approx(2.0),
        "reach": pytest.approx(1.1),
    }
    assert s["duration_s"] == pytest.approx(3.1)


def test_an_executor_run_reports_the_phase_times_its_replay_shows(tmp_path):
    import trainers
    from cogskills.execution import Executor
    from cogskills.memory import SkillMemory
    from cogskills.testing import KinematicRobot, demo_set

    with SkillMemory(f"sqlite:///{tmp_path / 'm.db'}") as m:
        m.register(demo_set(0))
        trainers.train(m, n_gaussians=6)
        robot = KinematicRobot(target=(0.6, 0.0, -0.4), vehicle=(0.0, 0.0, 0.0, 0.0))
        res = Executor(robot, m, action="pick-up", object="vessel", grasp="top").run()
    res.log.save(tmp_path / "run")
    s = run_summary(RunLog.load(tmp_path / "run"))  # from the saved log alone
    for name, p in s["phases"].items():
        assert p["seconds"] == pytest.approx(res.phase_times[name], abs=1e-9), name
    assert sum(res.phase_times.values()) == pytest.approx(s["duration_s"])
    starts = [e["t"] for e in res.log.events if e["event"] == "phase"]
    assert res.phase_times["approach"] == pytest.approx(starts[1] - starts[0])
    assert res.phase_times["reach"] == pytest.approx(starts[2] - starts[1])  # the look before the grasp counts


def test_the_replay_header_never_prints_none():
    md = run_markdown(run_summary(_valve_like_log()), title="r")
    header = md.splitlines()[2]
    assert "None" not in header and header.startswith("valve-turn / (interpreted) / (interpreted): "), header
    assert not math.isnan(run_summary(_valve_like_log())["duration_s"])


def test_export_run_api_page_gives_format_no_default():
    """The API page (mkdocstrings, numpy docstrings) read ``{"mcap", "rosbag2"}`` as defaulting to mcap."""
    griffe = pytest.importorskip("griffe")
    root = Path(__file__).parents[2]
    fn = griffe.load("cogskills.reports._export", search_paths=[str(root)])["export_run"]
    sections = griffe.Docstring(fn.docstring.value, parent=fn, parser=griffe.Parser.numpy).parse()
    (params,) = [s for s in sections if s.kind.value == "parameters"]
    (fmt,) = [p for p in params.value if p.name == "format"]
    assert fmt.default is None and str(fmt.annotation) == "str"
