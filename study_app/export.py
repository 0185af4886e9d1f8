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


_T, _P, _R, _S = Trial.__table__, Participant.__table__, Response.__table__, Study.__table__
_TRIAL = ("index", "id", "pair_id", "kind", "base", "true_dimension", "true_direction", "magnitude",
          "clip_a", "clip_b", "swapped", "left_role", "expected_dimension", "expected_direction", "video_failed")
_PARTICIPANT = ("id", "external_id", "status", "n_options", "created_at", "completed_at")
_RESPONSE = ("trial_id", "dimension", "direction", "rt_ms", "answered_at", "replays_a", "replays_b",
             "watch_coverage", "blur_count", "screen_width", "screen_height")


def export_rows(db: str | Engine, study: str | None = None) -> list[dict[str, Any]]:
    """Rows (dicts in COLUMNS order) of every answered or video-failed trial, by participant and index.

    One Core query over the ORM's tables (the dashboard runs this every refresh: ORM objects for
    every trial, participant and answer cost about three times as much).
    """
    engine, own = _engine(db)
    try:
        q = (select(*(_T.c[c].label(f"t_{c}") for c in _TRIAL), *(_P.c[c].label(f"p_{c}") for c in _PARTICIPANT),
                    _S.c.name.label("study"), *(_R.c[c].label(f"r_{c}") for c in _RESPONSE))
             .select_from(_T.join(_P, _T.c.participant_id == _P.c.id).join(_S, _P.c.study_id == _S.c.id)
                          .outerjoin(_R, _R.c.trial_id == _T.c.id))
             .where(or_(_R.c.trial_id.is_not(None), _T.c.video_failed.is_(True)))
             .order_by(_S.c.name, _P.c.created_at, _P.c.id, _T.c.index))
        if study is not None:
            q = q.where(_S.c.name == study)
        with engine.connect() as conn:
            return [_row(m) for m in conn.execute(q).mappings()]
    finally:
        if own:
            engine.dispose()


def _row(m: Any) -> dict[str, Any]:
    kind = m["t_kind"]
    if kind == "catch":
        exp_dim, exp_dir = None, None
    elif kind == "attention":
        exp_dim, exp_dir = m["t_expected_dimension"], m["t_expected_direction"]
    else:
        exp_dim, exp_dir = m["t_true_dimension"], m["t_true_direction"]
    answered = m["r_trial_id"] is not None
    failed = m["t_video_failed"] and not answered
    rd, rdir = m["r_dimension"], m["r_direction"]

    def answer(key: str) -> Any:
        return m[key] if answered else None

    row = {
        "participant_id": m["p_id"], "external_id": m["p_external_id"], "trial_index": m["t_index"],
        "trial_id": m["t_id"], "pair_id": m["t_pair_id"], "kind": kind, "base": m["t_base"],
        "true_dimension": m["t_true_dimension"], "true_direction": m["t_true_direction"],
        "magnitude": m["t_magnitude"], "clip_a": m["t_clip_a"], "clip_b": m["t_clip_b"],
        "response_dimension": rd, "response_direction": rdir,
        "correct_dimension": None if failed else _b(rd == exp_dim),
        "correct": None if failed else _b(rd == exp_dim and rdir == exp_dir),
        "rt_ms": answer("r_rt_ms"), "answered_at": iso(m["r_answered_at"]) if answered else None,
        "study": m["study"], "participant_status": m["p_status"], "swapped": _b(m["t_swapped"]),
        "left_role": m["t_left_role"], "n_options": m["p_n_options"],
        # only attention trials carry an expected answer column (agreed with analysis.load)
        "expected_dimension": exp_dim if kind == "attention" else None,
        "expected_direction": exp_dir if kind == "attention" else None,
        "replays_a": answer("r_replays_a"), "replays_b": answer("r_replays_b"),
        "watch_coverage": answer("r_watch_coverage"), "blur_count": answer("r_blur_count"),
        "screen_width": answer("r_screen_width"), "screen_height": answer("r_screen_height"),
        "video_failed": _b(m["t_video_failed"]), "participant_started_at": iso(m["p_created_at"]),
        "participant_completed_at": iso(m["p_completed_at"]),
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
