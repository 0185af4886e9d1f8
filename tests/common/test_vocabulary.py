"""The shared names exist once: no module spells out the six dimension codes or the option count."""

from __future__ import annotations

import re
from pathlib import Path

from common.vocabulary import DIMENSION_DEFAULTS, DIMENSION_RANGES, DIMENSIONS, n_options

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("synthesis", "stimuli", "study_app", "analysis", "gesturelab", "bench")
# the six codes written out as a sequence, in any quoting: ("oac", "spc", ...
SPELLED_OUT = re.compile(r"""["']oac["']\s*,\s*["']spc["']\s*,\s*["']tmp["']""")


def test_the_codes_are_spelled_out_only_in_the_vocabulary() -> None:
    copies = [str(f.relative_to(ROOT)) for pkg in PACKAGES for f in (ROOT / pkg).rglob("*.py")
              if SPELLED_OUT.search(f.read_text(encoding="utf-8"))]
    assert not copies, f"the dimension codes are copied in {copies}; import common.vocabulary"
    assert SPELLED_OUT.search((ROOT / "common" / "vocabulary.py").read_text(encoding="utf-8"))


def test_every_code_has_a_range_holding_its_default() -> None:
    assert set(DIMENSION_RANGES) == set(DIMENSION_DEFAULTS) == set(DIMENSIONS)
    for d in DIMENSIONS:
        lo, hi = DIMENSION_RANGES[d]
        assert lo <= DIMENSION_DEFAULTS[d] <= hi


def test_option_count_of_the_paper_design() -> None:
    assert n_options() == 13 and n_options(no_difference=False) == 12
    assert n_options(2, no_difference=True) == 5


def test_the_app_and_synthesis_use_the_same_names() -> None:
    import synthesis.vocab
    from study_app import config

    assert synthesis.vocab.DIMENSIONS is DIMENSIONS
    assert config.DIMENSIONS is DIMENSIONS
    assert len(config.StudyConfig().options) == n_options()
