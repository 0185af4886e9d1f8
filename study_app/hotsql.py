"""Statements compiled once per dialect and run on the DB-API: how the hot paths (join, next
trial, answer) execute the repository's statements (study_app/repository.py).

Why: SQLAlchemy Core spends about 0.1-0.25 ms of Python per statement (cache keys, execution
context, row objects) and the answer path runs four statements, which at 300 answers/s was most of
a core (bench/app.py --profile). The statements are still written with SQLAlchemy against the ORM
tables (same names, quoting and type conversions: values go through the dialect's own bind
processors), so a schema change shows up there too; only the per-call machinery is skipped.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from sqlalchemy.engine import Dialect
from sqlalchemy.sql import ClauseElement
from sqlalchemy.sql.compiler import SQLCompiler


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

    def run_many(self, cursor: Any, rows: Sequence[Mapping[str, Any]]) -> None:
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
