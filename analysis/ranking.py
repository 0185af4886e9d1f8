"""intent_ranking (the paper's study 2): does the label's preset fit the label best?

From the table of :func:`analysis.paradigm_load.load_ranking` (test trials only):

* ``first``: per label (and ``all``), how often the label's preset was ranked first or picked best,
  against chance 1/K (exact one-sided test; Poisson-binomial when K varies), Clopper-Pearson and
  Wilson intervals, Holm over the labels;
* ``versus``: per label and opposing condition, how often the label's preset was ranked above it
  (ranked trials only: a best-only answer orders the pair only when one of the two was picked), exact
  two-sided sign test against 1/2, Holm over all rows;
* ``mean_rank``: mean rank and mean normalised rank ((rank - 1) / (K - 1), 0 = best) per role;
* ``friedman``: Friedman test of the participants' mean ranks across the roles, with Kendall's W;
* ``worths``: Plackett-Luce worths per label and condition (choix), participant-bootstrap intervals;
* ``believability``: mean 1-7 rating per role with participant-bootstrap intervals.

Plackett-Luce on mixed answers: a full ranking of K clips is, in Plackett-Luce, the product of K - 1
successive "best of the rest" choices, and a best-only answer is the first of them; so both kinds of
answer are turned into top-1 choices and fitted together with ``choix.ilsr_top1`` (on ranked trials
alone this is the same estimate as ``choix.ilsr_rankings``; a test checks it).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import choix
import numpy as np
import pandas as pd
from scipy.optimize import minimize
from scipy.stats import binomtest, friedmanchisquare
from statsmodels.stats.proportion import proportion_confint

from .paradigm_load import GENERIC_CONDITION, ROLES, TRIAL_KEY, load_ranking
from .paradigm_stats import (
    ParadigmAnalysisError,
    WritableResult,
    bootstrap_weights,
    exact_above_chance,
    format_table,
    holm,
    percentile_interval,
    strongly_connected,
    weighted_group_means,
)

Top1 = tuple[int, tuple[int, ...]]


@dataclass(frozen=True)
class RankingResult(WritableResult):
    """The intent_ranking analysis: tables as DataFrames, ``summary()`` as text, ``tables()`` to write."""

    first: pd.DataFrame
    versus: pd.DataFrame
    mean_rank: pd.DataFrame
    friedman: pd.DataFrame
    worths: pd.DataFrame
    believability: pd.DataFrame
    believability_model: pd.DataFrame
    settings: Mapping[str, Any] = field(default_factory=dict)
    notes: tuple[str, ...] = ()

    def tables(self) -> dict[str, pd.DataFrame]:
        """The tables by file stem (``first`` -> first.csv ...)."""
        return {"first": self.first, "versus": self.versus, "mean_rank": self.mean_rank,
                "friedman": self.friedman, "worths": self.worths, "believability": self.believability,
                "believability_model": self.believability_model}

    def summary(self) -> str:
        s = self.settings
        lines = [
            "intent_ranking: does the label's preset fit the label best?",
            f"  {s['participants']} participants, {s['trials']} test trials ({s['ranked_trials']} ranked, "
            f"{s['best_trials']} best-only); bootstrap {s['bootstrap']} rounds over participants, level {s['level']:g}",
            "",
            "Label's preset first (ranked 1 or picked best) vs chance 1/K; exact one-sided test, Holm over labels:",
            format_table(self.first[["label", "n_trials", "label_first", "rate", "chance", "ci_low", "ci_high",
                                     "p_value", "p_adjusted"]]),
        ]
        if not self.versus.empty:
            lines += ["", "Label's preset ranked above the other condition (ranked trials); sign test, Holm:",
                      format_table(self.versus[["label", "opponent", "opponent_role", "n", "label_above", "rate",
                                                "p_value", "p_adjusted"]])]
        if not self.friedman.empty:
            lines += ["", "Friedman test of participants' mean ranks across roles:", format_table(self.friedman)]
        lines += ["", "Plackett-Luce worth (share of first choices if every condition were shown; "
                  "log_worth relative to the generic agent):",
                  format_table(self.worths[["label", "condition", "role", "worth", "worth_low", "worth_high",
                                            "log_worth", "log_worth_low", "log_worth_high"]])]
        if not self.believability.empty:
            lines += ["", "Believability (1-7) per role:",
                      format_table(self.believability[self.believability["label"] == "all"])]
        if not self.believability_model.empty:
            lines += ["", "Ordinal (proportional-odds logit) model of believability by role, participant-clustered SEs:",
                      format_table(self.believability_model[["term", "log_odds", "se", "ci_low", "ci_high",
                                                             "odds_ratio", "p_value"]])]
        lines += [f"note: {n}" for n in self.notes]
        return "\n".join(lines)


def analyze_ranking(
    table: str | Path | pd.DataFrame,
    *,
    bootstrap: int = 1000,
    seed: int = 0,
    level: float = 0.95,
    regularization: float = 0.01,
) -> RankingResult:
    """Analyse an intent_ranking table (path or DataFrame; validated first).

    ``regularization`` is choix's ``alpha``, used only when a fit has no finite maximum-likelihood
    estimate (a condition never chosen over another: its worth would be 0) and then noted.
    """
    df = load_ranking(table)
    test = df[df["kind"] == "test"].reset_index(drop=True)
    if test.empty:
        raise ParadigmAnalysisError("the intent_ranking table has no test trial")
    notes: list[str] = []
    alpha = 1 - level
    trials = test.drop_duplicates(list(TRIAL_KEY))
    first = _first_table(test, alpha)
    versus = _versus_table(test)
    mean_rank = _mean_rank_table(test)
    friedman = _friedman_table(test, notes)
    worths = _worths_table(test, bootstrap, seed, level, regularization, notes)
    believability = _believability_table(test, bootstrap, seed, level)
    believability_model = _believability_model(test, level, notes)
    settings = {
        "paradigm": "intent_ranking", "participants": int(test["participant_id"].nunique()),
        "trials": len(trials), "ranked_trials": int((trials["response"] == "rank").sum()),
        "best_trials": int((trials["response"] == "best").sum()), "bootstrap": bootstrap, "seed": seed,
        "level": level, "regularization": regularization, "labels": sorted(test["label"].unique().tolist()),
    }
    return RankingResult(first, versus, mean_rank, friedman, worths, believability, believability_model, settings,
                         tuple(notes))


def _first_table(test: pd.DataFrame, alpha: float) -> pd.DataFrame:
    own = test[test["role"] == "label"]
    rows = []
    groups = [(lab, g) for lab, g in own.groupby("label", sort=True)] + [("all", own)]
    for lab, g in groups:
        n, k = len(g), int(g["best"].sum())
        lo, hi = proportion_confint(k, n, alpha=alpha, method="beta")
        wlo, whi = proportion_confint(k, n, alpha=alpha, method="wilson")
        rows.append({"label": lab, "n_trials": n, "label_first": k, "rate": k / n, "chance": float(g["chance"].mean()),
                     "ci_low": float(lo), "ci_high": float(hi), "wilson_low": float(wlo), "wilson_high": float(whi),
                     "p_value": exact_above_chance(k, g["chance"].to_numpy())})
    out = pd.DataFrame(rows)
    is_label = (out["label"] != "all").to_numpy()
    out["p_adjusted"] = np.nan
    out.loc[is_label, "p_adjusted"] = holm(out.loc[is_label, "p_value"].to_numpy())
    return out


def _versus_table(test: pd.DataFrame) -> pd.DataFrame:
    ranked = test[test["response"] == "rank"]
    cols = ["label", "opponent", "opponent_role", "n", "label_above", "rate", "p_value", "p_adjusted"]
    if ranked.empty:
        return pd.DataFrame(columns=cols)
    own = ranked[ranked["role"] == "label"][[*TRIAL_KEY, "rank"]].rename(columns={"rank": "own_rank"})
    other = ranked[ranked["role"] != "label"].merge(own, on=list(TRIAL_KEY))
    other = other.assign(above=(other["own_rank"] < other["rank"]).astype(int))
    g = other.groupby(["label", "condition", "role"], sort=True)["above"].agg(["size", "sum"]).reset_index()
    rows = [{"label": r.label, "opponent": r.condition, "opponent_role": r.role, "n": int(r.size),
             "label_above": int(r.sum), "rate": r.sum / r.size,
             "p_value": float(binomtest(int(r.sum), int(r.size), 0.5).pvalue)} for r in g.itertuples()]
    out = pd.DataFrame(rows, columns=cols[:-1])
    out["p_adjusted"] = holm(out["p_value"].to_numpy())
    return out


def _mean_rank_table(test: pd.DataFrame) -> pd.DataFrame:
    ranked = test[test["response"] == "rank"]
    cols = ["label", "role", "n", "mean_rank", "mean_normalised_rank"]
    if ranked.empty:
        return pd.DataFrame(columns=cols)
    r = ranked.assign(rank_f=ranked["rank"].astype(float),
                      norm=(ranked["rank"].astype(float) - 1) / (ranked["n_clips"] - 1))
    both = pd.concat([r, r.assign(label="all")])
    out = both.groupby(["label", "role"], sort=True).agg(n=("rank_f", "size"), mean_rank=("rank_f", "mean"),
                                                         mean_normalised_rank=("norm", "mean")).reset_index()
    out["role"] = pd.Categorical(out["role"], categories=list(ROLES), ordered=True)
    return out.sort_values(["label", "role"]).reset_index(drop=True).astype({"role": str})


def _friedman_table(test: pd.DataFrame, notes: list[str]) -> pd.DataFrame:
    cols = ["label", "roles", "n_participants", "statistic", "df", "p_value", "kendall_w"]
    ranked = test[test["response"] == "rank"]
    rows = []
    for lab, g in [("all", ranked), *ranked.groupby("label", sort=True)]:
        per = g.assign(rank_f=g["rank"].astype(float)).pivot_table(index="participant_id", columns="role",
                                                                 values="rank_f", aggfunc="mean")
        roles = [r for r in ROLES if r in per.columns]
        per = per[roles].dropna()
        if len(roles) < 3 or len(per) < 2:
            if lab == "all":
                notes.append("Friedman test not run: it needs three roles (label, generic, mismatch) and two "
                             "participants with ranked trials of each")
            continue
        stat, p = friedmanchisquare(*[per[r].to_numpy() for r in roles])
        k, n = len(roles), len(per)
        rows.append({"label": lab, "roles": " ".join(roles), "n_participants": n, "statistic": float(stat),
                     "df": k - 1, "p_value": float(p), "kendall_w": float(stat) / (n * (k - 1))})
    return pd.DataFrame(rows, columns=cols)


def top1_choices(trial_rows: pd.DataFrame, index: Mapping[str, int]) -> list[Top1]:
    """The Plackett-Luce top-1 choices of one trial: K - 1 of a ranking, 1 of a best-only answer."""
    items = [index[c] for c in trial_rows["condition"]]
    if trial_rows["response"].iloc[0] == "rank":
        order = [items[i] for i in np.argsort(trial_rows["rank"].astype(int).to_numpy(), kind="stable")]
        return [(order[i], tuple(order[i + 1:])) for i in range(len(order) - 1)]
    best = trial_rows["best"].to_numpy()
    winner = items[int(np.flatnonzero(best)[0])]
    return [(winner, tuple(it for it, b in zip(items, best, strict=True) if not b))]


def fit_plackett_luce(n_items: int, choices: list[Top1], regularization: float) -> tuple[np.ndarray, bool]:
    """Log-worths (mean 0) by ``choix.ilsr_top1``; regularised (and flagged) only if the MLE is not finite."""
    edges = [(w, loser) for w, losers in choices for loser in losers]
    needs = not strongly_connected(n_items, edges)
    if not needs:
        try:
            return np.asarray(choix.ilsr_top1(n_items, choices, alpha=0.0), dtype=float), False
        except RuntimeError:  # did not converge: fall back to the regularised fit
            needs = True
    return np.asarray(choix.ilsr_top1(n_items, choices, alpha=regularization), dtype=float), needs


def choice_patterns(per_participant: list[list[Top1]], n_items: int) -> tuple[list[Top1], np.ndarray]:
    """The distinct top-1 choices (winner, losers as a sorted tuple) and a (participants x patterns) count matrix.

    A bootstrap round's data are then its participant weights times this matrix: few distinct
    patterns (K clips of a handful of conditions), however many trials.
    """
    index: dict[Top1, int] = {}
    cells: list[tuple[int, int]] = []
    for i, choices in enumerate(per_participant):
        for w, losers in choices:
            key = (w, tuple(sorted(losers)))
            cells.append((i, index.setdefault(key, len(index))))
    counts = np.zeros((len(per_participant), len(index)))
    for i, j in cells:
        counts[i, j] += 1.0
    return list(index), counts


def fit_plackett_luce_weighted(n_items: int, patterns: list[Top1], weights: np.ndarray,
                               initial: np.ndarray | None = None) -> np.ndarray:
    """Plackett-Luce maximum likelihood (log-worths, mean 0) of weighted top-1 choices, by L-BFGS.

    The log-likelihood is sum_p w_p (theta_winner - log sum_{j in set_p} exp theta_j), concave, with
    the analytic gradient; the same maximum as ``choix.ilsr_top1`` on the patterns repeated w_p times
    (a test checks it), at a fraction of the cost, which the bootstrap's thousand refits need.
    """
    member = np.zeros((len(patterns), n_items))
    winner = np.zeros((len(patterns), n_items))
    for k, (w, losers) in enumerate(patterns):
        member[k, [w, *losers]] = 1.0
        winner[k, w] = 1.0
    keep = weights > 0
    member, winner, wts = member[keep], winner[keep], weights[keep]

    def negloglik(theta: np.ndarray) -> tuple[float, np.ndarray]:
        z = np.where(member > 0, theta[None, :], -np.inf)
        top = z.max(axis=1, keepdims=True)
        e = np.exp(z - top)
        total = e.sum(axis=1, keepdims=True)
        lse = (top + np.log(total))[:, 0]
        ll = float(wts @ (winner @ theta - lse))
        grad = wts @ (winner - e / total)
        return -ll, -(grad - grad.mean())

    start = np.zeros(n_items) if initial is None else np.asarray(initial, dtype=float)
    res = minimize(negloglik, start, jac=True, method="L-BFGS-B", options={"gtol": 1e-9, "maxiter": 500})
    return np.asarray(res.x - res.x.mean(), dtype=float)


def _fit_round(patterns: list[Top1], weights: np.ndarray, start: np.ndarray,
               regularization: float) -> tuple[np.ndarray, bool]:
    """One bootstrap refit: the weighted fit when the MLE is finite, else choix's regularised fit."""
    n = len(start)
    edges = [(w, loser) for (w, losers), c in zip(patterns, weights, strict=True) if c > 0 for loser in losers]
    if strongly_connected(n, edges):
        return fit_plackett_luce_weighted(n, patterns, weights, start), False
    data = [pat for pat, c in zip(patterns, weights, strict=True) for _ in range(int(round(c)))]
    return np.asarray(choix.ilsr_top1(n, data, alpha=regularization), dtype=float), True


def _worths_table(test: pd.DataFrame, rounds: int, seed: int, level: float, regularization: float,
                  notes: list[str]) -> pd.DataFrame:
    rows = []
    for lab, g in test.groupby("label", sort=True):
        conds = sorted(g["condition"].unique(), key=lambda c: (c != lab, c != GENERIC_CONDITION, c))
        index = {c: i for i, c in enumerate(conds)}
        role = g.drop_duplicates("condition").set_index("condition")["role"]
        per_participant: dict[str, list[Top1]] = {}
        for key, tr in g.groupby(list(TRIAL_KEY), sort=False):
            per_participant.setdefault(str(key[0]), []).extend(top1_choices(tr, index))
        people = list(per_participant)
        choices = [c for p in people for c in per_participant[p]]
        theta, reg = fit_plackett_luce(len(conds), choices, regularization)
        if reg:
            notes.append(f"label {lab!r}: a condition was never chosen over another, Plackett-Luce regularised "
                         f"(alpha {regularization:g})")
        ref = index.get(GENERIC_CONDITION)

        def scaled(t: np.ndarray, ref: int | None = ref) -> tuple[np.ndarray, np.ndarray]:
            share = np.exp(t - t.max())
            return share / share.sum(), t - (t[ref] if ref is not None else t.mean())

        worth, logw = scaled(theta)
        boot_w = np.full((rounds, len(conds)), np.nan)
        boot_l = np.full((rounds, len(conds)), np.nan)
        n_reg = 0
        patterns, counts = choice_patterns([per_participant[p] for p in people], len(conds))
        W = bootstrap_weights(len(people), rounds, seed) if rounds > 0 else np.zeros((0, len(people)))
        for b in range(rounds):
            t, r = _fit_round(patterns, W[b] @ counts, theta, regularization)
            n_reg += r
            boot_w[b], boot_l[b] = scaled(t)
        if n_reg:
            notes.append(f"label {lab!r}: {n_reg} of {rounds} bootstrap fits regularised")
        wlo, whi = percentile_interval(boot_w, level)
        llo, lhi = percentile_interval(boot_l, level)
        shown = g.groupby("condition").size()
        firsts = g[g["best"]].groupby("condition").size()
        for c, i in index.items():
            rows.append({"label": lab, "condition": c, "role": role[c], "n_shown": int(shown.get(c, 0)),
                         "n_first": int(firsts.get(c, 0)), "worth": worth[i], "worth_low": wlo[i],
                         "worth_high": whi[i], "log_worth": logw[i], "log_worth_low": llo[i],
                         "log_worth_high": lhi[i], "regularised": reg})
        if ref is None:
            notes.append(f"label {lab!r}: no generic clip, log_worth is centred on the mean instead")
    return pd.DataFrame(rows)


def _believability_table(test: pd.DataFrame, rounds: int, seed: int, level: float) -> pd.DataFrame:
    cols = ["label", "role", "n", "mean", "sd", "boot_low", "boot_high"]
    rated = test[test["believability"].notna()]
    if rated.empty:
        return pd.DataFrame(columns=cols)
    both = pd.concat([rated, rated.assign(label="all")], ignore_index=True)
    keys = both[["label", "role"]].astype(str).agg("\x1f".join, axis=1)
    gcode, groups = pd.factorize(keys, sort=True)
    pid, people = pd.factorize(both["participant_id"])
    values = both["believability"].to_numpy(dtype=float)
    if rounds > 0:
        W = bootstrap_weights(len(people), rounds, seed)
        lo, hi = percentile_interval(weighted_group_means(W, pid, gcode, values, len(groups)), level)
    else:
        lo = hi = np.full(len(groups), np.nan)
    rows = []
    for i, key in enumerate(groups):
        lab, role = key.split("\x1f")
        v = values[gcode == i]
        rows.append({"label": lab, "role": role, "n": len(v), "mean": float(v.mean()),
                     "sd": float(v.std(ddof=1)) if len(v) > 1 else np.nan, "boot_low": lo[i], "boot_high": hi[i]})
    out = pd.DataFrame(rows, columns=cols)
    out["role"] = pd.Categorical(out["role"], categories=list(ROLES), ordered=True)
    return out.sort_values(["label", "role"]).reset_index(drop=True).astype({"role": str})


def _believability_model(test: pd.DataFrame, level: float, notes: list[str]) -> pd.DataFrame:
    """Proportional-odds logit of the 1-7 rating on role (reference: generic), SEs clustered by participant.

    The ordinal model respects that a Likert answer is ordered but not interval-scaled; clustering
    allows for each participant's own use of the scale (a participant random effect would be better,
    statsmodels has none for ordinal models).
    """
    from scipy.stats import norm
    from statsmodels.miscmodels.ordinal_model import OrderedModel

    cols = ["term", "n", "log_odds", "se", "ci_low", "ci_high", "odds_ratio", "p_value", "cov_type"]
    rated = test[test["believability"].notna()]
    roles = [r for r in ROLES if (rated["role"] == r).any()]
    levels = sorted(rated["believability"].astype(int).unique())
    if len(roles) < 2 or len(levels) < 2:
        return pd.DataFrame(columns=cols)
    reference = "generic" if "generic" in roles else roles[0]
    terms = [r for r in roles if r != reference]
    X = np.column_stack([(rated["role"] == r).to_numpy(dtype=float) for r in terms])
    y = pd.Categorical(rated["believability"].astype(int), categories=levels, ordered=True)
    groups = pd.factorize(rated["participant_id"])[0]
    try:
        fit = OrderedModel(np.asarray(y.codes), X, distr="logit").fit(
            method="bfgs", disp=False, cov_type="cluster", cov_kwds={"groups": groups})
    except (ValueError, np.linalg.LinAlgError) as exc:
        notes.append(f"believability ordinal model not fitted: {exc}")
        return pd.DataFrame(columns=cols)
    z = norm.ppf(1 - (1 - level) / 2)
    params, se, p = (np.asarray(a, dtype=float)[:len(terms)] for a in (fit.params, fit.bse, fit.pvalues))
    return pd.DataFrame({
        "term": [f"{t} vs {reference}" for t in terms], "n": len(rated), "log_odds": params, "se": se,
        "ci_low": params - z * se, "ci_high": params + z * se, "odds_ratio": np.exp(params), "p_value": p,
        "cov_type": "cluster (participant)",
    }, columns=cols)


__all__ = ["RankingResult", "analyze_ranking", "fit_plackett_luce", "fit_plackett_luce_weighted", "choice_patterns",
           "top1_choices"]
