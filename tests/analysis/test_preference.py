"""pairwise_preference analysis: Bradley-Terry against an independent fit, conventions, recovery, null rate."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from scipy.optimize import minimize
from scipy.special import log_expit
from scipy.stats import binomtest

from analysis.paradigm_stats import ParadigmAnalysisError
from analysis.preference import ELO_PER_LOGIT, analyze_preference
from analysis.simulate_paradigms import simulate_preference

# (participant, left, right, choice) on the 5-level scale; negative = the left clip preferred
SMALL = [
    ("p1", "A", "B", -2), ("p1", "B", "A", 1), ("p1", "A", "C", 0), ("p1", "C", "B", -1),
    ("p2", "B", "A", -1), ("p2", "A", "C", -2), ("p2", "C", "A", 0), ("p2", "B", "C", 2),
    ("p3", "A", "B", 0), ("p3", "C", "B", 1), ("p3", "A", "C", 1), ("p3", "B", "A", 2),
    ("p4", "C", "A", -1), ("p4", "A", "B", -1), ("p4", "B", "C", -2), ("p4", "C", "B", 0),
]


def small_table(rows=SMALL) -> pd.DataFrame:
    out = []
    for t, (p, left, right, choice) in enumerate(rows):
        out.append({"participant_id": p, "block": "b", "paradigm": "pairwise_preference", "trial_index": t,
                    "trial_set_id": f"s{t}", "base": "beat_a", "kind": "test", "rt_ms": 1000, "question": "natural?",
                    "left_condition": left, "right_condition": right, "left_clip_id": f"{left}-x",
                    "right_clip_id": f"{right}-x", "scale": "5level", "choice": choice, "reasons": ""})
    return pd.DataFrame(out)


def independent_bt(rows, ties: str) -> dict[str, float]:
    """Maximum likelihood by scipy.optimize, straight from the answers: a tie is half a win each way."""
    conds = sorted({r[1] for r in rows} | {r[2] for r in rows})
    ix = {c: i for i, c in enumerate(conds)}

    def nll(theta: np.ndarray) -> float:
        total = 0.0
        for _, left, right, choice in rows:
            d = theta[ix[left]] - theta[ix[right]]  # left's advantage
            if choice < 0:
                total += log_expit(d)
            elif choice > 0:
                total += log_expit(-d)
            elif ties == "half":
                total += 0.5 * log_expit(d) + 0.5 * log_expit(-d)
        return -total + 1e-9 * float(np.sum(theta) ** 2)  # pins the free location at mean 0

    fit = minimize(nll, np.zeros(len(conds)), method="BFGS", options={"gtol": 1e-10})
    theta = fit.x - fit.x.mean()
    return dict(zip(conds, theta, strict=True))


@pytest.mark.parametrize("ties", ["half", "drop"])
def test_bradley_terry_is_the_independent_maximum_likelihood_fit(ties):
    res = analyze_preference(small_table(), ties=ties, bootstrap=0)
    got = res.strengths.set_index("condition")["log_strength"]
    expected = independent_bt(SMALL, ties)
    for c, v in expected.items():
        assert got[c] == pytest.approx(v, abs=1e-5), (ties, got, expected)
    assert res.strengths["log_strength"].is_monotonic_decreasing
    elo = res.strengths.set_index("condition")["elo"]
    assert elo["A"] - elo["B"] == pytest.approx(ELO_PER_LOGIT * (got["A"] - got["B"]))


def test_direction_convention_negative_means_left():
    rows = [("p1", "X", "Y", -1)] * 6 + [("p1", "Y", "X", 1)] * 6 + [("p1", "Y", "X", -1)] * 2
    res = analyze_preference(small_table(rows), bootstrap=0)
    s = res.strengths.set_index("condition")["log_strength"]
    assert s["X"] > s["Y"]
    assert s["X"] - s["Y"] == pytest.approx(np.log(12 / 2))  # two conditions: the log odds of the wins
    pair = res.pairs.iloc[0]
    assert (pair["condition_a"], pair["a_wins"], pair["b_wins"]) == ("X", 12, 2)


def test_counts_rates_and_the_sign_test():
    res = analyze_preference(small_table(), bootstrap=0)
    p = res.pairs.set_index(["condition_a", "condition_b"])
    ab = p.loc[("A", "B")]  # A is the stronger of the two by Bradley-Terry, so it comes first
    # A vs B answers, from A's side: -2 -> A clear; +1 (B left) -> A slight; -1 (B left) -> B slight;
    # 0 tie; +2 (B left) -> A clear; -1 (A left) -> A slight
    assert (ab["a_wins"], ab["ties"], ab["b_wins"]) == (4, 1, 1)
    assert (ab["a_clear"], ab["a_slight"], ab["b_slight"], ab["b_clear"]) == (2, 2, 1, 0)
    assert ab["rate_ties_split"] == pytest.approx(4.5 / 6)
    assert ab["rate_ties_excluded"] == pytest.approx(4 / 5)
    assert ab["mean_score"] == pytest.approx((2 + 1 - 1 + 0 + 2 + 1) / 6)
    assert ab["p_value"] == pytest.approx(binomtest(4, 5, 0.5).pvalue)
    m = res.matrix
    for a in m.index:
        for b in m.columns:
            if a != b:
                assert m.loc[a, b] + m.loc[b, a] == pytest.approx(1.0)
    assert m.loc["A", "B"] == pytest.approx(ab["rate_ties_split"])


def test_bradley_terry_recovers_the_strengths():
    df = simulate_preference({"A": 0.9, "B": 0.3, "C": 0.0, "D": -0.7}, n_participants=80, trials_per_pair=3, seed=5)
    res = analyze_preference(df, bootstrap=100, seed=2)
    truth = pd.Series(df.attrs["simulation"]["strengths"])
    truth -= truth.mean()
    s = res.strengths.set_index("condition")
    assert s.index.tolist() == ["A", "B", "C", "D"]
    assert np.abs(s["log_strength"] - truth[s.index]).max() < 0.2
    assert ((s["boot_low"] < s["log_strength"]) & (s["log_strength"] < s["boot_high"])).all()
    assert res.pairs.set_index(["condition_a", "condition_b"]).loc[("A", "D"), "p_adjusted"] < 0.001


def test_null_preferences_reject_at_about_the_nominal_rate():
    """Equal strengths on the 5-level scale: the sign tests reject about 5 % (exact, so a little less)."""
    p, holm_any = [], []
    for seed in range(40):
        df = simulate_preference({"A": 0.0, "B": 0.0, "C": 0.0}, n_participants=10, trials_per_pair=2,
                                 scale="5level", seed=200 + seed)
        res = analyze_preference(df, bootstrap=0)
        p += res.pairs["p_value"].tolist()
        holm_any.append(bool((res.pairs["p_adjusted"] < 0.05).any()))
    assert np.mean(np.asarray(p) < 0.05) <= 0.1, np.mean(np.asarray(p) < 0.05)
    assert np.mean(holm_any) <= 0.15


def test_one_question_at_a_time():
    two = pd.concat([small_table(), small_table().assign(question="appropriate?", trial_index=lambda d: d.trial_index + 100)],
                    ignore_index=True)
    with pytest.raises(ParadigmAnalysisError, match="2 questions"):
        analyze_preference(two, bootstrap=0)
    assert analyze_preference(two, question="appropriate?", bootstrap=0).settings["trials"] == len(SMALL)
    with pytest.raises(ValueError, match="ties must be one of"):
        analyze_preference(two, ties="third")
