"""The mixed model's standard errors are right: nominal 95 % intervals cover the truth 95 % of the
time, and with almost no participant variation they agree with the GEE's and a plain GLM's."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import statsmodels.api as sm
from scipy.special import expit, logit
from scipy.stats import binom

from analysis.models import build_design, fit_gee, fit_mixed
from analysis.simulate import simulate_responses

TRUTH = {"spc": 0.5, "flt": 0.2}
SD = 0.8
REPLICATIONS = 600


def test_mixed_95_percent_intervals_cover_the_truth_95_percent_of_the_time():
    """Replications redraw the answers of one simulated design (30 participants x 24 test trials,
    one base) from the simulator's model, ``expit(logit(p_d) + u_i)`` with ``u_i ~ N(0, 0.8)``.

    Replications are independent, so each coefficient's count of covering intervals is exactly
    Binomial(600, c). The band accepts every true coverage c in [93 %, 97 %]: from the 0.05 %
    quantile of Binomial(600, 0.93) to the 99.95 % one of Binomial(600, 0.97), i.e. observed
    coverage about 89.3-99.0 %; a false alarm has probability below 0.1 % per coefficient. SEs that
    ignore the random effects' uncertainty (the inverse of the fixed-effect block of the Hessian
    alone) cover 79 % here and fail; bench/mixed_coverage.py runs the full design.
    """
    sim = simulate_responses(n_participants=30, n_test_trials=24, probabilities=TRUTH, participant_sd=SD,
                             n_catch=0, n_attention=0, n_practice=0, seed=5, bases=("b",), magnitudes=(1.0,))
    design = build_design(sim)
    truth = np.zeros(len(design.names))  # covariates: no effect in the simulation
    for j, d in enumerate(design.dims):
        truth[j] = logit(TRUTH[d]) - logit(design.dim_chance[d])
    eta = design.offset + design.X @ truth
    rng = np.random.default_rng(2026)
    hits = np.zeros(len(truth), dtype=int)
    for _ in range(REPLICATIONS):
        u = rng.normal(0.0, SD, design.participants.max() + 1)
        y = (rng.random(len(eta)) < expit(eta + u[design.participants])).astype(float)
        fit = fit_mixed(dataclasses.replace(design, y=y))
        hits += np.abs(fit.params - truth) <= 1.959964 * fit.bse
    low, high = binom.ppf(0.0005, REPLICATIONS, 0.93), binom.isf(0.0005, REPLICATIONS, 0.97)
    coverage = dict(zip(design.names, (hits / REPLICATIONS).round(3).tolist(), strict=True))
    assert all(low <= h <= high for h in hits), (coverage, low / REPLICATIONS, high / REPLICATIONS)


@pytest.fixture(scope="module")
def homogeneous():
    """Participants who barely differ (sd 0.05): conditional and marginal models coincide."""
    sim = simulate_responses(n_participants=100, n_test_trials=40, probabilities={"oac": 0.55, "spc": 0.4,
                             "flt": 0.12, "rep": 0.25}, participant_sd=0.05, n_catch=0, n_attention=0,
                             n_practice=0, seed=11)
    return build_design(sim)


def test_with_little_participant_variation_mixed_ses_match_the_gee_and_a_glm(homogeneous):
    d = homogeneous
    mixed, gee = fit_mixed(d), fit_gee(d)
    glm = sm.GLM(d.y, d.X, family=sm.families.Binomial(), offset=d.offset).fit()
    assert mixed.sd[0] < 0.2 and mixed.vc_names == ("participant", "base")
    np.testing.assert_allclose(mixed.params, gee.params, atol=0.02)
    # the GEE's sandwich SEs are themselves estimated (+-15 % here); the GLM's are the limit at sd 0
    np.testing.assert_allclose(mixed.bse, gee.bse, rtol=0.2)
    np.testing.assert_allclose(mixed.bse, glm.bse, rtol=0.05)
    assert np.all(mixed.bse >= glm.bse - 1e-9)  # random effects only add uncertainty


def test_participant_variation_widens_the_dimension_intervals_beyond_a_glm():
    """With sd 0.8 the dimension SEs must exceed the GLM's, which ignores the clustering."""
    sim = simulate_responses(n_participants=60, n_test_trials=30, probabilities=TRUTH, participant_sd=SD,
                             n_catch=0, n_attention=0, n_practice=0, seed=3, bases=("b",))
    d = build_design(sim)
    mixed = fit_mixed(d)
    glm = sm.GLM(d.y, d.X, family=sm.families.Binomial(), offset=d.offset).fit()
    k = len(d.dims)
    assert np.all(mixed.bse[:k] > 1.25 * glm.bse[:k])
    assert mixed.sd[0] == pytest.approx(SD, abs=0.3)
    # the covariance is a proper one: symmetric positive definite, SEs its diagonal
    np.testing.assert_allclose(mixed.cov_params, mixed.cov_params.T)
    assert np.all(np.linalg.eigvalsh(mixed.cov_params) > 0)
    np.testing.assert_allclose(mixed.bse, np.sqrt(np.diag(mixed.cov_params)))
