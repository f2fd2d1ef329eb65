"""End to end in the PyBullet worlds: the tiny whole loop, the CLI, Ray vs local processes."""

from __future__ import annotations

import json

import pytest

from cogskills.cli import main
from missions.campaigns import pick_specs, run_autonomy, run_episodes, valve_specs
from tests._loop import TINY


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("autonomy")
    summary = run_autonomy(out, scale=TINY, workers=2, progress=False)
    return out, summary


def test_tiny_whole_loop_writes_the_report(tiny_run):
    out, s = tiny_run
    for name in (
        "index.md",
        "index.html",
        "autonomy.json",
        "episodes.json",
        "valve_success.png",
        "pick_success.png",
        "valve_none_pdmp.png",
    ):
        assert (out / name).exists(), name
    assert set(s["valve"]) == {"pdmp", "single"}
    assert set(s["valve"]["pdmp"]) == {"none", "high"}
    # seed 0 measured 1.0 both: each demonstrated cell picked, the empty cell answered from a
    # neighbour and picked; one of the two demonstrated cells may fail, the one empty cell may not
    assert s["pick"]["demonstrated"] >= 0.5 and s["pick"]["fallback"] == 1.0
    assert {"action", "object", "grasp", "phase"} <= set(s["precision"])
    # held-out teacher streams, pooled (measured: object, grasp 1.0; phase 0.918)
    assert s["precision"]["object"] >= 0.9 and s["precision"]["grasp"] >= 0.9 and s["precision"]["phase"] >= 0.85
    # per task family, the action given and the single-state variables left out (measured, seed 0:
    # filtered phase 0.97 pick-up, 0.87 valve)
    fam = s["precision_per_family"]
    assert set(fam) == {"pick-up", "valve-turn"}
    assert (
        set(fam["valve-turn"]["left_out"]) == {"action", "grasp", "object"} and "action" in fam["pick-up"]["left_out"]
    )
    assert fam["pick-up"]["filtered"]["phase"] >= 0.9 and fam["valve-turn"]["filtered"]["phase"] >= 0.8
    # the robot's own streams against the teacher's labels of the same ticks (measured: phase 0.82
    # in the 4 valve episodes, 0.60 in the 3 picks, whose filtered phase lags the distance rule)
    rs = s["precision_robot_streams"]
    assert rs["valve-turn"]["episodes"] == 4 and rs["pick-up"]["episodes"] == 3
    assert rs["valve-turn"]["precision"]["phase"] >= 0.7 and rs["pick-up"]["precision"]["phase"] >= 0.5
    eps = json.loads((out / "episodes.json").read_text())
    assert len(eps) == s["episodes"] == 4 + 3  # valve: 2 levels x 2 strategies; pick: 3 cells
    fb = [e for e in eps if e.get("fallback_cell")]
    assert fb and all(a["fallback"] for e in fb for a in e["answers"])
    md = (out / "index.md").read_text()
    assert "Table I" in md and "fallback cells" in md
    # every episode left its log; a few of them are replayed into the index
    assert len(list((out / "logs").glob("*.npz"))) >= len(eps)
    assert s["replays"] and "## Run replays" in md
    for rp in s["replays"]:
        assert (out / rp["md"]).exists() and (out / rp["png"]).exists() and rp["md"] in md
    assert set(s["precision_filtered"]) >= {"action", "object", "grasp", "phase"}
    assert "| variable | per frame | filtered |" in md
    first = s["replays"][0]["md"]
    assert f'<a href="{first}">' in (out / "index.html").read_text()
    # the trained valve skill turned the valve at least once in calm water
    assert any(e["success"] for e in eps if e["task"] == "valve" and e["level"] == "none")


def test_cli_train_and_run(tiny_run, capsys):
    out, _ = tiny_run
    db = f"sqlite:///{out / 'cogskills.db'}"
    assert main(["train", "--db", db, "--no-progress"]) == 0
    assert "trained generation 2" in capsys.readouterr().out
    assert (
        main(
            [
                "run",
                "valve",
                "--db",
                db,
                "--valves",
                "1",
                "--levels",
                "none",
                "--turns",
                "1",
                "--strategies",
                "pdmp",
                "--workers",
                "1",
                "--json",
                "--no-progress",
                "--logs",
                str(out / "logs"),
                "--force",  # the main job's logs folder holds a log of the same name
            ]
        )
        == 0
    )
    table = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert set(table) == {"pdmp"} and set(table["pdmp"]) == {"none"}
    assert list((out / "logs").glob("valve_pdmp_none_*.npz"))


def test_cli_bad_input(tiny_run, capsys):
    out, _ = tiny_run
    db = f"sqlite:///{out / 'cogskills.db'}"
    assert main(["run", "pick", "--db", db, "--cells", "pick-up/box", "--no-progress"]) == 2
    assert "--cells must look like" in capsys.readouterr().err
    assert main(["run", "valve", "--db", db, "--seeds", "x", "--no-progress"]) == 2


def test_same_seeds_same_results_on_ray_and_processes(tiny_run):
    ray = pytest.importorskip(
        "ray", reason="ray is not installed: pip install 'cogskills[ray]' to run the Ray campaign test"
    )
    out, _ = tiny_run
    db = f"sqlite:///{out / 'cogskills.db'}"
    specs = pick_specs([3], cells=[("pick-up", "box", "top")], attempts=2)
    local = run_episodes(specs, db, workers=2)
    on_ray = run_episodes(specs, db, ray="local")
    assert not ray.is_initialized()
    for a, b in zip(local, on_ray):
        a.pop("wall_s"), b.pop("wall_s")
        assert a == b


def test_reach_mode_reaches_the_episode_specs():
    specs = valve_specs([0], strategies=("single",), valves=(1,), turns=1, levels=("none",), reach_mode="dmp")
    assert [sp["reach_mode"] for sp in specs] == ["dmp"]
    guarded = valve_specs([0], strategies=("single",), valves=(1,), turns=1, levels=("none",))
    assert guarded[0]["world_seed"] == specs[0]["world_seed"], "both reach modes meet the same worlds"
    from cogskills import ValidationError

    with pytest.raises(ValidationError, match="unknown reach_mode 'open'"):
        valve_specs([0], reach_mode="open")


def test_an_exported_valve_run_is_the_urdf_posed_where_the_robot_was(tiny_run, tmp_path):
    """A real run log: its URDF, the tree from it, and the tool tip where the log's end-effector pose is."""
    import numpy as np

    from cogskills.execution import RunLog
    from cogskills.reports import export_run
    from scenarios._urdf import urdf_path
    from tests.reports.test_export import _rot, read_mcap
    from tests.reports.test_export_foxglove import _in_world, _matrix

    out, _ = tiny_run
    stem = sorted((out / "logs").glob("valve_pdmp_none_*.npz"))[0].with_suffix("")
    log = RunLog.load(stem)
    assert log.meta["robot_description"]["urdf"] == urdf_path("vgripper_ft").read_text()
    got, _ = read_mcap(export_run(stem, tmp_path / "v.mcap", "mcap").path)
    ((_, urdf),) = got["/robot_description"]
    assert urdf.data == log.meta["robot_description"]["urdf"]
    ((_, static),) = got["/tf_static"]
    fixed = {tr.child_frame_id: (tr.header.frame_id, _matrix(tr.transform)) for tr in static.transforms}
    a = log.arrays()
    ok = np.flatnonzero(np.all(np.isfinite(a["ee_pose"]), axis=1))
    tfs = got["/tf"]
    assert len(tfs) == len(log)
    for k in ok[:: max(1, len(ok) // 25)]:
        edges = {
            **fixed,
            **{tr.child_frame_id: (tr.header.frame_id, _matrix(tr.transform)) for tr in tfs[k][1].transforms},
        }
        tip = _in_world(edges, "tool_tip")
        # the logged end-effector pose is the navigation estimate composed with the encoders' kinematics
        np.testing.assert_allclose(tip[:3, 3], a["ee_pose"][k, :3], atol=1e-6)
        np.testing.assert_allclose(tip[:3, :3], _rot(a["ee_pose"][k, 3:6]), atol=1e-6)
    assert got["/cogskills/current"] and all(np.all(np.isfinite(m.data)) for _, m in got["/cogskills/current"])
    # the robot's own sensing: a scan per tick in its frame on the vehicle, a marker per logged detection
    assert fixed["laser"][0] == "vehicle" and len(got["/cogskills/laser"]) == len(log)
    assert {m.header.frame_id for _, m in got["/cogskills/laser"]} == {"laser"}
    n_det = int(np.all(np.isfinite(a["detection"][:, :7]), axis=1).sum())
    assert 0 < n_det == sum(len(m.markers) for _, m in got["/cogskills/detections"])
