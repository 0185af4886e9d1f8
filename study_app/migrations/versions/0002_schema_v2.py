"""Schema version 2: what issue 9 asked to be measured and exported.

The pre-flight result per participant, both clips' durations per trial, the time from the trial
being shown and each clip's visible playback per answer (docs/study-app.md, "Schema versions").

Revision ID: 0002
Revises: 0001
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

from study_app.migrations.helpers import forget_version, record_version

revision = "0002"
down_revision = "0001"
branch_labels = None
depends_on = None
SCHEMA_VERSION = 2
ADDED: dict[str, list[sa.Column[object]]] = {
    "participants": [sa.Column("preflight", sa.JSON(), nullable=True)],
    "trials": [sa.Column("duration_a_s", sa.Float(), nullable=True),
               sa.Column("duration_b_s", sa.Float(), nullable=True)],
    "responses": [sa.Column("rt_shown_ms", sa.Integer(), nullable=True),
                  sa.Column("visible_a", sa.Float(), nullable=True),
                  sa.Column("visible_b", sa.Float(), nullable=True)],
}


def upgrade() -> None:
    for table, columns in ADDED.items():
        for column in columns:
            op.add_column(table, column)
    record_version(SCHEMA_VERSION)


def downgrade() -> None:
    for table, columns in ADDED.items():
        with op.batch_alter_table(table) as batch:
            for column in columns:
                batch.drop_column(column.name)
    forget_version(SCHEMA_VERSION)
