"""Production serving with waitress (a pure-Python multi-threaded WSGI server that runs anywhere).

`make_server` is the building block for tests and the benchmark (start in a thread, close later);
`run` blocks, as `gesturelab serve` wants.
"""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import threading
from typing import Any

from flask import Flask


def make_server(app: Flask, host: str = "127.0.0.1", port: int = 5000, threads: int = 8, **kw: Any):  # type: ignore[no-untyped-def]
    """A waitress server bound to host:port (not yet serving: call .run() or use `start_in_thread`)."""
    from waitress.server import create_server

    opts: dict[str, Any] = {"connection_limit": 1000, "channel_timeout": 60, "backlog": 1024,
                            "ident": "gesturelab"}
    if "sockets" not in kw:
        opts.update(host=host, port=port)
    opts.update(kw)
    return create_server(app, threads=threads, **opts)


def start_in_thread(app: Flask, host: str = "127.0.0.1", port: int = 5000, threads: int = 8, **kw: Any):  # type: ignore[no-untyped-def]
    """Serve in a daemon thread; returns the server (call .close() to stop)."""
    server = make_server(app, host, port, threads, **kw)
    server.stopping = False  # type: ignore[attr-defined]

    def _run() -> None:
        try:
            server.run()
        except (OSError, ValueError):  # the loop notices the closed sockets late: expected on stop
            if not server.stopping:  # type: ignore[attr-defined]
                raise

    th = threading.Thread(target=_run, name=f"waitress:{port}", daemon=True)
    th.start()
    server.thread = th  # type: ignore[attr-defined]
    return server


def stop(server: Any) -> None:
    """Stop a server started by `start_in_thread` and wait for its thread."""
    server.stopping = True
    server.task_dispatcher.shutdown()
    server.close()
    th = getattr(server, "thread", None)
    if th is not None:
        th.join(timeout=5)


def run(app: Flask, host: str = "127.0.0.1", port: int = 5000, threads: int = 8, workers: int = 1) -> None:
    """Serve `app` with waitress until interrupted.

    workers > 1 forks that many waitress processes sharing one listening socket (POSIX only):
    one Python process uses one core, whatever its thread count. Each worker opens its own
    database connections; SQLite writers are serialised across them by a lock file. The login
    rate limit then counts per worker.
    """
    if workers <= 1:
        make_server(app, host, port, threads).run()
        return
    sock = socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    sock.bind((host, port))
    sock.listen(1024)
    sock.setblocking(False)
    children: list[int] = []
    for _ in range(workers):
        pid = os.fork()
        if pid == 0:  # worker
            signal.signal(signal.SIGTERM, signal.SIG_DFL)
            signal.signal(signal.SIGINT, signal.SIG_DFL)
            app.extensions["gesturelab"].db.engine.dispose(close=False)  # no connection crosses a fork
            try:
                make_server(app, threads=threads, sockets=[sock]).run()
            finally:
                os._exit(0)
        children.append(pid)

    def _stop(signum: int, _frame: object) -> None:
        for c in children:
            with contextlib.suppress(ProcessLookupError):
                os.kill(c, signal.SIGTERM)

    signal.signal(signal.SIGTERM, _stop)
    signal.signal(signal.SIGINT, _stop)
    for c in children:
        with contextlib.suppress(ChildProcessError):
            os.waitpid(c, 0)
