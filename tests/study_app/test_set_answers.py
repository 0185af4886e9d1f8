"""Answers to set-based trials: what the schemas accept and refuse, and that the export rows they
become are exactly what the analysis reads (simulated participants through plan_sets, the rows,
and the analysis loaders and statistics, end to end)."""

from __future__ import annotations

import random

import pandas as pd
import pytest

from analysis.paradigm_load import load_preference, load_ranking, load_rating
from analysis.preference import analyze_preference
from analysis.ranking import analyze_ranking
from analysis.rating import analyze_rating
from study_app.manifest import SetClip, TrialSet
from study_app.set_answers import SetAnswerError, answer_schema, export_rows, validate_answer
from study_app.sets import plan_sets

LABELS = ("abrupt", "calm", "expansive")
RANK = {"response": "rank", "believability": True}


def ranking_sets() -> list[TrialSet]:
    out = []
    for b in ("b1", "b2"):
        for i, lab in enumerate(LABELS):
            other = LABELS[(i + 1) % 3]
            out.append(TrialSet(f"{b}-{lab}", b, "test", "intent_ranking",
                                (SetClip(f"{b}-{lab}", "label", lab), SetClip(f"{b}-g", "generic", "generic"),
                                 SetClip(f"{b}-{other}", "mismatch", other)), lab))
    return out


@pytest.mark.parametrize(("paradigm", "settings", "answer", "words"), [
    ("intent_ranking", RANK, {"order": [0, 0, 1], "believability": [1, 2, 3]}, "order"),
    ("intent_ranking", RANK, {"order": [0, 2, 1]}, "'believability' is a required property"),
    ("intent_ranking", RANK, {"order": [0, 2, 1], "believability": [1, 9, 3]}, "believability.1"),
    ("intent_ranking", {"response": "best"}, {"best": 3}, "best: 3 is greater than the maximum of 2"),
    ("pairwise_preference", {"scale": "2afc"}, {"choice": 0}, "choice: 0 is not one of [-1, 1]"),
    ("pairwise_preference", {"scale": "5level", "reasons": ["smoother"]},
     {"choice": 2, "reasons": ["faster"]}, "reasons.0"),
    ("rating", {"scale": "slider100"}, {"ratings": [10, 120, 30]}, "ratings.1"),
    ("rating", {"scale": "likert7"}, {"ratings": [1, 2.5, 3]}, "ratings.1"),
    ("rating", {"scale": "slider100"}, {"ratings": [1, 2, 3], "extra": 1}, "Additional properties"),
])
def test_answers_outside_the_schema_are_refused_by_field(paradigm: str, settings: dict, answer: dict,
                                                          words: str) -> None:
    with pytest.raises(SetAnswerError) as e:
        validate_answer(paradigm, settings, 3, answer)
    assert words in str(e.value)


def test_a_valid_answer_passes_and_the_schema_is_json() -> None:
    import json

    assert validate_answer("intent_ranking", RANK, 3, {"order": [2, 0, 1], "believability": [7, 1, 4]})
    assert validate_answer("pairwise_preference", {"scale": "5level"}, 2, {"choice": 0})
    json.dumps(answer_schema("rating", {"scale": "likert5"}, 4))


def _simulate(paradigm: str, sets: list[TrialSet], settings: dict, n: int, answer) -> pd.DataFrame:  # noqa: ANN001
    rows = []
    for slot in range(n):
        rng = random.Random(slot)
        for t in plan_sets(sets, slot, seed=slot, n_practice=0):
            a = validate_answer(paradigm, settings, len(t.shown), answer(t, rng))
            rows += export_rows(f"p{slot}", "main", t, paradigm, settings, a, rt_ms=2000)
    return pd.DataFrame(rows)


def test_ranking_rows_are_the_analysis_table_and_recover_a_preference_for_the_label() -> None:
    def answer(t, rng):  # noqa: ANN001, ANN202 - the label's clip first 80 % of the time
        pos = list(range(len(t.shown)))
        rng.shuffle(pos)
        label = next(i for i, c in enumerate(t.shown) if c.role == "label")
        if rng.random() < 0.8:
            pos.remove(label)
            pos.insert(0, label)
        return {"order": pos, "believability": [rng.randint(1, 7) for _ in t.shown]}

    table = _simulate("intent_ranking", ranking_sets(), RANK, 12, answer)
    loaded = load_ranking(table)
    assert len(loaded) == 12 * 6 * 3
    res = analyze_ranking(table, bootstrap=50)
    overall = res.first[res.first["label"] == "all"].iloc[0]
    assert overall["rate"] > 0.6 and overall["p_value"] < 1e-6


def test_preference_and_rating_rows_are_the_analysis_tables() -> None:
    pref = [TrialSet("b-x-vs-y", "b", "test", "pairwise_preference",
                     (SetClip("x1", "condition", "x"), SetClip("y1", "condition", "y")))]
    settings = {"scale": "5level", "reasons": ["smoother"], "question": "Which is more natural?"}

    def prefer_y(t, rng):  # noqa: ANN001, ANN202 - y preferred wherever it is shown
        y_left = t.shown[0].condition == "y"
        return {"choice": rng.choice([1, 2]) * (-1 if y_left else 1), "reasons": ["smoother"]}

    table = _simulate("pairwise_preference", pref, settings, 20, prefer_y)
    assert set(table["left_condition"]) == {"x", "y"}  # the sides alternate over slots
    load_preference(table)
    res = analyze_preference(table, bootstrap=20)
    strengths = res.strengths.set_index("condition")["log_strength"]
    assert strengths["y"] > strengths["x"]

    rating = [TrialSet("b-rating", "b", "test", "rating",
                       (SetClip("c1", "condition", "paper"), SetClip("c2", "condition", "refined"),
                        SetClip("c2", "reference", "refined"), SetClip("c3", "anchor", "jerky")))]

    def rate(t, rng):  # noqa: ANN001, ANN202
        means = {"paper": 50, "refined": 80, "jerky": 15}
        return {"ratings": [min(100, max(0, means[c.condition] + rng.gauss(0, 5))) for c in t.shown]}

    table = _simulate("rating", rating, {"scale": "slider100"}, 10, rate)
    loaded = load_rating(table)
    assert loaded["is_reference"].sum() == 10 and loaded["is_anchor"].sum() == 10
    res = analyze_rating(table, bootstrap=20)
    assert "refined" in set(res.conditions["condition"])


def test_paradigm_defaults_are_one_copy_the_design_table_and_the_app_share() -> None:
    """A design that gives no settings gets exactly common.vocabulary's defaults, and the app
    completes a manifest's or a stored trial's settings with the same values (they were typed
    twice: the design table and study_app/blocks.public_settings)."""
    from common.vocabulary import PARADIGM_DEFAULTS, paradigm_settings
    from stimuli.paradigms import PARADIGM_TABLES

    for paradigm, table in PARADIGM_TABLES.items():
        given = {"labels": ["a", "b"]} if paradigm == "intent_ranking" else {}
        parsed = table.parse(given)
        for key, default in PARADIGM_DEFAULTS[paradigm].items():
            got = parsed[key]
            assert (list(got) if isinstance(got, (list, tuple)) else got) == (
                list(default) if isinstance(default, (list, tuple)) else default), (paradigm, key)
        assert paradigm_settings(paradigm, {}) == PARADIGM_DEFAULTS[paradigm]
        assert paradigm_settings(paradigm, {"question": "Q?"})["question"] == "Q?"


def test_a_manifest_without_settings_gets_the_defaults_and_the_page_sees_no_hidden_ones() -> None:
    from common.vocabulary import PARADIGM_DEFAULTS, PARTICIPANT_SETTINGS
    from study_app.blocks import public_settings

    shown = public_settings("rating", {"reference": "refined", "anchors": ["jerky"], "scale": "likert5"})
    assert shown == {"question": PARADIGM_DEFAULTS["rating"]["question"], "scale": "likert5"}
    shown = public_settings("intent_ranking", {"labels": ["abrupt", "calm"], "mismatched": 2})
    assert set(shown) == set(PARTICIPANT_SETTINGS["intent_ranking"])
    assert shown["response"] == "rank" and shown["believability"] is False
    # a stored trial whose settings lack the scale still gets a schema (the defaults' scale)
    schema = answer_schema("pairwise_preference", {}, 2)
    assert schema["properties"]["choice"]["enum"] == [-2, -1, 0, 1, 2]
