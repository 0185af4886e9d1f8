"""The constraint tables every file format is declared with: what they accept, what they refuse,
and that every refusal names the file, the line, the key and what is allowed."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from common.errors import InputError
from common.spec import REQUIRED, Field, Table, choice, flag, integer, list_of, number, text
from common.tomlfile import TomlDoc, dotted, parse_toml, read_toml

SPEC = Table({
    "name": text(REQUIRED, pattern=r"[a-z]+", pattern_doc="lower-case letters"),
    "rate": number(0, 1, 0.5),
    "count": integer(1, 10, 3),
    "on": flag(False),
    "mode": choice(("fast", "slow"), "fast"),
    "dims": list_of(choice(("a", "b", "c")), ["a"], min_len=1, unique=True),
    "inner": Table({"depth": number(0, None, 1.0, low_open=True)}),
    "map": Table(other=number(0), what="feature"),
})

FILE = """# a file
name = "abc"
rate = 0.25

[inner]
depth = 2

[map]
x = 1
"""


class Bad(InputError):
    """A format's own error type: raised instead of the base class."""


def parse(text_: str, error: type[InputError] = InputError) -> dict:
    doc = parse_toml(text_, "f.toml", error)
    return SPEC.parse(doc.data, doc, error=error)


def test_defaults_filled_and_values_converted() -> None:
    v = parse(FILE)
    assert v == {"name": "abc", "rate": 0.25, "count": 3, "on": False, "mode": "fast",
                 "dims": ["a"], "inner": {"depth": 2.0}, "map": {"x": 1.0}}
    assert isinstance(v["inner"]["depth"], float) and isinstance(v["map"]["x"], float)
    # an absent nested table is its defaults
    assert parse('name = "q"\n')["inner"] == {"depth": 1.0}


@pytest.mark.parametrize(("old", "new", "message"), [
    ("rate = 0.25", "rate = 1.5", "f.toml:3: rate: must be a number in [0, 1], got 1.5"),
    ('name = "abc"', 'name = "ABC"', "f.toml:2: name: must be text of lower-case letters, got 'ABC'"),
    ("depth = 2", "depth = 0", "f.toml:6: inner.depth: must be a number > 0, got 0"),
    ("x = 1", "x = -1", "f.toml:9: map.x: must be a number >= 0, got -1"),
    ("depth = 2", "depth = 2\ny = 2", "f.toml:7: inner: unknown key 'y'; allowed: depth"),
])
def test_errors_name_file_line_key_and_range(old: str, new: str, message: str) -> None:
    with pytest.raises(Bad) as e:
        parse(FILE.replace(old, new), Bad)
    assert str(e.value) == message
    assert e.value.file == "f.toml" and f"f.toml:{e.value.line}:" in message


def test_types_are_strict_as_in_toml() -> None:
    for bad, msg in [('count = 2.0', "count: must be an integer in [1, 10], got 2.0"),
                     ('count = true', "count: must be an integer in [1, 10], got True"),
                     ('rate = true', "rate: must be a number in [0, 1], got True"),
                     ('rate = nan', "rate: must be a number in [0, 1], got nan"),
                     ('on = 1', "on: must be true or false, got 1"),
                     ('mode = "quick"', "mode: must be one of 'fast', 'slow', got 'quick'"),
                     ('dims = []', "dims: must be a list of values from 'a', 'b', 'c' with at least one entry without repeats, got []"),
                     ('dims = ["a", "d"]', "dims[1]: must be one of 'a', 'b', 'c', got 'd'"),
                     ('dims = ["a", "a"]', "dims: lists 'a' twice"),
                     ('inner = 3', "inner: must be a table, got 3")]:
        with pytest.raises(InputError) as e:
            parse(f'name = "z"\n{bad}\n')
        assert str(e.value) == f"f.toml:2: {msg}", bad


def test_a_near_miss_gets_a_suggestion() -> None:
    with pytest.raises(InputError, match="^f.toml:2: mode: must be one of 'fast', 'slow', got 'slwo'; did you mean 'slow'\\?$"):
        parse('name = "z"\nmode = "slwo"\n')


def test_required_and_unknown_top_level_keys() -> None:
    with pytest.raises(InputError, match=r"^f.toml: name: missing; it must be text of lower-case letters$"):
        parse("rate = 0.5\n")
    with pytest.raises(InputError, match=r"^f.toml:2: unknown key 'colour'; allowed: name, rate, count"):
        parse('name = "a"\ncolour = 1\n')
    required_table = Table({"t": Table({"k": flag(True)}, required=True)})
    with pytest.raises(InputError, match=r"^t: missing; it must be a table$"):
        required_table.parse({})


def test_other_keys_may_be_restricted() -> None:
    spec = Table(other=number(), other_keys=("x", "y"), what="axis")
    assert spec.parse({"x": 1}) == {"x": 1.0}
    with pytest.raises(InputError, match="unknown axis 'z'; allowed: x, y"):
        spec.parse({"z": 1})


def test_a_last_rule_can_say_what_the_others_cannot() -> None:
    even = Field("int", 2, 0, 100, check=lambda v: None if v % 2 == 0 else "must be even")
    assert even.validate(4, TomlDoc({}), ("n",), InputError) == 4
    with pytest.raises(InputError, match="^n: must be even$"):
        even.validate(3, TomlDoc({}), ("n",), InputError)


def test_in_memory_mapping_has_no_file_or_line() -> None:
    with pytest.raises(InputError) as e:
        SPEC.parse({"name": "a", "count": 0})
    assert str(e.value) == "count: must be an integer in [1, 10], got 0"
    assert e.value.file is None and e.value.line is None and e.value.key == "count"


def test_read_toml_reports_missing_malformed_and_undecodable(tmp_path) -> None:
    with pytest.raises(Bad, match="nope.toml: file not found"):
        read_toml(tmp_path / "nope.toml", Bad)
    p = tmp_path / "bad.toml"
    p.write_text('a = 1\nb = = 2\n')
    with pytest.raises(Bad, match=r"bad.toml:2: malformed TOML"):
        read_toml(p, Bad)
    p.write_bytes(b"a = '\xff'\n")
    with pytest.raises(Bad, match="not UTF-8"):
        read_toml(p, Bad)


def test_dotted_names_array_entries() -> None:
    assert dotted(("bases", 2, "id")) == "bases[2].id"
    assert dotted(()) == ""


@given(low=st.floats(-1e6, 1e6), width=st.floats(0, 1e6),
       value=st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10**7, 10**7),
                       st.booleans(), st.text(max_size=3)),
       low_open=st.booleans(), high_open=st.booleans())
def test_number_accepts_exactly_the_finite_numbers_in_its_range(
        low: float, width: float, value: object, low_open: bool, high_open: bool) -> None:
    high = low + width
    f = number(low, high, low_open=low_open, high_open=high_open)
    inside = (isinstance(value, int | float) and not isinstance(value, bool)
              and math.isfinite(value)
              and (value > low if low_open else value >= low)
              and (value < high if high_open else value <= high))
    try:
        out = f.validate(value, TomlDoc({}), ("v",), InputError)
    except InputError as e:
        assert not inside
        assert f.describe() in str(e)
    else:
        assert inside and out == value and isinstance(out, float)
