"""Schema version 1: studies, participants, their trials and responses, admins.

The schema the study app shipped with before migrations were tracked by Alembic (generated from
the version-1 models with Alembic's autogenerate, then checked by tests/study_app/test_migrations.py).

Revision ID: 0001
Revises:
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

from study_app.migrations.helpers import record_version

revision = "0001"
down_revision = None
branch_labels = None
depends_on = None
SCHEMA_VERSION = 1


def upgrade() -> None:
    op.create_table('admins',
    sa.Column('username', sa.String(length=64), nullable=False),
    sa.Column('password_hash', sa.String(length=256), nullable=False),
    sa.Column('updated_at', sa.DateTime(), nullable=False),
    sa.PrimaryKeyConstraint('username')
    )
    op.create_table('schema_version',
    sa.Column('version', sa.Integer(), nullable=False),
    sa.Column('applied_at', sa.DateTime(), nullable=False),
    sa.PrimaryKeyConstraint('version')
    )
    op.create_table('studies',
    sa.Column('id', sa.Integer(), autoincrement=True, nullable=False),
    sa.Column('name', sa.String(length=64), nullable=False),
    sa.Column('paused', sa.Boolean(), nullable=False),
    sa.Column('created_at', sa.DateTime(), nullable=False),
    sa.PrimaryKeyConstraint('id'),
    sa.UniqueConstraint('name')
    )
    op.create_table('participants',
    sa.Column('id', sa.String(length=32), nullable=False),
    sa.Column('study_id', sa.Integer(), nullable=False),
    sa.Column('external_id', sa.String(length=128), nullable=True),
    sa.Column('study_ext', sa.String(length=128), nullable=True),
    sa.Column('session_ext', sa.String(length=128), nullable=True),
    sa.Column('token_hash', sa.String(length=64), nullable=False),
    sa.Column('seed', sa.Integer(), nullable=False),
    sa.Column('slot', sa.Integer(), nullable=False),
    sa.Column('held_slot', sa.Integer(), nullable=True),
    sa.Column('status', sa.String(length=16), nullable=False),
    sa.Column('n_options', sa.Integer(), nullable=False),
    sa.Column('created_at', sa.DateTime(), nullable=False),
    sa.Column('last_seen_at', sa.DateTime(), nullable=False),
    sa.Column('reserved_until', sa.DateTime(), nullable=False),
    sa.Column('completed_at', sa.DateTime(), nullable=True),
    sa.Column('demographics', sa.JSON(), nullable=True),
    sa.Column('questionnaire', sa.JSON(), nullable=True),
    sa.Column('user_agent', sa.String(length=512), nullable=True),
    sa.ForeignKeyConstraint(['study_id'], ['studies.id'], ),
    sa.PrimaryKeyConstraint('id'),
    sa.UniqueConstraint('study_id', 'external_id', name='uq_participant_external'),
    sa.UniqueConstraint('study_id', 'held_slot', name='uq_participant_slot'),
    sa.UniqueConstraint('token_hash')
    )
    op.create_index(op.f('ix_participants_study_id'), 'participants', ['study_id'], unique=False)
    op.create_table('trials',
    sa.Column('id', sa.String(length=32), nullable=False),
    sa.Column('participant_id', sa.String(length=32), nullable=False),
    sa.Column('index', sa.Integer(), nullable=False),
    sa.Column('kind', sa.String(length=16), nullable=False),
    sa.Column('pair_id', sa.String(length=128), nullable=False),
    sa.Column('base', sa.String(length=128), nullable=False),
    sa.Column('swapped', sa.Boolean(), nullable=False),
    sa.Column('left_role', sa.String(length=1), nullable=False),
    sa.Column('clip_a', sa.String(length=128), nullable=False),
    sa.Column('clip_b', sa.String(length=128), nullable=False),
    sa.Column('true_dimension', sa.String(length=8), nullable=True),
    sa.Column('true_direction', sa.Integer(), nullable=True),
    sa.Column('magnitude', sa.Float(), nullable=True),
    sa.Column('expected_dimension', sa.String(length=8), nullable=True),
    sa.Column('expected_direction', sa.Integer(), nullable=True),
    sa.Column('video_failed', sa.Boolean(), nullable=False),
    sa.Column('replaces', sa.String(length=32), nullable=True),
    sa.ForeignKeyConstraint(['participant_id'], ['participants.id'], ),
    sa.PrimaryKeyConstraint('id'),
    sa.UniqueConstraint('participant_id', 'index', name='uq_trial_index')
    )
    op.create_index(op.f('ix_trials_participant_id'), 'trials', ['participant_id'], unique=False)
    op.create_table('responses',
    sa.Column('trial_id', sa.String(length=32), nullable=False),
    sa.Column('participant_id', sa.String(length=32), nullable=False),
    sa.Column('dimension', sa.String(length=8), nullable=True),
    sa.Column('direction', sa.Integer(), nullable=True),
    sa.Column('rt_ms', sa.Integer(), nullable=True),
    sa.Column('replays_a', sa.Integer(), nullable=False),
    sa.Column('replays_b', sa.Integer(), nullable=False),
    sa.Column('watch_coverage', sa.Float(), nullable=True),
    sa.Column('blur_count', sa.Integer(), nullable=False),
    sa.Column('screen_width', sa.Integer(), nullable=True),
    sa.Column('screen_height', sa.Integer(), nullable=True),
    sa.Column('video_failed', sa.Boolean(), nullable=False),
    sa.Column('detail', sa.Text(), nullable=True),
    sa.Column('answered_at', sa.DateTime(), nullable=False),
    sa.ForeignKeyConstraint(['participant_id'], ['participants.id'], ),
    sa.ForeignKeyConstraint(['trial_id'], ['trials.id'], ),
    sa.PrimaryKeyConstraint('trial_id')
    )
    op.create_index(op.f('ix_responses_participant_id'), 'responses', ['participant_id'], unique=False)

    record_version(SCHEMA_VERSION)


def downgrade() -> None:
    for table in ("responses", "trials", "participants", "studies", "schema_version", "admins"):
        op.drop_table(table)
