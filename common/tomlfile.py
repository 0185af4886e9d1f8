"""TOML read with the line of every table and key, so a check can point at the line to fix.

``tomllib`` gives values without positions (it reports a line only for a syntax error), so
:class:`TomlLines` scans the text once more to map each table path and key to its line. A
:class:`TomlDoc` carries the parsed data, that map and the file name together: everything an error
message needs.
"""

from __future__ import annotations

import re
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .errors import InputError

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


@dataclass(frozen=True)
class TomlDoc:
    """A parsed TOML file: its data, the line map and the file name errors should show."""

    data: dict[str, Any]
    lines: TomlLines | None = None
    file: str | None = None

    def line(self, *path: Any) -> int | None:
        return self.lines.line(*path) if self.lines is not None else None

    def error(self, cause: str, *path: Any, error: type[InputError] = InputError,
              at: tuple[Any, ...] | None = None) -> InputError:
        """An ``error`` naming this file, the line of ``path`` (or of ``at``) and its dotted key."""
        return error(cause, self.file, self.line(*(path if at is None else at)),
                     dotted(path) or None)


def dotted(path: tuple[Any, ...] | list[Any]) -> str:
    """``("bases", 2, "id")`` -> ``"bases[2].id"``: how a reader names a key of a TOML file."""
    out = ""
    for part in path:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += f".{part}" if out else str(part)
    return out


def parse_toml(text: str, file: str | Path | None = None,
               error: type[InputError] = InputError) -> TomlDoc:
    """Parse TOML text; a syntax error becomes ``error`` with its line."""
    name = None if file is None else str(file)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        msg = str(exc)
        m = re.search(r"\(at line (\d+), column (\d+)\)", msg)
        line = int(m.group(1)) if m else None
        cause = re.sub(r"\s*\(at line \d+, column \d+\)", "", msg) if m else msg
        raise error(f"malformed TOML: {cause}", name, line) from None
    return TomlDoc(data, TomlLines(text), name)


def read_toml(path: str | Path, error: type[InputError] = InputError) -> TomlDoc:
    """Read and parse a TOML file; a missing, unreadable or malformed file raises ``error``."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise error("file not found", p) from None
    except UnicodeDecodeError as exc:
        raise error(f"not UTF-8 text ({exc.reason} at byte {exc.start})", p) from None
    except OSError as exc:
        raise error(f"cannot read file: {exc.strerror or exc}", p) from None
    return parse_toml(text, p, error)
