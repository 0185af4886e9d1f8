"""Recognition tables against independently computed values and hand-made data."""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest
from analysis_handmade import catch, counts_frame, frame, row
from scipy.stats import beta, binomtest
from statsmodels.stats.multitest import multipletests

from analysis.load import load_responses
from analysis.recognition import CONTRACT_COLUMNS, adjust, rate_stats, recognition_table


def upper_tail(k: int, n: int, p: Fraction) -> float:
    """P(X >= k), X ~ Binomial(n, p), summed exactly with integer binomial coefficients."""
    return float(sum(math.comb(n, j) * p**j * (1 - p) ** (n - j) for j in range(k, n + 1)))


def cp_by_bisection(k: int, n: int, alpha: float = 0.05) -> tuple[float, float]:
    """Clopper-Pearson bounds by solving the binomial tail equations (no beta function)."""
    def tail_ge(p: float) -> float:
        return sum(math.comb(n, j) * p**j * (1 - p) ** (n - j) for j in range(k, n + 1))

    def tail_le(p: float) -> float:
        return sum(math.comb(n, j) * p**j * (1 - p) ** (n - j) for j in range(0, k + 1))

    def solve(f, target, increasing):
        lo, hi = 0.0, 1.0
        for _ in range(200):
            mid = (lo + hi) / 2
            if (f(mid) < target) == increasing:
                lo = mid
            else:
                hi = mid
        return (lo + hi) / 2

    low = 0.0 if k == 0 else solve(tail_ge, alpha / 2, True)
    high = 1.0 if k == n else solve(tail_le, alpha / 2, False)
    return low, high


def test_binomial_test_matches_r_binom_test_by_exact_sum():
    # R: binom.test(7, 20, 1/12, alternative = "greater")$p.value, here summed exactly.
    s = rate_stats(7, 20, 1 / 12)
    assert s["p_value"] == pytest.approx(upper_tail(7, 20, Fraction(1, 12)), rel=1e-10)
    assert s["rate"] == 0.35


@pytest.mark.parametrize(("k", "n"), [(7, 20), (0, 20), (20, 20), (3, 48), (81, 263)])
def test_clopper_pearson_solves_the_tail_equations(k, n):
    s = rate_stats(k, n, 1 / 13)
    lo, hi = cp_by_bisection(k, n)
    assert s["ci_low"] == pytest.approx(lo, abs=1e-9)
    assert s["ci_high"] == pytest.approx(hi, abs=1e-9)


@pytest.mark.parametrize(("k", "n", "exact", "wilson"), [
    # Newcombe (1998), Statistics in Medicine 17:857-872, Table I (methods 3 and 5).
    (81, 263, (0.2527, 0.3676), (0.2553, 0.3662)),
    (15, 148, (0.0578, 0.1617), (0.0624, 0.1605)),
    (0, 20, (0.0, 0.1684), (0.0, 0.1611)),
    (1, 29, (0.0009, 0.1776), (0.0061, 0.1718)),
])
def test_intervals_match_newcombes_published_examples(k, n, exact, wilson):
    s = rate_stats(k, n, 0.05)
    assert (s["ci_low"], s["ci_high"]) == pytest.approx(exact, abs=6e-5)
    assert (s["wilson_low"], s["wilson_high"]) == pytest.approx(wilson, abs=6e-5)


def test_wilson_matches_the_closed_form():
    k, n, z = 13, 40, 1.959963984540054
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    s = rate_stats(k, n, 0.1)
    assert (s["wilson_low"], s["wilson_high"]) == pytest.approx((centre - half, centre + half), abs=1e-12)


def test_holm_and_bh_hand_computed():
    p = [0.01, 0.04, 0.03, 0.005]
    # Holm: sorted 0.005*4=0.02, 0.01*3=0.03, 0.03*2=0.06, 0.04*1=0.04 -> running max 0.06
    assert adjust(p, "holm") == pytest.approx([0.03, 0.06, 0.06, 0.02])
    # BH: 0.005*4/1=0.02, 0.01*4/2=0.02, 0.03*4/3=0.04, 0.04*4/4=0.04 (running min from the top)
    assert adjust(p, "fdr_bh") == pytest.approx([0.02, 0.04, 0.04, 0.02])
    assert adjust(p, "holm") == pytest.approx(multipletests(p, method="holm")[1])


def test_table_counts_rates_and_holm_against_scipy_and_statsmodels():
    counts = {"oac": (9, 20), "spc": (7, 20), "tmp": (3, 20), "flt": (1, 20), "pwr": (5, 20), "rep": (2, 20)}
    t = recognition_table(counts_frame(counts, n_options=12))
    assert list(t.columns[: len(CONTRACT_COLUMNS)]) == list(CONTRACT_COLUMNS)
    assert t["dimension"].tolist() == ["oac", "spc", "tmp", "flt", "pwr", "rep"]
    assert t["n"].tolist() == [20] * 6
    assert t["correct"].tolist() == [c[0] for c in counts.values()]
    assert t["chance"].tolist() == pytest.approx([1 / 12] * 6)
    ref_p = [binomtest(k, n, 1 / 12, alternative="greater").pvalue for k, n in counts.values()]
    assert t["p_value"].to_numpy() == pytest.approx(ref_p, rel=1e-12)
    assert t["p_adjusted"].to_numpy() == pytest.approx(multipletests(ref_p, method="holm")[1], rel=1e-12)
    assert t["p_adjusted_bh"].to_numpy() == pytest.approx(multipletests(ref_p, method="fdr_bh")[1], rel=1e-12)
    lo = [beta.ppf(0.025, k, n - k + 1) if k else 0.0 for k, n in counts.values()]
    assert t["ci_low"].to_numpy() == pytest.approx(lo, abs=1e-10)


def test_chance_for_12_and_13_options_and_override():
    c = {"spc": (5, 20)}
    assert recognition_table(counts_frame(c, 12))["chance"].iloc[0] == pytest.approx(1 / 12)
    assert recognition_table(counts_frame(c, 13))["chance"].iloc[0] == pytest.approx(1 / 13)
    t = recognition_table(counts_frame(c, 13), chance=0.2)
    assert t["chance"].iloc[0] == 0.2
    assert t["p_value"].iloc[0] == pytest.approx(binomtest(5, 20, 0.2, alternative="greater").pvalue)
    # dimension-only chance: two options of the dimension out of n
    assert recognition_table(counts_frame(c, 12), criterion="dimension")["chance"].iloc[0] == pytest.approx(2 / 12)
    assert recognition_table(counts_frame(c, 13), criterion="direction")["chance"].iloc[0] == 0.5
    with pytest.raises(ValueError, match="chance must be between 0 and 1"):
        recognition_table(counts_frame(c, 13), chance=1.5)


def test_mixed_option_counts_give_the_mean_chance():
    df = frame([row(participant_id="A", n_options=12), row(participant_id="B", n_options=13)])
    assert recognition_table(df)["chance"].iloc[0] == pytest.approx((1 / 12 + 1 / 13) / 2)


def test_strict_dimension_and_direction_criteria_with_swapped_pairs():
    # One manifest pair "p": A = neutral, B = more spatial extent (direction +1).
    # Shown normally the answer "spc +1" is right; shown swapped (modified clip as A) the
    # export's true_direction is -1 and the right answer is "spc -1".
    rows = [
        row(pair_id="p", clip_a="n", clip_b="m", true_direction=1, response_direction=1),  # right
        row(pair_id="p", clip_a="n", clip_b="m", true_direction=1, response_direction=-1),  # dim only
        row(pair_id="p", clip_a="m", clip_b="n", swapped=1, true_direction=-1, response_direction=-1),  # right
        row(pair_id="p", clip_a="m", clip_b="n", swapped=1, true_direction=-1, response_direction=1),  # dim only
        row(pair_id="p", clip_a="m", clip_b="n", swapped=1, true_direction=-1,
            response_dimension="tmp", response_direction=-1),  # wrong
        row(pair_id="p", clip_a="n", clip_b="m", true_direction=1, response_dimension="", response_direction=""),
        catch("P1"),  # catch trials never count in recognition
    ]
    df = frame(rows)
    strict = recognition_table(df).iloc[0]
    assert (strict["n"], strict["correct"]) == (6, 2)
    dim = recognition_table(df, criterion="dimension").iloc[0]
    assert (dim["n"], dim["correct"]) == (6, 4)
    direction = recognition_table(df, criterion="direction").iloc[0]
    assert (direction["n"], direction["correct"]) == (4, 2)
    by_dir = recognition_table(df, by=("dimension", "direction"))
    assert by_dir[["direction", "n", "correct"]].to_numpy().tolist() == [[-1, 3, 1], [1, 3, 1]]


def test_only_test_trials_count():
    df = frame([row(), row(kind="practice"), catch("P1")])
    assert recognition_table(load_responses(df))["n"].tolist() == [1]


def test_groupings_and_errors():
    df = frame([row(magnitude=0.5), row(magnitude=1.0, response_direction=-1), row(base="other")])
    t = recognition_table(df, by=("magnitude",))
    assert t["magnitude"].tolist() == [0.5, 1.0] and t["n"].tolist() == [1, 2]
    b = recognition_table(df, by=("base",))
    assert dict(zip(b["base"], b["correct"], strict=True)) == {"beat": 1, "other": 1}
    with pytest.raises(ValueError, match="unknown grouping 'colour'"):
        recognition_table(df, by=("colour",))
    with pytest.raises(ValueError, match="unknown criterion"):
        recognition_table(df, criterion="lenient")


def test_empty_table_has_the_columns():
    t = recognition_table(frame([catch("P1")]))
    assert len(t) == 0 and list(t.columns[: len(CONTRACT_COLUMNS)]) == list(CONTRACT_COLUMNS)
    assert np.all(np.isnan(adjust([])))


def test_holm_equals_statsmodels_on_random_families():
    rng = np.random.default_rng(7)
    for m in (1, 2, 6, 12, 30):
        p = rng.uniform(0, 0.2, m) ** 2
        p[rng.integers(m)] = p[0]  # ties
        assert adjust(p, "holm") == pytest.approx(multipletests(p, method="holm")[1], rel=1e-12)
