"""Fixtures of the integration tests; their helpers live in demo_testlib.py (put on sys.path
here, as tests/stimuli does with stimuli_testlib.py)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))


@pytest.fixture(scope="module")
def clip_cache(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One clip cache per test module: a module's second demo run takes its clips from the first
    one's renders (as a researcher's rebuild does). The two demo tests are two modules so that
    the test workers (pytest-xdist, a file per worker) run them side by side; they render
    different clips anyway (the Chromium run is silent)."""
    return tmp_path_factory.mktemp("clip-cache")
