"""The gesture lexicon: prototype gestures as key poses in McNeill sectors, loaded from TOML.

One TOML file per gesture (format in docs/lexicon-format.md). Loading checks the whole schema and
reports the file and line of the first problem, so a lexicon author never meets a traceback. The
planner asks the lexicon which gesture realises a communicative function (``Lexicon.match``).
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any

from .errors import SynthesisInputError, TomlLines, load_toml
from .sectors import sector_centre
from .vocab import (
    CATEGORIES,
    FIXABLE_FEATURES,
    HAND_SHAPES,
    PALM_ORIENTATIONS,
    SECTOR_X,
    SECTOR_Y,
    SECTOR_Z,
    SIDES,
    SPEEDS,
)

LEXICON_DIR = Path(__file__).parent / "data" / "lexicon"
KEY_PHASES: tuple[str, ...] = ("preparation", "stroke_start", "stroke", "stroke_end", "retraction")
_ORDER = {p: i for i, p in enumerate(KEY_PHASES)}
_TOP_FIELDS = {"name", "category", "side", "functions", "description", "priority", "fixed", "key"}
_KEY_FIELDS = {"phase", "sector", "position", "palm", "hand", "speed", "fixed", "left"}
_LEFT_FIELDS = {"sector", "position", "palm", "hand"}

Vec3 = tuple[float, float, float]


class UnknownLexemeError(KeyError, ValueError):
    """A gesture name that is not in the lexicon; the message lists close matches."""

    def __str__(self) -> str:
        return str(self.args[0]) if self.args else "unknown lexeme"


@dataclass(frozen=True)
class ArmPose:
    """Where one arm's wrist goes and how the hand looks (cm, right-arm solar-plexus frame).

    A pose is written as a McNeill sector or as an explicit position. A sector's centre depends on
    the mapping profile (``spatial.z_factor_below``), which the lexicon does not know: it keeps
    the sector names, and :meth:`centimetres` converts them where the profile is known.
    """

    position: Vec3 | None  # cm, when written as a position; None when written as a sector
    palm: str
    hand: str
    sector: tuple[str, str, str] | None = None  # the sector names, when given that way

    def centimetres(self, z_factor_below: float) -> Vec3:
        """The wrist position in cm: the sector's centre with the profile's depth factor below
        the solar plexus, or the explicit position."""
        if self.sector is not None:
            return sector_centre(*self.sector, z_factor_below=z_factor_below)
        if self.position is None:
            raise ValueError("an arm pose needs a sector or a position")
        return self.position


@dataclass(frozen=True)
class KeyPose:
    """One key pose of a gesture: the phase it belongs to, the pose, and what is fixed."""

    phase: str  # preparation | stroke_start | stroke | stroke_end | retraction
    pose: ArmPose  # the gesture's main (right, or dominant) arm
    speed: str  # qualitative speed of the transition that arrives at this key
    fixed: frozenset[str]  # subset of vocab.FIXABLE_FEATURES
    left: ArmPose | None = None  # two-handed gestures: the other arm, in mirrored (right-arm) terms
    line: int | None = None

    def pose_for(self, arm_role: str) -> ArmPose:
        """``"main"`` arm pose, or the second arm's (its override or the mirror of the main)."""
        if arm_role == "main" or self.left is None:
            return self.pose
        return self.left


@dataclass(frozen=True)
class Gesture:
    """A lexicon entry (a gesture prototype before any expressivity is applied)."""

    name: str
    category: str
    side: str  # right | left | both (for a right-handed agent; left-handers mirror)
    functions: tuple[str, ...]
    keys: tuple[KeyPose, ...]
    description: str = ""
    priority: int = 0
    file: str = ""

    def index_of(self, phase: str) -> int:
        for i, k in enumerate(self.keys):
            if k.phase == phase:
                return i
        raise ValueError(f"gesture {self.name!r} has no {phase} key")

    @property
    def preparation(self) -> tuple[KeyPose, ...]:
        return self.keys[: self.index_of("stroke_start")]

    @property
    def stroke(self) -> tuple[KeyPose, ...]:
        """stroke_start, any stroke keys, stroke_end (the meaning-carrying movement)."""
        return self.keys[self.index_of("stroke_start"): self.index_of("stroke_end") + 1]

    @property
    def retraction(self) -> tuple[KeyPose, ...]:
        return self.keys[self.index_of("stroke_end") + 1:]

    @property
    def two_handed(self) -> bool:
        return self.side == "both"

    def fixed_features(self) -> frozenset[str]:
        """Every feature fixed on at least one key."""
        out: frozenset[str] = frozenset()
        for k in self.keys:
            out |= k.fixed
        return out


@dataclass(frozen=True)
class Lexicon(Mapping[str, Gesture]):
    """Gestures by name, and the communicative functions they realise."""

    gestures: Mapping[str, Gesture]
    source: str = ""

    def names(self) -> list[str]:
        return sorted(self.gestures)

    def __getitem__(self, name: str) -> Gesture:
        try:
            return self.gestures[name]
        except KeyError:
            close = difflib.get_close_matches(name, list(self.gestures), n=3, cutoff=0.5)
            hint = f"; did you mean {', '.join(close)}?" if close else ""
            raise UnknownLexemeError(
                f"unknown lexeme {name!r}{hint} (known: {', '.join(self.names())})"
            ) from None

    def __iter__(self) -> Iterator[str]:
        return iter(self.names())

    def __len__(self) -> int:
        return len(self.gestures)

    def functions(self) -> list[str]:
        return sorted({f for g in self.gestures.values() for f in g.functions})

    def candidates(self, function: str) -> list[Gesture]:
        """Gestures realising ``function``: exact matches first; else those of its family.

        ``deictic:you`` matches a gesture listing ``deictic:you``; failing that, one listing the
        family ``deictic``. Order: higher priority first, then name (deterministic).
        """
        exact = [g for g in self.gestures.values() if function in g.functions]
        if not exact and ":" in function:
            family = function.split(":", 1)[0]
            exact = [g for g in self.gestures.values() if family in g.functions]
        return sorted(exact, key=lambda g: (-g.priority, g.name))

    def match(self, function: str) -> Gesture | None:
        """The gesture the planner uses for ``function``, or None if nothing realises it."""
        c = self.candidates(function)
        return c[0] if c else None


# ----------------------------------------------------------------- loading and checking


def load_lexicon(path: str | Path | None = None) -> Lexicon:
    """Load a lexicon directory (every ``*.toml`` in it) or a single gesture file.

    ``None`` loads the shipped lexicon. Raises :class:`SynthesisInputError` with file and line.
    """
    root = Path(path) if path is not None else LEXICON_DIR
    if root.is_dir():
        files = sorted(root.glob("*.toml"))
        if not files:
            raise SynthesisInputError("lexicon directory holds no *.toml gesture files", root)
    elif root.exists():
        files = [root]
    else:
        raise SynthesisInputError("lexicon file or directory not found", root)
    gestures: dict[str, Gesture] = {}
    for f in files:
        g = load_gesture_file(f)
        if g.name in gestures:
            raise SynthesisInputError(
                f"duplicate gesture name {g.name!r} (also defined in {gestures[g.name].file})", f,
                1,
            )
        gestures[g.name] = g
    return Lexicon(MappingProxyType(gestures), str(root))


def load_gesture_file(path: str | Path) -> Gesture:
    """Parse and check one gesture file."""
    p = Path(path)
    data, lines, _ = load_toml(p)
    return _gesture(data, lines, p)


def _fail(cause: str, path: Path, lines: TomlLines, *where: Any) -> SynthesisInputError:
    return SynthesisInputError(cause, path, lines.line(*where) or 1)


def _choice(value: Any, allowed: Any, what: str, path: Path, lines: TomlLines, *where: Any) -> str:
    if not isinstance(value, str) or value not in allowed:
        close = difflib.get_close_matches(str(value), list(allowed), n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise _fail(f"{what} must be one of {', '.join(allowed)}; got {value!r}{hint}",
                    path, lines, *where)
    return value


def _pose(raw: Mapping[str, Any], base: ArmPose | None, path: Path, lines: TomlLines,
          where: tuple[Any, ...]) -> ArmPose:
    has_sector, has_pos = "sector" in raw, "position" in raw
    if has_sector and has_pos:
        raise _fail("give either sector or position, not both", path, lines, *where, "position")
    sector: tuple[str, str, str] | None = None
    position: Vec3 | None = None  # a sector's centre is the profile's to decide (centimetres)
    if has_sector:
        s = raw["sector"]
        if not (isinstance(s, list) and len(s) == 3):
            raise _fail("sector must be a list [X, Y, Z] of sector names", path, lines, *where,
                        "sector")
        for name, table, axis in zip(s, (SECTOR_X, SECTOR_Y, SECTOR_Z), "XYZ", strict=True):
            _choice(name, table, f"{axis} sector", path, lines, *where, "sector")
        sector = (s[0], s[1], s[2])
    elif has_pos:
        v = raw["position"]
        ok = isinstance(v, list) and len(v) == 3 and all(
            isinstance(c, int | float) and not isinstance(c, bool) and math.isfinite(c) for c in v
        )
        if not ok:
            raise _fail("position must be a list of 3 numbers (cm from the solar plexus)", path,
                        lines, *where, "position")
        if max(abs(c) for c in v) > 120:
            raise _fail(f"position {v} is more than 120 cm from the solar plexus: out of reach",
                        path, lines, *where, "position")
        position = (float(v[0]), float(v[1]), float(v[2]))
    elif base is not None:
        position, sector = base.position, base.sector
    else:
        raise _fail("key needs a sector = [X, Y, Z] or a position = [x, y, z]", path, lines, *where)
    if "palm" in raw:
        palm = _choice(raw["palm"], PALM_ORIENTATIONS, "palm", path, lines, *where, "palm")
    elif base is not None:
        palm = base.palm
    else:
        raise _fail("key needs a palm orientation", path, lines, *where)
    if "hand" in raw:
        hand = _choice(raw["hand"], HAND_SHAPES, "hand", path, lines, *where, "hand")
    elif base is not None:
        hand = base.hand
    else:
        raise _fail("key needs a hand shape", path, lines, *where)
    return ArmPose(position, palm, hand, sector)


def _fixed(value: Any, path: Path, lines: TomlLines, *where: Any) -> frozenset[str]:
    if not isinstance(value, list):
        raise _fail(f"fixed must be a list drawn from {', '.join(FIXABLE_FEATURES)}", path, lines,
                    *where)
    for v in value:
        _choice(v, FIXABLE_FEATURES, "fixed feature", path, lines, *where)
    return frozenset(value)


def _gesture(data: dict[str, Any], lines: TomlLines, path: Path) -> Gesture:
    for k in data:
        if k not in _TOP_FIELDS:
            raise _fail(f"unknown field {k!r}; expected {', '.join(sorted(_TOP_FIELDS))}", path,
                        lines, k)
    for k in ("name", "category", "side", "functions", "key"):
        if k not in data:
            raise SynthesisInputError(f"missing required field {k!r}", path, 1)
    name = data["name"]
    if not isinstance(name, str) or not name.replace("_", "").replace("-", "").isalnum():
        raise _fail(f"name must be letters, digits, '_' or '-'; got {name!r}", path, lines, "name")
    category = _choice(data["category"], CATEGORIES, "category", path, lines, "category")
    side = _choice(data["side"], SIDES, "side", path, lines, "side")
    funcs = data["functions"]
    if not (isinstance(funcs, list) and funcs and all(isinstance(f, str) and f for f in funcs)):
        raise _fail("functions must be a non-empty list of strings", path, lines, "functions")
    priority = data.get("priority", 0)
    if isinstance(priority, bool) or not isinstance(priority, int):
        raise _fail("priority must be an integer", path, lines, "priority")
    description = data.get("description", "")
    if not isinstance(description, str):
        raise _fail("description must be a string", path, lines, "description")
    common_fixed = _fixed(data.get("fixed", []), path, lines, "fixed")
    raw_keys = data["key"]
    if not isinstance(raw_keys, list) or not raw_keys:
        raise _fail("a gesture needs [[key]] tables", path, lines, "key")
    keys: list[KeyPose] = []
    prev: KeyPose | None = None
    for i, rk in enumerate(raw_keys):
        where = ("key", i)
        if not isinstance(rk, dict):
            raise _fail("each key must be a table", path, lines, *where)
        for k in rk:
            if k not in _KEY_FIELDS:
                raise _fail(f"unknown key field {k!r}; expected {', '.join(sorted(_KEY_FIELDS))}",
                            path, lines, *where, k)
        if "phase" not in rk:
            raise _fail("key needs a phase", path, lines, *where)
        phase = _choice(rk["phase"], KEY_PHASES, "phase", path, lines, *where, "phase")
        # A key inherits the previous key's pose fields it does not set (one holds its hand shape).
        pose = _pose(rk, prev.pose if prev else None, path, lines, where)
        speed = _choice(rk.get("speed", "normal"), SPEEDS, "speed", path, lines, *where, "speed")
        fixed = common_fixed | _fixed(rk.get("fixed", []), path, lines, *where, "fixed")
        left: ArmPose | None = None
        if "left" in rk:
            if side != "both":
                raise _fail("[key.left] is only allowed in two-handed gestures (side = \"both\")",
                            path, lines, *where, "left")
            lraw = rk["left"]
            if not isinstance(lraw, dict):
                raise _fail("left must be a table", path, lines, *where, "left")
            for k in lraw:
                if k not in _LEFT_FIELDS:
                    raise _fail(f"unknown left field {k!r}; expected "
                                f"{', '.join(sorted(_LEFT_FIELDS))}", path, lines, *where, "left", k)
            left = _pose(lraw, pose, path, lines, (*where, "left"))  # unset fields: this key's
        key = KeyPose(phase, pose, speed, fixed, left, lines.line(*where))
        if prev is not None and (_ORDER[phase] < _ORDER[prev.phase] or (
                phase == prev.phase and phase in ("stroke_start", "stroke_end"))):
            raise _fail(f"phase {phase!r} cannot follow {prev.phase!r}; order is "
                        + " < ".join(KEY_PHASES), path, lines, *where, "phase")
        keys.append(key)
        prev = key
    phases = [k.phase for k in keys]
    for needed in ("stroke_start", "stroke_end"):
        if needed not in phases:
            raise _fail(f"gesture needs exactly one {needed} key", path, lines, "key",
                        len(keys) - 1)
    return Gesture(name, category, side, tuple(funcs), tuple(keys), description, priority, str(path))
