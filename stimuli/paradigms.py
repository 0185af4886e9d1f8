"""Trial sets of the paradigms beyond the paper's study 1: which clips a trial shows, in which roles.

The paper's first study (``dimension_choice``) shows two clips that differ in one dimension; its
pairs are :class:`stimuli.design.PairSpec`. The other paradigms show a *trial set*: several clips
of the same base, each in a role, generated here from the design file's paradigm table:

- ``intent_ranking`` (the paper's second study): per base and label, the label's preset (role
  ``label``), the generic agent (``generic``) and ``mismatched`` other labels' presets
  (``mismatch``); the participant ranks them by how well they fit the label's description, or
  picks the best fit;
- ``pairwise_preference``: per base and pair of the design's ``[[conditions]]``, the two
  conditions' clips (``condition`` role; the app chooses left and right per participant);
- ``rating``: per base, every condition's clip side by side, plus an optional hidden reference
  (a second copy of one condition's clip, role ``reference``) and anchors (role ``anchor``).

A *condition* is a named system to compare: a mapping profile, an agent, a preset and/or
expressivity values (docs/design-format.md, "Paradigms"). Why roles and not A/B: the analysis asks
role-level questions (is the label's preset ranked first more often than 1/K?), and the app must
balance the screen position of each role across participants, not of each clip.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from itertools import combinations
from typing import Any

from common.spec import REQUIRED, Table, choice, flag, integer, list_of, text
from common.vocabulary import DIMENSIONS, PARADIGM_DEFAULTS
from synthesis.expressivity import expressivity_table


@dataclass(frozen=True)
class Condition:
    """A named system a trial set compares: what differs from the design's defaults.

    ``profile`` replaces the design's mapping profile, ``agent`` the base's agent file,
    ``preset`` sets all six dimensions from the presets file, then ``expressivity`` overrides.
    """

    name: str
    description: str = ""
    profile: str | None = None
    agent: str | None = None
    preset: str | None = None
    expressivity: tuple[tuple[str, float], ...] = ()


CONDITION = Table({
    "name": text(REQUIRED, pattern=r"[A-Za-z0-9_.-]{1,40}",
                 pattern_doc="1 to 40 letters, digits, '_', '.' or '-'"),
    "description": text(""),
    "profile": text(None, min_len=1, doc="a profile name or file; default: the design's"),
    "agent": text(None, min_len=1, doc="an agent file relative to the design; default: the base's"),
    "preset": text(None, min_len=1, doc="a preset name (`gesturelab presets`)"),
    "expressivity": expressivity_table(),
}, what="condition key")

_D = PARADIGM_DEFAULTS  # one copy of the defaults (common/vocabulary.py)
PARADIGM_TABLES: dict[str, Table] = {
    "intent_ranking": Table({
        "labels": list_of(text(min_len=1), REQUIRED, min_len=2, unique=True,
                          doc="preset names; each label's trial sets show it against the others"),
        "mismatched": integer(1, 10, _D["intent_ranking"]["mismatched"], doc="other labels' presets shown in each trial set"),
        "generic": flag(bool(_D["intent_ranking"]["generic"]), doc="show the generic agent too"),
        "response": choice(("rank", "best"), _D["intent_ranking"]["response"]),
        "believability": flag(bool(_D["intent_ranking"]["believability"]), doc="a 1-7 believability rating per clip"),
        "question": text(_D["intent_ranking"]["question"], min_len=1, max_len=300),
    }),
    "pairwise_preference": Table({
        "question": text(_D["pairwise_preference"]["question"], min_len=1, max_len=300),
        "scale": choice(("5level", "2afc"), _D["pairwise_preference"]["scale"]),
        "reasons": list_of(text(min_len=1, max_len=80), list(_D["pairwise_preference"]["reasons"]), unique=True,
                           doc="optional reasons a participant may tick"),
    }),
    "rating": Table({
        "question": text(_D["rating"]["question"], min_len=1, max_len=300),
        "scale": choice(("slider100", "likert5", "likert7"), _D["rating"]["scale"]),
        "reference": text(_D["rating"]["reference"], min_len=1, doc="a condition shown once more as a hidden reference"),
        "anchors": list_of(text(min_len=1), list(_D["rating"]["anchors"]), unique=True,
                           doc="conditions shown as anchors (e.g. a deliberately poor system)"),
    }),
}


@dataclass(frozen=True)
class SetClip:
    """One clip of a trial set: its role, the condition (or preset, or "generic") it shows."""

    role: str
    condition: str
    clip: Any  # stimuli.design.ClipSpec (not imported: design imports this module)


@dataclass(frozen=True)
class TrialSetSpec:
    """The clips one trial of a set-based paradigm shows, with what the analysis needs to know."""

    id: str
    base: str
    kind: str  # test | practice
    paradigm: str
    clips: tuple[SetClip, ...]
    label: str | None = None  # intent_ranking: the preset whose description is shown


ClipFor = Callable[[str, dict[str, float], str | None], Any]
"""(base id, values overriding the neutral clip, the condition it is made under or None) -> ClipSpec."""


def preset_values(name: str) -> dict[str, float]:
    from synthesis.presets import preset

    return dict(preset(name).values)


def condition_values(cond: Condition) -> dict[str, float]:
    """The six values a condition sets (a preset's, then its own overrides); others: the base's."""
    values = preset_values(cond.preset) if cond.preset else {}
    values.update(dict(cond.expressivity))
    return {d: values[d] for d in DIMENSIONS if d in values}


def intent_ranking_sets(bases: Sequence[tuple[str, str]], settings: dict[str, Any],
                        clip_for: ClipFor) -> list[TrialSetSpec]:
    """Per base and label: the label's preset, the generic agent, `mismatched` other labels.

    The mismatched labels rotate with the label and the base (label i of base b takes labels
    i+1+b, i+2+b, ... skipping itself), so each other label is the mismatch about equally often
    and no base repeats one pairing everywhere.
    """
    labels = list(settings["labels"])
    k = min(int(settings["mismatched"]), len(labels) - 1)
    out = []
    for b, (base, kind) in enumerate(bases):
        for i, label in enumerate(labels):
            others = [labels[(i + 1 + b + j) % len(labels)] for j in range(len(labels))]
            others = [o for o in dict.fromkeys(others) if o != label][:k]
            clips = [SetClip("label", label, clip_for(base, preset_values(label), None))]
            if settings["generic"]:
                clips.append(SetClip("generic", "generic", clip_for(base, {}, None)))
            clips += [SetClip("mismatch", o, clip_for(base, preset_values(o), None)) for o in others]
            out.append(TrialSetSpec(f"{base}-{label}", base, kind, "intent_ranking", tuple(clips),
                                    label))
    return out


def pairwise_preference_sets(bases: Sequence[tuple[str, str]], conditions: Sequence[Condition],
                             clip_for: ClipFor) -> list[TrialSetSpec]:
    """Per base and unordered pair of conditions; the app balances which side each is shown on."""
    out = []
    for base, kind in bases:
        for a, b in combinations(conditions, 2):
            clips = tuple(SetClip("condition", c.name, clip_for(base, condition_values(c), c.name))
                          for c in (a, b))
            out.append(TrialSetSpec(f"{base}-{a.name}-vs-{b.name}", base, kind,
                                    "pairwise_preference", clips))
    return out


def rating_sets(bases: Sequence[tuple[str, str]], conditions: Sequence[Condition],
                settings: dict[str, Any], clip_for: ClipFor) -> list[TrialSetSpec]:
    """Per base, every condition side by side (anchors in the anchor role), plus a hidden
    reference: the reference condition's clip a second time, which a careful rater scores high."""
    anchors = set(settings["anchors"])
    out = []
    for base, kind in bases:
        clips = [SetClip("anchor" if c.name in anchors else "condition", c.name,
                         clip_for(base, condition_values(c), c.name)) for c in conditions]
        ref = settings["reference"]
        if ref is not None:
            c = next(c for c in conditions if c.name == ref)
            clips.append(SetClip("reference", c.name, clip_for(base, condition_values(c), c.name)))
        out.append(TrialSetSpec(f"{base}-rating", base, kind, "rating", tuple(clips)))
    return out


def check_paradigm(paradigm: str, settings: dict[str, Any], conditions: Sequence[Condition],
                   fail: Callable[..., Exception]) -> None:
    """The rules between the paradigm table, the conditions and the presets file."""
    from synthesis.presets import load_presets

    presets = load_presets()
    names = [c.name for c in conditions]
    for i, c in enumerate(conditions):
        if names.index(c.name) != i:
            raise fail(f"duplicate condition name {c.name!r}", "conditions", i, "name")
        if c.preset is not None and c.preset not in presets:
            raise fail(f"unknown preset {c.preset!r}; presets: {', '.join(sorted(presets))}",
                       "conditions", i, "preset")
    if paradigm == "intent_ranking":
        for label in settings["labels"]:
            if label not in presets:
                raise fail(f"unknown preset {label!r}; presets: {', '.join(sorted(presets))}",
                           paradigm, "labels")
        if conditions:
            raise fail("intent_ranking compares presets (its labels), not [[conditions]]",
                       "conditions")
    elif paradigm in ("pairwise_preference", "rating"):
        if len(conditions) < 2:
            raise fail(f"{paradigm} needs at least two [[conditions]] to compare", "conditions")
        if paradigm == "rating":
            for name in [settings["reference"], *settings["anchors"]]:
                if name is not None and name not in names:
                    raise fail(f"unknown condition {name!r}; conditions: {', '.join(names)}",
                               paradigm)
    elif conditions:
        raise fail("dimension_choice takes no [[conditions]] (set paradigm)", "conditions")
