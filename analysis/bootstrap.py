"""Participant-cluster bootstrap intervals for the headline recognition rates.

Trials of one participant are not independent (some people are better than others), so the
exact binomial interval is too narrow when the participant effect is large. Resampling whole
participants keeps that dependence. Vectorised: a resample is a vector of participant weights
(multinomial counts), so all rounds are two matrix products of (rounds x participants) weights by
(participants x dimensions) success and trial counts.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from common.vocabulary import DIMENSIONS

from .load import ensure_loaded
from .scoring import outcome

BOOTSTRAP_COLUMNS = ("dimension", "criterion", "rate", "boot_low", "boot_high", "boot_se", "rounds")


def cluster_bootstrap(
    df: pd.DataFrame,
    rounds: int = 2000,
    seed: int = 0,
    criterion: str = "strict",
    level: float = 0.95,
) -> pd.DataFrame:
    """Percentile intervals of each dimension's rate (and ``all``) over participant resamples.

    A resample in which a dimension has no trials (possible only with very few participants)
    is left out of that dimension's interval.
    """
    if rounds < 1:
        raise ValueError(f"bootstrap rounds must be at least 1 (got {rounds})")
    df = ensure_loaded(df)
    test = df[(df["kind"] == "test") & (df["true_dimension"] != "")]
    rows, ok = outcome(test, criterion)
    dims = [d for d in DIMENSIONS if (rows["true_dimension"] == d).any()]
    if not dims:
        return pd.DataFrame(columns=list(BOOTSTRAP_COLUMNS))
    pid, participants = pd.factorize(rows["participant_id"])
    dcode = pd.Categorical(rows["true_dimension"], categories=dims).codes
    n_p, n_d = len(participants), len(dims)
    K = np.zeros((n_p, n_d + 1))
    N = np.zeros((n_p, n_d + 1))
    np.add.at(K, (pid, dcode), ok.to_numpy())
    np.add.at(N, (pid, dcode), 1.0)
    K[:, -1], N[:, -1] = K[:, :-1].sum(1), N[:, :-1].sum(1)
    rng = np.random.default_rng(seed)
    W = rng.multinomial(n_p, np.full(n_p, 1.0 / n_p), size=rounds).astype(float)
    with np.errstate(invalid="ignore", divide="ignore"):
        rates = (W @ K) / (W @ N)
    a = (1 - level) / 2
    lo = np.nanquantile(rates, a, axis=0)
    hi = np.nanquantile(rates, 1 - a, axis=0)
    se = np.nanstd(rates, axis=0, ddof=1) if rounds > 1 else np.full(n_d + 1, np.nan)
    point = K.sum(0) / N.sum(0)
    return pd.DataFrame({
        "dimension": [*dims, "all"], "criterion": criterion, "rate": point, "boot_low": lo,
        "boot_high": hi, "boot_se": se, "rounds": rounds,
    }, columns=list(BOOTSTRAP_COLUMNS))
