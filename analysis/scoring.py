"""Scoring criteria and chance levels, in one place so every table scores the same way.

A forced-choice answer is an option "dimension + direction" (``n_options(no_difference=False)``,
12 for six dimensions) or, where the study offers it, "no difference" (``n_options()``, 13). Guessing uniformly over the options gives the chance levels used
throughout the package:

* ``strict`` (dimension and direction right): ``1 / n_options``;
* ``dimension`` (dimension right, either direction): ``2 / n_options``, two options per dimension;
* ``direction`` (direction right among the trials whose dimension was right): ``1 / 2``.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

CRITERIA: tuple[str, ...] = ("strict", "dimension", "direction")
NONE_LABEL = "none"
"""Label of the "no difference" answer in confusion tables and answer labels."""


def check_criterion(criterion: str) -> str:
    """Return ``criterion`` or raise ``ValueError`` naming the allowed values."""
    if criterion not in CRITERIA:
        raise ValueError(f"unknown criterion {criterion!r}; allowed: {', '.join(CRITERIA)}")
    return criterion


def derive_correct(df: pd.DataFrame) -> tuple[np.ndarray, np.ndarray]:
    """(correct, correct_dimension) as 0/1 arrays recomputed from the answer and the truth.

    Test and practice trials are scored against ``true_dimension``/``true_direction`` (the
    direction as shown, so a swapped pair needs no further flip); catch trials against "no
    difference"; attention trials against ``expected_dimension``/``expected_direction``. An empty
    dimension means "no difference" and then the direction is ignored.
    """
    kind = df["kind"].to_numpy()
    is_instructed = kind == "attention"
    is_catch = kind == "catch"
    want_dim = np.where(is_instructed, df["expected_dimension"].to_numpy(), df["true_dimension"].to_numpy())
    want_dim = np.where(is_catch, "", want_dim)
    want_dir = np.where(
        is_instructed,
        df["expected_direction"].fillna(0).to_numpy(dtype=np.int64),
        df["true_direction"].fillna(0).to_numpy(dtype=np.int64),
    )
    got_dim = df["response_dimension"].to_numpy()
    got_dir = df["response_direction"].fillna(0).to_numpy(dtype=np.int64)
    dim_ok = got_dim == want_dim
    dir_ok = (want_dim == "") | (got_dir == want_dir)
    return (dim_ok & dir_ok).astype(np.int64), dim_ok.astype(np.int64)


def outcome(df: pd.DataFrame, criterion: str) -> tuple[pd.DataFrame, pd.Series]:
    """Rows a criterion applies to and their 0/1 success.

    ``direction`` keeps only the trials whose dimension was answered right, so it measures whether
    the direction of a recognised change is perceived.
    """
    check_criterion(criterion)
    if criterion == "strict":
        return df, df["correct"].astype(np.int64)
    if criterion == "dimension":
        return df, df["correct_dimension"].astype(np.int64)
    sub = df[df["correct_dimension"] == 1]
    return sub, sub["correct"].astype(np.int64)


def chance_per_trial(df: pd.DataFrame, criterion: str, chance: float | None = None) -> np.ndarray:
    """Chance probability of success of each row under ``criterion``.

    ``chance`` overrides the strict chance; the dimension-only chance is then ``2 * chance``
    (two directions per dimension) and the direction chance stays 1/2.
    """
    check_criterion(criterion)
    n = len(df)
    if criterion == "direction":
        return np.full(n, 0.5)
    strict = (
        np.full(n, float(chance))
        if chance is not None
        else 1.0 / df["n_options"].to_numpy(dtype=float)
    )
    return strict if criterion == "strict" else np.minimum(2.0 * strict, 1.0)


def answer_labels(dimension: pd.Series, direction: pd.Series) -> pd.Series:
    """Answer as one label, e.g. ``spc+1``, ``tmp-1`` or ``none`` (no difference)."""
    sign = direction.fillna(0).astype(np.int64).map({1: "+1", -1: "-1", 0: ""})
    lab = dimension.astype(str) + sign.astype(str)
    return lab.where(dimension != "", NONE_LABEL)
