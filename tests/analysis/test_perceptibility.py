"""Recognition against perceptibility: the join with the stimulus set's pairs table, the rank
correlation, the pairs-table checks and the report section."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy.stats import spearmanr

from analysis.load import load_responses
from analysis.perceptibility import PairTableError, load_pairs, recognition_vs_perceptibility
from analysis.report import analyze
from analysis.simulate import simulate_responses

PROBS = {"oac": 0.9, "spc": 0.8, "tmp": 0.6, "flt": 0.15, "pwr": 0.2, "rep": 0.7}


@pytest.fixture(scope="module")
def export() -> pd.DataFrame:
    return simulate_responses(n_participants=30, probabilities=PROBS, seed=5)


def pairs_table(df: pd.DataFrame) -> pd.DataFrame:
    """A pairs table whose changed share grows with the dimension's simulated recognition."""
    tests = df[(df["kind"] == "test") & (df["true_dimension"] != "")]
    pairs = tests.groupby("pair_id")["true_dimension"].first().reset_index()
    pairs = pairs.rename(columns={"true_dimension": "dimension"})
    rng = np.random.default_rng(0)
    pairs["changed_fraction"] = [PROBS[d] * 0.05 * (1 + 0.05 * rng.standard_normal()) for d in pairs["dimension"]]
    pairs["image_diff"] = pairs["changed_fraction"] / 4
    pairs["wrist_speed_diff"] = np.nan  # not measured: empty in the table
    pairs["hand_size_change"] = 0.0
    return pairs


def test_rates_per_pair_and_the_rank_correlation(export: pd.DataFrame) -> None:
    data = load_responses(export)
    pairs = pairs_table(export)
    res = recognition_vs_perceptibility(data, pairs)
    tests = data[(data["kind"] == "test") & (data["true_dimension"] != "")]
    one = res.pairs.iloc[0]
    mine = tests[tests["pair_id"] == one["pair_id"]]
    assert one["n"] == len(mine) and one["strict_rate"] == pytest.approx(mine["correct"].mean())
    row = res.correlations[(res.correlations["figure"] == "changed_fraction")
                           & (res.correlations["scope"] == "all")].iloc[0]
    expected = spearmanr(res.pairs["changed_fraction"], res.pairs["strict_rate"])
    assert row["rho"] == pytest.approx(expected[0]) and row["rho"] > 0.5 and row["p_value"] < 0.01
    # a figure without variation or without values gives no correlation rather than a number
    flat = res.correlations[res.correlations["figure"].isin(["hand_size_change", "wrist_speed_diff"])]
    assert flat["rho"].isna().all()
    assert res.unmatched == () and "rho = +" in res.summary()


def test_pairs_missing_from_the_table_are_reported(export: pd.DataFrame) -> None:
    pairs = pairs_table(export).iloc[2:]
    res = recognition_vs_perceptibility(load_responses(export), pairs)
    assert len(res.unmatched) == 2 and "2 test pairs not in the pairs table" in res.summary()


def test_a_bad_pairs_table_is_refused_with_its_line(tmp_path: Path, export: pd.DataFrame) -> None:
    p = tmp_path / "pairs.csv"
    pairs_table(export).drop(columns=["image_diff"]).to_csv(p, index=False)
    with pytest.raises(PairTableError, match="missing column.*image_diff"):
        load_pairs(p)
    t = pairs_table(export).astype({"changed_fraction": object})
    t.loc[1, "changed_fraction"] = "lots"
    t.to_csv(p, index=False)
    with pytest.raises(PairTableError, match=r"line 3: changed_fraction = 'lots' is not a number"):
        load_pairs(p)
    t = pd.concat([pairs_table(export).iloc[:2], pairs_table(export).iloc[:1]])
    with pytest.raises(PairTableError, match="listed twice"):
        load_pairs(t)


def test_the_report_gets_the_section_tables_and_figure(tmp_path: Path, export: pd.DataFrame) -> None:
    res = analyze(export, tmp_path / "r", bootstrap=0, mixed=False, pairs=load_pairs(pairs_table(export)))
    assert res.perceptibility is not None
    for f in ("perceptibility.csv", "perceptibility_correlations.csv", "figures/perceptibility.png"):
        assert (tmp_path / "r" / f).is_file(), f
    assert "Recognition against perceptibility" in (tmp_path / "r" / "report.html").read_text()
    plain = analyze(export, tmp_path / "plain", bootstrap=0, mixed=False)
    assert plain.perceptibility is None and not (tmp_path / "plain" / "perceptibility.csv").exists()
