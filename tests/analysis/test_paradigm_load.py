"""The intent_ranking, pairwise_preference and rating tables: what is accepted, what is refused and how it is said."""

from __future__ import annotations

import pandas as pd
import pytest

from analysis.load import ResponseDataError
from analysis.paradigm_load import (
    LOADERS,
    PREFERENCE_COLUMNS,
    RANKING_COLUMNS,
    RATING_COLUMNS,
    ROLES,
    load_preference,
    load_ranking,
    load_rating,
)
from analysis.simulate_paradigms import simulate_preference, simulate_ranking, simulate_rating
from common.vocabulary import PARADIGMS, SET_ROLES


@pytest.fixture(scope="module")
def ranking() -> pd.DataFrame:
    return simulate_ranking(n_participants=3, trials_per_label=1, best_fraction=0.5,
                            believability={"label": 5, "generic": 4, "mismatch": 3})


@pytest.fixture(scope="module")
def preference() -> pd.DataFrame:
    return simulate_preference(n_participants=3, trials_per_pair=1, scale="5level")


@pytest.fixture(scope="module")
def rating() -> pd.DataFrame:
    return simulate_rating(n_participants=3, n_pages=2)


def test_every_loader_is_a_paradigm_of_the_vocabulary():
    assert set(LOADERS) <= set(PARADIGMS) and PARADIGMS[0] == "dimension_choice"
    assert set(ROLES) <= set(SET_ROLES)  # intent_ranking's roles are the trial sets' roles


def test_simulated_tables_load_with_the_contract_columns_first(ranking, preference, rating):
    for load, df, cols in ((load_ranking, ranking, RANKING_COLUMNS), (load_preference, preference, PREFERENCE_COLUMNS),
                           (load_rating, rating, RATING_COLUMNS)):
        out = load(df)
        assert list(out.columns[:len(cols)]) == list(cols)
        assert len(out) == len(df)
        assert load(out) is out  # an already validated table is not checked again
    r = load_ranking(ranking)
    assert r["rank"].dtype == "Int64" and r["best"].dtype == bool
    assert r.loc[r["response"] == "best", "rank"].isna().all()
    assert (r["chance"] == 1 / 4).all()
    assert load_rating(rating)["score"].between(0, 100).all()


def test_a_csv_file_reports_line_numbers(ranking, tmp_path):
    bad = ranking.astype(str).copy()
    bad.loc[2, "role"] = "boss"
    path = tmp_path / "ranking.csv"
    bad.to_csv(path, index=False)
    with pytest.raises(ResponseDataError, match=r"ranking.csv: column 'role', line 4: must be one of label, generic, "
                                                 r"mismatch \(got 'boss'\)"):
        load_ranking(path)


def test_missing_columns_are_named(ranking, preference, rating):
    with pytest.raises(ResponseDataError, match="missing required column.*'label'.*of the intent_ranking table"):
        load_ranking(ranking.drop(columns=["label"]))
    with pytest.raises(ResponseDataError, match="'scale'"):
        load_preference(preference.drop(columns=["scale"]))
    with pytest.raises(ResponseDataError, match="'is_reference'"):
        load_rating(rating.drop(columns=["is_reference"]))
    # the columns a study may not collect can be left out
    assert load_ranking(ranking.drop(columns=["believability", "rt_ms"]))["believability"].isna().all()
    assert (load_preference(preference.drop(columns=["reasons"]))["n_reasons"] == 0).all()


def test_the_wrong_paradigm_is_refused(ranking):
    with pytest.raises(ResponseDataError, match="column 'paradigm'.*must be 'pairwise_preference'"):
        load_preference(ranking.assign(paradigm="intent_ranking", question="q", left_condition="a",
                                       right_condition="b", left_clip_id="x", right_clip_id="y", scale="2afc",
                                       choice=1, reasons=""))


def _ranked_trial(ranking: pd.DataFrame) -> tuple[pd.DataFrame, pd.Index]:
    df = ranking.copy()
    ranked = df[df["response"] == "rank"]
    first = ranked.iloc[0]
    rows = df.index[(df["participant_id"] == first["participant_id"]) & (df["trial_index"] == first["trial_index"])]
    return df, rows


def test_ranking_trial_rules(ranking):
    df, rows = _ranked_trial(ranking)
    bad = df.copy()
    bad.loc[rows[0], "rank"] = bad.loc[rows[1], "rank"]
    with pytest.raises(ResponseDataError, match="column 'rank'.*the ranks of a trial must be 1..K"):
        load_ranking(bad)
    bad = df.copy()
    lab = bad.loc[rows][bad.loc[rows, "role"] == "label"].index[0]
    other = [r for r in rows if bad.loc[r, "role"] == "mismatch"][0]
    bad.loc[other, "role"] = "label"
    with pytest.raises(ResponseDataError, match="column 'role'.*exactly one clip of role 'label'"):
        load_ranking(bad)
    # a best-only trial without the label's clip: refused as a test trial, accepted as an attention trial
    best = df[df["response"] == "best"].iloc[0]
    trial = df.index[(df["participant_id"] == best["participant_id"]) & (df["trial_index"] == best["trial_index"])]
    keep = [r for r in trial if df.loc[r, "role"] != "label"]
    no_label = df.drop(index=[r for r in trial if r not in keep])
    no_label.loc[keep, "best"] = [1] + [0] * (len(keep) - 1)
    with pytest.raises(ResponseDataError, match="column 'role'.*a test or practice trial has exactly one clip"):
        load_ranking(no_label)
    no_label.loc[keep, "kind"] = "attention"
    assert (load_ranking(no_label)["kind"] == "attention").sum() == len(keep)
    bad = df.copy()
    bad.loc[lab, "condition"] = "generic"
    with pytest.raises(ResponseDataError, match="column 'condition'.*role 'generic' and condition 'generic'"):
        load_ranking(bad)
    bad = df.copy()
    bad.loc[rows, "best"] = 0
    with pytest.raises(ResponseDataError, match="column 'best'.*exactly one clip of a trial is best"):
        load_ranking(bad)
    bad = df.copy()
    bad.loc[rows[1], "position"] = bad.loc[rows[0], "position"]
    with pytest.raises(ResponseDataError, match="column 'position'.*two clips at the same position"):
        load_ranking(bad)
    bad = df.copy()
    bad.loc[rows[0], "label"] = "other"
    with pytest.raises(ResponseDataError, match="column 'label'.*differs between the rows of one trial"):
        load_ranking(bad)
    bad = df.copy()
    bad.loc[rows[0], "believability"] = "8"
    with pytest.raises(ResponseDataError, match=f"column 'believability', row {rows[0]}: must be <= 7"):
        load_ranking(bad)
    bad = pd.concat([df, df.loc[[rows[0]]]], ignore_index=True)
    with pytest.raises(ResponseDataError, match="the same clip twice in one trial"):
        load_ranking(bad)


def test_best_only_trials_have_no_rank(ranking):
    df = ranking.copy()
    row = df.index[df["response"] == "best"][0]
    df.loc[row, "rank"] = "1"
    with pytest.raises(ResponseDataError, match=f"column 'rank', row {row}: must be empty when response is 'best'"):
        load_ranking(df)


def test_preference_values(preference):
    bad = preference.copy()
    bad.loc[1, "choice"] = 3
    with pytest.raises(ResponseDataError, match="column 'choice', row 1: must be <= 2"):
        load_preference(bad)
    bad = preference.assign(scale="2afc")
    zero = bad.index[bad["choice"] == 0][0]
    with pytest.raises(ResponseDataError, match=rf"column 'choice', row.* {zero}.*on the 2afc scale must be one of -1, \+1"):
        load_preference(bad)
    bad = preference.copy()
    bad.loc[2, "right_condition"] = bad.loc[2, "left_condition"]
    with pytest.raises(ResponseDataError, match="row 2: a test trial compares two different conditions"):
        load_preference(bad)
    bad = pd.concat([preference, preference.iloc[[0]]], ignore_index=True)
    with pytest.raises(ResponseDataError, match=f"column 'trial_index', rows 0, {len(preference)}: two rows for one trial"):
        load_preference(bad)
    ok = preference.copy()
    ok.loc[0, "reasons"] = "smooth;timing; "
    assert load_preference(ok).loc[0, "n_reasons"] == 2


def test_rating_values(rating):
    bad = rating.copy()
    bad.loc[0, "rating"] = 101
    with pytest.raises(ResponseDataError, match="column 'rating', row 0: outside its scale"):
        load_rating(bad)
    bad = rating.assign(scale="likert5", rating=3.0)
    bad.loc[4, "rating"] = 2.5
    with pytest.raises(ResponseDataError, match="row 4: a Likert rating must be an integer"):
        load_rating(bad)
    with pytest.raises(ResponseDataError, match="column 'scale'.*slider100 or likertK"):
        load_rating(rating.assign(scale="stars"))
    # the hidden reference repeats a condition's clip: accepted once per trial, and only as the reference
    trial = rating.index[(rating["participant_id"] == "P000") & (rating["trial_index"] == 0)]
    ref = [r for r in trial if rating.loc[r, "is_reference"] == 1][0]
    copied = [r for r in trial if rating.loc[r, "condition"] == rating.loc[ref, "condition"] and r != ref][0]
    assert rating.loc[ref, "clip_id"] == rating.loc[copied, "clip_id"]
    loaded = load_rating(rating)
    assert loaded.loc[ref, "rated_as"] == "natural (hidden reference)" and loaded.loc[copied, "rated_as"] == "natural"
    bad = rating.copy()
    bad.loc[ref, "is_reference"] = 0
    with pytest.raises(ResponseDataError, match="column 'clip_id'.*the same clip twice in one trial"):
        load_rating(bad)
    bad = rating.copy()
    other = [r for r in trial if rating.loc[r, "condition"] == "A"][0]
    bad.loc[other, "is_reference"] = 1
    with pytest.raises(ResponseDataError, match="column 'is_reference'.*at most one hidden reference per trial"):
        load_rating(bad)
    bad = rating.copy()
    anchor = [r for r in trial if rating.loc[r, "is_anchor"] == 1][0]
    bad.loc[anchor, "is_anchor"] = 0
    with pytest.raises(ResponseDataError, match="column 'is_anchor'.*an anchor in every trial or in none"):
        load_rating(bad)
    bad = rating.astype({"is_anchor": object})
    bad.loc[0, "is_anchor"] = "maybe"
    with pytest.raises(ResponseDataError, match="column 'is_anchor', row 0: a boolean must be 0/1 or true/false"):
        load_rating(bad)
    likert = load_rating(rating.assign(scale="likert5", rating=5))
    assert (likert["score"] == 100).all()
