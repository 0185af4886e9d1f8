"""Loading and validating the tidy tables of the intent_ranking, pairwise_preference and rating paradigms.

One long table per paradigm (the contract is in docs/analysis.md, "The other paradigms: tables and
statistics"). As for study 1 (:mod:`analysis.load`), every value is checked and a problem raises
:class:`~analysis.load.ResponseDataError` naming the source, the column, the rows (CSV line numbers
with the header as line 1, or DataFrame index labels) and the cause: an analysis of a malformed table
would give numbers that look right and are not.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from common.vocabulary import PARADIGMS

from .load import KINDS, ResponseDataError, _Checker, _unneutralise, read_csv_text

COMMON_COLUMNS: tuple[str, ...] = (
    "participant_id", "block", "paradigm", "trial_index", "trial_set_id", "base", "kind", "rt_ms",
)
"""Columns every paradigm's table has (one participant's trial is participant_id + block + trial_index)."""

RANKING_COLUMNS: tuple[str, ...] = (
    *COMMON_COLUMNS, "label", "clip_id", "role", "condition", "position", "rank", "best", "believability",
    "response",
)
PREFERENCE_COLUMNS: tuple[str, ...] = (
    *COMMON_COLUMNS, "question", "left_condition", "right_condition", "left_clip_id", "right_clip_id", "scale",
    "choice", "reasons",
)
RATING_COLUMNS: tuple[str, ...] = (
    *COMMON_COLUMNS, "clip_id", "condition", "position", "scale", "rating", "is_reference", "is_anchor",
)

OPTIONAL: dict[str, tuple[str, ...]] = {
    "intent_ranking": ("rt_ms", "believability"),
    "pairwise_preference": ("rt_ms", "reasons"),
    "rating": ("rt_ms",),
}
"""Columns that may be left out (then empty): the ones a study may simply not collect."""

ROLES: tuple[str, ...] = ("label", "generic", "mismatch")
"""intent_ranking clip roles: the label's own preset, the generic agent, a preset of another label."""
RANK_RESPONSES: tuple[str, ...] = ("rank", "best")
PREFERENCE_SCALES: dict[str, tuple[int, ...]] = {"2afc": (-1, 1), "5level": (-2, -1, 0, 1, 2)}
"""Allowed choices per scale; negative = the left clip preferred, 0 = no preference (5level only)."""
GENERIC_CONDITION = "generic"
"""The condition name of the generic agent (role generic) in intent_ranking."""
BELIEVABILITY_RANGE = (1, 7)
REFERENCE_SUFFIX = " (hidden reference)"
"""Appended to the copied condition's name to name the hidden reference in the rating statistics."""

_BOOLS = {"0": False, "1": True, "false": False, "true": True, "0.0": False, "1.0": True}
_LIKERT = re.compile(r"likert(\d+)")
TRIAL_KEY: tuple[str, ...] = ("participant_id", "block", "trial_index")
_FLAG = "gesturelab.analysis.validated_paradigm"

_TABLES = {"intent_ranking": RANKING_COLUMNS, "pairwise_preference": PREFERENCE_COLUMNS, "rating": RATING_COLUMNS}
assert set(_TABLES) <= set(PARADIGMS)


def _read(source: str | Path | pd.DataFrame, paradigm: str) -> _Checker:
    """The raw table as text, with missing optional columns added empty; required ones checked."""
    if isinstance(source, pd.DataFrame):
        name = "<DataFrame>"
        raw = source.copy()
        labels = np.asarray(raw.index.tolist(), dtype=object)
    else:
        name, raw, labels = read_csv_text(source)
        raw = raw.apply(lambda col: col.map(_unneutralise))
    columns = _TABLES[paradigm]
    for col in OPTIONAL[paradigm]:
        if col not in raw.columns:
            raw[col] = ""
    missing = [c for c in columns if c not in raw.columns]
    if missing:
        raise ResponseDataError(name, missing[0], [], f"missing required column(s) {', '.join(map(repr, missing))} "
                                f"of the {paradigm} table")
    ck = _Checker(raw.reset_index(drop=True), name, labels)
    for col in ("participant_id", "block", "trial_set_id"):
        ck.fail(col, (ck.text[col] == "").to_numpy(), "must not be empty")
    ck.fail("paradigm", (ck.text["paradigm"] != paradigm).to_numpy(), f"must be {paradigm!r} in the {paradigm} table")
    return ck


def _common(ck: _Checker) -> pd.DataFrame:
    t = ck.text
    out = pd.DataFrame(index=pd.RangeIndex(len(ck.raw)))
    for col in ("participant_id", "block", "paradigm"):
        out[col] = t[col]
    out["trial_index"] = ck.number("trial_index", empty_ok=False, integer=True, low=0).astype(np.int64)
    out["trial_set_id"] = t["trial_set_id"]
    out["base"] = t["base"]
    out["kind"] = ck.choice("kind", KINDS, empty_ok=False)
    out["rt_ms"] = ck.number("rt_ms", empty_ok=True, low=0)
    return out


def _boolean(ck: _Checker, column: str) -> pd.Series:
    t = ck.text[column].str.lower()
    val = t.map(_BOOLS)
    ck.fail(column, val.isna().to_numpy(), "a boolean must be 0/1 or true/false")
    return val.astype(bool)


def _duplicates(ck: _Checker, out: pd.DataFrame, key: Sequence[str], column: str, what: str) -> None:
    ck.fail(column, out.duplicated(list(key), keep=False).to_numpy(), what)


def _constant_within_trial(ck: _Checker, out: pd.DataFrame, columns: Sequence[str]) -> None:
    for col in columns:
        varies = out.groupby(list(TRIAL_KEY), sort=False)[col].transform("nunique").to_numpy() > 1
        ck.fail(col, varies, "differs between the rows of one trial (participant_id, block, trial_index)")


def _finish(out: pd.DataFrame, ck: _Checker, paradigm: str) -> pd.DataFrame:
    """Contract columns in contract order, then the derived ones, then any extra input columns as given."""
    contract = list(_TABLES[paradigm])
    out = out[contract + [c for c in out.columns if c not in contract]]
    extra = [c for c in ck.raw.columns if c not in out.columns]
    for c in extra:
        out[c] = ck.raw[c].to_numpy()
    out.attrs[_FLAG] = paradigm
    out.attrs["source"] = ck.source
    return out


def load_ranking(source: str | Path | pd.DataFrame) -> pd.DataFrame:
    """Read and validate an intent_ranking table: one row per clip shown in a trial.

    Checks beyond the values: per trial one label, one response mode and one base; exactly one clip of
    role ``label`` (at most one in attention and catch trials) and at most one ``generic`` (whose condition is ``generic``); distinct clips,
    conditions and positions; with ``response = rank`` the ranks are 1..K and ``best`` marks rank 1;
    with ``response = best`` no ranks and exactly one best. A condition keeps one role per label.
    Adds ``n_clips`` (K) and ``chance`` (1/K).
    """
    if isinstance(source, pd.DataFrame) and source.attrs.get(_FLAG) == "intent_ranking":
        return source
    ck = _read(source, "intent_ranking")
    t = ck.text
    out = _common(ck)
    for col in ("label", "clip_id", "condition"):
        ck.fail(col, (t[col] == "").to_numpy(), "must not be empty")
        out[col] = t[col]
    out["role"] = ck.choice("role", ROLES, empty_ok=False)
    generic_role = (out["role"] == "generic").to_numpy()
    generic_cond = (out["condition"] == GENERIC_CONDITION).to_numpy()
    ck.fail("condition", generic_role != generic_cond,
            f"the generic agent's clip has role 'generic' and condition {GENERIC_CONDITION!r}, and only it")
    out["position"] = ck.number("position", empty_ok=False, integer=True, low=0).astype(np.int64)
    out["response"] = ck.choice("response", RANK_RESPONSES, empty_ok=False)
    is_rank = (out["response"] == "rank").to_numpy()
    out["rank"] = ck.number("rank", empty_ok=~is_rank, integer=True, low=1).astype("Int64")
    ck.fail("rank", ~is_rank & (t["rank"] != "").to_numpy(), "must be empty when response is 'best'")
    out["best"] = _boolean(ck, "best")
    out["believability"] = ck.number("believability", empty_ok=True, integer=True, low=BELIEVABILITY_RANGE[0],
                                     high=BELIEVABILITY_RANGE[1])
    _duplicates(ck, out, (*TRIAL_KEY, "clip_id"), "clip_id", "the same clip twice in one trial")
    _duplicates(ck, out, (*TRIAL_KEY, "condition"), "condition", "the same condition twice in one trial")
    _duplicates(ck, out, (*TRIAL_KEY, "position"), "position", "two clips at the same position in one trial")
    _constant_within_trial(ck, out, ("label", "response", "base", "kind", "trial_set_id"))
    keys = [out[k] for k in TRIAL_KEY]
    n = out.groupby(keys, sort=False)["clip_id"].transform("size")
    ck.fail("clip_id", (n < 2).to_numpy(), "a ranking trial shows at least two clips")
    n_label = (out["role"] == "label").groupby(keys, sort=False).transform("sum")
    measured = out["kind"].isin(["test", "practice"]).to_numpy()
    ck.fail("role", measured & (n_label != 1).to_numpy(), "a test or practice trial has exactly one clip of role 'label'")
    ck.fail("role", (n_label > 1).to_numpy(), "a trial has at most one clip of role 'label'")
    n_generic = (out["role"] == "generic").groupby(keys, sort=False).transform("sum")
    ck.fail("role", (n_generic > 1).to_numpy(), "a trial has at most one clip of role 'generic'")
    n_best = out["best"].astype(int).groupby(keys, sort=False).transform("sum")
    ck.fail("best", (n_best != 1).to_numpy(), "exactly one clip of a trial is best")
    ranks = out["rank"].astype("Float64").fillna(0).to_numpy(dtype=float)
    # ranks in 1..K and no rank twice in a trial: a permutation of 1..K
    repeated = out.assign(_r=ranks).duplicated([*TRIAL_KEY, "_r"], keep=False).to_numpy()
    perm = (ranks >= 1) & (ranks <= n.to_numpy()) & ~repeated
    perm_trial = pd.Series(perm).groupby(keys, sort=False).transform("all").to_numpy(dtype=bool)
    ck.fail("rank", is_rank & ~perm_trial, "the ranks of a trial must be 1..K, each once")
    ck.fail("best", is_rank & (out["best"].to_numpy() != (ranks == 1)), "must be true for rank 1 and only for it")
    roles = out.groupby(["label", "condition"])["role"].transform("nunique").to_numpy() > 1
    ck.fail("role", roles, "a condition has one role per label (its preset is the label's or a mismatch)")
    out["n_clips"] = n.astype(np.int64)
    out["chance"] = 1.0 / out["n_clips"]
    return _finish(out, ck, "intent_ranking")


def load_preference(source: str | Path | pd.DataFrame) -> pd.DataFrame:
    """Read and validate a pairwise_preference table: one row per trial (two clips, one answer).

    ``choice`` is an integer of the trial's scale (2afc: -1/+1; 5level: -2..+2), negative for the left
    clip. Test trials compare two different conditions. Adds ``n_reasons``.
    """
    if isinstance(source, pd.DataFrame) and source.attrs.get(_FLAG) == "pairwise_preference":
        return source
    ck = _read(source, "pairwise_preference")
    t = ck.text
    out = _common(ck)
    for col in ("question", "left_condition", "right_condition", "left_clip_id", "right_clip_id"):
        ck.fail(col, (t[col] == "").to_numpy(), "must not be empty")
        out[col] = t[col]
    out["scale"] = ck.choice("scale", tuple(PREFERENCE_SCALES), empty_ok=False)
    out["choice"] = ck.number("choice", empty_ok=False, integer=True, low=-2, high=2).astype(np.int64)
    for scale, allowed in PREFERENCE_SCALES.items():
        ck.fail("choice", ((out["scale"] == scale) & ~out["choice"].isin(allowed)).to_numpy(),
                f"on the {scale} scale must be one of {', '.join(f'{a:+d}' for a in allowed)}")
    same = (out["left_condition"] == out["right_condition"]) & (out["kind"] == "test")
    ck.fail("right_condition", same.to_numpy(), "a test trial compares two different conditions")
    out["reasons"] = t["reasons"]
    out["n_reasons"] = out["reasons"].map(lambda s: len([r for r in s.split(";") if r.strip()])).astype(np.int64)
    _duplicates(ck, out, TRIAL_KEY, "trial_index", "two rows for one trial (participant_id, block, trial_index)")
    return _finish(out, ck, "pairwise_preference")


def scale_range(scale: str) -> tuple[float, float]:
    """Lowest and highest value of a rating scale: slider100 0..100, likertK 1..K."""
    if scale == "slider100":
        return 0.0, 100.0
    m = _LIKERT.fullmatch(scale)
    if m and int(m.group(1)) >= 2:
        return 1.0, float(m.group(1))
    raise ValueError(f"unknown rating scale {scale!r}; use slider100 or likertK (K >= 2)")


def load_rating(source: str | Path | pd.DataFrame) -> pd.DataFrame:
    """Read and validate a rating table: one row per clip rated on a page (trial).

    The hidden reference is a condition's clip shown a second time (stimuli/paradigms.py): its row
    has ``is_reference = 1`` and the condition (usually the clip id) it copies. So per trial: one
    scale, distinct positions, at most one reference row, and each clip and condition at most once
    among the other rows (and once more as the reference); a condition is an anchor in every trial
    or in none, and a row is never both reference and anchor. Adds ``score``, the rating mapped to
    0..100 (a Likert 1..K linearly), on which the MUSHRA screening threshold is read, and
    ``rated_as``: the condition, or "<condition> (hidden reference)" for the reference row, the
    groups the statistics compare.
    """
    if isinstance(source, pd.DataFrame) and source.attrs.get(_FLAG) == "rating":
        return source
    ck = _read(source, "rating")
    t = ck.text
    out = _common(ck)
    for col in ("clip_id", "condition"):
        ck.fail(col, (t[col] == "").to_numpy(), "must not be empty")
        out[col] = t[col]
    out["position"] = ck.number("position", empty_ok=False, integer=True, low=0).astype(np.int64)
    scale = t["scale"]
    bad_scale = ~scale.map(lambda s: s == "slider100" or bool((m := _LIKERT.fullmatch(s)) and int(m.group(1)) >= 2))
    ck.fail("scale", bad_scale.to_numpy(dtype=bool), "must be slider100 or likertK with K >= 2 (e.g. likert7)")
    out["scale"] = scale
    rating = ck.number("rating", empty_ok=False)
    ranges = np.array([scale_range(s) for s in scale]) if len(scale) else np.zeros((0, 2))
    likert = scale.str.startswith("likert").to_numpy(dtype=bool)
    v = rating.to_numpy(dtype=float)
    ck.fail("rating", (v < ranges[:, 0]) | (v > ranges[:, 1]), "outside its scale (slider100: 0..100, likertK: 1..K)")
    ck.fail("rating", likert & (v != np.round(v)), "a Likert rating must be an integer")
    out["rating"] = rating
    out["is_reference"] = _boolean(ck, "is_reference")
    out["is_anchor"] = _boolean(ck, "is_anchor")
    ck.fail("is_anchor", (out["is_reference"] & out["is_anchor"]).to_numpy(), "a clip is not both reference and anchor")
    _duplicates(ck, out, (*TRIAL_KEY, "is_reference", "clip_id"), "clip_id",
                "the same clip twice in one trial (other than once more as the hidden reference)")
    _duplicates(ck, out, (*TRIAL_KEY, "is_reference", "condition"), "condition",
                "the same condition twice in one trial (other than once more as the hidden reference)")
    _duplicates(ck, out, (*TRIAL_KEY, "position"), "position", "two clips at the same position in one trial")
    n_ref = out["is_reference"].astype(int).groupby([out[k] for k in TRIAL_KEY], sort=False).transform("sum")
    ck.fail("is_reference", (n_ref > 1).to_numpy(), "at most one hidden reference per trial")
    _constant_within_trial(ck, out, ("scale", "kind", "trial_set_id"))
    mixed = out.groupby("condition")["is_anchor"].transform("nunique").to_numpy() > 1
    ck.fail("is_anchor", mixed, "a condition is an anchor in every trial or in none")
    lo, hi = (ranges[:, 0], ranges[:, 1])
    out["score"] = (v - lo) / (hi - lo) * 100.0 if len(v) else v
    out["rated_as"] = np.where(out["is_reference"], out["condition"] + REFERENCE_SUFFIX, out["condition"])
    return _finish(out, ck, "rating")


LOADERS = {"intent_ranking": load_ranking, "pairwise_preference": load_preference, "rating": load_rating}
"""The loader of each paradigm's table, by paradigm name."""
