"""Shared vocabularies of the gesture model: the words lexicon, markup, planner and motion agree on.

Kept in one place so that a lexicon file, the planner and the motion layer can never disagree on
what "fist" or "XCC" means. Values follow ``docs/reference.md``.
"""

from __future__ import annotations

# The dimension codes, names, ranges and defaults are shared with every package: common.vocabulary.
from common.vocabulary import (  # noqa: E402
    DIMENSION_DEFAULTS,
    DIMENSION_NAMES,
    DIMENSION_RANGES,
    DIMENSIONS,
)

__all__ = ["DIMENSIONS", "DIMENSION_NAMES", "DIMENSION_RANGES", "DIMENSION_DEFAULTS"]

CATEGORIES: tuple[str, ...] = ("beat", "deictic", "iconic", "metaphoric", "emblem")
SIDES: tuple[str, ...] = ("right", "left", "both")
ARMS: tuple[str, ...] = ("right", "left")
SPEEDS: dict[str, int] = {"very_slow": -2, "slow": -1, "normal": 0, "fast": 1, "very_fast": 2}

# McNeill phases and the BML 1.0 sync points that bound them.
PHASES: tuple[str, ...] = (
    "preparation", "pre_stroke_hold", "stroke", "post_stroke_hold", "retraction",
)
SYNC_POINTS: tuple[str, ...] = (
    "start", "ready", "stroke_start", "stroke", "stroke_end", "relax", "end",
)


def normalise_sync_point(name: str) -> str:
    """Accept BML spellings ``strokeStart``, ``stroke-start`` and ``stroke_start`` alike."""
    plain = name.strip().replace("-", "_")
    out = []
    for ch in plain:
        if ch.isupper():
            out.append("_" + ch.lower())
        else:
            out.append(ch)
    key = "".join(out).lstrip("_")
    if key not in SYNC_POINTS:
        raise ValueError(f"unknown sync point {name!r}; expected one of {', '.join(SYNC_POINTS)}")
    return key


# McNeill gesture-space sector coordinates, cm, right arm, relative to the solar plexus
# (docs/reference.md, "Gesture space"; engine values). The left arm mirrors x.
SECTOR_X: dict[str, float] = {"XEP": -50.0, "XP": -30.0, "XC": -15.0, "XCC": -5.0, "XOppC": 20.0}
SECTOR_Y: dict[str, float] = {
    "YUpperEP": 60.0, "YUpperP": 40.0, "YUpperC": 20.0, "YCC": 10.0,
    "YLowerC": 0.0, "YLowerP": -10.0, "YLowerEP": -20.0,
}
SECTOR_Z: dict[str, float] = {"ZNear": 15.0, "ZMiddle": 25.0, "ZFar": 35.0}

# Hand shapes every layer knows. Finger flexions for each live in synthesis/hands.py.
HAND_SHAPES: tuple[str, ...] = (
    "open",      # flat hand, fingers together and extended
    "spread",    # fingers extended and spread
    "relaxed",   # natural, slightly curled (rest)
    "lax",       # weaker than relaxed: loosely hanging fingers (pwr < 0 blends toward it)
    "cup",       # fingers curved as if holding a ball
    "point",     # index extended, others curled
    "pinch",     # thumb and index tips together (precision grip, "OK"-like)
    "fist",      # all fingers fully flexed (pwr > 0 blends toward it)
    "thumbs_up", # fist with the thumb extended
)
# Palm orientations, named for where the palm normal points in the agent's frame.
PALM_ORIENTATIONS: tuple[str, ...] = (
    "up", "down", "inward", "outward", "forward", "backward",
)
# Which features of a key pose a lexicon entry may mark as fixed (semantic, never modified).
FIXABLE_FEATURES: tuple[str, ...] = ("x", "y", "z", "palm", "hand")
