"""rating (HEMVIP / MUSHRA-style): how do the conditions score when rated side by side?

From the table of :func:`analysis.paradigm_load.load_rating` (test trials only):

* ``conditions``: per condition mean and median rating with participant-bootstrap percentile
  intervals (whole participants resampled: their ratings are correlated); the hidden reference, a
  second copy of a condition's clip, is its own row, "<condition> (hidden reference)";
* ``pairwise``: per condition pair, the two-sided Wilcoxon signed-rank test (``scipy.stats.wilcoxon``,
  zero differences dropped) on paired scores: by default each participant's mean per condition
  (``unit = "participant"``), or the two clips of one page (``unit = "trial"``); Holm over the pairs;
* ``agreement``: Krippendorff's alpha, interval metric, participants as coders and clips as units
  (a participant who rated a clip twice contributes the mean; the hidden reference copy is a unit of
  its own), over all clips and without the reference and anchors (easy to agree on, they inflate alpha);
* ``screening``: MUSHRA post-screening (ITU-R BS.1534-3): a participant who rates the hidden reference
  below 90 (on the 0..100 ``score``) in more than 15 % of the trials showing it is flagged, and so is
  one who rates an anchor above 90 in more than 15 % of them. Flagged participants are only reported
  unless ``exclude_flagged`` is set, so the choice stays with the study's plan.

Krippendorff's alpha is computed here from its definition (below); the ``krippendorff`` package is
used by the tests as an independent check only, because it is GPL-3.0 licensed and gesturelab is MIT.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
import pandas as pd
from scipy.stats import wilcoxon

from .paradigm_load import REFERENCE_SUFFIX, TRIAL_KEY, load_rating
from .paradigm_stats import (
    ParadigmAnalysisError,
    WritableResult,
    bootstrap_weights,
    format_table,
    holm,
    percentile_interval,
    weighted_group_means,
    weighted_group_medians,
)

UNITS = ("participant", "trial")
SCREEN_THRESHOLD = 90.0
"""BS.1534-3 post-screening: a hidden-reference score below 90 (of 100) counts against the assessor."""
SCREEN_FRACTION = 0.15
"""... and more than 15 % of the reference's trials so rated flags them."""


@dataclass(frozen=True)
class RatingResult(WritableResult):
    """The rating analysis: tables as DataFrames, ``summary()`` as text, ``tables()`` to write."""

    conditions: pd.DataFrame
    pairwise: pd.DataFrame
    agreement: pd.DataFrame
    screening: pd.DataFrame
    settings: Mapping[str, Any] = field(default_factory=dict)
    notes: tuple[str, ...] = ()

    def tables(self) -> dict[str, pd.DataFrame]:
        """The tables by file stem (``conditions`` -> conditions.csv ...)."""
        return {"conditions": self.conditions, "pairwise": self.pairwise, "agreement": self.agreement,
                "screening": self.screening}

    @property
    def flagged(self) -> list[str]:
        """Participants the MUSHRA post-screening flags (reference or anchor rule)."""
        s = self.screening
        return s.loc[s["flagged"], "participant_id"].tolist() if not s.empty else []

    def summary(self) -> str:
        s = self.settings
        lines = [
            f"rating: {s['participants']} participants ({s['participants_analysed']} analysed), {s['trials']} test "
            f"trials, scale {s['scale']}; bootstrap {s['bootstrap']} rounds over participants, level {s['level']:g}",
            "",
            "Per condition (mean and median with participant-bootstrap intervals):",
            format_table(self.conditions[["condition", "role", "n", "mean", "mean_low", "mean_high", "median",
                                          "median_low", "median_high"]], digits=2),
            "",
            f"Wilcoxon signed-rank on {s['unit']} scores (a - b), Holm over pairs:",
            format_table(self.pairwise[["condition_a", "condition_b", "n", "mean_difference", "statistic",
                                        "p_value", "p_adjusted"]], digits=2),
            "",
            "Krippendorff's alpha (interval; participants x clips):",
            format_table(self.agreement),
        ]
        if s["has_reference"] or s["has_anchor"]:
            lines += ["", f"MUSHRA post-screening: {len(self.flagged)} of {len(self.screening)} participants flagged"
                      + (f" ({', '.join(self.flagged)})" if self.flagged else "")
                      + ("; excluded from the tables above" if s["exclude_flagged"] else "; kept in the tables above")]
        lines += [f"note: {n}" for n in self.notes]
        return "\n".join(lines)


def krippendorff_alpha_interval(values: np.ndarray) -> float:
    """Krippendorff's alpha with the interval metric of a (coders x units) array, NaN = not rated.

    alpha = 1 - D_o / D_e over the pairable values (units rated at least twice; n of them):
    D_o = (1/n) sum_u sum_{i != j in u} (v_i - v_j)^2 / (m_u - 1), the disagreement within units, and
    D_e = sum_{i != j} (v_i - v_j)^2 / (n (n - 1)) over all pairable values, the disagreement expected by
    chance. Sums of squared differences over ordered pairs are 2 (m sum v^2 - (sum v)^2).
    """
    v = np.asarray(values, dtype=float)
    present = ~np.isnan(v)
    m = present.sum(axis=0)
    keep = m >= 2
    if keep.sum() == 0:
        return float("nan")
    v, present, m = v[:, keep], present[:, keep], m[keep]
    x = np.where(present, v, 0.0)
    s1, s2 = x.sum(axis=0), (x * x).sum(axis=0)
    n = float(m.sum())
    within = (2 * (m * s2 - s1 ** 2) / (m - 1)).sum() / n
    t1, t2 = s1.sum(), s2.sum()
    expected = 2 * (n * t2 - t1 ** 2) / (n * (n - 1))
    if expected == 0:
        return 1.0 if within == 0 else float("nan")
    return float(1.0 - within / expected)


def screen_participants(test: pd.DataFrame, threshold: float = SCREEN_THRESHOLD,
                        fraction: float = SCREEN_FRACTION) -> pd.DataFrame:
    """Per participant the MUSHRA post-screening counts and flags (on the 0..100 ``score``)."""
    people = pd.Index(sorted(test["participant_id"].unique()), name="participant_id")

    def per_trial(flag: str, worst: str) -> tuple[pd.Series, pd.Series]:
        rows = test[test[flag]]
        score = rows.groupby(list(TRIAL_KEY))["score"].agg(worst).reset_index()
        bad = score["score"] < threshold if worst == "min" else score["score"] > threshold
        g = bad.groupby(score["participant_id"])
        return g.size().reindex(people, fill_value=0), g.sum().reindex(people, fill_value=0)

    n_ref, ref_below = per_trial("is_reference", "min")
    n_anc, anc_above = per_trial("is_anchor", "max")
    with np.errstate(invalid="ignore", divide="ignore"):
        ref_frac = ref_below / n_ref.where(n_ref > 0)
        anc_frac = anc_above / n_anc.where(n_anc > 0)
    fr = (ref_frac > fraction).fillna(False).astype(bool)
    fa = (anc_frac > fraction).fillna(False).astype(bool)
    out = pd.DataFrame({"reference_trials": n_ref.astype(int), "reference_below": ref_below.astype(int),
                        "reference_fraction": ref_frac.astype(float), "anchor_trials": n_anc.astype(int),
                        "anchor_above": anc_above.astype(int), "anchor_fraction": anc_frac.astype(float),
                        "flagged_reference": fr, "flagged_anchor": fa, "flagged": fr | fa}, index=people)
    return out.reset_index()


def analyze_rating(
    table: str | Path | pd.DataFrame,
    *,
    unit: Literal["participant", "trial"] = "participant",
    bootstrap: int = 1000,
    seed: int = 0,
    level: float = 0.95,
    exclude_flagged: bool = False,
) -> RatingResult:
    """Analyse a rating table (path or DataFrame; validated first); statistics on the ``rating`` column.

    A table mixing scales is rejected (a 70 on a slider and a 5 on a Likert scale are not one
    variable); a study with several scales is analysed one block at a time.
    """
    if unit not in UNITS:
        raise ValueError(f"unit must be one of {', '.join(UNITS)} (got {unit!r})")
    df = load_rating(table)
    test = df[df["kind"] == "test"].reset_index(drop=True)
    if test.empty:
        raise ParadigmAnalysisError("the rating table has no test trial")
    scales = sorted(test["scale"].unique())
    if len(scales) > 1:
        raise ParadigmAnalysisError(f"the test trials mix rating scales {scales}: analyse one block (scale) at a time")
    notes: list[str] = []
    screening = screen_participants(test)
    has_ref, has_anc = bool(test["is_reference"].any()), bool(test["is_anchor"].any())
    n_participants = int(test["participant_id"].nunique())
    if exclude_flagged and not screening.empty:
        flagged = set(screening.loc[screening["flagged"], "participant_id"])
        test = test[~test["participant_id"].isin(flagged)].reset_index(drop=True)
        if test.empty:
            raise ParadigmAnalysisError("the MUSHRA post-screening flagged every participant")
    first = test.drop_duplicates("rated_as").set_index("rated_as")
    role = pd.Series(np.where(first["is_reference"], "reference", np.where(first["is_anchor"], "anchor", "condition")),
                     index=first.index)
    conditions = _conditions_table(test, role, bootstrap, seed, level)
    order = conditions["condition"].tolist()
    pairwise = _pairwise_table(test, order, unit, notes)
    agreement = _agreement_table(test)
    settings = {"paradigm": "rating", "participants": n_participants,
                "participants_analysed": int(test["participant_id"].nunique()),
                "trials": int(test.drop_duplicates(list(TRIAL_KEY)).shape[0]), "scale": scales[0], "unit": unit,
                "bootstrap": bootstrap, "seed": seed, "level": level, "exclude_flagged": exclude_flagged,
                "has_reference": has_ref, "has_anchor": has_anc, "conditions": order}
    return RatingResult(conditions, pairwise, agreement, screening, settings, tuple(notes))


def _conditions_table(test: pd.DataFrame, role: pd.Series, rounds: int, seed: int, level: float) -> pd.DataFrame:
    gcode, conds = pd.factorize(test["rated_as"], sort=True)
    pid, people = pd.factorize(test["participant_id"])
    values = test["rating"].to_numpy(dtype=float)
    if rounds > 0:
        W = bootstrap_weights(len(people), rounds, seed)
        mlo, mhi = percentile_interval(weighted_group_means(W, pid, gcode, values, len(conds)), level)
        dlo, dhi = percentile_interval(weighted_group_medians(W, pid, gcode, values, len(conds)), level)
    else:
        mlo = mhi = dlo = dhi = np.full(len(conds), np.nan)
    rows = []
    for i, c in enumerate(conds):
        v = values[gcode == i]
        rows.append({"condition": c, "role": role[c], "n": len(v),
                     "n_participants": int(np.unique(pid[gcode == i]).size), "mean": float(v.mean()),
                     "mean_low": mlo[i], "mean_high": mhi[i], "median": float(np.median(v)), "median_low": dlo[i],
                     "median_high": dhi[i], "sd": float(v.std(ddof=1)) if len(v) > 1 else np.nan})
    out = pd.DataFrame(rows)
    return out.sort_values(["mean", "condition"], ascending=[False, True]).reset_index(drop=True)


def _pairwise_table(test: pd.DataFrame, order: list[str], unit: str, notes: list[str]) -> pd.DataFrame:
    index = ["participant_id"] if unit == "participant" else list(TRIAL_KEY)
    wide = test.pivot_table(index=index, columns="rated_as", values="rating", aggfunc="mean")
    rows = []
    for i, a in enumerate(order):
        for b in order[i + 1:]:
            both = wide[[a, b]].dropna()
            d = (both[a] - both[b]).to_numpy()
            if len(d) == 0:
                continue
            if np.all(d == 0):
                stat, p = 0.0, 1.0
            else:
                res = wilcoxon(both[a].to_numpy(), both[b].to_numpy())
                stat, p = float(res.statistic), float(res.pvalue)
            rows.append({"condition_a": a, "condition_b": b, "n": len(d), "mean_difference": float(d.mean()),
                         "median_difference": float(np.median(d)), "statistic": stat, "p_value": p})
    cols = ["condition_a", "condition_b", "n", "mean_difference", "median_difference", "statistic", "p_value"]
    out = pd.DataFrame(rows, columns=cols)
    out["p_adjusted"] = holm(out["p_value"].to_numpy()) if len(out) else []
    if len(wide) < 6:
        notes.append(f"only {len(wide)} paired {unit} scores: the Wilcoxon test cannot reach p < 0.05 below 6")
    return out


def _agreement_table(test: pd.DataFrame) -> pd.DataFrame:
    rows = []
    plain = test[~test["is_reference"] & ~test["is_anchor"]]
    for subset, g in (("all clips", test), ("without reference and anchors", plain)):
        if g.empty:
            continue
        unit = g["clip_id"] + np.where(g["is_reference"], REFERENCE_SUFFIX, "")
        wide = g.assign(unit=unit).pivot_table(index="participant_id", columns="unit", values="rating", aggfunc="mean")
        arr = wide.to_numpy(dtype=float)
        rows.append({"clips": subset, "alpha": krippendorff_alpha_interval(arr), "n_units": int(arr.shape[1]),
                     "n_coders": int(arr.shape[0]), "n_values": int((~np.isnan(arr)).sum()), "level": "interval"})
    return pd.DataFrame(rows)


__all__ = ["RatingResult", "analyze_rating", "krippendorff_alpha_interval", "screen_participants"]
