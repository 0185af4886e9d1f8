"""Confusions between dimensions: which dimension people answered when another one changed.

Rows are the true dimension of test trials (plus a ``none`` row for catch trials, where nothing
changed, when there are any); columns the answered dimension with ``none`` = "no difference".
The chi-square test of independence and Cramér's V use the test-trial rows only, with empty
rows/columns dropped (an all-zero column has no expected count).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy.stats import chi2_contingency
from scipy.stats.contingency import association

from common.vocabulary import DIMENSIONS

from .load import ensure_loaded
from .scoring import NONE_LABEL

LABELS: tuple[str, ...] = (*DIMENSIONS, NONE_LABEL)


@dataclass(frozen=True)
class ConfusionResult:
    """Counts, row proportions, the independence test and the most frequent confusions."""

    counts: pd.DataFrame
    proportions: pd.DataFrame
    chi2: float
    dof: int
    p_value: float
    cramers_v: float
    top: pd.DataFrame

    def long(self) -> pd.DataFrame:
        """Tidy form for confusion.csv: true, answered, count, row_proportion."""
        c = self.counts.stack().rename("count")
        p = self.proportions.stack().rename("row_proportion")
        out = pd.concat([c, p], axis=1).reset_index()
        out.columns = ["true_dimension", "answered_dimension", "count", "row_proportion"]
        return out


def confusion_counts(df: pd.DataFrame) -> pd.DataFrame:
    """True x answered dimension counts (test trials, plus a ``none`` row for catch trials)."""
    df = ensure_loaded(df)
    sub = df[((df["kind"] == "test") & (df["true_dimension"] != "")) | (df["kind"] == "catch")]
    true = sub["true_dimension"].where(sub["true_dimension"] != "", NONE_LABEL)
    answered = sub["response_dimension"].where(sub["response_dimension"] != "", NONE_LABEL)
    tab = pd.crosstab(true, answered)
    rows = [r for r in LABELS if r in tab.index]
    out = tab.reindex(index=rows, columns=list(LABELS), fill_value=0).astype(np.int64)
    out.index.name, out.columns.name = "true_dimension", "answered_dimension"
    return out


def confusion_analysis(df: pd.DataFrame, top_n: int = 5) -> ConfusionResult:
    """Counts, proportions, chi-square independence test, Cramér's V and the top confusions."""
    counts = confusion_counts(df)
    totals = counts.sum(axis=1)
    props = counts.div(totals.where(totals > 0), axis=0).fillna(0.0)
    test = counts.drop(index=NONE_LABEL, errors="ignore")
    m = test.to_numpy()
    m = m[m.sum(axis=1) > 0][:, m.sum(axis=0) > 0]
    if m.shape[0] >= 2 and m.shape[1] >= 2:
        res = chi2_contingency(m, correction=False)
        chi2, p, dof = float(res.statistic), float(res.pvalue), int(res.dof)
        v = float(association(m, method="cramer", correction=False))
    else:
        chi2 = p = v = float("nan")
        dof = 0
    off = []
    for t in test.index:
        for a in test.columns:
            if a != t and test.loc[t, a] > 0:
                off.append({"true_dimension": t, "answered_dimension": a, "count": int(test.loc[t, a]),
                            "row_proportion": float(props.loc[t, a])})
    top = pd.DataFrame(off, columns=["true_dimension", "answered_dimension", "count", "row_proportion"])
    top = top.sort_values(["count", "row_proportion"], ascending=False, kind="stable").head(top_n).reset_index(drop=True)
    return ConfusionResult(counts=counts, proportions=props, chi2=chi2, dof=dof, p_value=p, cramers_v=v, top=top)
