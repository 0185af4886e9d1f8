"""Recognition rates: counts, exact and Wilson intervals, exact binomial tests against chance.

Intervals are statsmodels' ``proportion_confint`` (``beta`` = Clopper-Pearson, ``wilson``); the
test is scipy's exact ``binomtest(k, n, chance, alternative="greater")``; the family for Holm and
Benjamini-Hochberg adjustment is the rows of one table (the six dimensions for the headline table).
When participants had different numbers of options, a group's chance is the mean chance of its
trials (the expected rate of a guesser on exactly those trials).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd
from scipy.stats import binomtest
from statsmodels.stats.multitest import multipletests
from statsmodels.stats.proportion import proportion_confint

from common.vocabulary import DIMENSIONS

from .load import ensure_loaded
from .scoring import CRITERIA, chance_per_trial, outcome

BY_COLUMNS: dict[str, str] = {
    "dimension": "true_dimension", "direction": "true_direction",
    "magnitude": "magnitude", "base": "base",
}
"""Names accepted in ``by`` and the tidy column each groups on."""

CONTRACT_COLUMNS: tuple[str, ...] = (
    "dimension", "n", "correct", "rate", "ci_low", "ci_high", "chance", "p_value", "p_adjusted",
)
STAT_COLUMNS: tuple[str, ...] = (
    "n", "correct", "rate", "ci_low", "ci_high", "chance", "p_value", "p_adjusted",
    "wilson_low", "wilson_high", "p_adjusted_bh",
)

BREAKDOWNS: dict[str, tuple[str, ...]] = {
    "dimension": ("dimension",),
    "dimension_direction": ("dimension", "direction"),
    "dimension_magnitude": ("dimension", "magnitude"),
    "magnitude": ("magnitude",),
    "base": ("base",),
    "dimension_base": ("dimension", "base"),
}


def check_chance(chance: float | None) -> float | None:
    """``chance`` if it is a probability strictly between 0 and 1 (or None)."""
    if chance is not None and not (0.0 < float(chance) < 1.0):
        raise ValueError(f"chance must be between 0 and 1 exclusive (got {chance!r})")
    return None if chance is None else float(chance)


def rate_stats(k: int, n: int, p0: float, alpha: float = 0.05) -> dict[str, float]:
    """Rate, Clopper-Pearson and Wilson intervals and the one-sided exact p-value of k/n vs p0."""
    if n == 0:
        nan = float("nan")
        return {"rate": nan, "ci_low": nan, "ci_high": nan, "wilson_low": nan, "wilson_high": nan, "p_value": nan}
    lo, hi = proportion_confint(k, n, alpha=alpha, method="beta")
    wlo, whi = proportion_confint(k, n, alpha=alpha, method="wilson")
    return {
        "rate": k / n, "ci_low": float(lo), "ci_high": float(hi),
        "wilson_low": float(wlo), "wilson_high": float(whi),
        "p_value": float(binomtest(int(k), int(n), p0, alternative="greater").pvalue),
    }


def holm(p: np.ndarray) -> np.ndarray:
    """Holm step-down adjusted p-values: running max of ``(m - i) * p_(i)``, capped at 1.

    Same numbers as ``multipletests(p, method="holm")`` (the tests compare them); computed here
    because statsmodels 0.15 runs a full ``gc.collect()`` on every Holm call, which costs tens of
    milliseconds per table in a large session.
    """
    p = np.asarray(p, dtype=float)
    order = np.argsort(p, kind="stable")
    m = len(p)
    adj = np.minimum(np.maximum.accumulate(p[order] * (m - np.arange(m))), 1.0)
    out = np.empty(m)
    out[order] = adj
    return out


def adjust(p: Sequence[float] | np.ndarray, method: str = "holm") -> np.ndarray:
    """Adjusted p-values (``holm`` or ``fdr_bh``, Benjamini-Hochberg) ignoring NaN entries."""
    p = np.asarray(p, dtype=float)
    out = np.full(p.shape, np.nan)
    ok = ~np.isnan(p)
    if ok.any():
        out[ok] = holm(p[ok]) if method == "holm" else multipletests(p[ok], method=method)[1]
    return out


def recognition_table(
    df: pd.DataFrame,
    chance: float | None = None,
    by: Sequence[str] = ("dimension",),
    criterion: str = "strict",
    *,
    alpha: float = 0.05,
) -> pd.DataFrame:
    """Per-group recognition on test trials: ``by`` columns, then n, correct, rate, ci_low,
    ci_high (Clopper-Pearson), chance, p_value (exact one-sided binomial), p_adjusted (Holm over
    the rows), then wilson_low, wilson_high and p_adjusted_bh (Benjamini-Hochberg).

    ``criterion`` is ``strict`` (dimension and direction), ``dimension`` or ``direction`` (among
    trials whose dimension was right; chance 1/2). ``chance`` overrides the strict chance.
    """
    chance = check_chance(chance)
    by = tuple(by)
    bad = [b for b in by if b not in BY_COLUMNS]
    if bad:
        raise ValueError(f"unknown grouping {bad[0]!r}; allowed: {', '.join(BY_COLUMNS)}")
    if criterion not in CRITERIA:
        raise ValueError(f"unknown criterion {criterion!r}; allowed: {', '.join(CRITERIA)}")
    df = ensure_loaded(df)
    test = df[(df["kind"] == "test") & (df["true_dimension"] != "")]
    rows, success = outcome(test, criterion)
    work = pd.DataFrame({b: rows[BY_COLUMNS[b]].to_numpy() for b in by})
    work["_ok"] = success.to_numpy()
    work["_p0"] = chance_per_trial(rows, criterion, chance)
    records = []
    if len(work):
        for key, grp in work.groupby(list(by), sort=True):
            key = key if isinstance(key, tuple) else (key,)
            p = grp["_p0"].to_numpy()
            # The mean only when chance differs (a sum of equal floats would drift in the last bit).
            p0 = float(p[0]) if np.all(p == p[0]) else float(p.mean())
            k, n = int(grp["_ok"].sum()), len(grp)
            records.append({**dict(zip(by, key, strict=True)), "n": n, "correct": k, "chance": p0,
                            **rate_stats(k, n, p0, alpha)})
    out = pd.DataFrame(records, columns=[*by, *STAT_COLUMNS])
    if "dimension" in by and len(out):
        out["_order"] = out["dimension"].map({d: i for i, d in enumerate(DIMENSIONS)})
        out = out.sort_values(["_order", *[b for b in by if b != "dimension"]]).drop(columns="_order")
    out["p_adjusted"] = adjust(out["p_value"].to_numpy(), "holm")
    out["p_adjusted_bh"] = adjust(out["p_value"].to_numpy(), "fdr_bh")
    out = out.reset_index(drop=True)
    if "direction" in by:
        out["direction"] = out["direction"].astype("Int64")
    out["n"] = out["n"].astype(np.int64)
    out["correct"] = out["correct"].astype(np.int64)
    return out


def recognition_breakdowns(df: pd.DataFrame, chance: float | None = None, *, alpha: float = 0.05) -> pd.DataFrame:
    """Every breakdown (dimension, x direction, x magnitude, magnitude, base, dimension x base)
    under every criterion, stacked long; Holm and BH adjust within each breakdown and criterion."""
    parts = []
    for name, by in BREAKDOWNS.items():
        for criterion in CRITERIA:
            t = recognition_table(df, chance, by, criterion, alpha=alpha)
            t.insert(0, "criterion", criterion)
            t.insert(0, "breakdown", name)
            parts.append(t)
    cols = ["breakdown", "criterion", *BY_COLUMNS, *STAT_COLUMNS]
    out = pd.concat([p.reindex(columns=cols) for p in parts if len(p)], ignore_index=True) if parts else pd.DataFrame(columns=cols)
    out["direction"] = out["direction"].astype("Int64")
    return out
