"""Simulated responses exports with known truth, for tests, the benchmark and power by simulation.

The generative model: participant ``i`` answers a test trial of dimension ``d`` fully right
(dimension and direction) with probability ``expit(logit(p_d) + u_i + slope * (t - t_mean) +
magnitude_effect * (m - m_mean))``, ``u_i ~ N(0, participant_sd)``. So ``p_d`` is the rate of the
*average* participant (random effect 0); the population rate is its average over ``u``
(:func:`marginal_rate`). A wrong answer keeps the dimension and flips the direction with
probability ``direction_error``, else is uniform over the remaining options. Pairs are shown
swapped (modified clip as A) half the time, with the direction flipped as the app exports it.
Speeders answer at random within 200-700 ms; inattentive participants answer at random and fail
catch and attention trials.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from datetime import UTC, datetime, timedelta
from typing import Any

import numpy as np
import pandas as pd
from scipy.special import expit, logit

from common.vocabulary import DIMENSIONS, n_options

from .load import EXTENDED_COLUMNS, REQUIRED_COLUMNS

EXPORT_COLUMNS: tuple[str, ...] = REQUIRED_COLUMNS + tuple(EXTENDED_COLUMNS)

DEFAULT_PROBABILITIES: dict[str, float] = {
    "oac": 0.60, "spc": 0.50, "tmp": 0.45, "flt": 0.15, "pwr": 0.35, "rep": 0.30,
}


@dataclass(frozen=True)
class SimulationSpec:
    """Design and truth of a simulated study (defaults: a small but realistic one)."""

    n_participants: int = 40
    n_test_trials: int = 24
    probabilities: Mapping[str, float] = field(default_factory=lambda: dict(DEFAULT_PROBABILITIES))
    direction_error: float = 0.3
    participant_sd: float = 0.5
    magnitudes: tuple[float, ...] = (0.5, 1.0)
    magnitude_effect: float = 0.0
    learning_slope: float = 0.0
    bases: tuple[str, ...] = ("beat_a", "deictic_b", "metaphoric_c")
    n_catch: int = 4
    n_attention: int = 1
    n_practice: int = 2
    no_difference: bool = True
    speeder_fraction: float = 0.0
    inattentive_fraction: float = 0.0
    abandoned_fraction: float = 0.0
    video_failed_rate: float = 0.0
    study: str = "simulated"
    seed: int = 0

    @property
    def n_options(self) -> int:
        return 12 + int(self.no_difference)


def marginal_rate(p: float, sd: float, n_nodes: int = 60) -> float:
    """Population rate ``E[expit(logit(p) + u)]``, ``u ~ N(0, sd)``, by Gauss-Hermite quadrature."""
    x, w = np.polynomial.hermite_e.hermegauss(n_nodes)
    return float(np.sum(w * expit(logit(p) + sd * x)) / np.sum(w))


def simulate_responses(spec: SimulationSpec | None = None, **overrides: Any) -> pd.DataFrame:
    """A responses export (columns and value formats of the study app's export) from ``spec``.

    Keyword overrides replace fields of ``spec`` (or of the default spec). The truth is kept in
    ``df.attrs["simulation"]`` (spec and per-participant effects and roles).
    """
    spec = replace(spec or SimulationSpec(), **overrides)
    unknown = set(spec.probabilities) - set(DIMENSIONS)
    if unknown:
        raise ValueError(f"unknown dimension code(s) {sorted(unknown)}; allowed: {', '.join(DIMENSIONS)}")
    rng = np.random.default_rng(spec.seed)
    dims = [d for d in DIMENSIONS if d in spec.probabilities]
    options = [(d, s) for d in DIMENSIONS for s in (1, -1)] + ([("", 0)] if spec.no_difference else [])
    t0 = datetime(2026, 1, 5, 9, 0, tzinfo=UTC)
    rows: list[dict[str, object]] = []
    effects = rng.normal(0.0, spec.participant_sd, spec.n_participants)
    roles = rng.choice(
        ["ok", "speeder", "inattentive"], size=spec.n_participants,
        p=[1 - spec.speeder_fraction - spec.inattentive_fraction, spec.speeder_fraction, spec.inattentive_fraction],
    )
    abandoned = rng.random(spec.n_participants) < spec.abandoned_fraction
    m_mean = float(np.mean(spec.magnitudes))
    for i in range(spec.n_participants):
        pid = f"P{i + 1:04d}"
        plan: list[tuple[str, str, int, float, str]] = []  # kind, dim, manifest dir, magnitude, base
        for k in range(spec.n_practice):
            plan.append(("practice", dims[k % len(dims)], 1, max(spec.magnitudes), "practice_base"))
        body: list[tuple[str, str, int, float, str]] = []
        for k in range(spec.n_test_trials):
            body.append(("test", dims[k % len(dims)], int(rng.choice([1, -1])),
                         float(rng.choice(spec.magnitudes)), str(rng.choice(spec.bases))))
        body += [("catch", "", 0, float("nan"), str(rng.choice(spec.bases)))] * spec.n_catch
        body += [("attention", "", 0, float("nan"), spec.bases[0])] * spec.n_attention
        order = rng.permutation(len(body))
        plan += [body[j] for j in order]
        if abandoned[i]:
            plan = plan[: max(1, len(plan) // 2)]
        n_trials = len(plan)
        t_mean = (n_trials - 1) / 2
        clock = t0 + timedelta(minutes=7 * i)
        started = clock
        for t, (kind, dim, mdir, mag, base) in enumerate(plan):
            swapped = int(rng.random() < 0.5) if kind in ("test", "practice") else 0
            shown_dir = -mdir if swapped else mdir
            neutral = f"{base}-neutral"
            if kind in ("test", "practice"):
                pair = f"{base}-{dim}{'+' if mdir > 0 else '-'}{mag:g}"
                modified = f"{base}-{dim}{'+' if mdir > 0 else '-'}{mag:g}"
                clip_a, clip_b = (modified, neutral) if swapped else (neutral, modified)
            else:
                pair = f"{base}-{kind}"
                clip_a, clip_b = neutral, f"{base}-neutral-copy"
            exp_dim, exp_dir = ("spc", 1) if kind == "attention" else ("", 0)
            rt = float(300 + rng.lognormal(np.log(2500), 0.45))
            role = roles[i]
            if role == "speeder":
                rt = float(rng.uniform(200, 700))
            answer: tuple[str, int]
            if role != "ok" and kind in ("test", "catch", "attention", "practice"):
                if role == "speeder" and kind == "catch" and rng.random() < 0.5:
                    answer = ("", 0)
                else:
                    answer = options[rng.integers(len(options))]
            elif kind == "catch":
                answer = ("", 0) if rng.random() < 0.95 or not spec.no_difference else options[rng.integers(n_options(no_difference=False))]
            elif kind == "attention":
                answer = (exp_dim, exp_dir)
            else:
                eta = (logit(spec.probabilities[dim]) + effects[i] + spec.learning_slope * (t - t_mean)
                       + spec.magnitude_effect * (mag - m_mean))
                if rng.random() < expit(eta):
                    answer = (dim, shown_dir)
                elif rng.random() < spec.direction_error:
                    answer = (dim, -shown_dir)
                else:
                    rest = [o for o in options if o[0] != dim]
                    answer = rest[rng.integers(len(rest))]
            failed = int(kind == "test" and rng.random() < spec.video_failed_rate)
            if failed:
                answer = ("", 0)
            want = (exp_dim, exp_dir) if kind == "attention" else (dim, shown_dir if dim else 0)
            c_dim = int(answer[0] == want[0])
            c = int(c_dim and (want[0] == "" or answer[1] == want[1]))
            clock += timedelta(seconds=8, milliseconds=rt)
            rows.append({
                "participant_id": pid, "external_id": f"EXT{i + 1:04d}", "trial_index": t,
                "trial_id": f"{pid}-T{t:03d}", "pair_id": pair, "kind": kind, "base": base,
                "true_dimension": dim, "true_direction": shown_dir if dim else "",
                "magnitude": mag if dim else "", "clip_a": clip_a, "clip_b": clip_b,
                "response_dimension": answer[0], "response_direction": answer[1] if answer[0] else "",
                "correct_dimension": 0 if failed else c_dim, "correct": 0 if failed else c,
                "rt_ms": int(round(rt)), "answered_at": clock.isoformat().replace("+00:00", "Z"),
                "study": spec.study,
                "participant_status": "abandoned" if abandoned[i] else "completed",
                "swapped": swapped, "left_role": str(rng.choice(["A", "B"])),
                "n_options": spec.n_options, "expected_dimension": exp_dim,
                "expected_direction": exp_dir if exp_dim else "",
                "replays_a": int(rng.poisson(0.2)), "replays_b": int(rng.poisson(0.2)),
                "watch_coverage": round(float(rng.uniform(0.9, 1.0)), 3),
                "blur_count": int(rng.poisson(0.05)), "screen_width": 1920, "screen_height": 1080,
                "video_failed": failed,
                "participant_started_at": started.isoformat().replace("+00:00", "Z"),
                "participant_completed_at": "" if abandoned[i] else "@end",
            })
        for r in rows[-n_trials:]:
            if r["participant_completed_at"] == "@end":
                r["participant_completed_at"] = clock.isoformat().replace("+00:00", "Z")
    df = pd.DataFrame(rows, columns=list(EXPORT_COLUMNS))
    df.attrs["simulation"] = {
        "spec": spec,
        "effects": dict(zip([f"P{i + 1:04d}" for i in range(spec.n_participants)], effects.tolist(), strict=True)),
        "roles": dict(zip([f"P{i + 1:04d}" for i in range(spec.n_participants)], roles.tolist(), strict=True)),
    }
    return df
