"""The camera follows the profile and agents in use, and the shipped designs keep theirs.

Golden comparison without saved files: the framing built from each shipped design's profile is
compared with the framing of the literal values the renderer held before it read them from the
profile (largest sector scaling (1.3, 0.6, 0.25) and reach 0.99), and the cache keys with the
key formula of that time (no framing part)."""

from __future__ import annotations

import dataclasses
import hashlib
import json
from pathlib import Path

import numpy as np
import pytest
from stimuli_testlib import TINY, pose_animation, write_design  # type: ignore[import-not-found]

from stimuli.build import design_framing
from stimuli.cache import STIMULI_VERSION, clip_key, motion_digest
from stimuli.design import load_design
from stimuli.render import (
    HAND_REACH,
    Camera,
    Framing,
    RenderSettings,
    frame_camera,
    framing_for,
    gesture_space_points,
    render_identity,
)
from synthesis.agents import load_agent
from synthesis.profiles import load_profile

ROOT = Path(__file__).resolve().parents[2]
DESIGNS = sorted((ROOT / "examples" / "designs").glob("*.toml"))
# What stimuli/render.py held as literals before the framing read the profile.
OLD_FRAMING = Framing(((1.0, 1.0, 1.0), (1.0 + 1.3, 1.0 + 0.6, 1.0 + 0.25)), 0.99)


def _camera_values(c: Camera) -> np.ndarray:
    return np.array([c.yfov, c.aspect, *c.centre, c.distance, *c.box[0], *c.box[1]])


def _old_key(anim, settings: RenderSettings) -> str:  # type: ignore[no-untyped-def]
    """The clip key formula before the camera could change with the profile."""
    ident = {"motion": motion_digest(anim), "render": settings.key(), **render_identity(),
             "stimuli": STIMULI_VERSION, "audio": ""}
    return hashlib.sha256(json.dumps(ident, sort_keys=True).encode()).hexdigest()


@pytest.mark.parametrize("path", [p for p in DESIGNS if load_design(p).paradigm == "dimension_choice"],
                         ids=lambda p: p.stem)
def test_shipped_designs_keep_their_camera_and_cache_keys(path: Path) -> None:
    """With the mannequin (one setting away: the shipped designs now use the character), a
    shipped study-1 design keeps the camera and cache keys it had before framing read the profile."""
    design = load_design(path)
    design = dataclasses.replace(design, render=dataclasses.replace(design.render, avatar="mannequin"))
    profile = load_profile(design.profile)
    # the literals the renderer used to hold are exactly what this design's profile holds
    assert profile.spatial.expand == (1.3, 0.6, 0.25)
    assert profile.body.reach_fraction == 0.99
    assert all(b.agent is None for b in design.bases)  # no agent widens a shipped design's frame
    new = frame_camera(design.render, design_framing(design))
    old = frame_camera(design.render, OLD_FRAMING)
    np.testing.assert_allclose(_camera_values(new), _camera_values(old), rtol=0, atol=1e-9)
    assert new.fingerprint() == old.fingerprint()  # the manifest's render.framing is unchanged
    anim = pose_animation()
    assert clip_key(anim, design.render, new) == _old_key(anim, design.render)


def test_framing_takes_the_profile_factors_and_an_agents_own() -> None:
    paper = load_profile("paper-2005")
    base = framing_for(paper)
    assert base.reach_fraction == paper.body.reach_fraction
    assert (1.0 + 1.3, 1.0 + 0.6, 1.0 + 0.25) in base.scales  # spc = +1
    assert (1.0 - 0.7, 1.0 - 0.25, 1.0 - 0.25) in base.scales  # spc = -1
    # exuberant sets f_v = 0.8 for spc >= 0 (the profile's 0.6 otherwise)
    exuberant = framing_for(paper, [load_agent(ROOT / "examples" / "agents" / "exuberant.toml")])
    assert (1.0 + 1.3, 1.0 + 0.8, 1.0 + 0.25) in exuberant.scales
    assert set(base.scales) < set(exuberant.scales)
    # an agent that sets no factor frames like the profile
    generic = framing_for(paper, [load_agent(ROOT / "examples" / "agents" / "generic.toml")])
    assert generic.scales == base.scales


def test_an_agent_with_wider_factors_widens_the_frame_and_the_cache_key_names_it() -> None:
    s = RenderSettings(width=320, height=240)
    paper = load_profile("paper-2005")
    exuberant = load_agent(ROOT / "examples" / "agents" / "exuberant.toml")
    f = framing_for(paper, [exuberant])
    cam, old = frame_camera(s, f), frame_camera(s, framing_for(paper))
    assert cam.distance > old.distance and cam.box[1][1] > old.box[1][1]  # taller space, further
    # every sector corner at the agent's spc = +1 stays in frame; the profile-only camera's box,
    # the space it guarantees, does not hold those wrists with a hand above them
    pts = gesture_space_points(f)
    uv = cam.project(pts, s.width, s.height)
    assert ((uv >= 0) & (uv <= [s.width, s.height])).all()
    assert pts[:, 1].max() + HAND_REACH > old.box[1][1]
    anim = pose_animation()
    assert clip_key(anim, s, cam) != clip_key(anim, s, old) == _old_key(anim, s)


def test_a_design_with_an_agent_base_frames_for_that_agent(tmp_path: Path) -> None:
    body = TINY.format(gesture="beat_down") + (
        f'\n[[bases]]\nid = "g2"\ngesture = "beat_down"\n'
        f'agent = "{ROOT / "examples" / "agents" / "exuberant.toml"}"\n')
    design = load_design(write_design(tmp_path / "agent.toml", body))
    f = design_framing(design)
    assert (1.0 + 1.3, 1.0 + 0.8, 1.0 + 0.25) in f.scales


def test_framing_rejects_nonsense() -> None:
    with pytest.raises(ValueError, match="reach_fraction"):
        Framing(((1.0, 1.0, 1.0),), 0.0)
    with pytest.raises(ValueError, match="scaling"):
        Framing((), 0.99)
