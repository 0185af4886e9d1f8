"""Power: exact-binomial critical values and power by direct summation; simulation agrees."""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest
from statsmodels.stats.multitest import multipletests

from analysis.power import (
    critical_count,
    exact_power,
    holm_reject,
    participants_exact,
    plan_participants,
    simulated_power,
)


def tail(k: int, n: int, p: Fraction) -> Fraction:
    return sum(math.comb(n, j) * p**j * (1 - p) ** (n - j) for j in range(k, n + 1))


@pytest.mark.parametrize(("n", "p0"), [(20, Fraction(1, 12)), (48, Fraction(1, 13)), (7, Fraction(1, 2))])
def test_critical_count_is_the_smallest_count_at_level(n, p0):
    alpha = Fraction(5, 100)
    brute = min(k for k in range(n + 2) if tail(k, n, p0) <= alpha)
    assert int(critical_count(n, float(p0), 0.05)[0]) == brute


def test_exact_power_by_direct_sum():
    # n = 20 trials, chance 1/12: reject at k >= 5, since P(X>=5) <= 0.05 < P(X>=4).
    p0 = Fraction(1, 12)
    assert tail(5, 20, p0) <= Fraction(5, 100) < tail(4, 20, p0)
    assert int(critical_count(20, 1 / 12, 0.05)[0]) == 5
    want = float(tail(5, 20, Fraction(3, 10)))
    assert exact_power(20, 1 / 12, 0.3, 0.05)[0] == pytest.approx(want, rel=1e-12)


def test_participants_exact_is_the_first_n_reaching_the_power():
    n, pw = participants_exact(0.2, 1 / 13, trials=4, alpha=0.05, power=0.8)
    assert pw >= 0.8
    assert all(exact_power(k * 4, 1 / 13, 0.2, 0.05)[0] < 0.8 for k in range(1, n))
    n_holm, _ = participants_exact(0.2, 1 / 13, trials=4, alpha=0.05 / 6, power=0.8)
    assert n_holm > n
    assert participants_exact(0.08, 1 / 13, 1, max_participants=5) == (None, pytest.approx(float("nan"), nan_ok=True))
    with pytest.raises(ValueError, match="rate must be above chance"):
        participants_exact(0.05, 1 / 13, 4)


def test_holm_reject_matches_statsmodels():
    rng = np.random.default_rng(0)
    p = rng.uniform(0, 0.08, size=(12, 5))
    ours = holm_reject(p, 0.05)
    ref = np.array([multipletests(row, alpha=0.05, method="holm")[0] for row in p])
    assert (ours == ref).all()


def test_simulation_without_participant_effect_agrees_with_the_exact_power():
    # One dimension (Holm is then the plain test), independent trials: same power up to MC error.
    sim = simulated_power(15, np.array([0.2]), 1 / 13, 4, 0.05, sd=0.0, simulations=4000, seed=1)
    exact = exact_power(60, 1 / 13, 0.2, 0.05)[0]
    assert sim[0] == pytest.approx(exact, abs=3 * math.sqrt(exact * (1 - exact) / 4000))


def test_plan_table_and_participant_effect_needs_more_people():
    plan = plan_participants({"spc": 0.25, "flt": 0.15}, chance=1 / 13, trials=4, simulations=300,
                             participant_sd=0.0, max_participants=300)
    t = plan.table.set_index("dimension")
    assert list(t.index) == ["spc", "flt", "all"]
    assert t.loc["flt", "n_exact"] > t.loc["spc", "n_exact"]
    assert t.loc["flt", "n_exact_holm"] == participants_exact(0.15, 1 / 13, 4, alpha=0.025)[0]
    assert t.loc["all", "n_simulated_holm"] >= t.loc["flt", "n_simulated_holm"]
    clustered = plan_participants({"flt": 0.15}, chance=1 / 13, trials=12, simulations=300,
                                  participant_sd=1.5, max_participants=300).table.set_index("dimension")
    independent = plan_participants({"flt": 0.15}, chance=1 / 13, trials=12, simulations=300,
                                    participant_sd=0.0, max_participants=300).table.set_index("dimension")
    assert clustered.loc["flt", "n_simulated_holm"] > independent.loc["flt", "n_simulated_holm"]
    with pytest.raises(ValueError, match="unknown dimension"):
        plan_participants({"speed": 0.3})
