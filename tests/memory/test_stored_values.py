"""Values a damaged or hand-edited row holds are caught where they are read: a sample count
below 1, a demonstration whose content no longer hashes to its stored hash (never fitted
from), a JSON value that is NaN or Infinity (flagged by ``memory check``, refused by ``query``)."""

from __future__ import annotations

import json
import sqlite3

import numpy as np
import pytest
import sqlalchemy as sa

from cogskills.memory import CorruptRecordError, SkillMemory
from memory_db import blob_sha256, from_npy, to_npy
from memory_db._schema import DemoArrayRow, DemonstrationRow

from ._cli import cli, digest, refused
from .conftest import GMM_KEY, make_demo

QUERY = ["query", "--action", GMM_KEY[0], "--object", GMM_KEY[1], "--grasp", GMM_KEY[2], "--phase", GMM_KEY[3]]


@pytest.mark.parametrize("n", [-5, 0])
def test_a_sample_count_below_one_is_a_problem(tmp_path, n):
    with SkillMemory(f"sqlite:///{tmp_path / 'm.db'}") as mem:
        (i,) = mem.register([make_demo(1)]).ids
        with mem.db.engine.begin() as conn:
            conn.execute(sa.update(DemonstrationRow).values(n_samples=n))
        rep = mem.check()
        assert any(f"demonstrations row {i}, column n_samples holds {n}, not a sample count" in p for p in rep.problems)
        with pytest.raises(CorruptRecordError, match="not a sample count"):
            list(mem.list_demonstrations())


def _edit_x_keeping_its_hash_valid(conn: sa.Connection, demo_id: int) -> None:
    """Change the samples of a demonstration and store the SHA-256 of the new bytes with them."""
    row_id, data = conn.execute(
        sa.select(DemoArrayRow.id, DemoArrayRow.data).where(DemoArrayRow.demo_id == demo_id, DemoArrayRow.name == "x")
    ).one()
    x = from_npy(bytes(data)) + 1.0
    blob = to_npy(np.ascontiguousarray(x))
    conn.execute(sa.update(DemoArrayRow).where(DemoArrayRow.id == row_id).values(data=blob, sha256=blob_sha256(blob)))


def test_a_demonstration_whose_content_hash_mismatches_is_never_fitted_from(real_memory):
    db = f"sqlite:///{real_memory}"
    eng = sa.create_engine(db)
    with eng.begin() as conn:
        _edit_x_keeping_its_hash_valid(conn, 2)
    eng.dispose()
    with SkillMemory(db, readonly=True) as mem:
        assert any("no longer hash to the content hash" in p for p in mem.check().problems)
        with pytest.raises(CorruptRecordError, match=r"demonstration 2: .*no longer hash.*demonstrations row 2"):
            list(mem.iter_demonstrations())
    before = digest(real_memory)
    refused(cli("train", "--no-progress", "--db", db), "demonstration 2", "no longer hash", "register it again")
    assert digest(real_memory) == before  # nothing fitted, nothing stored


@pytest.mark.parametrize("value", ["NaN", "Infinity", "-Infinity", "1e400"])
def test_a_stored_metric_that_is_not_finite_is_flagged_and_never_printed(real_memory, value):
    con = sqlite3.connect(real_memory)
    with con:
        con.execute("UPDATE skills SET metrics = ? WHERE id = 1", (f'{{"rmse": {value}}}',))
    con.close()
    db = f"sqlite:///{real_memory}"
    p = cli("memory", "check", "--json", "--db", db)
    refused(p, "skills row 1, column metrics", "not finite")
    json.loads(p.stdout)  # strict JSON
    p = cli(*QUERY, "--json", "--db", db)
    refused(p, "skills row 1, column metrics", "not finite")
    assert "NaN" not in p.stdout and "Infinity" not in p.stdout
