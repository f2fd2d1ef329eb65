"""Campaign commands check every input, output path and the memory before the first episode,
and count faults that are not the robot's apart from its failures."""

from __future__ import annotations

import json
import os
import resource
import shutil
import sqlite3
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cogskills import Context, Demonstration
from cogskills.cli import main
from cogskills.execution import MANIFEST_NAME, TrainingManifest
from cogskills.memory import SkillMemory
from cogskills.reports import count_errors, pick_table, provenance, success_rate, valve_table
from cogskills.skills import AttractorDMP
from missions.campaigns import md_text, parse_seeds, write_index

SCRIPT = shutil.which("cogskills", path=str(Path(sys.executable).parent))


#: one valve episode of the single strategy (calm water, valve 1, one turn)
ONE_VALVE_EPISODE = (
    "run",
    "valve",
    "--valves",
    "1",
    "--levels",
    "none",
    "--turns",
    "1",
    "--strategies",
    "single",
    "--no-progress",
)


def _shell(*argv: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    proc = subprocess.run(
        [SCRIPT or "cogskills", *argv],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=120,
        stdin=subprocess.DEVNULL,
        env={**os.environ, "MPLBACKEND": "Agg"},
    )
    assert "Traceback" not in proc.stderr, proc.stderr
    return proc


def _fake_training(path: Path) -> str:
    """A memory holding one valve skill and a manifest that lists it (no simulation needed)."""
    t = np.linspace(0.0, 2.0, 41)
    x = np.column_stack([np.sin(t), np.cos(t)])
    demo = Demonstration(t, x, action="valve-turn", object="valve", grasp="front")
    dmp = AttractorDMP(n_gaussians=5, kp_min=20.0, kp_max=60.0).fit([demo])
    url = f"sqlite:///{path}"
    with SkillMemory(url) as m:
        sid = m.store(dmp, Context("valve-turn", "valve", "front", "approach"))
        m.store_named(
            MANIFEST_NAME,
            TrainingManifest(1, [{"key": ["valve-turn", "valve", "front", "approach"], "kind": "dmp", "id": sid}], {}),
        )
    return url


def test_reversed_and_absurd_seed_ranges_are_refused_at_once(tmp_path: Path) -> None:
    proc = _shell("run", "valve", "--seeds", "3-1", "--db", f"sqlite:///{tmp_path / 'none.db'}", cwd=tmp_path)
    assert proc.returncode == 2 and "reversed" in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    proc = _shell("run", "valve", "--seeds", "0-100000000", cwd=tmp_path)
    assert proc.returncode == 2 and "at most 1000" in proc.stderr
    assert resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss < max(before, 1) + 1_000_000  # KiB: < 1 GiB
    assert not (tmp_path / "cogskills.db").exists(), "a refused command creates no database"
    with pytest.raises(Exception, match="non-negative"):
        parse_seeds("1,-3")


def test_output_paths_are_checked_before_the_memory_and_any_episode(tmp_path: Path) -> None:
    db = f"sqlite:///{tmp_path / 'none.db'}"
    proc = _shell("run", "pick", "--db", db, "--out", str(tmp_path / "missing" / "c.json"), cwd=tmp_path)
    assert proc.returncode == 2 and "does not exist" in proc.stderr
    (tmp_path / "afile").write_text("x")
    proc = _shell("run", "pick", "--db", db, "--logs", str(tmp_path / "afile"), cwd=tmp_path)
    assert proc.returncode == 2 and "--logs" in proc.stderr and "is a file" in proc.stderr
    proc = _shell("run", "pick", "--db", db, "--out", str(tmp_path), cwd=tmp_path)
    assert proc.returncode == 2 and "is a directory" in proc.stderr


def test_an_untrained_memory_is_refused_before_the_first_episode(tmp_path: Path) -> None:
    db = tmp_path / "m.db"
    with SkillMemory(f"sqlite:///{db}"):
        pass
    proc = _shell("run", "valve", "--db", f"sqlite:///{db}", "--no-progress", cwd=tmp_path)
    assert proc.returncode == 2 and "no trained models" in proc.stderr


def test_a_corrupt_skill_is_found_before_the_first_episode(tmp_path: Path) -> None:
    url = _fake_training(tmp_path / "m.db")
    con = sqlite3.connect(tmp_path / "m.db")
    row = con.execute("select rowid, data from skill_arrays limit 1").fetchone()
    data = bytearray(row[1])
    data[len(data) // 2] ^= 0xFF
    con.execute("update skill_arrays set data = ? where rowid = ?", (bytes(data), row[0]))
    con.commit()
    con.close()
    proc = _shell(*ONE_VALVE_EPISODE, "--db", url, cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1


def test_episode_faults_are_counted_apart_and_fail_the_command(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    url = _fake_training(tmp_path / "m.db")
    import scenarios

    def broken(name: str, **kw: object) -> object:
        raise OSError("simulated: the physics server is gone")

    monkeypatch.setattr(scenarios, "load", broken)
    out = tmp_path / "c.json"
    rc = main([*ONE_VALVE_EPISODE, "--db", url, "--workers", "1", "--out", str(out), "--json"])
    assert rc == 1
    err = capsys.readouterr().err
    assert "1 of 1 episodes ended in an error" in err and "physics server is gone" in err
    saved = json.loads(out.read_text())
    assert saved["errors"] == 1 and saved["table"] == {"single": {}}


def test_tables_leave_errors_out_and_stay_strict_json() -> None:
    res = [
        {"task": "pick", "action": "pick-up", "object": "box", "grasp": "top", "success": True},
        {
            "task": "pick",
            "action": "pick-up",
            "object": "box",
            "grasp": "top",
            "success": False,
            "error": "OSError: disk",
        },
    ]
    t = pick_table(res)
    assert t["cells"] == {"pick-up/box/top": 1.0} and t["fallback"] is None and count_errors(res) == 1
    json.dumps(t, allow_nan=False)
    v = valve_table([{"strategy": "pdmp", "level": "high", "success": False, "error": "x"}])
    assert v == {"pdmp": {}}


def test_the_index_escapes_every_label(tmp_path: Path) -> None:
    evil = "<script>alert(1)</script>"
    summary = {
        "demonstrations": {"registered": 1},
        "training": {"models": 1},
        "episodes": 1,
        "errors": 0,
        "episodes_per_minute": 1.0,
        "valve": {evil: {"none": 1.0}},
        "pick": {"cells": {f"pick-up/{evil}/top": 1.0}, "demonstrated": 1.0, "fallback": None},
        "precision": {"object": 0.5},
        "precision_per_frame": {"object": 0.5},
        "precision_filtered": {},
        "replays": [{"title": evil, "reason": evil, "md": f"replay/{evil}.md", "png": f"replay/{evil}.png"}],
        "abort_reasons": {f"pick: {evil}": 1},
    }
    md, page = write_index(tmp_path, summary, [], [])
    for path in (md, page):
        assert "<script>" not in path.read_text(), path.name
    assert "&lt;script&gt;" in page.read_text()
    assert (tmp_path / "style.css").exists() and 'href="style.css"' in page.read_text()
    assert "http://" not in page.read_text() and "https://" not in page.read_text(), "the page works offline"
    assert md_text("a|b<c") == "a\\|b&lt;c"


def test_the_index_shows_counts_intervals_provenance_and_lasa(tmp_path: Path) -> None:
    five_of_six = success_rate([True] * 5 + [False])
    summary = {
        "demonstrations": {"registered": 1},
        "training": {"models": 1},
        "episodes": 6,
        "errors": 0,
        "episodes_per_minute": 1.0,
        "valve": {"pdmp": {"high": 5 / 6}},
        "pick": {"cells": {"pick-up/box/top": 5 / 6}, "demonstrated": 5 / 6, "fallback": None},
        "precision": {"object": 0.95},
        "precision_per_frame": {"object": 0.95},
        "precision_filtered": {},
        "counts": {
            "valve": {"pdmp": {"high": five_of_six}},
            "pick": {"cells": {"pick-up/box/top": five_of_six}, "demonstrated": five_of_six, "fallback": None},
            "precision_per_frame": {
                "object": {"successes": 95, "trials": 100, "rate": 0.95, "ci95": None, "streams": 2}
            },
            "precision_filtered": {},
        },
        "provenance": provenance({"base": 7, "campaign_worlds": [7, 8, 9, 10, 11]}),
        "lasa": {
            "shape": "Angle",
            "n_demos": 7,
            "models": {"gmr": {"median_rmse": 3.0, "mean_rmse": 3.1, "median_final": 0.3, "n_components": 6}},
            "definition": "in-sample",
            "figure": "lasa_Angle.png",
        },
        "replays": [{"title": "t", "reason": "r", "html": "replay/x.html", "md": "replay/x.md", "png": "replay/x.png"}],
        "abort_reasons": {},
    }
    md, page = write_index(tmp_path, summary, [], [])
    html_text, md_text_ = page.read_text(), md.read_text()
    assert '83.3 % <span class="n">(5 / 6)</span>' in html_text and "95 % CI 43.6&ndash;97.0 %" in html_text
    assert '83 % <span class="n">(5 / 6)</span>' in html_text, "the pick cells too"
    assert "83.3 % (5 / 6; 95 % CI 43.6-97.0 %)" in md_text_
    assert "95.00 % (95 / 100 frames, 2 streams)" in html_text and "95.00 % (95 / 100 frames, 2 streams)" in md_text_
    prov = summary["provenance"]
    assert (prov["commit"] or "not a checkout") in html_text and "seed 7" in html_text
    assert "7-11 (5 seeds)" in html_text, "a block of consecutive seeds is shown as a range"
    assert f"<td>scipy</td><td>{prov['versions']['scipy']}</td>" in html_text
    assert 'id="lasa"' in html_text and 'src="lasa_Angle.png"' in html_text and "## LASA Angle" in md_text_
    assert 'href="replay/x.html"' in html_text and "[replay/x.html](replay/x.html)" in md_text_
