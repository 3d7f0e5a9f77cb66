"""worksheets: templates, team worksheets, answers and grades

Revision ID: 0007
Revises: 0006
Create Date: 2026-12-15 05:30:00.000000
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

import app.core.db

revision: str = "0007"
down_revision: str | None = "0006"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    op.create_table(
        "worksheet_templates",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("course_id", sa.Integer(), nullable=False),
        sa.Column("lab", sa.Integer(), nullable=False),
        sa.Column("title", sa.String(length=200), nullable=False),
        sa.Column("intro", sa.Text(), nullable=False),
        sa.Column("due_minutes", sa.Integer(), nullable=False),
        sa.Column("immediate_feedback", sa.Boolean(), nullable=False),
        sa.Column("sections", sa.JSON(), nullable=False),
        sa.Column("version", sa.Integer(), nullable=False),
        sa.Column("updated_at", app.core.db.UtcDateTime(timezone=True), nullable=False),
        sa.Column("updated_by_id", sa.Integer(), nullable=True),
        sa.ForeignKeyConstraint(
            ["course_id"],
            ["courses.id"],
            name=op.f("fk_worksheet_templates_course_id_courses"),
            ondelete="CASCADE",
        ),
        sa.ForeignKeyConstraint(
            ["updated_by_id"],
            ["users.id"],
            name=op.f("fk_worksheet_templates_updated_by_id_users"),
            ondelete="SET NULL",
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_worksheet_templates")),
        sa.UniqueConstraint("course_id", "lab", name=op.f("uq_worksheet_templates_course_id")),
    )
    op.create_table(
        "worksheets",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("template_id", sa.Integer(), nullable=False),
        sa.Column("team_id", sa.Integer(), nullable=False),
        sa.Column("course_id", sa.Integer(), nullable=False),
        sa.Column("lab", sa.Integer(), nullable=False),
        sa.Column(
            "session_id", sa.Integer(), nullable=True, comment="lab session, linked on merge"
        ),
        sa.Column("title", sa.String(length=200), nullable=False),
        sa.Column("immediate_feedback", sa.Boolean(), nullable=False),
        sa.Column("sections", sa.JSON(), nullable=False),
        sa.Column("template_version", sa.Integer(), nullable=False),
        sa.Column("status", sa.String(length=16), nullable=False),
        sa.Column("revision", sa.Integer(), nullable=False),
        sa.Column("opened_at", app.core.db.UtcDateTime(timezone=True), nullable=False),
        sa.Column("due_at", app.core.db.UtcDateTime(timezone=True), nullable=False),
        sa.Column("initial_due_at", app.core.db.UtcDateTime(timezone=True), nullable=False),
        sa.Column("first_saved_at", app.core.db.UtcDateTime(timezone=True), nullable=True),
        sa.Column("last_saved_at", app.core.db.UtcDateTime(timezone=True), nullable=True),
        sa.Column("submitted_at", app.core.db.UtcDateTime(timezone=True), nullable=True),
        sa.Column("first_submitted_at", app.core.db.UtcDateTime(timezone=True), nullable=True),
        sa.Column("submitted_by_id", sa.Integer(), nullable=True),
        sa.Column("returned_at", app.core.db.UtcDateTime(timezone=True), nullable=True),
        sa.ForeignKeyConstraint(
            ["course_id"],
            ["courses.id"],
            name=op.f("fk_worksheets_course_id_courses"),
            ondelete="CASCADE",
        ),
        sa.ForeignKeyConstraint(
            ["submitted_by_id"],
            ["users.id"],
            name=op.f("fk_worksheets_submitted_by_id_users"),
            ondelete="SET NULL",
        ),
        sa.ForeignKeyConstraint(
            ["team_id"], ["teams.id"], name=op.f("fk_worksheets_team_id_teams"), ondelete="CASCADE"
        ),
        sa.ForeignKeyConstraint(
            ["template_id"],
            ["worksheet_templates.id"],
            name=op.f("fk_worksheets_template_id_worksheet_templates"),
            ondelete="CASCADE",
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_worksheets")),
        sa.UniqueConstraint("team_id", "lab", name=op.f("uq_worksheets_team_id")),
    )
    with op.batch_alter_table("worksheets", schema=None) as batch_op:
        batch_op.create_index(batch_op.f("ix_worksheets_course_id"), ["course_id"], unique=False)
        batch_op.create_index(batch_op.f("ix_worksheets_due_at"), ["due_at"], unique=False)
        batch_op.create_index(batch_op.f("ix_worksheets_session_id"), ["session_id"], unique=False)
        batch_op.create_index(batch_op.f("ix_worksheets_status"), ["status"], unique=False)
        batch_op.create_index(
            batch_op.f("ix_worksheets_template_id"), ["template_id"], unique=False
        )

    op.create_table(
        "worksheet_answers",
        sa.Column("worksheet_id", sa.Integer(), nullable=False),
        sa.Column("question_key", sa.String(length=64), nullable=False),
        sa.Column("value", sa.JSON(), nullable=True),
        sa.Column("revision", sa.Integer(), nullable=False),
        sa.Column("client_id", sa.String(length=64), nullable=False),
        sa.Column("updated_by_id", sa.Integer(), nullable=True),
        sa.Column("updated_at", app.core.db.UtcDateTime(timezone=True), nullable=True),
        sa.Column("points", sa.Float(), nullable=True),
        sa.Column("comment", sa.Text(), nullable=False),
        sa.Column("matched", sa.Boolean(), nullable=True),
        sa.Column("graded_by_id", sa.Integer(), nullable=True),
        sa.Column("graded_at", app.core.db.UtcDateTime(timezone=True), nullable=True),
        sa.ForeignKeyConstraint(
            ["graded_by_id"],
            ["users.id"],
            name=op.f("fk_worksheet_answers_graded_by_id_users"),
            ondelete="SET NULL",
        ),
        sa.ForeignKeyConstraint(
            ["updated_by_id"],
            ["users.id"],
            name=op.f("fk_worksheet_answers_updated_by_id_users"),
            ondelete="SET NULL",
        ),
        sa.ForeignKeyConstraint(
            ["worksheet_id"],
            ["worksheets.id"],
            name=op.f("fk_worksheet_answers_worksheet_id_worksheets"),
            ondelete="CASCADE",
        ),
        sa.PrimaryKeyConstraint("worksheet_id", "question_key", name=op.f("pk_worksheet_answers")),
    )


def downgrade() -> None:
    op.drop_table("worksheet_answers")
    with op.batch_alter_table("worksheets", schema=None) as batch_op:
        batch_op.drop_index(batch_op.f("ix_worksheets_template_id"))
        batch_op.drop_index(batch_op.f("ix_worksheets_status"))
        batch_op.drop_index(batch_op.f("ix_worksheets_session_id"))
        batch_op.drop_index(batch_op.f("ix_worksheets_due_at"))
        batch_op.drop_index(batch_op.f("ix_worksheets_course_id"))

    op.drop_table("worksheets")
    op.drop_table("worksheet_templates")
