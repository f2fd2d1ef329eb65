"""The outcome record: one row per attempt of a skill at a cell, with the robot's verdict.

Santos et al. weight the grasp of a cell by what the memory holds of it;
this table keeps the attempts (cell, success, reason, source, time) so a
decision can be probed with them.  Older memories get the table empty.

Revision ID: 0003
Revises: 0002
Create Date: 2026-12-24
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0003"
down_revision = "0002"
branch_labels = None
depends_on = None

LABEL = 64


def upgrade() -> None:
    op.create_table(
        "skill_outcomes",
        sa.Column("id", sa.Integer, primary_key=True),
        sa.Column("action", sa.String(LABEL), nullable=False),
        sa.Column("object", sa.String(LABEL), nullable=False),
        sa.Column("grasp", sa.String(LABEL), nullable=False),
        sa.Column("success", sa.Boolean(create_constraint=False), nullable=False),
        sa.Column("reason", sa.Text, nullable=False),
        sa.Column("source", sa.Text, nullable=False),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
    )
    op.create_index("ix_skill_outcomes_cell", "skill_outcomes", ["action", "object", "grasp"])
    op.execute(sa.text("UPDATE schema_info SET version = 3 WHERE id = 1"))


def downgrade() -> None:
    op.drop_index("ix_skill_outcomes_cell", "skill_outcomes")
    op.drop_table("skill_outcomes")
    op.execute(sa.text("UPDATE schema_info SET version = 2 WHERE id = 1"))
