"""Models recover simulated truth; diagnostics detect what was planted."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from analysis_handmade import catch, frame, row
from scipy.special import expit, logit
from statsmodels.stats.inter_rater import fleiss_kappa

from analysis.diagnostics import agreement, learning_slope, position_bias, rt_summary, side_streaks
from analysis.models import fit_models
from analysis.simulate import marginal_rate, simulate_responses

TRUTH = {"oac": 0.55, "spc": 0.40, "flt": 0.12, "rep": 0.25}
SD = 0.8


@pytest.fixture(scope="module")
def simulated():
    return simulate_responses(n_participants=100, n_test_trials=40, probabilities=TRUTH, participant_sd=SD,
                              n_catch=0, n_attention=0, n_practice=0, seed=11)


@pytest.fixture(scope="module")
def fitted(simulated):
    return fit_models(simulated, mixed=True)


def test_marginal_rate_by_quadrature_matches_monte_carlo():
    u = np.random.default_rng(0).normal(0, SD, 400_000)
    assert marginal_rate(0.3, SD) == pytest.approx(float(np.mean(expit(logit(0.3) + u))), abs=2e-3)
    assert marginal_rate(0.3, 0.0) == pytest.approx(0.3)


def test_gee_recovers_population_rates(fitted):
    rates = fitted.rates("gee")
    for d, p in TRUTH.items():
        assert rates.loc[d, "rate"] == pytest.approx(marginal_rate(p, SD), abs=0.035), d
        assert rates.loc[d, "rate_low"] < marginal_rate(p, SD) + 0.01 < rates.loc[d, "rate_high"] + 0.02


def test_mixed_model_recovers_average_participant_rates_and_the_participant_sd(fitted):
    rates = fitted.rates("mixed")
    for d, p in TRUTH.items():
        assert rates.loc[d, "rate"] == pytest.approx(p, abs=0.04), d
    sd = fitted.table.set_index(["model", "term"]).loc[("mixed", "sd(participant)"), "estimate"]
    assert sd == pytest.approx(SD, abs=0.25)


def test_offset_makes_coefficients_test_above_chance(fitted):
    t = fitted.table[(fitted.table["model"] == "gee")].set_index("term")
    # coefficient = logit(rate) - logit(chance), chance 1/13
    est = t.loc["dimension[spc]", "estimate"]
    assert est == pytest.approx(logit(marginal_rate(0.40, SD)) - logit(1 / 13), abs=0.15)
    assert (t.loc[[f"dimension[{d}]" for d in TRUTH], "p_above_chance"] < 1e-3).all()
    assert "direction" in t.index and "trial_index_per10" in t.index
    text = fitted.summary()
    assert "GEE Regression Results" in text and "Mixed logistic regression, Laplace approximation" in text


def test_a_dimension_at_chance_is_not_above_chance():
    sim = simulate_responses(n_participants=60, n_test_trials=24, probabilities={"spc": 0.5, "flt": 1 / 13},
                             participant_sd=0.0, n_catch=0, n_attention=0, n_practice=0, seed=4,
                             direction_error=1 / 12)
    t = fit_models(sim, mixed=False).table.set_index("term")
    assert abs(t.loc["dimension[flt]", "z"]) < 3
    assert t.loc["dimension[spc]", "p_above_chance"] < 1e-6


def test_learning_slope_sign_follows_the_simulation():
    kw = dict(n_participants=60, n_test_trials=60, probabilities={"spc": 0.4, "tmp": 0.4}, n_catch=0,
              n_attention=0, n_practice=0, participant_sd=0.3)
    up = learning_slope(simulate_responses(learning_slope=0.04, seed=1, **kw))
    down = learning_slope(simulate_responses(learning_slope=-0.04, seed=2, **kw))
    assert up["slope_per_10_trials"] == pytest.approx(0.4, abs=0.15) and up["p_value"] < 0.01
    assert down["slope_per_10_trials"] < 0 and down["rate_early"] > down["rate_late"]


def test_position_bias_counts_and_more_bias():
    rows = ([row(swapped=0, left_role="A")] * 1 + [row(swapped=0, left_role="B", response_direction=-1)] * 1
            + [row(swapped=1, true_direction=-1, response_direction=-1, left_role="A")] * 1
            + [row(swapped=1, true_direction=-1, response_direction=1, left_role="B")] * 3)
    rows = [dict(r, trial_id=f"t{i}") for i, r in enumerate(rows)]
    pos, tests = position_bias(frame(rows))
    by = pos.set_index(["factor", "level"])
    assert by.loc[("order", "modified as B"), ["n", "correct"]].tolist() == [2, 1]
    assert by.loc[("order", "modified as A"), ["n", "correct"]].tolist() == [4, 1]
    assert by.loc[("left_role", "B on the left"), ["n", "correct"]].tolist() == [4, 0]
    # answered +1 on 4 of 6, true +1 on 2 of 6
    assert tests["more_bias"]["share_answered_more"] == pytest.approx(4 / 6)
    assert tests["more_bias"]["share_true_more"] == pytest.approx(2 / 6)
    # clip judged "more" on the left: (answer +1 and B left) or (answer -1 and A left)
    # rows: A-left +1 (no), B-left -1 (no), A-left -1 (yes), B-left +1 x3 (yes) -> 4 of 6
    # truly more on the left: A-left +1 (no), B-left +1 (yes), A-left -1 (yes), B-left -1 x3 (no) -> 2 of 6
    assert tests["left_bias"]["share_answered_left_more"] == pytest.approx(4 / 6)
    assert tests["left_bias"]["share_true_left_more"] == pytest.approx(2 / 6)


def test_rt_summary_quantiles():
    rows = [dict(row(rt_ms=v), trial_id=f"r{i}") for i, v in enumerate([100, 900, 1000, 2000, 5000])]
    t = rt_summary(frame(rows), floor_ms=800).set_index(["dimension", "outcome"])
    assert t.loc[("all", "all"), "median"] == 1000
    assert t.loc[("all", "all"), "below_floor"] == pytest.approx(0.2)


def test_fleiss_kappa_on_hand_made_pairs():
    # Three pairs, three raters each; labels per pair (after undoing swaps):
    # p1: spc+ spc+ spc+ ; p2: tmp+ tmp+ none ; p3: spc+ (shown swapped, answered -1 = spc+) tmp+ tmp+
    def r(pid, pair, dim, direction, swapped=0):
        return row(participant_id=pid, pair_id=pair, true_dimension="spc", swapped=swapped,
                   true_direction=-1 if swapped else 1, clip_a="m" if swapped else "n",
                   clip_b="n" if swapped else "m", response_dimension=dim, response_direction=direction)
    rows = [r("A", "p1", "spc", 1), r("B", "p1", "spc", 1), r("C", "p1", "spc", 1),
            r("A", "p2", "tmp", 1), r("B", "p2", "tmp", 1), r("C", "p2", "", ""),
            r("A", "p3", "spc", -1, swapped=1), r("B", "p3", "tmp", 1), r("C", "p3", "tmp", 1)]
    got = agreement(frame(rows))
    # categories: spc+, tmp+, none
    table = np.array([[3, 0, 0], [0, 2, 1], [1, 2, 0]])
    n = 3
    p_j = table.sum(0) / table.sum()
    p_i = ((table**2).sum(1) - n) / (n * (n - 1))
    kappa = (p_i.mean() - (p_j**2).sum()) / (1 - (p_j**2).sum())
    assert got["kappa_answer"] == pytest.approx(kappa)
    assert got["kappa_answer"] == pytest.approx(fleiss_kappa(table))
    assert got["items"] == 3 and got["raters_per_item"] == 3


def test_fleiss_kappa_is_high_for_a_well_recognised_simulation():
    sim = simulate_responses(n_participants=40, n_test_trials=36, probabilities={"spc": 0.95, "tmp": 0.95},
                             participant_sd=0.0, seed=2, bases=("b",), magnitudes=(1.0,))
    high = agreement(sim)
    assert high["kappa_answer"] > 0.7
    low = agreement(simulate_responses(n_participants=40, n_test_trials=36,
                                       probabilities={"spc": 1 / 13, "tmp": 1 / 13}, participant_sd=0.0,
                                       direction_error=1 / 12, seed=2, bases=("b",), magnitudes=(1.0,)))
    assert abs(low["kappa_answer"]) < 0.1
    assert isinstance(pd.Series(high).to_dict(), dict)


def test_side_streaks_count_runs_of_the_same_side_judged_more():
    # "more" on the left: +1 with B on the left, or -1 with A on the left
    left = [dict(response_direction=1, left_role="B"), dict(response_direction=-1, left_role="A")]
    right = dict(response_direction=1, left_role="A")
    none = dict(response_dimension="", response_direction="")
    seq = [left[0], left[1], left[0], right, right, none, right, left[1]]  # runs: L3, R2, -, R1, L1
    rows = [row(participant_id="P1", trial_index=i, **kw) for i, kw in enumerate(seq)]
    # shuffled order in the file: the runs follow trial_index
    rows = rows[::-1]
    rows += [row(participant_id="P2", trial_index=i, **right) for i in range(5)]
    rows += [row(participant_id="P3", trial_index=0, **none), catch("P4", trial_index=0)]
    # a catch trial between two same-side test trials does not break the run
    rows += [row(participant_id="P5", trial_index=0, **right), catch("P5", trial_index=1),
             row(participant_id="P5", trial_index=2, **right)]
    s = side_streaks(frame(rows))
    assert s.to_dict() == {"P1": 3, "P2": 5, "P3": 0, "P4": 0, "P5": 2}
