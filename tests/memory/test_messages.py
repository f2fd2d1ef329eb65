"""Each fault message names the real cause and the fix: a backup into a folder that cannot be
written blames the folder, a cut-short or foreign file says so, a damaged file's reason is whole,
and ``memory check`` never advises running ``memory check``."""

from __future__ import annotations

import shutil

import pytest

from ._cli import cli, digest, refused, succeeded
from .test_faults import _without_root_override
from .test_integrity import _smash_root_page


def test_backup_into_a_folder_that_cannot_be_written_names_the_folder(real_memory, tmp_path):
    prefix = _without_root_override()
    if prefix is None:
        pytest.skip("running as root without setpriv: file permissions cannot be made to bind")
    folder = tmp_path / "locked"
    folder.mkdir()
    folder.chmod(0o555)
    try:
        line = refused(
            cli("memory", "backup", str(folder / "b.db"), "--db", f"sqlite:///{real_memory}", prefix=prefix),
            f"cannot write the backup into folder {folder}",
            "choose a folder you can write to",
        )
        assert "copy it to writable storage" not in line  # the source is not at fault
        assert list(folder.iterdir()) == []
    finally:
        folder.chmod(0o755)


def test_a_file_cut_short_or_not_sqlite_says_so(real_memory, tmp_path):
    cut = tmp_path / "cut.db"
    cut.write_bytes(real_memory.read_bytes()[:1000])
    line = refused(
        cli("memory", "stats", "--db", f"sqlite:///{cut}"), "cut short", "restore the database from a backup"
    )
    assert "header is not SQLite's" not in line
    foreign = tmp_path / "notes.db"
    foreign.write_text("name: x\n" * 50)
    line = refused(
        cli("memory", "stats", "--db", f"sqlite:///{foreign}"), "not an SQLite database", "a new file name creates one"
    )
    p = cli("memory", "check", "--db", f"sqlite:///{foreign}")
    refused(p, "not an SQLite database", "pass the path of a memory")
    assert "restore" not in p.stderr and "memory check" not in p.stderr + p.stdout
    assert foreign.read_text() == "name: x\n" * 50


def test_damaged_file_reasons_are_whole_and_check_never_advises_itself(real_memory, tmp_path):
    real_memory_bytes = real_memory.read_bytes()
    _smash_root_page(real_memory, "demo_arrays")
    before = digest(real_memory)
    db = f"sqlite:///{real_memory}"
    line = refused(cli("memory", "backup", str(tmp_path / "copy.db"), "--db", db), "damaged", ".recover")
    assert "***" not in line and line.endswith("NEW.db)")
    cut = tmp_path / "cut.db"  # opens, but its copy fails SQLite's quick check
    cut.write_bytes(before_cut := real_memory_bytes[:-1000])
    line = refused(
        cli("memory", "backup", str(tmp_path / "copy2.db"), "--db", f"sqlite:///{cut}"),
        "is damaged (the file holds",
        "cut short",
        "so no backup was written",
        ".recover",
    )
    assert "***" not in line and cut.read_bytes() == before_cut
    assert not (tmp_path / "copy2.db").exists() and not list(tmp_path.glob(".copy2.db*"))
    p = cli("memory", "check", "--db", db)
    refused(p, "problem(s) in", "restore the database from a backup")
    assert "memory check" not in p.stdout + p.stderr
    assert digest(real_memory) == before


def test_backup_of_a_sound_memory_still_works(real_memory, tmp_path):
    shutil.copy(real_memory, tmp_path / "src.db")
    assert "passed SQLite's quick check" in succeeded(
        cli("memory", "backup", str(tmp_path / "b.db"), "--db", f"sqlite:///{tmp_path / 'src.db'}")
    )
