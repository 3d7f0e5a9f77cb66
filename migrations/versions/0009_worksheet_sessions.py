"""worksheet sessions: worksheets.session_id references lab_sessions (SET NULL on delete)

Revision ID: 0009
Revises: 0008
Create Date: 2026-12-15 06:20:00.000000
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0009"
down_revision: str | None = "0008"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    # Ids typed before the link may name no session: those worksheets keep no session.
    op.execute(
        "UPDATE worksheets SET session_id = NULL WHERE session_id IS NOT NULL "
        "AND session_id NOT IN (SELECT id FROM lab_sessions)"
    )
    with op.batch_alter_table("worksheets", schema=None) as batch_op:
        batch_op.alter_column(
            "session_id",
            existing_type=sa.Integer(),
            existing_nullable=True,
            comment=None,
            existing_comment="lab session, linked on merge",
        )
        batch_op.create_foreign_key(
            batch_op.f("fk_worksheets_session_id_lab_sessions"),
            "lab_sessions",
            ["session_id"],
            ["id"],
            ondelete="SET NULL",
        )


def downgrade() -> None:
    with op.batch_alter_table("worksheets", schema=None) as batch_op:
        batch_op.drop_constraint(
            batch_op.f("fk_worksheets_session_id_lab_sessions"), type_="foreignkey"
        )
        batch_op.alter_column(
            "session_id",
            existing_type=sa.Integer(),
            existing_nullable=True,
            comment="lab session, linked on merge",
        )
