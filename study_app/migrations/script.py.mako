"""${message}

Revision ID: ${up_revision}
Revises: ${down_revision | comma,n}
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

from study_app.migrations.helpers import forget_version, record_version

revision = ${repr(up_revision)}
down_revision = ${repr(down_revision)}
branch_labels = None
depends_on = None
SCHEMA_VERSION = 0  # set: the number this revision brings the database to


def upgrade() -> None:
    ${upgrades if upgrades else "pass"}
    record_version(SCHEMA_VERSION)


def downgrade() -> None:
    ${downgrades if downgrades else "pass"}
    forget_version(SCHEMA_VERSION)
