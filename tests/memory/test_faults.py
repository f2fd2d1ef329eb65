"""Database faults are reported as faults: read-only media, a full disk, an oversized value,
a missing driver, a foreign or empty file, an older layout; read-only commands never create,
migrate or take the write lock, and the data stay as they were."""

from __future__ import annotations

import importlib.util
import json
import os
import shutil
import sqlite3
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest
import sqlalchemy as sa
from sqlalchemy import event

import memory_db
from cogskills import ValidationError
from cogskills.memory import DatabaseFaultError, ForeignDatabaseError, SkillMemory
from memory_db import Database, SkillRecord, to_npy

from ._cli import cli, digest, folder_state, refused, succeeded
from ._fixtures import write_csv, write_rosbag2
from .conftest import GMM_KEY, ToyModel, make_demo

LAB = ["--action", "pick-up", "--object", "box", "--grasp", "top"]
QUERY = ["query", "--action", GMM_KEY[0], "--object", GMM_KEY[1], "--grasp", GMM_KEY[2], "--phase", GMM_KEY[3]]
_NO_DAC = "--bounding-set=-dac_override,-dac_read_search,-fowner"


def _without_root_override() -> tuple[str, ...] | None:
    """A command prefix under which file permissions bind (root ignores them otherwise)."""
    if os.geteuid() != 0:
        return ()
    setpriv = shutil.which("setpriv")
    if setpriv is None:
        return None
    fd, probe = tempfile.mkstemp()
    os.close(fd)
    try:
        os.chmod(probe, 0o444)
        p = subprocess.run(
            [setpriv, _NO_DAC, "--", sys.executable, "-c", f"open({probe!r}, 'a')"], capture_output=True, text=True
        )
    finally:
        os.unlink(probe)
    return (setpriv, _NO_DAC, "--") if "PermissionError" in p.stderr else None


@pytest.fixture
def read_only_media(real_memory):
    """The real-skill memory in a folder where neither the folder nor the file can be written."""
    prefix = _without_root_override()
    if prefix is None:
        pytest.skip("running as root without setpriv: file permissions cannot be made to bind")
    folder = real_memory.parent / "media"
    folder.mkdir()
    path = folder / "real.db"
    shutil.move(real_memory, path)
    path.chmod(0o444)
    folder.chmod(0o555)
    yield prefix, path
    folder.chmod(0o755)
    path.chmod(0o644)


def test_read_only_media_answer_read_commands_and_refuse_writes(read_only_media, tmp_path):
    prefix, path = read_only_media
    before = folder_state(path.parent)
    db = ["--db", f"sqlite:///{path}"]
    out = json.loads(succeeded(cli(*QUERY, "--json", *db, prefix=prefix)))
    assert out["kind"] == "gmm"
    st = json.loads(succeeded(cli("memory", "stats", "--json", *db, prefix=prefix)))
    assert st["demonstrations"] == 4 and st["skills"] == 3 and st["quick_check"] == "ok"
    assert len(succeeded(cli("memory", "ls", "--demos", *db, prefix=prefix)).splitlines()) == 4
    assert succeeded(cli("memory", "check", *db, prefix=prefix)).endswith("ok\n")
    csv = write_csv(tmp_path / "new.csv")
    refused(cli("register", str(csv), *LAB, *db, prefix=prefix), "cannot be written")
    assert folder_state(path.parent) == before  # not a byte changed, no side file left


def test_read_only_file_refuses_register_but_answers_query(real_memory, tmp_path):
    prefix = _without_root_override()
    if prefix is None:
        pytest.skip("running as root without setpriv: file permissions cannot be made to bind")
    real_memory.chmod(0o444)
    try:
        before = digest(real_memory)
        db = ["--db", f"sqlite:///{real_memory}"]
        refused(cli("register", str(write_csv(tmp_path / "n.csv")), *LAB, *db, prefix=prefix), "cannot be written")
        assert digest(real_memory) == before
        succeeded(cli(*QUERY, *db, prefix=prefix))
    finally:
        real_memory.chmod(0o644)


def _limit_pages(engine: sa.Engine) -> None:
    @event.listens_for(engine, "connect")
    def _full(dbapi_conn, _rec):
        n = dbapi_conn.execute("PRAGMA page_count").fetchone()[0]
        dbapi_conn.execute(f"PRAGMA max_page_count = {n}")


def test_full_disk_is_a_fault_and_stores_nothing(tmp_path):
    url = f"sqlite:///{tmp_path / 'full.db'}"
    with SkillMemory(url) as mem:
        mem.register([make_demo(1)])
        mem.store(ToyModel([1.0]), ("push", "box", "front", "reach"))
        before = mem.db.dump()
        mem.db.engine.dispose()
        _limit_pages(mem.db.engine)  # the file may not grow by a single page: a full disk
        with pytest.raises(DatabaseFaultError, match="disk is full; free space") as ei:
            mem.register([make_demo(i, n=3000) for i in range(2, 5)])
        assert ei.value.reason == "full" and isinstance(ei.value, ValidationError)
        with pytest.raises(DatabaseFaultError, match="full"):
            mem.store(ToyModel(np.zeros(50_000)), ("push", "box", "front", "approach"))
    with SkillMemory(url) as mem:
        assert mem.db.dump() == before
        assert mem.check().ok


def test_full_disk_from_the_shell_exits_2_and_keeps_the_data(real_memory, tmp_path):
    resource = pytest.importorskip("resource")
    db = f"sqlite:///{real_memory}"
    with SkillMemory(db, readonly=True) as mem:
        before = mem.db.dump()
    csv = write_csv(tmp_path / "big.csv", n=6000)

    def small_files() -> None:  # no file of the command may pass 64 KiB (the WAL fills first)
        resource.setrlimit(resource.RLIMIT_FSIZE, (65536, 65536))

    refused(cli("register", str(csv), *LAB, "--db", db, preexec_fn=small_files), "full")
    with SkillMemory(db, readonly=True) as mem:
        assert mem.db.dump() == before
        assert mem.check().ok


def _limit_value_length(engine: sa.Engine, n: int) -> None:
    @event.listens_for(engine, "connect")
    def _small(dbapi_conn, _rec):
        dbapi_conn.setlimit(sqlite3.SQLITE_LIMIT_LENGTH, n)


@pytest.mark.skipif(not hasattr(sqlite3.Connection, "setlimit"), reason="needs Python >= 3.11")
def test_oversized_value_is_refused_with_what_to_do(tmp_path):
    url = f"sqlite:///{tmp_path / 'v.db'}"
    with SkillMemory(url) as mem:
        mem.register([make_demo(1)])
        before = mem.db.dump()
        mem.db.engine.dispose()
        _limit_value_length(mem.db.engine, 20_000)
        with pytest.raises(
            DatabaseFaultError,
            match=r"array 'x' of demonstration 'seed2' takes \d+ "
            r"bytes, more than the \d+ bytes one value",
        ) as ei:
            mem.register([make_demo(2, n=2000)])
        assert ei.value.reason == "too-big"
        with pytest.raises(DatabaseFaultError, match="array 'weights' of the 'memtest-toy' model"):
            mem.store(ToyModel(np.zeros(5000)), ("push", "box", "front", "reach"))
        assert mem.db.dump() == before


def test_missing_driver_and_unknown_backend_exit_2(tmp_path):
    if importlib.util.find_spec("MySQLdb") is None:
        refused(
            cli("register", str(write_csv(tmp_path / "a.csv")), *LAB, "--db", "mysql://user@localhost/memory"),
            "no database driver for mysql:// URLs",
            "sqlite:///",
        )
    refused(cli(*QUERY, "--db", "nosuchdb://x/y"), "no database driver for nosuchdb://")
    with pytest.raises(DatabaseFaultError, match="no database driver") as ei:
        SkillMemory("nosuchdb://x/y")
    assert ei.value.reason == "driver"


def test_foreign_sqlite_file_is_refused_and_left_unchanged(tmp_path):
    bag = write_rosbag2(tmp_path / "bag")
    (db3,) = bag.glob("*.db3")
    before = folder_state(bag)
    url = f"sqlite:///{db3}"
    csv = write_csv(tmp_path / "c.csv")
    for argv in (
        ["memory", "stats"],
        QUERY,
        ["register", str(csv), *LAB],
        ["memory", "backup", str(tmp_path / "copy.db")],
    ):
        refused(cli(*argv, "--db", url), "is not a cogskills memory", "left unchanged")
    for kw in ({}, {"readonly": True}, {"create": False}):
        with pytest.raises(ForeignDatabaseError, match=r"holds the tables .*messages"):
            SkillMemory(url, **kw)
    assert folder_state(bag) == before
    assert not (tmp_path / "copy.db").exists()


def test_empty_file_is_left_empty_by_read_commands_and_filled_by_register(tmp_path):
    path = tmp_path / "empty.db"
    path.touch()
    for argv in (["memory", "stats"], QUERY):
        refused(cli(*argv, "--db", f"sqlite:///{path}"), "holds no cogskills memory yet")
    for kw in ({"readonly": True}, {"create": False}):
        with pytest.raises(ValidationError, match="holds no cogskills memory yet"):
            SkillMemory(f"sqlite:///{path}", **kw)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["empty.db"] and path.stat().st_size == 0
    out = succeeded(cli("register", str(write_csv(tmp_path / "d.csv")), *LAB, "--db", f"sqlite:///{path}"))
    assert "1 new" in out
    with SkillMemory(f"sqlite:///{path}", readonly=True) as mem:
        assert mem.stats()["demonstrations"] == 1


def _v1_memory(path: Path) -> str:
    """A memory of the first layout (no array hashes) holding one demonstration."""
    from alembic import command
    from alembic.config import Config

    url = f"sqlite:///{path}"
    eng = sa.create_engine(url)
    demo = make_demo(4)
    with eng.begin() as conn:
        cfg = Config()
        cfg.set_main_option("script_location", str(Path(memory_db.__file__).parent / "migrations"))
        cfg.attributes["connection"] = conn
        command.upgrade(cfg, "0001")
        lab = demo.labels_json()
        conn.execute(
            sa.text(
                "INSERT INTO demonstrations (id, content_hash, action, object, grasp, regime, regime_level,"
                " dof_names, angular, n_samples, labels, source, created_at) VALUES (1, :h, :a, :o, :g,"
                " NULL, NULL, :d, :an, :n, :lab, :s, '2026-01-01 00:00:00')"
            ),
            {
                "h": demo.content_hash(),
                "a": demo.action,
                "o": demo.object,
                "g": demo.grasp,
                "d": json.dumps(list(demo.dof_names)),
                "an": json.dumps([bool(v) for v in demo.angular]),
                "n": demo.n_samples,
                "lab": json.dumps(lab),
                "s": demo.source,
            },
        )
        for i, (name, arr) in enumerate(demo.arrays().items()):
            conn.execute(
                sa.text("INSERT INTO demo_arrays (id, demo_id, name, data) VALUES (:i, 1, :n, :b)"),
                {"i": i + 1, "n": name, "b": to_npy(arr)},
            )
    eng.dispose()
    return url


def test_read_commands_never_migrate_an_older_layout(tmp_path):
    path = tmp_path / "v1.db"
    url = _v1_memory(path)
    before = digest(path)
    line = refused(cli("memory", "stats", "--db", url), "older layout", "cogskills memory migrate")
    assert "0001" in line
    refused(cli(*QUERY, "--db", url), "older layout")
    assert digest(path) == before
    out = succeeded(cli("memory", "migrate", "--db", url))
    assert f"schema version {memory_db.SCHEMA_VERSION}" in out
    from alembic.autogenerate import compare_metadata
    from alembic.runtime.migration import MigrationContext

    from memory_db._schema import Base

    eng = sa.create_engine(url)
    with eng.connect() as conn:  # the upgraded layout is exactly the ORM's
        assert compare_metadata(MigrationContext.configure(conn), Base.metadata) == []
    eng.dispose()
    with SkillMemory(url, readonly=True) as mem:
        (demo,) = mem.iter_demonstrations()
        assert demo.content_hash() == make_demo(4).content_hash()
        rep = mem.check()
        assert rep.ok, rep.problems
        assert rep.counts["demo_arrays"] == len(make_demo(4).arrays())
    with sqlite3.connect(path) as con:  # every array got the hash of its bytes
        hashed = con.execute("SELECT count(*) FROM demo_arrays WHERE length(sha256) = 64").fetchone()[0]
    assert hashed == len(make_demo(4).arrays())


def test_opening_takes_no_write_lock(real_memory):
    url = f"sqlite:///{real_memory}"
    holder = sqlite3.connect(real_memory, isolation_level=None, timeout=0.1)
    holder.execute("BEGIN IMMEDIATE")  # another process is writing
    try:
        with SkillMemory(url, readonly=True) as mem:
            assert mem.query(GMM_KEY).kind == "gmm"
        db = Database(url, busy_timeout_s=0.2)  # a writer's open of a current memory: no lock either
        try:
            assert db.stats()["skills"] == 3
        finally:
            db.close()
        db = Database(url, busy_timeout_s=0.2)
        try:
            with pytest.raises(memory_db.DatabaseFaultError, match="another process holds the database lock") as ei:
                db.insert_skill(SkillRecord(kind="memtest-toy", schema_version=1, params={}, arrays={}, key=GMM_KEY))
            assert ei.value.reason == "busy"
        finally:
            db.close()
    finally:
        holder.rollback()
        holder.close()


def test_readonly_memory_refuses_to_store(real_memory):
    with SkillMemory(f"sqlite:///{real_memory}", readonly=True) as mem:
        assert mem.readonly
        with pytest.raises(ValidationError, match="opened read-only"):
            mem.register([make_demo(9)])
        with pytest.raises(ValidationError, match="opened read-only"):
            mem.store(ToyModel(), GMM_KEY)


@pytest.fixture
def pg_url(pg_server):
    if pg_server is None:
        pytest.skip("PostgreSQL unavailable")
    url = pg_server.create_database()
    yield url
    pg_server.drop_database(url)


def test_postgres_foreign_tables_refused_and_readonly(pg_url):
    eng = sa.create_engine(pg_url)
    with eng.begin() as conn:
        conn.execute(sa.text("CREATE TABLE robots (id integer PRIMARY KEY)"))
    try:
        with pytest.raises(ForeignDatabaseError, match="holds the tables robots"):
            SkillMemory(pg_url)
        with eng.connect() as conn:
            assert sa.inspect(conn).get_table_names() == ["robots"]
        with eng.begin() as conn:
            conn.execute(sa.text("DROP TABLE robots"))
        with pytest.raises(ValidationError, match="holds no cogskills memory yet"):
            SkillMemory(pg_url, readonly=True)
        with SkillMemory(pg_url) as mem:
            mem.store(ToyModel([2.0], "pg"), GMM_KEY)
        with SkillMemory(pg_url, readonly=True) as mem:
            assert mem.query(GMM_KEY).model.label == "pg"
            with pytest.raises(ValidationError, match="opened read-only"):
                mem.store(ToyModel(), GMM_KEY)
            with pytest.raises(ValidationError, match="pg_dump"):
                mem.backup("/nonexistent/copy.db")
    finally:
        eng.dispose()


def test_unreachable_server_is_one_line():
    import socket

    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    refused(
        cli("memory", "stats", "--db", f"postgresql+psycopg://u@127.0.0.1:{port}/x"),
        "cannot open database",
        "check the URL and that the server is running",
    )
