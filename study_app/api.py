"""The participant HTTP API (/api/v1), exactly as shared/CONTRACTS.md, plus additive endpoints.

Views are thin: parsing, auth header and status codes here; the logic lives in `runs`.
"""

from __future__ import annotations

from typing import Any

from flask import Blueprint, current_app, jsonify, request

from . import runs
from .openapi import openapi_document
from .security import ApiError

bp = Blueprint("api", __name__, url_prefix="/api/v1")


def state() -> runs.State:
    return current_app.extensions["gesturelab"]


def bearer() -> str | None:
    h = request.headers.get("Authorization", "")
    if h.startswith("Bearer "):
        return h[7:].strip() or None
    return None


def body() -> Any:
    """The JSON body; malformed JSON or a wrong content type is a 400 with the parser's reason."""
    if not request.content_length:
        return {}
    if not request.is_json:
        raise ApiError(415, "unsupported_media_type", "send the body as application/json")
    data = request.get_json(silent=True)
    if data is None:
        raise ApiError(400, "malformed_json", "the request body is not valid JSON")
    return data


@bp.post("/participants")
def create_participant():  # type: ignore[no-untyped-def]
    status, payload = runs.create_participant(state(), body(), bearer(), request.headers.get("User-Agent"))
    return jsonify(payload), status


@bp.get("/participants/<participant_id>")
def participant(participant_id: str):  # type: ignore[no-untyped-def]
    return jsonify(runs.participant_status(state(), bearer(), participant_id))


@bp.get("/participants/<participant_id>/next")
def next_trial(participant_id: str):  # type: ignore[no-untyped-def]
    return jsonify(runs.next_trial(state(), bearer(), participant_id))


@bp.post("/participants/<participant_id>/demographics")
def demographics(participant_id: str):  # type: ignore[no-untyped-def]
    return jsonify(runs.save_form(state(), bearer(), participant_id, "demographics", body()))


@bp.post("/participants/<participant_id>/questionnaire")
def questionnaire(participant_id: str):  # type: ignore[no-untyped-def]
    return jsonify(runs.save_form(state(), bearer(), participant_id, "questionnaire", body()))


@bp.post("/trials/<trial_id>/response")
def response(trial_id: str):  # type: ignore[no-untyped-def]
    status, payload = runs.submit_response(state(), bearer(), trial_id, body())
    return jsonify(payload), status


@bp.post("/trials/<trial_id>/video-failed")
def video_failed(trial_id: str):  # type: ignore[no-untyped-def]
    return jsonify(runs.report_video_failure(state(), bearer(), trial_id, body()))


@bp.get("/trials/<trial_id>/oracle")
def oracle(trial_id: str):  # type: ignore[no-untyped-def]
    return jsonify(runs.oracle(state(), bearer(), trial_id))


@bp.get("/study")
def study():  # type: ignore[no-untyped-def]
    """Public study description the pages render (texts, options, one example pair per dimension)."""
    st = state()
    cfg = st.cfg
    examples = worked_examples(st)
    return jsonify({
        "title": cfg.title, "texts": dict(cfg.texts), "explanations": {d: cfg.explanations[d] for d in cfg.dimensions},
        "options": [o.as_json() for o in cfg.options], "examples": examples,
        "practice_trials": cfg.practice_trials, "practice_feedback": cfg.practice_feedback,
        "replay_limit": cfg.replay_limit, "must_watch": cfg.must_watch,
        "sound": st.manifest.has_sound,
        "paused": runs.is_paused(st),
    })


def worked_examples(st: runs.State) -> dict[str, dict[str, Any]]:
    """Per dimension, one held-out example in each direction ("B is more", "B is less").

    A dimension with one pair only (oac or rep of a lone gesture) shows it both ways round. The
    first entry's `clips` and `label` stay at the top level for older pages."""
    cfg = st.cfg
    pool = st.manifest.held_out_examples()
    out: dict[str, dict[str, Any]] = {}
    for dim in cfg.dimensions:
        mine = [p for p in pool if p.dimension == dim]
        if not mine:
            continue
        both = []
        for want in (1, -1):
            pair = next((p for p in mine if p.direction == want), mine[0])
            a, b = (pair.clip_a, pair.clip_b) if pair.direction == want else (pair.clip_b, pair.clip_a)
            both.append({"clips": [runs.clip_json(st, "A", a), runs.clip_json(st, "B", b)],
                         "label": cfg.label_of(dim, want), "direction": want})
        out[dim] = {**both[0], "both": both}
    return out


@bp.get("/openapi.json")
def openapi():  # type: ignore[no-untyped-def]
    return jsonify(openapi_document())
