"""several server processes: which process holds a station's agent, what the agent declared,
and a cancel recorded as a fact rather than a reason text

Revision ID: 0011
Revises: 0010
Create Date: 2026-12-22 08:00:00.000000
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

import app.core.db

revision: str = "0011"
down_revision: str | None = "0010"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    with op.batch_alter_table("stations") as batch:
        batch.add_column(sa.Column("server_id", sa.String(length=100), nullable=True))
        batch.add_column(sa.Column("max_log_samples", sa.Integer(), nullable=True))
    with op.batch_alter_table("runs") as batch:
        batch.add_column(
            sa.Column("cancel_requested_at", app.core.db.UtcDateTime(timezone=True), nullable=True)
        )


def downgrade() -> None:
    with op.batch_alter_table("runs") as batch:
        batch.drop_column("cancel_requested_at")
    with op.batch_alter_table("stations") as batch:
        batch.drop_column("max_log_samples")
        batch.drop_column("server_id")
