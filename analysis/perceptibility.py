"""Recognition against perceptibility: is a pair recognised less when less of it can be seen?

The stimulus build measures, per pair, how much of the difference between its clips a viewer
could see (`changed_fraction` of the figure's pixels, on-screen wrist-speed difference, hand size
change; docs/design-format.md "[perceptibility]"); `gesturelab stimuli pairs DIR` writes them as a
table. Joined with the export's test trials by ``pair_id`` they answer a reviewer's question: a
dimension recognised at chance is either not perceived or perceived and misattributed, and only
its perceptibility tells which. Spearman's rank correlation, because the figures are skewed and
the relation need not be linear.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.stats import spearmanr

from common.vocabulary import PERCEPTIBILITY_FIGURES

FIGURES = PERCEPTIBILITY_FIGURES
PAIR_COLUMNS = ("pair_id", "dimension", *FIGURES)


class PairTableError(ValueError):
    """A pairs table that cannot be joined: a missing column, a bad number, a repeated pair."""


def load_pairs(source: str | Path | pd.DataFrame) -> pd.DataFrame:
    """The pairs table (`gesturelab stimuli pairs`), checked: the columns the join needs,
    numeric figures (empty where a pair was not measured), one row per pair."""
    name = "pairs table" if isinstance(source, pd.DataFrame) else str(source)
    try:
        df = source.copy() if isinstance(source, pd.DataFrame) else pd.read_csv(source, dtype={"pair_id": str})
    except (OSError, pd.errors.ParserError, UnicodeDecodeError) as exc:
        raise PairTableError(f"{name}: cannot read: {exc}") from None
    missing = [c for c in PAIR_COLUMNS if c not in df.columns]
    if missing:
        raise PairTableError(f"{name}: missing column(s) {', '.join(missing)}")
    for c in FIGURES:
        values = pd.to_numeric(df[c], errors="coerce")
        bad = df[c].notna() & values.isna()
        if bad.any():
            row = int(np.flatnonzero(bad.to_numpy())[0]) + 2  # header is line 1
            raise PairTableError(f"{name}: line {row}: {c} = {df[c][bad].iloc[0]!r} is not a number")
        df[c] = values
    dup = df["pair_id"].duplicated()
    if dup.any():
        raise PairTableError(f"{name}: pair {df['pair_id'][dup].iloc[0]!r} is listed twice")
    return df


@dataclass(frozen=True)
class PerceptibilityResult:
    """Per pair: trials, strict and dimension-only recognition and the figures; correlations."""

    pairs: pd.DataFrame          # pair_id, dimension, n, strict_rate, dimension_rate, figures
    correlations: pd.DataFrame   # figure, scope (all or a dimension code), n_pairs, rho, p_value
    unmatched: tuple[str, ...]   # test pairs of the export that the pairs table lacks

    def summary(self) -> str:
        lines = [f"Recognition vs perceptibility over {len(self.pairs)} pairs"]
        for _, r in self.correlations[self.correlations["scope"] == "all"].iterrows():
            lines.append(f"  {r['figure']:18s} rho = {r['rho']:+.3f} (p = {r['p_value']:.3g}, "
                         f"{int(r['n_pairs'])} pairs)")
        if self.unmatched:
            lines.append(f"  {len(self.unmatched)} test pairs not in the pairs table")
        return "\n".join(lines)


def recognition_vs_perceptibility(data: pd.DataFrame, pairs: pd.DataFrame) -> PerceptibilityResult:
    """Join the kept test trials (``data``: the analysis's kept rows) with the pairs table."""
    tests = data[(data["kind"] == "test") & (data["true_dimension"] != "")]
    per_pair = tests.groupby("pair_id").agg(n=("correct", "size"), strict_rate=("correct", "mean"),
                                            dimension_rate=("correct_dimension", "mean")).reset_index()
    joined = per_pair.merge(pairs[list(PAIR_COLUMNS)], on="pair_id", how="inner")
    unmatched = tuple(sorted(set(per_pair["pair_id"]) - set(pairs["pair_id"])))
    rows = []
    scopes = [("all", joined)] + [(d, g) for d, g in joined.groupby("dimension")]
    for figure in FIGURES:
        for scope, g in scopes:
            g = g.dropna(subset=[figure])
            if len(g) >= 3 and g[figure].nunique() > 1 and g["strict_rate"].nunique() > 1:
                rho, p = spearmanr(g[figure], g["strict_rate"])
                rows.append({"figure": figure, "scope": scope, "n_pairs": len(g),
                             "rho": float(rho), "p_value": float(p)})
            else:  # too few pairs, or no variation: a correlation means nothing
                rows.append({"figure": figure, "scope": scope, "n_pairs": len(g),
                             "rho": np.nan, "p_value": np.nan})
    return PerceptibilityResult(joined.sort_values(["dimension", "pair_id"]).reset_index(drop=True),
                                pd.DataFrame(rows), unmatched)
