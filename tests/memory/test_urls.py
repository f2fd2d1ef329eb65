"""Database URLs a command cannot honour are refused up front: an in-memory SQLite database
(nothing would be kept), query parameters SQLite memories do not understand; ``?mode=ro``
opens read-only, so commands that store refuse it; a folder is not a database file."""

from __future__ import annotations

import pytest

from ._cli import cli, digest, folder_state, refused, succeeded
from ._fixtures import write_csv

LAB = ["--action", "push", "--object", "box", "--grasp", "front"]
QUERY = ["query", *LAB, "--phase", "reach"]


@pytest.mark.parametrize("url", ["sqlite://", "sqlite:///", "sqlite:///:memory:"])
def test_in_memory_urls_are_refused_by_every_command(url, tmp_path):
    csv = str(write_csv(tmp_path / "d.csv"))
    before = folder_state(tmp_path)
    line = refused(cli("register", csv, *LAB, "--db", url, cwd=tmp_path), "in-memory", "--db sqlite:///memory.db")
    assert url in line and "registered" not in line
    refused(cli(*QUERY, "--db", url, cwd=tmp_path), "in-memory")
    refused(cli("memory", "stats", "--db", url, cwd=tmp_path), "in-memory")
    refused(cli("register", csv, *LAB, cwd=tmp_path, env={"COGSKILLS_DB": url}), "$COGSKILLS_DB", "in-memory")
    refused(cli("register", str(tmp_path / "missing.csv"), *LAB, "--db", url, cwd=tmp_path), "in-memory")  # first
    teleop = ["teleop", "valve", "--input", "simulated", "--attempts", "1", "--db", url]
    refused(cli(*teleop, cwd=tmp_path), "in-memory")  # before any world is built
    assert folder_state(tmp_path) == before  # no file made anywhere


def test_mode_ro_opens_read_only_and_commands_that_store_refuse(tmp_path):
    path = tmp_path / "m.db"
    url = f"sqlite:///{path}"
    succeeded(cli("register", str(write_csv(tmp_path / "a.csv")), *LAB, "--db", url))
    before = digest(path)
    ro = f"{url}?mode=ro"
    p = cli("register", str(write_csv(tmp_path / "b.csv", seed=1)), *LAB, "--db", ro)
    refused(p, "read-only", "?mode=ro", "drop ?mode=ro")
    p = cli("register", str(tmp_path / "missing.csv"), *LAB, "--db", ro)
    refused(p, "?mode=ro")  # the URL is checked before any input is read
    assert "SAWarning" not in p.stderr
    assert digest(path) == before
    p = cli("memory", "stats", "--json", "--db", ro)
    assert '"demonstrations": 1' in succeeded(p) and p.stderr == ""
    refused(cli("memory", "stats", "--db", f"sqlite:///{tmp_path / 'new.db'}?mode=ro"), "existing memory only")
    assert not (tmp_path / "new.db").exists()


@pytest.mark.parametrize(
    ("query", "named"),
    [("?cache=shared", "'cache'"), ("?mode=rwc", "mode='rwc'"), ("?mode=ro&timeout=5", "'timeout'")],
)
def test_query_parameters_not_understood_are_refused(query, named, tmp_path):
    csv = str(write_csv(tmp_path / "d.csv"))
    p = cli("register", csv, *LAB, "--db", f"sqlite:///{tmp_path / 'm.db'}{query}")
    refused(p, named, "?mode=ro")
    assert "SAWarning" not in p.stderr and not (tmp_path / "m.db").exists()


def test_sqlite_uri_paths_are_refused(tmp_path):
    url = f"sqlite:///file:{tmp_path / 'm.db'}?mode=ro&uri=true"
    refused(cli("memory", "stats", "--db", url), "'uri'")
    refused(
        cli("memory", "stats", "--db", f"sqlite:///file:{tmp_path / 'm.db'}"),
        "SQLite URI",
        "sqlite:///path/to/memory.db",
    )


def test_a_folder_is_not_a_database_file(tmp_path):
    folder = tmp_path / "memory.db"
    folder.mkdir()
    for argv in (["memory", "stats"], ["register", str(write_csv(tmp_path / "d.csv")), *LAB]):
        line = refused(cli(*argv, "--db", f"sqlite:///{folder}"), "is a folder, not a file", f"{folder}/memory.db")
        assert "disk" not in line
    assert list(folder.iterdir()) == []
