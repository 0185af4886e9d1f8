"""Simulated participants over HTTP: the whole API flow, answering right with a chosen probability.

They need the expected answer of each trial, which the API never shows a participant: the server
exposes it only when the study runs with allow_bots (study config or GESTURELAB_ALLOW_BOTS=1).
Without it they answer at chance. Used by `gesturelab demo --simulate N` and bench/app.py.
"""

from __future__ import annotations

import random
import secrets
import time
from collections.abc import Mapping
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import requests

from common.vocabulary import DIMENSIONS, paradigm_settings


class BotError(RuntimeError):
    """The server answered a simulated participant with an unexpected status.

    `result`: when it happened after joining, what run_one had recorded up to then (the answers
    acknowledged before the error), so a load test can still account for every stored answer.
    """

    result: dict[str, Any] | None = None


def _check(r: requests.Response, *ok: int) -> dict[str, Any]:
    if r.status_code not in ok:
        raise BotError(f"{r.request.method} {r.url}: HTTP {r.status_code}: {r.text[:300]}")
    return r.json()


def _choose(rng: random.Random, options: list[dict[str, Any]], expected: tuple[Any, Any] | None,
            p: float) -> tuple[Any, Any]:
    pairs = [(o["dimension"], o["direction"]) for o in options]
    if expected is not None and expected in pairs and rng.random() < p:
        return expected
    others = [x for x in pairs if x != expected] or pairs
    return rng.choice(others)


SET_NOISE = 0.5
"""Standard deviation of a simulated participant's judgement noise on set trials (in units of
the features' spread within the trial): enough that answers vary, little enough that the
statistics find the built-in effect with a few dozen participants."""


def _z(values: list[float]) -> list[float]:
    m = sum(values) / len(values)
    sd = (sum((v - m) ** 2 for v in values) / len(values)) ** 0.5
    return [0.0 if sd == 0 else (v - m) / sd for v in values]


def set_answer(rng: random.Random, trial: Mapping[str, Any], oracle: Mapping[str, Any] | None) -> dict[str, Any]:
    """An answer to a set trial, from the clips' features as the oracle gives them (random
    without the oracle). A test harness, not a model of viewers:

    - intent_ranking: fit = minus the distance of a clip's expressivity from the label preset's
      (the label clip's), plus noise; ranked by fit; believability 1-7 from fit;
    - pairwise_preference and rating: naturalness = the clip's smoothness (the `sparc` feature,
      higher is smoother) standardised within the trial, plus noise; a preference on the trial's
      scale from the difference, a rating on its scale from the level."""
    n = len(trial["clips"])
    paradigm = trial["paradigm"]
    settings = paradigm_settings(paradigm, trial.get("settings"))
    clips = (oracle or {}).get("clips") or [{} for _ in range(n)]
    if paradigm == "intent_ranking":
        target = next((c.get("expressivity") for c in clips if c.get("role") == "label"), None) or {}
        fit = [-sum((float(c.get("expressivity", {}).get(k, 0.0)) - float(v)) ** 2 for k, v in target.items()) ** 0.5
               for c in clips]
        score = [f + rng.gauss(0.0, SET_NOISE) for f in fit]
        order = sorted(range(n), key=lambda i: -score[i])
        out: dict[str, Any] = ({"order": order} if settings["response"] == "rank" else {"best": order[0]})
        if settings["believability"]:
            out["believability"] = [max(1, min(7, round(5.5 + 1.5 * s))) for s in _z(score) or score]
        return out
    smooth = _z([float(c.get("features", {}).get("sparc", 0.0)) for c in clips])
    score = [v + rng.gauss(0.0, SET_NOISE) for v in smooth]
    if paradigm == "pairwise_preference":
        d = score[1] - score[0]   # > 0: the right clip looks more natural
        if settings["scale"] == "2afc":
            return {"choice": 1 if d > 0 else -1}
        choice = -2 if d < -1.0 else -1 if d < -0.3 else 0 if d <= 0.3 else 1 if d <= 1.0 else 2
        return {"choice": choice}
    scale = settings["scale"]
    if scale == "slider100":
        return {"ratings": [max(0.0, min(100.0, round(55.0 + 18.0 * v, 1))) for v in score]}
    k = int(str(scale).removeprefix("likert"))
    return {"ratings": [max(1, min(k, round((k + 1) / 2 + (k / 4) * v))) for v in score]}


def run_one(base_url: str, i: int, seed: int, accuracy: Mapping[str, float], session: Any = None,
            think_s: float = 0.0, stop_at: float | None = None) -> dict[str, Any]:
    """One simulated participant from POST /participants to the completion code.

    `session`: anything with requests.Session's get/post (the benchmark passes a leaner client);
    `think_s`: mean pause before each answer (exponential), to offer a chosen load;
    `stop_at`: a wall-clock time (time.time()) at which to walk away mid-run, as an abandoning
    participant does (load tests of a fixed duration); completion_code is then None.
    """
    rng = random.Random(seed * 100_003 + i)
    s = session or requests.Session()
    base = base_url.rstrip("/")
    latencies: list[float] = []
    t0 = time.perf_counter()
    ext = f"bot-{seed}-{i}-{secrets.token_hex(3)}"  # unique, so a rerun on the same database works
    d = _check(s.post(f"{base}/api/v1/participants", json={"external_id": ext, "consent": True},
                      timeout=60), 201)
    pid, token = d["participant_id"], d["token"]
    h = {"Authorization": f"Bearer {token}"}
    answers = correct = 0
    oracle_ok = True
    code = None
    next_ms: list[float] = []
    acked_at: list[float] = []  # wall-clock time of each acknowledged answer (comparable across processes)
    next_at: list[float] = []   # and of each GET next reply
    first_trial_at: float | None = None

    def result() -> dict[str, Any]:
        return {"participant_id": pid, "external_id": ext, "answers": answers, "correct": correct,
                "completion_code": code, "latencies_ms": latencies, "next_ms": next_ms,
                "seconds": time.perf_counter() - t0, "oracle": oracle_ok, "acked_at": acked_at,
                "next_at": next_at, "first_trial_at": first_trial_at, "done_at": time.time()}

    try:
        while stop_at is None or time.time() < stop_at:
            ts = time.perf_counter()
            nxt = _check(s.get(f"{base}/api/v1/participants/{pid}/next", headers=h, timeout=60), 200)
            next_ms.append((time.perf_counter() - ts) * 1000.0)
            next_at.append(time.time())
            if nxt["done"]:
                code = nxt["completion_code"]
                break
            if first_trial_at is None:
                first_trial_at = time.time()
            tr = nxt["trial"]
            oracle: dict[str, Any] | None = None
            if oracle_ok:
                o = s.get(f"{base}/api/v1/trials/{tr['trial_id']}/oracle", headers=h, timeout=60)
                oracle_ok = o.status_code == 200
                oracle = o.json() if oracle_ok else None
            expected: tuple[Any, Any] | None = None
            hit = False
            if tr.get("paradigm", "dimension_choice") != "dimension_choice":
                n = len(tr["clips"])
                body = {"answer": set_answer(rng, tr, oracle), "rt_ms": int(rng.lognormvariate(8.0, 0.4)),
                        "replays": [0] * n, "watched": [1.0] * n, "visible": [1.0] * n}
            else:
                if oracle is not None:
                    expected = (oracle["dimension"], oracle["direction"])
                kind = tr["kind"]
                if kind == "attention":
                    p = accuracy.get("attention", 1.0)
                elif kind == "catch":
                    p = accuracy.get("catch", 0.9)
                else:
                    p = accuracy.get(expected[0], 0.7) if expected and expected[0] else 0.7
                dim, direction = _choose(rng, tr["options"], expected, p)
                body = {"dimension": dim, "direction": direction, "rt_ms": int(rng.lognormvariate(7.6, 0.4)),
                        "replays_a": 0, "replays_b": 0, "watch_coverage": 1.0}
                hit = expected is not None and (dim, direction) == expected
            body.update(blur_count=0, screen_width=1280, screen_height=800)
            if think_s > 0:
                time.sleep(rng.expovariate(1.0 / think_s))
            ts = time.perf_counter()
            r = s.post(f"{base}/api/v1/trials/{tr['trial_id']}/response", json=body, headers=h, timeout=60)
            latencies.append((time.perf_counter() - ts) * 1000.0)
            _check(r, 201)
            acked_at.append(time.time())
            answers += 1
            correct += int(hit)  # counted once acknowledged, like answers
    except BotError as e:
        e.result = result()  # what was acknowledged before the error
        raise
    return result()


def simulate(base_url: str, n: int, seed: int = 0, accuracy: Mapping[str, float] | None = None,
             concurrency: int = 4) -> list[dict]:
    """Run `n` simulated participants against a served study, `concurrency` at a time.

    `accuracy` maps a dimension code (and optionally "catch", "attention") to the probability of
    answering that trial correctly (default 0.7 for dimensions, 0.9 catch, 1.0 attention); a wrong
    answer is a random other option. Returns one dict per participant (ids, answers, correct,
    completion_code, latencies_ms of each answer POST, acked_at: the wall-clock time of each
    acknowledgement, next_ms/next_at the same for GET next, first_trial_at and done_at).
    """
    acc = dict(accuracy or {})
    for k, v in acc.items():
        if k not in (*DIMENSIONS, "catch", "attention") or not 0 <= v <= 1:
            raise ValueError(f"accuracy[{k!r}] = {v!r}: expected a dimension code, catch or attention, in [0, 1]")
    if n < 0 or concurrency < 1:
        raise ValueError("n must be >= 0 and concurrency >= 1")
    with ThreadPoolExecutor(max_workers=concurrency) as pool:
        futures = [pool.submit(run_one, base_url, i, seed, acc) for i in range(n)]
        return [f.result() for f in futures]
