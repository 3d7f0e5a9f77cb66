"""station health: calibration baselines, health checks, run purposes, simulated twins

Revision ID: 0008
Revises: 0007
Create Date: 2026-12-15 04:57:24.020937
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

import app.core.db

revision: str = "0008"
down_revision: str | None = "0007"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    op.create_table(
        "station_calibrations",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("station_id", sa.Integer(), nullable=False),
        sa.Column("run_id", sa.Integer(), nullable=True),
        sa.Column("k", sa.Float(), nullable=False),
        sa.Column("zeta", sa.Float(), nullable=False),
        sa.Column("wn_rad_s", sa.Float(), nullable=False),
        sa.Column("deadzone", sa.Float(), nullable=False),
        sa.Column("residual_rms_deg", sa.Float(), nullable=False),
        sa.Column("fitted_at", app.core.db.UtcDateTime(timezone=True), nullable=False),
        sa.ForeignKeyConstraint(
            ["run_id"],
            ["runs.id"],
            name=op.f("fk_station_calibrations_run_id_runs"),
            ondelete="SET NULL",
        ),
        sa.ForeignKeyConstraint(
            ["station_id"],
            ["stations.id"],
            name=op.f("fk_station_calibrations_station_id_stations"),
            ondelete="CASCADE",
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_station_calibrations")),
    )
    with op.batch_alter_table("station_calibrations", schema=None) as batch_op:
        batch_op.create_index(
            batch_op.f("ix_station_calibrations_station_id"), ["station_id"], unique=False
        )

    with op.batch_alter_table("runs", schema=None) as batch_op:
        batch_op.add_column(
            sa.Column("purpose", sa.String(length=16), server_default="experiment", nullable=False)
        )
        batch_op.add_column(sa.Column("twin_of_station_id", sa.Integer(), nullable=True))
        batch_op.alter_column("created_by_id", existing_type=sa.INTEGER(), nullable=True)
        batch_op.create_foreign_key(
            batch_op.f("fk_runs_twin_of_station_id_stations"),
            "stations",
            ["twin_of_station_id"],
            ["id"],
            ondelete="SET NULL",
        )

    with op.batch_alter_table("stations", schema=None) as batch_op:
        batch_op.add_column(
            sa.Column("last_health_at", app.core.db.UtcDateTime(timezone=True), nullable=True)
        )
        batch_op.add_column(sa.Column("last_health_ok", sa.Boolean(), nullable=True))
        batch_op.add_column(sa.Column("last_health_detail", sa.String(length=500), nullable=True))


def downgrade() -> None:
    with op.batch_alter_table("station_calibrations", schema=None) as batch_op:
        batch_op.drop_index(batch_op.f("ix_station_calibrations_station_id"))

    op.drop_table("station_calibrations")

    with op.batch_alter_table("stations", schema=None) as batch_op:
        batch_op.drop_column("last_health_detail")
        batch_op.drop_column("last_health_ok")
        batch_op.drop_column("last_health_at")

    # Health checks have no creator; the old schema cannot hold them.
    op.execute("DELETE FROM runs WHERE created_by_id IS NULL")
    with op.batch_alter_table("runs", schema=None) as batch_op:
        batch_op.drop_constraint(
            batch_op.f("fk_runs_twin_of_station_id_stations"), type_="foreignkey"
        )
        batch_op.alter_column("created_by_id", existing_type=sa.INTEGER(), nullable=False)
        batch_op.drop_column("twin_of_station_id")
        batch_op.drop_column("purpose")
