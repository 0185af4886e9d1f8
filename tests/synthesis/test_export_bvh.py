"""BVH export: read back by the independent parser bvhio and by our own reader."""

from __future__ import annotations

import os
from pathlib import Path

import bvhio
import numpy as np
import pytest

from synthesis import Animation, rest_animation
from synthesis.api import synthesize_gesture
from synthesis.export import bvh as bvh_mod
from synthesis.export import read_animation, read_bvh, write_bvh
from synthesis.rotations import axis_angle_matrix, matrix_from_euler


def handmade() -> Animation:
    """Every kind of channel moves: root translation, torso, both arms in 3 axes, fingers."""
    base = rest_animation(2.0)
    sk, t = base.skeleton, base.times
    rot = base.rotations.copy()
    rot[:, sk.index["pelvis"]] = matrix_from_euler(np.stack([0.1 * t, 0.05 * t, -0.1 * t], 1), "XYZ")
    rot[:, sk.index["chest"]] = matrix_from_euler(np.stack([0.2 * np.sin(t), 0 * t, 0 * t], 1), "YXZ")
    rot[:, sk.index["r_shoulder"]] = matrix_from_euler(
        np.stack([-1.2 * np.sin(t), 0.3 * t, -0.8 * t], 1), "XYZ")
    rot[:, sk.index["r_elbow"]] = matrix_from_euler(np.stack([-1.1 * t, 0.2 * t, 0 * t], 1), "XYZ")
    rot[:, sk.index["l_shoulder"]] = matrix_from_euler(
        np.stack([0.8 * t, 0.2 * t, -0.9 * t], 1), "ZYX")
    rot[:, sk.index["l_wrist"]] = matrix_from_euler(np.stack([0.4 * t, -0.3 * t, 0.2 * t], 1), "XZY")
    for name in sk.finger_joint_names("right"):
        j = sk[name]
        rot[:, sk.index[name]] = axis_angle_matrix(j.flex_axis, 0.5 * t * j.fist_flexion)
    root = np.stack([0.05 * t, 0.02 * np.sin(3 * t), -0.03 * t], 1)
    return Animation(rot, root, skeleton=sk)


@pytest.fixture(scope="module", params=["handmade", "round_object", "beat_both"])
def anim(request: pytest.FixtureRequest) -> Animation:
    if request.param == "handmade":
        return handmade()
    return synthesize_gesture(request.param, {"spc": 0.8, "pwr": 0.5})


def bvhio_world_positions(path: Path, names: tuple[str, ...]) -> np.ndarray:
    """(N, J, 3) metres: every frame's world joint positions as bvhio computes them."""
    root = bvhio.readAsHierarchy(str(path))
    joints = {j.Name: j for j, _, _ in root.layout()}
    assert set(joints) == set(names)
    n = len(root.Keyframes)
    out = np.zeros((n, len(names), 3))
    for f in range(n):
        root.loadPose(f)
        for k, nm in enumerate(names):
            out[f, k] = np.array(joints[nm].PositionWorld) / 100.0
    return out


def test_bvhio_reads_back_world_positions(anim: Animation, tmp_path: Path) -> None:
    path = write_bvh(anim, tmp_path / "a.bvh")
    world = bvhio_world_positions(path, anim.skeleton.names)
    assert world.shape == anim.global_positions.shape
    assert np.abs(world - anim.global_positions).max() < 1e-4


def test_own_reader_round_trip(anim: Animation, tmp_path: Path) -> None:
    path = write_bvh(anim, tmp_path / "a.bvh")
    back = read_bvh(path)
    assert back.skeleton is anim.skeleton  # recognised as gesturelab's skeleton
    assert back.fps == pytest.approx(anim.fps)
    assert back.n_frames == anim.n_frames
    assert np.abs(back.global_positions - anim.global_positions).max() < 1e-6
    assert read_animation(path).n_frames == anim.n_frames


def test_layout_units_and_channels(tmp_path: Path) -> None:
    a = handmade()
    text = write_bvh(a, tmp_path / "a.bvh").read_text()
    lines = [ln.strip() for ln in text.splitlines()]
    assert lines[0] == "HIERARCHY" and lines[1] == "ROOT pelvis"
    chans = [ln for ln in lines if ln.startswith("CHANNELS")]
    assert chans[0] == "CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation"
    assert all(c == "CHANNELS 3 Zrotation Xrotation Yrotation" for c in chans[1:])
    assert len(chans) == len(a.skeleton)
    leaves = len(a.skeleton) - len(set(int(p) for p in a.skeleton.parents if p >= 0))
    assert lines.count("End Site") == leaves == 11  # head + 2 x 5 finger tips
    # Offsets in centimetres: the upper arm (r_elbow) is 30.3 cm.
    i = lines.index("JOINT r_elbow")
    assert lines[i + 2] == "OFFSET 0.000000 -30.300000 0.000000"
    assert f"Frames: {a.n_frames}" in lines and "Frame Time: 0.04000000" in lines
    first = lines[lines.index("Frame Time: 0.04000000") + 1].split()
    assert len(first) == 6 + 3 * (len(a.skeleton) - 1)


def test_known_angle_in_degrees(tmp_path: Path) -> None:
    # A single 30 degree rotation about x of the right elbow shows up as Xrotation = 30.
    base = rest_animation(0.2)
    rot = base.rotations.copy()
    rot[:, base.skeleton.index["r_elbow"]] = matrix_from_euler(
        np.tile([np.radians(30), 0, 0], (base.n_frames, 1)), "XYZ")
    a = Animation(rot, base.root_positions, skeleton=base.skeleton)
    text = write_bvh(a, tmp_path / "k.bvh").read_text().splitlines()
    order = [ln.split()[1] for ln in text if ln.strip().startswith(("ROOT", "JOINT"))]
    values = np.array(text[-1].split(), dtype=float)
    k = 6 + 3 * (order.index("r_elbow") - 1)
    assert values[k : k + 3] == pytest.approx([0.0, 30.0, 0.0], abs=1e-6)  # Z X Y
    assert np.abs(np.delete(values, [k, k + 1, k + 2])).max() < 1e-9


def test_write_is_atomic_on_failure(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = tmp_path / "keep.bvh"
    path.write_text("old content")

    def boom(*args: object, **kwargs: object) -> None:
        raise RuntimeError("disk full (simulated)")

    monkeypatch.setattr(bvh_mod, "euler_from_matrix", boom)
    with pytest.raises(RuntimeError):
        write_bvh(handmade(), path)
    assert path.read_text() == "old content"
    assert os.listdir(tmp_path) == ["keep.bvh"]


@pytest.mark.parametrize(
    ("mutate", "message"),
    [
        (lambda s: s.replace("HIERARCHY", "HIERARCHIE", 1), "expected 'HIERARCHY'"),
        (lambda s: s.replace("CHANNELS 3 Zrotation", "CHANNELS 3 Wrotation", 1), "unknown channel"),
        (lambda s: s.rsplit("\n", 2)[0] + "\n", "MOTION has"),
        (lambda s: s.replace("Frame Time: 0.04000000", "Frame Time: -1", 1), "positive"),
        (lambda s: s[: s.rindex(" ")] + " abc\n", "not a number"),
    ],
)
def test_malformed_bvh_names_file_and_line(tmp_path: Path, mutate, message: str) -> None:
    good = write_bvh(rest_animation(0.2), tmp_path / "good.bvh").read_text()
    bad = tmp_path / "bad.bvh"
    bad.write_text(mutate(good))
    with pytest.raises(ValueError, match=message) as exc:
        read_bvh(bad)
    assert str(bad) in str(exc.value)
    assert ":" in str(exc.value).replace(str(bad), "", 1)[:8]  # ":<line>:" follows the path


def test_gimbal_lock_poses_survive(tmp_path: Path) -> None:
    # Xrotation = +-90 degrees makes Z and Y rotate about the same axis; any split of the two
    # angles is a valid answer, but the pose must come back exactly.
    base = rest_animation(0.4)
    sk = base.skeleton
    ang = np.zeros((base.n_frames, 3))
    ang[:6] = [[0.3, np.pi / 2, 0.7], [1.0, -np.pi / 2, -0.2], [0, np.pi / 2, 0],
               [2.0, np.pi / 2 - 1e-9, 1.0], [0.1, 0.2, 0.3], [3.1, -np.pi / 2 + 1e-7, 3.0]]
    rot = base.rotations.copy()
    for j in ("r_shoulder", "l_elbow", "r_wrist", "chest"):
        rot[:, sk.index[j]] = matrix_from_euler(ang, "ZXY")
    a = Animation(rot, base.root_positions, skeleton=sk)
    path = write_bvh(a, tmp_path / "g.bvh")
    assert np.abs(read_bvh(path).global_positions - a.global_positions).max() < 1e-6
    assert np.abs(bvhio_world_positions(path, sk.names) - a.global_positions).max() < 1e-4


def test_reader_accepts_a_foreign_hierarchy_and_channel_order(tmp_path: Path) -> None:
    # Two joints, Xrotation Yrotation Zrotation order, hand-computed world positions.
    text = """HIERARCHY
ROOT Hips
{
  OFFSET 0 100 0
  CHANNELS 6 Xposition Yposition Zposition Xrotation Yrotation Zrotation
  JOINT Arm
  {
    OFFSET 10 0 0
    CHANNELS 3 Xrotation Yrotation Zrotation
    End Site
    {
      OFFSET 0 -20 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.5
0 0 0 0 0 0 0 0 0
5 0 0 0 0 90 0 0 0
"""
    path = tmp_path / "foreign.bvh"
    path.write_text(text)
    a = read_bvh(path)
    assert a.skeleton.names == ("Hips", "Arm") and a.fps == 2.0
    # Frame 1: root at (5, 100, 0) cm, turned 90 degrees about z: the arm offset (10, 0, 0)
    # points along +y.
    assert a.global_positions[0, 1] == pytest.approx([0.10, 1.00, 0.0])
    assert a.global_positions[1, 0] == pytest.approx([0.05, 1.00, 0.0])
    assert a.global_positions[1, 1] == pytest.approx([0.05, 1.10, 0.0])


def test_random_rotations_of_every_joint(tmp_path: Path) -> None:
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(2005)
    base = rest_animation(0.4)
    n, j = base.n_frames, len(base.skeleton)
    rot = Rotation.random(n * j, rng).as_matrix().reshape(n, j, 3, 3)
    a = Animation(rot, rng.normal(0, 0.1, (n, 3)), skeleton=base.skeleton)
    path = write_bvh(a, tmp_path / "rand.bvh")
    assert np.abs(bvhio_world_positions(path, a.skeleton.names) - a.global_positions).max() < 1e-4
    assert np.abs(read_bvh(path).global_positions - a.global_positions).max() < 1e-6
