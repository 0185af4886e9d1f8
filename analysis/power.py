"""Planning: how many participants show a recognition rate above chance with a given power.

Analytic: with ``N`` participants each doing ``m`` trials of a dimension, the exact one-sided
binomial test of ``n = N m`` trials rejects when ``k >= k_crit(n)``, the smallest count with
``P(X >= k | chance) <= alpha``; its power is ``P(X >= k_crit | rate)``. The search returns the
smallest ``N`` reaching the power (the exact test's power is saw-toothed in ``n``, so a larger
``N`` can occasionally fall just below; the table reports the power at the ``N`` found). After
Holm over ``D`` dimensions, testing at ``alpha / D`` is sufficient: a p-value below ``alpha / D``
is rejected by Holm whatever the other dimensions' p-values are. The analytic figure treats trials
as independent (no participant effect).

Simulation: studies are simulated with a participant random effect on the logit scale (sd
``participant_sd``) calibrated so the *population* rate equals ``rate``; all dimensions are tested
with the exact binomial test and Holm, and the smallest ``N`` whose simulated power reaches the
target is found by bisection (common random numbers at each ``N``). ``all`` is the power of
finding every dimension above chance at once.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy.optimize import brentq
from scipy.special import expit, logit
from scipy.stats import binom

from common.vocabulary import DIMENSIONS, n_options

from .simulate import marginal_rate

POWER_COLUMNS = ("dimension", "rate", "chance", "trials_per_participant", "n_exact", "power_exact",
                 "n_exact_holm", "power_exact_holm", "n_simulated_holm", "power_simulated_holm")


def critical_count(n: np.ndarray | int, chance: float, alpha: float) -> np.ndarray:
    """Smallest k with P(X >= k) <= alpha for X ~ Binomial(n, chance), elementwise."""
    n = np.atleast_1d(np.asarray(n, dtype=np.int64))
    k = np.asarray(binom.isf(alpha, n, chance)).astype(np.int64) + 1
    # Guard the float edge of isf: step until k is the smallest count meeting the level.
    for _ in range(3):
        too_low = binom.sf(k - 1, n, chance) > alpha
        k = np.where(too_low, k + 1, k)
        lower_ok = (k > 0) & (binom.sf(k - 2, n, chance) <= alpha)
        k = np.where(lower_ok, k - 1, k)
    return k


def exact_power(n: np.ndarray | int, chance: float, rate: float, alpha: float) -> np.ndarray:
    """Power of the exact one-sided binomial test of n trials at level alpha when the rate is ``rate``."""
    n = np.atleast_1d(np.asarray(n, dtype=np.int64))
    return np.asarray(binom.sf(critical_count(n, chance, alpha) - 1, n, rate))


def _check(rate: float, chance: float, alpha: float, power: float, trials: int) -> None:
    if not 0 < chance < 1:
        raise ValueError(f"chance must be between 0 and 1 (got {chance})")
    if not chance < rate < 1:
        raise ValueError(f"rate must be above chance ({chance:.4g}) and below 1 (got {rate})")
    if not 0 < alpha < 1 or not 0 < power < 1:
        raise ValueError(f"alpha and power must be between 0 and 1 (got {alpha}, {power})")
    if trials < 1:
        raise ValueError(f"trials per participant must be at least 1 (got {trials})")


def participants_exact(rate: float, chance: float, trials: int, alpha: float = 0.05, power: float = 0.8,
                       max_participants: int = 2000) -> tuple[int | None, float]:
    """Smallest N (and its power) for the exact test on N*trials independent trials; None if > max."""
    _check(rate, chance, alpha, power, trials)
    ns = np.arange(1, max_participants + 1)
    pw = exact_power(ns * trials, chance, rate, alpha)
    hit = np.flatnonzero(pw >= power)
    return (int(ns[hit[0]]), float(pw[hit[0]])) if len(hit) else (None, float("nan"))


def conditional_probability(rate: float, sd: float) -> float:
    """The average participant's probability whose population average over N(0, sd) effects is ``rate``."""
    if sd <= 0:
        return rate
    return float(expit(brentq(lambda x: marginal_rate(float(expit(x)), sd) - rate, -15, 15)))


def holm_reject(p: np.ndarray, alpha: float) -> np.ndarray:
    """Holm step-down rejections for each row of a (studies x hypotheses) p-value array."""
    s, d = p.shape
    order = np.argsort(p, axis=1)
    ps = np.take_along_axis(p, order, axis=1)
    adj = np.maximum.accumulate(ps * (d - np.arange(d)), axis=1)
    rej_sorted = adj <= alpha
    out = np.zeros_like(rej_sorted)
    np.put_along_axis(out, order, rej_sorted, axis=1)
    return out


def simulated_power(n_participants: int, rates: np.ndarray, chance: float, trials: int, alpha: float,
                    sd: float, simulations: int, seed: int) -> np.ndarray:
    """Simulated Holm power per dimension, and (last entry) of all dimensions at once."""
    rng = np.random.default_rng(seed)
    cond = np.array([conditional_probability(float(r), sd) for r in rates])
    u = rng.normal(0.0, sd, size=(simulations, n_participants, 1))
    p = expit(logit(cond)[None, None, :] + u)
    k = rng.binomial(trials, p).sum(axis=1)
    pv = binom.sf(k - 1, n_participants * trials, chance)
    rej = holm_reject(pv, alpha)
    return np.append(rej.mean(axis=0), rej.all(axis=1).mean())


@dataclass(frozen=True)
class PowerPlan:
    """Result of :func:`plan_participants`: one row per dimension plus ``all``."""

    table: pd.DataFrame
    settings: dict[str, object]


def plan_participants(
    rates: Mapping[str, float],
    chance: float = 1 / n_options(),
    trials: int = 4,
    alpha: float = 0.05,
    power: float = 0.8,
    participant_sd: float = 0.5,
    simulations: int = 1000,
    seed: int = 0,
    max_participants: int = 2000,
    simulate: bool = True,
) -> PowerPlan:
    """Participants needed per dimension: exact (alone and at alpha/D for Holm) and simulated."""
    dims = [d for d in DIMENSIONS if d in rates]
    unknown = sorted(set(rates) - set(DIMENSIONS))
    if unknown or not dims:
        raise ValueError(f"unknown dimension code(s) {unknown}; allowed: {', '.join(DIMENSIONS)}")
    for d in dims:
        _check(float(rates[d]), chance, alpha, power, trials)
    if simulate and simulations < 10:
        raise ValueError(f"simulations must be at least 10 (got {simulations})")
    D = len(dims)
    rows = []
    for d in dims:
        n1, p1 = participants_exact(rates[d], chance, trials, alpha, power, max_participants)
        n2, p2 = participants_exact(rates[d], chance, trials, alpha / D, power, max_participants)
        rows.append({"dimension": d, "rate": float(rates[d]), "chance": chance, "trials_per_participant": trials,
                     "n_exact": n1, "power_exact": p1, "n_exact_holm": n2, "power_exact_holm": p2,
                     "n_simulated_holm": None, "power_simulated_holm": np.nan})
    rows.append({"dimension": "all", "rate": np.nan, "chance": chance, "trials_per_participant": trials,
                 "n_exact": None, "power_exact": np.nan, "n_exact_holm": None, "power_exact_holm": np.nan,
                 "n_simulated_holm": None, "power_simulated_holm": np.nan})
    if simulate:
        r = np.array([rates[d] for d in dims], dtype=float)
        cache: dict[int, np.ndarray] = {}

        def pw(n: int) -> np.ndarray:
            if n not in cache:
                cache[n] = simulated_power(n, r, chance, trials, alpha, participant_sd, simulations, seed)
            return cache[n]

        for j in range(D + 1):
            if pw(max_participants)[j] < power:
                continue
            lo, hi = 0, max_participants  # power(lo) < target <= power(hi)
            while hi - lo > 1:
                mid = (lo + hi) // 2
                if pw(mid)[j] >= power:
                    hi = mid
                else:
                    lo = mid
            rows[j]["n_simulated_holm"] = hi
            rows[j]["power_simulated_holm"] = float(pw(hi)[j])
    table = pd.DataFrame(rows, columns=list(POWER_COLUMNS))
    for c in ("n_exact", "n_exact_holm", "n_simulated_holm"):
        table[c] = table[c].astype("Int64")
    settings: dict[str, object] = {"chance": chance, "trials_per_participant": trials, "alpha": alpha, "power": power,
                "participant_sd": participant_sd, "simulations": simulations if simulate else 0,
                "seed": seed, "max_participants": max_participants, "holm_family": D}
    return PowerPlan(table=table, settings=settings)
