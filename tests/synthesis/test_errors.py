"""SynthesisInputError formatting and the TOML line locator every file check relies on."""

from __future__ import annotations

from pathlib import Path

import pytest

from synthesis.errors import SynthesisInputError, TomlLines, load_toml

TEXT = """\
title = "x"            # line 1
[agent]
name = "a"
"quoted key" = 1
[[key]]
phase = "one"
list = [
  1,
  2,
]
after = 3
[[key]]
phase = "two"
left = { palm = "up" }
[key.left2]
palm = "down"
[spatial.expand]
f_h = 1.0
a.b = 2
"""


def test_locator_finds_tables_keys_and_array_entries() -> None:
    lines = TomlLines(TEXT)
    assert lines.line("title") == 1
    assert lines.line("agent") == 2 and lines.line("agent", "name") == 3
    assert lines.line("agent", "quoted key") == 4
    assert lines.line("key", 0) == 5 and lines.line("key", 0, "phase") == 6
    assert lines.line("key", 0, "list") == 7
    assert lines.line("key", 0, "after") == 11  # multi-line array skipped correctly
    assert lines.line("key", 1, "phase") == 13
    assert lines.line("key", 1, "left", "palm") == 14  # inside an inline table: its key's line
    assert lines.line("key", 1, "left2", "palm") == 16  # sub-table of the last array entry
    assert lines.line("spatial", "expand", "f_h") == 18
    assert lines.line("spatial", "expand", "a", "b") == 19  # dotted key
    assert lines.line("nowhere") is None
    assert lines.line("agent", "missing") == 2  # falls back to the closest ancestor


def test_error_message_format() -> None:
    assert str(SynthesisInputError("bad", "f.toml", 3)) == "f.toml:3: bad"
    assert str(SynthesisInputError("bad", "f.toml")) == "f.toml: bad"
    assert str(SynthesisInputError("bad", None, 7)) == "line 7: bad"
    assert str(SynthesisInputError("bad")) == "bad"
    assert isinstance(SynthesisInputError("x"), ValueError)


def test_load_toml_errors(tmp_path: Path) -> None:
    f = tmp_path / "x.toml"
    f.write_text("a = 1\nb = = 2\n")
    with pytest.raises(SynthesisInputError) as err:
        load_toml(f)
    assert err.value.line == 2 and "malformed TOML" in str(err.value)
    with pytest.raises(SynthesisInputError, match="file not found"):
        load_toml(tmp_path / "none.toml")
    f.write_bytes(b"\xff\xfe")
    with pytest.raises(SynthesisInputError, match="cannot read file"):
        load_toml(f)
