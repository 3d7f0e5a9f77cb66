"""people: class lists (course students), user e-mail and session epoch

Revision ID: 0006
Revises: 0005
Create Date: 2026-12-15 05:00:00.000000
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

import app.core.db

revision: str = "0006"
down_revision: str | None = "0005"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    op.create_table(
        "course_students",
        sa.Column("course_id", sa.Integer(), nullable=False),
        sa.Column("user_id", sa.Integer(), nullable=False),
        sa.Column("group_id", sa.Integer(), nullable=True),
        sa.Column("enrolled_at", app.core.db.UtcDateTime(timezone=True), nullable=False),
        sa.ForeignKeyConstraint(
            ["course_id"],
            ["courses.id"],
            name=op.f("fk_course_students_course_id_courses"),
            ondelete="CASCADE",
        ),
        sa.ForeignKeyConstraint(
            ["group_id"],
            ["course_groups.id"],
            name=op.f("fk_course_students_group_id_course_groups"),
            ondelete="SET NULL",
        ),
        sa.ForeignKeyConstraint(
            ["user_id"],
            ["users.id"],
            name=op.f("fk_course_students_user_id_users"),
            ondelete="CASCADE",
        ),
        sa.PrimaryKeyConstraint("course_id", "user_id", name=op.f("pk_course_students")),
    )
    op.create_index(
        op.f("ix_course_students_user_id"), "course_students", ["user_id"], unique=False
    )
    # Every existing team member is on their course's class list, in their team's group.
    op.execute(
        "INSERT INTO course_students (course_id, user_id, group_id, enrolled_at) "
        "SELECT teams.course_id, team_members.user_id, MIN(teams.group_id), CURRENT_TIMESTAMP "
        "FROM team_members JOIN teams ON teams.id = team_members.team_id "
        "GROUP BY teams.course_id, team_members.user_id"
    )
    with op.batch_alter_table("users", schema=None) as batch_op:
        batch_op.add_column(sa.Column("email", sa.String(length=254), nullable=True))
        batch_op.add_column(
            sa.Column("session_epoch", sa.Integer(), server_default="0", nullable=False)
        )


def downgrade() -> None:
    with op.batch_alter_table("users", schema=None) as batch_op:
        batch_op.drop_column("session_epoch")
        batch_op.drop_column("email")
    op.drop_index(op.f("ix_course_students_user_id"), table_name="course_students")
    op.drop_table("course_students")
