"""Benchmark: the whole analysis report for 200 participants x 150 test trials.

Prints seconds per stage (target: under 20 s in total, 2000 bootstrap rounds included) and
ratios against baselines measured in the same run: a plain ``pandas.read_csv`` for the validating
loader, and a loop-over-rounds pandas bootstrap (timed on 50 rounds, scaled to 2000) for the
vectorised participant-cluster bootstrap. ``--mixed`` also times the mixed model (Laplace), which
the report fits by default only up to 10 000 test trials.

    .venv/bin/python bench/analysis.py [--participants 200] [--trials 150] [--mixed]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

# This file is bench/analysis.py: run as a script, its folder would shadow the analysis package.
_HERE = Path(__file__).resolve().parent
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != _HERE]
sys.path.insert(0, str(_HERE.parent))


def naive_bootstrap(df: pd.DataFrame, rounds: int, seed: int) -> float:
    """Seconds for ``rounds`` resamples done the obvious way (concat resampled participants)."""
    rng = np.random.default_rng(seed)
    test = df[df["kind"] == "test"]
    groups = {pid: g for pid, g in test.groupby("participant_id")}
    ids = list(groups)
    t = time.perf_counter()
    for _ in range(rounds):
        pick = rng.choice(ids, size=len(ids), replace=True)
        sample = pd.concat([groups[p] for p in pick])
        sample.groupby("true_dimension")["correct"].mean()
    return time.perf_counter() - t


def main() -> None:
    from analysis.bootstrap import cluster_bootstrap
    from analysis.models import build_design, fit_mixed
    from analysis.report import analyze
    from analysis.simulate import SimulationSpec, simulate_responses

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--participants", type=int, default=200)
    ap.add_argument("--trials", type=int, default=150)
    ap.add_argument("--bootstrap", type=int, default=2000)
    ap.add_argument("--mixed", action="store_true", help="also time the mixed model")
    args = ap.parse_args()

    t = time.perf_counter()
    spec = SimulationSpec(n_participants=args.participants, n_test_trials=args.trials, speeder_fraction=0.05,
                          inattentive_fraction=0.05, abandoned_fraction=0.03, video_failed_rate=0.01, seed=1)
    raw = simulate_responses(spec)
    sim_s = time.perf_counter() - t
    with tempfile.TemporaryDirectory() as tmp:
        csv = Path(tmp) / "responses.csv"
        raw.to_csv(csv, index=False)
        print(f"data: {args.participants} participants x {args.trials} test trials "
              f"({len(raw)} rows incl. catch/attention/practice), simulated in {sim_s:.2f} s")
        t = time.perf_counter()
        pd.read_csv(csv, dtype=str, keep_default_na=False)
        read_s = time.perf_counter() - t

        t = time.perf_counter()
        result = analyze(csv, Path(tmp) / "report", bootstrap=args.bootstrap, seed=0)
        total = time.perf_counter() - t
        print("\nstage                seconds")
        for stage, s in result.timings.items():
            print(f"  {stage:<18} {s:7.3f}")
        print(f"  {'TOTAL':<18} {total:7.3f}   (target < 20 s; {'met' if total < 20 else 'NOT met'})")

        naive50 = naive_bootstrap(result.data, 50, 0)
        t = time.perf_counter()
        cluster_bootstrap(result.data, args.bootstrap, seed=0)
        vec = time.perf_counter() - t
        naive_full = naive50 / 50 * args.bootstrap
        print("\nbaselines measured in this run")
        print(f"  plain pandas.read_csv      {read_s:7.3f} s; validating load {result.timings['load']:.3f} s "
              f"(x{result.timings['load'] / read_s:.1f})")
        print(f"  loop bootstrap (50 rounds) {naive50:7.3f} s -> {args.bootstrap} rounds ~{naive_full:.1f} s; "
              f"vectorised {vec:.3f} s (x{naive_full / vec:.0f} faster)")
        n_test = int((result.data["kind"] == "test").sum())
        print(f"  mixed model in the report: {'fitted' if result.models.mixed is not None else 'skipped'} "
              f"({n_test} test trials)")
        if args.mixed:
            design = build_design(result.data)
            t = time.perf_counter()
            fit_mixed(design)
            print(f"  mixed model alone {time.perf_counter() - t:7.3f} s")


if __name__ == "__main__":
    main()
