"""station calibrations: the Lab 1 page's default fit (with Coulomb friction) beside the linear one

Revision ID: 0014
Revises: 0013
Create Date: 2026-12-22 13:40:00.000000
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0014"
down_revision: str | None = "0013"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

COLUMNS = ("friction_k", "friction_zeta", "friction_wn_rad_s", "friction_coulomb")


def upgrade() -> None:
    with op.batch_alter_table("station_calibrations") as batch:
        for name in COLUMNS:
            batch.add_column(sa.Column(name, sa.Float(), nullable=True))


def downgrade() -> None:
    with op.batch_alter_table("station_calibrations") as batch:
        for name in reversed(COLUMNS):
            batch.drop_column(name)
