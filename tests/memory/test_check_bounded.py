"""``memory check`` ends on any damage: SQLite's own page check first, then scans that can
never read a table twice; it exits 0 or 2 and leaves the file exactly as it was."""

from __future__ import annotations

import hashlib
import os
import shutil
import signal
import tempfile
import time
from pathlib import Path

import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from cogskills.cli import main
from cogskills.memory import SkillMemory

from ._cli import cli, digest, folder_state, refused
from .conftest import ToyModel, make_demo

#: examples of the damage property: a few hundred with HYPOTHESIS_PROFILE=dev, fewer on CI
EXAMPLES = 300 if os.environ.get("HYPOTHESIS_PROFILE") == "dev" else 50
#: seconds any check of the small memory may take (it takes well under one)
BOUND_S = 30.0
PAGE = 4096
EMPTY = hashlib.sha256(b"").hexdigest()


@pytest.fixture(scope="module")
def small_memory(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A closed SQLite memory of some 40 pages: 30 demonstrations, a skill, their arrays."""
    path = tmp_path_factory.mktemp("small") / "small.db"
    with SkillMemory(f"sqlite:///{path}") as mem:
        ids = mem.register([make_demo(i) for i in range(30)]).ids
        mem.store(ToyModel([1.0, 2.0, 3.0], "w"), ("push", "box", "front", "reach"), fitted_from=ids)
    return path


def _check_in_child(url: str, out: Path) -> tuple[int | None, float]:
    """``cogskills memory check --db url`` in a forked child (killed after BOUND_S): its exit code and time.

    The child runs the command's own ``main`` with the test's model kinds
    registered; stdout and stderr go to ``out``.  None when it had to be killed.
    """
    start = time.monotonic()
    pid = os.fork()
    if pid == 0:  # pragma: no cover - the child
        code = 99
        try:
            fd = os.open(out, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
            os.dup2(fd, 1)
            os.dup2(fd, 2)
            code = main(["memory", "check", "--db", url])
        finally:
            os._exit(code)
    while time.monotonic() - start < BOUND_S:
        done, status = os.waitpid(pid, os.WNOHANG)
        if done:
            return os.waitstatus_to_exitcode(status), time.monotonic() - start
        time.sleep(0.01)
    os.kill(pid, signal.SIGKILL)
    os.waitpid(pid, 0)
    return None, time.monotonic() - start


def _damage(path: Path, how: str, where: int, value: int) -> None:
    data = bytearray(path.read_bytes())
    if how == "cut":  # the last `where` bytes gone
        del data[len(data) - min(where, len(data)) :]
    elif how == "byte":  # one byte replaced by another value
        i = where % len(data)
        data[i] ^= value or 1
    else:  # one bit of a B-tree page header (the first 12 bytes of a page)
        page = (where // PAGE) % (len(data) // PAGE)
        i = page * PAGE + (100 if page == 0 else 0) + where % 12
        data[i] ^= 1 << (value % 8)
    path.write_bytes(bytes(data))


DAMAGE = st.one_of(
    st.tuples(st.just("cut"), st.integers(1, 60_000), st.just(0)),
    st.tuples(st.just("byte"), st.integers(0, 10**6), st.integers(1, 255)),
    st.tuples(st.just("page-header"), st.integers(0, 10**6), st.integers(0, 7)),
)


@settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(damage=DAMAGE)
@example(damage=("cut", 1000, 0))
@example(damage=("cut", 1, 0))
@example(damage=("byte", 1033, 128))  # the schema text of a table no longer UTF-8
def test_check_ends_on_any_damage_and_changes_nothing(small_memory, damage):
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        path = folder / "m.db"
        shutil.copy(small_memory, path)
        _damage(path, *damage)
        before = folder_state(folder)
        out = Path(tempfile.mkstemp(suffix=".out")[1])
        try:
            code, took = _check_in_child(f"sqlite:///{path}", out)
            text = out.read_text(errors="replace")
        finally:
            out.unlink()
        assert code is not None, f"memory check still running after {BOUND_S} s on damage {damage}"
        assert code in (0, 2), (damage, code, text[-2000:])
        assert "Traceback" not in text and "failed:" not in text, text[-2000:]
        assert "run `cogskills memory check`" not in text, text[-2000:]
        after = folder_state(folder)
        assert after[str(path)] == before[str(path)], damage  # not a byte of the file changed
        # besides it at most SQLite's own side files of a WAL-mode file opened read-only, the log empty
        assert set(after) - set(before) <= {f"{path}-wal", f"{path}-shm"}, sorted(after)
        assert after.get(f"{path}-wal") in (None, EMPTY), damage


def test_check_of_a_cut_short_file_ends_from_the_shell(small_memory, tmp_path):
    path = tmp_path / "t.db"
    shutil.copy(small_memory, path)
    with open(path, "r+b") as f:  # truncate -s -1000 t.db
        f.truncate(path.stat().st_size - 1000)
    before = digest(path)
    db = f"sqlite:///{path}"
    p = cli("memory", "check", "--db", db, timeout=60)
    line = refused(p, "problem(s) in", "cut short", "restore the database from a backup", ".recover")
    assert "memory check" not in line and "memory check" not in p.stdout
    assert "problem: SQLite integrity check" in p.stdout and "rows not read" in p.stdout
    stats = refused(cli("memory", "stats", "--db", db, timeout=60), "fails SQLite's quick check", "cut short")
    assert "`cogskills memory check` lists every problem" in stats
    assert digest(path) == before
