"""Response strategies that need no perception, scored on real trial lists: a confound audit.

A participant who cannot see a difference may still answer by a rule: always "B is more", the
left clip, the same key, the longer clip, "the clip I keep seeing is the normal one". If the
correct answers of a trial list depend on what such a rule looks at, the rule beats chance and
recognition rates are confounded with it. This module simulates each rule on the trial lists
themselves (the export's test trials, or a planned design) and compares its score with the score
the same rule gets when its answers carry no information (docs/analysis.md, "Strategy audit"):

* direction rules (``b_more``, ``left_more``, ...) are given the true dimension, so their strict
  and direction scores isolate the direction: chance 1/2;
* fixed keys (``same_key spc+1``) are scored on the dimension (chance 1/D, D dimensions in the
  lists), the direction among that dimension's trials (1/2) and strictly (1/(2D));
* ``no_difference`` scores 0 on test trials by construction and is listed for completeness.

A rule fails when its score pooled over all lists exceeds chance by more than ``margin``, or when
any one participant's list lets it exceed chance by more than ``max(margin, 1/n)`` (n trials
scored: one trial above half is the granularity of a balanced list). Pure pandas/numpy on the
export's columns, like the rest of the package.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from scipy.stats import binomtest

from common.vocabulary import DIMENSIONS

from .recognition import holm

DEFAULT_MARGIN = 0.05
"""Allowed excess over chance (rates), pooled and per list; see the module doc."""

_NEEDED = ("participant_id", "kind", "true_dimension", "true_direction", "left_role")


@dataclass(frozen=True)
class Strategy:
    """A rule that answers without perceiving: its dimension (None = the true one, "" = no
    difference) and a direction rule over the trials' columns."""

    name: str
    description: str
    dimension: str | None
    direction: Callable[[pd.DataFrame], np.ndarray]
    needs: tuple[str, ...] = ()


def _const(v: int) -> Callable[[pd.DataFrame], np.ndarray]:
    return lambda df: np.full(len(df), v, dtype=np.int64)


def _b_left(df: pd.DataFrame) -> np.ndarray:
    return np.where(df["left_role"].astype(str).to_numpy() == "B", 1, -1)


def _longer(df: pd.DataFrame) -> np.ndarray:
    d = df["duration_b_s"].to_numpy(float) - df["duration_a_s"].to_numpy(float)
    return np.where(d >= 0, 1, -1)  # equal lengths: "B is more"


def _unfamiliar_more(df: pd.DataFrame) -> np.ndarray:
    """+1 when A is the clip the participant sees most often (the "normal" one), B the other."""
    out = np.ones(len(df), dtype=np.int64)
    for _, idx in df.groupby("participant_id", sort=False).indices.items():
        sub = df.iloc[idx]
        counts = pd.concat([sub["clip_a"], sub["clip_b"]]).value_counts()
        ca = counts.reindex(sub["clip_a"]).to_numpy()
        cb = counts.reindex(sub["clip_b"]).to_numpy()
        out[idx] = np.where(ca > cb, 1, np.where(cb > ca, -1, 1))
    return out


def strategies(dimensions: Sequence[str], columns: Sequence[str]) -> list[Strategy]:
    """The rules the audit simulates; those needing absent columns are left out."""
    rules = [
        Strategy("b_more", "always \u201cB is more\u201d (the true dimension given)", None, _const(1)),
        Strategy("b_less", "always \u201cB is less\u201d (the true dimension given)", None, _const(-1)),
        Strategy("left_more", "the clip on the left is more", None, _b_left),
        Strategy("right_more", "the clip on the right is more", None, lambda df: -_b_left(df)),
        Strategy("longer_more", "the longer clip is more (equal: B)", None, _longer,
                 ("duration_a_s", "duration_b_s")),
        Strategy("shorter_more", "the shorter clip is more (equal: A)", None, lambda df: -_longer(df),
                 ("duration_a_s", "duration_b_s")),
        Strategy("unfamiliar_more", "the clip seen less often in the session is more", None,
                 _unfamiliar_more, ("clip_a", "clip_b")),
        Strategy("familiar_more", "the clip seen more often in the session is more", None,
                 lambda df: -_unfamiliar_more(df), ("clip_a", "clip_b")),
        Strategy("no_difference", "always \u201cno difference\u201d", "", _const(0)),
    ]
    for dim in dimensions:
        for sign in (1, -1):
            rules.append(Strategy(f"same_key {dim}{sign:+d}", f"always the key of {dim} {sign:+d}", dim,
                                  _const(sign)))
    have = set(columns)
    return [s for s in rules if set(s.needs) <= have]


@dataclass(frozen=True)
class StrategyAudit:
    """The audit's results: one row per (strategy, criterion) and a balance row per list."""

    table: pd.DataFrame
    balance: pd.DataFrame
    margin: float
    n_participants: int
    notes: tuple[str, ...] = field(default_factory=tuple)

    @property
    def passed(self) -> bool:
        return bool(self.table["passed"].all()) if len(self.table) else True

    @property
    def failures(self) -> pd.DataFrame:
        return self.table[~self.table["passed"]]

    @property
    def systematic(self) -> pd.DataFrame:
        """Rules beating chance pooled over all lists by more than the margin and more than
        trial-level chance explains (Holm-adjusted exact binomial p < 0.05): a confound of the
        design as a whole. Other failures beat chance on single lists (unbalanced lists, e.g.
        randomised rather than balanced). The launch audit fails on either."""
        return self.table[~self.table["pooled_ok"] & (self.table["p_holm"] < 0.05)]

    @property
    def lists_balanced(self) -> bool:
        return bool(self.balance["balanced"].all()) if len(self.balance) else True

    def summary(self, max_rows: int = 12) -> str:
        """Plain-text report: verdict, failing (or worst) strategies, the balance table."""
        lines = [f"strategy audit over {self.n_participants} trial lists (margin {self.margin:g}): "
                 + ("PASSED: no strategy beats chance" if self.passed else
                    f"FAILED: {len(self.failures)} strategy x criterion above chance "
                    f"({len(self.systematic)} pooled over all lists, the rest on single lists)")]
        t = self.table.copy()
        t["excess"] = t[["pooled", "worst"]].max(axis=1) - t["chance"]
        show = self.failures if not self.passed else t.sort_values("excess", ascending=False).head(6)
        lines.append(f"{'strategy':<22} {'criterion':<10} {'chance':>6} {'pooled':>7} {'worst list':>10}  verdict")
        for _, r in show.iterrows():
            lines.append(f"{r['strategy']:<22} {r['criterion']:<10} {r['chance']:>6.3f} {r['pooled']:>7.3f} "
                         f"{r['worst']:>10.3f}  {'ok' if r['passed'] else 'ABOVE CHANCE'}")
        b = self.balance
        if len(b):
            lines.append(f"balance per list ({'every list' if self.lists_balanced else 'NOT every list'} within "
                         "one of half; columns: test trials, shown +1, swapped, B left, left is more, "
                         "dimensions n/+1, longest same-dimension run, repeated clips):")
            cols = ["n_test", "shown_plus", "swapped", "b_left", "left_more", "dimensions", "max_run",
                    "repeats"]
            for _, r in b.head(max_rows).iterrows():
                lines.append(f"  {str(r['participant_id']):<18} " + " ".join(str(r[c]) for c in cols))
            if len(b) > max_rows:
                lines.append(f"  ... {len(b) - max_rows} more lists")
        lines.extend(f"note: {n}" for n in self.notes)
        return "\n".join(lines)


def _half_ok(k: int, n: int) -> bool:
    return abs(2 * k - n) <= 2


def balance_table(tests: pd.DataFrame) -> pd.DataFrame:
    """Per list: how its test trials fall on each side of every balance the design promises."""
    rows = []
    for pid, sub in tests.groupby("participant_id", sort=False):
        n = len(sub)
        plus = int((sub["true_direction"] == 1).sum())
        b_left = int((sub["left_role"] == "B").sum())
        left_more = int(((sub["true_direction"] == 1) == (sub["left_role"] == "B")).sum())
        swapped = int(pd.to_numeric(sub["swapped"]).astype(int).sum()) if "swapped" in sub else plus
        dims = []
        dim_ok = True
        for d in [x for x in DIMENSIONS if x in set(sub["true_dimension"])]:
            m = sub[sub["true_dimension"] == d]
            k = int((m["true_direction"] == 1).sum())
            dims.append(f"{d}:{len(m)}/{k}")
            dim_ok &= abs(2 * k - len(m)) <= 1
        seq = sub["true_dimension"].tolist()
        run = best = 1 if seq else 0
        for a, b in zip(seq, seq[1:], strict=False):
            run = run + 1 if a == b else 1
            best = max(best, run)
        repeats = 0
        if "clip_a" in sub and "clip_b" in sub:
            keys = [frozenset(x) for x in zip(sub["clip_a"], sub["clip_b"], strict=True)]
            repeats = len(keys) - len(set(keys))
        balanced = (all(_half_ok(k, n) for k in (plus, swapped, b_left, left_more)) and dim_ok
                    and repeats == 0)
        rows.append({"participant_id": pid, "n_test": n, "shown_plus": plus, "swapped": swapped, "b_left": b_left,
                     "left_more": left_more, "dimensions": " ".join(dims), "max_run": best, "repeats": repeats,
                     "balanced": balanced})
    return pd.DataFrame(rows, columns=["participant_id", "n_test", "shown_plus", "swapped", "b_left", "left_more",
                                       "dimensions", "max_run", "repeats", "balanced"])


def audit_strategies(df: pd.DataFrame, margin: float = DEFAULT_MARGIN) -> StrategyAudit:
    """Score every strategy on the test trials of `df` (export columns; see the module doc)."""
    if not 0 <= margin < 0.5:
        raise ValueError(f"margin must be in [0, 0.5), got {margin!r}")
    missing = [c for c in _NEEDED if c not in df.columns]
    if missing:
        raise ValueError(f"the trial table lacks columns {', '.join(missing)}")
    tests = df[df["kind"] == "test"].copy()
    tests = tests[tests["true_dimension"].notna() & tests["true_direction"].notna()]
    tests["true_direction"] = tests["true_direction"].astype(np.int64)
    notes = []
    for col in ("duration_a_s", "duration_b_s"):
        if col in tests:
            tests[col] = pd.to_numeric(tests[col], errors="coerce")
    for col in ("duration_a_s", "duration_b_s"):
        if col in tests and tests[col].isna().any():
            tests = tests.drop(columns=[c for c in ("duration_a_s", "duration_b_s") if c in tests])
            notes.append("clip durations missing for some trials: the duration strategies were not run")
            break
    dims = [d for d in DIMENSIONS if d in set(tests["true_dimension"])]
    rows = []
    true_dim = tests["true_dimension"].astype(str).to_numpy()
    true_dir = tests["true_direction"].to_numpy()
    pids = tests["participant_id"].astype(str).to_numpy()
    for s in strategies(dims, list(tests.columns)):
        ans_dim = true_dim if s.dimension is None else np.full(len(tests), s.dimension, dtype=object)
        ans_dir = s.direction(tests)
        dim_ok = ans_dim == true_dim
        strict = dim_ok & (ans_dir == true_dir)
        if s.dimension is None:
            criteria = {"strict": (strict, np.ones(len(tests), bool), 0.5),
                        "direction": (strict, dim_ok, 0.5)}
        elif s.dimension == "":
            criteria = {"strict": (strict, np.ones(len(tests), bool), 0.0)}
        else:
            d = max(1, len(dims))
            criteria = {"strict": (strict, np.ones(len(tests), bool), 1 / (2 * d)),
                        "dimension": (dim_ok, np.ones(len(tests), bool), 1 / d),
                        "direction": (strict, dim_ok, 0.5)}
        for crit, (success, scope, chance) in criteria.items():
            if not scope.any():
                continue
            frame = pd.DataFrame({"pid": pids[scope], "ok": success[scope].astype(float)})
            per = frame.groupby("pid", sort=False)["ok"].agg(["mean", "size"])
            allowed = chance + np.maximum(margin, 1.0 / per["size"].to_numpy())
            over = per["mean"].to_numpy() > allowed + 1e-9
            pooled = float(frame["ok"].mean())
            worst_i = int(np.argmax(per["mean"].to_numpy() - allowed))
            pooled_ok = bool(pooled <= chance + margin + 1e-9)
            k, n_all = int(frame["ok"].sum()), len(frame)
            p_pooled = float(binomtest(k, n_all, chance, alternative="greater").pvalue) if 0 < chance < 1 else 1.0
            rows.append({"strategy": s.name, "description": s.description, "criterion": crit, "chance": chance,
                         "pooled": pooled, "worst": float(per["mean"].iloc[worst_i]),
                         "worst_participant": per.index[worst_i], "lists_above": int(over.sum()),
                         "n_lists": len(per), "pooled_ok": pooled_ok, "p_pooled": p_pooled,
                         "passed": pooled_ok and not over.any()})
    table = pd.DataFrame(rows, columns=["strategy", "description", "criterion", "chance", "pooled", "worst",
                                        "worst_participant", "lists_above", "n_lists", "pooled_ok", "p_pooled",
                                        "passed"])
    # pooled excess that trial-level chance cannot explain (exact binomial, Holm over the rows):
    # what separates a confounded design from randomised lists in collected data
    table["p_holm"] = holm(table["p_pooled"].to_numpy()) if len(table) else []
    return StrategyAudit(table, balance_table(tests), margin, int(tests["participant_id"].nunique()), tuple(notes))
