"""The design: balance within every participant's list and across participants, no duplicates.

Most tests run on manifests written here (no clips needed: the assignment reads only the
manifest) shaped like the shipped designs: per base, spc/tmp/flt/pwr "up" and "down" pairs
against the neutral clip, and for oac and rep one contrast listed twice (up = down reversed), as
designs built before the reconciliation did.
"""

from __future__ import annotations

import hashlib
import json
from collections import Counter
from itertools import pairwise
from pathlib import Path
from typing import Any

import pytest

from study_app.assign import GROUP, canonical_cycle, plan_trials, williams_row
from study_app.config import parse_config
from study_app.manifest import load_manifest

DIMS = ("oac", "spc", "tmp", "flt", "pwr", "rep")


def write_manifest(root: Path, bases: int = 2, magnitudes: tuple[float, ...] = (1.0,),
                   reversed_duplicates: bool = True, practice: int = 2, catch: int = 2) -> Path:
    """A design-shaped manifest.json (clip files are not needed by the assignment).

    `reversed_duplicates=False`: oac and rep get distinct up and down clips like the other
    dimensions (as utterance bases do), so every dimension has the same number of pairs."""
    root.mkdir(parents=True, exist_ok=True)
    clips: dict[str, dict[str, Any]] = {}

    def clip(cid: str, base: str) -> str:
        clips.setdefault(cid, {"id": cid, "file": f"clips/{cid}.mp4", "sha256": hashlib.sha256(cid.encode()).hexdigest(),
                               "duration_s": 2.0, "fps": 25, "width": 64, "height": 48, "base": base,
                               "expressivity": {}})
        return cid

    pairs: list[dict[str, Any]] = []

    def pair(pid: str, kind: str, base: str, dim: str | None, direction: int, a: str, b: str, m: float = 1.0) -> None:
        pairs.append({"id": pid, "kind": kind, "base": base, "dimension": dim, "direction": direction,
                      "magnitude": m, "clip_a": a, "clip_b": b})

    for k in range(bases + 1):
        base = f"b{k}" if k < bases else "held"
        kind = "test" if k < bases else "practice"
        n = clip(f"{base}-neutral", base)
        for dim in DIMS:
            lone = dim in ("oac", "rep") and reversed_duplicates
            for m in magnitudes if not lone else (1.0,):
                if lone:
                    other = clip(f"{base}-{dim}-{m:g}", base)
                    pair(f"{base}-{dim}-up-{m:g}", kind, base, dim, 1, other if dim == "oac" else n,
                         n if dim == "oac" else other, m)
                    pair(f"{base}-{dim}-down-{m:g}", kind, base, dim, -1, n if dim == "oac" else other,
                         other if dim == "oac" else n, m)
                    continue
                for direction, word in ((1, "up"), (-1, "down")):
                    pair(f"{base}-{dim}-{word}-{m:g}", kind, base, dim, direction, n,
                         clip(f"{base}-{dim}-{word}-{m:g}", base), m)
    for k in range(catch):
        c = f"b{k % bases}-neutral"
        pair(f"catch-{k}", "catch", c.split("-")[0], None, 0, c, c, 0.0)
    (root / "manifest.json").write_text(json.dumps({"design": "t", "clips": list(clips.values()), "pairs": pairs}))
    return root


def within_one_of_half(k: int, n: int) -> bool:
    return abs(2 * k - n) <= 2


@pytest.fixture(scope="module")
def smoke_like(tmp_path_factory: pytest.TempPathFactory):  # type: ignore[no-untyped-def]
    return load_manifest(write_manifest(tmp_path_factory.mktemp("smoke-like")))


def test_williams_rows_hand_computed() -> None:
    # n = 4: first row 0, 1, n-1, 2; each next row adds 1 mod n.
    assert williams_row(4, 0) == [0, 1, 3, 2]
    assert williams_row(4, 1) == [1, 2, 0, 3]
    assert williams_row(4, 5) == williams_row(4, 1)
    # n = 3 (odd): rows 3..5 are rows 0..2 reversed.
    assert williams_row(3, 0) == [0, 1, 2]
    assert williams_row(3, 3) == [2, 1, 0]


@pytest.mark.parametrize("n", [2, 3, 4, 5, 6, 7, 12])
def test_williams_design_is_balanced(n: int) -> None:
    rows = [williams_row(n, r) for r in range(n if n % 2 == 0 else 2 * n)]
    reps = len(rows) // n
    for pos in range(n):  # each treatment at each position equally often
        assert Counter(r[pos] for r in rows) == dict.fromkeys(range(n), reps)
    carry = Counter((a, b) for r in rows for a, b in pairwise(r))  # first-order carry-over
    assert set(carry) == {(a, b) for a in range(n) for b in range(n) if a != b}
    assert set(carry.values()) == {reps}


def test_reversed_duplicates_are_reconciled(smoke_like) -> None:  # type: ignore[no-untyped-def]
    # oac and rep "down" pairs are the "up" pairs reversed: one pair each is kept
    assert {d for _, d in smoke_like.reconciled} == {f"{b}-{d}-down-1" for b in ("b0", "b1", "held") for d in ("oac", "rep")}
    tests = smoke_like.pairs_of("test")
    assert len(tests) == 20
    assert len({(p.dimension, frozenset((p.clip_a, p.clip_b))) for p in tests}) == 20


def test_canonical_cycle_interleaves_dimensions(smoke_like) -> None:  # type: ignore[no-untyped-def]
    cycle = canonical_cycle(smoke_like.pairs_of("test"), DIMS)
    dims = [p.dimension for p in cycle]
    assert all(a != b for a, b in pairwise(dims))
    n = Counter(dims)
    for length in range(1, len(cycle) + 1):  # every window start 0 prefix is proportional +-1
        seen = Counter(dims[:length])
        for d in DIMS:
            assert abs(seen[d] - length * n[d] / len(cycle)) <= 1, (length, d)


CASES = [  # (bases, magnitudes, trials per participant): lists that do and do not divide evenly;
    # a negative number -q: trials_per_dimension = q
    (2, (1.0,), 0), (2, (1.0,), 7), (2, (1.0,), 12), (2, (1.0,), 19), (3, (0.5, 1.0), 0), (3, (0.5, 1.0), 25),
    (1, (1.0,), 5), (6, (0.5, 1.0), 40), (6, (0.5, 1.0), -6), (3, (0.5, 1.0), -3), (2, (1.0,), -1),
]


def config_for(per: int) -> Any:
    return parse_config({"study": {"trials_per_participant": per} if per >= 0 else {"trials_per_dimension": -per}})


@pytest.mark.parametrize(("bases", "mags", "per"), CASES)
def test_every_list_is_balanced_within_the_participant(tmp_path: Path, bases: int, mags: tuple[float, ...],
                                                       per: int) -> None:
    m = load_manifest(write_manifest(tmp_path, bases, mags))
    cfg = config_for(per)
    n_pairs = len(m.pairs_of("test"))
    for slot in range(64):
        trials = plan_trials(cfg, m, slot, seed=1000 + slot)
        tests = [t for t in trials if t.kind == "test"]
        n = len(tests)
        assert n == (per or n_pairs if per >= 0 else -per * 6)
        # no two trials of the list show the same clips (test, practice, catch, attention alike)
        shown = [frozenset((t.clip_a, t.clip_b)) for t in trials]
        assert len(shown) == len(set(shown)), slot
        plus = sum(t.true_direction == 1 for t in tests)
        swapped = sum(t.swapped for t in tests)
        b_left = sum(t.left_role == "B" for t in tests)
        left_more = sum((t.true_direction == 1) == (t.left_role == "B") for t in tests)
        for what, k in (("shown +1", plus), ("swapped", swapped), ("B left", b_left), ("left is more", left_more)):
            assert within_one_of_half(k, n), (slot, what, k, n)
        dims = Counter(t.true_dimension for t in tests)
        share = Counter(p.dimension for p in m.pairs_of("test"))
        for d, k in dims.items():  # each dimension in proportion to the design (+-1), or q each ...
            assert abs(k - n * share[d] / n_pairs) <= 1 if per >= 0 else k == -per, (slot, d, k)
            dplus = sum(t.true_direction == 1 for t in tests if t.true_dimension == d)
            assert abs(2 * dplus - k) <= 1, (slot, d, dplus, k)  # ... with its directions balanced
        # spread through the list: every prefix holds each dimension in proportion (+-1.5)
        seq = [t.true_dimension for t in tests]
        for length in range(1, n + 1):
            seen = Counter(seq[:length])
            for d, k in dims.items():
                assert abs(seen[d] - length * k / n) <= 1.5, (slot, length, d)
        # shown roles and direction follow the swap
        for t in tests:
            pair = m.pairs[t.pair_id]
            assert (t.clip_a, t.clip_b) == ((pair.clip_b, pair.clip_a) if t.swapped else (pair.clip_a, pair.clip_b))
            assert t.true_direction == (-pair.direction if t.swapped else pair.direction)
            assert t.duration_a_s == t.duration_b_s == 2.0


@pytest.mark.parametrize(("bases", "mags", "per"), CASES)
def test_across_participants_each_pair_in_every_order_and_side(tmp_path: Path, bases: int,
                                                                mags: tuple[float, ...], per: int) -> None:
    m = load_manifest(write_manifest(tmp_path, bases, mags))
    cfg = config_for(per)
    groups = 12
    exposures: Counter[str] = Counter()
    for g in range(groups):
        combos: dict[str, set[tuple[int, str]]] = {}
        for member in range(GROUP):
            for t in plan_trials(cfg, m, g * GROUP + member, seed=g):
                if t.kind == "test":
                    combos.setdefault(t.pair_id, set()).add((t.true_direction, t.left_role))
        # within a group of four every pair it shows appears in all four (direction, side) combinations
        assert all(len(c) == 4 for c in combos.values()), combos
        exposures.update(combos.keys())
    if per >= 0:
        assert max(exposures.values()) - min(exposures.values()) <= 1  # in groups of four
    else:  # per dimension: equally often within each dimension
        for d in DIMS:
            mine = [v for k, v in exposures.items() if m.pairs[k].dimension == d]
            assert max(mine) - min(mine) <= 1, d
    assert len(exposures) == len(m.pairs_of("test"))


def test_serial_positions_and_carry_over_rotate(tmp_path: Path) -> None:
    # equal dimension counts: positions within a round of six follow the Williams rows over the
    # dimensions
    m = load_manifest(write_manifest(tmp_path, 2, (1.0,), reversed_duplicates=False))
    cfg = parse_config({"study": {"catch_trials": 0, "attention_trials": 0, "practice_trials": 0}})
    at = Counter()
    firsts: Counter[str] = Counter()
    for slot in range(6):
        tests = plan_trials(cfg, m, slot, slot)
        dims = [t.true_dimension for t in tests]
        assert all(a != b for a, b in pairwise(dims))
        firsts[tests[0].pair_id] += 1
        for i, d in enumerate(dims):
            at[(i % 6, d)] += 1
    assert set(at.values()) == {len(m.pairs_of("test")) // 6}  # each dimension at each round position
    assert not m.reconciled
    assert len(firsts) == 6  # which pair opens the list changes with the slot


def test_trials_per_dimension_beyond_the_set_is_refused(tmp_path: Path) -> None:
    from study_app import ConfigError, create_app
    from study_app.assign import check_design

    m = load_manifest(write_manifest(tmp_path, 2, (1.0,)))
    with pytest.raises(ValueError, match="trials_per_dimension = 3, but the stimulus set has 2 test pairs of oac"):
        check_design(parse_config({"study": {"trials_per_dimension": 3}}), m)
    with pytest.raises(ConfigError, match="either trials_per_participant or trials_per_dimension"):
        parse_config({"study": {"trials_per_dimension": 2, "trials_per_participant": 5}})
    with pytest.raises(ConfigError, match="test pairs of oac"):
        create_app({"study": {"trials_per_dimension": 3}}, stimuli_dir=tmp_path, db_url="sqlite://")


def test_no_practice_from_test_pairs(stimuli_dir: Path) -> None:
    m = load_manifest(stimuli_dir)
    cfg = parse_config({"study": {"practice_trials": 2}})
    tests = {p.id for p in m.pairs_of("test")}
    for slot in range(8):
        practice = [t for t in plan_trials(cfg, m, slot, slot) if t.kind == "practice"]
        assert practice and all(t.pair_id not in tests for t in practice)
        assert sorted(t.true_direction for t in practice) == [-1, 1]  # both directions practised


def test_failed_check_pairs_are_never_planned(stimuli_dir: Path) -> None:
    manifest = load_manifest(stimuli_dir)
    assert "beat-broken" not in manifest.pairs
    cfg = parse_config({"study": {"trials_per_participant": 0}})
    for slot in range(30):
        assert all(t.pair_id != "beat-broken" for t in plan_trials(cfg, manifest, slot, slot))


def test_attention_trials_ask_for_a_real_option_and_repeat_no_trial(smoke_like) -> None:  # type: ignore[no-untyped-def]
    cfg = parse_config({"study": {"attention_trials": 3}})
    for slot in range(20):
        trials = plan_trials(cfg, smoke_like, slot, slot)
        att = [t for t in trials if t.kind == "attention"]
        assert len(att) == 3
        for t in att:
            assert t.expected_dimension in cfg.dimensions and t.expected_direction in (1, -1)
            assert t.true_dimension is None and t.clip_a == t.clip_b
        kinds = [t.kind for t in trials]
        assert kinds[:2] == ["practice", "practice"] and kinds[2] == "test" and kinds[-1] == "test"


def test_practice_is_topped_up_from_examples_without_repeating_clips(tmp_path: Path) -> None:
    m = load_manifest(write_manifest(tmp_path, 2, (1.0,), practice=0))
    practice_ids = [p.id for p in m.pairs_of("practice")]
    # make the held-out base's pairs examples, keep one as the only practice pair
    data = json.loads((tmp_path / "manifest.json").read_text())
    for p in data["pairs"]:
        if p["kind"] == "practice":
            p["kind"] = "example" if p["id"] != practice_ids[0] else "practice"
    (tmp_path / "manifest.json").write_text(json.dumps(data))
    m = load_manifest(tmp_path)
    cfg = parse_config({"study": {"practice_trials": 4}})
    for slot in range(8):
        practice = [t for t in plan_trials(cfg, m, slot, slot) if t.kind == "practice"]
        assert len(practice) == 4 and len({frozenset((t.clip_a, t.clip_b)) for t in practice}) == 4
