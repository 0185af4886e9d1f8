"""Schema version 3: shared limits and revocable sessions (issue 10).

Login attempts in the database (so every server process counts the same attempts), a session
generation per admin (log-out and a password change end every session), and a keyed hash of the
client address per participant (the join limit per address).

Revision ID: 0003
Revises: 0002
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

from study_app.migrations.helpers import forget_version, record_version

revision = "0003"
down_revision = "0002"
branch_labels = None
depends_on = None
SCHEMA_VERSION = 3


def upgrade() -> None:
    op.create_table(
        "login_attempts",
        sa.Column("id", sa.Integer(), autoincrement=True, nullable=False),
        sa.Column("key", sa.String(length=128), nullable=False),
        sa.Column("attempted_at", sa.DateTime(), nullable=False),
        sa.PrimaryKeyConstraint("id"),
    )
    op.create_index(op.f("ix_login_attempts_attempted_at"), "login_attempts", ["attempted_at"])
    op.create_index(op.f("ix_login_attempts_key"), "login_attempts", ["key"])
    op.add_column("admins", sa.Column("session_generation", sa.Integer(), server_default="0",
                                      nullable=False))
    op.add_column("participants", sa.Column("address_hash", sa.String(length=64), nullable=True))
    op.create_index(op.f("ix_participants_address_hash"), "participants", ["address_hash"])
    record_version(SCHEMA_VERSION)


def downgrade() -> None:
    op.drop_index(op.f("ix_participants_address_hash"), table_name="participants")
    with op.batch_alter_table("participants") as batch:
        batch.drop_column("address_hash")
    with op.batch_alter_table("admins") as batch:
        batch.drop_column("session_generation")
    op.drop_table("login_attempts")
    forget_version(SCHEMA_VERSION)
