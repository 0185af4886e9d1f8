"""Utterance markup and the speech-timing model: parsing, timings, errors with lines."""

from __future__ import annotations

from pathlib import Path

import pytest

from synthesis import SynthesisInputError, parse_utterance
from synthesis.speech_timing import (
    COMMA_PAUSE_S,
    EMPHASIS_STRETCH,
    SENTENCE_PAUSE_S,
    SYLLABLE_S,
    estimate_timings,
    syllables,
)

ROOT = Path(__file__).resolve().parents[2]


def test_syllable_counts() -> None:
    assert syllables("fish") == 1
    assert syllables("huge") == 1  # silent final e
    assert syllables("gigantic") == 3
    assert syllables("table") == 2  # -le keeps its syllable
    assert syllables("enormous") == 3
    assert syllables("2005") == 4  # one per digit
    assert syllables("hmm") == 1  # never zero


def test_estimated_timings_by_hand() -> None:
    t = estimate_timings(["I", "caught", "a", "huge", "fish"], ["", "", "", "", "."],
                         [False, False, False, True, False])
    s = SYLLABLE_S
    ends = [s, 2 * s, 3 * s, 3 * s + s * EMPHASIS_STRETCH, 4 * s + s * EMPHASIS_STRETCH]
    assert [x.end for x in t] == pytest.approx(ends)
    assert t[3].start == pytest.approx(3 * s)
    t2 = estimate_timings(["yes", "no"], [", ", ""])
    assert t2[1].start == pytest.approx(s + COMMA_PAUSE_S)
    t3 = estimate_timings(["yes", "no"], [". ", ""], start=1.0)
    assert t3[1].start == pytest.approx(1.0 + s + SENTENCE_PAUSE_S)


def test_parse_estimated_utterance() -> None:
    u = parse_utterance(
        "<utterance><theme><function name='greeting' activation='0.9'>Hello</function> there,"
        "</theme><rheme>I caught a <function name='size:big' activation='0.8' spc='0.5'>"
        "<emphasis>huge</emphasis> fish</function>.</rheme></utterance>")
    assert [w.text for w in u.words] == ["Hello", "there", "I", "caught", "a", "huge", "fish"]
    s = SYLLABLE_S
    # Hello (2) there (1) , pause ; I caught a (1 each) ; huge (1, stretched)
    assert u.words[2].start == pytest.approx(3 * s + COMMA_PAUSE_S)
    assert u.words[5].duration == pytest.approx(s * EMPHASIS_STRETCH)
    assert not u.timed
    assert [c.kind for c in u.clauses] == ["theme", "rheme"]
    f = u.functions[1]
    assert (f.name, f.activation, f.first, f.last) == ("size:big", 0.8, 5, 6)
    assert dict(f.expressivity) == {"spc": 0.5}
    assert u.stressed_word(f).text == "huge"
    assert u.clause_of(f).kind == "rheme"


def test_stressed_word_without_emphasis_is_the_longest() -> None:
    u = parse_utterance("<utterance><function name='size:big'>a gigantic fish</function>"
                        "</utterance>")
    assert u.stressed_word(u.functions[0]).text == "gigantic"
    assert u.functions[0].activation == 1.0 and u.functions[0].clause is None


def test_given_word_timings() -> None:
    u = parse_utterance(ROOT / "examples" / "utterances" / "timed.xml")
    assert u.timed
    that = next(w for w in u.words if w.text == "that")
    assert (that.start, that.end) == (0.80, 1.20)
    assert u.stressed_word(u.functions[0]).text == "that"


def test_apml_elements_and_emphasis_functions() -> None:
    u = parse_utterance(ROOT / "examples" / "utterances" / "apml.xml")
    names = [f.name for f in u.functions]
    assert names == ["performative:greet", "certainty:uncertain", "deictic:you",
                     "performative:inform"]
    u2 = parse_utterance("<utterance>so <emphasis level='strong' activation='0.4'>very"
                         "</emphasis> good</utterance>")
    f = u2.functions[0]
    assert (f.name, f.activation, f.from_emphasis) == ("emphasis:strong", 0.4, True)


def test_pause_element_adds_silence() -> None:
    a = parse_utterance("<utterance>one two</utterance>")
    b = parse_utterance("<utterance>one <pause duration='0.7'/> two</utterance>")
    assert b.words[1].start - a.words[1].start == pytest.approx(0.7)


def test_turn_level_expressivity() -> None:
    u = parse_utterance("<utterance oac='0.5' tmp='-1'>hi</utterance>")
    assert dict(u.expressivity) == {"oac": 0.5, "tmp": -1.0}


BAD = [
    ("<utterance>\n<rheme>hello</rheme\n</utterance>", 3, "malformed XML"),
    ("<utterance>\n<rheme colour='red'>hello</rheme>\n</utterance>", 2, "unknown attribute(s) colour"),
    ("<utterance>\n<shout>hello</shout>\n</utterance>", 2, "unknown element <shout>"),
    ("<utterance>hi\n<function name='greeting'></function>\n</utterance>", 2, "zero-length"),
    ("<utterance>hi\n<emphasis>  </emphasis></utterance>", 2, "encloses no words"),
    ("<utterance>\n\n<function name='x' activation='1.5'>hi</function></utterance>", 3,
     "activation = 1.5 is out of range; allowed range is [0, 1]"),
    ("<utterance>\n<function name='x' spc='3'>hi</function></utterance>", 2,
     "spc = '3' is out of range; allowed range is [-1, 1]"),
    ("<utterance>\n<function activation='1'>hi</function></utterance>", 2, "needs a name"),
    ("<utterance>\n<w start='0' end='0.2'>hi</w> there</utterance>", 2, "has no timing"),
    ("<utterance><w start='0' end='0.5'>hi</w>\n<w start='0.4' end='0.6'>you</w></utterance>", 2,
     "before the previous word ends"),
    ("<utterance>\n<w start='0.5' end='0.2'>hi</w></utterance>", 2, "start < end"),
    ("<utterance>\n<w>hi there</w></utterance>", 2, "exactly one word"),
    ("<rheme>hi</rheme>", 1, "root element must be <utterance>"),
    ("<utterance>\n<rheme><theme>hi</theme></rheme></utterance>", 2, "cannot be nested"),
    ("<utterance>\n<emphasis level='loud'>hi</emphasis></utterance>", 2, "emphasis level"),
    ("<utterance>\n<function name='a' id='x'>hi</function>\n<function name='b' id='x'>yo</function>"
     "</utterance>", 3, "duplicate tag id"),
    ("<utterance></utterance>", 1, "no words"),
]


@pytest.mark.parametrize(("xml", "line", "needle"), BAD)
def test_markup_errors_name_line_and_cause(xml: str, line: int, needle: str) -> None:
    with pytest.raises(SynthesisInputError) as err:
        parse_utterance(xml)
    assert err.value.line == line, str(err.value)
    assert needle in str(err.value)
    assert str(err.value).startswith(f"<string>:{line}: ")


def test_file_errors_name_the_file(tmp_path: Path) -> None:
    f = tmp_path / "u.xml"
    f.write_text("<utterance>\n<rheme>hello</rhem>\n</utterance>")
    with pytest.raises(SynthesisInputError, match=rf"^{f}:2: malformed XML"):
        parse_utterance(f)
    with pytest.raises(SynthesisInputError, match="file not found"):
        parse_utterance(tmp_path / "missing.xml")


def test_examples_parse() -> None:
    for f in sorted((ROOT / "examples" / "utterances").glob("*.xml")):
        u = parse_utterance(f)
        assert u.words and u.functions, f
