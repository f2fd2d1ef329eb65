"""Replaying saved runs: ``cogskills.reports.run_summary`` / ``plot_run`` / ``run_html`` and ``cogskills report run``."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from cogskills.cli import main
from cogskills.execution import Executor, RunLog
from cogskills.reports import plot_run, run_html, run_markdown, run_summary
from cogskills.testing import KinematicRobot


def _hand_made_log() -> RunLog:
    """Ten ticks at 0.5 s: 4 approach (filtered agrees on 3), 6 reach (filtered unknown on 2)."""
    log = RunLog({"action": "pick-up", "object": "box", "grasp": "top"})
    executed = [0, 0, 0, 0, 1, 1, 1, 1, 1, 1]
    filtered = [0, 0, 1, 0, 1, 1, math.nan, math.nan, 0, 1]
    for k, (p, f) in enumerate(zip(executed, filtered)):
        log.tick(
            t=0.5 * k,
            phase=p,
            phase_filtered=f,
            wrench=[0, 0, 2.0 * k, 0, 0, 0],
            cmd_vehicle=[0.3, 0.4, 0, 0],
            cmd_ee=[0.0, 0.0, 0.05, 0],
        )
    log.event(
        0.0,
        "memory",
        requested=["pick-up", "box", "top", "approach"],
        key=["pick-up", "stone", "top", "approach"],
        kind="gmm",
        fallback=True,
    )
    log.event(2.0, "phase", phase="reach")
    log.outcome = {"completed": False, "reason": "time limit of phase reach (45 s)"}
    return log


def test_summary_counts_what_the_log_holds():
    s = run_summary(_hand_made_log())
    assert s["ticks"] == 10 and s["duration_s"] == pytest.approx(4.5)
    assert s["phases"]["approach"]["ticks"] == 4
    assert s["phases"]["approach"]["seconds"] == pytest.approx(2.0)
    assert s["phases"]["approach"]["filtered_agrees"] == pytest.approx(3 / 4)
    assert s["phases"]["reach"]["filtered_agrees"] == pytest.approx(3 / 4)  # the two NaN ticks left out
    assert "manipulation" not in s["phases"]
    assert s["memory"][0]["fallback"] and s["memory"][0]["key"][1] == "stone"
    assert s["events"] == {"memory": 1, "phase": 1}
    assert s["max_set_point"]["vehicle_m_s"] == pytest.approx(0.5)
    assert s["max_force"] == pytest.approx(18.0)
    md = run_markdown(s, title="t1")
    assert "time limit of phase reach" in md and "| approach | 2.0 | 4 | 75.0 % |" in md
    json.dumps(s)  # JSON-able


def test_a_real_run_replays_and_plots(memory, tmp_path):
    robot = KinematicRobot(target=(0.6, 0.0, -0.4), vehicle=(0.0, 0.0, 0.0, 0.0))
    res = Executor(robot, memory, action="pick-up", object="vessel", grasp="top").run()
    res.log.save(tmp_path / "logs" / "run_a")
    back = RunLog.load(tmp_path / "logs" / "run_a")
    s = run_summary(back)
    assert s["outcome"]["reason"] == res.reason
    assert [m["key"][3] for m in s["memory"]] == [a["key"][3] for a in res.answers]
    assert all(m["fallback"] for m in s["memory"]), "the vessel cell is empty: every answer by fallback"
    starts = [(e["phase"], e["t"]) for e in back.events if e["event"] == "phase"]
    t_end = float(back.arrays()["t"][-1, 0]) + 0.1
    for (name, t0), (_, t1) in zip(starts, [*starts[1:], (None, t_end)]):
        # the phase lasted from its entry event to the next one (one tick of slack at either end)
        assert s["phases"][name]["seconds"] == pytest.approx(t1 - t0, abs=0.101)
    png = plot_run(back, tmp_path / "run_a.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"

    out = tmp_path / "replay"
    assert main(["report", "run", str(tmp_path / "logs"), "--out", str(out)]) == 0
    assert (out / "run_a.md").read_text().startswith("# run_a")
    assert (out / "run_a.png").stat().st_size > 1000
    page = (out / "run_a.html").read_text()
    assert '<img src="run_a.png"' in page and 'href="run_a.md"' in page, "the HTML replay shows its figure"
    assert res.reason in page and "http://" not in page and "https://" not in page


def test_the_html_replay_escapes_what_the_log_holds():
    log = _hand_made_log()
    evil = "<script>alert(1)</script>"
    log.meta["object"] = evil
    log.outcome = {"completed": False, "reason": evil}
    page = run_html(run_summary(log), title=evil, png="x.png", back="../index.html")
    assert "<script>" not in page and page.count("&lt;script&gt;") >= 3
    assert 'href="../index.html"' in page and "<style>" in page, "one file: its stylesheet inlined"
    assert "| approach |" not in page and "<td>approach</td>" in page


def test_report_run_json_and_errors(tmp_path, capsys):
    _hand_made_log().save(tmp_path / "x")
    assert main(["report", "run", str(tmp_path / "x.json"), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["x"]["ticks"] == 10
    assert main(["report", "run", str(tmp_path / "nothing")]) == 2
    assert "no run log there" in capsys.readouterr().err
    (tmp_path / "empty").mkdir()
    assert main(["report", "run", str(tmp_path / "empty")]) == 2
    assert "holds no run logs" in capsys.readouterr().err
    np.savez(tmp_path / "y.npz", t=np.zeros((1, 1)))
    (tmp_path / "y.json").write_text(json.dumps({"schema_version": 99}))
    assert main(["report", "run", str(tmp_path / "y")]) == 2
    assert "newer than this cogskills" in capsys.readouterr().err
