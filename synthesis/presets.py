"""Qualitative expressivity presets ("abrupt", ...) from ``data/presets.toml``.

The paper defines one label, "abrupt"; the table keeps its source next to each preset so a study
can say which values it used and where they came from.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from types import MappingProxyType

from common.spec import Table, choice, text
from common.tomlfile import read_toml

from .errors import SynthesisInputError
from .expressivity import Expressivity, expressivity_table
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


PRESETS_FORMAT = Table(other=Table({
    "source": choice(("paper", "gesturelab"), "gesturelab",
                     doc="where the values come from: the 2005 paper or gesturelab's own choice"),
    "description": text("", max_len=500),
    **expressivity_table(required=True).fields,
}), what="preset")
"""A presets file: ``[name]`` tables with a source, a description and all six values."""


@cache
def load_presets(path: Path = PRESETS_FILE) -> Mapping[str, Preset]:
    """All presets of a presets file, validated (every code present and in range)."""
    doc = read_toml(path, SynthesisInputError)
    checked = PRESETS_FORMAT.parse(doc.data, doc, error=SynthesisInputError)
    return MappingProxyType({
        name: Preset(name, t["source"], t["description"],
                     MappingProxyType({d: t[d] for d in DIMENSIONS}))
        for name, t in checked.items()})


def preset(name: str) -> Preset:
    """The preset called ``name``; ``ValueError`` lists the known ones."""
    presets = load_presets()
    if name not in presets:
        raise ValueError(f"unknown preset {name!r}; known presets: {', '.join(sorted(presets))}")
    return presets[name]
