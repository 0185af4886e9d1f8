"""Qualitative expressivity presets ("abrupt", ...) from ``data/presets.toml``.

The paper defines one label, "abrupt"; the table keeps its source next to each preset so a study
can say which values it used and where they came from.
"""

from __future__ import annotations

import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from types import MappingProxyType

from .errors import SynthesisInputError
from .expressivity import Expressivity
from .vocab import DIMENSIONS

PRESETS_FILE = Path(__file__).parent / "data" / "presets.toml"


@dataclass(frozen=True)
class Preset:
    name: str
    source: str  # "paper" or "gesturelab"
    description: str
    values: Mapping[str, float]  # all six codes, validated

    def expressivity(self) -> Expressivity:
        return Expressivity.from_mapping(self.values)


@cache
def load_presets(path: Path = PRESETS_FILE) -> Mapping[str, Preset]:
    """All presets of a presets file, validated (every code present and in range)."""
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise SynthesisInputError(f"malformed TOML: {exc}", file=str(path)) from None
    out: dict[str, Preset] = {}
    for name, table in data.items():
        if not isinstance(table, dict):
            raise SynthesisInputError(f"preset {name!r} must be a table", file=str(path))
        extra = set(table) - set(DIMENSIONS) - {"source", "description"}
        missing = set(DIMENSIONS) - set(table)
        if extra or missing:
            raise SynthesisInputError(
                f"preset {name!r}: unknown keys {sorted(extra)} / missing codes {sorted(missing)}",
                file=str(path))
        try:
            values = Expressivity.from_mapping({c: table[c] for c in DIMENSIONS}).as_dict()
        except ValueError as exc:
            raise SynthesisInputError(f"preset {name!r}: {exc}", file=str(path)) from None
        out[name] = Preset(name, str(table.get("source", "gesturelab")),
                           str(table.get("description", "")), MappingProxyType(values))
    return MappingProxyType(out)


def preset(name: str) -> Preset:
    """The preset called ``name``; ``ValueError`` lists the known ones."""
    presets = load_presets()
    if name not in presets:
        raise ValueError(f"unknown preset {name!r}; known presets: {', '.join(sorted(presets))}")
    return presets[name]
