"""The gesture lexicon: prototype gestures as key poses in McNeill sectors, loaded from TOML.

One TOML file per gesture (format in docs/lexicon-format.md). Loading checks the whole schema and
reports the file and line of the first problem, so a lexicon author never meets a traceback. The
planner asks the lexicon which gesture realises a communicative function (``Lexicon.match``).
"""

from __future__ import annotations

import difflib
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any

from common.spec import REQUIRED, Field, Table, choice, integer, list_of, number, text, tuple_of
from common.tomlfile import TomlDoc, read_toml

from .errors import SynthesisInputError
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
    """Parse and check one gesture file (format: :data:`GESTURE_FILE`)."""
    p = Path(path)
    doc = read_toml(p, SynthesisInputError)
    return _gesture(GESTURE_FILE.parse(doc.data, doc, error=SynthesisInputError), doc, p)


# ------------------------------------------------------------------ the file format, declared once
_POSE: dict[str, Field | Table] = {
    "sector": tuple_of(choice(tuple(SECTOR_X), doc="an X sector"),
                       choice(tuple(SECTOR_Y), doc="a Y sector"),
                       choice(tuple(SECTOR_Z), doc="a Z sector"),
                       names=("X", "Y", "Z"), doc="McNeill sector names"),
    "position": tuple_of(*(number(-120, 120, doc="cm from the solar plexus; farther is out of reach")
                           for _ in range(3)), names=("x", "y", "z"), doc="cm from the solar plexus"),
    "palm": choice(PALM_ORIENTATIONS),
    "hand": choice(HAND_SHAPES),
}
_FIXED = list_of(choice(FIXABLE_FEATURES), [], doc="features the expressivity must not change")
KEY = Table({
    "phase": choice(KEY_PHASES, REQUIRED),
    **_POSE,
    "speed": choice(tuple(SPEEDS), "normal"),
    "fixed": _FIXED,
    "left": Table(_POSE, optional=True, what="left-arm field",
                  doc="the left arm's pose of a two-handed key (unset fields: this key's)"),
}, what="key field")
GESTURE_FILE = Table({
    "name": text(REQUIRED, pattern=r"[A-Za-z0-9_-]+", pattern_doc="letters, digits, '_' or '-'"),
    "category": choice(CATEGORIES, REQUIRED),
    "side": choice(SIDES, REQUIRED),
    "functions": list_of(text(min_len=1), REQUIRED, min_len=1,
                         doc="communicative functions the gesture realises"),
    "description": text(""),
    "priority": integer(None, None, 0),
    "fixed": _FIXED,
    "key": list_of(KEY, REQUIRED, min_len=1, doc="[[key]] tables, in phase order"),
}, what="field")
"""A gesture file (docs/lexicon-format.md): its fields and the fields of each ``[[key]]``."""


def _pose(raw: Mapping[str, Any], base: ArmPose | None, fail: Any,
          where: tuple[Any, ...]) -> ArmPose:
    """A checked pose table as an ArmPose; a field it does not set comes from ``base``."""
    sector, position = raw["sector"], raw["position"]
    if sector is not None and position is not None:
        raise fail("give either sector or position, not both", *where, "position")
    if sector is not None:
        pose_at: tuple[Vec3 | None, tuple[str, str, str] | None] = (None, (sector[0], sector[1], sector[2]))
    elif position is not None:  # a sector's centre is the profile's to decide (centimetres)
        pose_at = ((position[0], position[1], position[2]), None)
    elif base is not None:
        pose_at = (base.position, base.sector)
    else:
        raise fail("key needs a sector = [X, Y, Z] or a position = [x, y, z]", *where)
    shape = {}
    for field, what in (("palm", "a palm orientation"), ("hand", "a hand shape")):
        if raw[field] is not None:
            shape[field] = raw[field]
        elif base is not None:
            shape[field] = getattr(base, field)
        else:
            raise fail(f"key needs {what}", *where)
    return ArmPose(pose_at[0], shape["palm"], shape["hand"], pose_at[1])


def _gesture(v: dict[str, Any], doc: TomlDoc, path: Path) -> Gesture:
    """A Gesture from checked values: inheritance between keys, phase order, the two-handed rule."""
    def fail(cause: str, *where: Any) -> SynthesisInputError:
        err = doc.error(cause, *where, error=SynthesisInputError)
        assert isinstance(err, SynthesisInputError)
        return err

    common_fixed = frozenset(v["fixed"])
    keys: list[KeyPose] = []
    prev: KeyPose | None = None
    for i, rk in enumerate(v["key"]):
        where = ("key", i)
        phase = rk["phase"]
        # A key inherits the previous key's pose fields it does not set (one holds its hand shape).
        pose = _pose(rk, prev.pose if prev else None, fail, where)
        left: ArmPose | None = None
        if rk["left"] is not None:
            if v["side"] != "both":
                raise fail("[key.left] is only allowed in two-handed gestures (side = \"both\")",
                           *where, "left")
            left = _pose(rk["left"], pose, fail, (*where, "left"))  # unset fields: this key's
        key = KeyPose(phase, pose, rk["speed"], common_fixed | frozenset(rk["fixed"]), left,
                      doc.line(*where))
        if prev is not None and (_ORDER[phase] < _ORDER[prev.phase] or (
                phase == prev.phase and phase in ("stroke_start", "stroke_end"))):
            raise fail(f"phase {phase!r} cannot follow {prev.phase!r}; order is "
                       + " < ".join(KEY_PHASES), *where, "phase")
        keys.append(key)
        prev = key
    phases = [k.phase for k in keys]
    for needed in ("stroke_start", "stroke_end"):
        if needed not in phases:
            raise fail(f"gesture needs exactly one {needed} key", "key", len(keys) - 1)
    return Gesture(v["name"], v["category"], v["side"], tuple(v["functions"]), tuple(keys),
                   v["description"], v["priority"], str(path))
