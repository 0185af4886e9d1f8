"""The gesture lexicon: coverage of the shipped entries, matching, and schema errors with lines."""

from __future__ import annotations

from pathlib import Path

import pytest

from synthesis import SynthesisInputError, UnknownLexemeError, load_lexicon
from synthesis.lexicon import LEXICON_DIR
from synthesis.vocab import CATEGORIES, FIXABLE_FEATURES

LEX = load_lexicon()


def test_shipped_lexicon_covers_the_model() -> None:
    assert len(LEX) >= 14
    assert {LEX[n].category for n in LEX.names()} == set(CATEGORIES)
    assert {LEX[n].side for n in LEX.names()} >= {"right", "both"}
    shapes = {k.pose.hand for n in LEX.names() for k in LEX[n].keys}
    assert {"open", "relaxed", "fist", "point"} <= shapes and len(shapes) >= 6
    palms = {k.pose.palm for n in LEX.names() for k in LEX[n].keys}
    assert len(palms) >= 5
    speeds = {k.speed for n in LEX.names() for k in LEX[n].keys}
    assert {"slow", "normal", "fast"} <= speeds
    fixed = set().union(*(LEX[n].fixed_features() for n in LEX.names()))
    assert fixed == set(FIXABLE_FEATURES)
    # emblems and iconics fix salient features; every emblem fixes its hand shape somewhere
    for n in LEX.names():
        if LEX[n].category == "emblem":
            assert "hand" in LEX[n].fixed_features(), n
    assert any(k.phase == "retraction" for n in LEX.names() for k in LEX[n].keys)
    assert any(k.phase == "stroke" for n in LEX.names() for k in LEX[n].keys)


def test_sector_keys_resolve_to_centres() -> None:
    beat = LEX["beat_down"]
    assert beat.keys[0].pose.sector == ("XC", "YUpperC", "ZMiddle")
    assert beat.keys[0].pose.position is None  # the profile decides a sector's centre
    assert beat.keys[0].pose.centimetres(0.5) == (-15.0, 20.0, 25.0)
    assert beat.keys[1].pose.palm == "inward"  # inherited from the previous key
    explicit = LEX["point_self"].keys[-1].pose
    assert explicit.position == (-4.0, 18.0, 12.0) and explicit.sector is None  # explicit cm
    assert explicit.centimetres(0.1) == (-4.0, 18.0, 12.0)  # no sector, no depth factor


def test_function_matching() -> None:
    assert LEX.match("deictic:you").name == "point_you"
    assert LEX.match("deictic:somewhere").name == "point_there"  # family fallback "deictic"
    assert LEX.match("emphasis").name == "beat_down"
    assert LEX.match("emphasis:strong").name == "beat_both"  # priority -1 beats -2
    assert [g.name for g in LEX.candidates("emphasis:strong")] == ["beat_both", "fist_beat"]
    assert LEX.match("greeting").category == "emblem"
    assert LEX.match("no-such-function") is None


def test_unknown_lexeme_lists_close_matches() -> None:
    with pytest.raises(UnknownLexemeError) as err:
        LEX["beat_dwn"]
    assert isinstance(err.value, KeyError) and isinstance(err.value, ValueError)
    assert "unknown lexeme 'beat_dwn'" in str(err.value) and "beat_down" in str(err.value)


GOOD = """name = "g"
category = "beat"
side = "right"
functions = ["emphasis"]

[[key]]
phase = "stroke_start"
sector = ["XC", "YCC", "ZNear"]
palm = "down"
hand = "open"

[[key]]
phase = "stroke_end"
sector = ["XC", "YLowerC", "ZNear"]
"""


def check_error(tmp_path: Path, text: str, line: int, needle: str) -> None:
    f = tmp_path / "g.toml"
    f.write_text(text)
    with pytest.raises(SynthesisInputError) as err:
        load_lexicon(f)
    msg = str(err.value)
    assert msg.startswith(f"{f}:{line}: "), msg
    assert needle in msg, msg


def test_good_file_loads(tmp_path: Path) -> None:
    f = tmp_path / "g.toml"
    f.write_text(GOOD)
    assert load_lexicon(f).names() == ["g"]


@pytest.mark.parametrize(("old", "new", "line", "needle"), [
    ('category = "beat"', 'category = "bet"', 2, "category: must be one of"),
    ('side = "right"', 'side = "middle"', 3, "side: must be one of"),
    ('palm = "down"', 'palm = "sideways"', 9, "key[0].palm: must be one of"),
    ('hand = "open"', 'hand = "claw"', 10, "key[0].hand: must be one of"),
    ('sector = ["XC", "YLowerC", "ZNear"]', 'sector = ["XC", "YLow", "ZNear"]', 14, "key[1].sector[1]: must be one of 'YUpperEP'"),
    ('sector = ["XC", "YLowerC", "ZNear"]', 'sector = ["XC", "YLowerC"]', 14, "key[1].sector: must be a list [X, Y, Z]"),
    ('phase = "stroke_end"', 'phase = "stroke_start"', 13, "cannot follow"),
    ('phase = "stroke_end"', 'phase = "stroke_end"\nspeed = "warp"', 14, "key[1].speed: must be one of"),
    ('phase = "stroke_end"', 'phase = "stroke_end"\nfixed = ["colour"]', 14, "key[1].fixed[0]: must be one of 'x'"),
    ('phase = "stroke_end"', 'phase = "stroke_end"\ncolour = "red"', 14, "unknown key field 'colour'"),
    ('phase = "stroke_end"', 'phase = "stroke_end"\nleft = { palm = "up" }', 14, "only allowed in two-handed"),
    ('sector = ["XC", "YLowerC", "ZNear"]', 'position = [0, 500, 0]', 14, "out of reach"),
    ('functions = ["emphasis"]', 'functions = []', 4, "functions: must be a list of non-empty text with at least one entry"),
    ('name = "g"', 'name = "g"\nauthor = "me"', 2, "unknown field 'author'"),
    ('palm = "down"', 'palm = "down', 9, "malformed TOML"),
])
def test_schema_errors_name_file_and_line(tmp_path: Path, old: str, new: str, line: int,
                                          needle: str) -> None:
    text = GOOD.replace(old, new, 1) if old != 'phase = "stroke_end"' else (
        GOOD[: GOOD.rindex(old)] + new + GOOD[GOOD.rindex(old) + len(old):])
    check_error(tmp_path, text, line, needle)


def test_missing_stroke_end(tmp_path: Path) -> None:
    text = GOOD[: GOOD.rindex("[[key]]")]
    check_error(tmp_path, text, 6, "exactly one stroke_end")


def test_duplicate_names_in_a_directory(tmp_path: Path) -> None:
    (tmp_path / "a.toml").write_text(GOOD)
    (tmp_path / "b.toml").write_text(GOOD)
    with pytest.raises(SynthesisInputError, match="duplicate gesture name 'g'"):
        load_lexicon(tmp_path)


def test_missing_path_and_empty_dir(tmp_path: Path) -> None:
    with pytest.raises(SynthesisInputError, match="not found"):
        load_lexicon(tmp_path / "nope")
    with pytest.raises(SynthesisInputError, match="no \\*.toml"):
        load_lexicon(tmp_path)


def test_shipped_files_are_one_gesture_each() -> None:
    files = sorted(LEXICON_DIR.glob("*.toml"))
    assert [f.stem for f in files] == LEX.names()
    assert all(LEX[f.stem].keys[0].line is not None for f in files)
