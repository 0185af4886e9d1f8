"""The hot path's prepared SQL (study_app/hotsql.py, the statements of study_app/repository.py) and the group-commit writer, on both databases:
what it writes reads back through the ORM exactly, reservations are extended only when due, the
first free design row is the smallest one nobody holds, and one failing job of a batch rolls back
alone."""

from __future__ import annotations

import threading
from datetime import datetime, timedelta
from typing import Any

import pytest
from sqlalchemy import bindparam, create_engine, select, update

from study_app import hotsql, repository
from study_app.models import Participant, Response, Study, utcnow
from study_app.state import app_state


@pytest.mark.parametrize("url", ["sqlite://", "postgresql+psycopg2://u@localhost/db"])
def test_every_hot_statement_compiles_with_named_binds_only(url: str) -> None:
    dialect = create_engine(url).dialect
    st = repository.Statements(dialect)
    for name, prep in vars(st).items():
        assert prep.names, name  # every statement takes values, none is built with literals
        assert all(not n.startswith("%(") for n in prep.names), name
    # joins lock the study row where there are row locks; SQLite's BEGIN IMMEDIATE does it there
    assert ("FOR UPDATE" in st.lock_study.sql) == url.startswith("postgresql")
    # psycopg2's executemany is a round trip a row: a join's trial list goes as one batch there
    assert st.insert_trial.batch_rows == url.startswith("postgresql")
    # SQLite stores DateTime as text: the bind processor formats it, the same as the ORM does
    if url.startswith("sqlite"):
        when = datetime(2026, 12, 12, 21, 45, 3, 120)
        p = st.touch.params({"pid": "x", "v_last_seen_at": when, "v_reserved_until": when})
        assert p == ("2026-12-12 21:45:03.000120", "2026-12-12 21:45:03.000120", "x")


def test_prepare_refuses_literals_and_expanding_binds() -> None:
    dialect = create_engine("sqlite://").dialect
    table = Participant.__table__
    with pytest.raises(ValueError, match="fixed value"):
        hotsql.prepare(select(table.c.id).where(table.c.slot == 3), dialect)
    with pytest.raises(ValueError, match="expanding"):
        hotsql.prepare(select(table.c.id).where(table.c.id.in_(bindparam("ids", expanding=True))), dialect)


def test_an_answer_written_by_the_hot_path_reads_back_through_the_orm(app: Any, client: Any, helpers: Any) -> None:
    pid, h = helpers.new_participant(client)
    t = client.get(f"/api/v1/participants/{pid}/next", headers=h).get_json()["trial"]
    before = utcnow()
    body = {"dimension": "spc", "direction": -1, "rt_ms": 1234, "replays_a": 1, "replays_b": 0,
            "watch_coverage": 0.975, "blur_count": 2, "screen_width": 1280, "screen_height": 800}
    assert client.post(f"/api/v1/trials/{t['trial_id']}/response", json=body, headers=h).status_code == 201
    with app_state(app).db.reading() as s:
        r = s.get(Response, t["trial_id"])
        assert r is not None and r.participant_id == pid
        assert {k: getattr(r, k) for k in body} == body
        assert r.video_failed is False
        assert isinstance(r.answered_at, datetime)
        assert before - timedelta(seconds=1) <= r.answered_at <= utcnow() + timedelta(seconds=1)
        p = s.get(Participant, pid)
        assert p.status == "active" and p.held_slot == p.slot == 0


def _set_reservation(app: Any, pid: str, until: datetime, seen: datetime) -> None:
    with app_state(app).db.writing() as s:
        s.execute(update(Participant).where(Participant.id == pid).values(reserved_until=until, last_seen_at=seen))


def _reservation(app: Any, pid: str) -> tuple[datetime, datetime]:
    with app_state(app).db.reading() as s:
        p = s.get(Participant, pid)
        return p.reserved_until, p.last_seen_at


def test_reservation_is_extended_only_when_due(app: Any, client: Any, helpers: Any) -> None:
    st = app_state(app)
    pid, h = helpers.new_participant(client)
    old_seen = utcnow() - timedelta(minutes=5)
    fresh = utcnow() + st.timeout  # just extended: a read must stay a read
    _set_reservation(app, pid, fresh, old_seen)
    assert client.get(f"/api/v1/participants/{pid}/next", headers=h).status_code == 200
    assert _reservation(app, pid) == (fresh, old_seen)
    due = utcnow() + st.timeout - timedelta(minutes=2)  # older than the refresh step (<= 60 s)
    _set_reservation(app, pid, due, old_seen)
    t0 = utcnow()
    t = client.get(f"/api/v1/participants/{pid}/next", headers=h).get_json()["trial"]
    until, seen = _reservation(app, pid)
    assert seen >= t0 - timedelta(seconds=1) and until >= t0 + st.timeout - timedelta(seconds=1)
    # and an answer on a due reservation extends it in the same transaction
    _set_reservation(app, pid, due, old_seen)
    client.post(f"/api/v1/trials/{t['trial_id']}/response", headers=h,
                json={"dimension": None, "direction": None, "rt_ms": 900})
    assert _reservation(app, pid)[1] >= t0 - timedelta(seconds=1)


@pytest.mark.parametrize("held, free", [((), 0), ((0,), 1), ((0, 1, 3), 2), ((1, 2), 0), ((0, 1, 2), 3),
                                        ((0, 2, 4, 5), 1)])
def test_first_free_slot_is_the_smallest_row_nobody_holds(app: Any, held: tuple[int, ...], free: int) -> None:
    st = app_state(app)
    now = utcnow()
    with st.db.writing() as s:
        for i, slot in enumerate(held):
            s.add(Participant(id=f"p{i}", study_id=st.study_id, token_hash=f"h{i}", seed=0, slot=slot,
                              held_slot=slot, status="active", n_options=12, reserved_until=now))
        # a participant who does not hold its row does not block it
        s.add(Participant(id="gone", study_id=st.study_id, token_hash="hg", seed=0, slot=free,
                          held_slot=None, status="abandoned", n_options=12, reserved_until=now))
        other = Study(name="another study")
        s.add(other)
        s.flush()  # rows of another study do not count either
        s.add(Participant(id="elsewhere", study_id=other.id, token_hash="he", seed=0, slot=free,
                          held_slot=free, status="active", n_options=12, reserved_until=now))
    with st.db.read_cursor() as cur:
        rows = st.repo.occupancy(cur)
    assert (rows.first_free, rows.held) == (free, len(held))


def test_a_failing_job_in_a_batch_rolls_back_alone(app: Any) -> None:
    """Jobs queued while the write lock is held are committed together; the one that fails (a
    duplicate key after its first insert) leaves nothing behind, the others are all stored."""
    db = app_state(app).db
    cols = Study.__table__.c
    sql = hotsql.prepare(Study.__table__.insert().values(
        name=bindparam("name", type_=cols.name.type), paused=bindparam("paused", type_=cols.paused.type),
        created_at=bindparam("at", type_=cols.created_at.type)), db.engine.dialect)

    def job(names: list[str]) -> Any:
        def fn(cur: Any) -> str:
            for n in names:
                sql.run(cur, {"name": n, "paused": False, "at": utcnow()})
            return names[0]
        return fn

    jobs = {f"ok{i}": job([f"ok{i}"]) for i in range(8)}
    jobs["bad"] = job(["partial", "ok0-dup", "ok0-dup"])  # its second row violates the unique name
    results: dict[str, Any] = {}

    def submit(key: str) -> None:
        try:
            results[key] = db.run_write(jobs[key])
        except BaseException as e:  # noqa: BLE001 - recorded for the assertions
            results[key] = e

    if db._batcher is not None:
        batcher = db._batcher
        taken, sizes = threading.Event(), []
        take = batcher._take

        def take_and_tell() -> Any:
            batch = take()
            sizes.append(len(batch) if batch else 0)
            taken.set()
            return batch

        batcher._take = take_and_tell  # type: ignore[method-assign]
        with db._lock:
            # A first job alone takes the writer to the lock; the others queue up behind it and,
            # once the lock is free, make one batch together.
            first = threading.Thread(target=db.run_write, args=(lambda cur: None,))
            first.start()
            taken.wait(10)
            ths = [threading.Thread(target=submit, args=(k,)) for k in jobs]
            for th in ths:
                th.start()
            while batcher.q.qsize() < len(jobs):
                threading.Event().wait(0.01)
        first.join()
        for th in ths:
            th.join()
        assert sizes[:2] == [1, len(jobs)]  # the failing job shared its batch with all the others
    else:
        ths = [threading.Thread(target=submit, args=(k,)) for k in jobs]
        for th in ths:
            th.start()
    for th in ths:
        th.join()
    assert isinstance(results["bad"], db.integrity_errors)
    assert all(results[f"ok{i}"] == f"ok{i}" for i in range(8))
    with db.reading() as s:
        names = set(s.scalars(select(Study.name)))
    assert {f"ok{i}" for i in range(8)} <= names
    assert "partial" not in names and "ok0-dup" not in names


@pytest.mark.postgres
def test_postgres_hot_reads_open_no_transaction(postgres_url: str) -> None:
    """The hot-path reads run in autocommit: no BEGIN before, no ROLLBACK after, and nothing
    left open on the connection; the ORM's sessions still get transactions."""
    import psycopg2.extensions as ext

    from study_app.db import Database

    db = Database(postgres_url)
    try:
        with db.read_cursor() as cur:
            cur.execute("SELECT count(*) FROM participants")
            assert cur.connection.get_transaction_status() == ext.TRANSACTION_STATUS_IDLE
        with db.reading() as s:
            s.scalar(select(Study.id).limit(1))
            assert s.connection().connection.dbapi_connection.get_transaction_status() == ext.TRANSACTION_STATUS_INTRANS
    finally:
        db.dispose()


def _kill_other_backends(url: str) -> None:
    eng = create_engine(url, isolation_level="AUTOCOMMIT")
    with eng.connect() as c:
        c.exec_driver_sql("SELECT pg_terminate_backend(pid) FROM pg_stat_activity "
                          "WHERE datname = current_database() AND pid <> pg_backend_pid()")
    eng.dispose()


@pytest.mark.postgres
def test_postgres_idle_connection_is_tested_and_replaced(postgres_url: str, monkeypatch: Any) -> None:
    """A pooled connection that sat idle past PING_AFTER_IDLE_S is pinged at checkout; a dead one
    (here: its server process killed) is replaced without the request noticing."""
    from study_app import db as db_module

    monkeypatch.setattr(db_module, "PING_AFTER_IDLE_S", 0.0)
    db = db_module.Database(postgres_url)
    try:
        for engine_use in (db.read_cursor, db.reading):
            with engine_use() as first:
                assert first is not None
            _kill_other_backends(postgres_url)
            with db.read_cursor() as cur:
                cur.execute("SELECT count(*) FROM participants")
                assert cur.fetchone()[0] == 0
            with db.reading() as s:
                assert s.scalar(select(Study.id).limit(1)) is None
    finally:
        db.dispose()


@pytest.mark.postgres
def test_postgres_busy_connection_is_not_pinged(postgres_url: str, monkeypatch: Any) -> None:
    """Connections used moments ago go straight to work (no round trip for a ping): if one died
    meanwhile, that one request fails (the page retries) and the pool drops it."""
    import psycopg2

    from study_app import db as db_module

    monkeypatch.setattr(db_module, "PING_AFTER_IDLE_S", 3600.0)
    db = db_module.Database(postgres_url)
    try:
        with db.read_cursor() as cur:
            cur.execute("SELECT 1")
        _kill_other_backends(postgres_url)
        with pytest.raises(psycopg2.OperationalError), db.read_cursor() as cur:
            cur.execute("SELECT 1")
        with db.read_cursor() as cur:
            cur.execute("SELECT 2")
            assert cur.fetchone()[0] == 2
    finally:
        db.dispose()
