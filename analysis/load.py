"""Loading and validating the responses export into one tidy frame.

Every value is checked (codes, directions, kinds, booleans, numbers) and a problem raises
:class:`ResponseDataError` naming the source, the column, the rows (CSV line numbers, the header
being line 1, or DataFrame index labels) and the cause. ``correct`` and ``correct_dimension`` are
recomputed from the answer and the truth; an export whose stored values disagree is rejected
rather than silently trusted or silently fixed, because a disagreement means the app scored
differently from the analysis. Rows with ``video_failed = 1`` are dropped (their count is kept in
``df.attrs["video_failed_dropped"]``).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from common.vocabulary import DIMENSIONS, n_options

from .scoring import answer_labels, derive_correct

REQUIRED_COLUMNS: tuple[str, ...] = (
    "participant_id", "external_id", "trial_index", "trial_id", "pair_id", "kind", "base",
    "true_dimension", "true_direction", "magnitude", "clip_a", "clip_b", "response_dimension",
    "response_direction", "correct_dimension", "correct", "rt_ms", "answered_at",
)
"""The export columns of docs/contracts.md: an export without any of them is rejected."""

EXTENDED_COLUMNS: dict[str, object] = {
    "study": "", "participant_status": "completed", "swapped": 0, "left_role": "A",
    "n_options": None, "expected_dimension": "", "expected_direction": "", "replays_a": 0,
    "replays_b": 0, "watch_coverage": "", "blur_count": 0, "screen_width": "", "screen_height": "",
    "video_failed": 0, "participant_started_at": "", "participant_completed_at": "",
}
"""Columns agreed with the study app beyond the contract, with the value assumed when absent.

A contract-only export counts its participants as completed, nothing as swapped, and infers
``n_options``: 13 when it holds catch trials or "no difference" answers, else 12.
"""

OPTIONAL_NUMBERS: dict[str, tuple[bool, float | None, float | None]] = {
    "rt_shown_ms": (False, 0, None), "visible_a": (False, 0, 1), "visible_b": (False, 0, 1),
    "duration_a_s": (False, 0, None), "duration_b_s": (False, 0, None), "seed": (True, None, None),
    "slot": (True, 0, None), "demo_age": (True, 0, None), "demo_screen_width": (False, 0, None),
    "demo_screen_height": (False, 0, None), "q_difficulty": (True, 1, 5),
}
"""Numeric columns of schema version 2 (integer?, low, high): optional, empty allowed, NaN when absent."""
OPTIONAL_BOOLEANS: tuple[str, ...] = ("q_videos_ok",)
"""0/1 columns that may be empty (an unanswered question): nullable Int64, <NA> when absent."""
OPTIONAL_TEXT: tuple[str, ...] = (
    "user_agent", "demo_gender", "demo_handedness", "demo_native_language", "demo_device", "q_strategy",
    "q_comments", "preflight",
)
"""Free-text columns (``preflight`` is the pre-flight check as compact JSON): '' when absent."""
OPTIONAL_COLUMNS: tuple[str, ...] = (*OPTIONAL_NUMBERS, *OPTIONAL_BOOLEANS, *OPTIONAL_TEXT)

TEXT_COLUMNS: tuple[str, ...] = (
    "participant_id", "external_id", "trial_id", "pair_id", "base", "clip_a", "clip_b", "answered_at", "study",
    "participant_started_at", "participant_completed_at", *OPTIONAL_TEXT,
)
"""Columns of free text: where the study app's CSV neutralised a formula-like cell (a quote put
before = + - @ tab CR or a quote, docs/study-app.md), reading a CSV file takes the quote off."""
_NEUTRALISED = ("'=", "'+", "'-", "'@", "'\t", "'\r", "''")

KINDS = ("test", "catch", "practice", "attention")
STATUSES = ("active", "completed", "abandoned", "returned")
VALIDATED_FLAG = "gesturelab.analysis.validated"

_DIRECTIONS = {"1": 1, "+1": 1, "1.0": 1, "+1.0": 1, "-1": -1, "-1.0": -1}
_BOOLS = {"0": 0, "1": 1, "0.0": 0, "1.0": 1, "false": 0, "true": 1}
_MAX_ROWS_SHOWN = 5


class ResponseDataError(ValueError):
    """A responses export that cannot be analysed; names source, column, rows and problem."""

    def __init__(self, source: str, column: str | None, rows: Sequence[object], problem: str):
        self.source, self.column, self.rows, self.problem = source, column, list(rows), problem
        where = f"column '{column}'" if column else "table"
        if self.rows:
            shown = ", ".join(str(r) for r in self.rows[:_MAX_ROWS_SHOWN])
            more = f" (+{len(self.rows) - _MAX_ROWS_SHOWN} more)" if len(self.rows) > _MAX_ROWS_SHOWN else ""
            where += f", {'line' if source != '<DataFrame>' else 'row'}{'s' if len(self.rows) > 1 else ''} {shown}{more}"
        super().__init__(f"{source}: {where}: {problem}")


class _Checker:
    """Holds the text view of the table and turns bad cells into ResponseDataError."""

    def __init__(self, raw: pd.DataFrame, source: str, labels: np.ndarray):
        self.raw, self.source, self.labels = raw, source, labels
        self.text = {c: _as_text(raw[c]) for c in raw.columns}

    def fail(self, column: str | None, mask: np.ndarray, problem: str) -> None:
        mask = np.asarray(mask, dtype=bool)
        if mask.any():
            bad = self.labels[mask]
            if column is not None:
                examples = sorted({repr(v) for v in self.text[column].to_numpy()[mask][:3]})
                problem = f"{problem} (got {', '.join(examples)})"
            raise ResponseDataError(self.source, column, bad.tolist(), problem)

    def choice(self, column: str, allowed: Sequence[str], *, empty_ok: np.ndarray | bool) -> pd.Series:
        t = self.text[column]
        bad = ~t.isin(list(allowed)) & ~((t == "") & empty_ok)
        self.fail(column, bad.to_numpy(), f"must be one of {', '.join(allowed)}" + (" or empty" if np.any(empty_ok) else ""))
        return t

    def direction(self, column: str, *, empty_ok: np.ndarray | bool) -> pd.Series:
        t = self.text[column]
        val = t.map(_DIRECTIONS)
        bad = val.isna() & ~((t == "") & empty_ok)
        self.fail(column, bad.to_numpy(), "a direction must be +1 or -1")
        return val.astype("Int64")

    def number(self, column: str, *, empty_ok: np.ndarray | bool, integer: bool = False,
               low: float | None = None, high: float | None = None) -> pd.Series:
        t = self.text[column]
        val = pd.to_numeric(t.where(t != "", None), errors="coerce")
        empty = (t == "").to_numpy()
        nonnum = val.isna().to_numpy() & ~empty
        self.fail(column, nonnum, "must be a number")
        self.fail(column, empty & ~np.asarray(empty_ok, dtype=bool) & np.ones(len(t), bool), "must not be empty")
        v = val.to_numpy(dtype=float)
        with np.errstate(invalid="ignore"):
            if integer:
                self.fail(column, ~np.isnan(v) & (v != np.round(v)), "must be an integer")
            if low is not None:
                self.fail(column, v < low, f"must be >= {low:g}")
            if high is not None:
                self.fail(column, v > high, f"must be <= {high:g}")
        return pd.Series(v, index=t.index)

    def boolean(self, column: str) -> pd.Series:
        t = self.text[column].str.lower()
        val = t.map(_BOOLS)
        self.fail(column, val.isna().to_numpy(), "a boolean must be 0 or 1")
        return val.astype(np.int64)


def _as_text(s: pd.Series) -> pd.Series:
    """Cells as stripped strings; missing values (None, NaN, NA) as ''."""
    return s.astype("string").fillna("").str.strip().astype(object)


def read_csv_text(source: str | Path) -> tuple[str, pd.DataFrame, np.ndarray]:
    """(name, every cell as text, the CSV line of each row) of an export file; a missing or
    unreadable file is a ResponseDataError. Shared by the loaders of every paradigm's table."""
    path = Path(source)
    name = str(path)
    if not path.is_file():
        raise ResponseDataError(name, None, [], "file not found")
    try:
        raw = pd.read_csv(path, dtype=str, keep_default_na=False, skipinitialspace=True)
    except (pd.errors.ParserError, UnicodeDecodeError, pd.errors.EmptyDataError) as exc:
        raise ResponseDataError(name, None, [], f"not a readable CSV file: {exc}") from None
    return name, raw, np.arange(len(raw), dtype=object) + 2  # line 1 is the header


def load_responses(source: str | Path | pd.DataFrame) -> pd.DataFrame:
    """Read and validate a responses export (CSV path or DataFrame) into a tidy frame.

    The result has one row per usable answered trial (video failures dropped), typed columns
    (``true_direction``/``response_direction`` nullable integers, booleans 0/1, empty strings for
    absent codes), recomputed ``correct``/``correct_dimension``, and derived columns ``answer``
    (e.g. ``spc+1`` or ``none``), ``manifest_direction`` (direction of the pair as designed) and
    ``chance`` (1 / n_options). Loading an already loaded frame returns an equal frame.
    """
    if isinstance(source, pd.DataFrame):
        name = "<DataFrame>"
        raw = source.copy()
        labels = np.asarray(raw.index.tolist(), dtype=object)
    else:
        if "://" in str(source):
            raise ResponseDataError(str(source), None, [], "a database URL: the analysis reads exports only; use "
                                    "`gesturelab analyze URL` or pass study_app.export.export_dataframe(URL)")
        name, raw, labels = read_csv_text(source)
        for col in TEXT_COLUMNS:  # only text: numbers such as -1 were never prefixed
            if col in raw.columns:
                raw[col] = raw[col].map(_unneutralise)
    missing = [c for c in REQUIRED_COLUMNS if c not in raw.columns]
    if missing:
        raise ResponseDataError(name, missing[0], [], f"missing required column(s) {', '.join(repr(m) for m in missing)}")
    for col, default in EXTENDED_COLUMNS.items():
        if col not in raw.columns:
            raw[col] = _infer_n_options(raw) if col == "n_options" else default
    for col in OPTIONAL_COLUMNS:  # exports from before schema version 2 have none of these
        if col not in raw.columns:
            raw[col] = ""
    ck = _Checker(raw.reset_index(drop=True), name, labels)
    return _validate(ck)


def _unneutralise(v: object) -> object:
    """A CSV text cell with the export's anti-formula quote removed."""
    return v[1:] if isinstance(v, str) and v.startswith(_NEUTRALISED) else v


def _infer_n_options(raw: pd.DataFrame) -> int:
    kind = _as_text(raw["kind"])
    resp = _as_text(raw["response_dimension"])
    with_none = bool((kind == "catch").any() or ((kind == "test") & (resp == "")).any())
    return n_options(no_difference=with_none)


def _validate(ck: _Checker) -> pd.DataFrame:
    t = ck.text
    n = len(ck.raw)
    out = pd.DataFrame(index=pd.RangeIndex(n))
    for col in ("participant_id", "trial_id"):
        ck.fail(col, (t[col] == "").to_numpy(), "must not be empty")
    kind = ck.choice("kind", KINDS, empty_ok=False)
    failed = ck.boolean("video_failed")
    vf = failed.to_numpy() == 1
    has_truth = kind.isin(["test", "practice"]).to_numpy()
    no_truth = kind.isin(["catch", "attention"]).to_numpy()
    true_dim = ck.choice("true_dimension", DIMENSIONS, empty_ok=kind.isin(["practice", "catch", "attention"]).to_numpy())
    ck.fail("true_dimension", no_truth & (true_dim != "").to_numpy(), "catch and attention trials have no true dimension")
    dim_given = (true_dim != "").to_numpy()
    true_dir = ck.direction("true_direction", empty_ok=~dim_given)
    ck.fail("true_direction", ~dim_given & (t["true_direction"] != "").to_numpy(), "given without a true dimension")
    resp_dim = ck.choice("response_dimension", DIMENSIONS, empty_ok=True)
    answered = (resp_dim != "").to_numpy()
    resp_dir = ck.direction("response_direction", empty_ok=~answered)
    ck.fail("response_direction", ~answered & (t["response_direction"] != "").to_numpy(),
            "given with an empty response dimension (\"no difference\" has no direction)")
    exp_dim = ck.choice("expected_dimension", DIMENSIONS, empty_ok=True)
    ck.fail("expected_dimension", (kind != "attention").to_numpy() & (exp_dim != "").to_numpy(),
            "only attention trials have an expected answer")
    exp_given = (exp_dim != "").to_numpy()
    exp_dir = ck.direction("expected_direction", empty_ok=~exp_given)
    swapped = ck.boolean("swapped")
    out["participant_id"] = t["participant_id"]
    out["external_id"] = t["external_id"]
    out["trial_index"] = ck.number("trial_index", empty_ok=False, integer=True, low=0).astype(np.int64)
    out["trial_id"] = t["trial_id"]
    out["pair_id"] = t["pair_id"]
    out["kind"] = kind
    out["base"] = t["base"]
    out["true_dimension"] = true_dim
    out["true_direction"] = true_dir
    out["magnitude"] = ck.number("magnitude", empty_ok=~has_truth | ~dim_given, low=0)
    out["clip_a"] = t["clip_a"]
    out["clip_b"] = t["clip_b"]
    out["response_dimension"] = resp_dim
    out["response_direction"] = resp_dir
    rt = ck.number("rt_ms", empty_ok=vf, low=0)
    out["rt_ms"] = rt
    out["answered_at"] = t["answered_at"]
    out["study"] = t["study"]
    out["participant_status"] = ck.choice("participant_status", STATUSES, empty_ok=False)
    out["swapped"] = swapped
    out["left_role"] = ck.choice("left_role", ("A", "B"), empty_ok=False)
    n_opt = ck.number("n_options", empty_ok=False, integer=True, low=2)
    out["n_options"] = n_opt.astype(np.int64)
    out["expected_dimension"] = exp_dim
    out["expected_direction"] = exp_dir
    for col in ("replays_a", "replays_b", "blur_count"):
        out[col] = ck.number(col, empty_ok=True, integer=True, low=0)
    out["watch_coverage"] = ck.number("watch_coverage", empty_ok=True, low=0, high=1)
    for col in ("screen_width", "screen_height"):
        out[col] = ck.number(col, empty_ok=True, low=0)
    out["video_failed"] = failed
    out["participant_started_at"] = t["participant_started_at"]
    out["participant_completed_at"] = t["participant_completed_at"]
    for col, (integer, low, high) in OPTIONAL_NUMBERS.items():
        out[col] = ck.number(col, empty_ok=True, integer=integer, low=low, high=high)
    for col in OPTIONAL_BOOLEANS:
        b = t[col].str.lower()
        val = b.map(_BOOLS)
        ck.fail(col, (b != "").to_numpy() & val.isna().to_numpy(), "a boolean must be 0 or 1 (or empty)")
        out[col] = val.astype("Int64")
    for col in OPTIONAL_TEXT:
        out[col] = t[col]
    if (out["preflight"] != "").any():
        _check_json_objects(ck, out["preflight"])

    dup = out["trial_id"].duplicated(keep=False).to_numpy()
    ck.fail("trial_id", dup, "duplicate trial_id (one row per answered trial)")
    correct, correct_dim = derive_correct(out)
    for col, derived in (("correct", correct), ("correct_dimension", correct_dim)):
        stored = t[col].str.lower()
        val = stored.map(_BOOLS)
        given = (stored != "").to_numpy()
        ck.fail(col, given & val.isna().to_numpy(), "a boolean must be 0 or 1")
        ck.fail(col, given & ~vf & (val.fillna(-1).to_numpy() != derived),
                "disagrees with the value recomputed from the response and the true/expected answer "
                "(the app and the analysis score differently)")
        out[col] = derived
    _check_pairs(ck, out, vf)
    out["answer"] = answer_labels(out["response_dimension"], out["response_direction"])
    sign = np.where(out["swapped"].to_numpy() == 1, -1, 1)
    out["manifest_direction"] = (out["true_direction"] * sign).astype("Int64")
    out["chance"] = 1.0 / out["n_options"].to_numpy(dtype=float)
    order = [c for c in (*REQUIRED_COLUMNS, *EXTENDED_COLUMNS, *OPTIONAL_COLUMNS) if c in out.columns]
    out = out[order + [c for c in out.columns if c not in order]]
    extra = [c for c in ck.raw.columns if c not in out.columns]
    for c in extra:
        out[c] = ck.raw[c].to_numpy()
    out = out[~vf].reset_index(drop=True)
    out.attrs[VALIDATED_FLAG] = True
    out.attrs["source"] = ck.source
    out.attrs["video_failed_dropped"] = int(vf.sum())
    return out


def _check_json_objects(ck: _Checker, texts: pd.Series) -> None:
    """``preflight`` cells are empty or a JSON object (the export writes them compact)."""
    import json

    def bad(v: str) -> bool:
        if v == "":
            return False
        try:
            return not isinstance(json.loads(v), dict)
        except ValueError:
            return True

    ck.fail("preflight", texts.map(bad).to_numpy(dtype=bool), "must be empty or a JSON object")


def _check_pairs(ck: _Checker, out: pd.DataFrame, vf: np.ndarray) -> None:
    """A pair shown swapped must show the manifest clips reversed and the direction flipped.

    The export gives the direction as shown; undoing the swap must give one direction (and one
    clip order) per pair, otherwise ``true_direction`` was not flipped consistently.
    """
    sub = out[(out["true_dimension"] != "") & (out["pair_id"] != "")]
    if sub.empty:
        return
    s = sub["swapped"].to_numpy() == 1
    d = sub["true_direction"].astype(np.int64).to_numpy() * np.where(s, -1, 1)
    a = np.where(s, sub["clip_b"].to_numpy(), sub["clip_a"].to_numpy())
    frame = pd.DataFrame({"pair": sub["pair_id"].to_numpy(), "d": d, "a": a}, index=sub.index)
    for col, what in (("d", "true_direction is not the manifest direction flipped when swapped"),
                      ("a", "clip_a/clip_b are not the manifest clips reversed when swapped")):
        bad_pairs = frame.groupby("pair")[col].transform("nunique") > 1
        mask = np.zeros(len(out), dtype=bool)
        mask[frame.index[bad_pairs.to_numpy()]] = True
        ck.fail("swapped", mask, f"inconsistent pair(s): {what}")


def ensure_loaded(df: pd.DataFrame) -> pd.DataFrame:
    """``df`` if :func:`load_responses` produced it, else the validated version of it."""
    if df.attrs.get(VALIDATED_FLAG):
        return df
    return load_responses(df)
