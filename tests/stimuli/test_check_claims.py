"""The manipulation check's claim rules for spoken turns (paper-study1): the claim a design picks
from the profile's claims, non-monotone claims, counted gestures and strokes, bounded features.
Synthesis-level only: no clip is rendered."""

from __future__ import annotations

from pathlib import Path

import pytest

from stimuli.build import clip_features, festival_utterances, synthesize_clip
from stimuli.check import check_pair, claims_tested, relative_change
from stimuli.design import DesignError, load_design
from synthesis.profiles import Claim, load_profile

ROOT = Path(__file__).resolve().parents[2]
STUDY1 = ROOT / "examples" / "designs" / "paper-study1.toml"  # refined
LITERAL = ROOT / "examples" / "designs" / "paper-study1-literal.toml"  # paper-2005
ZERO = {"oac": 0.7, "spc": 0.0, "tmp": 0.0, "flt": 0.0, "pwr": 0.0, "rep": 0.0}


def _clip(cid: str, values: dict[str, float], feats: dict[str, float], **extra: object) -> dict:
    return {"id": cid, "sha256": cid * 8, "duration_s": 9.0, "fps": 25, "width": 96,
            "height": 72, "frames": 225, "render": {"framing": "f"},
            "expressivity": {**ZERO, **values}, "features": feats, **extra}


def _pair(dim: str, direction: int) -> dict:
    return {"id": "p", "kind": "test", "dimension": dim, "direction": direction}


def test_a_design_can_test_one_of_the_profiles_also_claims() -> None:
    """A spoken turn lasts as long as its speech: tmp's duration_s does not move, its speed does."""
    claims = dict(load_profile("paper-2005").claims)
    a = _clip("a", {}, {"duration_s": 10.56, "p90_wrist_speed_ms": 0.754})
    b = _clip("b", {"tmp": 1.0}, {"duration_s": 10.16, "p90_wrist_speed_ms": 0.946})
    assert not check_pair(_pair("tmp", 1), a, b, claims, {})["passed"]  # duration -4 % < 6 %
    r = check_pair(_pair("tmp", 1), a, b, claims, {"claims": {"tmp": "p90_wrist_speed_ms"}})
    assert r["passed"] and r["claim"]["feature"] == "p90_wrist_speed_ms"
    assert r["claim"]["required"] == pytest.approx(0.15 / 2)  # the also claim's own minimum
    with pytest.raises(ValueError, match="claims no ldlj for tmp"):
        claims_tested(claims, {"claims": {"tmp": "ldlj"}})


def test_a_design_naming_a_claim_the_profile_does_not_make_is_refused(tmp_path: Path) -> None:
    text = LITERAL.read_text().replace('claims = { tmp = "p90_wrist_speed_ms" }',
                                      'claims = { tmp = "ldlj" }')
    text = text.replace('"../utterances/', f'"{ROOT / "examples" / "utterances"}/')
    bad = tmp_path / "bad.toml"
    bad.write_text(text)
    with pytest.raises(DesignError, match="claims no ldlj for tmp"):
        load_design(bad)


def test_a_non_monotone_claim_is_tested_between_its_sweep_ends_only() -> None:
    """paper-2005 flt: ldlj peaks near flt = 0 (KB corners invert for c > 0), which the profile
    states (monotone = false); a pair 0 -> +1 is not tested on it, a pair -1 -> +1 still is."""
    claims = dict(load_profile("paper-2005").claims)
    assert not claims["flt"].monotone
    a = _clip("a", {}, {"ldlj": -10.0})
    b = _clip("b", {"flt": 1.0}, {"ldlj": -10.3})
    r = check_pair(_pair("flt", 1), a, b, claims, {})
    assert r["passed"] and r["claim"] == {"feature": "ldlj", "not_monotone": [-1.0, 1.0]}
    lo = _clip("lo", {"flt": -1.0}, {"ldlj": -10.0})
    r = check_pair(_pair("flt", 1), lo, b, claims, {})
    assert not r["passed"] and "ldlj" in r["reasons"][0]
    refined = dict(load_profile("refined").claims)  # monotone: every pair is tested
    assert not check_pair(_pair("flt", 1), a, b, refined, {})["passed"]


def test_rep_is_tested_on_the_strokes_the_gestures_perform() -> None:
    """A spoken turn, rep 0 -> +0.5: 12 -> 10 speed peaks (strokes merge) but 3 -> 4 strokes (the
    figures of an earlier garden.xml)."""
    claims = dict(load_profile("paper-2005").claims)
    g = ["point_you", "process_roll", "negation_sweep"]
    a = _clip("a", {}, {"n_strokes": 12.0}, gestures=g, strokes=[1, 1, 1])
    b = _clip("b", {"rep": 0.5}, {"n_strokes": 10.0}, gestures=g, strokes=[2, 1, 1])
    r = check_pair(_pair("rep", 1), a, b, claims, {})
    assert r["passed"] and r["claim"]["feature"] == "performed_strokes"
    # without the record of strokes (older manifests) the speed peaks are tested, and fail
    a0, b0 = ({k: v for k, v in c.items() if k != "strokes"} for c in (a, b))
    assert not check_pair(_pair("rep", 1), a0, b0, claims, {})["passed"]


def test_other_dimensions_are_tested_on_counted_gestures_and_strokes() -> None:
    """A spoken turn, spc 0 -> -1: 15 -> 8 speed peaks (short strokes merge; an earlier
    market.xml), the same gestures and strokes: no rep or oac confound; a change of the
    performed strokes still is one."""
    claims = dict(load_profile("paper-2005").claims)
    g = ["wave_hello", "size_big", "stop_palm"]
    f = {"wrist_bbox_volume_m3": 0.02, "n_strokes": 15.0}
    a = _clip("a", {}, f, gestures=g, strokes=[3, 2, 2])
    b = _clip("b", {"spc": -1.0}, {**f, "wrist_bbox_volume_m3": 0.005, "n_strokes": 8.0},
              gestures=g, strokes=[3, 2, 2])
    assert check_pair(_pair("spc", -1), a, b, claims, {"tolerance": 0.35})["passed"]
    b2 = {**b, "strokes": [1, 1, 1]}
    r = check_pair(_pair("spc", -1), a, b2, claims, {"tolerance": 0.35})
    assert not r["passed"] and any("performed_strokes (the rep feature)" in x for x in r["reasons"])


def test_hand_closure_changes_are_measured_against_a_tenth_of_its_range() -> None:
    """Open hands (closure 0.013, an earlier market.xml): rep -1 moves it to 0.036, 2 % of the range and
    +176 % relative; not a pwr confound. A hand that pwr barely closes does not pass pwr's claim."""
    assert relative_change(0.0132, 0.0363) == pytest.approx(1.75, abs=0.01)
    assert relative_change(0.0132, 0.0363, 0.1) == pytest.approx(0.231)
    claims = dict(load_profile("paper-2005").claims)
    f = {"n_strokes": 15.0, "mean_hand_closure": 0.0132}
    a = _clip("a", {}, f, gestures=["w"], strokes=[3])
    b = _clip("b", {"rep": -1.0}, {**f, "mean_hand_closure": 0.0363}, gestures=["w"],
              strokes=[1])
    assert check_pair(_pair("rep", -1), a, b, claims, {"tolerance": 0.35})["passed"]
    fixed = _clip("c", {"pwr": 1.0}, {**f, "mean_hand_closure": 0.0152}, gestures=["w"],
                  strokes=[3])
    r = check_pair(_pair("pwr", 1), a, fixed, claims, {})
    assert not r["passed"] and r["claim"]["relative_change"] == pytest.approx(0.02)


@pytest.fixture(scope="module", params=[STUDY1, LITERAL], ids=["refined", "literal"])
def study1_clips(request: pytest.FixtureRequest) -> tuple[object, dict]:
    from stimuli.festival import available

    d = load_design(request.param)
    if not available(d.voice):
        pytest.skip("Festival is not installed (make setup)")
    timed, _ = festival_utterances(d)
    recs = {}
    for s in d.clips():
        if d.base(s.base).practice_only:
            continue
        anim = synthesize_clip(d, s, timed)
        recs[s] = {"id": str(s), "sha256": str(hash(s)), "expressivity": s.values(),
                   "features": clip_features(anim), "gestures": [g.lexeme for g in anim.gestures],
                   "strokes": [g.strokes for g in anim.gestures]}
    return d, recs


def test_every_paper_study1_test_pair_passes_its_check(study1_clips: tuple[object, dict]) -> None:
    """The shipped paper-study1 designs (refined, and the literal paper-2005 twin), synthesised
    (no renders): all 72 test pairs pass (for paper-2005 24 failed before its rules: tmp's
    duration_s, flt up, hand closure near 0, rep's speed peaks; for refined 13 failed on the
    literal design's rules: pwr-up moving tmp's p90 speed, flt's ldlj diluted over a turn)."""
    d, recs = study1_clips
    c = d.checks  # type: ignore[attr-defined]
    config = {"margin": c.margin, "tolerance": c.tolerance, "tolerances": dict(c.tolerances),
              "margins": dict(c.margins), "exempt_others": list(c.exempt_others),
              "allow": {k: list(v) for k, v in c.allow}, "claims": dict(c.claims)}
    claims = dict(load_profile(d.profile).claims)  # type: ignore[attr-defined]
    tests = [p for p in d.pairs() if p.kind == "test"]  # type: ignore[attr-defined]
    assert len(tests) == 72
    failures = {}
    for p in tests:
        r = check_pair({"kind": "test", "dimension": p.dimension, "direction": p.direction},
                       recs[p.a], recs[p.b], claims, config)
        if not r["passed"]:
            failures[p.id] = r["reasons"]
    assert failures == {}
    if d.profile != "paper-2005":  # type: ignore[attr-defined]
        return
    # tmp's tested claim: the turn's length hardly follows tmp (its speech), its speed does
    for base in ("market", "garden", "journey"):
        lo, mid, hi = (next(r for s, r in recs.items() if s.base == base
                            and s.values() == {**ZERO, "tmp": t}) for t in (-1.0, 0.0, 1.0))
        dur = [x["features"]["duration_s"] for x in (lo, mid, hi)]
        p90 = [x["features"]["p90_wrist_speed_ms"] for x in (lo, mid, hi)]
        assert abs(relative_change(dur[0], dur[2])) < 0.08  # -1 -> +1: 4-7 %
        assert p90[0] < p90[1] < p90[2] and relative_change(p90[0], p90[2]) > 0.2


def test_every_oac_and_rep_level_of_paper_study1_performs_a_different_turn(
        study1_clips: tuple[object, dict]) -> None:
    """With Festival's timings, as the build has them: on each utterance oac's five levels
    perform 1..5 gestures, and rep's five levels strictly more strokes as rep rises, so no oac or
    rep pair shows the same turn twice (the earlier utterances gave five rep pairs whose two
    magnitudes were one motion: the accents they needed were not where the horizons reached)."""
    d, recs = study1_clips

    def level(base: str, dim: str, x: float) -> dict:
        return next(r for s, r in recs.items()
                    if s.base == base and s.values() == {**ZERO, dim: x})  # type: ignore[attr-defined]

    for base in ("market", "garden", "journey"):
        counts = [len(level(base, "oac", o)["gestures"]) for o in (0.4, 0.55, 0.7, 0.85, 1.0)]
        assert counts == [1, 2, 3, 4, 5], (base, counts)
        strokes = [sum(level(base, "rep", r)["strokes"]) for r in (-1.0, -0.5, 0.0, 0.5, 1.0)]
        assert all(a < b for a, b in zip(strokes[:-1], strokes[1:], strict=True)), (base, strokes)
        assert strokes[0] == 3  # rep -1: one stroke per gesture of the generic turn


def test_refined_pwr_and_tmp_move_different_speeds_on_spoken_turns(
        study1_clips: tuple[object, dict]) -> None:
    """Under refined a strong stroke is quicker, so the speed of the whole turn cannot tell pwr
    from tmp; the transitions (outside the strokes) can: tmp moves them, pwr hardly does, and the
    check tests tmp there (a confound designed out, not a tolerance widened)."""
    d, recs = study1_clips
    if d.profile != "refined":  # type: ignore[attr-defined]
        pytest.skip("the literal design tests tmp on p90_wrist_speed_ms (pwr leaves the arm alone)")
    assert dict(d.checks.claims)["tmp"] == "p90_transition_speed_ms"  # type: ignore[attr-defined]

    def change(p: object, f: str) -> float:
        a, b = recs[p.a]["features"][f], recs[p.b]["features"][f]  # type: ignore[attr-defined]
        return abs(relative_change(a, b))

    pairs = [p for p in d.pairs() if p.kind == "test"]  # type: ignore[attr-defined]
    pwr = [p for p in pairs if p.dimension == "pwr"]
    tmp = [p for p in pairs if p.dimension == "tmp"]
    # magnitude for magnitude, tmp moves the transitions more than pwr does (measured: at 0.5 pwr
    # <= 0.041, tmp >= 0.169; at 1 pwr <= 0.097, the wind-up lengthening the preparation, tmp
    # >= 0.263), and pwr stays well inside the others tolerance (0.35)
    for m in (0.5, 1.0):
        assert (max(change(p, "p90_transition_speed_ms") for p in pwr if p.magnitude == m)
                < min(change(p, "p90_transition_speed_ms") for p in tmp if p.magnitude == m))
    assert max(change(p, "p90_transition_speed_ms") for p in pwr) < 0.25
    # ... while on the whole turn's speed pwr-up moves more than the others check allows
    up = [p for p in pwr if p.direction > 0 and p.magnitude == 1.0]
    assert sum(change(p, "p90_wrist_speed_ms") > 0.35 for p in up) >= 2
    # and pwr no longer takes flt's holds: its pairs leave still_fraction within the tolerance
    assert max(change(p, "still_fraction") for p in pwr) < 0.35


def test_the_tmp_claims_on_speed_hold_over_the_lexicon_sweep() -> None:
    """p90_wrist_speed_ms, the claim tested on spoken turns, rises with tmp on every gesture by
    its profile's least change (measured 0.22 paper-2005, 0.50 refined)."""
    from synthesis import load_lexicon
    from synthesis.api import synthesize_gesture
    from synthesis.features import compute_features

    for prof in ("paper-2005", "refined"):
        claim: Claim = next(c for c in load_profile(prof).claims["tmp"].also
                            if c.feature == "p90_wrist_speed_ms")
        for name in load_lexicon().names():
            y = [compute_features(synthesize_gesture(name, {"tmp": v}, profile=prof))[
                claim.feature] for v in (-1.0, 1.0)]
            assert claim.holds(y[0], y[1]), (prof, name, y)
