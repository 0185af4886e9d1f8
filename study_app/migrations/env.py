"""Alembic's entry point: run the migrations on the connection ``init_schema`` passes in.

There is no alembic.ini and no URL here: the app's own engine (with its SQLite pragmas) opens the
connection, and the caller's transaction holds the write lock, so two processes starting at once
upgrade one after the other.
"""

from __future__ import annotations

from alembic import context

from study_app.models import Base

connection = context.config.attributes["connection"]
context.configure(connection=connection, target_metadata=Base.metadata,
                  render_as_batch=True)  # SQLite alters tables by copying them (batch mode)
with context.begin_transaction():
    context.run_migrations()
