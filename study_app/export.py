"""The responses export: one row per answered (or reported-as-not-playing) trial.

The column order and meaning are agreed with analysis (docs/study-app.md); the CLI, the admin
download and `export_dataframe` all go through `export_rows`, so they cannot disagree.
"""

from __future__ import annotations

import csv
import io
import json
from datetime import datetime
from pathlib import Path
from typing import Any

from sqlalchemy import Engine, inspect, or_, select

from .db import make_engine, normalise_url
from .models import Participant, Response, Study, Trial

COLUMNS: tuple[str, ...] = (
    "participant_id", "external_id", "trial_index", "trial_id", "pair_id", "kind", "base",
    "true_dimension", "true_direction", "magnitude", "clip_a", "clip_b", "response_dimension",
    "response_direction", "correct_dimension", "correct", "rt_ms", "answered_at",
    "study", "participant_status", "swapped", "left_role", "n_options", "expected_dimension",
    "expected_direction", "replays_a", "replays_b", "watch_coverage", "blur_count", "screen_width",
    "screen_height", "video_failed", "participant_started_at", "participant_completed_at",
)
FORMATS = ("csv", "json")


class ExportError(RuntimeError):
    """The database cannot be exported (missing, not a gesturelab database)."""


def iso(dt: datetime | None) -> str | None:
    return None if dt is None else dt.isoformat(timespec="milliseconds") + "Z"


def _b(v: bool) -> int:
    return 1 if v else 0


def _engine(db: str | Engine) -> tuple[Engine, bool]:
    if isinstance(db, Engine):
        return db, False
    url = normalise_url(db)
    if url.startswith("sqlite:///") and url != "sqlite:///:memory:":
        path = Path(url[len("sqlite:///"):])
        if not path.is_file():
            raise ExportError(f"{path}: no such database file")
    try:
        engine = make_engine(url)
        tables = set(inspect(engine).get_table_names())
    except Exception as e:  # driver errors: bad host, refused connection, bad file
        raise ExportError(f"{db}: cannot open the database: {str(e).splitlines()[0]}") from None
    missing = {"participants", "trials", "responses", "studies"} - tables
    if missing:
        engine.dispose()
        raise ExportError(f"{db}: not a gesturelab study database (missing tables: {', '.join(sorted(missing))})")
    return engine, True


def export_rows(db: str | Engine, study: str | None = None) -> list[dict[str, Any]]:
    """Rows (dicts in COLUMNS order) of every answered or video-failed trial, by participant and index."""
    engine, own = _engine(db)
    try:
        q = (select(Trial, Participant, Study.name, Response)
             .join(Participant, Trial.participant_id == Participant.id)
             .join(Study, Participant.study_id == Study.id)
             .outerjoin(Response, Response.trial_id == Trial.id)
             .where(or_(Response.trial_id.is_not(None), Trial.video_failed.is_(True)))
             .order_by(Study.name, Participant.created_at, Participant.id, Trial.index))
        if study is not None:
            q = q.where(Study.name == study)
        with engine.connect() as conn:
            from sqlalchemy.orm import Session
            with Session(bind=conn) as s:
                return [_row(t, p, name, r) for t, p, name, r in s.execute(q)]
    finally:
        if own:
            engine.dispose()


def _row(t: Trial, p: Participant, study: str, r: Response | None) -> dict[str, Any]:
    if t.kind == "catch":
        exp_dim, exp_dir = None, None
    elif t.kind == "attention":
        exp_dim, exp_dir = t.expected_dimension, t.expected_direction
    else:
        exp_dim, exp_dir = t.true_dimension, t.true_direction
    failed = t.video_failed and r is None
    rd = None if r is None else r.dimension
    rdir = None if r is None else r.direction
    cdim = None if failed else _b(rd == exp_dim)
    corr = None if failed else _b(rd == exp_dim and rdir == exp_dir)
    row = {
        "participant_id": p.id, "external_id": p.external_id, "trial_index": t.index,
        "trial_id": t.id, "pair_id": t.pair_id, "kind": t.kind, "base": t.base,
        "true_dimension": t.true_dimension, "true_direction": t.true_direction,
        "magnitude": t.magnitude, "clip_a": t.clip_a, "clip_b": t.clip_b,
        "response_dimension": rd, "response_direction": rdir, "correct_dimension": cdim,
        "correct": corr, "rt_ms": None if r is None else r.rt_ms,
        "answered_at": iso(r.answered_at) if r is not None else None,
        "study": study, "participant_status": p.status, "swapped": _b(t.swapped),
        "left_role": t.left_role, "n_options": p.n_options,
        # only attention trials carry an expected answer column (agreed with analysis.load)
        "expected_dimension": exp_dim if t.kind == "attention" else None,
        "expected_direction": exp_dir if t.kind == "attention" else None,
        "replays_a": None if r is None else r.replays_a, "replays_b": None if r is None else r.replays_b,
        "watch_coverage": None if r is None else r.watch_coverage,
        "blur_count": None if r is None else r.blur_count,
        "screen_width": None if r is None else r.screen_width,
        "screen_height": None if r is None else r.screen_height,
        "video_failed": _b(t.video_failed), "participant_started_at": iso(p.created_at),
        "participant_completed_at": iso(p.completed_at),
    }
    return {c: row[c] for c in COLUMNS}


def to_csv(rows: list[dict[str, Any]]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(COLUMNS)
    for row in rows:
        w.writerow(["" if row[c] is None else row[c] for c in COLUMNS])
    return buf.getvalue()


def to_json(rows: list[dict[str, Any]]) -> str:
    return json.dumps({"columns": list(COLUMNS), "rows": rows}, indent=1, ensure_ascii=False) + "\n"


def render(rows: list[dict[str, Any]], fmt: str) -> str:
    if fmt not in FORMATS:
        raise ExportError(f"unknown export format {fmt!r}; expected csv or json")
    return to_csv(rows) if fmt == "csv" else to_json(rows)


def write_export(db: str | Engine, path: str | Path, fmt: str = "csv") -> int:
    """Write the export to `path` (atomically: a failed export leaves no half file); returns rows."""
    rows = export_rows(db)
    text = render(rows, fmt)
    out = Path(path)
    tmp = out.with_name(out.name + ".part")
    tmp.write_text(text, encoding="utf-8")
    tmp.replace(out)
    return len(rows)


def export_dataframe(db_url: str | Engine):  # type: ignore[no-untyped-def]
    """The export as a pandas DataFrame, parsed from the same CSV text a file would hold."""
    import pandas as pd

    return pd.read_csv(io.StringIO(to_csv(export_rows(db_url))), dtype={"external_id": "string",
                       "participant_id": "string", "trial_id": "string", "pair_id": "string"})
