"""The docs/contracts.md Python API of the synthesis package, end to end through motion."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from synthesis import (
    Animation,
    SynthesisInputError,
    UnknownLexemeError,
    load_lexicon,
    synthesize_gesture,
    synthesize_utterance,
)

ROOT = Path(__file__).resolve().parents[2]


def test_contract_example() -> None:
    lex = load_lexicon()
    name = lex.names()[0]
    assert lex[name].category in ("beat", "deictic", "iconic", "metaphoric", "emblem")
    anim = synthesize_gesture(name, expressivity={"spc": 0.5}, profile="paper-2005")
    assert isinstance(anim, Animation)
    assert anim.fps == 25
    assert anim.times.shape == (anim.n_frames,)
    for j in ("r_shoulder", "r_elbow", "r_wrist", "l_shoulder", "l_elbow", "l_wrist"):
        assert anim.joint_positions(j).shape == (anim.n_frames, 3)
    assert anim.hand_closure("right").shape == (anim.n_frames,)
    g = anim.gestures[0]
    assert (g.lexeme, g.strokes) == (name, 1) and "stroke_end" in g.phase_times
    assert anim.meta["profile"] == "paper-2005"
    assert anim.meta["expressivity"]["spc"] == 0.5
    assert anim.meta["source"] == f"lexeme:{name}"


def test_gesture_starts_and_ends_at_rest_and_reaches_the_stroke() -> None:
    anim = synthesize_gesture("beat_down")
    w = anim.joint_positions("r_wrist")
    assert np.allclose(w[0], w[-1], atol=1e-6)
    t = anim.gestures[0].phase_times["stroke"]
    i = int(round(t * anim.fps))
    # stroke end at (-15, 0, 25) cm from the solar plexus: world (-0.15, 0.20, 0.25)
    assert np.allclose(w[i], (-0.15, 0.20, 0.25), atol=0.02)
    from synthesis import plan_gesture

    assert anim.duration == pytest.approx(plan_gesture("beat_down").duration, abs=1 / anim.fps)


def test_utterance_with_agent_and_overrides() -> None:
    agent = ROOT / "examples" / "agents" / "exuberant.toml"
    anim = synthesize_utterance(ROOT / "examples" / "utterances" / "greeting.xml", agent=agent,
                                expressivity={"spc": 0.0, "oac": 0.8})
    e = anim.meta["expressivity"]
    assert e["spc"] == 0.0 and e["oac"] == 0.8  # overrides win
    assert e["tmp"] == 0.4  # the agent's default otherwise
    assert anim.meta["agent"] == "exuberant"
    assert anim.duration > 5 and len(anim.gestures) == 3
    assert [g.lexeme for g in anim.gestures][0] == "wave_hello"


def test_xml_string_and_fps() -> None:
    xml = "<utterance><function name='greeting'>hello</function> there</utterance>"
    a25 = synthesize_utterance(xml)
    a50 = synthesize_utterance(xml, fps=50.0)
    assert a50.fps == 50
    assert a50.n_frames == pytest.approx(2 * a25.n_frames, abs=2)
    assert a25.meta["source"] == "<string>"


@pytest.mark.parametrize(("values", "needle"), [
    ({"speed": 1.0}, "unknown expressivity dimension 'speed'"),
    ({"spc": 1.5}, r"spc = 1.5 is out of range; allowed range is \[-1, 1\]"),
    ({"oac": -0.1}, r"oac = -0.1 is out of range; allowed range is \[0, 1\]"),
    ({"tmp": "fast"}, r"tmp must be a number in \[-1, 1\]"),
])
def test_bad_expressivity_raises_value_error(values: dict, needle: str) -> None:
    with pytest.raises(ValueError, match=needle):
        synthesize_gesture("beat_down", expressivity=values)
    with pytest.raises(ValueError, match=needle):
        synthesize_utterance("<utterance>hi</utterance>", expressivity=values)


def test_unknown_lexeme_and_profile() -> None:
    with pytest.raises(UnknownLexemeError, match="did you mean"):
        synthesize_gesture("wave_helo")
    with pytest.raises(SynthesisInputError, match="unknown profile"):
        synthesize_gesture("beat_down", profile="nope")


def test_profiles_give_different_motion() -> None:
    a = synthesize_gesture("negation_sweep", {"flt": 1.0}, profile="paper-2005")
    b = synthesize_gesture("negation_sweep", {"flt": 1.0}, profile="refined")
    assert a.meta["profile"] != b.meta["profile"]
    assert not np.allclose(a.joint_positions("r_wrist")[: min(a.n_frames, b.n_frames)],
                           b.joint_positions("r_wrist")[: min(a.n_frames, b.n_frames)])


@pytest.mark.parametrize("profile", ["paper-2005", "refined"])
def test_every_example_with_every_agent(profile: str) -> None:
    for agent in sorted((ROOT / "examples" / "agents").glob("*.toml")):
        for utt in sorted((ROOT / "examples" / "utterances").glob("*.xml")):
            anim = synthesize_utterance(utt, agent=agent, profile=profile)
            assert np.isfinite(anim.joint_positions("l_wrist")).all()
            assert anim.meta["agent"] == agent.stem


def test_lone_gesture_follows_the_oac_filter():
    """A lone gesture is one act of activation 1: kept for every oac > 0, rest held at oac = 0."""
    import numpy as np

    from synthesis import synthesize_gesture

    full = synthesize_gesture("beat_down")
    off = synthesize_gesture("beat_down", expressivity={"oac": 0.0})
    low = synthesize_gesture("beat_down", expressivity={"oac": 0.05})
    assert len(off.gestures) == 0 and len(low.gestures) == 1
    assert off.n_frames == full.n_frames  # same clip length, so a pair stays comparable
    w = off.joint_positions("r_wrist")
    assert np.abs(w - w[0]).max() < 1e-12  # no movement at all
    assert np.allclose(w[0], full.joint_positions("r_wrist")[0])  # the gesture's own rest pose


def test_every_public_function_uses_the_agents_profile_unless_one_is_passed() -> None:
    """Default profile: the agent's own (reserved.toml says refined), else paper-2005; a named one wins."""
    from synthesis.api import plan_gesture, plan_utterance

    agent = ROOT / "examples" / "agents" / "reserved.toml"
    utt = "<utterance><function name='greeting'>hello</function> there</utterance>"
    calls = {
        "plan_gesture": lambda **kw: plan_gesture("beat_down", **kw),
        "synthesize_gesture": lambda **kw: synthesize_gesture("beat_down", fps=10, **kw),
        "plan_utterance": lambda **kw: plan_utterance(utt, **kw),
        "synthesize_utterance": lambda **kw: synthesize_utterance(utt, fps=10, **kw),
    }
    for name, call in calls.items():
        assert call(agent=agent).meta["profile"] == "refined", name
        assert call(agent=agent, profile="paper-2005").meta["profile"] == "paper-2005", name
        assert call().meta["profile"] == "paper-2005", name  # no agent profile: the default
