"""Errors for bad synthesis input, and a way to point at the offending line of a TOML file.

Every file a person writes (lexicon, markup, agent, profile) is checked on load. A failed check raises
:class:`SynthesisInputError` naming the file, the line and the cause, so the CLI can print one clear
line instead of a traceback. The line-aware reader (:class:`TomlLines`) and the constraint tables
the formats are declared with live in ``common`` (docs/file-formats.md), shared by every package.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from common.errors import InputError
from common.tomlfile import TomlLines, parse_toml

__all__ = ["SynthesisInputError", "TomlLines", "UnmatchedFunctionsError", "load_toml"]


class SynthesisInputError(InputError):
    """A lexicon, markup, agent or profile file (or value) that cannot be used, with its location."""


class UnmatchedFunctionsError(SynthesisInputError):
    """An utterance with function tags none of which names a lexicon gesture.

    Planned, it would be an empty animation (the rest pose for the whole speech): almost always a
    typo in the markup or the wrong lexicon, so it is an error unless ``allow_empty`` is asked for.
    ``names`` are the unmatched tags as ``id:function``; ``source`` is the utterance file.
    """

    def __init__(self, source: str, names: list[str], line: int | None = None) -> None:
        self.source, self.names = source, list(names)
        super().__init__(f"no function tag matches a lexicon gesture (unmatched: {', '.join(self.names)}); "
                         "the animation would have no gesture. Check the names against `gesturelab lexicon` "
                         "(or pass allow_empty / --allow-empty)", source, line)


def load_toml(path: str | Path) -> tuple[dict[str, Any], TomlLines, str]:
    """Read and parse a TOML file; syntax errors become :class:`SynthesisInputError` with the line."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise SynthesisInputError("file not found", p) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise SynthesisInputError(f"cannot read file: {exc}", p) from None
    doc = parse_toml(text, p, SynthesisInputError)
    assert doc.lines is not None
    return doc.data, doc.lines, text
