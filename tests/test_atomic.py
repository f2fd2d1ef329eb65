"""The one rule for every file cogskills writes (``cogskills._atomic``).

A file is written beside its destination and renamed into place, never
through a symbolic link; an existing destination is replaced only when
allowed and only when it is what the writer writes; a folder is built in a
temporary sibling; a failure leaves nothing.
"""

from __future__ import annotations

import os
import threading
from pathlib import Path

import pytest

from cogskills._atomic import (
    atomic_file,
    atomic_path,
    check_destination,
    is_json_file,
    is_png_file,
    looks_like_output,
    staged_dir,
    write_bytes,
    write_text,
)
from cogskills.validation import ValidationError


def _listing(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


class Boom(RuntimeError):
    pass


# --------------------------------------------------------------------------- files
def test_writes_a_new_file_with_the_usual_mode(tmp_path):
    dest = write_text(tmp_path / "a.json", '{"a": 1}')
    assert dest.read_text() == '{"a": 1}'
    assert _listing(tmp_path) == ["a.json"]
    umask = os.umask(0)
    os.umask(umask)
    assert dest.stat().st_mode & 0o777 == 0o666 & ~umask


def test_creates_missing_parents_and_removes_them_on_failure(tmp_path):
    write_bytes(tmp_path / "x" / "y" / "a.bin", b"1")
    assert (tmp_path / "x" / "y" / "a.bin").read_bytes() == b"1"
    with pytest.raises(Boom), atomic_file(tmp_path / "p" / "q" / "b.bin") as fh:
        fh.write(b"half")
        raise Boom
    assert not (tmp_path / "p").exists()


def test_a_failure_mid_write_leaves_nothing_and_keeps_the_old_file(tmp_path):
    dest = tmp_path / "log.npz"
    with pytest.raises(Boom), atomic_file(dest) as fh:
        fh.write(b"PK partial")
        raise Boom
    assert _listing(tmp_path) == []
    dest.write_bytes(b"old")
    with pytest.raises(Boom), atomic_file(dest, overwrite=True) as fh:
        fh.write(b"new but cut")
        raise Boom
    assert dest.read_bytes() == b"old"
    assert _listing(tmp_path) == ["log.npz"]


def test_an_existing_file_is_replaced_only_when_allowed(tmp_path):
    dest = tmp_path / "r.json"
    dest.write_text("[1]")
    with pytest.raises(ValidationError, match=r"r\.json exists; remove it, choose another path or pass --force"):
        write_text(dest, "[2]")
    assert dest.read_text() == "[1]"
    write_text(dest, "[2]", overwrite=True, is_ours=is_json_file)
    assert dest.read_text() == "[2]"


def test_an_existing_file_that_is_not_ours_is_never_replaced(tmp_path):
    notes = tmp_path / "notes.png"
    notes.write_text("my notes")
    with pytest.raises(ValidationError, match=r"notes\.png exists and is not a PNG image; not replacing it"):
        write_bytes(notes, b"\x89PNG\r\n\x1a\n", overwrite=True, is_ours=is_png_file, what="a PNG image")
    assert notes.read_text() == "my notes"
    assert _listing(tmp_path) == ["notes.png"]


@pytest.mark.parametrize("overwrite", [False, True])
def test_a_symbolic_link_is_never_written_through(tmp_path, overwrite):
    victim = tmp_path / "victim.json"
    victim.write_text('{"precious": true}')
    link = tmp_path / "out.json"
    link.symlink_to(victim)
    with pytest.raises(ValidationError, match="is a symbolic link; not writing through it"):
        write_text(link, "{}", overwrite=overwrite)
    assert victim.read_text() == '{"precious": true}'
    assert link.is_symlink()


def test_a_dangling_symbolic_link_is_refused_too(tmp_path):
    link = tmp_path / "out.md"
    link.symlink_to(tmp_path / "elsewhere.md")
    with pytest.raises(ValidationError, match="symbolic link"):
        write_text(link, "# x", overwrite=True)
    assert not (tmp_path / "elsewhere.md").exists()


def test_a_link_planted_while_writing_is_not_followed(tmp_path):
    victim = tmp_path / "victim.txt"
    victim.write_text("keep")
    dest = tmp_path / "out.md"
    with pytest.raises(ValidationError, match="symbolic link"), atomic_file(dest, "w", overwrite=True) as fh:
        fh.write("# report")
        dest.symlink_to(victim)  # an attacker's link, planted after the checks
    assert victim.read_text() == "keep"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.md", "victim.txt"]


def test_a_file_that_appears_while_writing_is_not_clobbered(tmp_path):
    dest = tmp_path / "out.json"
    with pytest.raises(ValidationError, match="exists; remove it"), atomic_file(dest, "w") as fh:
        fh.write("[1]")
        dest.write_text("theirs")
    assert dest.read_text() == "theirs"
    assert _listing(tmp_path) == ["out.json"]


def test_concurrent_writers_of_one_file(tmp_path):
    """Without overwrite exactly one writer wins; with it the file is always one whole version."""
    dest = tmp_path / "out.bin"
    start = threading.Barrier(8)
    outcome: list[str] = []

    def writer(k: int, overwrite: bool) -> None:
        payload = bytes([k]) * 200_000
        start.wait()
        try:
            write_bytes(dest, payload, overwrite=overwrite)
            outcome.append("ok")
        except ValidationError:
            outcome.append("refused")

    threads = [threading.Thread(target=writer, args=(k, False)) for k in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert outcome.count("ok") == 1 and outcome.count("refused") == 7
    data = dest.read_bytes()
    assert len(data) == 200_000 and len(set(data)) == 1
    outcome.clear()
    start = threading.Barrier(8)
    threads = [threading.Thread(target=writer, args=(k, True)) for k in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert outcome == ["ok"] * 8
    data = dest.read_bytes()
    assert len(data) == 200_000 and len(set(data)) == 1
    assert _listing(tmp_path) == ["out.bin"]


def test_atomic_path_for_writers_that_open_the_file_themselves(tmp_path):
    dest = tmp_path / "fig.png"
    with atomic_path(dest) as part:
        assert part.name == "fig.png" and part.parent != tmp_path and not part.exists()
        part.write_bytes(b"\x89PNG\r\n\x1a\nbody")
    assert is_png_file(dest)
    with pytest.raises(ValidationError, match="left no file"), atomic_path(tmp_path / "none.png"):
        pass
    with pytest.raises(Boom), atomic_path(tmp_path / "cut.png") as part:
        part.write_bytes(b"\x89PNG")
        raise Boom
    assert _listing(tmp_path) == ["fig.png"]


# --------------------------------------------------------------------------- folders
def test_a_folder_is_built_aside_and_appears_whole(tmp_path):
    dest = tmp_path / "report"
    with staged_dir(dest) as work:
        assert work.name == "report" and work.is_dir()
        (work / "a.md").write_text("# a")
        assert not dest.exists()
    assert _listing(dest) == ["a.md"]
    assert _listing(tmp_path) == ["report", "report/a.md"]


def test_a_failed_folder_leaves_nothing(tmp_path):
    with pytest.raises(Boom), staged_dir(tmp_path / "deep" / "report") as work:
        (work / "a.md").write_text("# a")
        raise Boom
    assert _listing(tmp_path) == []


def test_merge_into_an_existing_folder_keeps_its_other_files(tmp_path):
    dest = tmp_path / "logs"
    dest.mkdir()
    (dest / "old.json").write_text("{}")
    (dest / "main.c").write_text("code")
    with staged_dir(dest, merge=True) as work:
        (work / "new.json").write_text("[]")
    assert _listing(dest) == ["main.c", "new.json", "old.json"]
    with pytest.raises(ValidationError, match=r"old\.json exists"), staged_dir(dest, merge=True) as work:
        (work / "old.json").write_text("[9]")
        (work / "other.json").write_text("[9]")
    assert (dest / "old.json").read_text() == "{}" and not (dest / "other.json").exists()
    with staged_dir(dest, merge=True, overwrite=True, is_ours=looks_like_output) as work:
        (work / "old.json").write_text("[9]")
    assert (dest / "old.json").read_text() == "[9]"
    with (
        pytest.raises(ValidationError, match=r"main\.c exists and is not"),
        staged_dir(dest, merge=True, overwrite=True, is_ours=looks_like_output) as work,
    ):
        (work / "main.c").write_text("mine")
    assert (dest / "main.c").read_text() == "code"


def test_merge_refuses_a_link_inside_the_folder(tmp_path):
    victim = tmp_path / "victim.md"
    victim.write_text("keep")
    dest = tmp_path / "out"
    dest.mkdir()
    (dest / "run.md").symlink_to(victim)
    with (
        pytest.raises(ValidationError, match="symbolic link"),
        staged_dir(dest, merge=True, overwrite=True) as work,
    ):
        (work / "run.md").write_text("# new")
    assert victim.read_text() == "keep"


def test_a_folder_that_is_a_link_is_refused(tmp_path):
    real = tmp_path / "real"
    real.mkdir()
    (tmp_path / "out").symlink_to(real)
    with pytest.raises(ValidationError, match="symbolic link"), staged_dir(tmp_path / "out", merge=True) as work:
        (work / "a.md").write_text("# a")
    assert _listing(real) == []


def test_replacing_a_folder_needs_overwrite_and_is_ours(tmp_path):
    dest = tmp_path / "bag"
    dest.mkdir()
    (dest / "src").mkdir()
    (dest / "src" / "main.c").write_text("code")
    with pytest.raises(ValidationError, match="exists; remove it"), staged_dir(dest) as work:
        (work / "x").write_text("x")
    with (
        pytest.raises(ValidationError, match="exists and is not a bag; not replacing it"),
        staged_dir(dest, overwrite=True, is_ours=lambda p: not (p / "src").exists(), what="a bag") as work,
    ):
        (work / "x").write_text("x")
    assert (dest / "src" / "main.c").read_text() == "code"
    (dest / "src" / "main.c").unlink()
    (dest / "src").rmdir()
    (dest / "old").write_text("old")
    with staged_dir(dest, overwrite=True, is_ours=lambda p: True) as work:
        (work / "new").write_text("new")
    assert _listing(dest) == ["new"]
    assert _listing(tmp_path) == ["bag", "bag/new"]


def test_check_destination_creates_nothing(tmp_path):
    check_destination(tmp_path / "a" / "b" / "c.json")
    check_destination(tmp_path / "a" / "d", kind="folder")
    assert _listing(tmp_path) == []
    (tmp_path / "f").write_text("x")
    with pytest.raises(ValidationError, match="is a file; give a folder path"):
        check_destination(tmp_path / "f", kind="folder", merge=True)
    with pytest.raises(ValidationError, match="cannot write there"):
        check_destination(tmp_path / "f" / "x.json")


def test_looks_like_output_by_suffix(tmp_path):
    (tmp_path / "a.png").write_bytes(b"\x89PNG\r\n\x1a\n...")
    (tmp_path / "b.png").write_text("text")
    (tmp_path / "c.json").write_text(' {"a": 1}')
    (tmp_path / "d.md").write_bytes(b"\x00\x01")
    (tmp_path / "e.c").write_text("int main;")
    got = {p.name: looks_like_output(p) for p in sorted(tmp_path.iterdir())}
    assert got == {"a.png": True, "b.png": False, "c.json": True, "d.md": False, "e.c": False}
