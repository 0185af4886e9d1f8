"""Agent profiles: defaults, spatial factors, handedness and errors with lines."""

from __future__ import annotations

from pathlib import Path

import pytest

from synthesis import SynthesisInputError, load_agent, plan_gesture
from synthesis.agents import default_agent

AGENTS = Path(__file__).resolve().parents[2] / "examples" / "agents"


def test_example_agents_load() -> None:
    names = {load_agent(f).name for f in AGENTS.glob("*.toml")}
    assert {"generic", "exuberant", "reserved", "abrupt"} <= names
    abrupt = load_agent(AGENTS / "abrupt.toml").expressivity
    assert (abrupt.oac, abrupt.spc, abrupt.tmp, abrupt.flt, abrupt.pwr, abrupt.rep) == (
        0.6, 0.0, 1.0, -1.0, 1.0, -1.0)  # the paper's "abrupt" preset


def test_agent_factors_override_the_profile() -> None:
    ex = load_agent(AGENTS / "exuberant.toml")
    assert ex.factors(0.5, (1.3, 0.6, 0.25), (0.7, 0.25, 0.25)) == (1.3, 0.8, 0.25)
    assert ex.factors(-0.5, (1.3, 0.6, 0.25), (0.7, 0.25, 0.25)) == (0.7, 0.25, 0.25)
    assert default_agent().factors(1.0, (1.3, 0.6, 0.25), (0.7, 0.25, 0.25)) == (1.3, 0.6, 0.25)


def test_agent_factors_reach_the_plan() -> None:
    """YUpperC (20 cm) at spc = 1: 20 * (1 + 0.6) with the profile, 20 * (1 + 0.8) for exuberant."""
    gen = plan_gesture("beat_down", {"spc": 1.0})
    ex = plan_gesture("beat_down", {"spc": 1.0}, agent=AGENTS / "exuberant.toml")
    y = [next(k for k in p.right if k.phase == "stroke_start").wrist[1] for p in (gen, ex)]
    assert y[0] == pytest.approx(0.2 + 0.32)
    assert y[1] == pytest.approx(0.2 + 0.36)


def test_left_handed_agent_gestures_with_the_left_arm() -> None:
    plan = plan_gesture("beat_down", agent=AGENTS / "reserved.toml")
    assert plan.gestures[0].side == "left"
    assert all(k.gesture_index is None for k in plan.right)
    se = next(k for k in plan.left if k.phase == "stroke_end")
    assert se.wrist[0] > 0  # mirrored to the agent's left (+x)
    assert plan.meta["profile"] == "refined"  # the agent's preferred profile when none is named
    assert plan_gesture("beat_down", agent=AGENTS / "reserved.toml", profile=None).meta["profile"] == "refined"
    assert plan_gesture("beat_down", agent=AGENTS / "reserved.toml",
                        profile="paper-2005").meta["profile"] == "paper-2005"  # a named profile wins


def _write(tmp_path: Path, text: str) -> Path:
    f = tmp_path / "a.toml"
    f.write_text(text)
    return f


@pytest.mark.parametrize(("text", "line", "needle"), [
    ("[agent]\nname = 'x'\nhandedness = 'both'\n", 3, "handedness"),
    ("[agent]\nname = 'x'\n[expressivity]\nspc = 1.5\n", 4, "expressivity.spc: must be a number in [-1, 1], got 1.5"),
    ("[expressivity]\noac = 0.5\nspeed = 1\n", 3, "expressivity: unknown dimension 'speed'; allowed: oac, spc"),
    ("[spatial.expand]\nf_h = 5\n", 2, "must be a number in [0, 2]"),
    ("[spatial.expand]\nf_x = 1\n", 2, "unknown spatial factor 'f_x'"),
    ("[agent]\nnam = 'x'\n", 2, "agent: unknown key 'nam'; allowed: name, handedness"),
    ("[agent\nname = 'x'\n", 1, "malformed TOML"),
    ("[spatial.contract]\nf_h = 1.2\n", 2, "spatial.contract.f_h: must be a number in [0, 1), got 1.2 "
                                        "(contraction factors must be < 1"),
])
def test_agent_errors(tmp_path: Path, text: str, line: int, needle: str) -> None:
    f = _write(tmp_path, text)
    with pytest.raises(SynthesisInputError) as err:
        load_agent(f)
    assert str(err.value).startswith(f"{f}:{line}: "), str(err.value)
    assert needle in str(err.value)
