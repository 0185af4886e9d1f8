"""Property tests: any markup either plans into a valid GesturePlan or fails with a clear
SynthesisInputError; arbitrary text never escapes as another exception."""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from synthesis import (
    SynthesisInputError,
    load_lexicon,
    load_profile,
    parse_utterance,
    plan_utterance,
)
from synthesis.profiles import PROFILE_DIR

FUNCTIONS = sorted({f for n in load_lexicon().names() for f in load_lexicon()[n].functions})
WORDS = ["we", "will", "build", "it", "enormous", "today", "you", "a", "fish", "hello", "no"]
DIMS = ("spc", "tmp", "flt", "pwr", "rep")


@st.composite
def utterances(draw: st.DrawFn) -> str:
    parts = []
    n = draw(st.integers(1, 8))
    for i in range(n):
        words = " ".join(draw(st.lists(st.sampled_from(WORDS), min_size=1, max_size=4)))
        kind = draw(st.sampled_from(["plain", "emph", "func", "func_emph"]))
        if kind in ("emph", "func_emph"):
            words = f"<emphasis>{words}</emphasis>"
        if kind.startswith("func"):
            act = draw(st.floats(0, 1, allow_nan=False))
            local = ""
            if draw(st.booleans()):
                local = f' {draw(st.sampled_from(DIMS))}="{draw(st.floats(-1, 1)):.3f}"'
            words = (f'<function name="{draw(st.sampled_from(FUNCTIONS))}" '
                     f'activation="{act:.3f}"{local}>{words}</function>')
        punct = draw(st.sampled_from(["", ",", "."]))
        parts.append(words + punct)
        if draw(st.booleans()) and i < n - 1:
            parts.append("<pause duration='0.2'/>")
    body = " ".join(parts)
    if draw(st.booleans()):
        body = f"<rheme>{body}</rheme>"
    return f"<utterance>{body}</utterance>"


def check_plan(plan) -> None:  # noqa: ANN001
    for arm in ("right", "left"):
        times = [k.time for k in plan.track(arm)]
        assert times[0] == 0.0 and abs(times[-1] - plan.duration) < 1e-9
        assert all(b > a for a, b in zip(times, times[1:], strict=False))
        for k in plan.track(arm):
            assert -1 <= k.hand_blend <= 1 and -1 <= k.continuity <= 1
            assert 0 <= k.swivel <= 1.5708
    for g in plan.gestures:
        pt = g.phase_times
        order = [pt[k] for k in ("start", "ready", "stroke_start", "stroke", "stroke_end",
                                 "relax", "end")]
        assert all(b >= a - 1e-9 for a, b in zip(order, order[1:], strict=False)), pt
        assert g.strokes == len(g.stroke_ends) >= 1


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(xml=utterances(), profile=st.sampled_from(["paper-2005", "refined"]),
       values=st.dictionaries(st.sampled_from(DIMS), st.floats(-1, 1), max_size=3),
       oac=st.floats(0, 1))
def test_random_utterances_plan_or_fail_clearly(xml: str, profile: str, values: dict,
                                                oac: float) -> None:
    try:
        plan = plan_utterance(xml, expressivity={**values, "oac": oac}, profile=profile)
    except SynthesisInputError as exc:
        assert "impossible timing" in str(exc) and str(exc).startswith("<string>:")
        plan = plan_utterance(xml, expressivity={**values, "oac": oac}, profile=profile,
                              conflicts="drop")
        assert plan.meta["dropped"]
    check_plan(plan)


@settings(max_examples=200, deadline=None)
@given(st.text(alphabet=st.sampled_from(list("<>/=\"' abcfuntiomeshw.0123456789&;\n")),
               max_size=80))
def test_arbitrary_text_never_crashes_the_parser(text: str) -> None:
    try:
        parse_utterance("<" + text)
    except SynthesisInputError as exc:
        assert exc.line is not None and exc.line >= 1


def test_bad_profile_b_is_reported(tmp_path: Path) -> None:
    text = (PROFILE_DIR / "paper-2005.toml").read_text().replace(
        'tmp_k = { value = 0.2,', 'tmp_k = { value = 1.5,')
    f = tmp_path / "bad.toml"
    f.write_text(text)
    prof = load_profile(f)
    with pytest.raises(SynthesisInputError, match="Fitts b = .* <= 0"):
        plan_utterance("<utterance><function name='emphasis'>hi</function></utterance>",
                       expressivity={"tmp": 1.0}, profile=prof)


def test_stroke_speed_bonus_speeds_only_the_stroke(tmp_path: Path) -> None:
    import math

    from synthesis import plan_gesture

    text = (PROFILE_DIR / "paper-2005.toml").read_text().replace(
        'stroke_speed_bonus = { value = 0.0,', 'stroke_speed_bonus = { value = 1.0,')
    f = tmp_path / "fast_stroke.toml"
    f.write_text(text)
    pt = plan_gesture("beat_down", profile=load_profile(f)).gestures[0].phase_times
    # beat_down's stroke is 20 cm at "fast" (+1); the bonus makes it +2: b = 0.1 * (1 - 0.5)
    assert pt["stroke"] - pt["stroke_start"] == pytest.approx(0.1 + 0.05 * math.log2(21), abs=1e-6)
