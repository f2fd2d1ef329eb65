"""The tables, as SQLAlchemy 2.x typed ORM classes.

The Alembic scripts in :mod:`memory_db.migrations` create exactly these
tables (a test compares them); change both together and add a migration.

Tables
------
``schema_info``      one row: the layout version written by :data:`SCHEMA_VERSION`.
``demonstrations``   labels, regime vector, DoF names and angular flags, source,
                     content hash (unique), creation time.
``demo_arrays``      the sample arrays of a demonstration (``t``, ``x``, ``phase``,
                     ``feature:<name>``), one ``.npy`` blob and its SHA-256 per row.
``skills``           fitted models: kind, leaf key (action, object, grasp, phase;
                     composite index) or a unique name, JSON parameters, the model
                     layout version, fit metrics, creation time.
``skill_arrays``     the arrays of a skill, one ``.npy`` blob and its SHA-256 per row.
``skill_sources``    which demonstrations a skill was fitted from.
``skill_groups``     regime groups of a parametric skill (p-DMP): regime vector and
                     the demonstrations of each group.
``skill_outcomes``   one row per attempt of a skill: its cell (action, object, grasp;
                     composite index), the robot's own verdict (success), the run's
                     outcome reason, a source, creation time.
"""

from __future__ import annotations

import datetime as _dt
from typing import Any

from sqlalchemy import (
    JSON,
    Boolean,
    CheckConstraint,
    DateTime,
    ForeignKey,
    Index,
    Integer,
    LargeBinary,
    String,
    Text,
    UniqueConstraint,
)
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column, relationship

__all__ = [
    "SCHEMA_VERSION",
    "MEMORY_TABLES",
    "Base",
    "SchemaInfo",
    "DemonstrationRow",
    "DemoArrayRow",
    "SkillRow",
    "SkillArrayRow",
    "SkillSourceRow",
    "SkillGroupRow",
    "OutcomeRow",
]

#: layout version of the tables; bump with every new Alembic revision
SCHEMA_VERSION = 3

LABEL = 64


def _now() -> _dt.datetime:
    return _dt.datetime.now(_dt.timezone.utc)


class Base(DeclarativeBase):
    """Declarative base of the memory tables."""


class SchemaInfo(Base):
    """The single schema-version row."""

    __tablename__ = "schema_info"
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    version: Mapped[int] = mapped_column(Integer, nullable=False)
    __table_args__ = (CheckConstraint("id = 1", name="ck_schema_info_single_row"),)


class DemonstrationRow(Base):
    """One registered demonstration (its arrays are in :class:`DemoArrayRow`)."""

    __tablename__ = "demonstrations"
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    content_hash: Mapped[str] = mapped_column(String(64), nullable=False, unique=True)
    action: Mapped[str] = mapped_column(String(LABEL), nullable=False)
    object: Mapped[str] = mapped_column(String(LABEL), nullable=False)
    grasp: Mapped[str] = mapped_column(String(LABEL), nullable=False)
    regime: Mapped[list[float] | None] = mapped_column(JSON, nullable=True)
    regime_level: Mapped[str | None] = mapped_column(String(LABEL), nullable=True)
    dof_names: Mapped[list[str]] = mapped_column(JSON, nullable=False)
    angular: Mapped[list[bool]] = mapped_column(JSON, nullable=False)
    n_samples: Mapped[int] = mapped_column(Integer, nullable=False)
    labels: Mapped[dict[str, Any]] = mapped_column(JSON, nullable=False)
    source: Mapped[str] = mapped_column(Text, nullable=False, default="")
    created_at: Mapped[_dt.datetime] = mapped_column(DateTime(timezone=True), nullable=False, default=_now)

    arrays: Mapped[list[DemoArrayRow]] = relationship(
        back_populates="demo", cascade="all, delete-orphan", passive_deletes=True
    )
    __table_args__ = (Index("ix_demonstrations_labels", "action", "object", "grasp"),)


class DemoArrayRow(Base):
    """One sample array of a demonstration as ``.npy`` bytes."""

    __tablename__ = "demo_arrays"
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    demo_id: Mapped[int] = mapped_column(ForeignKey("demonstrations.id", ondelete="CASCADE"), nullable=False)
    name: Mapped[str] = mapped_column(String(200), nullable=False)
    data: Mapped[bytes] = mapped_column(LargeBinary, nullable=False)
    #: hex SHA-256 of ``data``, verified whenever the array is loaded
    sha256: Mapped[str] = mapped_column(String(64), nullable=False)

    demo: Mapped[DemonstrationRow] = relationship(back_populates="arrays")
    __table_args__ = (UniqueConstraint("demo_id", "name", name="uq_demo_arrays_demo_name"),)


class SkillRow(Base):
    """A fitted model stored at a leaf ``(action, object, grasp, phase)`` or by name."""

    __tablename__ = "skills"
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    kind: Mapped[str] = mapped_column(String(32), nullable=False)
    name: Mapped[str | None] = mapped_column(String(200), nullable=True, unique=True)
    action: Mapped[str | None] = mapped_column(String(LABEL), nullable=True)
    object: Mapped[str | None] = mapped_column(String(LABEL), nullable=True)
    grasp: Mapped[str | None] = mapped_column(String(LABEL), nullable=True)
    phase: Mapped[str | None] = mapped_column(String(LABEL), nullable=True)
    schema_version: Mapped[int] = mapped_column(Integer, nullable=False)
    params: Mapped[dict[str, Any]] = mapped_column(JSON, nullable=False)
    metrics: Mapped[dict[str, Any] | None] = mapped_column(JSON, nullable=True)
    created_at: Mapped[_dt.datetime] = mapped_column(DateTime(timezone=True), nullable=False, default=_now)

    __table_args__ = (
        Index("ix_skills_leaf", "action", "object", "grasp", "phase", "kind"),
        CheckConstraint(
            "(name IS NOT NULL) OR (action IS NOT NULL AND object IS NOT NULL "
            "AND grasp IS NOT NULL AND phase IS NOT NULL)",
            name="ck_skills_key_or_name",
        ),
    )


class SkillArrayRow(Base):
    """One array of a skill as ``.npy`` bytes."""

    __tablename__ = "skill_arrays"
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    skill_id: Mapped[int] = mapped_column(ForeignKey("skills.id", ondelete="CASCADE"), nullable=False)
    name: Mapped[str] = mapped_column(String(200), nullable=False)
    data: Mapped[bytes] = mapped_column(LargeBinary, nullable=False)
    #: hex SHA-256 of ``data``, verified whenever the array is loaded
    sha256: Mapped[str] = mapped_column(String(64), nullable=False)
    __table_args__ = (UniqueConstraint("skill_id", "name", name="uq_skill_arrays_skill_name"),)


class SkillSourceRow(Base):
    """Link: a skill was fitted from a demonstration."""

    __tablename__ = "skill_sources"
    skill_id: Mapped[int] = mapped_column(ForeignKey("skills.id", ondelete="CASCADE"), primary_key=True)
    demo_id: Mapped[int] = mapped_column(ForeignKey("demonstrations.id"), primary_key=True)


class SkillGroupRow(Base):
    """One regime group of a parametric skill (p-DMP)."""

    __tablename__ = "skill_groups"
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    skill_id: Mapped[int] = mapped_column(ForeignKey("skills.id", ondelete="CASCADE"), nullable=False)
    idx: Mapped[int] = mapped_column(Integer, nullable=False)
    regime: Mapped[list[float]] = mapped_column(JSON, nullable=False)
    demo_ids: Mapped[list[int]] = mapped_column(JSON, nullable=False)
    __table_args__ = (UniqueConstraint("skill_id", "idx", name="uq_skill_groups_skill_idx"),)


class OutcomeRow(Base):
    """One attempt of a skill at a cell ``(action, object, grasp)`` and the robot's verdict on it."""

    __tablename__ = "skill_outcomes"
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    action: Mapped[str] = mapped_column(String(LABEL), nullable=False)
    object: Mapped[str] = mapped_column(String(LABEL), nullable=False)
    grasp: Mapped[str] = mapped_column(String(LABEL), nullable=False)
    #: the robot's own verdict on the attempt (never a simulator's truth)
    success: Mapped[bool] = mapped_column(Boolean(create_constraint=False), nullable=False)
    reason: Mapped[str] = mapped_column(Text, nullable=False, default="")
    source: Mapped[str] = mapped_column(Text, nullable=False, default="run")
    created_at: Mapped[_dt.datetime] = mapped_column(DateTime(timezone=True), nullable=False, default=_now)
    __table_args__ = (Index("ix_skill_outcomes_cell", "action", "object", "grasp"),)


#: every table a cogskills memory consists of (Alembic's bookkeeping table included)
MEMORY_TABLES = frozenset(Base.metadata.tables) | {"alembic_version"}
