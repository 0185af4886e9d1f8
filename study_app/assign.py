"""Balanced trial lists: which pairs a participant sees, in which order, A/B order and sides.

Design (pure functions, so it can be tested exhaustively without a database):
- Participants hold *slots* 0, 1, 2, ... (a slot freed by an abandoned session is reused, so the
  design stays balanced over the participants who count). Slot k takes T consecutive test pairs
  from the cyclic sequence of all P test pairs, starting at k*T: position g = k*T + j shows pair
  g mod P for the (g div P)-th time. Every pair is therefore shown equally often (+-1) over any
  number of consecutive slots.
- Presentation order is a Williams balanced Latin square over the T positions (row = slot), so
  each pair appears at each serial position equally often and first-order carry-over is balanced.
- A/B order and side: the four combinations (swapped or not) x (A or B on the left) cycle with
  c = (g + occurrence * s) mod 4 (swapped = c mod 2, B on the left = c div 2 mod 2), where s makes
  each pair's successive showings step through all four (s = 0 for odd P, (1 - P) mod 4 for even
  P). Across participants each pair is therefore swapped half the time and shown with A on the
  left half the time (+-1); within a participant's list the swap alternates (+-1) and the side
  follows an AABB pattern (+-1, +-2 where an even-sized list wraps round the pair sequence).
- Catch and attention trials are spread evenly through the test block (jittered by the stored
  per-participant seed); practice trials come first.
"""

from __future__ import annotations

import random
from dataclasses import dataclass

from .config import DIMENSIONS, StudyConfig
from .manifest import Manifest, Pair


@dataclass(frozen=True)
class PlannedTrial:
    kind: str                 # test|catch|practice|attention
    pair_id: str
    base: str
    swapped: bool
    left_role: str            # "A" or "B"
    clip_a: str               # as shown
    clip_b: str
    true_dimension: str | None
    true_direction: int | None
    magnitude: float | None
    expected_dimension: str | None
    expected_direction: int | None


def williams_row(n: int, row: int) -> list[int]:
    """Row `row` of a Williams design for n treatments (2n distinct rows when n is odd)."""
    if n <= 0:
        return []
    first = [0]
    lo, hi = 1, n - 1
    take_lo = True
    while len(first) < n:
        if take_lo:
            first.append(lo)
            lo += 1
        else:
            first.append(hi)
            hi -= 1
        take_lo = not take_lo
    r = row % (n if n % 2 == 0 else 2 * n)
    seq = [(x + r) % n for x in first]
    if n % 2 == 1 and r >= n:
        seq.reverse()
    return seq


def combo(g: int, occurrence: int, n_pairs: int) -> tuple[bool, str]:
    """(swapped, left role) of global position g (see module doc)."""
    s = 0 if n_pairs % 2 else (1 - n_pairs) % 4
    c = (g + occurrence * s) % 4
    return c % 2 == 1, "B" if (c // 2) % 2 else "A"


def slot_positions(n_pairs: int, per_participant: int, slot: int) -> list[tuple[int, int, int]]:
    """(pair index, occurrence, global position) of slot's test trials, in presentation order."""
    if n_pairs == 0:
        return []
    t = per_participant or n_pairs
    chosen = [((slot * t + j) % n_pairs, (slot * t + j) // n_pairs, slot * t + j) for j in range(t)]
    return [chosen[i] for i in williams_row(t, slot)]


def _shown(pair: Pair, kind: str, swapped: bool, left_role: str) -> PlannedTrial:
    a, b = (pair.clip_b, pair.clip_a) if swapped else (pair.clip_a, pair.clip_b)
    direction = None if pair.direction is None else (-pair.direction if swapped else pair.direction)
    if kind == "catch":
        return PlannedTrial(kind, pair.id, pair.base, swapped, left_role, a, b, None, None,
                            pair.magnitude, None, None)
    return PlannedTrial(kind, pair.id, pair.base, swapped, left_role, a, b, pair.dimension,
                        direction, pair.magnitude, None, None)


def plan_trials(cfg: StudyConfig, manifest: Manifest, slot: int, seed: int) -> list[PlannedTrial]:
    """The whole trial list of the participant in `slot` (deterministic in slot and seed)."""
    rng = random.Random(seed)
    tests = [p for p in manifest.pairs_of("test") if p.dimension in cfg.dimensions]
    practice_pool = manifest.pairs_of("practice") or tests
    catch_pool = manifest.pairs_of("catch")
    out: list[PlannedTrial] = []
    for i in range(cfg.practice_trials if practice_pool else 0):
        p = practice_pool[(slot * cfg.practice_trials + i) % len(practice_pool)]
        out.append(_shown(p, "practice", (slot + i) % 2 == 1, "A" if (slot + i // 2) % 2 == 0 else "B"))
    per = min(cfg.trials_per_participant or len(tests), len(tests))
    block: list[PlannedTrial] = []
    for pi, occ, g in slot_positions(len(tests), per, slot):
        swapped, left = combo(g, occ, len(tests))
        block.append(_shown(tests[pi], "test", swapped, left))
    extras: list[PlannedTrial] = []
    for i in range(cfg.catch_trials if catch_pool else 0):
        p = catch_pool[(slot * cfg.catch_trials + i) % len(catch_pool)]
        extras.append(_shown(p, "catch", rng.random() < 0.5, rng.choice("AB")))
    for _ in range(cfg.attention_trials if tests else 0):
        p = tests[rng.randrange(len(tests))]
        dim = rng.choice([d for d in cfg.dimensions if d in DIMENSIONS])
        direction = rng.choice((1, -1))
        t = _shown(p, "attention", rng.random() < 0.5, rng.choice("AB"))
        extras.append(PlannedTrial("attention", t.pair_id, t.base, t.swapped, t.left_role, t.clip_a,
                                   t.clip_b, None, None, t.magnitude, dim, direction))
    rng.shuffle(extras)
    # Spread the extras evenly: insert extra k after roughly (k+1)/(m+1) of the test block.
    m = len(extras)
    inserts = sorted(((k + 1) * len(block)) // (m + 1) + (rng.randint(-1, 1) if len(block) > 4 else 0)
                     for k in range(m))
    merged: list[PlannedTrial] = []
    bi = 0
    for k, at in enumerate(inserts):
        at = max(1 if block else 0, min(len(block), at))
        while bi < at:
            merged.append(block[bi])
            bi += 1
        merged.append(extras[k])
    merged.extend(block[bi:])
    return out + merged
