"""Faults while a study is served over loopback: the database read-only or full (SQLite and
PostgreSQL), PostgreSQL restarted, the stimulus directory gone.

For each: participants get a 503 JSON error saying why (never a 500 traceback), nothing stored
before the fault is lost, and service resumes by itself once the fault is gone (no restart of
the app). Real SQLite files and real PostgreSQL clusters; on SQLite the fault is a per-connection
PRAGMA (`query_only`, `max_page_count`): the tests run as root, for whom a read-only file mode
changes nothing, and a full disk cannot be made here.
"""

from __future__ import annotations

import shutil
import socket
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
import requests
import sqlalchemy as sa

from study_app.state import app_state

TIMEOUT = 10  # seconds per HTTP request: a hung server fails the test instead of blocking it


def _free_port() -> int:
    with socket.socket() as sk:
        sk.bind(("127.0.0.1", 0))
        return int(sk.getsockname()[1])


class Served:
    """An app served by waitress in a thread on a free loopback port, with a requests session."""

    def __init__(self, app: Any) -> None:
        from study_app.serve import start_in_thread

        self.app, self.db = app, app_state(app).db
        port = _free_port()
        self.server = start_in_thread(app, "127.0.0.1", port, threads=4)
        self.url = f"http://127.0.0.1:{port}"
        self.http = requests.Session()

    def call(self, method: str, path: str, token: str | None = None, **kw: Any) -> requests.Response:
        headers = {"Authorization": f"Bearer {token}"} if token else {}
        return self.http.request(method, self.url + path, headers=headers, timeout=TIMEOUT, **kw)

    def join(self) -> tuple[str, str]:
        r = self.call("POST", "/api/v1/participants", json={"consent": True})
        assert r.status_code == 201, r.text
        return r.json()["participant_id"], r.json()["token"]

    def next_trial(self, pid: str, token: str) -> dict[str, Any]:
        r = self.call("GET", f"/api/v1/participants/{pid}/next", token)
        assert r.status_code == 200, r.text
        return dict(r.json()["trial"])

    def answer(self, trial_id: str, token: str) -> requests.Response:
        return self.call("POST", f"/api/v1/trials/{trial_id}/response", token,
                         json={"dimension": None, "direction": None, "rt_ms": 1500})

    def answer_some(self, pid: str, token: str, n: int) -> list[str]:
        done = []
        for _ in range(n):
            t = self.next_trial(pid, token)
            assert self.answer(t["trial_id"], token).status_code == 201
            done.append(t["trial_id"])
        return done

    def stored(self, pid: str) -> set[str]:
        """The participant's answered trials, read from the database itself."""
        from study_app.models import Response

        with self.db.reading() as s:
            return set(s.scalars(sa.select(Response.trial_id).where(Response.participant_id == pid)))

    def close(self) -> None:
        from study_app.serve import stop

        self.http.close()  # first: an open keep-alive connection holds the server's loop
        stop(self.server)
        self.db.dispose()


def _unavailable(r: requests.Response, reason: str) -> None:
    """A clear 503: JSON naming the problem, retry advice, no traceback."""
    assert r.status_code == 503, (r.status_code, r.text[:300])
    d = r.json()
    assert d["error"] == "database_unavailable" and reason in d["detail"], d
    assert "Traceback" not in r.text and r.headers.get("Retry-After")


@pytest.fixture()
def serve(stimuli_dir: Path, helpers: Any) -> Iterator[Callable[..., Served]]:
    from study_app import create_app

    made: list[Served] = []

    def make(db_url: str, stimuli: Path = stimuli_dir) -> Served:
        s = Served(create_app(helpers.study_config(), stimuli_dir=stimuli, db_url=db_url, testing=True))
        made.append(s)
        return s

    yield make
    for s in made:
        s.close()


class SqlitePragmaFault:
    """Apply PRAGMAs to every connection of an app's SQLite database: pooled ones as they are
    checked out, and the group-commit writer's long-lived one through a job of its own."""

    def __init__(self, db: Any) -> None:
        self.db = db
        self.pragmas: list[str] = []
        sa.event.listen(db.engine, "checkout", self._apply)

    def _apply(self, dbapi_conn: Any, _rec: Any, _proxy: Any) -> None:
        for p in self.pragmas:
            dbapi_conn.execute(p)

    def set(self, *pragmas: str) -> None:
        self.pragmas = list(pragmas)

        def job(cur: Any) -> None:
            for p in pragmas:
                cur.execute(p)

        import contextlib
        import sqlite3

        # if BEGIN itself is refused, the writer replaces its connection: checked out with the PRAGMAs
        with contextlib.suppress(sqlite3.OperationalError):
            self.db.run_write(job)


def _fault_round_trip(s: Served, fault_on: Callable[[], None], fault_off: Callable[[], None], reason: str,
                      answers_fail: bool) -> None:
    pid, token = s.join()
    before = s.answer_some(pid, token, 3)
    fault_on()
    _unavailable(s.call("POST", "/api/v1/participants", json={"consent": True}), reason)
    t = s.next_trial(pid, token)  # reading still works
    if answers_fail:
        _unavailable(s.answer(t["trial_id"], token), reason)
        _unavailable(s.call("POST", f"/api/v1/participants/{pid}/demographics", token, json={"age": 30}), reason)
    assert set(before) <= s.stored(pid)
    fault_off()
    r = s.answer(t["trial_id"], token)  # the same request again, as the page retries it
    assert r.status_code in (200, 201), r.text
    assert s.stored(pid) >= set(before) | {t["trial_id"]}
    pid2, token2 = s.join()
    assert len(s.answer_some(pid2, token2, 1)) == 1


def test_sqlite_read_only(serve: Callable[..., Served], tmp_path: Path) -> None:
    s = serve(f"sqlite:///{tmp_path / 'study.db'}")
    fault = SqlitePragmaFault(s.db)
    _fault_round_trip(s, lambda: fault.set("PRAGMA query_only = 1"), lambda: fault.set("PRAGMA query_only = 0"),
                      "read-only", answers_fail=True)


def test_sqlite_full(serve: Callable[..., Served], tmp_path: Path) -> None:
    """No page may be added: joins fill the last pages' slack, then one is refused with 503 "full";
    every join acknowledged before is stored with its trial list, and after the fault joins work."""
    from study_app.models import Participant, Trial

    s = serve(f"sqlite:///{tmp_path / 'study.db'}")
    fault = SqlitePragmaFault(s.db)
    pid, token = s.join()
    before = s.answer_some(pid, token, 3)
    fault.set("PRAGMA max_page_count = 1")  # clamped to the current size
    joined, refused = [], None
    for _ in range(100):
        r = s.call("POST", "/api/v1/participants", json={"consent": True})
        if r.status_code != 201:
            refused = r
            break
        joined.append(r.json()["participant_id"])
    assert refused is not None, "the database never filled up"
    _unavailable(refused, "full")
    fault.set("PRAGMA max_page_count = 1073741823")
    with s.db.reading() as ses:
        for p in joined:
            assert ses.get(Participant, p) is not None
            assert ses.scalar(sa.select(sa.func.count()).select_from(Trial).where(Trial.participant_id == p)) > 0
    assert set(before) <= s.stored(pid)
    assert len(s.answer_some(pid, token, 1)) == 1 and len(s.stored(pid)) == 4
    s.join()


def _private_db(cluster: Any) -> tuple[str, sa.Engine]:
    name = f"t{time.time_ns()}"
    # NullPool: each use is a new session (a SET must not linger in a pooled one)
    admin = sa.create_engine(f"{cluster.url}/postgres", isolation_level="AUTOCOMMIT", poolclass=sa.pool.NullPool)
    with admin.connect() as c:
        c.execute(sa.text(f'CREATE DATABASE "{name}"'))
    return f"{cluster.url}/{name}", admin


@pytest.mark.postgres
def test_postgres_read_only(serve: Callable[..., Served], private_postgres: Any) -> None:
    """The whole cluster turned read-only (what a failover to a standby or an operator does);
    sessions already open see it at once, as the app's pooled connections do."""
    url, admin = _private_db(private_postgres)

    def setting(on: bool) -> None:
        with admin.connect() as c:
            c.execute(sa.text("SET default_transaction_read_only = off"))
            c.execute(sa.text("ALTER SYSTEM SET default_transaction_read_only = on" if on
                              else "ALTER SYSTEM RESET default_transaction_read_only"))
            c.execute(sa.text("SELECT pg_reload_conf()"))
        deadline = time.monotonic() + 10
        with admin.connect() as c:  # a new session shows the reloaded setting
            while c.execute(sa.text("SHOW default_transaction_read_only")).scalar() != ("on" if on else "off"):
                assert time.monotonic() < deadline
                time.sleep(0.05)
        time.sleep(0.3)  # the open sessions take the reload at their next command

    try:
        s = serve(url)
        _fault_round_trip(s, lambda: setting(True), lambda: setting(False), "read-only", answers_fail=True)
    finally:
        setting(False)
        admin.dispose()


@pytest.mark.postgres
def test_postgres_full(serve: Callable[..., Served], private_postgres: Any) -> None:
    """PostgreSQL out of disk space. A full data volume cannot be made here, so triggers raise the
    server's own error for it (SQLSTATE 53100 disk_full, with its message) on every write to the
    study's tables: the same error class and path through the driver as a real full disk."""
    url, admin = _private_db(private_postgres)
    eng = sa.create_engine(url, poolclass=sa.pool.NullPool)
    tables = ("participants", "trials", "responses")

    def on() -> None:
        with eng.begin() as c:
            c.execute(sa.text("""CREATE FUNCTION gl_disk_full() RETURNS trigger LANGUAGE plpgsql AS $$
                BEGIN RAISE EXCEPTION USING ERRCODE = 'disk_full',
                    MESSAGE = 'could not extend file "base/16384/16385": No space left on device'; END $$"""))
            for t in tables:
                c.execute(sa.text(f"CREATE TRIGGER gl_full_{t} BEFORE INSERT OR UPDATE ON {t} "
                                  "FOR EACH STATEMENT EXECUTE FUNCTION gl_disk_full()"))

    def off() -> None:
        with eng.begin() as c:
            for t in tables:
                c.execute(sa.text(f"DROP TRIGGER IF EXISTS gl_full_{t} ON {t}"))
            c.execute(sa.text("DROP FUNCTION IF EXISTS gl_disk_full()"))

    try:
        s = serve(url)
        _fault_round_trip(s, on, off, "full", answers_fail=True)
    finally:
        off()
        eng.dispose()
        admin.dispose()


def _until_ok(call: Callable[[], requests.Response], ok: tuple[int, ...] = (200, 201), tries: int = 20
              ) -> tuple[requests.Response, int]:
    """Retry like the participant page does; every failure on the way must be a clear 503."""
    for i in range(tries):
        r = call()
        if r.status_code in ok:
            return r, i
        _unavailable(r, "database")
        time.sleep(0.1)
    raise AssertionError(f"no success after {tries} tries: {r.status_code} {r.text[:200]}")


@pytest.mark.postgres
def test_postgres_restart_mid_study(serve: Callable[..., Served], private_postgres: Any) -> None:
    url, admin = _private_db(private_postgres)
    try:
        s = serve(url)
        pid, token = s.join()
        before = s.answer_some(pid, token, 3)
        t = s.next_trial(pid, token)
        private_postgres.stop("fast")
        try:
            # down: every kind of request says so clearly
            _unavailable(s.call("GET", f"/api/v1/participants/{pid}/next", token), "cannot be reached")
            _unavailable(s.answer(t["trial_id"], token), "cannot be reached")
            _unavailable(s.call("POST", "/api/v1/participants", json={"consent": True}), "cannot be reached")
        finally:
            private_postgres.start()
        # back: the pools' dead connections are replaced without restarting the app
        r, failures = _until_ok(lambda: s.answer(t["trial_id"], token))
        assert failures <= 1, failures
        assert s.stored(pid) == set(before) | {t["trial_id"]}
        assert s.next_trial(pid, token)["trial_id"] != t["trial_id"]
        pid2, token2 = _until_ok(lambda: s.call("POST", "/api/v1/participants", json={"consent": True}))[0].json(
            ).values()
        assert len(s.answer_some(pid2, token2, 2)) == 2
    finally:
        admin.dispose()


def test_stimulus_directory_gone(serve: Callable[..., Served], stimuli_dir: Path, tmp_path: Path) -> None:
    """Clips deleted or their directory renamed while serving: 503 clip_unavailable (not cached),
    the study's API keeps working (it knows clips through the manifest only), and the clips are
    served again as soon as the files are back."""
    stim = tmp_path / "stimuli"
    shutil.copytree(stimuli_dir, stim)
    s = serve(f"sqlite:///{tmp_path / 'study.db'}", stim)
    pid, token = s.join()
    t = s.next_trial(pid, token)
    clip = t["clips"][0]["url"]
    assert s.call("GET", clip).status_code == 200
    moved = tmp_path / "moved"
    stim.rename(moved)
    try:
        r = s.call("GET", clip)
        assert r.status_code == 503 and r.json()["error"] == "clip_unavailable", r.text
        assert "cannot be read on the server" in r.json()["detail"] and "no-store" in r.headers["Cache-Control"]
        assert s.answer(t["trial_id"], token).status_code == 201  # answers are stored meanwhile
        assert s.next_trial(pid, token)["trial_id"] != t["trial_id"]
    finally:
        moved.rename(stim)
    r = s.call("GET", clip)
    assert r.status_code == 200 and "immutable" in r.headers["Cache-Control"]
    # one file deleted, then put back
    f = next((stim / "clips").glob("*.mp4"))
    data = f.read_bytes()
    f.unlink()
    try:
        codes = {s.call("GET", c["url"]).status_code for c in _all_clip_urls(s)}
        assert codes == {200, 503}
    finally:
        f.write_bytes(data)
    assert {s.call("GET", c["url"]).status_code for c in _all_clip_urls(s)} == {200}
    assert s.stored(pid) == {t["trial_id"]}


def _all_clip_urls(s: Served) -> list[dict[str, Any]]:
    return [c for (role, _cid), c in app_state(s.app).clips_json.items() if role == "A"]
