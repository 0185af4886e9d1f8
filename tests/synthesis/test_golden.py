"""Golden guard: every shipped example plans (and, sampled, animates) exactly as recorded.

``golden_digests.json`` was captured before the planner was split into scheduling and track
layout (issue 14); a change that alters any plan of a shipped example fails here. When a change
of behaviour is intended, rewrite the digests with
``PYTHONPATH=. python tests/synthesis/golden_plans.py write`` and say so in the commit.
"""

from __future__ import annotations

import json

import golden_plans as golden  # type: ignore[import-not-found]  # this folder's helper
import pytest

EXPECTED: dict[str, dict[str, str]] = json.loads(golden.DIGESTS.read_text())
CASES = list(golden.cases())
ANIMATE_EVERY = 7  # animate a seventh of the cases: coprime to the 18 (19) variants per gesture
# (utterance) and agent, so every variant, gesture, utterance and agent is sampled


def test_the_case_list_is_the_recorded_one() -> None:
    assert {cid for cid, _ in CASES} == set(EXPECTED)


def test_every_example_plans_as_recorded() -> None:
    wrong = []
    for cid, plan_fn in CASES:
        try:
            got = {"plan": golden.digest_plan(plan_fn())}
        except Exception as exc:  # noqa: BLE001 - a recorded error is compared by message
            got = {"error": f"{type(exc).__name__}: {exc}"}
        want = {k: v for k, v in EXPECTED[cid].items() if k != "animation"}
        if got != want:
            wrong.append(cid)
    assert not wrong, f"{len(wrong)} plans changed, e.g. {wrong[:5]}"


@pytest.mark.parametrize("part", ["gesture", "utterance"])
def test_sampled_examples_animate_as_recorded(part: str) -> None:
    wrong = []
    for cid, plan_fn in [c for c in CASES if c[0].startswith(part)][::ANIMATE_EVERY]:
        plan, anim, err = golden.run_case(plan_fn)
        if err is not None or anim is None:
            wrong.append(cid)
            continue
        if golden.digest_animation(anim) != EXPECTED[cid]["animation"]:
            wrong.append(cid)
    assert not wrong, f"{len(wrong)} animations changed, e.g. {wrong[:5]}"
