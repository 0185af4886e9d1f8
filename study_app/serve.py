"""Production serving: gunicorn (gthread workers) on POSIX; waitress in-process and without fork.

`gesturelab serve` runs `run`, which blocks. Its default is gunicorn with several worker processes
of a few threads each: one Python process uses one core whatever its thread count, and threads of
one process queue for its GIL. With 200 participants at once on 2 cores (SQLite), bench/app.py
measured one waitress process with 8 threads under 100 answers/s (its main loop rescans every open
connection on each wake and competes for the GIL), and 8 processes x 4 threads over 500 answers/s,
with gunicorn and with waitress processes forked by hand alike (docs/study-app.md has the figures).
So gunicorn is there for what it adds over a hand-written fork loop: supervision (a worker that
dies is replaced), graceful shutdown, timeouts. Several threads per process stay because a phone
downloading a clip slowly holds its thread for the whole download. waitress stays for what
gunicorn cannot do: serving from a thread of the current process (`make_server`,
`start_in_thread`: the tests, `gesturelab demo`) and platforms without fork (one process).
"""

from __future__ import annotations

import os
import signal
import sys
import threading
from typing import TYPE_CHECKING, Any

from flask import Flask

if TYPE_CHECKING:
    from waitress.server import BaseWSGIServer, MultiSocketServer


def make_server(app: Flask, host: str = "127.0.0.1", port: int = 5000, threads: int = 8,
                **kw: Any) -> MultiSocketServer | BaseWSGIServer:
    """A waitress server bound to host:port (not yet serving: call .run() or use `start_in_thread`)."""
    from waitress.server import create_server

    opts: dict[str, Any] = {"connection_limit": 1000, "channel_timeout": 60, "backlog": 1024,
                            "ident": "gesturelab"}
    if "sockets" not in kw:
        opts.update(host=host, port=port)
    opts.update(kw)
    return create_server(app, threads=threads, **opts)


def start_in_thread(app: Flask, host: str = "127.0.0.1", port: int = 5000, threads: int = 8,
                    **kw: Any) -> Any:
    """Serve in a daemon thread; returns the server (call .close() to stop)."""
    # Any: the waitress server with two attributes of ours, stopping and thread, that `stop` uses
    server: Any = make_server(app, host, port, threads, **kw)
    server.stopping = False

    def _run() -> None:
        try:
            server.run()
        except (OSError, ValueError):  # the loop notices the closed sockets late: expected on stop
            if not server.stopping:
                raise

    th = threading.Thread(target=_run, name=f"waitress:{port}", daemon=True)
    th.start()
    server.thread = th
    return server


def stop(server: Any) -> None:
    """Stop a server started by `start_in_thread` and wait for its thread."""
    server.stopping = True
    server.task_dispatcher.shutdown()
    server.close()
    # and the channels left (idle keep-alive connections): while any is in the map the loop
    # keeps polling, and the join below would wait out its whole timeout
    for channel in list(server._map.values()):
        channel.close()
    th = getattr(server, "thread", None)
    if th is not None:
        th.join(timeout=5)


SERVERS = ("gunicorn", "waitress")


def default_server() -> str:
    """gunicorn where it can run (it forks: POSIX), else waitress."""
    return "gunicorn" if hasattr(os, "fork") else "waitress"


def default_workers() -> int:
    """Four processes per core, at most 8: on 2 cores bench/app.py measured 8 processes ahead of
    4, 3 and 2 (fewer threads per process wait less for the GIL; see docs/study-app.md)."""
    return max(1, min(8, 4 * (os.cpu_count() or 1)))


def run(app: Flask, host: str = "127.0.0.1", port: int = 5000, threads: int = 4, workers: int = 1,
        server: str | None = None, log_level: str = "info") -> None:
    """Serve `app` until interrupted, with `workers` processes of `threads` threads each.

    With gunicorn the processes are forked from this one after the app was built (a worker that
    dies is replaced), share one listening socket, and each opens its own database connections;
    SQLite writers are serialised across them by a lock file. The login rate limit and admin
    sessions live in the database, so they hold across processes. waitress serves from this one
    process only.
    """
    server = server or default_server()
    if server not in SERVERS:
        raise ValueError(f"unknown server {server!r}; expected one of {', '.join(SERVERS)}")
    if server == "gunicorn":
        _run_gunicorn(app, host, port, threads, workers, log_level)
        return
    _run_waitress(app, host, port, threads, workers)


def _after_fork(app: Flask) -> None:
    """In a freshly forked worker: no database connection may cross the fork."""
    from .state import app_state

    app_state(app).db.forget_connections()


def _run_gunicorn(app: Flask, host: str, port: int, threads: int, workers: int, log_level: str) -> None:
    from gunicorn.app.base import BaseApplication

    options = {
        "bind": f"[{host}]:{port}" if ":" in host else f"{host}:{port}",
        "workers": workers, "threads": threads, "worker_class": "gthread",
        "keepalive": 5,              # a participant's next request comes within seconds
        "backlog": 2048, "worker_connections": 1000,
        "timeout": 60, "graceful_timeout": 10,
        "loglevel": log_level, "accesslog": None,  # no access log: URLs carry participant ids
        "post_fork": lambda _arbiter, _worker: _after_fork(app),
        "proc_name": "gesturelab",
    }

    class _Gunicorn(BaseApplication):
        def load_config(self) -> None:
            for key, value in options.items():
                self.cfg.set(key, value)
            if "control_socket_disable" in self.cfg.settings:
                # gunicorn >= 25.1 opens a control socket at one path per user ($HOME/.gunicorn/
                # gunicorn.ctl): two studies served on one machine would take each other's. We
                # document no use of it, so it stays closed.
                self.cfg.set("control_socket_disable", True)

        # types-gunicorn types a WSGI app's start_response more narrowly than Flask (PEP 3333)
        def load(self) -> Flask:  # type: ignore[override]
            return app

    _Gunicorn().run()


def _run_waitress(app: Flask, host: str, port: int, threads: int, workers: int) -> None:
    if workers > 1:
        raise ValueError("waitress serves from one process; for several processes use gunicorn "
                         "(--server gunicorn), which also restarts a worker that dies")
    server = make_server(app, host, port, threads)
    if threading.current_thread() is threading.main_thread():
        # SIGTERM (systemd, docker stop) ends the loop as Ctrl-C does: waitress then finishes
        # its queued tasks and the process exits 0
        signal.signal(signal.SIGTERM, lambda _sig, _frame: sys.exit(0))
    server.run()
