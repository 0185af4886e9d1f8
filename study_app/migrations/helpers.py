"""What every revision does besides its own change: record its schema version.

The ``schema_version`` table predates Alembic (versions 1-3 were applied by hand-written
statements); it is kept, one row per version, because exports and the dashboard report it and
``init_schema`` reads it to stamp a database that Alembic has not seen yet.
"""

from __future__ import annotations

from datetime import UTC, datetime

import sqlalchemy as sa
from alembic import op

_VERSIONS = sa.table("schema_version", sa.column("version", sa.Integer),
                     sa.column("applied_at", sa.DateTime))


def record_version(version: int) -> None:
    op.bulk_insert(_VERSIONS, [{"version": version,
                                "applied_at": datetime.now(UTC).replace(tzinfo=None)}])


def forget_version(version: int) -> None:
    op.execute(_VERSIONS.delete().where(_VERSIONS.c.version == version))
