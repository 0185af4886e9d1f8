"""The SQL of the two hot paths (next trial, answer), compiled once per dialect, run on the DB-API.

Why: SQLAlchemy Core spends about 0.1-0.25 ms of Python per statement (cache keys, execution
context, row objects) and the answer path runs four statements, which at 300 answers/s was most of
a core (bench/app.py --profile). The statements are still written with SQLAlchemy against the ORM
tables (same names, quoting and type conversions: values go through the dialect's own bind
processors), so a schema change shows up here too; only the per-call machinery is skipped. Every
other query of the app stays on the ORM.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, cast

from sqlalchemy import (
    Boolean,
    DateTime,
    Integer,
    String,
    Table,
    bindparam,
    case,
    exists,
    func,
    insert,
    literal_column,
    select,
    update,
)
from sqlalchemy.engine import Dialect
from sqlalchemy.sql import ClauseElement
from sqlalchemy.sql.compiler import SQLCompiler

from .models import Participant, Response, Study, Trial

# A declarative model's __table__ is typed as a FromClause; for these models it is the Table.
_P = cast(Table, Participant.__table__)
_T = cast(Table, Trial.__table__)
_R = cast(Table, Response.__table__)
_S = cast(Table, Study.__table__)

ANSWER_COLUMNS = ("dimension", "direction", "rt_ms", "replays_a", "replays_b", "watch_coverage",
                  "blur_count", "screen_width", "screen_height", "rt_shown_ms", "visible_a", "visible_b")


@dataclass(frozen=True)
class Prepared:
    """One statement compiled for one dialect: its SQL text and how to order and convert values."""

    sql: str
    names: tuple[str, ...]            # bind names in the order of the placeholders
    positional: bool                  # qmark/format paramstyles take a tuple, named ones a dict
    processors: tuple[tuple[str, Callable[[Any], Any]], ...]
    batch_rows: bool = False          # psycopg2: send many rows in one round trip (run_many)

    def params(self, values: Mapping[str, Any]) -> tuple[Any, ...] | dict[str, Any]:
        """The DB-API parameters for `values` (a mapping of bind name to Python value)."""
        if self.processors:
            values = dict(values)
            for name, proc in self.processors:
                v = values[name]
                if v is not None:
                    values[name] = proc(v)
        if self.positional:
            return tuple(values[n] for n in self.names)
        return {n: values[n] for n in self.names}

    def run(self, cursor: Any, values: Mapping[str, Any]) -> Any:
        cursor.execute(self.sql, self.params(values))
        return cursor

    def run_many(self, cursor: Any, rows: list[Mapping[str, Any]]) -> None:
        params = [self.params(r) for r in rows]
        if self.batch_rows:
            # psycopg2's executemany is one round trip per row; a join inserts its whole trial
            # list while it holds the study lock, so there it is one round trip for all.
            from psycopg2.extras import execute_batch

            execute_batch(cursor, self.sql, params, page_size=max(1, len(params)))
        else:
            cursor.executemany(self.sql, params)


def prepare(stmt: ClauseElement, dialect: Dialect) -> Prepared:
    """Compile `stmt` for `dialect` once. Every value must be a named bindparam (anonymous ones
    are named differently per dialect); expanding (IN) parameters are refused."""
    compiled = stmt.compile(dialect=dialect)
    if not isinstance(compiled, SQLCompiler):  # DDL compiles to a DDLCompiler: nothing to prepare
        raise ValueError("only SQL statements (not DDL) can be prepared")
    if getattr(compiled, "literal_execute_params", None) or getattr(compiled, "post_compile_params", None):
        raise ValueError("statements with expanding or literal-execute parameters cannot be prepared")
    names = tuple(compiled.positiontup or ()) if dialect.positional else tuple(compiled.binds)
    procs = []
    for name in dict.fromkeys(names):
        bp = compiled.binds[name]
        if not bp.required:  # a literal turned into an anonymous bind: its name is not ours to fill
            raise ValueError(f"bind {name!r} has a fixed value; use a named bindparam for every value")
        proc = bp.type.dialect_impl(dialect).bind_processor(dialect)
        if proc is not None:
            procs.append((name, proc))
    return Prepared(str(compiled), names, bool(dialect.positional), tuple(procs),
                    batch_rows=dialect.driver == "psycopg2")


# A token's participant with its whole list and answers in ONE query (a participant without trials
# still gives one row, its trial columns NULL). `stale` says whether the reservation should be
# extended, computed by the database so that no timestamp is parsed per request.
PARTICIPANT_TRIALS = (
    select(_P.c.id, _P.c.status, _P.c.slot, _P.c.held_slot,
           (_P.c.reserved_until < bindparam("fresh", type_=DateTime())).label("stale"),
           _T.c.id, _T.c.kind, _T.c.clip_a, _T.c.clip_b, _T.c.left_role, _T.c.true_dimension,
           _T.c.true_direction, _T.c.expected_dimension, _T.c.expected_direction, _T.c.video_failed,
           _R.c.trial_id, _R.c.dimension, _R.c.direction)
    .select_from(_P.outerjoin(_T, _T.c.participant_id == _P.c.id).outerjoin(_R, _R.c.trial_id == _T.c.id))
    .where(_P.c.token_hash == bindparam("token_hash", type_=String()),
           _P.c.study_id == bindparam("study_id", type_=Integer()))
    .order_by(_T.c.index))
PARTICIPANT_EXISTS = select(_P.c.id).where(_P.c.id == bindparam("pid", type_=String()))
COUNT_ANSWERS = select(func.count()).select_from(_R).where(_R.c.participant_id == bindparam("pid", type_=String()))
SLOT_TAKEN = select(func.count()).select_from(_P).where(_P.c.study_id == bindparam("study_id", type_=Integer()),
                                                       _P.c.held_slot == bindparam("slot", type_=Integer()))
INSERT_ANSWER = insert(_R).values(
    trial_id=bindparam("v_trial_id", type_=String()), participant_id=bindparam("v_pid", type_=String()),
    answered_at=bindparam("v_now", type_=DateTime()), video_failed=bindparam("v_failed", type_=Boolean()),
    **{c: bindparam(f"v_{c}", type_=_R.c[c].type) for c in ANSWER_COLUMNS})
TOUCH = (update(_P).where(_P.c.id == bindparam("pid", type_=String()))
         .values(last_seen_at=bindparam("v_now", type_=DateTime()),
                 reserved_until=bindparam("v_until", type_=DateTime())))
REVIVE = (update(_P).where(_P.c.id == bindparam("pid", type_=String()))
          .values(last_seen_at=bindparam("v_now", type_=DateTime()),
                  reserved_until=bindparam("v_until", type_=DateTime()),
                  status=bindparam("v_status", type_=String()), held_slot=bindparam("v_held", type_=Integer())))
COMPLETE = (update(_P).where(_P.c.id == bindparam("pid", type_=String()))
            .values(status=bindparam("v_status", type_=String()), completed_at=bindparam("v_now", type_=DateTime())))
COMPLETE_RECLAIM = (update(_P).where(_P.c.id == bindparam("pid", type_=String()))
                    .values(status=bindparam("v_status", type_=String()), completed_at=bindparam("v_now", type_=DateTime()),
                            held_slot=bindparam("v_held", type_=Integer())))

# Participant creation (one per run, but it holds the write lock, so it is kept short as well).
_sid = bindparam("study_id", type_=Integer())
PARTICIPANT_BY_EXTERNAL = select(_P.c.id, _P.c.token_hash, _P.c.status, _P.c.slot, _P.c.held_slot).where(
    _P.c.study_id == _sid, _P.c.external_id == bindparam("external_id", type_=String()))
# Joining takes the study's row lock before it picks a design row (FOR UPDATE; SQLite has no row
# locks and needs none, its BEGIN IMMEDIATE already serialises writers): several server processes
# then pick free rows one after the other instead of racing for the same one.
LOCK_STUDY = select(_S.c.paused).where(_S.c.id == _sid).with_for_update()
EXPIRE_RESERVATIONS = (update(_P).where(_P.c.study_id == _sid, _P.c.status == bindparam("active", type_=String()),
                                        _P.c.reserved_until < bindparam("now", type_=DateTime()))
                       .values(status=bindparam("v_abandoned", type_=String()),
                               held_slot=bindparam("v_none", type_=Integer())))
_COUNT_HELD = (select(func.count()).select_from(_P).where(_P.c.study_id == _sid, _P.c.held_slot.is_not(None))
               .scalar_subquery())
_Q = _P.alias("q")
_0, _1 = literal_column("0", Integer()), literal_column("1", Integer())  # inline, not binds
_after_gap = (select(func.min(_P.c.held_slot) + _1)
              .where(_P.c.study_id == _sid, _P.c.held_slot.is_not(None),
                     ~exists().where(_Q.c.study_id == _sid, _Q.c.held_slot == _P.c.held_slot + _1))
              .scalar_subquery())
# the smallest design row nobody holds: 0 if free, else one past the first held row whose
# successor is free (the unique (study_id, held_slot) index answers both probes)
_FIRST_FREE = case((~exists().where(_P.c.study_id == _sid, _P.c.held_slot == _0), _0), else_=_after_gap)
# (rows held, the first free row) in one round trip: a join asks both while it holds the study lock
HELD_AND_FIRST_FREE = select(_COUNT_HELD.label("held"), _FIRST_FREE.label("first_free"))
_PARTICIPANT_COLUMNS = ("id", "study_id", "external_id", "study_ext", "session_ext", "token_hash", "seed", "slot",
                        "held_slot", "status", "n_options", "created_at", "last_seen_at", "reserved_until",
                        "user_agent", "preflight", "address_hash")
# The join limit per client address: runs started from one (hashed) address since an instant.
JOINS_FROM_ADDRESS = select(func.count(), func.min(_P.c.created_at)).where(
    _P.c.study_id == _sid, _P.c.address_hash == bindparam("address_hash", type_=String()),
    _P.c.created_at >= bindparam("since", type_=DateTime()))
INSERT_PARTICIPANT = insert(_P).values(
    **{c: bindparam(f"v_{c}", type_=_P.c[c].type) for c in _PARTICIPANT_COLUMNS})
TRIAL_COLUMNS = ("id", "participant_id", "index", "kind", "pair_id", "base", "swapped", "left_role", "clip_a",
                 "clip_b", "true_dimension", "true_direction", "magnitude", "expected_dimension",
                 "expected_direction", "video_failed", "replaces", "duration_a_s", "duration_b_s")
INSERT_TRIAL = insert(_T).values(**{c: bindparam(f"v_{c}", type_=_T.c[c].type) for c in TRIAL_COLUMNS})


class Statements:
    """The hot statements compiled for one dialect (built once per app)."""

    def __init__(self, dialect: Dialect) -> None:
        self.participant_trials = prepare(PARTICIPANT_TRIALS, dialect)
        self.participant_exists = prepare(PARTICIPANT_EXISTS, dialect)
        self.count_answers = prepare(COUNT_ANSWERS, dialect)
        self.slot_taken = prepare(SLOT_TAKEN, dialect)
        self.insert_answer = prepare(INSERT_ANSWER, dialect)
        self.touch = prepare(TOUCH, dialect)
        self.revive = prepare(REVIVE, dialect)
        self.complete = prepare(COMPLETE, dialect)
        self.complete_reclaim = prepare(COMPLETE_RECLAIM, dialect)
        self.participant_by_external = prepare(PARTICIPANT_BY_EXTERNAL, dialect)
        self.lock_study = prepare(LOCK_STUDY, dialect)
        self.expire_reservations = prepare(EXPIRE_RESERVATIONS, dialect)
        self.held_and_first_free = prepare(HELD_AND_FIRST_FREE, dialect)
        self.joins_from_address = prepare(JOINS_FROM_ADDRESS, dialect)
        self.insert_participant = prepare(INSERT_PARTICIPANT, dialect)
        self.insert_trial = prepare(INSERT_TRIAL, dialect)
