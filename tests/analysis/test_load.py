"""Loading: validation errors name column, line and cause; correctness is recomputed."""

from __future__ import annotations

import pandas as pd
import pytest
from analysis_handmade import attention, catch, frame, row

from analysis.load import REQUIRED_COLUMNS, ResponseDataError, load_responses
from analysis.simulate import simulate_responses


def write(tmp_path, df: pd.DataFrame, name: str = "responses.csv"):
    p = tmp_path / name
    df.to_csv(p, index=False)
    return p


def test_simulated_export_round_trips_through_csv(tmp_path):
    raw = simulate_responses(n_participants=5, n_test_trials=12)
    a = load_responses(write(tmp_path, raw))
    b = load_responses(raw)
    pd.testing.assert_frame_equal(a, b)
    # Loading a loaded frame changes nothing (the dashboard may pass either).
    c = load_responses(a.copy())
    pd.testing.assert_frame_equal(a, c)
    assert list(a.columns[: len(REQUIRED_COLUMNS)]) == list(REQUIRED_COLUMNS)


def test_missing_column_is_named(tmp_path):
    df = frame([row()]).drop(columns=["rt_ms"])
    with pytest.raises(ResponseDataError, match=r"responses\.csv: column 'rt_ms'.*missing required column") as e:
        load_responses(write(tmp_path, df))
    assert e.value.column == "rt_ms"


def test_bad_dimension_code_names_the_csv_line(tmp_path):
    df = frame([row(), row(), row(true_dimension="speed")])
    with pytest.raises(ResponseDataError) as e:
        load_responses(write(tmp_path, df))
    # header is line 1, so the third data row is line 4
    assert e.value.column == "true_dimension" and e.value.rows == [4]
    assert "line 4" in str(e.value) and "'speed'" in str(e.value) and "oac" in str(e.value)


@pytest.mark.parametrize(("column", "value", "needle"), [
    ("true_direction", "2", "direction must be +1 or -1"),
    ("response_direction", "up", "direction must be +1 or -1"),
    ("rt_ms", "fast", "must be a number"),
    ("rt_ms", "-5", "must be >= 0"),
    ("kind", "warmup", "must be one of test, catch, practice, attention"),
    ("swapped", "yes", "boolean must be 0 or 1"),
    ("left_role", "C", "must be one of A, B"),
    ("trial_index", "1.5", "must be an integer"),
    ("watch_coverage", "1.5", "must be <= 1"),
    ("participant_status", "gone", "must be one of"),
])
def test_bad_values_are_rejected_with_column_and_cause(tmp_path, column, value, needle):
    df = frame([row(), row(**{column: value})])
    with pytest.raises(ResponseDataError) as e:
        load_responses(write(tmp_path, df))
    assert e.value.column == column
    assert e.value.rows == [3]
    assert needle in str(e.value)


def test_dataframe_errors_name_index_labels():
    df = frame([row(), row(rt_ms="n/a")])
    df.index = [10, 11]
    with pytest.raises(ResponseDataError, match=r"<DataFrame>: column 'rt_ms', row 11: must be a number"):
        load_responses(df)


def test_direction_without_dimension_and_catch_with_truth_are_errors():
    with pytest.raises(ResponseDataError, match="no difference"):
        load_responses(frame([row(response_dimension="", response_direction=1)]))
    with pytest.raises(ResponseDataError, match="catch and attention trials have no true dimension"):
        load_responses(frame([catch("P1") | {"true_dimension": "spc", "true_direction": 1}]))


def test_stored_correct_that_disagrees_is_an_error():
    # Answer spc -1 to a spc +1 change, but the export claims it is correct.
    df = frame([row(), row(response_direction=-1, correct=1, correct_dimension=1)])
    with pytest.raises(ResponseDataError) as e:
        load_responses(df)
    assert e.value.column == "correct" and e.value.rows == [1]
    assert "recomputed" in str(e.value)


def test_correct_is_recomputed_for_every_kind():
    df = load_responses(frame([
        row(response_dimension="spc", response_direction=1),            # right
        row(response_dimension="spc", response_direction=-1),           # dimension only
        row(response_dimension="tmp", response_direction=1),            # wrong
        catch("P1"),                                                    # "no difference": right
        catch("P1", "pwr", 1),                                          # false alarm
        attention("P1", "spc", 1),                                      # as instructed
        attention("P1", "spc", -1),                                     # wrong direction
    ]))
    assert df["correct"].tolist() == [1, 0, 0, 1, 0, 1, 0]
    assert df["correct_dimension"].tolist() == [1, 1, 0, 1, 0, 1, 1]
    assert df["answer"].tolist() == ["spc+1", "spc-1", "tmp+1", "none", "pwr+1", "spc+1", "spc-1"]


def test_video_failed_rows_are_dropped_and_counted():
    df = load_responses(frame([row(), row(video_failed=1, response_dimension="", response_direction="", rt_ms="")]))
    assert len(df) == 1 and df.attrs["video_failed_dropped"] == 1


def test_swapped_pair_must_have_flipped_direction():
    # Manifest pair p: A=neutral, B=modified, direction +1. Shown swapped, the direction must be -1.
    ok = frame([row(pair_id="p", clip_a="n", clip_b="m", true_direction=1),
                row(pair_id="p", clip_a="m", clip_b="n", swapped=1, true_direction=-1, response_direction=-1)])
    loaded = load_responses(ok)
    assert loaded["manifest_direction"].tolist() == [1, 1]
    bad = frame([row(pair_id="p", clip_a="n", clip_b="m", true_direction=1),
                 row(pair_id="p", clip_a="m", clip_b="n", swapped=1, true_direction=1)])
    with pytest.raises(ResponseDataError, match="swapped.*not the manifest direction flipped"):
        load_responses(bad)


def test_duplicate_trial_ids_are_rejected():
    with pytest.raises(ResponseDataError, match="duplicate trial_id"):
        load_responses(frame([row(trial_id="x"), row(trial_id="x")]))


def test_contract_only_export_infers_options(tmp_path):
    df = frame([row(), catch("P1")])[list(REQUIRED_COLUMNS)]
    loaded = load_responses(write(tmp_path, df))
    assert loaded["n_options"].tolist() == [13, 13]
    assert (loaded["participant_status"] == "completed").all()
    df12 = frame([row(), row()])[list(REQUIRED_COLUMNS)]
    assert load_responses(df12)["n_options"].tolist() == [12, 12]


def test_unreadable_file(tmp_path):
    with pytest.raises(ResponseDataError, match="database URL"):
        load_responses("postgresql://host/db")
    with pytest.raises(ResponseDataError, match="file not found"):
        load_responses(tmp_path / "nope.csv")
    p = tmp_path / "empty.csv"
    p.write_text("")
    with pytest.raises(ResponseDataError, match="not a readable CSV"):
        load_responses(p)


def test_typed_dataframe_from_a_database_export_is_accepted():
    # export_dataframe may give Python objects: booleans, None for empty cells, floats for ints.
    raw = simulate_responses(n_participants=3, n_test_trials=6, seed=9)
    typed = raw.copy()
    typed["swapped"] = typed["swapped"].astype(bool)
    typed["video_failed"] = typed["video_failed"].astype(bool)
    for col in ("true_direction", "response_direction", "expected_direction", "magnitude",
                "true_dimension", "response_dimension", "expected_dimension", "correct", "correct_dimension"):
        typed[col] = typed[col].map(lambda v: None if v == "" else v)
    typed["true_direction"] = pd.to_numeric(typed["true_direction"]).astype(float)  # 1.0 / -1.0 / NaN
    typed["rt_ms"] = typed["rt_ms"].astype(float)
    pd.testing.assert_frame_equal(load_responses(typed), load_responses(raw))


def test_csv_parsed_with_pandas_defaults_loads_like_the_file(tmp_path):
    # study_app.export.export_dataframe parses the CSV text with pandas' default dtypes (NaN, floats).
    p = write(tmp_path, simulate_responses(n_participants=4, n_test_trials=12, seed=8, video_failed_rate=0.1))
    parsed = pd.read_csv(p, dtype={"external_id": "string", "participant_id": "string", "trial_id": "string",
                                   "pair_id": "string"})
    pd.testing.assert_frame_equal(load_responses(parsed), load_responses(p))


def _v2(tmp_path, **cells):
    """The simulated export with the schema-2 columns, some cells overridden (column -> {row: value})."""
    df = simulate_responses(n_participants=2, n_test_trials=6, seed=4)
    df["rt_shown_ms"] = df["rt_ms"] + 4000
    df["visible_a"], df["visible_b"] = 1.0, 0.5
    df["q_videos_ok"], df["demo_age"], df["q_comments"] = 1, 30, 'he said "no", then\nleft'
    df["preflight"] = '{"clip_played":true,"viewport_width":800}'
    for col, changes in cells.items():
        df[col] = df[col].astype(object)
        for i, v in changes.items():
            df.loc[i, col] = v
    return write(tmp_path, df)


def test_schema_2_columns_are_typed_and_optional(tmp_path):
    df = load_responses(_v2(tmp_path))
    assert df["rt_shown_ms"].dtype == float and df["visible_b"].eq(0.5).all()
    assert str(df["q_videos_ok"].dtype) == "Int64" and df["demo_age"].eq(30).all()
    assert df["q_comments"].iloc[0] == 'he said "no", then\nleft'
    old = load_responses(write(tmp_path, simulate_responses(n_participants=2, n_test_trials=6, seed=4), "old.csv"))
    assert old["rt_shown_ms"].isna().all() and (old["user_agent"] == "").all() and old["q_videos_ok"].isna().all()


@pytest.mark.parametrize(("cells", "message"), [
    ({"visible_a": {2: 1.5}}, "column 'visible_a', line 4: must be <= 1"),
    ({"rt_shown_ms": {0: "soon"}}, "column 'rt_shown_ms', line 2: must be a number"),
    ({"q_videos_ok": {1: "maybe"}}, "column 'q_videos_ok', line 3: a boolean must be 0 or 1"),
    ({"demo_age": {3: 30.5}}, "column 'demo_age', line 5: must be an integer"),
    ({"preflight": {0: "[1, 2]"}}, "column 'preflight', line 2: must be empty or a JSON object"),
])
def test_malformed_schema_2_cells_are_named(tmp_path, cells, message):
    with pytest.raises(ResponseDataError, match=message.replace("(", r"\(")):
        load_responses(_v2(tmp_path, **cells))
