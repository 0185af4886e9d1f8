"""Simulated intent_ranking, pairwise_preference and rating tables with a known truth.

Each generator draws from the model its analysis fits, so a test can check that the analysis gets
the truth back: rankings from Plackett-Luce (a ranking is the clips sorted by log-worth plus Gumbel
noise, which is exactly Plackett-Luce), preferences from Bradley-Terry (logistic noise on the
strength difference; a 5-level answer cuts that latent difference at fixed thresholds), ratings
from condition means plus a participant offset, an item offset and noise. The truth is kept in
``df.attrs["simulation"]``. Columns and value formats are those of :mod:`analysis.paradigm_load`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import pandas as pd

from .paradigm_load import GENERIC_CONDITION, PREFERENCE_COLUMNS, RANKING_COLUMNS, RATING_COLUMNS

DEFAULT_LABELS: tuple[str, ...] = ("abrupt", "calm", "vigorous", "hesitant")
DEFAULT_ROLE_LOG_WORTH: dict[str, float] = {"label": 1.0, "generic": 0.0, "mismatch": -0.5}
DEFAULT_BASES: tuple[str, ...] = ("beat_a", "deictic_b", "metaphoric_c")


def simulate_ranking(
    n_participants: int = 30,
    trials_per_label: int = 3,
    labels: Sequence[str] = DEFAULT_LABELS,
    n_clips: int = 4,
    log_worth: Mapping[str, Mapping[str, float]] | None = None,
    best_fraction: float = 0.0,
    believability: Mapping[str, float] | None = None,
    bases: Sequence[str] = DEFAULT_BASES,
    seed: int = 0,
) -> pd.DataFrame:
    """An intent_ranking table: per trial a label, its preset, the generic agent and n_clips - 2 mismatches.

    The presets are named after their labels. ``log_worth[label][condition]`` is the Plackett-Luce
    log-worth (default: by role, :data:`DEFAULT_ROLE_LOG_WORTH`); a trial is answered by picking the
    best only (``response = best``) with probability ``best_fraction``. ``believability`` gives the
    mean 1-7 rating per role (none collected when None).
    """
    if n_clips < 2 or n_clips > len(labels) + 1:
        raise ValueError(f"n_clips must be in 2..{len(labels) + 1} (label, generic, mismatches)")
    rng = np.random.default_rng(seed)
    truth: dict[str, dict[str, float]] = {}
    for lab in labels:
        given = (log_worth or {}).get(lab, {})
        truth[lab] = {c: float(given.get(c, DEFAULT_ROLE_LOG_WORTH[_role(lab, c)]))
                      for c in (lab, GENERIC_CONDITION, *[m for m in labels if m != lab])}
    rows: list[dict[str, object]] = []
    for p in range(n_participants):
        pid = f"P{p:03d}"
        order = [lab for lab in labels for _ in range(trials_per_label)]
        rng.shuffle(order)
        for t, lab in enumerate(order):
            others = [m for m in labels if m != lab]
            mism = list(rng.choice(others, size=n_clips - 2, replace=False)) if n_clips > 2 else []
            conds = [lab, GENERIC_CONDITION, *mism][:n_clips]
            rng.shuffle(conds)
            theta = np.array([truth[lab][c] for c in conds])
            ranked = np.argsort(-(theta + rng.gumbel(size=len(conds))))  # Plackett-Luce draw
            rank = np.empty(len(conds), dtype=int)
            rank[ranked] = np.arange(1, len(conds) + 1)
            response = "best" if rng.random() < best_fraction else "rank"
            base = bases[t % len(bases)]
            for pos, c in enumerate(conds):
                role = _role(lab, c)
                bel = ""
                if believability is not None:
                    bel = str(int(np.clip(np.rint(believability[role] + rng.normal(0, 1.0)), 1, 7)))
                rows.append({
                    "participant_id": pid, "block": "study2", "paradigm": "intent_ranking", "trial_index": t,
                    "trial_set_id": f"{lab}-{t}", "base": base, "kind": "test",
                    "rt_ms": int(rng.integers(3000, 15000)), "label": lab, "clip_id": f"{c}-{base}",
                    "role": role, "condition": c, "position": pos,
                    "rank": str(rank[pos]) if response == "rank" else "", "best": int(rank[pos] == 1),
                    "believability": bel, "response": response,
                })
    df = pd.DataFrame(rows, columns=list(RANKING_COLUMNS))
    df.attrs["simulation"] = {"log_worth": truth, "believability": dict(believability or {})}
    return df


def _role(label: str, condition: str) -> str:
    if condition == label:
        return "label"
    return "generic" if condition == GENERIC_CONDITION else "mismatch"


def simulate_preference(
    strengths: Mapping[str, float] | None = None,
    n_participants: int = 30,
    trials_per_pair: int = 2,
    scale: str = "2afc",
    thresholds: tuple[float, float] = (0.5, 2.0),
    participant_sd: float = 0.0,
    seed: int = 0,
) -> pd.DataFrame:
    """A pairwise_preference table: every participant sees every condition pair ``trials_per_pair`` times.

    The right clip is preferred when ``s_right - s_left + u + e > 0`` with ``e`` standard logistic, so
    on 2afc ``P(right) = expit(s_right - s_left)``: Bradley-Terry with log-strengths ``strengths``
    (``u ~ N(0, participant_sd)`` a participant's side bias, 0 by default). On 5level the latent
    difference is cut at +-thresholds[0] (no preference inside) and +-thresholds[1] (clear outside).
    """
    strengths = dict(strengths or {"A": 0.8, "B": 0.3, "C": 0.0, "D": -0.6})
    conds = list(strengths)
    rng = np.random.default_rng(seed)
    rows: list[dict[str, object]] = []
    pairs = [(a, b) for i, a in enumerate(conds) for b in conds[i + 1:]]
    for p in range(n_participants):
        pid = f"P{p:03d}"
        bias = rng.normal(0, participant_sd) if participant_sd > 0 else 0.0
        trials = [pr for pr in pairs for _ in range(trials_per_pair)]
        order = rng.permutation(len(trials))
        for t, k in enumerate(order):
            a, b = trials[k]
            left, right = (a, b) if rng.random() < 0.5 else (b, a)
            z = strengths[right] - strengths[left] + bias + rng.logistic()
            if scale == "2afc":
                choice = 1 if z > 0 else -1
            else:
                choice = int(np.sign(z)) * (0 if abs(z) < thresholds[0] else 1 if abs(z) < thresholds[1] else 2)
            base = DEFAULT_BASES[t % len(DEFAULT_BASES)]
            rows.append({
                "participant_id": pid, "block": "genea", "paradigm": "pairwise_preference", "trial_index": t,
                "trial_set_id": f"{a}-{b}-{t}", "base": base, "kind": "test", "rt_ms": int(rng.integers(2000, 9000)),
                "question": "Which character's gestures look more natural?", "left_condition": left,
                "right_condition": right, "left_clip_id": f"{left}-{base}", "right_clip_id": f"{right}-{base}",
                "scale": scale, "choice": choice, "reasons": "",
            })
    df = pd.DataFrame(rows, columns=list(PREFERENCE_COLUMNS))
    df.attrs["simulation"] = {"strengths": strengths, "scale": scale, "thresholds": thresholds}
    return df


def simulate_rating(
    means: Mapping[str, float] | None = None,
    n_participants: int = 20,
    n_pages: int = 6,
    reference: str | None = "natural",
    anchor: str | None = "anchor",
    participant_sd: float = 5.0,
    item_sd: float = 5.0,
    noise_sd: float = 10.0,
    reference_sd: float = 3.0,
    scale: str = "slider100",
    careless_fraction: float = 0.0,
    seed: int = 0,
) -> pd.DataFrame:
    """A rating table: every page shows every condition of one base, and the hidden reference.

    Score = ``means[condition] + participant offset + base offset + noise`` clipped to 0..100, and on
    a ``likertK`` scale mapped linearly to 1..K and rounded. As stimuli/paradigms.py builds a rating
    set, the ``reference`` condition's clip is shown a second time as the hidden reference
    (``is_reference = 1``, same condition and clip id); an attentive participant recognises it, so its
    score is ``means[reference]`` plus noise of sd ``reference_sd`` only. The ``anchor`` condition is
    flagged as the anchor. A careless participant (``careless_fraction`` of them, the first ones)
    rates uniformly at random: the MUSHRA screening should flag them.
    """
    means = dict(means or {"natural": 100.0, "A": 65.0, "B": 55.0, "C": 50.0, "anchor": 15.0})
    if reference is not None and reference not in means:
        reference = None
    shown_clips = [(c, False) for c in means] + ([(reference, True)] if reference is not None else [])
    rng = np.random.default_rng(seed)
    k = int(scale[6:]) if scale.startswith("likert") else None
    n_careless = int(round(careless_fraction * n_participants))
    base_off = {b: rng.normal(0, item_sd) for b in DEFAULT_BASES}
    rows: list[dict[str, object]] = []
    for p in range(n_participants):
        pid = f"P{p:03d}"
        u = rng.normal(0, participant_sd)
        for t in range(n_pages):
            base = DEFAULT_BASES[t % len(DEFAULT_BASES)]
            order = rng.permutation(len(shown_clips))
            for pos, i in enumerate(order):
                c, hidden = shown_clips[i]
                if p < n_careless:
                    s = rng.uniform(0, 100)
                elif hidden:
                    s = float(np.clip(means[c] + rng.normal(0, reference_sd), 0, 100))
                else:
                    s = float(np.clip(means[c] + u + base_off[base] + rng.normal(0, noise_sd), 0, 100))
                value: float | int = round(s, 1) if k is None else int(np.rint(1 + s / 100 * (k - 1)))
                rows.append({
                    "participant_id": pid, "block": "hemvip", "paradigm": "rating", "trial_index": t,
                    "trial_set_id": f"{base}-rating", "base": base, "kind": "test",
                    "rt_ms": int(rng.integers(10000, 60000)), "clip_id": f"{c}-{base}", "condition": c,
                    "position": pos, "scale": scale, "rating": value, "is_reference": int(hidden),
                    "is_anchor": int(c == anchor),
                })
    df = pd.DataFrame(rows, columns=list(RATING_COLUMNS))
    df.attrs["simulation"] = {"means": means, "careless": [f"P{p:03d}" for p in range(n_careless)]}
    return df
