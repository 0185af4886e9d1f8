"""The names every package agrees on: dimension codes, their ranges, directions, trial kinds.

Why here: the stimulus design, the manifest, the study app's options and export, and the analysis
all speak of "spc up" or "a catch trial"; with one copy of each name they cannot drift (before,
the six codes were typed out in six modules and "12 or 13 options" in four). Values follow
docs/reference.md ("The six dimensions").
"""

from __future__ import annotations

from typing import Any

DIMENSIONS: tuple[str, ...] = ("oac", "spc", "tmp", "flt", "pwr", "rep")
"""The six expressivity codes, in the order files, tables and figures list them."""

DIMENSION_NAMES: dict[str, str] = {
    "oac": "overall activation",
    "spc": "spatial extent",
    "tmp": "temporal extent",
    "flt": "fluidity",
    "pwr": "power",
    "rep": "repetition",
}
DIMENSION_RANGES: dict[str, tuple[float, float]] = {
    "oac": (0.0, 1.0),
    "spc": (-1.0, 1.0),
    "tmp": (-1.0, 1.0),
    "flt": (-1.0, 1.0),
    "pwr": (-1.0, 1.0),
    "rep": (-1.0, 1.0),
}
"""Allowed closed ranges per dimension."""

DIMENSION_DEFAULTS: dict[str, float] = {
    "oac": 1.0, "spc": 0.0, "tmp": 0.0, "flt": 0.0, "pwr": 0.0, "rep": 0.0,
}
"""The generic agent ("0 means generic"; oac = 1 gestures every tag)."""

DIRECTIONS: tuple[int, ...] = (1, -1)
"""Direction of a change from clip A to clip B: +1 "more" (B higher), -1 "less"."""

TRIAL_KINDS: tuple[str, ...] = ("test", "catch", "attention", "practice", "example")
"""test: the measured trials; catch: both clips the same (the answer is "no difference");
attention: an instructed answer; practice: before the test, with feedback; example: a worked
example in the instructions (from held-out bases, never a test pair)."""


PARADIGMS: tuple[str, ...] = ("dimension_choice", "intent_ranking", "pairwise_preference", "rating")
"""What a trial asks: dimension_choice is the paper's study 1 (which dimension changed, which way);
intent_ranking its study 2 (which clip fits a label); pairwise_preference and rating the formats
gesture synthesis is evaluated with today (GENEA's pairwise comparison, HEMVIP-style ratings)."""

PARADIGM_DEFAULTS: dict[str, dict[str, Any]] = {
    "intent_ranking": {"mismatched": 1, "generic": True, "response": "rank", "believability": False,
                       "question": "Which animation fits the description best?"},
    "pairwise_preference": {"scale": "5level", "reasons": (),
                            "question": "Which character's gestures look more natural?"},
    "rating": {"scale": "slider100", "reference": None, "anchors": (),
               "question": "How natural do the character's gestures look?"},
}
"""Each set paradigm's settings when a design does not give them: the design table
(stimuli/paradigms.py) declares them with these defaults, and the study app completes a
manifest's or a stored trial's settings with them (paradigm_settings), so one value cannot be
two (the app used to repeat them)."""

PARTICIPANT_SETTINGS: dict[str, tuple[str, ...]] = {
    "intent_ranking": ("response", "believability", "question"),
    "pairwise_preference": ("question", "scale", "reasons"),
    "rating": ("question", "scale"),
}
"""The settings a participant's page may see: how to answer, never which condition or preset is
which (intent_ranking's labels and mismatch rule, rating's reference and anchors stay hidden)."""


def paradigm_settings(paradigm: str, given: object) -> dict[str, Any]:
    """``given`` (a manifest's or a stored trial's settings) completed with the paradigm's
    defaults; a paradigm without settings gets ``given`` as it is."""
    mine = dict(given) if isinstance(given, dict) else {}
    return {**PARADIGM_DEFAULTS.get(paradigm, {}), **mine}


SET_ROLES: tuple[str, ...] = ("label", "generic", "mismatch", "condition", "reference", "anchor")
"""Roles of a clip in a trial set: intent_ranking's label preset, generic agent and mismatched
presets; a compared condition, the hidden reference and an anchor in preference and rating."""


PERCEPTIBILITY_FIGURES: tuple[str, ...] = (
    "changed_fraction", "image_diff", "wrist_speed_diff", "hand_size_change")
"""What the stimulus build measures of a pair's visible difference (stimuli/perceptibility.py), as
the manifest, `gesturelab stimuli pairs` and the analysis name them."""


def n_options(n_dimensions: int = len(DIMENSIONS), no_difference: bool = True) -> int:
    """Answer options of a dimension-choice trial: a "more" and a "less" per dimension, plus
    "no difference" where the study offers it (13 for the paper's six dimensions)."""
    return 2 * n_dimensions + (1 if no_difference else 0)
