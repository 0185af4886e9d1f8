"""intent_ranking analysis: Plackett-Luce recovery, the exact test, and a null study at the nominal rate."""

from __future__ import annotations

import itertools

import choix
import numpy as np
import pandas as pd
import pytest
from scipy.stats import binomtest

from analysis.paradigm_stats import exact_above_chance
from analysis.ranking import (
    analyze_ranking,
    choice_patterns,
    fit_plackett_luce,
    fit_plackett_luce_weighted,
    top1_choices,
)
from analysis.simulate_paradigms import simulate_ranking

LABELS = ("abrupt", "calm", "vigorous")


@pytest.fixture(scope="module")
def big() -> tuple[pd.DataFrame, object]:
    df = simulate_ranking(n_participants=120, trials_per_label=4, labels=LABELS, n_clips=4, best_fraction=0.25,
                          believability={"label": 5.5, "generic": 4.0, "mismatch": 3.0}, seed=3)
    return df, analyze_ranking(df, bootstrap=60, seed=1)


def test_plackett_luce_recovers_the_log_worths(big):
    df, res = big
    truth = df.attrs["simulation"]["log_worth"]
    w = res.worths
    for lab in LABELS:
        got = w[w["label"] == lab].set_index("condition")["log_worth"]
        expected = pd.Series({c: v - truth[lab]["generic"] for c, v in truth[lab].items()})
        assert got.index.tolist()[:2] == [lab, "generic"]  # the label's preset, then the generic agent
        assert np.abs(got - expected[got.index]).max() < 0.35, (lab, got, expected)
        # shares of first choice sum to one within a label, and the label's preset has the largest
        assert w.loc[w["label"] == lab, "worth"].sum() == pytest.approx(1.0)
        assert got.idxmax() == lab
    inside = (w["log_worth_low"] <= w["log_worth"]) & (w["log_worth"] <= w["log_worth_high"])
    assert inside.all()


def test_label_first_rates_and_roles(big):
    df, res = big
    first = res.first.set_index("label")
    assert (first.loc[list(LABELS), "p_adjusted"] < 0.001).all()
    assert first.loc["all", "n_trials"] == 120 * 4 * len(LABELS)
    assert first.loc["all", "chance"] == pytest.approx(0.25)
    mean_rank = res.mean_rank[res.mean_rank["label"] == "all"].set_index("role")["mean_rank"]
    assert mean_rank["label"] < mean_rank["generic"] < mean_rank["mismatch"]
    assert res.friedman.set_index("label").loc["all", "p_value"] < 0.001
    bel = res.believability[res.believability["label"] == "all"].set_index("role")
    assert bel.loc["label", "mean"] > bel.loc["generic", "mean"] > bel.loc["mismatch", "mean"]
    assert (bel["boot_low"] < bel["mean"]).all() and (bel["mean"] < bel["boot_high"]).all()
    model = res.believability_model.set_index("term")
    assert model.loc["label vs generic", "log_odds"] > 0 > model.loc["mismatch vs generic", "log_odds"]
    assert (model["p_value"] < 0.001).all() and (model["ci_low"] < model["log_odds"]).all()
    vs = res.versus
    assert set(vs["opponent_role"]) == {"generic", "mismatch"} and (vs["rate"] > 0.5).all()
    text = res.summary()
    assert "Plackett-Luce" in text and "Friedman" in text


def test_the_first_test_is_scipys_binomial_test(big):
    _, res = big
    row = res.first.set_index("label").loc["calm"]
    expected = binomtest(int(row["label_first"]), int(row["n_trials"]), 0.25, alternative="greater").pvalue
    assert row["p_value"] == pytest.approx(expected, rel=1e-12)


def test_poisson_binomial_tail_when_k_varies():
    chances = [1 / 3, 1 / 4, 1 / 4, 1 / 5, 1 / 3]
    for k in range(6):  # brute force over every outcome
        p = sum(np.prod([q if hit else 1 - q for q, hit in zip(chances, hits, strict=True)])
                for hits in itertools.product([0, 1], repeat=5) if sum(hits) >= k)
        assert exact_above_chance(k, chances) == pytest.approx(p, abs=1e-12)
    assert exact_above_chance(3, [0.25] * 10) == pytest.approx(binomtest(3, 10, 0.25, alternative="greater").pvalue)


def test_rankings_as_top1_choices_are_the_plackett_luce_likelihood():
    rankings = [(0, 1, 2, 3), (1, 0, 3, 2), (2, 0, 1, 3), (0, 2, 3, 1), (3, 1, 0, 2), (0, 1, 3, 2)]
    rows = []
    for t, order in enumerate(rankings):
        for rank, item in enumerate(order, start=1):
            rows.append({"trial": t, "condition": f"c{item}", "rank": rank, "best": rank == 1, "response": "rank"})
    table = pd.DataFrame(rows)
    index = {f"c{i}": i for i in range(4)}
    choices = [c for _, tr in table.groupby("trial") for c in top1_choices(tr, index)]
    assert len(choices) == 3 * len(rankings)
    theta, regularised = fit_plackett_luce(4, choices, 0.01)
    assert not regularised
    np.testing.assert_allclose(theta, choix.ilsr_rankings(4, rankings), atol=1e-6)


def test_a_condition_never_chosen_is_regularised_and_noted():
    df = simulate_ranking(n_participants=4, trials_per_label=1, labels=("abrupt", "calm"), n_clips=3,
                          log_worth={"abrupt": {"abrupt": 8.0, "generic": 4.0, "calm": -8.0},
                                     "calm": {"calm": 8.0, "generic": 4.0, "abrupt": -8.0}}, seed=2)
    res = analyze_ranking(df, bootstrap=5)
    assert res.worths["regularised"].all()
    assert any("regularised" in n for n in res.notes)


def test_null_rankings_reject_at_about_the_nominal_rate():
    """No condition fits better: the label-first tests (exact, so conservative) reject about 5 % of the time."""
    flat = {lab: {c: 0.0 for c in ("abrupt", "calm", "generic")} for lab in ("abrupt", "calm")}
    p = []
    for seed in range(40):
        df = simulate_ranking(n_participants=12, trials_per_label=2, labels=("abrupt", "calm"), n_clips=3,
                              log_worth=flat, seed=100 + seed)
        res = analyze_ranking(df, bootstrap=0)
        p += res.first.loc[res.first["label"] != "all", "p_value"].tolist()
    rejected = np.mean(np.asarray(p) < 0.05)
    assert rejected <= 0.1125, rejected  # 9 of 80; the expected count is at most 4
    assert np.mean(p) > 0.4


def _hand_table() -> pd.DataFrame:
    # (participant, trial, response, kind, {condition: rank or best flag})
    trials = [
        ("p1", 0, "rank", "test", {"abrupt": 1, "generic": 2, "calm": 3}),
        ("p1", 1, "rank", "test", {"generic": 1, "abrupt": 2, "calm": 3}),
        ("p2", 0, "rank", "test", {"abrupt": 1, "calm": 2, "generic": 3}),
        ("p2", 1, "rank", "test", {"calm": 1, "abrupt": 2, "generic": 3}),
        ("p2", 2, "best", "test", {"calm": 1, "abrupt": 0, "generic": 0}),
        ("p2", 3, "rank", "practice", {"abrupt": 3, "calm": 2, "generic": 1}),  # not analysed
    ]
    rows = []
    for pid, t, response, kind, answer in trials:
        for pos, (cond, value) in enumerate(answer.items()):
            role = "label" if cond == "abrupt" else "generic" if cond == "generic" else "mismatch"
            rows.append({"participant_id": pid, "block": "s2", "paradigm": "intent_ranking", "trial_index": t,
                         "trial_set_id": f"t{t}", "base": "beat_a", "kind": kind, "rt_ms": 5000, "label": "abrupt",
                         "clip_id": f"{cond}-beat_a", "role": role, "condition": cond, "position": pos,
                         "rank": value if response == "rank" else "", "best": int(value == 1),
                         "believability": "", "response": response})
    return pd.DataFrame(rows)


def test_hand_computed_ranking_figures():
    from scipy.stats import friedmanchisquare

    res = analyze_ranking(_hand_table(), bootstrap=0)
    first = res.first.set_index("label").loc["abrupt"]
    assert (first["n_trials"], first["label_first"]) == (5, 2) and first["chance"] == pytest.approx(1 / 3)
    assert first["p_value"] == pytest.approx(binomtest(2, 5, 1 / 3, alternative="greater").pvalue)
    vs = res.versus.set_index("opponent")
    assert (vs.loc["generic", "n"], vs.loc["generic", "label_above"]) == (4, 3)  # ranked trials only
    assert (vs.loc["calm", "n"], vs.loc["calm", "label_above"]) == (4, 3)
    mr = res.mean_rank[res.mean_rank["label"] == "abrupt"].set_index("role")
    assert mr.loc["label", "mean_rank"] == 1.5 and mr.loc["generic", "mean_rank"] == 2.25
    assert mr.loc["label", "mean_normalised_rank"] == pytest.approx(0.25)
    fr = res.friedman.set_index("label").loc["all"]
    # participants' mean ranks (label, generic, mismatch): p1 (1.5, 1.5, 3), p2 (1.5, 3, 1.5)
    expected = friedmanchisquare([1.5, 1.5], [1.5, 3.0], [3.0, 1.5])
    assert fr["statistic"] == pytest.approx(expected.statistic) and fr["n_participants"] == 2
    w = res.worths.set_index("condition")
    assert (w.loc["calm", "n_first"], w.loc["abrupt", "n_first"], w.loc["generic", "n_first"]) == (2, 2, 1)


def test_the_bootstraps_weighted_fit_is_choixs_maximum():
    """The refits use a vectorised weighted likelihood; on the full data it must land where choix does."""
    df = simulate_ranking(n_participants=25, trials_per_label=3, labels=LABELS, best_fraction=0.3, seed=9)
    g = df[df["label"] == "calm"]
    conds = sorted(g["condition"].unique())
    index = {c: i for i, c in enumerate(conds)}
    per_person: dict[str, list] = {}
    for (pid, _), tr in g.groupby(["participant_id", "trial_index"]):
        per_person.setdefault(pid, []).extend(top1_choices(tr, index))
    patterns, counts = choice_patterns(list(per_person.values()), len(conds))
    assert counts.sum() == sum(len(v) for v in per_person.values()) and len(patterns) < counts.sum()
    everything = [c for v in per_person.values() for c in v]
    np.testing.assert_allclose(fit_plackett_luce_weighted(len(conds), patterns, counts.sum(0)),
                               choix.ilsr_top1(len(conds), everything), atol=1e-5)
    weights = np.arange(1, len(per_person) + 1, dtype=float)  # a resample: participant i drawn i times
    repeated = [c for w, v in zip(weights, per_person.values(), strict=True) for _ in range(int(w)) for c in v]
    np.testing.assert_allclose(fit_plackett_luce_weighted(len(conds), patterns, weights @ counts),
                               choix.ilsr_top1(len(conds), repeated), atol=1e-5)
