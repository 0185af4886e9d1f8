"""Synthesis benchmark: seconds of animation produced per second of compute, on one core.

Run on demand (not a test)::

    .venv/bin/python bench/synthesis.py [--utterance FILE] [--repeat N]

Measures, for a ~60 s utterance and for every single lexicon gesture, the time of each stage
(plan, animate, features, BVH / glTF / BAP / JSON export) and prints it as "x real time"
(animation seconds / compute seconds) against the 1000 x target of issue 2. Two baselines are
measured in the same run on the same frame count, so the figures can be compared across machines:
plain numpy forward kinematics of the skeleton, and ``np.save`` of the same rotation arrays (the
floor for any export). BLAS/OpenMP threads are limited to 1 and the process is pinned to one CPU.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
# This file is named like the package it measures: keep bench/ off the import path.
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]
sys.path.insert(0, str(ROOT))

from synthesis import Animation  # noqa: E402
from synthesis.api import animate_plan, plan_gesture, plan_utterance  # noqa: E402
from synthesis.export import write_bap, write_bvh, write_gltf, write_json  # noqa: E402
from synthesis.features import compute_features  # noqa: E402
from synthesis.lexicon import load_lexicon  # noqa: E402
from synthesis.profiles import load_profile  # noqa: E402

TARGET = 1000.0
LONG_S = 60.0


def best_of(fn: Callable[[], object], repeat: int, min_time: float = 0.2) -> tuple[float, object]:
    """Minimum wall time of ``fn`` over ``repeat`` runs (more while under ``min_time`` total)."""
    times: list[float] = []
    out: object = None
    total = 0.0
    while len(times) < repeat or (total < min_time and len(times) < 50 * repeat):
        t0 = time.perf_counter()
        out = fn()
        dt = time.perf_counter() - t0
        times.append(dt)
        total += dt
    return min(times), out


def fresh(anim: Animation) -> Animation:
    """The same frames without cached forward kinematics (each stage pays its own FK)."""
    return Animation(anim.rotations, anim.root_positions, anim.fps, anim.skeleton, anim.gestures,
                     anim.meta)


def numpy_fk(anim: Animation) -> np.ndarray:
    """Baseline: plain numpy FK of every joint and frame (no caching, no validation)."""
    parents, offsets = anim.skeleton.parents, anim.skeleton.offsets
    n, j = anim.n_frames, len(anim.skeleton)
    pos = np.empty((n, j, 3))
    rot = np.empty((n, j, 3, 3))
    for i in range(j):
        p = parents[i]
        if p < 0:
            rot[:, i] = anim.rotations[:, i]
            pos[:, i] = anim.root_positions + offsets[i]
        else:
            rot[:, i] = rot[:, p] @ anim.rotations[:, i]
            pos[:, i] = pos[:, p] + rot[:, p] @ offsets[i]
    return pos


def long_utterance(path: str | None) -> tuple[str, str]:
    """(label, file path or XML) of an utterance lasting about a minute."""
    if path:
        return Path(path).name, path
    candidates = sorted((ROOT / "examples" / "utterances").glob("*.xml"))
    if not candidates:
        raise SystemExit("no utterances under examples/utterances/")
    durations = {}
    for c in candidates:
        try:
            durations[c] = plan_utterance(str(c)).duration
        except Exception as exc:  # a broken example should not stop the benchmark
            print(f"skipping {c.name}: {exc}", file=sys.stderr)
    for c, d in sorted(durations.items(), key=lambda kv: kv[1]):
        if d >= 0.8 * LONG_S:
            return c.name, str(c)
    # Fallback: repeat the body of the longest example until it lasts at least a minute.
    longest = max(durations, key=durations.get)  # type: ignore[arg-type]
    src = longest.read_text(encoding="utf-8")
    start = src.index(">", src.index("<utterance")) + 1
    body = src[start : src.rindex("</utterance>")]
    k = max(1, int(np.ceil(LONG_S / max(durations[longest], 1e-3))))
    xml = '<?xml version="1.0" encoding="UTF-8"?><utterance id="bench-long">' + body * k
    return f"{longest.name} x {k}", xml + "</utterance>"


def stage_table(label: str, plan_fn: Callable[[], object], profile: object, repeat: int,
                tmp: Path) -> dict[str, float]:
    t_plan, plan = best_of(plan_fn, repeat)
    t_anim, anim = best_of(lambda: animate_plan(plan, profile), repeat)  # type: ignore[arg-type]
    assert isinstance(anim, Animation)
    dur = anim.duration
    stages: dict[str, float] = {"plan": t_plan, "animate": t_anim}
    stages["features"] = best_of(lambda: compute_features(fresh(anim)), repeat)[0]
    for name, writer, suffix in (("export bvh", write_bvh, ".bvh"), ("export gltf", write_gltf, ".glb"),
                                 ("export bap", write_bap, ".bap"), ("export json", write_json, ".json")):
        stages[name] = best_of(lambda w=writer, s=suffix: w(anim, tmp / f"bench{s}"), repeat)[0]
    base_fk = best_of(lambda: numpy_fk(anim), repeat)[0]
    base_save = best_of(lambda: np.save(tmp / "bench.npy", anim.rotations), repeat)[0]
    print(f"\n== {label}: {dur:.2f} s of animation, {anim.n_frames} frames x "
          f"{len(anim.skeleton)} joints, {len(anim.gestures)} gestures")
    print(f"{'stage':<22}{'seconds':>12}{'x real time':>14}{'vs numpy FK':>14}{'vs np.save':>12}")
    rows = list(stages.items()) + [("synthesis (plan+anim)", t_plan + t_anim),
                                   ("all stages", sum(stages.values())),
                                   ("baseline numpy FK", base_fk), ("baseline np.save", base_save)]
    for name, t in rows:
        print(f"{name:<22}{t:>12.5f}{dur / t:>14.0f}{t / base_fk:>13.1f}x{t / base_save:>11.1f}x")
    synth_rt = dur / (t_plan + t_anim)
    verdict = "meets" if synth_rt >= TARGET else "MISSES"
    print(f"synthesis speed {synth_rt:,.0f} x real time: {verdict} the {TARGET:,.0f} x target")
    return {"duration": dur, "synth_rt": synth_rt, **stages}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--utterance", help="utterance XML (default: a ~60 s example)")
    ap.add_argument("--repeat", type=int, default=5, help="runs per stage (minimum is kept)")
    ap.add_argument("--profile", default="paper-2005")
    args = ap.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    profile = load_profile(args.profile)
    print(f"gesturelab synthesis benchmark: 1 thread, CPU {sorted(os.sched_getaffinity(0))}, "
          f"numpy {np.__version__}, profile {args.profile}, best of {args.repeat}")
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        label, src = long_utterance(args.utterance)
        stage_table(f"utterance {label}", lambda: plan_utterance(src, profile=profile), profile,
                    args.repeat, tmp)
        lex = load_lexicon()
        rows: list[tuple[float, str, float, float, float]] = []
        print(f"\n== single gestures ({len(lex.names())} lexicon entries), synthesis only")
        print(f"{'gesture':<18}{'anim s':>8}{'frames':>8}{'plan ms':>9}{'animate ms':>12}"
              f"{'x real time':>13}{'synth / numpy FK':>18}{'all stages x RT':>17}")
        for name in lex.names():
            t_plan, plan = best_of(lambda n=name: plan_gesture(n, profile=profile), args.repeat)
            t_anim, anim = best_of(lambda p=plan: animate_plan(p, profile), args.repeat)
            assert isinstance(anim, Animation)
            t_feat = best_of(lambda a=anim: compute_features(fresh(a)), args.repeat)[0]
            t_exp = sum(best_of(lambda w=w, a=anim, s=s: w(a, tmp / f"g{s}"), args.repeat)[0]
                        for w, s in ((write_bvh, ".bvh"), (write_gltf, ".glb"),
                                     (write_bap, ".bap"), (write_json, ".json")))
            t_fk = best_of(lambda a=anim: numpy_fk(a), args.repeat)[0]
            dur = anim.duration
            rt = dur / (t_plan + t_anim)
            rows.append((rt, name, t_plan, t_anim, t_fk))
            print(f"{name:<18}{dur:>8.2f}{anim.n_frames:>8}{t_plan * 1e3:>9.3f}{t_anim * 1e3:>12.3f}"
                  f"{rt:>13,.0f}{(t_plan + t_anim) / t_fk:>17.1f}x"
                  f"{dur / (t_plan + t_anim + t_feat + t_exp):>17,.0f}")
        rts = [r[0] for r in rows]
        worst = min(rows)
        print(f"single gestures: median {statistics.median(rts):,.0f} x, worst {worst[0]:,.0f} x "
              f"({worst[1]}) real time (target {TARGET:,.0f} x): "
              f"{'all meet' if worst[0] >= TARGET else 'NOT all meet'} the target")
        print(f"  per call, median over gestures: plan {statistics.median(r[2] for r in rows) * 1e3:.3f}"
              f" ms, animate {statistics.median(r[3] for r in rows) * 1e3:.3f} ms, same-run "
              f"baseline numpy FK of the same frames {statistics.median(r[4] for r in rows) * 1e3:.3f} ms")


if __name__ == "__main__":
    main()
