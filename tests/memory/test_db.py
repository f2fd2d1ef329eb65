"""memory_db: migrations, schema guard, SQLite settings, npy blobs, no pickle, bound SQL."""

from __future__ import annotations

import pickle
import re
from pathlib import Path

import numpy as np
import pytest
import sqlalchemy as sa
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import memory_db
from memory_db import CorruptRecordError, Database, MemoryDBError, SchemaTooNewError, from_npy, to_npy
from memory_db._schema import Base

ROOT = Path(__file__).resolve().parents[2]


def test_migrated_schema_matches_orm_tables(db_url):
    """Oracle: Alembic's autogenerate comparison finds no difference to the ORM metadata."""
    from alembic.autogenerate import compare_metadata
    from alembic.runtime.migration import MigrationContext

    db = Database(db_url)
    try:
        with db.engine.connect() as conn:
            diff = compare_metadata(MigrationContext.configure(conn), Base.metadata)
        assert diff == []
        assert db.schema_version == memory_db.SCHEMA_VERSION
    finally:
        db.close()


def test_reopen_does_not_migrate_again(db_url):
    Database(db_url).close()
    db = Database(db_url)
    try:
        with db.engine.connect() as conn:
            rev = conn.execute(sa.text("SELECT version_num FROM alembic_version")).scalars().all()
        assert rev == ["0003"]  # the newest revision shipped
    finally:
        db.close()


def test_newer_alembic_revision_is_refused(db_url):
    db = Database(db_url)
    with db.engine.begin() as conn:
        conn.execute(sa.text("UPDATE alembic_version SET version_num = :v"), {"v": "9999_future"})
    db.close()
    with pytest.raises(SchemaTooNewError, match="newer than this cogskills understands"):
        Database(db_url)


def test_newer_schema_version_row_is_refused(db_url):
    db = Database(db_url)
    with db.engine.begin() as conn:
        conn.execute(sa.text("UPDATE schema_info SET version = :v"), {"v": 99})
    db.close()
    with pytest.raises(SchemaTooNewError, match="schema version 99"):
        Database(db_url)


def test_sqlite_settings(tmp_path):
    db = Database(f"sqlite:///{tmp_path / 'x.db'}")
    try:
        with db.engine.connect() as conn:
            assert conn.exec_driver_sql("PRAGMA journal_mode").scalar() == "wal"
            assert conn.exec_driver_sql("PRAGMA foreign_keys").scalar() == 1
            assert conn.exec_driver_sql("PRAGMA busy_timeout").scalar() >= 1000
    finally:
        db.close()


def test_default_url_and_env(monkeypatch, tmp_path):
    monkeypatch.delenv("COGSKILLS_DB", raising=False)
    assert memory_db.resolve_url(None) == "sqlite:///./cogskills.db"
    monkeypatch.setenv("COGSKILLS_DB", f"sqlite:///{tmp_path / 'env.db'}")
    db = Database()
    db.close()
    assert (tmp_path / "env.db").exists()
    assert memory_db.resolve_url("sqlite:///other.db") == "sqlite:///other.db"


def test_bad_urls(tmp_path):
    with pytest.raises(MemoryDBError, match="not a valid SQLAlchemy URL"):
        Database("not a url")
    with pytest.raises(MemoryDBError, match="no memory database at"):
        Database(f"sqlite:///{tmp_path / 'missing.db'}", create=False)
    with pytest.raises(MemoryDBError, match="does not exist; create it first"):
        Database(f"sqlite:///{tmp_path / 'no' / 'dir.db'}")
    junk = tmp_path / "junk.db"
    junk.write_bytes(b"this is not a database" * 100)
    with pytest.raises(MemoryDBError, match="cannot open database"):
        Database(f"sqlite:///{junk}")


@pytest.mark.parametrize(
    "a", [np.arange(5.0), np.eye(3, dtype=np.float32), np.array(["a", "bc"]), np.zeros((0, 4)), np.array(3.5)]
)
def test_npy_round_trip(a):
    b = from_npy(to_npy(a))
    assert b.dtype == a.dtype and b.shape == a.shape
    np.testing.assert_array_equal(a, b)


def test_npy_refuses_objects_and_garbage():
    with pytest.raises(TypeError, match="object arrays cannot be stored"):
        to_npy(np.array([{}, 1], dtype=object))
    blob = to_npy(np.arange(10.0))
    with pytest.raises(CorruptRecordError, match="corrupted"):
        from_npy(blob[: len(blob) // 2])
    with pytest.raises(CorruptRecordError, match="corrupted"):
        from_npy(b"garbage")
    # an object-array blob (written with pickle elsewhere) is refused, not unpickled
    import io

    buf = io.BytesIO()
    np.save(buf, np.array([{"a": 1}], dtype=object), allow_pickle=True)
    with pytest.raises(CorruptRecordError, match="corrupted"):
        from_npy(buf.getvalue())


def test_no_pickle_in_loading(db_url, monkeypatch):
    """Loading demonstrations and skills never calls pickle."""
    from cogskills.memory import SkillMemory

    from .conftest import ToyModel, make_demo

    with SkillMemory(db_url) as mem:
        ids = mem.register([make_demo(1), make_demo(2)]).ids
        mem.store(ToyModel([1.0, 2.0], "w"), ("push", "box", "front", "reach"), fitted_from=ids)

    def boom(*a, **k):
        raise AssertionError("pickle used while loading")

    monkeypatch.setattr(pickle, "loads", boom)
    monkeypatch.setattr(pickle, "load", boom)
    monkeypatch.setattr(pickle, "Unpickler", boom)
    with SkillMemory(db_url) as mem:
        assert len(list(mem.iter_demonstrations())) == 2
        assert mem.query(("push", "box", "front", "reach")).model.label == "w"


SOURCES = sorted((ROOT / "memory_db").rglob("*.py")) + sorted((ROOT / "cogskills" / "memory").rglob("*.py"))


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: str(p.relative_to(ROOT)))
def test_sources_use_no_pickle_and_no_formatted_sql(path):
    text = path.read_text()
    assert not re.search(r"^\s*(import pickle|from pickle|import dill|import cloudpickle)", text, re.M)
    assert "allow_pickle=True" not in text
    # SQL text built from values: text(f"..."), exec_driver_sql(f"...") or %-formatting
    offenders = re.findall(r"(?:text|exec_driver_sql|execute)\(\s*f[\"']", text)
    # the exceptions: DDL names made by the test helper, an int() PRAGMA (PRAGMA takes no parameters)
    allowed = {"testing.py": 2, "_store.py": 1}
    assert len(offenders) <= allowed.get(path.name, 0), offenders
    assert not re.search(r"(?:text|exec_driver_sql)\([^)]*%\s*\(", text)


DTYPES = st.sampled_from(["<f8", "<f4", ">f8", "<i8", "<i4", "|u1", "|b1", "<U3", "<c16"])


@given(
    DTYPES.flatmap(
        lambda dt: hnp.arrays(np.dtype(dt), hnp.array_shapes(min_dims=0, max_dims=3, min_side=0, max_side=4))
    ),
    st.booleans(),
)
def test_fast_npy_decoder_matches_np_load(a, fortran):
    """Oracle: np.load(allow_pickle=False) of the same bytes."""
    import io

    if fortran:
        a = np.asfortranarray(a)
    blob = to_npy(a)
    ref = np.load(io.BytesIO(blob), allow_pickle=False)
    got = from_npy(blob)
    assert got.dtype == ref.dtype and got.shape == ref.shape
    np.testing.assert_array_equal(got, ref)
    got.flags.writeable = True  # a private, writable copy
