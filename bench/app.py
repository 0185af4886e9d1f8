"""Benchmark of the study app under simulated participants (not a test; prints figures).

Starts the production server (as `gesturelab serve`, in a separate process, SQLite by default) on loopback,
then for each concurrency level (default 50 and 200 participants at once):
  - the same server's throughput and latency on a trivial endpoint (/healthz), as the baseline;
  - that many participants at once doing the whole API flow (create, next, answer until done, then
    the next participant takes the place), first with no think time (the capacity), then paced
    to offer --offered answers/s: answers per second and p50/p95/p99 latency of the answer POST
    over the steady window after a warm-up (and of GET next);
  - a count of the stored rows against the answers the clients saw acknowledged: zero lost, zero
    duplicated.
Targets (issue 4): >= 300 answers/s and p95 < 100 ms at 200 concurrent participants on SQLite.

    .venv/bin/python bench/app.py [--levels 50,200] [--server gunicorn] [--workers N] [--threads 4] [--db URL]
                                  [--seconds 15] [--warmup 3] [--offered 360] [--profile server.prof]
"""

from __future__ import annotations

import argparse
import hashlib
import http.client
import json
import multiprocessing
import os
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import requests

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from common.vocabulary import DIMENSIONS as DIMS  # noqa: E402  (after the sys.path line)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def make_stimuli(root: Path, bases: int = 2) -> Path:
    """A manifest with 12 test pairs per base (6 dimensions x 2 directions), 2 catch, 2 practice;
    one tiny real clip file shared by content (the bench never downloads clips)."""
    import imageio_ffmpeg
    import numpy as np

    (root / "clips").mkdir(parents=True, exist_ok=True)
    clips, pairs = [], []
    for b in range(bases):
        ids = []
        for k in range(13):
            cid = f"b{b}_c{k}"
            f = root / "clips" / f"{cid}.mp4"
            gen = imageio_ffmpeg.write_frames(str(f), (64, 48), fps=25, codec="libx264", pix_fmt_out="yuv420p",
                                              output_params=["-movflags", "+faststart"], ffmpeg_log_level="error")
            gen.send(None)
            for _ in range(5):
                gen.send((np.full((48, 64, 3), (17 * k + 90 * b) % 256, np.uint8)).tobytes())
            gen.close()
            clips.append({"id": cid, "file": f"clips/{cid}.mp4", "sha256": hashlib.sha256(f.read_bytes()).hexdigest(),
                          "duration_s": 0.2, "fps": 25, "width": 64, "height": 48, "base": f"b{b}",
                          "expressivity": {}, "features": {}})
            ids.append(cid)
        for i, d in enumerate(DIMS):
            for j, direction in enumerate((1, -1)):
                pairs.append({"id": f"b{b}-{d}-{direction}", "base": f"b{b}", "kind": "test", "dimension": d,
                              "direction": direction, "magnitude": 1.0, "clip_a": ids[0], "clip_b": ids[1 + 2 * i + j]})
        pairs.append({"id": f"b{b}-catch", "base": f"b{b}", "kind": "catch", "dimension": None, "direction": 0,
                      "magnitude": 0.0, "clip_a": ids[0], "clip_b": ids[0]})
        pairs.append({"id": f"b{b}-practice", "base": f"b{b}", "kind": "practice", "dimension": "spc",
                      "direction": 1, "magnitude": 1.0, "clip_a": ids[0], "clip_b": ids[3]})
    (root / "manifest.json").write_text(json.dumps({"design": "bench", "clips": clips, "pairs": pairs}))
    return root


def serve(cfg: str, stim: str, db: str, host: str, port: int, threads: int, workers: int, server: str,
          profile: str | None = None) -> None:
    """The server process, as `gesturelab serve` runs it. With `profile`, every thread of a
    single waitress process runs under cProfile and the merged statistics are written to that file
    when the process is terminated."""
    import logging
    import signal

    from study_app import create_app
    from study_app.serve import run

    logging.getLogger("waitress.queue").setLevel(logging.ERROR)
    app = create_app(cfg, stimuli_dir=stim, db_url=db)
    if not profile:
        run(app, host, port, threads, workers, server=server, log_level="warning")
        return
    import cProfile
    import pstats

    profs: list[cProfile.Profile] = []
    plock = threading.Lock()
    orig = threading.Thread.run

    def profiled_run(self: threading.Thread) -> None:
        pr = cProfile.Profile()
        with plock:
            profs.append(pr)
        pr.enable()
        try:
            orig(self)
        finally:
            pr.disable()

    threading.Thread.run = profiled_run  # type: ignore[method-assign]

    def dump(*_a: object) -> None:
        with plock:
            st = pstats.Stats(*profs)
        st.dump_stats(profile)
        os._exit(0)

    signal.signal(signal.SIGTERM, dump)
    main = cProfile.Profile()
    profs.append(main)
    main.enable()
    run(app, host, port, threads, 1, server="waitress")


def pct(xs: list[float], q: float) -> float:
    if not xs:
        return float("nan")
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(round(q / 100 * (len(xs) - 1))))]


class FastSession:
    """A keep-alive HTTP/1.1 client on http.client with requests.Session's get/post shape.

    requests costs several times more client CPU per call; on a 2-core machine that shares the
    CPU with the server it would measure the client, not the app.
    """

    class _Resp:
        def __init__(self, status: int, body: bytes, method: str, url: str) -> None:
            self.status_code, self._body, self.url = status, body, url
            self.request = type("R", (), {"method": method})()

        def json(self) -> object:
            return json.loads(self._body)

        @property
        def text(self) -> str:
            return self._body.decode("utf-8", "replace")

    def __init__(self, host: str, port: int) -> None:
        self.host, self.port = host, port
        self.conn = http.client.HTTPConnection(host, port, timeout=60)

    def _do(self, method: str, url: str, body: bytes | None, headers: dict[str, str]) -> _Resp:
        path = url.split(f"{self.port}", 1)[1]
        for attempt in range(2):
            try:
                self.conn.request(method, path, body=body, headers=headers)
                r = self.conn.getresponse()
                return self._Resp(r.status, r.read(), method, url)
            except (http.client.HTTPException, ConnectionError):
                self.conn.close()
                self.conn = http.client.HTTPConnection(self.host, self.port, timeout=60)
                if attempt:
                    raise
        raise AssertionError("unreachable")

    def get(self, url: str, headers: dict[str, str] | None = None, timeout: float = 60) -> _Resp:
        return self._do("GET", url, None, headers or {})

    def post(self, url: str, json: object = None, headers: dict[str, str] | None = None,  # noqa: A002
             timeout: float = 60) -> _Resp:
        h = dict(headers or {}, **{"Content-Type": "application/json"})
        return self._do("POST", url, _json_dumps(json).encode(), h)


def _json_dumps(o: object) -> str:
    return json.dumps(o)


def _health_worker(args: tuple[str, int, int, float]) -> list[float]:
    host, port, threads, seconds = args
    stop = time.perf_counter() + seconds
    out: list[float] = []
    lock = threading.Lock()

    def loop() -> None:
        s = FastSession(host, port)
        mine = []
        while time.perf_counter() < stop:
            t = time.perf_counter()
            r = s.get(f"http://{host}:{port}/healthz")
            mine.append((time.perf_counter() - t) * 1000)
            assert r.status_code == 200
        with lock:
            out.extend(mine)

    ths = [threading.Thread(target=loop) for _ in range(threads)]
    for th in ths:
        th.start()
    for th in ths:
        th.join()
    return out


def _participant_worker(args: tuple[str, int, list[int], int, float, float]) -> tuple[list[dict], list[str]]:
    """Each slot is one participant at a time, back to back until `stop_at` (wall clock), so the
    number of participants at once stays constant; the last run of each slot walks away. A
    participant the server refuses (an unexpected status) is counted as an error and replaced."""
    from study_app.bots import BotError, run_one

    host, port, slots, seed, think, stop_at = args
    res: list[dict] = []
    errors: list[str] = []
    lock = threading.Lock()

    def slot(k: int) -> None:
        session = FastSession(host, port)
        n = 0
        while time.time() < stop_at:
            try:
                r = run_one(f"http://{host}:{port}", k * 100_000 + n, seed, {}, session=session,
                            think_s=think, stop_at=stop_at)
            except BotError as e:
                with lock:
                    errors.append(str(e))
                    if e.result is not None:  # its answers acknowledged before the error still count
                        res.append(e.result)
                time.sleep(0.2)
                continue
            finally:
                n += 1
            with lock:
                res.append(r)

    ths = [threading.Thread(target=slot, args=(k,)) for k in slots]
    for th in ths:
        th.start()
    for th in ths:
        th.join()
    return res, errors


def run_level(pool: object, host: str, port: int, c: int, procs: int, seed: int, think: float, seconds: float,
              warmup: float) -> dict[str, object]:
    """`c` participants at once for `seconds`; figures over the steady window after `warmup`."""
    chunks = [list(range(k, c, procs)) for k in range(procs)]
    t0 = time.time()
    stop_at = t0 + warmup + seconds
    parts = pool.map(_participant_worker, [(host, port, ch, seed, think, stop_at) for ch in chunks])  # type: ignore[attr-defined]
    res = [r for p, _ in parts for r in p]
    errors = [e for _, errs in parts for e in errs]
    lo, hi = t0 + warmup, stop_at
    lat = [ms for r in res for ms, at in zip(r["latencies_ms"], r["acked_at"], strict=True) if lo <= at < hi]
    nxt = [ms for r in res for ms, at in zip(r["next_ms"], r["next_at"], strict=True) if lo <= at < hi]
    return {"runs": res, "rate": len(lat) / (hi - lo), "lat": lat, "next": nxt,
            "answers": sum(r["answers"] for r in res), "window": len(lat), "errors": errors}


def health_level(pool: object, host: str, port: int, c: int, procs: int, seconds: float) -> tuple[float, list[float]]:
    t0 = time.perf_counter()
    parts = pool.map(_health_worker, [(host, port, max(1, c // procs), seconds)] * procs)  # type: ignore[attr-defined]
    lat = [x for p in parts for x in p]
    return len(lat) / (time.perf_counter() - t0), lat


def in_process(cfg: Path, stim: Path, db: str, n: int = 20) -> float:
    """Answers/s of the app itself (Flask test client, one thread, no HTTP): the ceiling the
    HTTP layer and the machine's scheduling leave room for."""
    from study_app import create_app
    from study_app.state import app_state

    app = create_app(str(cfg), stimuli_dir=stim, db_url=db)
    c = app.test_client()
    answers = 0
    t0 = time.perf_counter()
    for _ in range(n):
        d = c.post("/api/v1/participants", json={"consent": True}).get_json()
        h = {"Authorization": f"Bearer {d['token']}"}
        while True:
            nx = c.get(f"/api/v1/participants/{d['participant_id']}/next", headers=h).get_json()
            if nx["done"]:
                break
            c.post(f"/api/v1/trials/{nx['trial']['trial_id']}/response",
                   json={"dimension": None, "direction": None, "rt_ms": 900}, headers=h)
            answers += 1
    rate = answers / (time.perf_counter() - t0)
    app_state(app).db.dispose()
    return rate


def line(name: str, rate: float, unit: str, lat: list[float]) -> str:
    return (f"  {name:<24}: {rate:7.0f} {unit:<6} p50 {pct(lat, 50):6.1f}  p95 {pct(lat, 95):6.1f}  "
            f"p99 {pct(lat, 99):6.1f} ms")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--levels", default="50,200", help="concurrent participants, comma separated")
    from study_app.serve import SERVERS, default_server, default_workers

    ap.add_argument("--server", choices=SERVERS, default=default_server(), help="as gesturelab serve --server")
    ap.add_argument("--threads", type=int, default=4, help="threads per process (gesturelab serve's default)")
    ap.add_argument("--workers", type=int, default=default_workers(),
                    help="server processes (gesturelab serve's default: 4 per core, at most 8)")
    ap.add_argument("--client-procs", type=int, default=2, help="client processes")
    ap.add_argument("--offered", type=float, default=360.0,
                    help="answers/s the paced participants would give with instant replies (think time = "
                         "participants / offered; the replies' latency lowers what they really give)")
    ap.add_argument("--db", default=None,
                    help="database URL (default: a fresh SQLite file); earlier runs in it are left out of the checks")
    ap.add_argument("--health-seconds", type=float, default=4.0)
    ap.add_argument("--seconds", type=float, default=15.0, help="measured window of each participant run")
    ap.add_argument("--warmup", type=float, default=3.0, help="seconds before the window (ramp-up, not counted)")
    ap.add_argument("--profile", default=None, metavar="FILE",
                    help="run the (single-process) server under cProfile, all threads, and write the "
                         "merged statistics to FILE (figures are then slower: for finding hot spots)")
    args = ap.parse_args()
    levels = [int(x) for x in args.levels.split(",")]
    tmp = Path(tempfile.mkdtemp(prefix="gesturelab-bench-"))
    stim = make_stimuli(tmp / "stimuli")
    db = args.db or f"sqlite:///{tmp / 'bench.db'}"
    cfg = tmp / "study.toml"
    # every simulated participant joins from loopback: the join limit per address (50 a day by
    # default, issue 10) would refuse all but the first 50
    cfg.write_text('[study]\nname = "bench"\ntarget_participants = 1000000\npractice_trials = 1\n'
                   "catch_trials = 2\nattention_trials = 1\nmax_joins_per_address = 0\n")
    host, port = "127.0.0.1", free_port()
    url = f"http://{host}:{port}"
    code = ("import runpy; serve = runpy.run_path(" + repr(__file__) + ")['serve']; "
            f"serve({str(cfg)!r}, {str(stim)!r}, {db!r}, {host!r}, {port}, {args.threads}, {args.workers}, "
            f"{args.server!r}, {args.profile!r})")
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    env.pop("GESTURELAB_ALLOW_BOTS", None)
    server = subprocess.Popen([sys.executable, "-c", code], env=env)
    ctx = multiprocessing.get_context("spawn")
    try:
        for _ in range(100):
            try:
                if requests.get(f"{url}/healthz", timeout=1).status_code == 200:
                    break
            except requests.ConnectionError:
                time.sleep(0.1)
        else:
            raise SystemExit("server did not start")
        server_name = "waitress (profiled)" if args.profile else args.server
        print(f"gesturelab study app benchmark: {server_name} ({args.workers} process(es) x {args.threads} threads), "
              f"{db.split(':')[0]}, {os.cpu_count()} CPUs shared with {args.client_procs} client processes")
        load = os.getloadavg()[0]
        print(f"load average before the run: {load:.1f} (other work on the machine competes for the CPUs)")
        alone = in_process(cfg, stim, "sqlite:///" + str(tmp / "inproc.db"))
        print(f"app alone, in process (no HTTP, 1 thread, SQLite): {alone:.0f} answers/s")
        all_res: list[dict] = []
        summary = []
        with ctx.Pool(args.client_procs) as pool:
            for seed, c in enumerate(levels, start=1):
                hz_rate, hz_lat = health_level(pool, host, port, c, args.client_procs, args.health_seconds)
                sat = run_level(pool, host, port, c, args.client_procs, 10 * seed, 0.0, args.seconds, args.warmup)
                think = c / args.offered
                paced = run_level(pool, host, port, c, args.client_procs, 10 * seed + 1, think, args.seconds,
                                  args.warmup)
                all_res += sat["runs"] + paced["runs"]  # type: ignore[operator]
                print(f"\n{c} concurrent participants, {args.seconds:.0f} s each after {args.warmup:.0f} s warm-up "
                      f"({sat['window']} + {paced['window']} answers in the windows):")
                print(line("/healthz (closed loop)", hz_rate, "req/s", hz_lat))
                print(line("answers, no think time", sat["rate"], "/s", sat["lat"]))  # type: ignore[arg-type]
                print(line("  GET next", 0, "", sat["next"]).replace("      0       ", "              "))  # type: ignore[arg-type]
                print(line(f"answers, paced {think:.2f} s", paced["rate"], "/s", paced["lat"]))  # type: ignore[arg-type]
                print(line("  GET next", 0, "", paced["next"]).replace("      0       ", "              "))  # type: ignore[arg-type]
                print(f"  saturated API rate = {2 * sat['rate'] / hz_rate:.2f} x the /healthz rate "  # type: ignore[operator]
                      "(2 requests per answer)")
                errors = sat["errors"] + paced["errors"]  # type: ignore[operator]
                if errors:
                    kinds = sorted({e.split(": ", 1)[-1][:120] for e in errors})
                    print(f"  refused: {len(errors)} participant(s) got an unexpected status: " + "; ".join(kinds[:3]))
                summary.append((c, sat["rate"], paced["rate"], pct(paced["lat"], 95), pct(sat["lat"], 95),  # type: ignore[arg-type]
                                len(errors)))
        from sqlalchemy import create_engine, text

        from study_app.db import normalise_url

        eng = create_engine(normalise_url(db))
        with eng.connect() as conn:  # this run's participants only: --db may hold earlier runs
            per = {pid: (n, d) for pid, n, d in conn.execute(text(
                "select participant_id, count(*), count(distinct trial_id) from responses group by participant_id"))}
        eng.dispose()
        ours = {r["participant_id"] for r in all_res}
        stored = sum(per[pid][0] for pid in ours if pid in per)
        distinct = sum(per[pid][1] for pid in ours if pid in per)
        acked = sum(r["answers"] for r in all_res)
        mismatched = sum(1 for r in all_res if per.get(r["participant_id"], (0, 0))[0] != r["answers"])
        lost, dup = acked - distinct, stored - distinct
        print(f"\nstored rows {stored}, distinct trials {distinct}, answers acknowledged {acked}, "
              f"participants whose stored count differs {mismatched}")
        print(f"lost {lost}, duplicated {dup}: {'OK' if lost == 0 and dup == 0 and mismatched == 0 else 'FAIL'}")
        for c, sat, paced, p95, sat95, n_err in summary:
            # A closed loop with no think time has, by Little's law, latency = c / rate: 200 at once
            # and p95 < 100 ms would need > 2000 requests/s. So the target is read as real
            # participants produce it: paced participants offering the load get >= 300 answers/s
            # served with p95 < 100 ms.
            ok = paced >= 300 and p95 < 100 and n_err == 0
            print(f"target at {c}: paced participants served {paced:.0f} answers/s with p95 {p95:.1f} ms, "
                  f"{n_err} refused (needs >= 300/s, < 100 ms, none refused) -> {'met' if ok else 'NOT met'}; "
                  f"capacity with no think "
                  f"time {sat:.0f}/s (p95 {sat95:.0f} ms)")
    finally:
        server.terminate()
        server.wait(timeout=10)


if __name__ == "__main__":
    main()
