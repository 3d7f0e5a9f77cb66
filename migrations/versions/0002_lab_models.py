"""team models (Lab 1 fits saved for Labs 2 and 3)

Revision ID: 0002
Revises: 0001
Create Date: 2026-12-15 02:58:30.006692
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

import app.core.db

revision: str = "0002"
down_revision: str | None = "0001"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    op.create_table(
        "team_models",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("team_id", sa.Integer(), nullable=False),
        sa.Column("k", sa.Float(), nullable=False),
        sa.Column("zeta", sa.Float(), nullable=False),
        sa.Column("wn_rad_s", sa.Float(), nullable=False),
        sa.Column("deadzone", sa.Float(), nullable=False),
        sa.Column("source", sa.String(length=16), nullable=False),
        sa.Column("source_run_id", sa.Integer(), nullable=True),
        sa.Column("residual_rms_deg", sa.Float(), nullable=True),
        sa.Column("sigma", sa.JSON(), nullable=True),
        sa.Column("note", sa.String(length=500), nullable=False),
        sa.Column("created_by_id", sa.Integer(), nullable=True),
        sa.Column("created_at", app.core.db.UtcDateTime(timezone=True), nullable=False),
        sa.ForeignKeyConstraint(
            ["created_by_id"],
            ["users.id"],
            name=op.f("fk_team_models_created_by_id_users"),
            ondelete="SET NULL",
        ),
        sa.ForeignKeyConstraint(
            ["source_run_id"],
            ["runs.id"],
            name=op.f("fk_team_models_source_run_id_runs"),
            ondelete="SET NULL",
        ),
        sa.ForeignKeyConstraint(
            ["team_id"], ["teams.id"], name=op.f("fk_team_models_team_id_teams"), ondelete="CASCADE"
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_team_models")),
    )
    with op.batch_alter_table("team_models", schema=None) as batch_op:
        batch_op.create_index(batch_op.f("ix_team_models_team_id"), ["team_id"], unique=False)


def downgrade() -> None:
    with op.batch_alter_table("team_models", schema=None) as batch_op:
        batch_op.drop_index(batch_op.f("ix_team_models_team_id"))

    op.drop_table("team_models")
