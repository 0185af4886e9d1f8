"""The shipped paper-study1 designs built in full, as a researcher builds them (640x480, 95 clips,
Festival): every test pair passes its manipulation check, no pair repeats another's clips, and
under `refined` every test pair clears its dimension's perceptibility threshold (issue 13).

A full build takes about 3.5 minutes per design on 2 cores, too long for every `make test`
(the reduced smoke set in test_smoke.py checks the same properties there), so these run on
demand: ``make check-designs`` (sets ``GESTURELAB_FULL_DESIGNS=1``). ``GESTURELAB_CACHE`` is
honoured, so a rebuild with nothing changed takes seconds.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from stimuli.build import build_stimuli
from stimuli.design import load_design
from stimuli.manifest import read_manifest

DESIGNS = Path(__file__).resolve().parents[2] / "examples" / "designs"
pytestmark = [
    pytest.mark.render, pytest.mark.slow,
    pytest.mark.skipif(not os.environ.get("GESTURELAB_FULL_DESIGNS"),
                       reason="full builds of the shipped designs: make check-designs"),
]


@pytest.fixture(scope="module", params=["paper-study1", "paper-study1-literal"])
def built(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory
          ) -> tuple[str, dict]:
    name = request.param
    out = tmp_path_factory.mktemp(name)
    report = build_stimuli(DESIGNS / f"{name}.toml", out, workers=2, progress=False)
    assert report.n_clips == 95
    return name, read_manifest(out)


def test_every_test_pair_passes_its_check_and_shows_its_own_clips(built: tuple[str, dict]) -> None:
    _, m = built
    tests = [p for p in m["pairs"] if p["kind"] == "test"]
    assert len(tests) == 72
    failures = {p["id"]: p["check"]["reasons"] for p in tests if not p["check"]["passed"]}
    assert failures == {}
    assert [p["id"] for p in m["pairs"] if p.get("same_clips_as")] == []


def test_refined_paper_study1_is_perceptible_in_every_test_pair(built: tuple[str, dict]) -> None:
    """The done criterion of issue 13 for paper-study1: each dimension visible by the project's
    own figure, in every pair (measured 2026-12-24: least 0.022, garden pwr-down-0.5). The
    literal twin is built for its checks only: its tmp, flt and pwr pairs are expected under the
    bar (docs/design-format.md, "paper-study1")."""
    name, m = built
    if name != "paper-study1":
        pytest.skip("paper-2005's literal tmp, flt and pwr are reported, not required, visible")
    thresholds = dict(load_design(DESIGNS / f"{name}.toml").perceptibility_thresholds)
    low = {p["id"]: p["perceptibility"]["changed_fraction"] for p in m["pairs"]
           if p["kind"] == "test"
           and p["perceptibility"]["changed_fraction"] < thresholds[p["dimension"]]}
    assert low == {}
