"""The OpenAPI 3 description of the participant API (hand-written; a test checks it lists every route)."""

from __future__ import annotations

from typing import Any

ERR = {"$ref": "#/components/schemas/Error"}


def _err(*codes: int) -> dict[str, Any]:
    text = {400: "malformed or invalid body", 401: "missing or wrong token", 403: "another participant's",
            404: "unknown id", 409: "conflict", 413: "body too large", 415: "not JSON",
            422: "invalid value", 503: "paused, full or busy"}
    return {str(c): {"description": text[c], "content": {"application/json": {"schema": ERR}}} for c in codes}


def _ok(code: int, schema: dict[str, Any], desc: str = "ok") -> dict[str, Any]:
    return {str(code): {"description": desc, "content": {"application/json": {"schema": schema}}}}


def _json_body(schema: dict[str, Any]) -> dict[str, Any]:
    return {"required": True, "content": {"application/json": {"schema": schema}}}


PID = {"name": "participant_id", "in": "path", "required": True, "schema": {"type": "string"}}
TID = {"name": "trial_id", "in": "path", "required": True, "schema": {"type": "string"}}
SEC = [{"bearer": []}]
OBJ = {"type": "object"}


def openapi_document() -> dict[str, Any]:
    return {
        "openapi": "3.0.3",
        "info": {"title": "gesturelab study API", "version": "1.0.0",
                 "description": "Participant API of the gesturelab study app (shared/CONTRACTS.md)."},
        "servers": [{"url": "/"}],
        "components": {
            "securitySchemes": {"bearer": {"type": "http", "scheme": "bearer"}},
            "schemas": {
                "Error": {"type": "object", "required": ["error", "detail"],
                          "properties": {"error": {"type": "string"}, "detail": {"type": "string"}}},
                "Option": {"type": "object", "properties": {
                    "dimension": {"type": "string", "nullable": True,
                                  "enum": ["oac", "spc", "tmp", "flt", "pwr", "rep", None]},
                    "direction": {"type": "integer", "nullable": True, "enum": [1, -1, None]},
                    "label": {"type": "string"}, "key": {"type": "string"}}},
                "Clip": {"type": "object", "properties": {
                    "role": {"type": "string", "enum": ["A", "B"]}, "url": {"type": "string"},
                    "duration_s": {"type": "number"}, "width": {"type": "integer"},
                    "height": {"type": "integer"}}},
                "Trial": {"type": "object", "required": ["trial_id", "index", "total", "kind", "clips", "options"],
                          "properties": {
                              "trial_id": {"type": "string"}, "index": {"type": "integer"},
                              "total": {"type": "integer"},
                              "kind": {"type": "string", "enum": ["test", "catch", "practice", "attention"]},
                              "clips": {"type": "array", "items": {"$ref": "#/components/schemas/Clip"}},
                              "options": {"type": "array", "items": {"$ref": "#/components/schemas/Option"}},
                              "left_role": {"type": "string", "enum": ["A", "B"]},
                              "replay_limit": {"type": "integer"}, "must_watch": {"type": "boolean"},
                              "attention": OBJ, "prefetch": {"type": "array", "items": {"type": "string"}}}},
                "Answer": {"type": "object", "required": ["dimension", "direction", "rt_ms"], "properties": {
                    "dimension": {"type": "string", "nullable": True},
                    "direction": {"type": "integer", "nullable": True, "enum": [1, -1, None]},
                    "rt_ms": {"type": "integer", "minimum": 0}, "replays_a": {"type": "integer"},
                    "replays_b": {"type": "integer"}, "watch_coverage": {"type": "number"},
                    "blur_count": {"type": "integer"}, "screen_width": {"type": "integer"},
                    "screen_height": {"type": "integer"},
                    "rt_shown_ms": {"type": "integer", "minimum": 0, "maximum": 3600000,
                                    "description": "ms from the trial being shown to the answer"},
                    "visible_a": {"type": "number", "minimum": 0, "maximum": 1,
                                  "description": "share of clip A's playback during which >= 75 % of it was "
                                                 "in the viewport of a visible page (the best complete "
                                                 "playback); under must_watch below 0.95 is 422"},
                    "visible_b": {"type": "number", "minimum": 0, "maximum": 1,
                                  "description": "the same for clip B"}}},
                "Preflight": {"type": "object", "additionalProperties": False,
                              "description": "the pre-flight check's result (known keys only); a result that "
                                             "fails the study's device rules is 422 preflight_failed",
                              "properties": {
                                  "clip_played": {"type": "boolean"}, "saw_motion": {"type": "boolean"},
                                  "first_frame_ms": {"type": "integer", "minimum": 0, "maximum": 600000,
                                                     "nullable": True},
                                  "viewport_width": {"type": "integer", "minimum": 1, "maximum": 100000},
                                  "viewport_height": {"type": "integer", "minimum": 1, "maximum": 100000},
                                  "device_class": {"type": "string", "enum": ["desktop", "tablet", "phone"]},
                                  "pointer": {"type": "string", "enum": ["fine", "coarse", "none"]},
                                  "audio_heard": {"type": "boolean", "description": "studies with sound: "
                                                  "the sound check was passed (required true there)"},
                                  "audio_attempts": {"type": "integer", "minimum": 0, "maximum": 10}}},
            },
        },
        "paths": {
            "/api/v1/participants": {"post": {
                "summary": "Start a run (same external_id again with its own token: resume; otherwise 409)",
                "requestBody": _json_body({"type": "object", "required": ["consent"], "properties": {
                    "external_id": {"type": "string"}, "study_id": {"type": "string"},
                    "session_id": {"type": "string"}, "consent": {"type": "boolean"},
                    "preflight": {"$ref": "#/components/schemas/Preflight"}}}),
                "responses": {**_ok(201, {"type": "object", "properties": {
                    "participant_id": {"type": "string"}, "token": {"type": "string"}}}, "created"),
                    **_ok(200, OBJ, "resumed"), **_err(400, 409, 413, 415, 422, 503)}}},
            "/api/v1/participants/{participant_id}": {"get": {
                "summary": "Status and progress of the run", "security": SEC, "parameters": [PID],
                "responses": {**_ok(200, OBJ), **_err(401, 403, 404)}}},
            "/api/v1/participants/{participant_id}/next": {"get": {
                "summary": "The first unanswered trial, or done with the completion code",
                "security": SEC, "parameters": [PID],
                "responses": {**_ok(200, {"type": "object", "properties": {
                    "done": {"type": "boolean"}, "trial": {"$ref": "#/components/schemas/Trial"},
                    "completion_code": {"type": "string"}, "redirect_url": {"type": "string", "nullable": True}}}),
                    **_err(401, 403, 404, 409)}}},
            "/api/v1/participants/{participant_id}/demographics": {"post": {
                "summary": "Store the short demographics form", "security": SEC, "parameters": [PID],
                "requestBody": _json_body(OBJ), "responses": {**_ok(200, OBJ), **_err(400, 401, 403, 404, 422)}}},
            "/api/v1/participants/{participant_id}/questionnaire": {"post": {
                "summary": "Store the end questionnaire", "security": SEC, "parameters": [PID],
                "requestBody": _json_body(OBJ), "responses": {**_ok(200, OBJ), **_err(400, 401, 403, 404, 422)}}},
            "/api/v1/trials/{trial_id}/response": {"post": {
                "summary": "Answer a trial (same answer again: 200, nothing stored; different: 409)",
                "security": SEC, "parameters": [TID],
                "requestBody": _json_body({"$ref": "#/components/schemas/Answer"}),
                "responses": {**_ok(201, OBJ, "stored"), **_ok(200, OBJ, "already stored, same answer"),
                              **_err(400, 401, 404, 409, 415, 422)}}},
            "/api/v1/trials/{trial_id}/video-failed": {"post": {
                "summary": "Report that a clip did not play; a replacement trial is appended",
                "security": SEC, "parameters": [TID], "requestBody": _json_body(OBJ),
                "responses": {**_ok(200, OBJ), **_err(400, 401, 404, 409)}}},
            "/api/v1/trials/{trial_id}/oracle": {"get": {
                "summary": "Expected answer, for simulated participants only (allow_bots)",
                "security": SEC, "parameters": [TID], "responses": {**_ok(200, OBJ), **_err(401, 404)}}},
            "/api/v1/study": {"get": {"summary": "Public study description (texts, options, examples)",
                                      "responses": _ok(200, OBJ)}},
            "/api/v1/openapi.json": {"get": {"summary": "This document", "responses": _ok(200, OBJ)}},
        },
    }
