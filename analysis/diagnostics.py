"""Checks on how people answered rather than what they recognised.

* Position bias: strict accuracy by A/B order (``swapped``: modified clip shown as A) and by
  which role was on the left, each with Fisher's exact test; a bias toward answering "more"
  (+1), and a bias toward judging the clip on the left as "more", each tested against its true
  share among the same trials (exact binomial, two-sided).
* Learning or fatigue: logistic slope of correctness on trial index (per 10 trials), with
  dimension cell means, offset logit(chance) and participant-clustered standard errors.
* Reaction times: quantiles per dimension and correctness; the share under the speeder floor.
* Agreement: Fleiss' kappa over answer labels for pairs answered by several participants. Fleiss'
  kappa needs the same number of raters per item, so each pair answered by at least ``m``
  participants contributes its first ``m`` answers in participant order, ``m`` the median count
  (at least 2) among pairs with two or more answers.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy.special import logit
from scipy.stats import binomtest, fisher_exact
from statsmodels.genmod.families import Binomial
from statsmodels.genmod.generalized_linear_model import GLM
from statsmodels.stats.inter_rater import fleiss_kappa

from common.vocabulary import DIMENSIONS

from .load import ensure_loaded
from .scoring import chance_per_trial


@dataclass(frozen=True)
class Diagnostics:
    """Position bias, learning/fatigue, reaction times and agreement."""

    position: pd.DataFrame
    tests: dict[str, dict[str, float]]
    learning: dict[str, float]
    rt: pd.DataFrame
    agreement: dict[str, float]

    def as_dict(self) -> dict[str, object]:
        return {"tests": self.tests, "learning": self.learning, "agreement": self.agreement}


def _tests_of(test: pd.DataFrame) -> pd.DataFrame:
    return test[(test["kind"] == "test") & (test["true_dimension"] != "")]


def position_bias(df: pd.DataFrame) -> tuple[pd.DataFrame, dict[str, dict[str, float]]]:
    """Accuracy by order and by left role with Fisher tests; the +1 answer bias test."""
    t = _tests_of(ensure_loaded(df))
    rows, tests = [], {}
    for factor, col, levels in (("order", "swapped", {0: "modified as B", 1: "modified as A"}),
                                ("left_role", "left_role", {"A": "A on the left", "B": "B on the left"})):
        table = []
        for value, label in levels.items():
            sub = t[t[col] == value]
            k, n = int(sub["correct"].sum()), len(sub)
            rows.append({"factor": factor, "level": label, "n": n, "correct": k, "rate": k / n if n else np.nan})
            table.append([k, n - k])
        if all(sum(r) > 0 for r in table):
            odds, p = fisher_exact(np.array(table))
            tests[factor] = {"odds_ratio": float(odds), "p_value": float(p)}
    answered = t[t["response_dimension"] != ""]
    if len(answered):
        plus = int((answered["response_direction"] == 1).sum())
        share_true = float((answered["true_direction"] == 1).mean())
        n = len(answered)
        if 0 < share_true < 1:
            p = binomtest(plus, n, share_true, alternative="two-sided").pvalue
            tests["more_bias"] = {"share_answered_more": plus / n, "share_true_more": share_true,
                                  "n": float(n), "p_value": float(p)}
        # Side bias: the clip judged "more" was on the left, against how often it truly was.
        b_left = answered["left_role"].to_numpy() == "B"
        said_left = (answered["response_direction"].to_numpy(dtype=float) > 0) == b_left
        truly_left = (answered["true_direction"].to_numpy(dtype=float) > 0) == b_left
        share_left = float(truly_left.mean())
        if 0 < share_left < 1:
            p = binomtest(int(said_left.sum()), n, share_left, alternative="two-sided").pvalue
            tests["left_bias"] = {"share_answered_left_more": float(said_left.mean()),
                                  "share_true_left_more": share_left, "n": float(n), "p_value": float(p)}
    return pd.DataFrame(rows, columns=["factor", "level", "n", "correct", "rate"]), tests


def side_streaks(df: pd.DataFrame) -> pd.Series:
    """Per participant, the longest run of test trials in a row judged "more" on the same side.

    A participant who answers by screen side rather than by what changed gives long runs (the
    dashboard flags them past the study's ``streak_flag``). Runs follow ``trial_index``; a "no
    difference" answer ends a run; participants without test answers get 0.
    """
    d = ensure_loaded(df)
    t = _tests_of(d).sort_values(["participant_id", "trial_index"])
    out = pd.Series(0, index=pd.Index(sorted(d["participant_id"].unique()), name="participant_id"), dtype=np.int64)
    for pid, g in t.groupby("participant_id", sort=False):
        direction = g["response_direction"].to_numpy(dtype=float, na_value=np.nan)  # NaN: "no difference"
        b_left = g["left_role"].to_numpy() == "B"
        side = np.where(np.isnan(direction), 0, np.where((direction > 0) == b_left, 1, 2))
        best = run = 0
        prev = 0
        for s_ in side:
            run = run + 1 if s_ and s_ == prev else (1 if s_ else 0)
            prev = s_
            best = max(best, run)
        out[pid] = best
    return out


def learning_slope(df: pd.DataFrame) -> dict[str, float]:
    """Logistic slope of strict correctness per 10 trials (positive = learning, negative = fatigue)."""
    t = _tests_of(ensure_loaded(df))
    dims = [d for d in DIMENSIONS if (t["true_dimension"] == d).any()]
    if len(t) < 10 or t["trial_index"].nunique() < 2 or t["participant_id"].nunique() < 2:
        return {}
    x = t["trial_index"].to_numpy(dtype=float) / 10.0
    X = np.column_stack([*[(t["true_dimension"].to_numpy() == d).astype(float) for d in dims], x - x.mean()])
    groups = pd.factorize(t["participant_id"])[0]
    fit = GLM(t["correct"].to_numpy(dtype=float), X, family=Binomial(),
              offset=logit(chance_per_trial(t, "strict"))).fit(cov_type="cluster", cov_kwds={"groups": groups})
    b, se, p = float(fit.params[-1]), float(fit.bse[-1]), float(fit.pvalues[-1])
    third = pd.qcut(t["trial_index"].rank(method="first"), 3, labels=["early", "middle", "late"])
    by_third = t.groupby(third, observed=True)["correct"].mean()
    return {"slope_per_10_trials": b, "std_error": se, "p_value": p, "odds_ratio_per_10_trials": float(np.exp(b)),
            **{f"rate_{k}": float(v) for k, v in by_third.items()}}


def rt_summary(df: pd.DataFrame, floor_ms: float = 800) -> pd.DataFrame:
    """Reaction-time quantiles (ms) per dimension and correctness, plus an ``all`` row."""
    t = _tests_of(ensure_loaded(df))
    t = t[np.isfinite(t["rt_ms"].to_numpy(dtype=float))]
    out = []
    groups = [("all", "all", t)]
    for d in DIMENSIONS:
        for ok in (1, 0):
            sub = t[(t["true_dimension"] == d) & (t["correct"] == ok)]
            if len(sub):
                groups.append((d, "correct" if ok else "wrong", sub))
    for dim, outcome_label, sub in groups:
        rt = sub["rt_ms"].to_numpy(dtype=float)
        q = np.quantile(rt, [0.1, 0.25, 0.5, 0.75, 0.9]) if len(rt) else [np.nan] * 5
        out.append({"dimension": dim, "outcome": outcome_label, "n": len(rt), "p10": q[0], "q25": q[1],
                    "median": q[2], "q75": q[3], "p90": q[4],
                    "below_floor": float(np.mean(rt < floor_ms)) if len(rt) else np.nan})
    return pd.DataFrame(out)


def agreement(df: pd.DataFrame) -> dict[str, float]:
    """Fleiss' kappa of answer labels (and of dimensions only) over pairs with several answers."""
    t = _tests_of(ensure_loaded(df))
    t = t[t["pair_id"] != ""]
    # The same pair shown swapped asks the opposite direction: undo the flip so raters agree.
    sign = np.where(t["swapped"].to_numpy() == 1, -1, 1)
    resp_dir = t["response_direction"].fillna(0).to_numpy(dtype=np.int64) * sign
    labels_full = np.where(t["response_dimension"].to_numpy() == "", "none",
                           t["response_dimension"].to_numpy().astype(object) + np.where(resp_dir > 0, "+", "-"))
    work = pd.DataFrame({"pair": t["pair_id"].to_numpy(), "pid": t["participant_id"].to_numpy(),
                         "full": labels_full, "dim": np.where(t["response_dimension"].to_numpy() == "", "none",
                                                              t["response_dimension"].to_numpy())})
    counts = work.groupby("pair").size()
    multi = counts[counts >= 2]
    if len(multi) < 2:
        return {}
    m = int(max(2, np.median(multi.to_numpy())))
    eligible = multi[multi >= m].index
    work = work[work["pair"].isin(eligible)].sort_values(["pair", "pid"], kind="stable")
    work = work.groupby("pair", sort=True).head(m)
    out = {"items": float(len(eligible)), "raters_per_item": float(m)}
    for key in ("full", "dim"):
        table = pd.crosstab(work["pair"], work[key]).to_numpy()
        out["kappa_answer" if key == "full" else "kappa_dimension"] = float(fleiss_kappa(table, method="fleiss"))
    return out


def run_diagnostics(df: pd.DataFrame, floor_ms: float = 800) -> Diagnostics:
    """All diagnostics of a loaded (and usually exclusion-filtered) frame."""
    df = ensure_loaded(df)
    pos, tests = position_bias(df)
    return Diagnostics(position=pos, tests=tests, learning=_safe(learning_slope, df),
                       rt=rt_summary(df, floor_ms), agreement=_safe(agreement, df))


def _safe(fn: Callable[[pd.DataFrame], dict[str, float]], df: pd.DataFrame) -> dict[str, float]:
    """A diagnostic that cannot be computed on odd data (one participant, no variation) is empty."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return fn(df)
    except (ValueError, ArithmeticError, np.linalg.LinAlgError):
        return {}
