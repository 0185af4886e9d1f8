"""Property-based tests of every input parser: random and perturbed inputs give a result or the
module's own error type (file, line, cause), never another exception (a traceback for the user).

Each parser starts from a real valid file and mutates it (delete, insert, replace, duplicate a
slice), so most examples are near-valid and reach deep into the validation. Bounded and seeded:
a few seconds in all.
"""

from __future__ import annotations

import contextlib
import tempfile
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

ROOT = Path(__file__).resolve().parents[1]
SETTINGS = settings(max_examples=150, deadline=None, derandomize=True, database=None,
                    suppress_health_check=list(HealthCheck))
PIECES = st.sampled_from(["=", "[", "]", "[[", "]]", '"', "'", "\n", "{", "}", ",", ".", "-1", "1e999", "nan",
                          "true", "0x10", "<", ">", "</", "/>", "&", "&#0;", "\x00", "\ud800", "é", " = ",
                          "[study]", "[[pairs]]", "<gesture>", "dimension", "direction", "NaN", "-", "''"])


@st.composite
def mutated(draw: Any, text: str) -> str:
    """`text` with a few random edits."""
    for _ in range(draw(st.integers(1, 4))):
        i = draw(st.integers(0, len(text)))
        j = draw(st.integers(i, min(len(text), i + 40)))
        op = draw(st.sampled_from(["delete", "insert", "replace", "duplicate"]))
        piece = draw(st.one_of(PIECES, st.text(max_size=8)))
        if op == "delete":
            text = text[:i] + text[j:]
        elif op == "insert":
            text = text[:i] + piece + text[i:]
        elif op == "replace":
            text = text[:i] + piece + text[j:]
        else:
            text = text[:j] + text[i:j] + text[j:]
    return text


def _write(text: str, name: str) -> Path:
    d = Path(tempfile.mkdtemp(prefix="prop-"))
    p = d / name
    p.write_bytes(text.encode("utf-8", "surrogatepass"))
    return p


def _sample(glob: str) -> str:
    files = sorted(ROOT.glob(glob))
    assert files, glob
    return files[0].read_text(encoding="utf-8")


LEXICON_SAMPLE = _sample("synthesis/data/lexicon/*.toml")
MARKUP_SAMPLE = (ROOT / "examples/utterances/accents.xml").read_text(encoding="utf-8")
DESIGN_SAMPLE = (ROOT / "examples/designs/smoke.toml").read_text(encoding="utf-8")
CONFIG_SAMPLE = (ROOT / "examples/studies/smoke.toml").read_text(encoding="utf-8").replace(
    "stimuli =", "# stimuli =")


@SETTINGS
@given(text=mutated(LEXICON_SAMPLE))
def test_lexicon_loader_fails_cleanly(text: str) -> None:
    from synthesis.errors import SynthesisInputError
    from synthesis.lexicon import load_lexicon

    with contextlib.suppress(SynthesisInputError):
        load_lexicon(_write(text, "gesture.toml"))


@SETTINGS
@given(text=mutated(MARKUP_SAMPLE))
def test_markup_parser_fails_cleanly(text: str) -> None:
    from synthesis.errors import SynthesisInputError
    from synthesis.markup import parse_utterance

    with contextlib.suppress(SynthesisInputError):
        parse_utterance(_write(text, "utterance.xml"))


@SETTINGS
@given(text=mutated(DESIGN_SAMPLE))
def test_design_loader_fails_cleanly(text: str) -> None:
    from stimuli.design import DesignError, load_design

    with contextlib.suppress(DesignError):
        load_design(_write(text, "design.toml"))


@SETTINGS
@given(text=mutated(CONFIG_SAMPLE))
def test_study_config_file_fails_cleanly(text: str) -> None:
    from study_app.config import ConfigError, load_config

    with contextlib.suppress(ConfigError):
        load_config(_write(text, "study.toml"))


_TOML_VALUES = st.recursive(
    st.none().filter(lambda _: False) | st.booleans() | st.integers(-10**20, 10**20) | st.floats()
    | st.text(max_size=10),
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=8), inner, max_size=3),
    max_leaves=8)
_KEYS = st.sampled_from(["study", "texts", "options", "explanations", "exclusions", "server", "name", "title",
                         "dimensions", "trials_per_participant", "max_joins_per_address", "join_window_hours",
                         "rt_origin", "spc", "plus", "welcome", "trusted_proxies", "x"])


@SETTINGS
@given(data=st.dictionaries(_KEYS, st.dictionaries(_KEYS, _TOML_VALUES, max_size=4) | _TOML_VALUES, max_size=4))
def test_study_config_mapping_fails_cleanly(data: dict[str, Any]) -> None:
    from study_app.config import ConfigError, parse_config

    with contextlib.suppress(ConfigError):
        parse_config(data)


@pytest.fixture(scope="module")
def export_csv() -> str:
    from analysis.simulate import simulate_responses

    return simulate_responses(n_participants=2, n_test_trials=6).to_csv(index=False)


def test_export_loading_fails_cleanly(export_csv: str) -> None:
    from analysis.load import ResponseDataError, load_responses

    @SETTINGS
    @given(text=mutated(export_csv))
    def run(text: str) -> None:
        with contextlib.suppress(ResponseDataError):
            load_responses(_write(text, "responses.csv"))

    run()
