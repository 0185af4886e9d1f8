"""pairwise_preference (GENEA-style): which of two conditions do participants prefer?

From the table of :func:`analysis.paradigm_load.load_preference` (test trials only):

* ``pairs``: per condition pair (the stronger one, by Bradley-Terry, first as ``condition_a``): wins,
  ties and losses of a (on 5level also clear/slight), the preference rate for a with ties split half
  to each side and with ties excluded, a participant-bootstrap interval of the ties-split rate, the
  mean signed score for a (5level: -2..+2, 2afc: -1/+1), and the exact two-sided sign test on wins
  against losses (ties dropped, the usual sign test), Holm over the pairs;
* ``matrix``: the preference matrix, row condition's ties-split rate against the column condition;
* ``strengths``: Bradley-Terry log-strengths (mean 0; ``P(i over j) = expit(s_i - s_j)``) and the same
  on the Elo scale (1500 + 400 log10(e) s), with participant-bootstrap intervals.

Bradley-Terry convention: a preferred clip is one win whatever its level (the 5-level scale's
"clearly" and "slightly" count alike); a no-preference answer is counted, with ``ties = "half"``
(default), as half a win to each side, which keeps the rate and the strengths on the same footing
as the ties-split rate; with ``ties = "drop"`` it is left out. The fit is the maximum-likelihood
estimate by ``choix.ilsr_pairwise_dense`` on the matrix of (possibly half) wins.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import choix
import numpy as np
import pandas as pd
from scipy.stats import binomtest

from .paradigm_load import load_preference
from .paradigm_stats import (
    ParadigmAnalysisError,
    WritableResult,
    bootstrap_weights,
    format_table,
    holm,
    percentile_interval,
    strongly_connected,
)

TIES = ("half", "drop")
ELO_PER_LOGIT = 400.0 / np.log(10.0)
"""Elo points per unit of Bradley-Terry log-strength: Elo's expected score 1 / (1 + 10^(-d/400))
is the logistic of d ln(10) / 400."""


@dataclass(frozen=True)
class PreferenceResult(WritableResult):
    """The pairwise_preference analysis: tables as DataFrames, ``summary()`` as text, ``tables()`` to write."""

    pairs: pd.DataFrame
    matrix: pd.DataFrame
    strengths: pd.DataFrame
    settings: Mapping[str, Any] = field(default_factory=dict)
    notes: tuple[str, ...] = ()

    def tables(self) -> dict[str, pd.DataFrame]:
        """The tables by file stem; the matrix with its row condition as the first column."""
        return {"pairs": self.pairs, "matrix": self.matrix.rename_axis("condition").reset_index(),
                "strengths": self.strengths}

    def summary(self) -> str:
        s = self.settings
        lines = [
            f"pairwise_preference: {', '.join(repr(q) for q in s['questions'])}",
            f"  {s['participants']} participants, {s['trials']} test trials ({s['scales']}); ties {s['ties']} "
            f"in Bradley-Terry; bootstrap {s['bootstrap']} rounds over participants, level {s['level']:g}",
            "",
            "Pairs (a = the stronger by Bradley-Terry); sign test on wins vs losses, Holm over pairs:",
            format_table(self.pairs[["condition_a", "condition_b", "n", "a_wins", "ties", "b_wins",
                                     "rate_ties_split", "boot_low", "boot_high", "rate_ties_excluded",
                                     "p_value", "p_adjusted"]]),
            "",
            "Bradley-Terry strengths (log scale, mean 0) and Elo:",
            format_table(self.strengths),
            "",
            "Preference matrix (row preferred over column, ties split):",
            format_table(self.matrix.rename_axis("condition").reset_index()),
        ]
        lines += [f"note: {n}" for n in self.notes]
        return "\n".join(lines)


def win_matrix(df: pd.DataFrame, conditions: list[str], ties: str) -> np.ndarray:
    """(participants x n x n) wins: ``[p, i, j]`` = times participant p preferred i over j (ties as set).

    Participants are in ``pd.factorize`` order of ``participant_id``.
    """
    pid, people = pd.factorize(df["participant_id"])
    index = {c: i for i, c in enumerate(conditions)}
    left = df["left_condition"].map(index).to_numpy()
    right = df["right_condition"].map(index).to_numpy()
    choice = df["choice"].to_numpy()
    n = len(conditions)
    C = np.zeros((len(people), n, n))
    np.add.at(C, (pid[choice < 0], left[choice < 0], right[choice < 0]), 1.0)
    np.add.at(C, (pid[choice > 0], right[choice > 0], left[choice > 0]), 1.0)
    if ties == "half":
        tie = choice == 0
        np.add.at(C, (pid[tie], left[tie], right[tie]), 0.5)
        np.add.at(C, (pid[tie], right[tie], left[tie]), 0.5)
    return C


def fit_bradley_terry(wins: np.ndarray, regularization: float) -> tuple[np.ndarray, bool]:
    """Log-strengths (mean 0) from an n x n matrix of wins; regularised (and flagged) only when needed."""
    n = wins.shape[0]
    edges = [(i, j) for i in range(n) for j in range(n) if wins[i, j] > 0]
    needs = not strongly_connected(n, edges)
    if not needs:
        try:
            return np.asarray(choix.ilsr_pairwise_dense(wins, alpha=0.0), dtype=float), False
        except RuntimeError:
            needs = True
    return np.asarray(choix.ilsr_pairwise_dense(wins, alpha=regularization), dtype=float), needs


def analyze_preference(
    table: str | Path | pd.DataFrame,
    *,
    ties: Literal["half", "drop"] = "half",
    bootstrap: int = 1000,
    seed: int = 0,
    level: float = 0.95,
    regularization: float = 0.01,
    question: str | None = None,
) -> PreferenceResult:
    """Analyse a pairwise_preference table (path or DataFrame; validated first).

    A table with several questions (e.g. naturalness and appropriateness) is analysed for one of them:
    pass ``question``; with one question it is used. ``regularization`` is choix's ``alpha``, used only
    when a condition never wins (no finite maximum-likelihood strength) and then noted.
    """
    if ties not in TIES:
        raise ValueError(f"ties must be one of {', '.join(TIES)} (got {ties!r})")
    df = load_preference(table)
    test = df[df["kind"] == "test"].reset_index(drop=True)
    questions = sorted(test["question"].unique().tolist())
    if question is not None:
        if question not in questions:
            raise ParadigmAnalysisError(f"no test trial asks {question!r}; the table asks {questions}")
        test = test[test["question"] == question].reset_index(drop=True)
        questions = [question]
    elif len(questions) > 1:
        raise ParadigmAnalysisError(f"the table asks {len(questions)} questions {questions}: analyse one at a "
                                    "time (question=...; `--question` on the command line)")
    if test.empty:
        raise ParadigmAnalysisError("the pairwise_preference table has no test trial")
    notes: list[str] = []
    if test["scale"].nunique() > 1:
        notes.append("the trials mix the 2afc and 5level scales: wins, ties and strengths pool them, "
                     "mean_score averages -1/+1 answers with -2..+2 ones")
    conds = sorted(set(test["left_condition"]) | set(test["right_condition"]))
    C = win_matrix(test, conds, ties)
    theta, reg = fit_bradley_terry(C.sum(0), regularization)
    if reg:
        notes.append(f"a condition never won (or the comparisons are not connected): Bradley-Terry regularised "
                     f"(alpha {regularization:g})")
    order = list(np.argsort(-theta, kind="stable"))
    ranked = [conds[i] for i in order]
    n_p = C.shape[0]
    boot = np.full((bootstrap, len(conds)), np.nan)
    n_reg = 0
    if bootstrap > 0:
        W = bootstrap_weights(n_p, bootstrap, seed)
        for b in range(bootstrap):
            t, r = fit_bradley_terry(np.tensordot(W[b], C, axes=1), regularization)
            boot[b] = t
            n_reg += r
        if n_reg:
            notes.append(f"{n_reg} of {bootstrap} bootstrap fits regularised")
    lo, hi = percentile_interval(boot, level)
    strengths = pd.DataFrame({
        "condition": ranked, "log_strength": theta[order], "boot_low": lo[order], "boot_high": hi[order],
        "elo": 1500 + ELO_PER_LOGIT * theta[order], "elo_low": 1500 + ELO_PER_LOGIT * lo[order],
        "elo_high": 1500 + ELO_PER_LOGIT * hi[order],
    })
    pairs = _pairs_table(test, ranked, bootstrap, seed, level)
    matrix = _matrix(test, ranked)
    scales = ", ".join(f"{k} {v}" for k, v in test["scale"].value_counts().sort_index().items())
    settings = {"paradigm": "pairwise_preference", "participants": n_p, "trials": len(test), "scales": scales,
                "questions": questions, "ties": ties, "bootstrap": bootstrap, "seed": seed, "level": level,
                "regularization": regularization, "conditions": ranked}
    return PreferenceResult(pairs, matrix, strengths, settings, tuple(notes))


def _a_scores(test: pd.DataFrame, a: str) -> np.ndarray:
    """Signed scores for condition ``a``: positive when a was preferred (the table's sign is left = negative)."""
    choice = test["choice"].to_numpy()
    return np.where(test["left_condition"].to_numpy() == a, -choice, choice)


def _pairs_table(test: pd.DataFrame, ranked: list[str], rounds: int, seed: int, level: float) -> pd.DataFrame:
    position = {c: i for i, c in enumerate(ranked)}
    first = np.where(test["left_condition"].map(position) < test["right_condition"].map(position),
                     test["left_condition"], test["right_condition"])
    second = np.where(first == test["left_condition"], test["right_condition"], test["left_condition"])
    t = test.assign(condition_a=first, condition_b=second)
    pid_all, people = pd.factorize(t["participant_id"])
    W = bootstrap_weights(len(people), rounds, seed) if rounds > 0 else np.zeros((0, len(people)))
    rows = []
    for (a, b), g in t.groupby(["condition_a", "condition_b"], sort=False):
        s = _a_scores(g, str(a))
        wins, losses, ties_n = int((s > 0).sum()), int((s < 0).sum()), int((s == 0).sum())
        n = len(s)
        points = (s > 0) + 0.5 * (s == 0)
        pid = pid_all[g.index.to_numpy()]
        P = np.bincount(pid, weights=points, minlength=len(people))
        N = np.bincount(pid, minlength=len(people)).astype(float)
        with np.errstate(invalid="ignore", divide="ignore"):
            boot = (W @ P) / (W @ N)
        lo, hi = percentile_interval(boot[:, None], level)
        rows.append({
            "condition_a": a, "condition_b": b, "n": n, "a_wins": wins, "ties": ties_n, "b_wins": losses,
            "a_clear": int((s == 2).sum()), "a_slight": int((s == 1).sum()), "b_slight": int((s == -1).sum()),
            "b_clear": int((s == -2).sum()), "rate_ties_split": float(points.sum() / n),
            "boot_low": float(lo[0]), "boot_high": float(hi[0]),
            "rate_ties_excluded": wins / (wins + losses) if wins + losses else np.nan,
            "mean_score": float(s.mean()),
            "p_value": float(binomtest(wins, wins + losses, 0.5).pvalue) if wins + losses else 1.0,
        })
    out = pd.DataFrame(rows)
    out["p_adjusted"] = holm(out["p_value"].to_numpy())
    key = out["condition_a"].map(position) * len(ranked) + out["condition_b"].map(position)
    return out.iloc[np.argsort(key.to_numpy(), kind="stable")].reset_index(drop=True)


def _matrix(test: pd.DataFrame, ranked: list[str]) -> pd.DataFrame:
    m = pd.DataFrame(np.nan, index=pd.Index(ranked), columns=pd.Index(ranked))
    for a in ranked:
        for b in ranked:
            if a == b:
                continue
            g = test[((test["left_condition"] == a) & (test["right_condition"] == b))
                     | ((test["left_condition"] == b) & (test["right_condition"] == a))]
            if len(g):
                s = _a_scores(g, a)
                m.loc[a, b] = float(((s > 0) + 0.5 * (s == 0)).mean())
    return m


__all__ = ["PreferenceResult", "analyze_preference", "fit_bradley_terry", "win_matrix", "ELO_PER_LOGIT"]
