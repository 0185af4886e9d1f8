"""Answers to set-based trials: their JSON Schemas, their checks, and the export rows they become.

One place per paradigm says what a participant may answer and how that answer is written to the
export, so the page, the API and the analysis cannot disagree: the schemas are what the API will
validate (with jsonschema, as study_app/schemas.py does for study 1), and the rows are exactly the
tables analysis/paradigm_load.py reads (docs/analysis.md, "The other paradigms"). Positions are
screen positions (0 = first shown), because a hidden reference repeats a clip id.

- intent_ranking, ``response = "rank"``: ``{"order": [positions, best fit first]}``; ``"best"``:
  ``{"best": position}``; with ``believability``: ``"believability": [1-7 per position]``;
- pairwise_preference: ``{"choice": -2..2}`` on the five-level scale or ``-1 | 1`` on 2AFC
  (negative: the left clip, position 0, preferred), ``"reasons": [...]`` from the design's list;
- rating: ``{"ratings": [one per position]}``, 0-100 on the slider, 1..k on a k-point scale.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import jsonschema

from common.vocabulary import paradigm_settings

from .sets import PlannedSet

PREFERENCE_CHOICES = {"5level": [-2, -1, 0, 1, 2], "2afc": [-1, 1]}


class SetAnswerError(ValueError):
    """An answer that does not fit its trial: names the field and what is allowed."""


def answer_schema(paradigm: str, settings: Mapping[str, Any], n_clips: int) -> dict[str, Any]:
    """The JSON Schema of one answer to a trial of ``paradigm`` showing ``n_clips`` clips."""
    settings = paradigm_settings(paradigm, settings)
    position = {"type": "integer", "minimum": 0, "maximum": n_clips - 1}
    props: dict[str, Any]
    if paradigm == "intent_ranking":
        if settings["response"] == "rank":
            props = {"order": {"type": "array", "items": position, "minItems": n_clips,
                               "maxItems": n_clips, "uniqueItems": True}}
        else:
            props = {"best": position}
        if settings["believability"]:
            props["believability"] = {"type": "array", "minItems": n_clips, "maxItems": n_clips,
                                      "items": {"type": "integer", "minimum": 1, "maximum": 7}}
    elif paradigm == "pairwise_preference":
        props = {"choice": {"enum": PREFERENCE_CHOICES[settings["scale"]]},
                 "reasons": {"type": "array", "uniqueItems": True,
                             "items": {"enum": list(settings["reasons"])}}}
    elif paradigm == "rating":
        scale = settings["scale"]
        item = ({"type": "number", "minimum": 0, "maximum": 100} if scale == "slider100" else
                {"type": "integer", "minimum": 1, "maximum": int(scale.removeprefix("likert"))})
        props = {"ratings": {"type": "array", "items": item, "minItems": n_clips, "maxItems": n_clips}}
    else:
        raise ValueError(f"no set answers for paradigm {paradigm!r}")
    required = [k for k in props if k != "reasons"]
    return {"type": "object", "properties": props, "required": required, "additionalProperties": False}


def validate_answer(paradigm: str, settings: Mapping[str, Any], n_clips: int,
                    answer: Any) -> dict[str, Any]:
    """``answer`` checked against its schema; the message names the field and the rule."""
    try:
        jsonschema.validate(answer, answer_schema(paradigm, settings, n_clips))
    except jsonschema.ValidationError as e:
        where = ".".join(str(p) for p in e.absolute_path) or "answer"
        raise SetAnswerError(f"{where}: {e.message}") from None
    return dict(answer)


def _common(participant_id: str, block: str, t: PlannedSet, paradigm: str,
            rt_ms: int | None) -> dict[str, Any]:
    return {"participant_id": participant_id, "block": block, "paradigm": paradigm,
            "trial_index": t.index, "trial_set_id": t.trial_set, "base": t.base, "kind": t.kind,
            "rt_ms": rt_ms}


def export_rows(participant_id: str, block: str, t: PlannedSet, paradigm: str,
                settings: Mapping[str, Any], answer: Mapping[str, Any],
                rt_ms: int | None = None) -> list[dict[str, Any]]:
    """The rows of one answered trial in the analysis's table for ``paradigm``."""
    settings = paradigm_settings(paradigm, settings)
    common = _common(participant_id, block, t, paradigm, rt_ms)
    if paradigm == "intent_ranking":
        response = settings["response"]
        rank = ({pos: r + 1 for r, pos in enumerate(answer["order"])} if response == "rank" else {})
        best = answer["order"][0] if response == "rank" else answer["best"]
        belief = answer.get("believability")
        return [{**common, "label": t.label, "clip_id": c.clip, "role": c.role,
                 "condition": c.condition, "position": pos, "rank": rank.get(pos),
                 "best": pos == best, "believability": None if belief is None else belief[pos],
                 "response": response} for pos, c in enumerate(t.shown)]
    if paradigm == "pairwise_preference":
        left, right = t.shown[0], t.shown[1]
        return [{**common, "question": settings["question"], "left_condition": left.condition,
                 "right_condition": right.condition, "left_clip_id": left.clip,
                 "right_clip_id": right.clip, "scale": settings["scale"],
                 "choice": answer["choice"], "reasons": ";".join(answer.get("reasons", []))}]
    if paradigm == "rating":
        return [{**common, "clip_id": c.clip, "condition": c.condition, "position": pos,
                 "scale": settings["scale"], "rating": answer["ratings"][pos],
                 "is_reference": c.role == "reference", "is_anchor": c.role == "anchor"}
                for pos, c in enumerate(t.shown)]
    raise ValueError(f"no set answers for paradigm {paradigm!r}")
