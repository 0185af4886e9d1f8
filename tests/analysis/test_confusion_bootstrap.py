"""Confusion matrix and chi-square by hand; participant-cluster bootstrap properties."""

from __future__ import annotations

import math

import numpy as np
import pytest
from analysis_handmade import catch, frame, row

from analysis.bootstrap import cluster_bootstrap
from analysis.confusion import confusion_analysis
from analysis.simulate import simulate_responses


def confusion_data():
    rows = []
    # spc changes: 6 answered spc, 3 tmp, 1 no difference; tmp changes: 2 spc, 8 tmp.
    for ans, n in (("spc", 6), ("tmp", 3), ("", 1)):
        rows += [row(true_dimension="spc", response_dimension=ans, response_direction=1 if ans else "")
                 for _ in range(n)]
    for ans, n in (("spc", 2), ("tmp", 8)):
        rows += [row(true_dimension="tmp", response_dimension=ans, response_direction=1) for _ in range(n)]
    rows += [catch("P1"), catch("P1"), catch("P1", "spc", 1)]
    return frame(rows)


def test_counts_proportions_and_top_confusions():
    res = confusion_analysis(confusion_data())
    c = res.counts
    assert c.loc["spc", ["spc", "tmp", "none"]].tolist() == [6, 3, 1]
    assert c.loc["tmp", ["spc", "tmp"]].tolist() == [2, 8]
    assert c.loc["none", ["spc", "none"]].tolist() == [1, 2]  # catch trials: one false alarm
    assert res.proportions.loc["spc", "tmp"] == pytest.approx(0.3)
    assert res.top.iloc[0][["true_dimension", "answered_dimension", "count"]].tolist() == ["spc", "tmp", 3]
    long = res.long()
    assert set(long.columns) == {"true_dimension", "answered_dimension", "count", "row_proportion"}
    assert long["count"].sum() == 23


def test_chi_square_and_cramers_v_by_hand():
    # Test rows only, empty columns dropped: [[6, 3, 1], [2, 8, 0]]
    obs = np.array([[6, 3, 1], [2, 8, 0]], dtype=float)
    exp = obs.sum(1, keepdims=True) * obs.sum(0, keepdims=True) / obs.sum()
    chi2 = float(((obs - exp) ** 2 / exp).sum())
    res = confusion_analysis(confusion_data())
    assert res.chi2 == pytest.approx(chi2)
    assert res.dof == 2
    assert res.cramers_v == pytest.approx(math.sqrt(chi2 / (obs.sum() * (min(obs.shape) - 1))))


def test_bootstrap_is_seeded_and_degenerate_when_participants_are_identical():
    rows = []
    for pid in ("A", "B", "C"):
        rows += [row(participant_id=pid), row(participant_id=pid, response_direction=-1)]
    boot = cluster_bootstrap(frame(rows), rounds=200, seed=1)
    r = boot.set_index("dimension").loc["spc"]
    assert (r["rate"], r["boot_low"], r["boot_high"]) == (0.5, 0.5, 0.5)
    sim = simulate_responses(n_participants=30, n_test_trials=12, seed=3)
    a, b = cluster_bootstrap(sim, 300, seed=5), cluster_bootstrap(sim, 300, seed=5)
    assert a.equals(b)
    assert not a.equals(cluster_bootstrap(sim, 300, seed=6))
    with pytest.raises(ValueError, match="at least 1"):
        cluster_bootstrap(sim, 0)


def test_bootstrap_widens_with_a_participant_effect():
    # Without a participant effect the bootstrap SE is close to the binomial SE; with a large
    # one (sd 2 on the logit scale) it is clearly larger, as clustering demands.
    kw = dict(n_participants=150, n_test_trials=60, probabilities={"spc": 0.4}, n_catch=0, n_attention=0,
              n_practice=0)
    flat = cluster_bootstrap(simulate_responses(participant_sd=0.0, **kw), 1000, seed=0).set_index("dimension")
    lumpy = cluster_bootstrap(simulate_responses(participant_sd=2.0, **kw), 1000, seed=0).set_index("dimension")
    n = 150 * 60
    se_flat = math.sqrt(flat.loc["spc", "rate"] * (1 - flat.loc["spc", "rate"]) / n)
    assert flat.loc["spc", "boot_se"] == pytest.approx(se_flat, rel=0.15)
    se_lumpy = math.sqrt(lumpy.loc["spc", "rate"] * (1 - lumpy.loc["spc", "rate"]) / n)
    assert lumpy.loc["spc", "boot_se"] > 2.5 * se_lumpy
