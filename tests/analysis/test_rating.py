"""rating analysis: Krippendorff's alpha, the MUSHRA screening rule, Wilcoxon with Holm, recovery and null rate."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from scipy.stats import wilcoxon

from analysis.paradigm_load import load_rating
from analysis.paradigm_stats import ParadigmAnalysisError
from analysis.rating import analyze_rating, krippendorff_alpha_interval, screen_participants
from analysis.simulate_paradigms import simulate_rating

NAN = np.nan
# Krippendorff (2011), "Computing Krippendorff's alpha-reliability", the worked example with missing
# values: 4 observers x 12 units, values 1-5; published alpha: nominal 0.743, interval 0.849.
KRIPPENDORFF_2011 = np.array([
    [1, 2, 3, 3, 2, 1, 4, 1, 2, NAN, NAN, NAN],
    [1, 2, 3, 3, 2, 2, 4, 1, 2, 5, NAN, 3],
    [NAN, 3, 3, 3, 2, 3, 4, 2, 2, 5, 1, NAN],
    [1, 2, 3, 3, 2, 4, 4, 1, 2, 5, 1, NAN],
])


def test_krippendorff_alpha_published_example_and_limits():
    assert krippendorff_alpha_interval(KRIPPENDORFF_2011) == pytest.approx(0.849, abs=5e-4)
    perfect = np.array([[1.0, 5, 3, 7], [1, 5, 3, 7], [1, 5, NAN, 7]])
    assert krippendorff_alpha_interval(perfect) == 1.0
    # units rated once are not pairable and do not count
    assert krippendorff_alpha_interval(np.array([[1.0, 2, NAN], [1, 2, 9]])) == 1.0
    # two coders who always disagree in opposite directions: alpha below 0
    assert krippendorff_alpha_interval(np.array([[1.0, 2, 1, 2], [2, 1, 2, 1]])) < 0


def test_krippendorff_alpha_agrees_with_the_krippendorff_package():
    krippendorff = pytest.importorskip("krippendorff")  # GPL: a test-only cross-check
    rng = np.random.default_rng(4)
    for _ in range(5):
        data = rng.normal(50, 20, size=(6, 15)) + rng.normal(0, 15, size=15)
        data[rng.random(data.shape) < 0.2] = NAN
        assert krippendorff_alpha_interval(data) == pytest.approx(
            krippendorff.alpha(reliability_data=data, level_of_measurement="interval"), abs=1e-9)
    assert krippendorff_alpha_interval(KRIPPENDORFF_2011) == pytest.approx(
        krippendorff.alpha(reliability_data=KRIPPENDORFF_2011, level_of_measurement="interval"), abs=1e-12)


def _reference_only(scores: list[float]) -> pd.DataFrame:
    rows = []
    for t, s in enumerate(scores):
        for pos, (cond, value, ref) in enumerate((("natural", s, 1), ("A", 50.0, 0))):
            rows.append({"participant_id": "p1", "block": "b", "paradigm": "rating", "trial_index": t,
                         "trial_set_id": f"page{t}", "base": "beat_a", "kind": "test", "rt_ms": "",
                         "clip_id": f"{cond}{t}", "condition": cond, "position": pos, "scale": "slider100",
                         "rating": value, "is_reference": ref, "is_anchor": 0})
    return load_rating(pd.DataFrame(rows))


def test_mushra_rule_is_more_than_15_percent_below_90():
    one_low = screen_participants(_reference_only([100, 95, 92, 90, 99, 100, 89.5]))  # 1 of 7 = 14 %
    assert one_low.loc[0, "reference_below"] == 1 and not one_low.loc[0, "flagged"]
    two_low = screen_participants(_reference_only([100, 95, 92, 90, 99, 80, 89.5]))  # 2 of 7 = 29 %
    assert two_low.loc[0, "reference_fraction"] == pytest.approx(2 / 7) and two_low.loc[0, "flagged_reference"]


@pytest.fixture(scope="module")
def study() -> tuple[pd.DataFrame, object]:
    df = simulate_rating(n_participants=24, n_pages=6, careless_fraction=0.125, reference_sd=1.0, seed=7)
    return df, analyze_rating(df, bootstrap=200, seed=1)


def test_screening_flags_the_careless_participants(study):
    df, res = study
    careless = df.attrs["simulation"]["careless"]
    assert set(res.flagged) == set(careless) and len(careless) == 3
    kept = analyze_rating(df, bootstrap=0, exclude_flagged=True)
    assert kept.settings["participants_analysed"] == 21
    assert "excluded from the tables above" in kept.summary()


def test_condition_means_are_recovered_in_order(study):
    df, _ = study
    res = analyze_rating(df, bootstrap=200, seed=1, exclude_flagged=True)
    c = res.conditions.set_index("condition")
    assert c.index.tolist() == ["natural (hidden reference)", "natural", "A", "B", "C", "anchor"]
    truth = df.attrs["simulation"]["means"]
    for cond in ("A", "B", "C"):
        assert abs(c.loc[cond, "mean"] - truth[cond]) < 8
    assert ((c["mean_low"] <= c["mean"]) & (c["mean"] <= c["mean_high"])).all()
    assert ((c["median_low"] <= c["median"]) & (c["median"] <= c["median_high"])).all()
    assert c.loc["natural (hidden reference)", "role"] == "reference" and c.loc["anchor", "role"] == "anchor"
    assert c.loc["natural", "role"] == "condition"
    agree = res.agreement.set_index("clips")
    assert agree.loc["all clips", "alpha"] > agree.loc["without reference and anchors", "alpha"]
    assert agree.loc["all clips", "n_units"] == 3 * 6  # 3 bases x (5 conditions + the hidden reference)


def test_wilcoxon_is_scipys_on_participant_means(study):
    df, res = study
    loaded = load_rating(df)
    wide = loaded.pivot_table(index="participant_id", columns="condition", values="rating", aggfunc="mean")
    row = res.pairwise.set_index(["condition_a", "condition_b"]).loc[("B", "C")]
    assert row["p_value"] == pytest.approx(wilcoxon(wide["B"], wide["C"]).pvalue)
    assert row["n"] == 24 and row["mean_difference"] == pytest.approx((wide["B"] - wide["C"]).mean())
    assert (res.pairwise["p_adjusted"] >= res.pairwise["p_value"]).all()
    per_trial = analyze_rating(df, unit="trial", bootstrap=0)
    assert per_trial.pairwise["n"].iloc[0] == 24 * 6


def test_null_ratings_reject_at_about_the_nominal_rate():
    """Equal condition means: the Wilcoxon tests reject about 5 % of the time, Holm rarely at all."""
    p, holm_any = [], []
    for seed in range(40):
        df = simulate_rating({"A": 50.0, "B": 50.0, "C": 50.0}, n_participants=12, n_pages=3, reference=None,
                             anchor=None, seed=300 + seed)
        res = analyze_rating(df, bootstrap=0)
        p += res.pairwise["p_value"].tolist()
        holm_any.append(bool((res.pairwise["p_adjusted"] < 0.05).any()))
    assert np.mean(np.asarray(p) < 0.05) <= 0.1
    assert np.mean(holm_any) <= 0.15


def test_mixed_scales_are_refused():
    a = simulate_rating(n_participants=2, n_pages=1)
    b = simulate_rating(n_participants=2, n_pages=1, scale="likert7").assign(participant_id=lambda d: "L" + d.participant_id)
    with pytest.raises(ParadigmAnalysisError, match="mix rating scales"):
        analyze_rating(pd.concat([a, b], ignore_index=True))
