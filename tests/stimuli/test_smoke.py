"""The shipped smoke design, reduced (one spoken base, 96x72), built with the real synthesis
package and Festival."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from stimuli.build import build_stimuli
from stimuli.check import check_stimuli
from stimuli.design import load_design
from stimuli.manifest import read_manifest

pytestmark = [pytest.mark.render, pytest.mark.slow]
SMOKE = Path(__file__).resolve().parents[2] / "examples" / "designs" / "smoke.toml"


def test_full_smoke_design_covers_all_six_dimensions_in_both_directions() -> None:
    d = load_design(SMOKE)
    tests = [p for p in d.pairs() if p.kind == "test"]
    # the test bases are utterances: oac and rep have room on both sides of neutral (fewer or
    # more tags, fewer or more strokes), so every dimension has an "up" and a "down" pair
    assert {(p.dimension, p.direction) for p in tests} == {
        (dim, s) for dim in ("oac", "spc", "tmp", "flt", "pwr", "rep") for s in (1, -1)}
    assert d.speech and {d.base(p.base).kind for p in tests} == {"utterance"}
    assert any(p.kind == "catch" for p in d.pairs()) and any(p.kind == "practice" for p in d.pairs())
    examples = [p for p in d.pairs() if p.kind == "example"]
    assert {p.dimension for p in examples} == {"oac", "spc", "tmp", "flt", "pwr", "rep"}
    assert not {p.base for p in examples + [p for p in d.pairs() if p.kind == "practice"]} & {p.base for p in tests}
    assert d.warnings() == []
    assert 20 <= len(d.clips()) <= 40


@pytest.fixture(scope="module")
def reduced_smoke(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, object]:
    """The first (spoken) test base and the held-out base with one dimension, at 96x72."""
    tmp_path = tmp_path_factory.mktemp("smoke")
    text = SMOKE.read_text().replace('"../utterances/', f'"{SMOKE.parents[1] / "utterances"}/')
    text = re.sub(r"width = \d+", "width = 96", text)
    text = re.sub(r"height = \d+", "height = 72", text)
    text = text[: text.index("[[bases]]\nid = \"tower\"")]  # keep the first test base (fish) only
    # the held-out practice/example base with one dimension only (3 clips instead of 11)
    text = text.replace('practice_only = true\ndimensions = ["oac", "spc", "tmp", "flt", "pwr", "rep"]',
                        'practice_only = true\ndimensions = ["spc"]')
    design = tmp_path / "smoke-small.toml"
    design.write_text(text)
    out = tmp_path / "set"
    report = build_stimuli(design, out, workers=2, progress=False)
    return out, report


def test_reduced_smoke_builds_and_passes_its_checks(reduced_smoke: tuple[Path, object]) -> None:
    out, report = reduced_smoke
    m = read_manifest(out)
    assert report.n_clips == len(m["clips"]) == 13 + 3
    assert {(p["dimension"], p["direction"]) for p in m["pairs"] if p["kind"] == "test"} == {
        (dim, s) for dim in ("oac", "spc", "tmp", "flt", "pwr", "rep") for s in (1, -1)}
    assert {p["kind"] for p in m["pairs"]} == {"test", "catch", "practice", "example"}
    assert m["reconciled"] == []  # an utterance's oac and rep pairs are all distinct
    assert not [w for w in report.warnings if "Festival" in w]
    assert all(c["has_audio"] for c in m["clips"] if c["base"] == "fish")
    failures = {p["id"]: p["check"]["reasons"] for p in m["pairs"] if not p["check"]["passed"]}
    assert failures == {}, failures
    assert report.passed and check_stimuli(out).passed  # type: ignore[attr-defined]


def test_every_dimension_is_perceptible_by_the_designs_own_thresholds(
        reduced_smoke: tuple[Path, object]) -> None:
    """Issue 13: on the shipped smoke design's spoken base every test pair's changed_fraction
    clears its dimension's threshold (smoke.toml [perceptibility.thresholds], reasons there)."""
    out, _ = reduced_smoke
    thresholds = dict(load_design(SMOKE).perceptibility_thresholds)
    # issue 13: pwr and flt now move the arm visibly, so every dimension is asked the same 0.02
    assert thresholds["pwr"] == thresholds["flt"] == thresholds["spc"] == 0.02
    m = read_manifest(out)
    tests = [p for p in m["pairs"] if p["kind"] == "test"]
    assert {p["dimension"] for p in tests} == {"oac", "spc", "tmp", "flt", "pwr", "rep"}
    low = {p["id"]: (p["perceptibility"]["changed_fraction"], thresholds[p["dimension"]])
           for p in tests if p["perceptibility"]["changed_fraction"] < thresholds[p["dimension"]]}
    assert low == {}, low
    assert all(p["perceptibility"]["passed"] for p in tests)
