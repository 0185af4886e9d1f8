"""Benchmark: what one refresh of the researcher's dashboard costs the server.

The dashboard page re-renders its figures every 10 s while it is open (counts, recognition
rates, exclusions, quality flags: the analysis package run on the export's table), in the same
processes that serve the participants. This fills a SQLite study with N participants through the
app (in process) and times, in the same run:
- the baseline: reading the export (`export_rows`) and parsing it as the analysis does;
- `dashboard_data`, everything a refresh computes.

    .venv/bin/python bench/dashboard.py [--participants 300] [--repeat 5]
"""

from __future__ import annotations

import argparse
import io
import runpy
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def best_of(fn, repeat: int) -> tuple[float, float]:  # type: ignore[no-untyped-def]
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times), statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--participants", type=int, default=300)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()

    import pandas as pd

    from study_app import create_app
    from study_app.admin import dashboard_data
    from study_app.export import export_rows, to_csv
    from study_app.state import app_state

    app_bench = runpy.run_path(str(ROOT / "bench" / "app.py"))  # its stimuli and in-process filler
    tmp = Path(tempfile.mkdtemp(prefix="gesturelab-bench-dash-"))
    stim = app_bench["make_stimuli"](tmp / "stimuli")
    cfg = tmp / "study.toml"
    cfg.write_text('[study]\nname = "bench"\ntarget_participants = 1000000\npractice_trials = 1\n'
                   "catch_trials = 2\nattention_trials = 1\n")
    db = f"sqlite:///{tmp / 'dash.db'}"
    t = time.perf_counter()
    app_bench["in_process"](cfg, stim, db, n=args.participants)
    print(f"filled {args.participants} participants in {time.perf_counter() - t:.1f} s")

    app = create_app(str(cfg), stimuli_dir=stim, db_url=db)
    st = app_state(app)
    n = len(export_rows(st.db.engine))
    base_min, base_med = best_of(lambda: pd.read_csv(io.StringIO(to_csv(export_rows(st.db.engine)))), args.repeat)
    dash_min, dash_med = best_of(lambda: dashboard_data(st), args.repeat)
    print(f"{n} answers, best / median of {args.repeat}:")
    print(f"  baseline, export read + parsed : {base_min:6.3f} / {base_med:6.3f} s")
    print(f"  dashboard_data (one refresh)   : {dash_min:6.3f} / {dash_med:6.3f} s"
          f"  = {dash_med / base_med:.1f} x the baseline")
    print(f"  one open dashboard, refreshing every 10 s, keeps {100 * dash_med / 10:.0f} % of a core busy")
    st.db.dispose()


if __name__ == "__main__":
    main()
