"""Analytic arm IK with swivel: checked through the real skeleton's forward kinematics."""

from __future__ import annotations

import math
from functools import partial

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from synthesis import ik
from synthesis.animation import Animation
from synthesis.profiles import load_profile
from synthesis.skeleton import FOREARM_LENGTH, UPPER_ARM_LENGTH, default_skeleton

SKEL = default_skeleton()
REACH = UPPER_ARM_LENGTH + FOREARM_LENGTH
PREFIX = {"right": "r", "left": "l"}
# The reach limit is a profile constant: the solver takes it from the caller.
FRAC = load_profile("paper-2005").body.reach_fraction
solve_arm = partial(ik.solve_arm, reach_fraction=FRAC)


def shoulder_of(side: str) -> np.ndarray:
    return SKEL.rest_positions()[SKEL.index[f"{PREFIX[side]}_shoulder"]]


def random_goals(side: str, n: int, seed: int, lo: float = 0.3, hi: float = 0.95):
    """Reachable goals all around the shoulder (distance between lo and hi of the arm length)."""
    rng = np.random.default_rng(seed)
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    dist = rng.uniform(lo, hi, n) * REACH
    return shoulder_of(side) + d * dist[:, None], rng.uniform(-1.5, 1.5, n)


def animation_of(poses: dict[str, ik.ArmPose], n: int) -> Animation:
    rot = np.broadcast_to(np.eye(3), (n, len(SKEL), 3, 3)).copy()
    for side, pose in poses.items():
        rot[:, SKEL.index[f"{PREFIX[side]}_shoulder"]] = pose.shoulder_local
        rot[:, SKEL.index[f"{PREFIX[side]}_elbow"]] = pose.elbow_local
    return Animation(rotations=rot, root_positions=np.zeros((n, 3)), skeleton=SKEL)


def test_forward_kinematics_reaches_reachable_goals_for_both_arms() -> None:
    n = 2000
    goals = {s: random_goals(s, n, seed=i) for i, s in enumerate(("right", "left"))}
    poses = {s: solve_arm(shoulder_of(s), g, th, s) for s, (g, th) in goals.items()}
    anim = animation_of(poses, n)
    for side, (g, _) in goals.items():
        p = PREFIX[side]
        assert not poses[side].clamped.any()
        np.testing.assert_allclose(anim.joint_positions(f"{p}_wrist"), g, atol=1e-6, rtol=0)
        np.testing.assert_allclose(anim.joint_positions(f"{p}_elbow"), poses[side].elbow,
                                   atol=1e-9, rtol=0)


def test_segment_lengths_are_constant_across_frames() -> None:
    n = 1500
    goals = {s: random_goals(s, n, seed=10 + i, lo=0.0, hi=1.6) for i, s in enumerate(("right", "left"))}
    anim = animation_of({s: solve_arm(shoulder_of(s), g, th, s) for s, (g, th) in goals.items()}, n)
    for p in ("r", "l"):
        sh, el, wr = (anim.joint_positions(f"{p}_{j}") for j in ("shoulder", "elbow", "wrist"))
        np.testing.assert_allclose(np.linalg.norm(el - sh, axis=1), UPPER_ARM_LENGTH, atol=1e-12)
        np.testing.assert_allclose(np.linalg.norm(wr - el, axis=1), FOREARM_LENGTH, atol=1e-12)


@pytest.mark.parametrize("side", ["right", "left"])
def test_swivel_recovered_from_the_pose(side: str) -> None:
    goals, theta = random_goals(side, 3000, seed=21)
    pose = solve_arm(shoulder_of(side), goals, theta, side)
    anim = animation_of({side: pose}, len(goals))
    p = PREFIX[side]
    got = ik.swivel_from_pose(
        anim.joint_positions(f"{p}_shoulder")[0],
        anim.joint_positions(f"{p}_elbow"),
        anim.joint_positions(f"{p}_wrist"),
        side,
    )
    np.testing.assert_allclose(got, theta, atol=1e-7)


def test_hand_computed_3_4_5_arm() -> None:
    # upper 0.3, forearm 0.4, goal 0.5 straight ahead: right angle at the elbow; circle centre
    # 0.18 along the axis, radius 0.24. theta = 0: elbow straight below the centre; theta = pi/2:
    # outward, i.e. -x for the right arm and +x for the left.
    s = np.array([0.1, 1.0, -0.2])
    goal = s + [0.0, 0.0, 0.5]
    for side, out in (("right", -1.0), ("left", 1.0)):
        pose = solve_arm(s, [goal, goal], [0.0, math.pi / 2], side, upper=0.3, fore=0.4,
                            reach_fraction=1.0)
        np.testing.assert_allclose(pose.elbow[0], s + [0.0, -0.24, 0.18], atol=1e-12)
        np.testing.assert_allclose(pose.elbow[1], s + [out * 0.24, 0.0, 0.18], atol=1e-12)
        np.testing.assert_allclose(pose.flexion, math.pi / 2, atol=1e-12)


@pytest.mark.parametrize("side", ["right", "left"])
def test_theta_zero_is_the_lowest_elbow_and_positive_theta_swings_outward(side: str) -> None:
    s = shoulder_of(side)
    out = -1.0 if side == "right" else 1.0
    rng = np.random.default_rng(5)
    for _ in range(50):
        # goals in front of the shoulder, away from the vertical (where the lowest point is defined)
        goal = s + [rng.uniform(-0.3, 0.3), rng.uniform(-0.25, 0.2), rng.uniform(0.2, 0.45)]
        thetas = np.linspace(-math.pi, math.pi, 721)
        pose = solve_arm(s, np.tile(goal, (thetas.size, 1)), thetas, side)
        assert abs(thetas[np.argmin(pose.elbow[:, 1])]) < 1e-9
        small = solve_arm(s, [goal, goal], [0.0, 0.2], side).elbow
        assert out * (small[1, 0] - small[0, 0]) > 0.0  # outward
        assert small[1, 1] > small[0, 1]  # and up


def test_unreachable_goals_are_clamped_along_the_shoulder_goal_line() -> None:
    s = shoulder_of("right")
    far = s + np.array([[0.0, 0.0, 2.0], [-3.0, 4.0, 0.0], [0.0, -0.573, 0.0]])
    pose = solve_arm(s, far, np.zeros(3), "right")
    assert pose.clamped.all()
    # hand-computed: 0.99 * (0.303 + 0.270) = 0.56727 m from the shoulder, same direction
    expected = s + (far - s) / np.linalg.norm(far - s, axis=1, keepdims=True) * 0.56727
    np.testing.assert_allclose(pose.wrist, expected, atol=1e-12)
    anim = animation_of({"right": pose}, 3)
    np.testing.assert_allclose(anim.joint_positions("r_wrist"), expected, atol=1e-9)


def test_goals_too_close_or_at_the_shoulder_never_give_nan() -> None:
    s = shoulder_of("left")
    close = s + np.array([[0.0, 0.0, 0.0], [0.01, 0.0, 0.0], [0.0, 1e-14, 0.0], [0.0, 0.0, -0.05]])
    pose = solve_arm(s, close, np.array([0.0, 1.0, -2.0, 3.0]), "left")
    lo, _ = ik.reach_limits(FRAC)
    # hand-computed minimum: elbow flexed 150 deg, |s-w|^2 = l1^2 + l2^2 - 2 l1 l2 cos 30 deg
    assert lo == pytest.approx(math.sqrt(0.303**2 + 0.270**2 - 2 * 0.303 * 0.270 * math.cos(math.pi / 6)))
    assert np.isfinite(pose.elbow).all() and np.isfinite(pose.shoulder_local).all()
    np.testing.assert_allclose(np.linalg.norm(pose.wrist - s, axis=1), lo, atol=1e-12)
    np.testing.assert_allclose(pose.wrist[0], s + [0.0, -lo, 0.0], atol=1e-12)  # no line: below
    np.testing.assert_allclose(pose.wrist[1], s + [lo, 0.0, 0.0], atol=1e-12)  # pushed out
    assert pose.flexion.max() == pytest.approx(ik.MAX_ELBOW_FLEXION)


def test_near_vertical_arms_are_continuous_and_finite() -> None:
    # A wrist sweeping through straight below / above the shoulder, from slightly behind to far in
    # front and from far inward to far outward: no jump in the elbow. (The one unavoidable
    # singular direction lies about 20 deg *behind* the vertical, see docs/motion.md.)
    s = shoulder_of("right")
    fwd = np.linspace(-0.2, 0.6, 801)
    side = np.linspace(-0.6, 0.6, 1201)
    zero = np.zeros_like
    for sign in (-1.0, 1.0):
        for goals in (
            s + 0.5 * np.column_stack([zero(fwd), sign * np.cos(fwd), np.sin(fwd)]),
            s + 0.5 * np.column_stack([np.sin(side), sign * np.cos(side), zero(side)]),
        ):
            pose = solve_arm(s, goals, np.full(len(goals), 0.35), "right")
            assert np.isfinite(pose.elbow).all()
            assert np.linalg.norm(np.diff(pose.elbow, axis=0), axis=1).max() < 2e-3


def test_elbow_is_a_single_axis_hinge() -> None:
    goals, theta = random_goals("right", 500, seed=3)
    pose = solve_arm(shoulder_of("right"), goals, theta, "right")
    r = pose.elbow_local
    np.testing.assert_allclose(r @ ik.ELBOW_AXIS, np.tile(ik.ELBOW_AXIS, (500, 1)), atol=1e-12)
    np.testing.assert_allclose(np.swapaxes(r, 1, 2) @ r, np.tile(np.eye(3), (500, 1, 1)),
                               atol=1e-12)
    # the hinge angle is the elbow flexion: pi minus the interior angle of the arm triangle
    cos_angle = (np.trace(r, axis1=1, axis2=2) - 1) / 2
    np.testing.assert_allclose(np.arccos(np.clip(cos_angle, -1, 1)), pose.flexion, atol=1e-7)


def test_shoulder_rotations_are_proper() -> None:
    goals, theta = random_goals("left", 500, seed=4, lo=0.0, hi=1.5)
    r = solve_arm(shoulder_of("left"), goals, theta, "left").shoulder_local
    np.testing.assert_allclose(np.linalg.det(r), 1.0, atol=1e-12)
    np.testing.assert_allclose(np.swapaxes(r, 1, 2) @ r, np.tile(np.eye(3), (500, 1, 1)),
                               atol=1e-12)


def test_bad_arguments() -> None:
    s = shoulder_of("right")
    with pytest.raises(ValueError, match="side"):
        solve_arm(s, [[0.0, 0.0, 0.3]], [0.0], "middle")
    with pytest.raises(ValueError, match="finite"):
        solve_arm(s, [[np.nan, 0.0, 0.3]], [0.0], "right")
    with pytest.raises(ValueError, match="reach_fraction"):
        solve_arm(s, [[0.0, 0.0, 0.3]], [0.0], "right", reach_fraction=1.5)


def test_axis_rotation_by_hand() -> None:
    r = ik.axis_rotation(np.array([0.0, 0.0, 1.0]), np.array([math.pi / 2]))[0]
    np.testing.assert_allclose(r @ [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], atol=1e-15)


@settings(max_examples=200, deadline=None)
@given(
    side=st.sampled_from(["right", "left"]),
    goal=st.tuples(*(st.floats(-2.0, 2.0, allow_nan=False) for _ in range(3))),
    theta=st.floats(-2 * math.pi, 2 * math.pi, allow_nan=False),
)
def test_any_goal_gives_a_valid_arm_that_fk_confirms(side, goal, theta) -> None:
    s = shoulder_of(side)
    pose = solve_arm(s, np.asarray([goal]) + s, [theta], side)
    anim = animation_of({side: pose}, 1)
    p = PREFIX[side]
    lo, hi = ik.reach_limits(FRAC)
    d = float(np.linalg.norm(pose.wrist[0] - s))
    assert lo - 1e-12 <= d <= hi + 1e-12
    np.testing.assert_allclose(anim.joint_positions(f"{p}_wrist")[0], pose.wrist[0], atol=1e-6)
    if not pose.clamped[0]:
        np.testing.assert_allclose(pose.wrist[0], np.asarray(goal) + s, atol=1e-12)


def test_left_arm_is_the_mirror_image_of_the_right() -> None:
    # mirrored shoulder and goals with the same swivel give mirrored joints and rotations M R M,
    # so "both"-handed gestures are symmetric and the exporters can mirror one convention
    mirror = np.diag([-1.0, 1.0, 1.0])
    goals, theta = random_goals("right", 300, seed=8)
    s = shoulder_of("right")
    r = solve_arm(s, goals, theta, "right")
    left = solve_arm(s @ mirror, goals @ mirror, theta, "left")
    np.testing.assert_allclose(left.elbow, r.elbow @ mirror, atol=1e-12)
    np.testing.assert_allclose(left.shoulder_local, mirror @ r.shoulder_local @ mirror, atol=1e-12)
    np.testing.assert_allclose(left.elbow_local, mirror @ r.elbow_local @ mirror, atol=1e-12)
