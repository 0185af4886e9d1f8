"""MPEG-4 BAP text export (GRETA format): layout, the BAP id mapping, and a parse-back round trip."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from synthesis import Animation, rest_animation
from synthesis.api import synthesize_gesture
from synthesis.export import bap as bap_mod
from synthesis.export import read_bap, write_bap
from synthesis.rotations import axis_angle_matrix, rotation_angle


def posed(**joint_rot: np.ndarray) -> Animation:
    """Rest pose (5 frames) with the given constant local rotations."""
    base = rest_animation(0.16)
    rot = base.rotations.copy()
    for name, m in joint_rot.items():
        rot[:, base.skeleton.index[name]] = m
    return Animation(rot, base.root_positions, skeleton=base.skeleton)


def values_of(path: Path) -> dict[int, int]:
    """BAP id -> value of the first frame, straight from the text (no reader involved)."""
    lines = path.read_text().splitlines()
    mask = [int(b) for b in lines[1].split()]
    vals = [int(v) for v in lines[2].split()[1:]]
    ids = [i + 1 for i, b in enumerate(mask) if b]
    return dict(zip(ids, vals, strict=True))


def test_layout_header_mask_and_values(tmp_path: Path) -> None:
    a = synthesize_gesture("beat_both")
    path = write_bap(a, tmp_path / "beat.bap")
    lines = path.read_text().splitlines()
    assert lines[0] == f"3.1 beat 25 {a.n_frames}"
    assert len(lines) == 1 + 2 * a.n_frames
    for f in range(a.n_frames):
        mask = lines[1 + 2 * f].split()
        assert len(mask) == 296 and set(mask) <= {"0", "1"}
        vals = lines[2 + 2 * f].split()
        assert int(vals[0]) == f
        assert len(vals) - 1 == mask.count("1")
    old = write_bap(a, tmp_path / "old.bap", n_baps=186).read_text().splitlines()
    assert old[0].startswith("2.1 ") and len(old[1].split()) == 186


@pytest.mark.parametrize(
    ("joint", "axis", "angle", "bap_id", "value"),
    [
        # Right shoulder flexion (arm forward = rotation about -x): BAP 33 r_shoulder_flexion.
        ("r_shoulder", (-1, 0, 0), 0.5, 33, 50000),
        # Left shoulder flexion: same anatomical sign after mirroring, BAP 32.
        ("l_shoulder", (-1, 0, 0), 0.5, 32, 50000),
        # Right abduction outward (toward -x: about -z): BAP 35 r_shoulder_abduct.
        ("r_shoulder", (0, 0, -1), 0.25, 35, 25000),
        # Left abduction outward (toward +x: about +z): BAP 34 l_shoulder_abduct, positive too.
        ("l_shoulder", (0, 0, 1), 0.25, 34, 25000),
        # Humeral twist about the vertical upper-arm axis: BAP 37 r_shoulder_twisting.
        ("r_shoulder", (0, 1, 0), 0.3, 37, 30000),
        # Elbow flexion (forearm forward): BAP 39 r_elbow_flexion.
        ("r_elbow", (-1, 0, 0), 1.2, 39, 120000),
        # Wrist flexion toward the palm (right palm faces +x: about +z): BAP 43.
        ("r_wrist", (0, 0, 1), 0.4, 43, 40000),
        # Index MCP flexion about its flexion axis: BAP 162 r_index1_flexion.
        ("r_index1", (0, 0, 1), 1.0, 162, 100000),
        # Left pinky middle joint: l_pinky2_flexion = 131 (left flex axis is -z).
        ("l_pinky2", (0, 0, -1), 0.7, 131, 70000),
        # Head nod forward (about +x): skullbase_tilt = 50.
        ("head", (1, 0, 0), 0.2, 50, 20000),
    ],
)
def test_known_rotations_map_to_standard_bap_ids(tmp_path: Path, joint: str, axis: tuple,
                                                 angle: float, bap_id: int, value: int) -> None:
    a = posed(**{joint: axis_angle_matrix(np.array(axis, dtype=float), angle)})
    vals = values_of(write_bap(a, tmp_path / "k.bap"))
    assert vals[bap_id] == value
    others = {k: v for k, v in vals.items() if k != bap_id}
    assert max(abs(v) for v in others.values()) <= 1  # nothing else moves (rounding only)


def test_thumb_flexion_uses_its_own_tilted_axis(tmp_path: Path) -> None:
    skel = rest_animation(0.0).skeleton
    ax = np.array(skel["r_thumb2"].flex_axis)
    vals = values_of(write_bap(posed(r_thumb2=axis_angle_matrix(ax, 0.6)), tmp_path / "t.bap"))
    assert vals[178] == 60000  # r_thumb2_flexion


def test_unmasked_baps_are_never_written(tmp_path: Path) -> None:
    vals = values_of(write_bap(rest_animation(0.1), tmp_path / "r.bap"))
    assert all(v == 0 for v in vals.values())
    assert min(vals) >= 1 and max(vals) <= 186  # no extension BAPs, no metacarpal F0 BAPs
    assert not {123, 124, 135, 136, 147, 148, 159, 160} & set(vals)


@pytest.fixture(scope="module", params=["round_object", "wave_hello", "thumbs_up"])
def anim(request: pytest.FixtureRequest) -> Animation:
    return synthesize_gesture(request.param, {"spc": 0.7, "pwr": 0.6})


def test_parse_back_recovers_angles_and_pose(anim: Animation, tmp_path: Path) -> None:
    path = write_bap(anim, tmp_path / "a.bap")
    parsed = read_bap(path)
    assert parsed.fps == 25 and parsed.n_baps == 296 and parsed.masks.shape == (anim.n_frames, 296)
    want = bap_mod.bap_angles(anim)
    got = parsed.angles()
    assert set(got) == set(want)
    for i in want:
        assert np.abs(got[i] - want[i]).max() <= 0.5e-5 + 1e-12  # integer rounding of 1e-5 rad
    back = parsed.to_animation()
    # Rebuilt joint orientations and positions agree up to the rounding (a few 1e-5 rad).
    err = rotation_angle(np.swapaxes(back.global_rotations, -1, -2) @ anim.global_rotations)
    assert err.max() < 1e-4
    assert np.abs(back.global_positions - anim.global_positions).max() < 5e-5


def test_round_trip_of_arbitrary_arm_rotations(tmp_path: Path) -> None:
    # Elbows with all three rotation components (not a pure hinge) are still exact, because the
    # elbow's first twist is carried by the shoulder.
    rng = np.random.default_rng(7)
    base = rest_animation(1.0)
    rot = base.rotations.copy()
    from scipy.spatial.transform import Rotation

    for name in ("r_shoulder", "r_elbow", "r_wrist", "l_shoulder", "l_elbow", "l_wrist",
                 "r_index1", "l_thumb1", "chest", "head"):
        rot[:, base.skeleton.index[name]] = Rotation.random(base.n_frames, rng).as_matrix()
    a = Animation(rot, base.root_positions, skeleton=base.skeleton)
    back = read_bap(write_bap(a, tmp_path / "r.bap")).to_animation()
    err = rotation_angle(np.swapaxes(back.global_rotations, -1, -2) @ a.global_rotations)
    names = [n for n in a.skeleton.names if n[2:] in ("wrist", "elbow") or n == "head"]
    idx = [a.skeleton.index[n] for n in names]
    assert err[:, idx].max() < 1e-4
    assert np.abs(back.global_positions - a.global_positions)[:, idx].max() < 5e-5


@pytest.mark.parametrize(
    ("mutate", "message"),
    [
        (lambda ls: ["3.1 x 25"] + ls[1:], "header must be"),
        (lambda ls: ls[:1] + [ls[1] + " 0"] + ls[2:], "mask has 297 entries"),
        (lambda ls: ls[:1] + [ls[1].replace("0", "2", 1)] + ls[2:], "only 0 and 1"),
        (lambda ls: ls[:2] + [ls[2] + " 5"] + ls[3:], "values for"),
        (lambda ls: ls[:2] + [ls[2].replace(" ", " x", 1)] + ls[3:], "integers"),
        (lambda ls: ls[:2] + ["7" + ls[2][1:]] + ls[3:], "frame index 0"),
        (lambda ls: ls[:-2], "expected 5 frames"),
    ],
)
def test_malformed_bap(tmp_path: Path, mutate, message: str) -> None:
    good = write_bap(rest_animation(0.16), tmp_path / "g.bap").read_text().splitlines()
    bad = tmp_path / "bad.bap"
    bad.write_text("\n".join(mutate(good)) + "\n")
    with pytest.raises(ValueError, match=message) as exc:
        read_bap(bad)
    assert str(exc.value).startswith(str(bad))


def test_write_is_atomic_on_failure(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = tmp_path / "keep.bap"
    path.write_text("old")
    monkeypatch.setattr(bap_mod, "euler_from_matrix", lambda *a: (_ for _ in ()).throw(OSError()))
    with pytest.raises(OSError):
        write_bap(rest_animation(0.2), path)
    assert path.read_text() == "old" and os.listdir(tmp_path) == ["keep.bap"]


def test_gimbal_lock_poses_survive(tmp_path: Path) -> None:
    from synthesis.rotations import matrix_from_euler

    base = rest_animation(0.4)
    sk = base.skeleton
    ang = np.zeros((base.n_frames, 3))
    ang[:4] = [[0.3, np.pi / 2, 0.7], [1.0, -np.pi / 2, -0.2], [2.0, np.pi / 2 - 1e-9, 1.0],
               [3.1, -np.pi / 2 + 1e-7, 3.0]]
    rot = base.rotations.copy()
    for j in ("r_shoulder", "l_shoulder", "r_wrist", "l_wrist"):
        rot[:, sk.index[j]] = matrix_from_euler(ang, "XZY")  # abduction of exactly +-90 degrees
    a = Animation(rot, base.root_positions, skeleton=sk)
    back = read_bap(write_bap(a, tmp_path / "g.bap")).to_animation()
    assert np.abs(back.global_positions - a.global_positions).max() < 5e-5
