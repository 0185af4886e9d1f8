"""The design: Williams rows, Latin-square rotation, and balance over many simulated participants."""

from __future__ import annotations

from collections import Counter
from itertools import pairwise
from pathlib import Path

import pytest

from study_app.assign import combo, plan_trials, slot_positions, williams_row
from study_app.config import parse_config
from study_app.manifest import load_manifest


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


def test_latin_rotation_hand_computed() -> None:
    # 12 pairs, 5 per participant: slot 1 takes positions 5..9, slot 2 takes 10, 11, 0, 1, 2
    # (the last three a second time), in the order of Williams row 1 / 2 for n = 5.
    assert sorted(slot_positions(12, 5, 1)) == [(5, 0, 5), (6, 0, 6), (7, 0, 7), (8, 0, 8), (9, 0, 9)]
    assert sorted(slot_positions(12, 5, 2)) == [(0, 1, 12), (1, 1, 13), (2, 1, 14), (10, 0, 10), (11, 0, 11)]
    row = williams_row(5, 1)
    assert [p for p, _, _ in slot_positions(12, 5, 1)] == [5 + i for i in row]


def test_combo_hand_computed() -> None:
    # 12 pairs (even): s = (1 - 12) mod 4 = 1. g = 0..3, first showing: c = 0, 1, 2, 3.
    assert [combo(g, 0, 12) for g in range(4)] == [(False, "A"), (True, "A"), (False, "B"), (True, "B")]
    # pair 0 shown the second time (g = 12, occurrence 1): c = (12 + 1) mod 4 = 1.
    assert combo(12, 1, 12) == (True, "A")
    # 5 pairs (odd): s = 0; pair 0's showings g = 0, 5, 10, 15 give c = 0, 1, 2, 3.
    assert [combo(5 * o, o, 5) for o in range(4)] == [(False, "A"), (True, "A"), (False, "B"), (True, "B")]


@pytest.fixture(scope="module")
def manifest(stimuli_dir: Path):  # type: ignore[no-untyped-def]
    return load_manifest(stimuli_dir)


def test_failed_check_pairs_are_never_planned(manifest) -> None:  # type: ignore[no-untyped-def]
    assert "beat-broken" not in manifest.pairs
    cfg = parse_config({"study": {"trials_per_participant": 0}})
    for slot in range(30):
        assert all(t.pair_id != "beat-broken" for t in plan_trials(cfg, manifest, slot, slot))


@pytest.mark.parametrize("per", [5, 12, 7])
def test_balance_over_many_participants(manifest, per: int) -> None:  # type: ignore[no-untyped-def]
    cfg = parse_config({"study": {"trials_per_participant": per}})
    n_slots = 96
    shown: Counter[str] = Counter()
    swapped: Counter[str] = Counter()
    left_b: Counter[str] = Counter()
    combos: Counter[tuple[bool, str]] = Counter()
    for slot in range(n_slots):
        trials = plan_trials(cfg, manifest, slot, seed=1000 + slot)
        tests = [t for t in trials if t.kind == "test"]
        assert len(tests) == per and len({t.pair_id for t in tests}) == per  # no pair twice
        # within the participant: A/B swapped and left side balanced to +-1
        n_sw = sum(t.swapped for t in tests)
        n_lb = sum(t.left_role == "B" for t in tests)
        assert abs(2 * n_sw - per) <= 1, (slot, n_sw)
        assert abs(2 * n_lb - per) <= 3, (slot, n_lb)
        for t in tests:
            shown[t.pair_id] += 1
            swapped[t.pair_id] += t.swapped
            left_b[t.pair_id] += t.left_role == "B"
            combos[(t.swapped, t.left_role)] += 1
            pair = manifest.pairs[t.pair_id]
            # shown roles and direction follow the swap
            assert (t.clip_a, t.clip_b) == ((pair.clip_b, pair.clip_a) if t.swapped else (pair.clip_a, pair.clip_b))
            assert t.true_direction == (-pair.direction if t.swapped else pair.direction)
        kinds = [t.kind for t in trials]
        assert kinds[:2] == ["practice", "practice"]
        assert kinds.count("catch") == 2 and kinds.count("attention") == 1
        assert kinds[2] == "test" and kinds[-1] == "test"  # extras sit inside the test block
    counts = set(shown.values())
    assert max(counts) - min(counts) <= 1, shown  # each pair equally often +-1
    assert len(shown) == 12
    for pid, n in shown.items():
        assert abs(2 * swapped[pid] - n) <= 1, (pid, swapped[pid], n)
        assert abs(2 * left_b[pid] - n) <= 1, (pid, left_b[pid], n)
    assert max(combos.values()) - min(combos.values()) <= 0.1 * max(combos.values())


def test_position_balance_full_lists(manifest) -> None:  # type: ignore[no-untyped-def]
    cfg = parse_config({"study": {"catch_trials": 0, "attention_trials": 0, "practice_trials": 0}})
    at_pos: Counter[tuple[int, str]] = Counter()
    for slot in range(12):
        for i, t in enumerate(plan_trials(cfg, manifest, slot, slot)):
            at_pos[(i, t.pair_id)] += 1
    assert set(at_pos.values()) == {1} and len(at_pos) == 144  # a 12 x 12 Latin square


def test_attention_trials_ask_for_a_real_option(manifest) -> None:  # type: ignore[no-untyped-def]
    cfg = parse_config({"study": {"attention_trials": 3}})
    for slot in range(20):
        att = [t for t in plan_trials(cfg, manifest, slot, slot) if t.kind == "attention"]
        assert len(att) == 3
        for t in att:
            assert t.expected_dimension in cfg.dimensions and t.expected_direction in (1, -1)
            assert t.true_dimension is None
