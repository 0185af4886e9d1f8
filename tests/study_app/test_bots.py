"""Simulated participants over HTTP against the production server: whole flow, accuracy honoured."""

from __future__ import annotations

from typing import Any

import pytest

from study_app.bots import simulate
from study_app.export import export_rows
from study_app.state import app_state


def test_bots_complete_and_answer_with_the_given_accuracy(served: Any, db_url: str) -> None:
    srv = served()
    acc = {"spc": 1.0, "tmp": 0.0, "catch": 1.0}
    res = simulate(srv.url, n=6, seed=7, accuracy=acc, concurrency=3)
    assert len(res) == 6 and all(r["completion_code"] == "DONE123" and r["oracle"] for r in res)
    rows = export_rows(db_url)
    assert len(rows) == sum(r["answers"] for r in res) == 6 * 16
    assert len({r["trial_id"] for r in rows}) == len(rows)  # nothing duplicated
    assert sum(r["correct"] for r in rows) == sum(r["correct"] for r in res)
    tests = [r for r in rows if r["kind"] in ("test", "practice")]
    assert all(r["correct"] == 1 for r in tests if r["true_dimension"] == "spc")
    assert all(r["correct"] == 0 for r in tests if r["true_dimension"] == "tmp")
    assert all(r["correct"] == 1 for r in rows if r["kind"] in ("catch", "attention"))
    assert {r["participant_status"] for r in rows} == {"completed"}
    assert all(len(r["latencies_ms"]) == r["answers"] == len(r["acked_at"]) for r in res)
    for r in res:  # acknowledgement times are wall-clock, in order, inside the participant's run
        assert r["acked_at"] == sorted(r["acked_at"])
        assert r["first_trial_at"] <= r["acked_at"][0] <= r["acked_at"][-1] <= r["done_at"]


def test_bots_without_the_oracle_still_finish(served: Any, db_url: str) -> None:
    srv = served(allow_bots=False, trials_per_participant=3)
    res = simulate(srv.url, n=2, seed=1)
    assert all(r["completion_code"] == "DONE123" and not r["oracle"] for r in res)


def test_a_refused_bot_reports_what_was_acknowledged_before(served: Any) -> None:
    """A run the server stops mid-way (here: marked returned) raises BotError carrying the answers
    acknowledged so far, which is what a load test needs to account for every stored row."""
    import threading

    from sqlalchemy import func, select, update

    from study_app.bots import BotError, run_one
    from study_app.models import Participant, Response

    srv = served()
    db = app_state(srv.app).db
    got: list[BaseException] = []

    def bot() -> None:
        try:
            run_one(srv.url, 0, 3, {}, think_s=0.05)
        except BaseException as e:  # noqa: BLE001 - recorded for the assertions
            got.append(e)

    th = threading.Thread(target=bot)
    th.start()
    while True:  # let it answer a few trials, then stop its run
        with db.reading() as s:
            if (s.scalar(select(func.count()).select_from(Response)) or 0) >= 3:
                break
        threading.Event().wait(0.02)
    with db.writing() as s:
        s.execute(update(Participant).values(status="returned"))
    th.join(30)
    assert len(got) == 1 and isinstance(got[0], BotError) and "409" in str(got[0])
    result = got[0].result
    assert result is not None and result["completion_code"] is None
    with db.reading() as s:
        stored = s.scalar(select(func.count()).select_from(Response))
    assert result["answers"] == stored == len(result["acked_at"]) >= 3


def test_bad_arguments() -> None:
    with pytest.raises(ValueError, match="accuracy"):
        simulate("http://127.0.0.1:9", 1, accuracy={"speed": 0.5})
    with pytest.raises(ValueError, match="accuracy"):
        simulate("http://127.0.0.1:9", 1, accuracy={"spc": 1.5})


@pytest.mark.slow
@pytest.mark.parametrize("server, workers", [("gunicorn", 2), ("waitress", 1)])
def test_gesturelab_serve(stimuli_dir: Any, db_url: str, tmp_path: Any, server: str, workers: int) -> None:
    """The real command (gunicorn: two forked processes on one port), bots through it: nothing
    lost, and SIGTERM stops the server and its workers cleanly."""
    import os
    import signal
    import socket
    import subprocess
    import sys

    import requests

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    home = tmp_path / "home"
    env = dict(os.environ, GESTURELAB_ALLOW_BOTS="1", HOME=str(home))
    env.pop("XDG_RUNTIME_DIR", None)
    proc = subprocess.Popen([sys.executable, "-m", "gesturelab.cli", "serve", "--stimuli", str(stimuli_dir),
                             "--db", db_url, "--port", str(port), "--threads", "3", "--workers", str(workers),
                             "--server", server],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, cwd=tmp_path)
    try:
        wait_until_serving(f"http://127.0.0.1:{port}", proc)
        res = simulate(f"http://127.0.0.1:{port}", n=8, seed=2, concurrency=8)
        assert all(r["completion_code"] == "GESTURELAB" for r in res)
        rows = export_rows(db_url)
        assert len(rows) == len({r["trial_id"] for r in rows}) == sum(r["answers"] for r in res)
        assert f"serving with {server}: {workers} process(es) x 3 thread(s)" in _read_some(proc)
    finally:
        proc.send_signal(signal.SIGTERM)
        out = proc.communicate(timeout=20)[0].decode()
    assert proc.returncode == 0, out
    assert not (home / ".gunicorn").exists()  # no per-user control socket another server could take
    with pytest.raises(requests.ConnectionError):  # nothing listens any more: the workers are gone too
        requests.get(f"http://127.0.0.1:{port}/healthz", timeout=2)


def test_waitress_refuses_several_processes(stimuli_dir: Any, tmp_path: Any) -> None:
    from click.testing import CliRunner

    from study_app.cli import serve

    res = CliRunner().invoke(serve, ["--stimuli", str(stimuli_dir), "--db", f"sqlite:///{tmp_path / 'x.db'}",
                                     "--server", "waitress", "--workers", "2"])
    assert res.exit_code == 2 and "use --server gunicorn" in res.output
    from flask import Flask

    from study_app.serve import run

    with pytest.raises(ValueError, match="unknown server 'uwsgi'"):
        run(Flask(__name__), server="uwsgi")


def wait_until_serving(url: str, proc: Any, timeout_s: float = 90.0) -> None:
    """Poll ``url``/healthz until the server ``proc`` answers 200; fail naming why if it exits or
    has not answered within ``timeout_s`` (a server starting on a loaded machine, migrations on
    PostgreSQL included, can take well over the ten seconds a fixed poll count allowed)."""
    import time

    import requests

    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            out = proc.stdout.read().decode(errors="replace") if proc.stdout else ""
            raise AssertionError(f"the server exited with {proc.returncode} before serving: {out[-2000:]}")
        try:
            if requests.get(f"{url}/healthz", timeout=2).status_code == 200:
                return
        except requests.ConnectionError:
            pass
        time.sleep(0.1)
    raise AssertionError(f"the server did not answer {url}/healthz within {timeout_s:.0f} s")


def _read_some(proc: Any) -> str:
    """What the server printed so far (its stdout is a pipe; read without blocking)."""
    import os

    os.set_blocking(proc.stdout.fileno(), False)
    data = proc.stdout.read() or b""
    os.set_blocking(proc.stdout.fileno(), True)
    return data.decode()


def _start_serve(stimuli_dir: Any, db_url: str, cwd: Any) -> tuple[Any, str]:
    import os
    import socket
    import subprocess
    import sys


    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    proc = subprocess.Popen([sys.executable, "-m", "gesturelab.cli", "serve", "--stimuli", str(stimuli_dir),
                             "--db", db_url, "--port", str(port), "--threads", "4"],
                            env=dict(os.environ), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=cwd,
                            start_new_session=True)  # its own process group: the kill reaches every worker
    url = f"http://127.0.0.1:{port}"
    try:
        wait_until_serving(url, proc)
    except AssertionError:
        import signal

        os.killpg(proc.pid, signal.SIGKILL)
        raise
    return proc, url


@pytest.mark.slow
def test_no_acknowledged_answer_lost_when_the_server_is_killed(stimuli_dir: Any, db_url: str, tmp_path: Any) -> None:
    """kill -9 the production server mid-run: every answer it acknowledged is there after a restart,
    and the participant resumes at the first unanswered trial."""
    import threading

    import requests

    proc, url = _start_serve(stimuli_dir, db_url, tmp_path)
    acked: dict[str, list[str]] = {}
    tokens: dict[str, dict[str, str]] = {}
    stop = threading.Event()

    def participant(k: int) -> None:
        s = requests.Session()
        d = s.post(f"{url}/api/v1/participants", json={"consent": True}, timeout=10).json()
        h = {"Authorization": f"Bearer {d['token']}"}
        tokens[d["participant_id"]] = h
        mine = acked.setdefault(d["participant_id"], [])
        try:
            while not stop.is_set():
                t = s.get(f"{url}/api/v1/participants/{d['participant_id']}/next", headers=h, timeout=10).json()
                if t["done"]:
                    return
                r = s.post(f"{url}/api/v1/trials/{t['trial']['trial_id']}/response", headers=h, timeout=10,
                           json={"dimension": None, "direction": None, "rt_ms": 1000})
                if r.status_code == 201:
                    mine.append(t["trial"]["trial_id"])
        except requests.RequestException:
            return  # the server died under us

    ths = [threading.Thread(target=participant, args=(k,)) for k in range(4)]
    for th in ths:
        th.start()
    import time

    time.sleep(0.6)
    import os
    import signal

    os.killpg(proc.pid, signal.SIGKILL)  # the arbiter and all its workers, no clean shutdown
    proc.wait()
    stop.set()
    for th in ths:
        th.join()
    assert sum(len(v) for v in acked.values()) > 0
    proc2, url2 = _start_serve(stimuli_dir, db_url, tmp_path)
    try:
        rows = export_rows(db_url)
        stored = {r["trial_id"] for r in rows}
        for pid, ids in acked.items():
            assert set(ids) <= stored, pid
            mine = [r for r in rows if r["participant_id"] == pid]
            assert len(mine) >= len(ids)  # (+1 at most: stored, but the reply was lost in the kill)
            nxt = requests.get(f"{url2}/api/v1/participants/{pid}/next", headers=tokens[pid], timeout=10).json()
            if not nxt["done"]:
                assert nxt["trial"]["index"] == len(mine)
                assert nxt["trial"]["trial_id"] not in stored
    finally:
        os.killpg(proc2.pid, signal.SIGKILL)
        proc2.wait()
