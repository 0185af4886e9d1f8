"""The scheduler as pure values: arm options, placing, hold sharing, transitions, no mutation."""

from __future__ import annotations

import copy

import pytest

from synthesis import load_lexicon, load_profile
from synthesis.agents import Agent
from synthesis.expressivity import Expressivity
from synthesis.schedule import (
    GestureRequest,
    PlanContext,
    arm_options,
    build_schedule,
    hold_split,
    place,
    place_all,
    travel_time,
)

LEX = load_lexicon()
P = load_profile("paper-2005")
E = Expressivity()


def _ctx(handedness: str = "right") -> PlanContext:
    return PlanContext(P, Agent(handedness=handedness))


def test_arm_options_follow_handedness_and_side() -> None:
    one, both = LEX["beat_down"], LEX["beat_both"]
    assert one.side == "right"
    assert [o.arms for o in arm_options(one, "right")] == [("right",), ("left",)]
    assert [o.arms for o in arm_options(one, "left")] == [("left",), ("right",)]
    (only,) = arm_options(both, "left")
    assert only.arms == ("left", "right") and only.role("left") == "main"
    assert only.role("right") == "second"


def test_place_times_the_stroke_to_end_on_the_anchor() -> None:
    ctx = _ctx()
    g = place(GestureRequest(LEX["beat_down"], 3.0, E), arm_options(LEX["beat_down"], "right")[0],
              ctx)
    assert g.anchor == g.stroke_ends[0] == 3.0
    assert g.stroke_start == pytest.approx(3.0 - sum(g.stroke_durations["right"]))
    assert g.ready == pytest.approx(g.stroke_start - P.timing.pre_stroke_hold)
    assert g.relax == pytest.approx(3.0 + P.timing.post_stroke_hold)
    shifted = g.shifted(1.5)
    assert (shifted.anchor, shifted.ready, shifted.relax) == pytest.approx(
        (4.5, g.ready + 1.5, g.relax + 1.5))
    assert g.anchor == 3.0  # the original is unchanged


def _two(gap: float) -> list[GestureRequest]:
    return [GestureRequest(LEX["beat_down"], 2.0, E, (), 2.0),
            GestureRequest(LEX["beat_down"], 2.0 + gap, E, (), 2.0 + gap)]


def test_place_all_leaves_its_inputs_alone_and_uses_the_other_arm_when_busy() -> None:
    requests = _two(0.3)
    before = copy.deepcopy(requests)
    placed, dropped = place_all(requests, _ctx())
    assert requests == before and not dropped
    assert [g.arms for g in placed] == [("right",), ("left",)]


def test_holds_shrink_in_proportion_when_gestures_follow_closely() -> None:
    ctx = _ctx()
    option = arm_options(LEX["beat_down"], "right")[0]
    post, pre = P.timing.post_stroke_hold, P.timing.pre_stroke_hold
    probe = place(_two(0.0)[0], option, ctx)
    travel = travel_time(probe, probe, "right", ctx.timing)  # stroke end -> stroke start
    # half the holds' time is left after the stroke and the travel back to the stroke start
    gap = probe.anchor - probe.stroke_start + travel + 0.5 * (post + pre)
    a, b = (place(r, option, ctx) for r in _two(gap))
    relax, ready = hold_split(a, b, "right", ctx.timing)
    assert a.last_stroke_end < relax < a.relax and b.ready < ready < b.stroke_start
    assert relax - a.last_stroke_end == pytest.approx(0.5 * post)
    assert (relax - a.last_stroke_end) / (b.stroke_start - ready) == pytest.approx(post / pre)
    far = place(_two(6.0)[1], option, ctx)
    assert hold_split(a, far, "right", ctx.timing) == (a.relax, far.ready)


@pytest.mark.parametrize(("gap", "flt", "kind"), [(6.0, 0.0, "rest"), (2.5, 1.0, "joined"),
                                                 (0.9, 0.0, "direct")])
def test_transition_kinds_between_gestures_on_one_arm(gap: float, flt: float, kind: str) -> None:
    ctx = _ctx()
    e = E.with_values(flt=flt)
    requests = [GestureRequest(LEX["beat_down"], 2.0, e, (), 2.0),
                GestureRequest(LEX["beat_down"], 2.0 + gap, e, (), 2.0 + gap)]
    option = arm_options(LEX["beat_down"], "right")[0]
    schedule = build_schedule([place(r, option, ctx) for r in requests], ctx)
    right = schedule.arm("right")
    assert right.gestures == (0, 1) and schedule.arm("left").transitions == ()
    assert [t.kind for t in right.transitions] == ["from_rest", kind, "to_rest"]
    assert schedule.gestures[0].ready - schedule.time_offset == pytest.approx(
        place(requests[0], option, ctx).ready)
