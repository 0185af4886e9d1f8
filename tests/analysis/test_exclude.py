"""Exclusion rules on hand-made participants, and their validation."""

from __future__ import annotations

import pandas as pd
import pytest
from analysis_handmade import attention, catch, frame, row

from analysis.exclude import (
    ExclusionRules,
    ExclusionRulesError,
    apply_exclusions,
    participant_flags,
)


def participant(pid: str, *, catch_right: int = 4, catch_n: int = 4, attention_ok: bool = True,
                fast: int = 0, n_test: int = 8, status: str = "completed") -> list[dict]:
    rows = [row(participant_id=pid, participant_status=status, rt_ms=500 if i < fast else 2500)
            for i in range(n_test)]
    rows += [catch(pid, participant_status=status) for _ in range(catch_right)]
    rows += [catch(pid, "spc", 1, participant_status=status) for _ in range(catch_n - catch_right)]
    rows.append(attention(pid, "spc", 1 if attention_ok else -1, participant_status=status))
    return rows


@pytest.fixture
def study():
    return frame(
        participant("good")
        + participant("halfcatch", catch_right=2)           # 2/4 = 0.5: not below 0.5, kept
        + participant("badcatch", catch_right=1)            # 1/4 < 0.5
        + participant("inattentive", attention_ok=False)    # 0/1 < 1.0
        + participant("speeder", fast=3)                    # 3/8 = 0.375 > 0.25
        + participant("twofast", fast=2)                    # 2/8 = 0.25: not more than 0.25, kept
        + participant("quit", status="abandoned")
        + participant("everything", catch_right=0, attention_ok=False, fast=8, status="returned")
    )


def test_default_rules_exclude_the_right_people_for_the_right_reasons(study):
    res = apply_exclusions(study, ExclusionRules())
    assert set(res.excluded_ids) == {"badcatch", "inattentive", "speeder", "quit", "everything"}
    assert set(res.kept["participant_id"]) == {"good", "halfcatch", "twofast"}
    reasons = {(r.participant_id, r.reason) for r in res.log.itertuples()}
    assert reasons == {("badcatch", "catch"), ("inattentive", "attention"), ("speeder", "speeder"),
                       ("quit", "incomplete"), ("everything", "incomplete"), ("everything", "catch"),
                       ("everything", "attention"), ("everything", "speeder")}
    detail = res.log.set_index(["participant_id", "reason"]).loc[("badcatch", "catch"), "detail"]
    assert "1/4" in detail and "25%" in detail
    assert res.kept["speeder"].sum() == 2  # twofast's two fast test trials are flagged, not dropped
    assert list(res.log.columns) == ["participant_id", "reason", "detail"]


def test_zero_disables_and_thresholds_move(study):
    off = ExclusionRules(min_catch_accuracy=0, min_attention_accuracy=0, max_speeder_fraction=1.0,
                         require_complete=False)
    assert apply_exclusions(study, off).excluded_ids == ()
    strict = ExclusionRules(min_catch_accuracy=0.75, max_speeder_fraction=0.2)
    ids = set(apply_exclusions(study, strict).excluded_ids)
    assert {"halfcatch", "twofast"} <= ids
    floor = ExclusionRules(rt_floor_ms=400)  # the 500 ms trials are no longer speeder trials
    assert "speeder" not in apply_exclusions(study, floor).excluded_ids


def test_flags_table_gives_the_figures(study):
    f = participant_flags(study)
    assert f.loc["halfcatch", "catch_accuracy"] == 0.5
    assert f.loc["speeder", "speeder_fraction"] == pytest.approx(3 / 8)
    assert f.loc["good", "excluded"] is False or not f.loc["good", "excluded"]
    assert f.loc["everything", "reasons"] == "incomplete;catch;attention;speeder"


def test_from_mapping_validates_names_and_ranges():
    r = ExclusionRules.from_mapping({"min_catch_accuracy": 0.6, "require_complete": False, "rt_floor_ms": 500})
    assert (r.min_catch_accuracy, r.require_complete, r.rt_floor_ms) == (0.6, False, 500)
    with pytest.raises(ExclusionRulesError, match="unknown exclusion rule.*min_catch_acuracy"):
        ExclusionRules.from_mapping({"min_catch_acuracy": 0.5})
    with pytest.raises(ExclusionRulesError, match=r"max_speeder_fraction: must be a number in \[0, 1\], got 1.5"):
        ExclusionRules.from_mapping({"max_speeder_fraction": 1.5})
    with pytest.raises(ExclusionRulesError, match=r"rt_floor_ms: must be a number in \[0, 600000\], got -1"):
        ExclusionRules.from_mapping({"rt_floor_ms": -1})
    with pytest.raises(ExclusionRulesError, match="require_complete: must be true or false"):
        ExclusionRules.from_mapping({"require_complete": "yes"})
    with pytest.raises(ExclusionRulesError, match="must be a number"):
        ExclusionRules.from_mapping({"min_catch_accuracy": "high"})


def test_from_study_config_reads_only_the_exclusions_table(tmp_path):
    p = tmp_path / "study.toml"
    p.write_text('[study]\nname = "x"\nmin_catch_accuracy = 0.9\n\n[exclusions]\nrt_floor_ms = 650\n'
                 "require_complete = false\n")
    r = ExclusionRules.from_study_config(p)
    assert r == ExclusionRules(rt_floor_ms=650, require_complete=False)
    q = tmp_path / "none.toml"
    q.write_text('[study]\nname = "y"\n')
    assert ExclusionRules.from_study_config(q) == ExclusionRules()
    bad = tmp_path / "bad.toml"
    bad.write_text("[exclusions\n")
    with pytest.raises(ExclusionRulesError, match=r"bad\.toml:1: malformed TOML"):
        ExclusionRules.from_study_config(bad)
    wrong = tmp_path / "wrong.toml"
    wrong.write_text("[exclusions]\nmin_attention_accuracy = 2\n")
    with pytest.raises(ExclusionRulesError, match=r"wrong\.toml:2: exclusions.min_attention_accuracy: must be a number in \[0, 1\], got 2"):
        ExclusionRules.from_study_config(wrong)
    with pytest.raises(ExclusionRulesError, match="not found"):
        ExclusionRules.from_study_config(tmp_path / "missing.toml")
    # the same bound as the study app's config reader: one definition (EXCLUSIONS)
    with pytest.raises(ExclusionRulesError, match=r"rt_floor_ms: must be a number in \[0, 600000\]"):
        ExclusionRules.from_mapping({"rt_floor_ms": 800_000})


def test_raw_export_frames_are_accepted(study):
    # The dashboard passes the export frame straight in; it is validated first.
    bad = study.copy()
    bad.loc[0, "kind"] = "bogus"
    from analysis.load import ResponseDataError
    with pytest.raises(ResponseDataError, match="kind"):
        apply_exclusions(bad, ExclusionRules())


def test_an_empty_export_gives_empty_results():
    # The dashboard calls these before anybody has answered.
    from analysis.recognition import recognition_table

    empty = frame([])
    res = apply_exclusions(empty, ExclusionRules())
    assert res.excluded_ids == () and len(res.kept) == 0 and list(res.log.columns) == ["participant_id", "reason", "detail"]
    assert len(recognition_table(res.kept)) == 0


def frame2(rows: list[dict]) -> pd.DataFrame:
    """Like ``frame``, with the schema-2 timing columns."""
    extra = ["rt_shown_ms", "duration_a_s", "duration_b_s"]
    return pd.DataFrame(rows, columns=[*frame([]).columns, *extra])


def _decided_while_watching(pid: str, n_test: int = 24, fast: int = 23) -> list[dict]:
    """The reviewer's case: a 4 s pair, answered 800 ms after playback ended on 23 of 24 trials
    (decided while watching), i.e. 4.8 s after the trial was shown."""
    rows = [row(participant_id=pid, rt_ms=800 if i < fast else 2500,
                rt_shown_ms=4800 if i < fast else 6500, duration_a_s=2.0, duration_b_s=2.0)
            for i in range(n_test)]
    return rows + [catch(pid) for _ in range(2)] + [attention(pid, "spc", 1)]


def test_rt_origin_picks_the_column_of_the_speeder_rule():
    df = frame2(_decided_while_watching("attentive")
               + [row(participant_id="clicker", rt_ms=100, rt_shown_ms=300) for _ in range(8)]
               + [catch("clicker"), attention("clicker", "spc", 1)])
    # 850 ms from playback end: the attentive person's 800 ms answers count as speeding
    end = participant_flags(df, ExclusionRules(rt_floor_ms=850))
    assert end.loc["attentive", "speeder_trials"] == 23 and end.loc["attentive", "excluded"]
    # the same floor from the trial being shown: nobody who watched a 4 s pair is that fast
    shown = ExclusionRules(rt_floor_ms=850, rt_origin="trial_shown")
    f = participant_flags(df, shown)
    assert f.loc["attentive", "speeder_trials"] == 0 and not f.loc["attentive", "excluded"]
    assert f.loc["clicker", "speeder_fraction"] == 1.0 and f.loc["clicker", "reasons"] == "speeder"
    res = apply_exclusions(df, shown)
    assert res.excluded_ids == ("clicker",) and res.kept["speeder"].sum() == 0
    assert "from trial shown" in res.log["detail"].iloc[0]
    # the recommended default of the docs: a low floor from playback end keeps the attentive person
    low = participant_flags(df, ExclusionRules(rt_floor_ms=300))
    assert not low.loc["attentive", "excluded"] and low.loc["clicker", "excluded"]


def test_rt_origin_falls_back_loudly_without_rt_shown_ms():
    from analysis.exclude import RtOriginFallbackWarning

    old = frame(participant("speeder", fast=3))  # an export from before schema version 2
    old = old.drop(columns=[c for c in ("rt_shown_ms",) if c in old.columns])
    rules = ExclusionRules(rt_origin="trial_shown")
    with pytest.warns(RtOriginFallbackWarning, match="rt_shown_ms .* 8 of 8 test trials"):
        f = participant_flags(old, rules)
    assert f.loc["speeder", "speeder_trials"] == 3  # rt_ms used instead
    mixed = frame2([row(participant_id="p", rt_ms=500, rt_shown_ms=5000 if i else None) for i in range(4)])
    with pytest.warns(RtOriginFallbackWarning, match="1 of 4"):
        assert participant_flags(mixed, rules).loc["p", "speeder_trials"] == 1


def test_rt_origin_is_validated(tmp_path):
    assert ExclusionRules.from_mapping({"rt_origin": "trial_shown"}).rt_origin == "trial_shown"
    assert ExclusionRules().rt_origin == "playback_end"
    with pytest.raises(ExclusionRulesError, match="rt_origin: must be one of 'playback_end', 'trial_shown', got 'shown'"):
        ExclusionRules.from_mapping({"rt_origin": "shown"})
    with pytest.raises(ExclusionRulesError, match="rt_origin"):
        ExclusionRules(rt_origin="answer_enabled")
    p = tmp_path / "s.toml"
    p.write_text('[exclusions]\nrt_origin = 3\n')
    with pytest.raises(ExclusionRulesError, match=r"s\.toml:2: exclusions.rt_origin: must be one of"):
        ExclusionRules.from_study_config(p)
