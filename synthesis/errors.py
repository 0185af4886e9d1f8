"""Errors for bad synthesis input, and a way to point at the offending line of a TOML file.

Every file a person writes (lexicon, markup, agent, profile) is checked on load. A failed check raises
:class:`SynthesisInputError` naming the file, the line and the cause, so the CLI can print one clear
line instead of a traceback. ``tomllib`` reports lines only for syntax errors, so
:class:`TomlLines` scans the text itself to find the line of a table or key.
"""

from __future__ import annotations

import re
import tomllib
from pathlib import Path
from typing import Any


class SynthesisInputError(ValueError):
    """A lexicon, markup, agent or profile file (or value) that cannot be used, with its location."""

    def __init__(self, cause: str, file: str | Path | None = None, line: int | None = None) -> None:
        self.cause = cause
        self.file = str(file) if file is not None else None
        self.line = line
        super().__init__(self._format())

    def _format(self) -> str:
        where = self.file or ""
        if self.line is not None:
            where = f"{where}:{self.line}" if where else f"line {self.line}"
        return f"{where}: {self.cause}" if where else self.cause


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


_HEADER = re.compile(r"^\s*(\[\[?)\s*([^\]]+?)\s*(\]\]?)\s*(#.*)?$")
_KEY = re.compile(r"""^\s*((?:[A-Za-z0-9_\-]+|"[^"]*"|'[^']*')(?:\s*\.\s*(?:[A-Za-z0-9_\-]+|"[^"]*"|'[^']*'))*)\s*=""")


def _split_dotted(key: str) -> tuple[str, ...]:
    parts = re.findall(r"""[A-Za-z0-9_\-]+|"[^"]*"|'[^']*'""", key)
    return tuple(p.strip("\"'") for p in parts)


class TomlLines:
    """Maps a TOML path (table names, array-of-table indices, keys) to the line that defines it.

    Paths look like ``("key", 2, "palm")`` for the ``palm`` key of the third ``[[key]]`` table.
    The scan understands headers, arrays of tables and dotted keys; keys inside inline tables or
    multi-line arrays resolve to the line of their enclosing key, which is where a reader looks.
    """

    def __init__(self, text: str) -> None:
        self._lines: dict[tuple[Any, ...], int] = {}
        counts: dict[tuple[Any, ...], int] = {}
        current: tuple[Any, ...] = ()
        depth = 0  # open brackets of a multi-line value
        for no, raw in enumerate(text.splitlines(), start=1):
            line = raw.split("#", 1)[0] if '"' not in raw and "'" not in raw else raw
            if depth > 0:
                depth += line.count("[") + line.count("{") - line.count("]") - line.count("}")
                continue
            m = _HEADER.match(raw)
            if m and not _KEY.match(raw):
                names = _split_dotted(m.group(2))
                if m.group(1) == "[[":
                    array = (*self._resolve(names[:-1], counts), names[-1])
                    n = counts.get(array, 0)
                    counts[array] = n + 1
                    current = (*array, n)
                else:
                    current = self._resolve(names, counts)
                self._lines.setdefault(current, no)
                continue
            k = _KEY.match(raw)
            if k:
                path = (*current, *_split_dotted(k.group(1)))
                self._lines.setdefault(path, no)
                rest = line[k.end():]
                depth = rest.count("[") + rest.count("{") - rest.count("]") - rest.count("}")
                depth = max(depth, 0)

    @staticmethod
    def _resolve(names: tuple[str, ...], counts: dict[tuple[Any, ...], int]) -> tuple[Any, ...]:
        """Insert the current index of every array of tables that ``names`` passes through."""
        out: tuple[Any, ...] = ()
        for name in names:
            out = (*out, name)
            if out in counts:
                out = (*out, counts[out] - 1)
        return out

    def line(self, *path: Any) -> int | None:
        """The line of ``path`` or of its closest defined ancestor; None if nothing matches."""
        p = tuple(path)
        while p:
            if p in self._lines:
                return self._lines[p]
            p = p[:-1]
        return None


def load_toml(path: str | Path) -> tuple[dict[str, Any], TomlLines, str]:
    """Read and parse a TOML file; syntax errors become :class:`SynthesisInputError` with the line."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise SynthesisInputError("file not found", p) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise SynthesisInputError(f"cannot read file: {exc}", p) from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        msg = str(exc)
        m = re.search(r"\(at line (\d+), column (\d+)\)", msg)
        line = int(m.group(1)) if m else None
        cause = re.sub(r"\s*\(at line \d+, column \d+\)", "", msg) if m else msg
        raise SynthesisInputError(f"malformed TOML: {cause}", p, line) from None
    return data, TomlLines(text), text
