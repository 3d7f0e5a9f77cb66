"""lab sessions: a group's sessions and the team at each station

Revision ID: 0005
Revises: 0004
Create Date: 2026-12-15 05:00:00.000000
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

import app.core.db

revision: str = "0005"
down_revision: str | None = "0004"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    op.create_table(
        "lab_sessions",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("course_id", sa.Integer(), nullable=False),
        sa.Column("group_id", sa.Integer(), nullable=False),
        sa.Column("lab", sa.Integer(), nullable=False),
        sa.Column("starts_at", app.core.db.UtcDateTime(timezone=True), nullable=False),
        sa.Column("ends_at", app.core.db.UtcDateTime(timezone=True), nullable=False),
        sa.Column("title", sa.String(length=200), nullable=True),
        sa.Column("created_at", app.core.db.UtcDateTime(timezone=True), nullable=False),
        sa.ForeignKeyConstraint(
            ["course_id"],
            ["courses.id"],
            name=op.f("fk_lab_sessions_course_id_courses"),
            ondelete="CASCADE",
        ),
        sa.ForeignKeyConstraint(
            ["group_id"],
            ["course_groups.id"],
            name=op.f("fk_lab_sessions_group_id_course_groups"),
            ondelete="CASCADE",
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_lab_sessions")),
    )
    for column in ("course_id", "group_id", "starts_at", "ends_at"):
        op.create_index(op.f(f"ix_lab_sessions_{column}"), "lab_sessions", [column], unique=False)
    op.create_table(
        "session_assignments",
        sa.Column("session_id", sa.Integer(), nullable=False),
        sa.Column("team_id", sa.Integer(), nullable=False),
        sa.Column("station_id", sa.Integer(), nullable=False),
        sa.ForeignKeyConstraint(
            ["session_id"],
            ["lab_sessions.id"],
            name=op.f("fk_session_assignments_session_id_lab_sessions"),
            ondelete="CASCADE",
        ),
        sa.ForeignKeyConstraint(
            ["station_id"],
            ["stations.id"],
            name=op.f("fk_session_assignments_station_id_stations"),
            ondelete="CASCADE",
        ),
        sa.ForeignKeyConstraint(
            ["team_id"],
            ["teams.id"],
            name=op.f("fk_session_assignments_team_id_teams"),
            ondelete="CASCADE",
        ),
        sa.PrimaryKeyConstraint("session_id", "team_id", name=op.f("pk_session_assignments")),
        sa.UniqueConstraint(
            "session_id", "station_id", name=op.f("uq_session_assignments_session_id")
        ),
    )
    for column in ("station_id", "team_id"):
        op.create_index(
            op.f(f"ix_session_assignments_{column}"), "session_assignments", [column], unique=False
        )


def downgrade() -> None:
    for column in ("station_id", "team_id"):
        op.drop_index(op.f(f"ix_session_assignments_{column}"), table_name="session_assignments")
    op.drop_table("session_assignments")
    for column in ("course_id", "group_id", "starts_at", "ends_at"):
        op.drop_index(op.f(f"ix_lab_sessions_{column}"), table_name="lab_sessions")
    op.drop_table("lab_sessions")
