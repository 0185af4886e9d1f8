"""Trial sets of the set-based paradigms: what a design declares, which clips each set shows in
which roles, what the build checks and what the manifest records."""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path

import pytest
from stimuli_testlib import arm_synth, write_design

from stimuli.build import build_stimuli, clip_id
from stimuli.design import ClipSpec, DesignError, load_design

ROOT = Path(__file__).resolve().parents[2]

TINY_RENDER = """[render]
width = 64
height = 48
fps = 10
lead_in_s = 0.0
tail_s = 0.1
"""

RANKING = """
name = "rank"
paradigm = "intent_ranking"
practice_bases = ["held"]

[intent_ranking]
labels = ["abrupt", "calm"{more}]
mismatched = 1
believability = true

{render}
[[bases]]
id = "g1"
gesture = "beat_down"
{bases}
[[bases]]
id = "held"
gesture = "rise_up"
practice_only = true
"""

PREFERENCE = """
name = "pref"
paradigm = "{paradigm}"
{table}

[[conditions]]
name = "paper"
profile = "paper-2005"

[[conditions]]
name = "{second}"
profile = "{second_profile}"
{extra}

{render}
[[bases]]
id = "g1"
gesture = "beat_down"
"""

RANKING, PREFERENCE = (t.replace("{render}", TINY_RENDER) for t in (RANKING, PREFERENCE))


def ranking(tmp_path: Path, more: str = "", bases: str = "") -> Path:
    return write_design(tmp_path / "rank.toml", RANKING.format(more=more, bases=bases))


def test_intent_ranking_sets_hold_label_generic_and_mismatch(tmp_path: Path) -> None:
    d = load_design(ranking(tmp_path))
    sets = d.trial_sets()
    assert [(t.id, t.kind, t.label) for t in sets] == [
        ("g1-abrupt", "test", "abrupt"), ("g1-calm", "test", "calm"),
        ("held-abrupt", "practice", "abrupt"), ("held-calm", "practice", "calm")]
    first = sets[0]
    assert [(c.role, c.condition) for c in first.clips] == [
        ("label", "abrupt"), ("generic", "generic"), ("mismatch", "calm")]
    # the label's clip carries the preset's values, the generic clip the generic agent's
    from synthesis.presets import preset

    assert first.clips[0].clip.values() == dict(preset("abrupt").values)
    assert first.clips[1].clip.values() == {"oac": 1.0, "spc": 0.0, "tmp": 0.0, "flt": 0.0,
                                            "pwr": 0.0, "rep": 0.0}
    assert d.pairs() == []  # no dimension pairs in a set-based design
    assert d.reconciled() == [] and d.warnings() == []  # nor study 1's reconciliation and advice
    assert len(d.clips()) == 6  # 2 bases x (2 presets + generic)


def test_mismatched_labels_rotate_so_each_is_the_mismatch_equally_often(tmp_path: Path) -> None:
    bases = "".join(f'\n[[bases]]\nid = "b{i}"\ngesture = "{g}"\n'
                    for i, g in enumerate(["offer_idea", "size_big", "point_there"]))
    d = load_design(ranking(tmp_path, more=', "expansive", "hesitant"', bases=bases))
    test = [t for t in d.trial_sets() if t.kind == "test"]
    assert len(test) == 4 * 4
    mismatches = Counter(c.condition for t in test for c in t.clips if c.role == "mismatch")
    assert set(mismatches.values()) == {4}, mismatches
    for t in test:  # never the label itself, and per base the pairings differ
        assert t.label not in [c.condition for c in t.clips if c.role == "mismatch"]
    per_base = {t.base: tuple(c.condition for t2 in test if t2.base == t.base for c in t2.clips
                              if c.role == "mismatch") for t in test}
    assert len(set(per_base.values())) > 1


def test_preference_sets_cover_every_pair_of_conditions(tmp_path: Path) -> None:
    body = PREFERENCE.format(paradigm="pairwise_preference", table="", second="refined",
                             second_profile="refined",
                             extra='\n[[conditions]]\nname = "jerky"\nexpressivity = { flt = -1 }\n')
    d = load_design(write_design(tmp_path / "p.toml", body))
    sets = d.trial_sets()
    assert [t.id for t in sets] == ["g1-paper-vs-refined", "g1-paper-vs-jerky", "g1-refined-vs-jerky"]
    jerky = next(c for t in sets for c in t.clips if c.condition == "jerky").clip
    assert jerky.condition == "jerky" and jerky.values()["flt"] == -1.0
    assert d.settings() == {"question": "Which character's gestures look more natural?",
                            "scale": "5level", "reasons": []}


def test_rating_sets_add_the_hidden_reference_and_anchor_roles(tmp_path: Path) -> None:
    body = PREFERENCE.format(paradigm="rating", table='[rating]\nreference = "refined"\nanchors = ["paper"]',
                             second="refined", second_profile="refined", extra="")
    (t,) = load_design(write_design(tmp_path / "r.toml", body)).trial_sets()
    assert [(c.role, c.condition) for c in t.clips] == [
        ("anchor", "paper"), ("condition", "refined"), ("reference", "refined")]
    assert t.clips[1].clip == t.clips[2].clip  # the same clip shown twice, by design


@pytest.mark.parametrize(("body", "message"), [
    (RANKING.format(more=', "brisk"', bases=""), "intent_ranking.labels: unknown preset 'brisk'"),
    (RANKING.replace('paradigm = "intent_ranking"', 'paradigm = "rating"').format(more="", bases=""),
     "intent_ranking: [intent_ranking] is the table of paradigm 'intent_ranking', but paradigm = 'rating'"),
    (PREFERENCE.format(paradigm="rating", table='[rating]\nreference = "nobody"', second="refined",
                       second_profile="refined", extra=""), "unknown condition 'nobody'"),
    (PREFERENCE.format(paradigm="pairwise_preference", table="", second="paper",
                       second_profile="refined", extra=""), "duplicate condition name 'paper'"),
    (PREFERENCE.format(paradigm="pairwise_preference", table="", second="other",
                       second_profile="nonexistent", extra=""), "conditions[1].profile: unknown profile"),
    (PREFERENCE.format(paradigm="dimension_choice", table="", second="other",
                       second_profile="refined", extra=""), "dimension_choice takes no [[conditions]]"),
    ('paradigm = "intent_ranking"\n[[bases]]\nid = "g"\ngesture = "beat_down"\n',
     "intent_ranking.labels: missing"),
    ('paradigm = "ranking"\n[[bases]]\nid = "g"\ngesture = "beat_down"\n',
     "paradigm: must be one of 'dimension_choice', 'intent_ranking'"),
])
def test_bad_paradigm_declarations_name_the_key(tmp_path: Path, body: str, message: str) -> None:
    with pytest.raises(DesignError, match=None) as e:
        load_design(write_design(tmp_path / "bad.toml", body))
    assert message in str(e.value), str(e.value)


def test_a_condition_changes_the_clip_id_and_none_keeps_earlier_ids() -> None:
    values = tuple((d, 0.0) for d in ("oac", "spc", "tmp", "flt", "pwr", "rep"))
    plain = ClipSpec("g", values)
    assert plain == ClipSpec("g", values, None)
    assert clip_id(plain, "abcdef0123") != clip_id(ClipSpec("g", values, "refined"), "abcdef0123")
    # the id of a clip without a condition is the one every earlier stimulus set has
    import hashlib

    expected = hashlib.sha256(repr(("g", values)).encode()).hexdigest()[:6]
    assert clip_id(plain, "abcdef0123") == f"g-{expected}abcdef"


def test_shipped_set_designs_load() -> None:
    counts = {}
    for name in ("paper-study2", "profiles-preference", "profiles-rating"):
        d = load_design(ROOT / "examples" / "designs" / f"{name}.toml")
        counts[name] = (d.paradigm, len(d.trial_sets()), len(d.clips()))
    assert counts == {"paper-study2": ("intent_ranking", 16, 20),
                      "profiles-preference": ("pairwise_preference", 12, 12),
                      "profiles-rating": ("rating", 2, 6)}


@pytest.mark.render
def test_ranking_build_records_sets_roles_and_labels(tmp_path: Path) -> None:
    """Real synthesis and rendering of a one-base ranking design (3 tiny clips)."""
    path = write_design(tmp_path / "rank.toml", RANKING.format(more="", bases="")
                        .replace('practice_bases = ["held"]', 'practice_bases = ["g1"]'))
    report = build_stimuli(path, tmp_path / "out", workers=1, progress=False)
    assert report.passed, report.check.lines()
    m = json.loads((tmp_path / "out" / "manifest.json").read_text())
    assert m["paradigm"] == "intent_ranking" and m["pairs"] == []
    assert m["paradigm_settings"]["believability"] is True
    assert [lab["name"] for lab in m["labels"]] == ["abrupt", "calm"]
    assert all(lab["description"] for lab in m["labels"])
    clip_ids = {c["id"] for c in m["clips"]}
    assert len(clip_ids) == 3
    for t in m["trial_sets"]:
        assert t["check"] == {"passed": True, "reasons": []}
        assert {c["clip"] for c in t["clips"]} <= clip_ids
        assert [c["role"] for c in t["clips"]] == ["label", "generic", "mismatch"]
    assert m["check"]["failed_sets"] == []


def test_identical_conditions_fail_the_set_and_the_build(tmp_path: Path) -> None:
    """Two conditions that make the same motion cannot be compared: the set fails, by name."""
    body = PREFERENCE.format(paradigm="pairwise_preference", table="", second="copy",
                             second_profile="paper-2005", extra="")
    report = build_stimuli(write_design(tmp_path / "p.toml", body), tmp_path / "out", workers=1,
                           progress=False, synthesizer=arm_synth)
    assert not report.passed
    assert report.check.failed_sets == ["g1-paper-vs-copy"]
    assert any("copy (condition) and paper give identical clips" in line
               for line in report.check.lines()), report.check.lines()
    m = json.loads((tmp_path / "out" / "manifest.json").read_text())
    assert m["trial_sets"][0]["check"]["passed"] is False
