"""Hand shapes, the pwr blend toward fist / lax, and finger rotations read back by Animation."""

from __future__ import annotations

import numpy as np
import pytest

from synthesis import hands
from synthesis.animation import Animation
from synthesis.skeleton import default_skeleton
from synthesis.vocab import HAND_SHAPES

SKEL = default_skeleton()
# FINGER_JOINTS order: thumb 0-2, index 3-5, middle 6-8, ring 9-11, pinky 12-14
INDEX, OTHERS, THUMB = slice(3, 6), slice(6, 15), slice(0, 3)


def animation_with(poses: np.ndarray, side: str) -> Animation:
    n = len(poses)
    rot = np.broadcast_to(np.eye(3), (n, len(SKEL), 3, 3)).copy()
    idx = [SKEL.index[j] for j in SKEL.finger_joint_names(side)]
    rot[:, idx] = hands.finger_rotations(poses, side, SKEL)
    return Animation(rotations=rot, root_positions=np.zeros((n, 3)), skeleton=SKEL)


def test_every_vocabulary_shape_is_defined_with_15_angles() -> None:
    assert set(hands.SHAPES) == set(HAND_SHAPES)
    for name, pose in hands.SHAPES.items():
        assert pose.shape == (15,), name
        assert (pose >= 0).all() and (pose <= hands.FIST + 1e-12).all(), name


@pytest.mark.parametrize("side", ["right", "left"])
def test_fist_open_relaxed_closure_through_the_animation(side: str) -> None:
    fist = [SKEL[j].fist_flexion for j in SKEL.finger_joint_names(side)]
    np.testing.assert_array_equal(hands.SHAPES["fist"], fist)
    np.testing.assert_array_equal(hands.SHAPES["open"], np.zeros(15))
    names = ["open", "lax", "relaxed", "fist"]
    anim = animation_with(np.array([hands.SHAPES[n] for n in names]), side)
    c = anim.hand_closure(side)
    assert c[0] == pytest.approx(0.0, abs=1e-12)
    assert c[3] == pytest.approx(1.0, abs=1e-9)
    assert 0.0 < c[1] < c[2] < 1.0  # lax is slightly less flexed than relaxed
    assert c[1] > 0.5 * c[2]
    # finger_flexion reads each angle back
    np.testing.assert_allclose(anim.finger_flexion(side), np.array([hands.SHAPES[n] for n in names]),
                               atol=1e-7)


def test_point_and_thumbs_up() -> None:
    point = hands.SHAPES["point"]
    assert np.all(point[INDEX] == 0.0)
    np.testing.assert_array_equal(point[OTHERS], hands.FIST[OTHERS])
    up = hands.SHAPES["thumbs_up"]
    assert np.all(up[THUMB] == 0.0)
    np.testing.assert_array_equal(up[3:], hands.FIST[3:])


def test_pwr_blend_by_hand() -> None:
    relaxed, fist, lax = hands.SHAPES["relaxed"], hands.SHAPES["fist"], hands.SHAPES["lax"]
    np.testing.assert_allclose(hands.hand_pose("relaxed", 0.0), relaxed)
    np.testing.assert_allclose(hands.hand_pose("relaxed", 0.5), (relaxed + fist) / 2)
    np.testing.assert_allclose(hands.hand_pose("relaxed", 1.0), fist)
    np.testing.assert_allclose(hands.hand_pose("open", -1.0), lax)
    np.testing.assert_allclose(hands.hand_pose("point", -0.25), 0.75 * hands.SHAPES["point"] + 0.25 * lax)


def test_closure_rises_with_positive_blend_for_every_shape() -> None:
    b = np.linspace(0.0, 1.0, 11)
    for name in HAND_SHAPES:
        c = hands.closure(np.array([hands.hand_pose(name, x) for x in b]))
        assert np.all(np.diff(c) >= -1e-12), name
        assert c[-1] == pytest.approx(1.0)


def test_unknown_shape_and_bad_blend() -> None:
    with pytest.raises(ValueError, match="'claw'"):
        hands.hand_pose("claw")
    with pytest.raises(ValueError, match="blend"):
        hands.hand_pose("open", 1.5)
    with pytest.raises(ValueError, match="blend"):
        hands.hand_pose("open", float("nan"))


@pytest.mark.parametrize("side", ["right", "left"])
def test_fingers_rotate_about_their_flex_axes_and_curl_toward_the_palm(side: str) -> None:
    r = hands.finger_rotations(hands.SHAPES["fist"][None], side)[0]
    axes = np.array([SKEL[j].flex_axis for j in SKEL.finger_joint_names(side)])
    np.testing.assert_allclose(np.einsum("kij,kj->ki", r, axes), axes, atol=1e-12)
    # a flexed index fingertip moves toward the palm side (+x right hand, -x left hand)
    anim = animation_with(np.array([hands.SHAPES["open"], hands.SHAPES["fist"]]), side)
    p = "r" if side == "right" else "l"
    tip = anim.joint_positions(f"{p}_index3")
    palm = 1.0 if side == "right" else -1.0
    assert palm * (tip[1, 0] - tip[0, 0]) > 0.02
