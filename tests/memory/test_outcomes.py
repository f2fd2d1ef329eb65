"""The outcome record: one row per attempt, counted per grasp; its check, backup and migration."""

from __future__ import annotations

import sqlite3
from collections import Counter
from pathlib import Path

import pytest
import sqlalchemy as sa
from hypothesis import given, settings
from hypothesis import strategies as st

import memory_db
from cogskills import ValidationError
from cogskills.memory import SkillMemory
from memory_db import Database, MemoryDBError

from .conftest import ToyModel, make_demo

KEY = ("push", "box", "front", "approach")
_ACTIONS = ("pick-up", "push")
_OBJECTS = ("box", "stone")
_GRASPS = ("top", "lateral", "front")


def _alembic(conn: sa.engine.Connection, to: str, *, down: bool = False) -> None:
    from alembic import command
    from alembic.config import Config

    cfg = Config()
    cfg.set_main_option("script_location", str(Path(memory_db.__file__).parent / "migrations"))
    cfg.attributes["connection"] = conn
    (command.downgrade if down else command.upgrade)(cfg, to)


def test_record_and_count_on_both_backends(db_url):
    with SkillMemory(db_url) as mem:
        assert mem.outcomes("pick-up", "box") == {}
        ids = [
            mem.record_outcome("pick-up", "box", "top", True, reason="done"),
            mem.record_outcome("pick-up", "box", "top", False, reason="object lost"),
            mem.record_outcome("pick-up", "box", "top", False, reason="time limit"),
            mem.record_outcome("pick-up", "box", "lateral", True, source="teleop"),
            mem.record_outcome("push", "box", "top", True),
        ]
        assert len(set(ids)) == 5
        assert mem.outcomes("pick-up", "box") == {"top": (1, 2), "lateral": (1, 0)}
        assert mem.outcomes("push", "box") == {"top": (1, 0)}
        assert mem.outcomes("pick-up", "stone") == {}
        assert mem.outcome_cells() == {
            ("pick-up", "box", "lateral"): (1, 0),
            ("pick-up", "box", "top"): (1, 2),
            ("push", "box", "top"): (1, 0),
        }
        assert mem.stats()["outcomes"] == 5
        rep = mem.check()
        assert rep.ok, rep.problems
        assert rep.counts["skill_outcomes"] == 5
        with mem.db.engine.connect() as conn:
            row = conn.execute(
                sa.text("SELECT reason, source, created_at FROM skill_outcomes WHERE id = :i"), {"i": ids[1]}
            ).one()
        assert row[0] == "object lost" and row[1] == "run" and row[2] is not None


_OUTCOME = st.tuples(st.sampled_from(_ACTIONS), st.sampled_from(_OBJECTS), st.sampled_from(_GRASPS), st.booleans())


@settings(max_examples=25, deadline=None)
@given(st.lists(_OUTCOME, max_size=30))
def test_counts_match_a_brute_force_oracle(outcomes):
    with SkillMemory("sqlite://") as mem:
        for a, o, g, ok in outcomes:
            mem.record_outcome(a, o, g, ok)
        for a in _ACTIONS:
            for o in _OBJECTS:
                wins = Counter(g for a_, o_, g, ok in outcomes if (a_, o_) == (a, o) and ok)
                losses = Counter(g for a_, o_, g, ok in outcomes if (a_, o_) == (a, o) and not ok)
                want = {g: (wins[g], losses[g]) for g in set(wins) | set(losses)}
                assert mem.outcomes(a, o) == want
        assert sum(s + f for s, f in mem.outcome_cells().values()) == len(outcomes)


@pytest.mark.parametrize(
    ("args", "kw", "field"),
    [
        (("pick", "box", "top", True), {}, "unknown action 'pick'"),
        (("pick-up", "rock", "top", True), {}, "unknown object 'rock'"),
        (("pick-up", "box", "sideways", True), {}, "unknown grasp 'sideways'"),
        (("pick-up", "box", "top", 1), {}, "success must be True or False"),
        (("pick-up", "box", "top", "yes"), {}, "success must be True or False"),
        (("pick-up", "box", "top", True), {"reason": 3}, "reason must be a string"),
        (("pick-up", "box", "top", True), {"source": None}, "source must be a string"),
    ],
)
def test_bad_input_writes_nothing(tmp_path, args, kw, field):
    with SkillMemory(f"sqlite:///{tmp_path / 'm.db'}") as mem:
        mem.record_outcome("pick-up", "box", "top", True)
        before = mem.db.dump()
        with pytest.raises(ValidationError, match=field):
            mem.record_outcome(*args, **kw)
        assert mem.db.dump() == before
        assert mem.outcomes("pick-up", "box") == {"top": (1, 0)}
    with SkillMemory(f"sqlite:///{tmp_path / 'm.db'}", readonly=True) as mem:
        with pytest.raises(ValidationError, match="unknown object"):
            mem.outcomes("pick-up", "rock")


def test_database_layer_refuses_bad_fields_before_writing(tmp_path):
    db = Database(f"sqlite:///{tmp_path / 'd.db'}")
    try:
        before = db.dump()
        for bad in (("", "box", "top", True), ("a" * 65, "box", "top", True), ("push", "box", "top", 0)):
            with pytest.raises(MemoryDBError, match="of an outcome must be"):
                db.insert_outcome(*bad)
        assert db.dump() == before
    finally:
        db.close()


def test_read_only_memory_refuses_to_record(tmp_path):
    url = f"sqlite:///{tmp_path / 'm.db'}"
    SkillMemory(url).close()
    with SkillMemory(url, readonly=True) as mem:
        with pytest.raises(ValidationError, match="read-only"):
            mem.record_outcome("pick-up", "box", "top", True)
        assert mem.outcomes("pick-up", "box") == {}


def test_memory_of_the_previous_layout_is_migrated_and_keeps_its_skills(db_url):
    with SkillMemory(db_url) as mem:
        ids = mem.register([make_demo(1), make_demo(2)]).ids
        sid = mem.store(ToyModel([1.0, 2.0], "kept"), KEY, fitted_from=ids)
    eng = sa.create_engine(db_url)
    with eng.begin() as conn:
        _alembic(conn, "0002", down=True)
    with eng.connect() as conn:
        assert "skill_outcomes" not in sa.inspect(conn).get_table_names()
        assert conn.execute(sa.text("SELECT version FROM schema_info")).scalar_one() == 2
    eng.dispose()
    with SkillMemory(db_url) as mem:  # opening for writing migrates
        assert mem.db.schema_version == memory_db.SCHEMA_VERSION == 3
        hit = mem.query(KEY)
        assert hit.skill_id == sid and hit.model.label == "kept" and hit.fitted_from == tuple(ids)
        assert mem.outcomes("push", "box") == {}
        mem.record_outcome("push", "box", "front", False, reason="object lost")
        assert mem.outcomes("push", "box") == {"front": (0, 1)}
        rep = mem.check()
        assert rep.ok, rep.problems


def test_check_names_a_damaged_outcome_row(tmp_path):
    path = tmp_path / "m.db"
    with SkillMemory(f"sqlite:///{path}") as mem:
        mem.record_outcome("pick-up", "box", "top", True)
    with sqlite3.connect(path) as con:
        con.execute(
            "INSERT INTO skill_outcomes (id, action, object, grasp, success, reason, source, created_at) "
            "VALUES (7, 'pick-up', 'box', 'top', 'maybe', '', 'run', '2026-01-01 00:00:00')"
        )
        con.execute(
            "INSERT INTO skill_outcomes (id, action, object, grasp, success, reason, source, created_at) "
            "VALUES (8, X'00ff', 'box', 'top', 1, '', 'run', '2026-01-01 00:00:00')"
        )
    with SkillMemory(f"sqlite:///{path}", readonly=True) as mem:
        rep = mem.check()
    assert not rep.ok
    assert any("skill_outcomes row 7, column success" in p and "not a boolean" in p for p in rep.problems)
    assert any("skill_outcomes row 8, column action" in p and "not a label" in p for p in rep.problems)
    assert not any("row 1," in p for p in rep.problems)


def test_backup_holds_the_outcome_record(tmp_path):
    with SkillMemory(f"sqlite:///{tmp_path / 'm.db'}") as mem:
        mem.record_outcome("pick-up", "box", "top", True)
        mem.record_outcome("pick-up", "box", "lateral", False, reason="object lost")
        mem.backup(tmp_path / "copy.db")
        want = mem.outcome_cells()
    with SkillMemory(f"sqlite:///{tmp_path / 'copy.db'}", readonly=True) as copy:
        assert copy.outcome_cells() == want
        assert copy.check().ok


def test_memory_stats_shows_the_outcome_counts_per_cell(tmp_path):
    import json

    from ._cli import cli, succeeded

    url = f"sqlite:///{tmp_path / 'm.db'}"
    with SkillMemory(url) as mem:
        for ok in (True, False, False):
            mem.record_outcome("pick-up", "box", "top", ok)
        mem.record_outcome("push", "stone", "lateral", True)
    out = succeeded(cli("memory", "stats", "--db", url))
    assert "outcomes: 4 recorded" in out
    assert "pick-up/box/top: 1 succeeded, 2 failed" in out and "push/stone/lateral: 1 succeeded, 0 failed" in out
    st = json.loads(succeeded(cli("memory", "stats", "--db", url, "--json")))
    assert st["outcomes"] == 4
    assert st["outcome_cells"] == [
        {"action": "pick-up", "object": "box", "grasp": "top", "successes": 1, "failures": 2},
        {"action": "push", "object": "stone", "grasp": "lateral", "successes": 1, "failures": 0},
    ]
    empty = f"sqlite:///{tmp_path / 'e.db'}"
    SkillMemory(empty).close()
    assert "outcomes: 0 recorded" in succeeded(cli("memory", "stats", "--db", empty))
