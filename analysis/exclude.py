"""Participant exclusions declared in the study config's ``[exclusions]`` table.

The study app's dashboard and the analysis both call :func:`apply_exclusions`, so a participant
flagged on the dashboard is exactly one left out of the report. Exclusion is per participant (a
speeder *trial* is flagged in the ``speeder`` column but kept unless its participant is excluded),
and every reason that applies is logged, not only the first.

The speeder rule measures reaction time from one of two origins (``rt_origin``):
``"playback_end"`` uses ``rt_ms`` (from answers being enabled: the end of playback under
must-watch), ``"trial_shown"`` uses ``rt_shown_ms`` (from the trial appearing). When
``rt_shown_ms`` is absent or empty (exports from before schema version 2), the rule falls back to
``rt_ms`` for those rows with an :class:`RtOriginFallbackWarning`, rather than failing: an old
export must still analyse, and the dashboard must stay up.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from common.errors import InputError
from common.spec import Field, Table, choice, flag, number
from common.tomlfile import TomlDoc, read_toml

from .load import ensure_loaded


class ExclusionRulesError(InputError):
    """An ``[exclusions]`` table with an unknown name or an out-of-range value."""


class RtOriginFallbackWarning(UserWarning):
    """``rt_origin = "trial_shown"`` but some test trials have no ``rt_shown_ms``: ``rt_ms`` used there."""


RT_ORIGINS: dict[str, str] = {"playback_end": "rt_ms", "trial_shown": "rt_shown_ms"}
"""Speeder-rule time origin -> the export column it reads."""

EXCLUSIONS = Table({
    "min_catch_accuracy": number(0, 1, 0.5, doc="exclude a participant below this catch accuracy; 0 = off"),
    "min_attention_accuracy": number(0, 1, 1.0, doc="the same for attention trials; 0 = off"),
    # 10 minutes: no trial legitimately needs more before its answer, and a typo of seconds for
    # milliseconds (800000) is caught
    "rt_floor_ms": number(0, 600_000, 800.0, doc="a test trial answered faster is a speeder trial"),
    "max_speeder_fraction": number(0, 1, 0.25, doc="exclude above this fraction of speeder trials"),
    "require_complete": flag(True, doc="exclude participants who did not finish"),
    "rt_origin": choice(tuple(RT_ORIGINS), "playback_end",
                        doc="speeder time from playback end, rt_ms, or from the trial shown, rt_shown_ms"),
}, what="exclusion rule")
"""The ``[exclusions]`` table of a study config: the one definition of its rules, ranges and
defaults, used by the study app's config reader and by the analysis (docs/exclusions.md)."""


def _default(name: str) -> Any:
    spec = EXCLUSIONS.fields[name]
    assert isinstance(spec, Field)
    return spec.default


@dataclass(frozen=True)
class ExclusionRules:
    """Thresholds of the ``[exclusions]`` table (0 disables the two accuracy rules); defaults,
    ranges and choices are those of :data:`EXCLUSIONS`."""

    min_catch_accuracy: float = _default("min_catch_accuracy")
    min_attention_accuracy: float = _default("min_attention_accuracy")
    rt_floor_ms: float = _default("rt_floor_ms")
    max_speeder_fraction: float = _default("max_speeder_fraction")
    require_complete: bool = _default("require_complete")
    rt_origin: str = _default("rt_origin")

    def __post_init__(self) -> None:
        EXCLUSIONS.parse(self.as_dict(), error=ExclusionRulesError)

    @classmethod
    def from_mapping(cls, values: Mapping[str, object], *, source: str | None = None,
                     doc: TomlDoc | None = None, path: tuple[Any, ...] = (),
                     error: type[InputError] = ExclusionRulesError) -> ExclusionRules:
        """Rules from a mapping; unknown names, wrong types and out-of-range values are errors.

        ``doc``/``path`` say where the table sits in a file (for the line in the message);
        ``error`` is the error type to raise (the study config reader raises its own).
        """
        doc = doc if doc is not None else TomlDoc({}, None, source)
        return cls(**EXCLUSIONS.parse(values, doc, path, error))

    @classmethod
    def from_study_config(cls, path: str | Path) -> ExclusionRules:
        """Rules from the ``[exclusions]`` table of a study config TOML (defaults if absent)."""
        doc = read_toml(path, ExclusionRulesError)
        return cls.from_mapping(doc.data.get("exclusions", {}), doc=doc, path=("exclusions",))

    def as_dict(self) -> dict[str, object]:
        return {f.name: getattr(self, f.name) for f in fields(self)}


@dataclass(frozen=True)
class ExclusionResult:
    """Rows of the participants kept, the log of exclusions, and per-participant figures."""

    kept: pd.DataFrame
    log: pd.DataFrame
    excluded_ids: tuple[str, ...]
    participants: pd.DataFrame
    rules: ExclusionRules


LOG_COLUMNS = ("participant_id", "reason", "detail")


def speeder_rt(df: pd.DataFrame, rules: ExclusionRules) -> pd.Series:
    """The reaction time (ms) the speeder rule compares with ``rt_floor_ms``, per row of ``df``.

    ``rt_ms`` for ``rt_origin = "playback_end"``; ``rt_shown_ms`` for ``"trial_shown"``, falling
    back to ``rt_ms`` (with an RtOriginFallbackWarning saying how many test trials) where it is
    missing, so an export from before schema version 2 still gives a speeder rule.
    """
    col = RT_ORIGINS[rules.rt_origin]
    base = pd.to_numeric(df["rt_ms"], errors="coerce").astype(float)
    if col == "rt_ms":
        return base
    chosen = (pd.to_numeric(df[col], errors="coerce").astype(float) if col in df.columns
              else pd.Series(np.nan, index=df.index))
    missing = chosen.isna() & base.notna() & (df["kind"] == "test")
    if missing.any():
        n, total = int(missing.sum()), int((df["kind"] == "test").sum())
        what = "the export has no rt_shown_ms column" if col not in df.columns else "rt_shown_ms is empty"
        warnings.warn(f"rt_origin = 'trial_shown' but {what} for {n} of {total} test trials: the speeder rule "
                      "uses rt_ms (from playback end) for those", RtOriginFallbackWarning, stacklevel=3)
    return chosen.fillna(base)


def participant_flags(df: pd.DataFrame, rules: ExclusionRules | None = None) -> pd.DataFrame:
    """One row per participant: status, catch/attention accuracy, speeder fraction, reasons.

    Accuracies are NaN for a participant without such trials (the rule then does not apply).
    """
    rules = rules or ExclusionRules()
    df = ensure_loaded(df)
    g = df.groupby("participant_id", sort=True)
    pids = pd.Index(sorted(df["participant_id"].unique()), name="participant_id")

    def acc(kind: str) -> tuple[pd.Series, pd.Series]:
        sub = df[df["kind"] == kind].groupby("participant_id")["correct"]
        return sub.sum().reindex(pids, fill_value=0), sub.size().reindex(pids, fill_value=0)

    catch_ok, catch_n = acc("catch")
    att_ok, att_n = acc("attention")
    test = df[df["kind"] == "test"]
    fast = (speeder_rt(test, rules) < rules.rt_floor_ms).groupby(test["participant_id"])
    speed_n = fast.sum().reindex(pids, fill_value=0)
    test_n = fast.size().reindex(pids, fill_value=0)
    status = g["participant_status"].first().reindex(pids)
    out = pd.DataFrame({
        "status": status,
        "n_test": test_n.astype(np.int64),
        "catch_correct": catch_ok.astype(np.int64), "catch_n": catch_n.astype(np.int64),
        "catch_accuracy": (catch_ok / catch_n.where(catch_n > 0)).astype(float),
        "attention_correct": att_ok.astype(np.int64), "attention_n": att_n.astype(np.int64),
        "attention_accuracy": (att_ok / att_n.where(att_n > 0)).astype(float),
        "speeder_trials": speed_n.astype(np.int64),
        "speeder_fraction": (speed_n / test_n.where(test_n > 0)).astype(float),
    }, index=pids)
    reasons: list[list[tuple[str, str]]] = [[] for _ in range(len(out))]
    origin = "playback end" if rules.rt_origin == "playback_end" else "trial shown"
    for k, (pid, r) in enumerate(out.iterrows()):
        del pid
        if rules.require_complete and r["status"] != "completed":
            reasons[k].append(("incomplete", f"status {r['status']}"))
        if rules.min_catch_accuracy > 0 and r["catch_n"] > 0 and r["catch_accuracy"] < rules.min_catch_accuracy:
            reasons[k].append(("catch", f"{r['catch_correct']}/{r['catch_n']} catch trials answered "
                               f"'no difference' ({r['catch_accuracy']:.0%} < {rules.min_catch_accuracy:.0%})"))
        if (rules.min_attention_accuracy > 0 and r["attention_n"] > 0
                and r["attention_accuracy"] < rules.min_attention_accuracy):
            reasons[k].append(("attention", f"{r['attention_correct']}/{r['attention_n']} attention trials "
                               f"answered as instructed ({r['attention_accuracy']:.0%} < "
                               f"{rules.min_attention_accuracy:.0%})"))
        if r["n_test"] > 0 and r["speeder_fraction"] > rules.max_speeder_fraction:
            reasons[k].append(("speeder", f"{r['speeder_trials']}/{r['n_test']} test trials faster than "
                               f"{rules.rt_floor_ms:g} ms from {origin} ({r['speeder_fraction']:.0%} > "
                               f"{rules.max_speeder_fraction:.0%})"))
    out["excluded"] = pd.Series([bool(x) for x in reasons], index=out.index, dtype=bool)
    out["reasons"] = [";".join(c for c, _ in x) for x in reasons]
    out.attrs["reason_details"] = reasons
    return out


def apply_exclusions(df: pd.DataFrame, rules: ExclusionRules | None = None) -> ExclusionResult:
    """Drop the participants the rules exclude; log each (participant, reason, detail).

    ``df`` may be a raw export frame or a loaded one; the kept rows carry a 0/1 ``speeder``
    column (test trial faster than ``rt_floor_ms`` from the ``rt_origin``).
    """
    rules = rules or ExclusionRules()
    df = ensure_loaded(df)
    flags = participant_flags(df, rules)
    details = flags.attrs["reason_details"]
    log_rows = [
        {"participant_id": pid, "reason": code, "detail": text}
        for pid, items in zip(flags.index, details, strict=True) for code, text in items
    ]
    log = pd.DataFrame(log_rows, columns=list(LOG_COLUMNS))
    excluded = tuple(flags.index[flags["excluded"].to_numpy(dtype=bool)].tolist())
    kept = df[~df["participant_id"].isin(excluded)].copy()
    with warnings.catch_warnings():  # participant_flags has already warned about a fallback
        warnings.simplefilter("ignore", RtOriginFallbackWarning)
        kept["speeder"] = ((kept["kind"] == "test") & (speeder_rt(kept, rules) < rules.rt_floor_ms)).astype(np.int64)
    kept.attrs = dict(df.attrs)
    flags.attrs = {}
    return ExclusionResult(kept=kept.reset_index(drop=True), log=log, excluded_ids=excluded,
                           participants=flags, rules=rules)
