"""Every command that writes files, as a user runs it: the installed ``cogskills`` in a subprocess.

The rule (docs/reliability.md): nothing outside the output is touched. A
symbolic link named like an output is refused, never followed; an existing
output is replaced only with ``--force`` and only when it is what the
command writes; a failure leaves no partial file or empty folder.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from tests._doubles import short_run_log
from tests.memory._cli import cli, refused, succeeded

PRECIOUS = "precious: not written by cogskills\n"


@pytest.fixture
def stem(tmp_path: Path) -> Path:
    short_run_log().save(tmp_path / "logs" / "run_a")
    return tmp_path / "logs" / "run_a"


def _victim(tmp_path: Path) -> Path:
    v = tmp_path / "victim.txt"
    v.write_text(PRECIOUS)
    return v


def _tree(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


# --------------------------------------------------------------------------- export
def test_export_rosbag2_force_never_deletes_a_folder_that_is_not_its_bag(stem: Path, tmp_path: Path) -> None:
    proj = tmp_path / "proj"
    (proj / "src").mkdir(parents=True)
    (proj / "src" / "main.c").write_text("code\n")
    (proj / "metadata.yaml").write_text("name: x\n")
    refused(cli("export", str(stem), str(proj), "--format", "rosbag2", "--force"), "proj", "not a rosbag2 bag")
    assert (proj / "src" / "main.c").read_text() == "code\n"
    assert _tree(proj) == ["metadata.yaml", "src", "src/main.c"]
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".partial")]


def test_export_rosbag2_force_replaces_its_own_bag(stem: Path, tmp_path: Path) -> None:
    bag = tmp_path / "bag"
    succeeded(cli("export", str(stem), str(bag), "--format", "rosbag2"))
    refused(cli("export", str(stem), str(bag), "--format", "rosbag2"), "exists", "--force")
    succeeded(cli("export", str(stem), str(bag), "--format", "rosbag2", "--force"))
    assert "metadata.yaml" in _tree(bag)
    (bag / "notes.txt").write_text("mine")  # a bag a person added a file to is no longer only ours
    refused(cli("export", str(stem), str(bag), "--format", "rosbag2", "--force"), "not a rosbag2 bag")
    assert (bag / "notes.txt").read_text() == "mine"


def test_export_mcap_force_never_replaces_another_file(stem: Path, tmp_path: Path) -> None:
    notes = tmp_path / "notes.txt"
    notes.write_text(PRECIOUS)
    refused(cli("export", str(stem), str(notes), "--format", "mcap", "--force"), "notes.txt", "not an MCAP file")
    assert notes.read_text() == PRECIOUS
    out = tmp_path / "run.mcap"
    succeeded(cli("export", str(stem), str(out)))
    first = out.read_bytes()
    succeeded(cli("export", str(stem), str(out), "--force"))
    assert out.read_bytes()[:8] == first[:8] == b"\x89MCAP0\r\n"


def test_export_mcap_never_writes_through_a_link(stem: Path, tmp_path: Path) -> None:
    victim = _victim(tmp_path)
    (tmp_path / "run.mcap").symlink_to(victim)
    refused(cli("export", str(stem), str(tmp_path / "run.mcap"), "--force"), "symbolic link")
    assert victim.read_text() == PRECIOUS and (tmp_path / "run.mcap").is_symlink()


# --------------------------------------------------------------------------- report run / confusion
def test_report_run_out_never_writes_through_a_link(stem: Path, tmp_path: Path) -> None:
    victim = _victim(tmp_path)
    out = tmp_path / "rep"
    out.mkdir()
    (out / "run_a.md").symlink_to(victim)
    refused(cli("report", "run", str(stem), "--out", str(out), "--force"), "run_a.md", "symbolic link")
    assert victim.read_text() == PRECIOUS
    assert _tree(out) == ["run_a.md"]


def test_report_run_out_keeps_existing_pages_without_force(stem: Path, tmp_path: Path) -> None:
    out = tmp_path / "rep"
    out.mkdir()
    (out / "run_a.md").write_text("# my edits\n")
    refused(cli("report", "run", str(stem), "--out", str(out)), "run_a.md", "exists", "--force")
    assert (out / "run_a.md").read_text() == "# my edits\n"
    succeeded(cli("report", "run", str(stem), "--out", str(out), "--force"))
    assert (out / "run_a.md").read_text().startswith("# run_a")
    assert _tree(out) == ["run_a.html", "run_a.md", "run_a.png"]


def test_report_run_failure_leaves_no_folder_and_no_partial_page(stem: Path, tmp_path: Path) -> None:
    bad = tmp_path / "logs" / "run_b"
    bad.with_suffix(".json").write_text(stem.with_suffix(".json").read_text())
    bad.with_suffix(".npz").write_bytes(b"PK\x03\x04 a truncated archive")
    out = tmp_path / "rep"
    p = cli("report", "run", str(stem), str(bad), "--out", str(out))
    assert p.returncode != 0
    assert not out.exists(), _tree(out)
    assert not [q for q in tmp_path.iterdir() if q.name.endswith(".partial")]


def test_report_confusion_out_never_writes_through_a_link(tmp_path: Path) -> None:
    victim = _victim(tmp_path)
    out = tmp_path / "conf"
    out.mkdir()
    (out / "report.md").symlink_to(victim)
    argv = ("report", "confusion", "--synthetic", "6", "--out", str(out), "--format", "json,markdown")
    refused(cli(*argv, "--force"), "report.md", "symbolic link")
    assert victim.read_text() == PRECIOUS
    (out / "report.md").unlink()
    (out / "report.json").write_text("[]")
    refused(cli(*argv), "report.json", "exists", "--force")
    assert (out / "report.json").read_text() == "[]"
    succeeded(cli(*argv, "--force"))
    assert json.loads((out / "report.json").read_text())["n_streams"] >= 1
    assert _tree(out) == ["report.json", "report.md"]


# --------------------------------------------------------------------------- run / record
def test_run_out_and_logs_refuse_links_before_any_work(tmp_path: Path) -> None:
    victim = _victim(tmp_path)
    db = f"sqlite:///{tmp_path / 'none.db'}"
    (tmp_path / "c.json").symlink_to(victim)
    refused(cli("run", "pick", "--db", db, "--out", str(tmp_path / "c.json"), "--force"), "--out", "symbolic link")
    logs = tmp_path / "logs"
    (tmp_path / "real").mkdir()
    logs.symlink_to(tmp_path / "real")
    refused(cli("run", "pick", "--db", db, "--logs", str(logs)), "--logs", "symbolic link")
    assert victim.read_text() == PRECIOUS
    assert not (tmp_path / "none.db").exists()


def test_run_out_refuses_an_existing_file_without_force(tmp_path: Path) -> None:
    db = f"sqlite:///{tmp_path / 'none.db'}"
    out = tmp_path / "c.json"
    out.write_text('{"mine": 1}')
    refused(cli("run", "pick", "--db", db, "--out", str(out)), "--out", "exists", "--force")
    assert out.read_text() == '{"mine": 1}'


def test_run_logs_refuses_a_link_named_like_a_log(tmp_path: Path) -> None:
    victim = _victim(tmp_path)
    db = f"sqlite:///{tmp_path / 'none.db'}"
    logs = tmp_path / "logs"
    logs.mkdir()
    argv = ("run", "pick", "--db", db, "--seeds", "0", "--cells", "pick-up/box/top", "--attempts", "1")
    p = cli(*argv, "--logs", str(logs), "--json")
    first = p.stderr  # the memory is refused: the log's name is not needed to see which it would be
    assert p.returncode == 2, first
    from missions.campaigns import episode_stem, pick_specs

    (spec,) = pick_specs([0], cells=[("pick-up", "box", "top")], attempts=1)
    (logs / f"{episode_stem(spec)}.json").symlink_to(victim)
    refused(cli(*argv, "--logs", str(logs), "--force"), "--logs", "symbolic link")
    assert victim.read_text() == PRECIOUS


def test_record_out_refuses_a_link_named_like_its_file_before_recording(tmp_path: Path) -> None:
    victim = _victim(tmp_path)
    out = tmp_path / "demos"
    out.mkdir()
    (out / "pick-up_box_top_0000.npz").symlink_to(victim)
    p = cli("record", "pick", "--attempts", "1", "--no-register", "--no-progress", "--out", str(out), "--force")
    refused(p, "pick-up_box_top_0000.npz", "symbolic link")
    assert victim.read_text() == PRECIOUS


def test_snapshot_refuses_a_link_and_an_existing_file(tmp_path: Path) -> None:
    victim = _victim(tmp_path)
    (tmp_path / "s.png").symlink_to(victim)
    refused(cli("snapshot", "valve", str(tmp_path / "s.png"), "--size", "32x32", "--force"), "symbolic link")
    assert victim.read_text() == PRECIOUS
    (tmp_path / "t.png").write_text(PRECIOUS)
    refused(cli("snapshot", "valve", str(tmp_path / "t.png"), "--size", "32x32"), "exists", "--force")
    refused(cli("snapshot", "valve", str(tmp_path / "t.png"), "--size", "32x32", "--force"), "not a PNG image")
    assert (tmp_path / "t.png").read_text() == PRECIOUS


# --------------------------------------------------------------------------- teleop
def _script(path: Path, seed: object = 3, attempt_seed: object = None) -> Path:
    head: dict[str, object] = {
        "format": "cogskills-teleop",
        "version": 1,
        "task": "pick",
        "world": {"seed": seed, "object": "box", "grasp": "top", "action": "pick-up"},
    }
    if attempt_seed is not None:
        head["attempt_seed"] = attempt_seed
    lines = [json.dumps(head), json.dumps({"t": 0.0, "tool": [0, 0, 0.05, 0]}), json.dumps({"t": 0.3, "done": True})]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_teleop_record_refuses_an_existing_recording_without_force(tmp_path: Path) -> None:
    rec = _script(tmp_path / "ana.jsonl")
    before = rec.read_text()
    argv = ("teleop", "pick", "--input", "simulated", "--seed", "3", "--no-register", "--record", str(rec))
    refused(cli(*argv), "--record", "ana.jsonl", "exists", "--force")
    assert rec.read_text() == before


def test_teleop_record_and_out_never_write_through_links(tmp_path: Path) -> None:
    victim = _victim(tmp_path)
    (tmp_path / "ana.jsonl").symlink_to(victim)
    argv = ("teleop", "pick", "--input", "simulated", "--seed", "3", "--no-register", "--force")
    refused(cli(*argv, "--record", str(tmp_path / "ana.jsonl")), "--record", "symbolic link")
    out = tmp_path / "demos"
    out.mkdir()
    (out / "teleop_pick_0003_00.npz").symlink_to(victim)
    refused(cli(*argv, "--out", str(out)), "--out", "symbolic link")
    assert victim.read_text() == PRECIOUS


def test_teleop_a_bad_script_in_a_batch_stores_nothing(tmp_path: Path) -> None:
    good = _script(tmp_path / "good.jsonl")
    bad = _script(tmp_path / "bad.jsonl", seed=-1)
    db = tmp_path / "skills.db"
    refused(
        cli("teleop", "pick", "--replay", str(good), "--replay", str(bad), "--db", f"sqlite:///{db}"),
        "bad.jsonl",
        "seed",
    )
    assert not db.exists()


@pytest.mark.parametrize(("seed", "attempt_seed"), [(-1, None), (3, -2), (3, "abc"), (2**40, None)])
def test_teleop_a_lone_bad_seed_exits_2_and_leaves_no_database(
    tmp_path: Path, seed: object, attempt_seed: object
) -> None:
    bad = _script(tmp_path / "bad.jsonl", seed=seed, attempt_seed=attempt_seed)
    db = tmp_path / "skills.db"
    refused(cli("teleop", "pick", "--replay", str(bad), "--db", f"sqlite:///{db}"), "bad.jsonl", "seed")
    assert not db.exists()


# --------------------------------------------------------------------------- the library's writers
def test_a_run_log_cut_by_a_failure_leaves_no_partial_npz(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    def cut(file: object, **arrays: object) -> None:
        fh = open(file, "wb") if isinstance(file, (str, Path)) else file
        fh.write(b"PK\x03\x04 half an archive")  # type: ignore[union-attr]
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(np, "savez_compressed", cut)
    with pytest.raises(Exception, match="No space left"):
        short_run_log().save(tmp_path / "logs" / "run")
    assert not (tmp_path / "logs").exists() or _tree(tmp_path / "logs") == []


def test_save_npz_never_writes_through_a_link(tmp_path: Path) -> None:
    from cogskills import Demonstration
    from cogskills.io import save_npz
    from cogskills.validation import ValidationError

    victim = _victim(tmp_path)
    (tmp_path / "d.npz").symlink_to(victim)
    t = np.linspace(0, 1, 5)
    with pytest.raises(ValidationError, match="symbolic link"):
        save_npz(
            tmp_path / "d.npz",
            Demonstration(t, np.c_[t, t], action="pick-up", object="box", grasp="top"),
            overwrite=True,
        )
    assert victim.read_text() == PRECIOUS
