"""Alembic migrations of the study database (docs/study-app.md, "Schema versions").

Each revision is one schema version (``0001`` = version 1, ...); ``study_app.db.init_schema``
runs them, so a database is created or upgraded in place when the app starts, on SQLite and
PostgreSQL alike. ``versions/`` holds the revisions; ``env.py`` runs them on the connection the
app hands over (no alembic.ini).
"""
