"""Every API endpoint and its error cases, through the Flask test client, on SQLite and PostgreSQL."""

from __future__ import annotations

from typing import Any

from study_app.state import app_state


def first_trial(client: Any, pid: str, h: dict[str, str]) -> dict[str, Any]:
    r = client.get(f"/api/v1/participants/{pid}/next", headers=h)
    assert r.status_code == 200
    return r.get_json()["trial"]


def test_create_participant_contract(client: Any) -> None:
    r = client.post("/api/v1/participants", json={"external_id": "PID-1", "consent": True})
    assert r.status_code == 201
    d = r.get_json()
    assert set(d) == {"participant_id", "token"} and len(d["token"]) >= 40
    r2 = client.post("/api/v1/participants", json={"consent": True})
    assert r2.status_code == 201 and r2.get_json()["token"] != d["token"]


def test_create_participant_errors(client: Any) -> None:
    assert client.post("/api/v1/participants", json={"external_id": "x"}).status_code == 422
    assert client.post("/api/v1/participants", json={"consent": False}).status_code == 422
    r = client.post("/api/v1/participants", data="{not json", content_type="application/json")
    assert r.status_code == 400 and r.get_json()["error"] == "malformed_json"
    r = client.post("/api/v1/participants", json=[1, 2])
    assert r.status_code == 400 and set(r.get_json()) == {"error", "detail"}
    assert client.post("/api/v1/participants", json={"consent": True, "external_id": 5}).status_code == 400
    assert client.post("/api/v1/participants", json={"consent": True, "external_id": "x" * 200}).status_code == 400
    r = client.post("/api/v1/participants", data="consent=true", content_type="application/x-www-form-urlencoded")
    assert r.status_code == 415
    r = client.post("/api/v1/participants", data=b"{" + b" " * 70000 + b"}", content_type="application/json")
    assert r.status_code == 413 and r.get_json()["error"]


def test_same_external_id_resumes_with_token_else_409(client: Any, helpers: Any) -> None:
    r = client.post("/api/v1/participants", json={"external_id": "PROLIFIC-A", "consent": True})
    pid, tok = r.get_json()["participant_id"], r.get_json()["token"]
    again = client.post("/api/v1/participants", json={"external_id": "PROLIFIC-A", "consent": True})
    assert again.status_code == 409 and again.get_json()["error"] == "already_started"
    resumed = client.post("/api/v1/participants", json={"external_id": "PROLIFIC-A", "consent": True},
                          headers={"Authorization": f"Bearer {tok}"})
    assert resumed.status_code == 200 and resumed.get_json()["participant_id"] == pid
    other_pid, other_h = helpers.new_participant(client, "PROLIFIC-B")
    stolen = client.post("/api/v1/participants", json={"external_id": "PROLIFIC-A", "consent": True},
                         headers=other_h)
    assert stolen.status_code == 409


def test_next_contract_and_auth(client: Any, app: Any, helpers: Any) -> None:
    pid, h = helpers.new_participant(client)
    t = first_trial(client, pid, h)
    assert set(t) >= {"trial_id", "index", "total", "kind", "clips", "options"}
    assert t["index"] == 0 and t["total"] == 16 and t["kind"] == "practice"
    assert [c["role"] for c in t["clips"]] == ["A", "B"]
    assert all(c["url"].startswith("/clips/") for c in t["clips"])
    assert len(t["options"]) == 13
    # the clip id (which spells the condition) never appears in what the participant sees
    text = str(t)
    assert "beat_" not in text and "spc_hi" not in text
    assert client.get(f"/api/v1/participants/{pid}/next").status_code == 401
    r = client.get(f"/api/v1/participants/{pid}/next", headers={"Authorization": "Bearer nope"})
    assert r.status_code == 401 and r.get_json()["error"] == "unauthorized"
    r = client.get(f"/api/v1/participants/{pid}/next", headers={"Authorization": "Basic abc"})
    assert r.status_code == 401
    other, oh = helpers.new_participant(client)
    assert client.get(f"/api/v1/participants/{pid}/next", headers=oh).status_code == 403
    assert client.get("/api/v1/participants/doesnotexist/next", headers=h).status_code == 404


def test_response_contract_idempotent_and_conflict(client: Any, app: Any, helpers: Any) -> None:
    pid, h = helpers.new_participant(client)
    t = first_trial(client, pid, h)
    dim, direction = helpers.answer_of(app, t["trial_id"])
    url = f"/api/v1/trials/{t['trial_id']}/response"
    r = client.post(url, json={"dimension": dim, "direction": direction, "rt_ms": 1500}, headers=h)
    assert r.status_code == 201
    assert r.get_json()["feedback"]["correct"] is True  # practice trial: feedback
    r = client.post(url, json={"dimension": dim, "direction": direction, "rt_ms": 9999}, headers=h)
    assert r.status_code == 200 and r.get_json()["stored"] is False
    r = client.post(url, json={"dimension": dim, "direction": -direction, "rt_ms": 1500}, headers=h)
    assert r.status_code == 409 and r.get_json()["error"] == "already_answered"
    from study_app.models import Response
    with app_state(app).db.reading() as s:
        rows = s.query(Response).filter_by(trial_id=t["trial_id"]).all()
        assert len(rows) == 1 and rows[0].rt_ms == 1500  # the retry changed nothing
    nxt = first_trial(client, pid, h)
    assert nxt["trial_id"] != t["trial_id"] and nxt["index"] == 1


def test_response_validation_errors(client: Any, app: Any, helpers: Any) -> None:
    pid, h = helpers.new_participant(client)
    t = first_trial(client, pid, h)
    url = f"/api/v1/trials/{t['trial_id']}/response"
    cases = [
        ({"dimension": "spc", "direction": 1}, 400),                  # rt_ms missing
        ({"dimension": "spc", "rt_ms": 5}, 400),                      # direction missing
        ({"dimension": "xyz", "direction": 1, "rt_ms": 5}, 422),
        ({"dimension": "spc", "direction": 2, "rt_ms": 5}, 422),
        ({"dimension": "spc", "direction": True, "rt_ms": 5}, 422),
        ({"dimension": None, "direction": 1, "rt_ms": 5}, 400),
        ({"dimension": "spc", "direction": 1, "rt_ms": -1}, 400),
        ({"dimension": "spc", "direction": 1, "rt_ms": "fast"}, 400),
        ({"dimension": "spc", "direction": 1, "rt_ms": 5, "replays_a": 3}, 422),   # limit 2
        ({"dimension": "spc", "direction": 1, "rt_ms": 5, "watch_coverage": 0.5}, 422),  # must watch
        ({"dimension": "spc", "direction": 1, "rt_ms": 5, "watch_coverage": 7}, 400),
    ]
    for body, code in cases:
        r = client.post(url, json=body, headers=h)
        assert r.status_code == code, (body, r.get_json())
        assert set(r.get_json()) == {"error", "detail"}
    assert client.post(url, data="[", content_type="application/json", headers=h).status_code == 400
    assert client.post(url, json={"dimension": None, "direction": None, "rt_ms": 5}).status_code == 401
    assert client.post("/api/v1/trials/nope/response", json={"dimension": None, "direction": None, "rt_ms": 5},
                       headers=h).status_code == 404
    # another participant's trial is not found for me
    other, oh = helpers.new_participant(client)
    r = client.post(url, json={"dimension": None, "direction": None, "rt_ms": 5}, headers=oh)
    assert r.status_code == 404
    # nothing of the rejected requests was stored
    from study_app.models import Response
    with app_state(app).db.reading() as s:
        assert s.query(Response).count() == 0


def test_no_difference_rejected_when_not_offered(make_app: Any, helpers: Any) -> None:
    app = make_app(no_difference=False, catch_trials=0)
    client = app.test_client()
    pid, h = helpers.new_participant(client)
    t = first_trial(client, pid, h)
    assert len(t["options"]) == 12
    r = client.post(f"/api/v1/trials/{t['trial_id']}/response", json={"dimension": None, "direction": None,
                                                                       "rt_ms": 5}, headers=h)
    assert r.status_code == 422


def test_out_of_order_answer_is_409(client: Any, app: Any, helpers: Any) -> None:
    pid, h = helpers.new_participant(client)
    from study_app.models import Trial
    with app_state(app).db.reading() as s:
        later = s.query(Trial).filter_by(participant_id=pid, index=3).one()
    r = client.post(f"/api/v1/trials/{later.id}/response", json={"dimension": None, "direction": None,
                                                                  "rt_ms": 5}, headers=h)
    assert r.status_code == 409 and r.get_json()["error"] == "not_current"


def test_participant_status_and_forms(client: Any, app: Any, helpers: Any) -> None:
    pid, h = helpers.new_participant(client)
    r = client.get(f"/api/v1/participants/{pid}", headers=h)
    assert r.status_code == 200 and r.get_json()["demographics_done"] is False
    r = client.post(f"/api/v1/participants/{pid}/demographics", json={"age": 33, "gender": "female"}, headers=h)
    assert r.status_code == 200
    assert client.post(f"/api/v1/participants/{pid}/demographics", json={"age": 7}, headers=h).status_code == 422
    assert client.post(f"/api/v1/participants/{pid}/demographics", json={"shoe": 42}, headers=h).status_code == 400
    assert client.post(f"/api/v1/participants/{pid}/questionnaire", json={"difficulty": 9}, headers=h).status_code == 422
    assert client.post(f"/api/v1/participants/{pid}/questionnaire", json={"difficulty": 2, "videos_ok": True},
                       headers=h).status_code == 200
    assert client.post(f"/api/v1/participants/{pid}/questionnaire", json={}).status_code == 401
    d = client.get(f"/api/v1/participants/{pid}", headers=h).get_json()
    assert d["demographics_done"] and d["questionnaire_done"] and d["status"] == "active"
    from study_app.models import Participant
    with app_state(app).db.reading() as s:
        assert s.get(Participant, pid).demographics == {"age": 33, "gender": "female"}
    other, oh = helpers.new_participant(client)
    assert client.get(f"/api/v1/participants/{pid}", headers=oh).status_code == 403


def test_video_failure_replacement(client: Any, app: Any, helpers: Any) -> None:
    pid, h = helpers.new_participant(client)
    t = first_trial(client, pid, h)
    total = t["total"]
    r = client.post(f"/api/v1/trials/{t['trial_id']}/video-failed", json={"detail": "black screen"}, headers=h)
    assert r.status_code == 200 and r.get_json()["replaced"] is True
    again = client.post(f"/api/v1/trials/{t['trial_id']}/video-failed", json={}, headers=h)
    assert again.status_code == 200 and again.get_json()["stored"] is False
    nxt = first_trial(client, pid, h)
    assert nxt["trial_id"] != t["trial_id"] and nxt["total"] == total  # the list keeps its length
    r = client.post(f"/api/v1/trials/{t['trial_id']}/response", json={"dimension": None, "direction": None,
                                                                       "rt_ms": 5}, headers=h)
    assert r.status_code == 409 and r.get_json()["error"] == "trial_replaced"
    assert client.post(f"/api/v1/trials/{t['trial_id']}/video-failed", json={"detail": 5},
                       headers=h).status_code == 400
    from study_app.models import Trial
    with app_state(app).db.reading() as s:
        rep = s.query(Trial).filter_by(replaces=t["trial_id"]).one()
        assert rep.pair_id == s.get(Trial, t["trial_id"]).pair_id and rep.index == total


def test_video_failures_limited(make_app: Any, helpers: Any) -> None:
    app = make_app(max_video_failures=1)
    client = app.test_client()
    pid, h = helpers.new_participant(client)
    t1 = first_trial(client, pid, h)
    assert client.post(f"/api/v1/trials/{t1['trial_id']}/video-failed", json={}, headers=h).get_json()["replaced"]
    t2 = first_trial(client, pid, h)
    r = client.post(f"/api/v1/trials/{t2['trial_id']}/video-failed", json={}, headers=h).get_json()
    assert r["replaced"] is False
    assert first_trial(client, pid, h)["total"] == t1["total"] - 1


def test_oracle_only_with_allow_bots(make_app: Any, helpers: Any) -> None:
    app = make_app(allow_bots=False)
    client = app.test_client()
    pid, h = helpers.new_participant(client)
    t = first_trial(client, pid, h)
    assert client.get(f"/api/v1/trials/{t['trial_id']}/oracle", headers=h).status_code == 404


def test_study_description_and_health(client: Any) -> None:
    d = client.get("/api/v1/study").get_json()
    assert d["title"] == "Test study" and len(d["options"]) == 13
    assert set(d["examples"]) == {"oac", "spc", "tmp", "flt", "pwr", "rep"}
    assert all(len(e["clips"]) == 2 for e in d["examples"].values())
    # worked examples in both directions, from the held-out base, never from test pairs
    for dim, e in d["examples"].items():
        assert [x["direction"] for x in e["both"]] == [1, -1]
        assert {x["label"] for x in e["both"]} == {o["label"] for o in d["options"] if o["dimension"] == dim}
    urls = {c["url"] for e in d["examples"].values() for x in e["both"] for c in x["clips"]}
    m = app_state(client.application).manifest
    test_urls = {f"/clips/{m.clips[c].key}.mp4" for p in m.pairs_of("test") for c in (p.clip_a, p.clip_b)}
    assert urls and not urls & test_urls
    r = client.get("/healthz")
    assert r.status_code == 200 and r.data == b"ok"


def test_unknown_api_route_and_method_are_json(client: Any) -> None:
    r = client.get("/api/v1/nothing")
    assert r.status_code == 404 and set(r.get_json()) == {"error", "detail"}
    r = client.delete("/api/v1/participants")
    assert r.status_code == 405 and r.get_json()["error"]


def test_security_headers(client: Any) -> None:
    for path in ("/", "/api/v1/study", "/admin/login"):
        r = client.get(path)
        assert "frame-ancestors 'none'" in r.headers["Content-Security-Policy"]
        assert "script-src 'self'" in r.headers["Content-Security-Policy"]
        assert r.headers["X-Frame-Options"] == "DENY"
        assert r.headers["X-Content-Type-Options"] == "nosniff"
        assert r.headers["Referrer-Policy"] == "no-referrer"
    assert client.get("/api/v1/study").headers["Cache-Control"] == "no-store"


def test_paused_study_refuses_new_participants_but_lets_runs_finish(client: Any, app: Any, helpers: Any) -> None:
    from study_app import runs
    pid, h = helpers.new_participant(client)
    runs.set_paused(app_state(app), True)
    r = client.post("/api/v1/participants", json={"consent": True})
    assert r.status_code == 503 and r.get_json()["error"] == "paused"
    assert client.get(f"/api/v1/participants/{pid}/next", headers=h).status_code == 200
    assert client.get("/api/v1/study").get_json()["paused"] is True


def test_full_study_refuses(make_app: Any, helpers: Any) -> None:
    client = make_app(target_participants=2).test_client()
    helpers.new_participant(client)
    helpers.new_participant(client)
    r = client.post("/api/v1/participants", json={"consent": True})
    assert r.status_code == 503 and r.get_json()["error"] == "study_full"


def test_answer_visibility_and_time_shown_fields(make_app: Any, helpers: Any) -> None:
    """visible_a/visible_b in [0, 1] and rt_shown_ms in [0, 3 600 000] are optional, range-checked
    (400), held to 95 % under must_watch (422) and stored by the hot-path insert."""
    from study_app.models import Response

    app = make_app()
    client = app.test_client()
    pid, h = helpers.new_participant(client)
    t = first_trial(client, pid, h)
    url = f"/api/v1/trials/{t['trial_id']}/response"
    ok = {"dimension": None, "direction": None, "rt_ms": 5}
    for extra, code, error in [
        ({"visible_a": 1.2}, 400, "invalid_body"), ({"visible_b": -0.1}, 400, "invalid_body"),
        ({"visible_a": "all"}, 400, "invalid_body"), ({"visible_b": True}, 400, "invalid_body"),
        ({"rt_shown_ms": -1}, 400, "invalid_body"), ({"rt_shown_ms": 3_600_001}, 400, "invalid_body"),
        ({"rt_shown_ms": 12.5}, 400, "invalid_body"),
        ({"visible_a": 0.94, "visible_b": 1.0}, 422, "must_watch"),
        ({"visible_a": 1.0, "visible_b": 0.2}, 422, "must_watch"),
    ]:
        r = client.post(url, json={**ok, **extra}, headers=h)
        assert (r.status_code, r.get_json()["error"]) == (code, error), extra
    with app_state(app).db.reading() as s:
        assert s.query(Response).count() == 0
    r = client.post(url, json={**ok, "visible_a": 0.96, "visible_b": 1, "rt_shown_ms": 2500}, headers=h)
    assert r.status_code == 201, r.get_json()
    with app_state(app).db.reading() as s:
        row = s.get(Response, t["trial_id"])
        assert (row.visible_a, row.visible_b, row.rt_shown_ms) == (0.96, 1.0, 2500)
    # without must_watch a low visibility is stored as measured, not refused
    app2 = make_app(must_watch=False, name="no-watch")
    c2 = app2.test_client()
    pid2, h2 = helpers.new_participant(c2)
    t2 = first_trial(c2, pid2, h2)
    r = c2.post(f"/api/v1/trials/{t2['trial_id']}/response", json={**ok, "visible_a": 0.1, "visible_b": 0.0},
                headers=h2)
    assert r.status_code == 201
    with app_state(app2).db.reading() as s:
        assert s.get(Response, t2["trial_id"]).visible_a == 0.1


def test_join_with_preflight_result(make_app: Any) -> None:
    """The optional preflight object is validated (known keys, bounded), checked against the
    device rules (422 preflight_failed, nobody created) and stored with the participant."""
    from study_app.models import Participant

    app = make_app(desktop_only=True, min_viewport_width=800, min_viewport_height=500)
    client = app.test_client()
    good = {"clip_played": True, "saw_motion": True, "first_frame_ms": 120, "viewport_width": 1280,
            "viewport_height": 720, "device_class": "desktop", "pointer": "fine"}
    for bad, code in [({"extra": 1}, 400), ({"viewport_width": 0}, 400), ({"device_class": "tv"}, 400),
                      ({"clip_played": "yes"}, 400), ({"first_frame_ms": True}, 400),
                      ({"device_class": "phone"}, 422), ({"viewport_width": 799}, 422),
                      ({"viewport_height": 499}, 422), ({"saw_motion": False}, 422)]:
        r = client.post("/api/v1/participants", json={"consent": True, "preflight": {**good, **bad}})
        assert r.status_code == code, (bad, r.get_json())
    assert client.post("/api/v1/participants", json={"consent": True, "preflight": [1]}).status_code == 400
    with app_state(app).db.reading() as s:
        assert s.query(Participant).count() == 0
    r = client.post("/api/v1/participants", json={"consent": True, "preflight": good})
    assert r.status_code == 201
    r2 = client.post("/api/v1/participants", json={"consent": True})  # optional: API clients, bots
    assert r2.status_code == 201
    with app_state(app).db.reading() as s:
        assert s.get(Participant, r.get_json()["participant_id"]).preflight == good
        assert s.get(Participant, r2.get_json()["participant_id"]).preflight is None


def test_a_study_with_sound_requires_the_sound_check_when_a_preflight_is_sent(stimuli_dir: Any, tmp_path: Any,
                                                                               db_url: str, helpers: Any) -> None:
    from study_app import create_app

    root = helpers.with_sound(stimuli_dir, tmp_path / "sound")
    app = create_app(helpers.study_config(), stimuli_dir=root, db_url=db_url, testing=True)
    c = app.test_client()
    base = {"clip_played": True, "saw_motion": True}
    r = c.post("/api/v1/participants", json={"consent": True, "preflight": {**base, "audio_heard": False}})
    assert r.status_code == 422 and r.get_json()["error"] == "preflight_failed"
    r = c.post("/api/v1/participants", json={"consent": True, "preflight": base})  # no sound check
    assert r.status_code == 422
    r = c.post("/api/v1/participants", json={"consent": True, "preflight": {**base, "audio_heard": True,
                                                                             "audio_attempts": 2}})
    assert r.status_code == 201
    r = c.post("/api/v1/participants", json={"consent": True, "preflight": {**base, "audio_attempts": 11}})
    assert r.status_code == 400
    app_state(app).db.dispose()
    # the same preflight without sound in the study is fine
    quiet = create_app(helpers.study_config(), stimuli_dir=stimuli_dir, db_url=db_url, testing=True)
    assert quiet.test_client().post("/api/v1/participants", json={"consent": True, "preflight": base}).status_code == 201
    assert quiet.test_client().get("/api/v1/study").get_json()["sound"] is False
    app_state(quiet).db.dispose()
