"""Runs over time: resume, completion, reservation expiry and slot reuse, concurrent answers."""

from __future__ import annotations

import threading
from collections import Counter
from datetime import timedelta
from typing import Any

from sqlalchemy import update

from study_app.models import Participant, Response, Trial, utcnow
from study_app.state import app_state


def answer_all(client: Any, app: Any, helpers: Any, pid: str, h: dict[str, str], stop_after: int | None = None
               ) -> list[str]:
    done: list[str] = []
    while True:
        d = client.get(f"/api/v1/participants/{pid}/next", headers=h).get_json()
        if d["done"]:
            return done
        t = d["trial"]
        dim, direction = helpers.answer_of(app, t["trial_id"])
        r = client.post(f"/api/v1/trials/{t['trial_id']}/response",
                        json={"dimension": dim, "direction": direction, "rt_ms": 1200}, headers=h)
        assert r.status_code == 201
        done.append(t["trial_id"])
        if stop_after is not None and len(done) >= stop_after:
            return done


def test_resume_at_first_unanswered_after_a_new_app(make_app: Any, helpers: Any) -> None:
    app1 = make_app()
    c1 = app1.test_client()
    pid, h = helpers.new_participant(c1, "resume-me")
    answered = answer_all(c1, app1, helpers, pid, h, stop_after=5)
    # a "crash": a brand-new app object on the same database
    app2 = make_app()
    c2 = app2.test_client()
    t = c2.get(f"/api/v1/participants/{pid}/next", headers=h).get_json()["trial"]
    assert t["index"] == 5 and t["trial_id"] not in answered
    # the trial list itself is the same (stored, not re-planned)
    with app_state(app2).db.reading() as s:
        ids = [x.id for x in s.query(Trial).filter_by(participant_id=pid).order_by(Trial.index)]
    assert ids[:5] == answered and ids[5] == t["trial_id"]
    rest = answer_all(c2, app2, helpers, pid, h)
    assert len(answered) + len(rest) == t["total"]
    d = c2.get(f"/api/v1/participants/{pid}/next", headers=h).get_json()
    assert d == {"done": True, "completion_code": "DONE123", "redirect_url": None}
    with app_state(app2).db.reading() as s:
        p = s.get(Participant, pid)
        assert p.status == "completed" and p.completed_at is not None
        assert s.query(Response).filter_by(participant_id=pid).count() == t["total"]


def test_redirect_url_gets_the_code(make_app: Any, helpers: Any) -> None:
    app = make_app(redirect_url="https://app.prolific.com/submissions/complete?cc={code}", practice_trials=0,
                   catch_trials=0, attention_trials=0, trials_per_participant=1)
    c = app.test_client()
    pid, h = helpers.new_participant(c)
    answer_all(c, app, helpers, pid, h)
    d = c.get(f"/api/v1/participants/{pid}/next", headers=h).get_json()
    assert d["redirect_url"] == "https://app.prolific.com/submissions/complete?cc=DONE123"


def _expire(app: Any, pid: str) -> None:
    with app_state(app).db.writing() as s:
        s.execute(update(Participant).where(Participant.id == pid)
                  .values(reserved_until=utcnow() - timedelta(minutes=1)))


def test_reservation_expiry_frees_the_slot(make_app: Any, helpers: Any) -> None:
    app = make_app(target_participants=2)
    c = app.test_client()
    p1, h1 = helpers.new_participant(c)
    p2, h2 = helpers.new_participant(c)
    assert c.post("/api/v1/participants", json={"consent": True}).status_code == 503  # full
    _expire(app, p1)
    p3, h3 = helpers.new_participant(c)  # p1's reservation ran out: p3 takes its slot
    with app_state(app).db.reading() as s:
        a, b = s.get(Participant, p1), s.get(Participant, p3)
        assert a.status == "abandoned" and a.held_slot is None
        assert b.slot == a.slot and b.held_slot == a.slot and b.status == "active"
    # the abandoned participant comes back: it may continue (its list is kept) without a slot
    r = c.get(f"/api/v1/participants/{p1}/next", headers=h1)
    assert r.status_code == 200
    with app_state(app).db.reading() as s:
        back = s.get(Participant, p1)
        assert back.status == "active" and back.held_slot is None


def test_abandoned_run_retakes_free_slot(make_app: Any, helpers: Any) -> None:
    app = make_app()
    c = app.test_client()
    p1, h1 = helpers.new_participant(c)
    _expire(app, p1)
    helpers.new_participant(c)  # triggers the expiry; takes slot 0? no: slot 0 is free again
    with app_state(app).db.reading() as s:
        slots = sorted(p.slot for p in s.query(Participant))
    assert slots == [0, 0]  # the newcomer reused slot 0
    c.get(f"/api/v1/participants/{p1}/next", headers=h1)
    with app_state(app).db.reading() as s:
        assert s.get(Participant, p1).held_slot is None  # slot 0 is held by the newcomer


def test_balance_of_assignment_through_the_api(make_app: Any, helpers: Any) -> None:
    app = make_app(trials_per_participant=6)
    c = app.test_client()
    n = 24
    for _ in range(n):
        helpers.new_participant(c)
    with app_state(app).db.reading() as s:
        tests = s.query(Trial).filter_by(kind="test").all()
        slots = sorted(p.slot for p in s.query(Participant))
    assert slots == list(range(n))
    shown = Counter(t.pair_id for t in tests)
    # 11 pairs (the two oac pairs are one reversed), six per participant, in groups of four
    assert len(shown) == 11 and max(shown.values()) - min(shown.values()) <= 4
    swapped = Counter(t.pair_id for t in tests if t.swapped)
    left_b = Counter(t.pair_id for t in tests if t.left_role == "B")
    for pid, k in shown.items():
        assert abs(2 * swapped[pid] - k) <= 1 and abs(2 * left_b[pid] - k) <= 1
    assert "beat-broken" not in shown


def test_two_threads_answering_the_same_trial(make_app: Any, helpers: Any) -> None:
    """Same answer from two threads at once: exactly one row, one 201 and one 200."""
    import requests

    from study_app.serve import start_in_thread, stop

    app = make_app()
    port = _port()
    server = start_in_thread(app, "127.0.0.1", port, threads=4)
    try:
        base = f"http://127.0.0.1:{port}"
        for round_ in range(6):
            d = requests.post(f"{base}/api/v1/participants", json={"consent": True}, timeout=10).json()
            h = {"Authorization": f"Bearer {d['token']}"}
            t = requests.get(f"{base}/api/v1/participants/{d['participant_id']}/next", headers=h, timeout=10).json()
            tid = t["trial"]["trial_id"]
            barrier = threading.Barrier(2)
            codes: list[int] = []
            different = round_ % 2 == 1

            ths = [threading.Thread(target=_post_at_barrier,
                                    args=(barrier, codes, f"{base}/api/v1/trials/{tid}/response", h,
                                          {"dimension": "spc", "direction": -1 if (different and k) else 1,
                                           "rt_ms": 1000 + k}))
                   for k in range(2)]
            for th in ths:
                th.start()
            for th in ths:
                th.join()
            assert sorted(codes) == ([201, 409] if different else [200, 201]), codes
            with app_state(app).db.reading() as s:
                assert s.query(Response).filter_by(trial_id=tid).count() == 1
    finally:
        stop(server)


def test_concurrent_participants_get_distinct_slots(make_app: Any, helpers: Any) -> None:
    import requests

    from study_app.serve import start_in_thread, stop

    app = make_app()
    port = _port()
    server = start_in_thread(app, "127.0.0.1", port, threads=6)
    try:
        codes: list[int] = []

        def create() -> None:
            codes.append(requests.post(f"http://127.0.0.1:{port}/api/v1/participants", json={"consent": True},
                                       timeout=30).status_code)

        ths = [threading.Thread(target=create) for _ in range(12)]
        for th in ths:
            th.start()
        for th in ths:
            th.join()
        assert codes == [201] * 12
        with app_state(app).db.reading() as s:
            assert sorted(p.held_slot for p in s.query(Participant)) == list(range(12))
    finally:
        stop(server)


def test_many_server_processes_joining_at_once_get_distinct_slots(make_app: Any) -> None:
    """Several apps on one database (as gunicorn's processes are): a burst of joins all succeed.

    Each app serialises its own writers, but the processes race each other for the first free
    slot; on PostgreSQL that race used to end in 503 "busy" for some joins after 20 lost rounds.
    """
    apps = [make_app() for _ in range(6)]
    per_app = 8
    barrier = threading.Barrier(len(apps) * per_app)
    codes: list[int] = []

    def join(app: Any) -> None:
        client = app.test_client()
        barrier.wait()
        codes.append(client.post("/api/v1/participants", json={"consent": True}).status_code)

    ths = [threading.Thread(target=join, args=(a,)) for a in apps for _ in range(per_app)]
    for th in ths:
        th.start()
    for th in ths:
        th.join()
    n = len(apps) * per_app
    assert Counter(codes) == {201: n}
    with app_state(apps[0]).db.reading() as s:
        assert sorted(p.held_slot for p in s.query(Participant)) == list(range(n))


def test_one_external_id_joining_from_many_processes_at_once_gets_one_run(make_app: Any) -> None:
    """The same Prolific id from several server processes at the same instant (a double click
    across tabs): one run is created, every other request is told it exists."""
    apps = [make_app() for _ in range(4)]
    barrier = threading.Barrier(len(apps) * 2)
    codes: list[int] = []

    def join(app: Any) -> None:
        client = app.test_client()
        barrier.wait()
        codes.append(client.post("/api/v1/participants", json={"consent": True, "external_id": "dup-1"}
                                 ).status_code)

    ths = [threading.Thread(target=join, args=(a,)) for a in apps for _ in range(2)]
    for th in ths:
        th.start()
    for th in ths:
        th.join()
    assert Counter(codes) == {201: 1, 409: len(ths) - 1}
    with app_state(apps[0]).db.reading() as s:
        assert [p.external_id for p in s.query(Participant)] == ["dup-1"]


def _post_at_barrier(barrier: threading.Barrier, codes: list[int], url: str, headers: dict[str, str],
                     body: dict[str, Any]) -> None:
    import requests

    barrier.wait()
    codes.append(requests.post(url, json=body, headers=headers, timeout=30).status_code)


def _port() -> int:
    import socket

    with socket.socket() as sk:
        sk.bind(("127.0.0.1", 0))
        return int(sk.getsockname()[1])
