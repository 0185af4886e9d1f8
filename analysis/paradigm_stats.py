"""Statistics shared by the ranking, preference and rating analyses.

Participant-bootstrap helpers work as in :mod:`analysis.bootstrap`: a resample is a vector of
multinomial participant weights, so a weighted mean (or median) over all rounds is a few array
operations instead of a loop. Trials of one participant are not independent; resampling whole
participants keeps that dependence in the intervals.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components
from scipy.stats import binomtest

from .recognition import holm

__all__ = ["ParadigmAnalysisError", "holm", "exact_above_chance", "bootstrap_weights", "weighted_group_means",
           "weighted_group_medians", "percentile_interval", "strongly_connected", "format_table", "p_format", "WritableResult"]


class ParadigmAnalysisError(ValueError):
    """A valid table that holds nothing to analyse (no test trial, a single condition ...)."""


def exact_above_chance(k: int, chances: Sequence[float] | np.ndarray) -> float:
    """One-sided exact p-value of ``k`` or more successes in trials with success probabilities ``chances``.

    Equal chances: the binomial test (``scipy.stats.binomtest``). Unequal ones (clip counts K that
    vary between trials): the Poisson-binomial distribution, by convolution, which is the exact
    null distribution of the number of hits when every trial is guessed.
    """
    p = np.asarray(chances, dtype=float)
    n = len(p)
    if n == 0:
        return float("nan")
    if np.allclose(p, p[0]):
        return float(binomtest(int(k), n, float(p[0]), alternative="greater").pvalue)
    pmf = np.zeros(n + 1)
    pmf[0] = 1.0
    for q in p:
        pmf[1:] = pmf[1:] * (1 - q) + pmf[:-1] * q
        pmf[0] *= 1 - q
    return float(min(1.0, pmf[int(k):].sum()))


def bootstrap_weights(n_participants: int, rounds: int, seed: int) -> np.ndarray:
    """(rounds x participants) multinomial counts: how often each participant is drawn per resample."""
    rng = np.random.default_rng(seed)
    return rng.multinomial(n_participants, np.full(n_participants, 1.0 / n_participants), size=rounds).astype(float)


def weighted_group_means(W: np.ndarray, pid: np.ndarray, group: np.ndarray, values: np.ndarray,
                         n_groups: int) -> np.ndarray:
    """(rounds x groups) means of ``values`` per group, each row's observations weighted by its participant's draw."""
    n_p = W.shape[1]
    S = np.zeros((n_p, n_groups))
    N = np.zeros((n_p, n_groups))
    np.add.at(S, (pid, group), values)
    np.add.at(N, (pid, group), 1.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        return (W @ S) / (W @ N)


def weighted_group_medians(W: np.ndarray, pid: np.ndarray, group: np.ndarray, values: np.ndarray,
                           n_groups: int) -> np.ndarray:
    """(rounds x groups) medians per group of the resampled observations (lower median at exact halves)."""
    out = np.full((W.shape[0], n_groups), np.nan)
    for g in range(n_groups):
        sel = group == g
        order = np.argsort(values[sel], kind="stable")
        v = values[sel][order]
        w = W[:, pid[sel][order]]
        cum = np.cumsum(w, axis=1)
        total = cum[:, -1:]
        ok = total[:, 0] > 0
        idx = np.argmax(cum >= total / 2.0, axis=1)
        out[ok, g] = v[idx[ok]]
    return out


def percentile_interval(samples: np.ndarray, level: float = 0.95) -> tuple[np.ndarray, np.ndarray]:
    """Percentile interval over axis 0, ignoring NaN rounds (a resample without the group)."""
    a = (1 - level) / 2
    with np.errstate(invalid="ignore"):
        if samples.shape[0] == 0:
            nan = np.full(samples.shape[1:], np.nan)
            return nan, nan
        return np.nanquantile(samples, a, axis=0), np.nanquantile(samples, 1 - a, axis=0)


def strongly_connected(n_items: int, winner_loser: Sequence[tuple[int, int]]) -> bool:
    """Whether every item beats, directly or through others, every other item.

    That is the condition for finite Bradley-Terry / Plackett-Luce maximum-likelihood strengths
    (Zermelo/Ford): an item that never wins (or a group that never beats the rest) has strength
    minus infinity, and then a small regularisation is needed.
    """
    if n_items <= 1:
        return True
    if not winner_loser:
        return False
    w = np.array([a for a, _ in winner_loser])
    lose = np.array([b for _, b in winner_loser])
    graph = csr_matrix((np.ones(len(w)), (lose, w)), shape=(n_items, n_items))
    n_comp, _ = connected_components(graph, directed=True, connection="strong")
    return bool(n_comp == 1)


def format_table(df: pd.DataFrame, digits: int = 3) -> str:
    """A table as fixed-width text for ``summary()``: floats rounded, missing values as '-'."""
    if df.empty:
        return "  (no rows)"
    shown = df.astype(object).copy()
    for col in df.columns:
        if str(col).startswith("p_") and pd.api.types.is_numeric_dtype(df[col]):
            shown[col] = [p_format(v) for v in df[col].to_numpy(dtype=float)]
        elif pd.api.types.is_float_dtype(df[col]):
            shown[col] = [f"{v:.{digits}f}" if np.isfinite(v) else "-" for v in df[col].to_numpy(dtype=float)]
    shown = shown.where(df.notna(), "-")
    text = shown.to_string(index=False)
    return "\n".join("  " + line for line in text.splitlines())


def p_format(p: float) -> str:
    """A p-value as reports print it: '<0.001' below one in a thousand."""
    if not np.isfinite(p):
        return "-"
    return "<0.001" if p < 0.001 else f"{p:.3f}"


class WritableResult:
    """Writing and JSON for the paradigm results (dataclasses with ``tables()``, ``settings``, ``notes``)."""

    settings: Mapping[str, Any]
    notes: tuple[str, ...]

    def tables(self) -> dict[str, pd.DataFrame]:  # pragma: no cover - every result defines it
        raise NotImplementedError

    def summary(self) -> str:  # pragma: no cover - every result defines it
        raise NotImplementedError

    def to_json(self) -> dict[str, Any]:
        """Settings, notes and every table as a list of records (NaN as null)."""
        return {"settings": dict(self.settings), "notes": list(self.notes),
                "tables": {name: json.loads(t.to_json(orient="records")) for name, t in self.tables().items()}}

    def write(self, folder: str | Path) -> list[Path]:
        """``summary.txt``, one CSV per table and ``results.json`` into ``folder`` (created)."""
        out = Path(folder)
        out.mkdir(parents=True, exist_ok=True)
        paths = [out / "summary.txt"]
        paths[0].write_text(self.summary() + "\n", encoding="utf-8")
        for name, t in self.tables().items():
            paths.append(out / f"{name}.csv")
            t.to_csv(paths[-1], index=False)
        paths.append(out / "results.json")
        paths[-1].write_text(json.dumps(self.to_json(), indent=2) + "\n", encoding="utf-8")
        return paths
