"""Mapping profiles: the shipped constants, their sources, and errors with line numbers."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from synthesis import SynthesisInputError, available_profiles, load_profile
from synthesis.profiles import PROFILE_DIR, SOURCES

PAPER_TEXT = (PROFILE_DIR / "paper-2005.toml").read_text()


def test_shipped_profiles() -> None:
    assert {"paper-2005", "refined"} <= set(available_profiles())
    p = load_profile()
    assert p.name == "paper-2005"
    assert load_profile("refined").name == "refined"


def test_paper_profile_constants_match_the_reference() -> None:
    p = load_profile("paper-2005")
    assert p.timing.pre_stroke_hold == 0.4 and p.timing.post_stroke_hold == 0.5
    assert p.timing.min_movement_cm == 5.0
    assert p.body.reach_fraction == 0.99
    assert p.power.retraction_base == 0.6 and p.power.retraction_pwr == 0.3
    assert p.fluidity.continuity_gain == 1.0 and p.fluidity.continuity_offset == 0.0
    assert p.power.tension_gain == 1.0 and p.power.bias_gain == 1.0
    assert p.spatial.solar_plexus == (0.0, 0.2, 0.0)
    assert p.fluidity.rest_threshold_base == 1.0 and p.fluidity.rest_threshold_flt == 1.0


def test_every_constant_has_a_known_source() -> None:
    for name in ("paper-2005", "refined"):
        p = load_profile(name)
        assert len(p.sources) >= 40
        for key, src in p.sources.items():
            assert src.split(":", 1)[0] in SOURCES, (name, key, src)


def test_refined_differs_where_documented() -> None:
    a, b = load_profile("paper-2005"), load_profile("refined")
    docs = (Path(__file__).resolve().parents[2] / "docs" / "profiles.md").read_text()
    differ = [k for k in a.sources if a.sources[k] != b.sources[k]]
    assert "fluidity.continuity_gain" in differ
    for key in differ:
        assert key.split(".")[1] in docs, f"{key} differs but docs/profiles.md does not say why"


def _write(tmp_path: Path, text: str) -> Path:
    f = tmp_path / "p.toml"
    f.write_text(text)
    return f


def _line_of(text: str, needle: str) -> int:
    for i, line in enumerate(text.splitlines(), start=1):
        if needle in line:
            return i
    raise AssertionError(needle)


def test_missing_source_names_file_and_line(tmp_path: Path) -> None:
    text = PAPER_TEXT.replace('fitts_a = { value = 0.1, unit = "s", source = "engine: Fitts intercept a" }',
                              "fitts_a = { value = 0.1 }")
    f = _write(tmp_path, text)
    with pytest.raises(SynthesisInputError) as err:
        load_profile(f)
    assert f"{f}:{_line_of(text, 'fitts_a =')}:" in str(err.value)
    assert "fitts_a" in str(err.value)


def test_unknown_constant_and_bad_value(tmp_path: Path) -> None:
    text = PAPER_TEXT.replace("[timing]\n", "[timing]\nfits_a = { value = 1, source = \"decision\" }\n")
    f = _write(tmp_path, text)
    with pytest.raises(SynthesisInputError, match=rf":{_line_of(text, 'fits_a')}: .*unknown constant 'fits_a'"):
        load_profile(f)
    text = re.sub(r"fitts_b = \{ value = 0.1,", 'fitts_b = { value = "fast",', PAPER_TEXT)
    f = _write(tmp_path, text)
    with pytest.raises(SynthesisInputError, match=rf":{_line_of(text, 'fitts_b =')}: timing.fitts_b.value: must be a number, got 'fast'"):
        load_profile(f)


def test_bad_source_kind_and_claims(tmp_path: Path) -> None:
    text = PAPER_TEXT.replace('source = "engine: Fitts intercept a"', 'source = "folklore"')
    with pytest.raises(SynthesisInputError, match=r"\.source: must start with one of paper, engine, decision, measurement \(then ': why'\), got 'folklore'"):
        load_profile(_write(tmp_path, text))
    text = PAPER_TEXT.replace("[claims.rep]\nfeature", "[claims.rpe]\nfeature")
    with pytest.raises(SynthesisInputError, match="unknown dimension 'rpe'"):
        load_profile(_write(tmp_path, text))
    text = PAPER_TEXT.replace('[claims.rep]\nfeature = "n_strokes"\nsign = 1',
                              '[claims.rep]\nfeature = "n_strokes"\nsign = 2')
    with pytest.raises(SynthesisInputError, match=r"claims.rep.sign: must be one of -1, 1, got 2"):
        load_profile(_write(tmp_path, text))


def test_malformed_toml_and_unknown_profile(tmp_path: Path) -> None:
    text = PAPER_TEXT.replace("[timing]", "[timing", 1)
    f = _write(tmp_path, text)
    with pytest.raises(SynthesisInputError, match=rf"{f}:{_line_of(text, '[timing')}: malformed TOML"):
        load_profile(f)
    with pytest.raises(SynthesisInputError, match="unknown profile 'papr'; available: .*paper-2005"):
        load_profile("papr")


def test_claim_relative_change() -> None:
    c = load_profile().claims["tmp"]
    assert c.sign == -1 and c.feature == "duration_s"
    assert c.relative_change(4.0, 3.0) == pytest.approx(0.25)  # -(3 - 4) / 4
    assert load_profile().claims["oac"].relative_change(0.0, 20.0) == pytest.approx(1.0)
    assert c.relative_change(0.0, 0.0) == 0.0
    assert load_profile().claims["pwr"].sweep == (0.0, 1.0)
