"""GesturePlan -> Animation end to end, with hand-built plans (GesturePlan is the interface)."""

from __future__ import annotations

import math
from functools import partial

import numpy as np
import pytest

from synthesis import hands, ik, motion, palm, tcb
from synthesis.animation import RealisedGesture
from synthesis.motion import frame_times
from synthesis.plan import ArmKey, GesturePlan
from synthesis.profiles import load_profile
from synthesis.skeleton import FOREARM_LENGTH, UPPER_ARM_LENGTH, default_skeleton

SKEL = default_skeleton()
REST = SKEL.rest_positions()
PREFIX = {"right": "r", "left": "l"}
# The reach limit is a profile constant: the motion layer takes it from the caller.
FRAC = load_profile("paper-2005").body.reach_fraction
animate = partial(motion.animate, reach_fraction=FRAC)


def shoulder(side: str) -> np.ndarray:
    return REST[SKEL.index[f"{PREFIX[side]}_shoulder"]]


def rest_wrist(side: str) -> tuple[float, float, float]:
    w = REST[SKEL.index[f"{PREFIX[side]}_wrist"]]
    return (float(w[0]), float(w[1]), float(w[2]))


def key(t, wrist, swivel=0.35, palm_name="inward", shape="relaxed", blend=0.0, tcb_=(0, 0, 0),
        phase="stroke_start") -> ArmKey:
    return ArmKey(time=t, wrist=tuple(wrist), swivel=swivel, palm=palm_name, hand_shape=shape,
                  hand_blend=blend, tension=tcb_[0], continuity=tcb_[1], bias=tcb_[2], phase=phase)


def gesture_track(side: str, t0: float = 0.4) -> tuple[ArmKey, ...]:
    """rest -> ready -> stroke start (hold) -> stroke end -> hold -> rest, on one side."""
    m = -1.0 if side == "right" else 1.0
    s = shoulder(side)
    ready = s + [m * 0.05, -0.25, 0.30]
    start = s + [m * 0.10, -0.15, 0.35]
    end = s + [m * -0.05, -0.30, 0.30]
    return (
        key(t0, rest_wrist(side), 0.3, "inward", "relaxed", phase="rest"),
        key(t0 + 0.5, ready, 0.4, "down", "open", 0.0, (0.2, 0.0, 0.1), "preparation"),
        key(t0 + 0.9, start, 0.5, "down", "open", 0.0, (0.2, 0.0, 0.1), "pre_stroke_hold"),
        key(t0 + 1.2, end, 0.6, "up", "fist", 0.0, (0.5, -0.3, 0.5), "stroke_end"),
        key(t0 + 1.7, end + [0.0, 0.01, 0.0], 0.6, "up", "fist", 0.0, (0, 0, 0), "post_stroke_hold"),
        key(t0 + 2.5, rest_wrist(side), 0.3, "inward", "relaxed", phase="retraction"),
    )


def test_frames_cover_the_duration() -> None:
    np.testing.assert_allclose(frame_times(2.0, 25.0), np.arange(51) / 25.0)
    t = frame_times(1.01, 25.0)
    assert t[-1] >= 1.01 and t[-2] < 1.01
    assert frame_times(0.0, 25.0).tolist() == [0.0]
    anim = animate(GesturePlan(3.0, gesture_track("right"), ()), fps=50.0)
    assert anim.n_frames == 151 and anim.fps == 50.0
    np.testing.assert_allclose(anim.times, np.arange(151) / 50.0)


@pytest.mark.parametrize("side", ["right", "left"])
def test_wrist_hits_reachable_keys_and_holds_outside_them(side: str) -> None:
    track = gesture_track(side, t0=0.4)
    other = () if side == "right" else gesture_track("right")
    plan = GesturePlan(4.0, track if side == "right" else other, track if side == "left" else ())
    anim = animate(plan, fps=50.0)  # key times fall on frames at 50 fps
    p = PREFIX[side]
    wrist = anim.joint_positions(f"{p}_wrist")
    for k in track[1:-1]:  # the rest keys lie beyond 0.99 of the reach and are clamped
        i = int(round(k.time * 50))
        np.testing.assert_allclose(wrist[i], k.wrist, atol=1e-6)
    first = int(round(track[0].time * 50))
    last = int(round(track[-1].time * 50))
    assert np.ptp(wrist[: first + 1], axis=0).max() < 1e-12
    assert np.ptp(wrist[last:], axis=0).max() < 1e-12
    # the clamped rest key: straight below the shoulder at 0.99 of the arm length
    np.testing.assert_allclose(
        wrist[last], shoulder(side) + [0.0, -0.99 * (UPPER_ARM_LENGTH + FOREARM_LENGTH), 0.0],
        atol=1e-9,
    )


def test_wrist_path_between_keys_is_the_tcb_spline_through_ik() -> None:
    track = gesture_track("right")
    anim = animate(GesturePlan(3.5, track, ()))
    kt = np.array([k.time for k in track])
    # the rest keys lie out of reach: pulled back first, then splined, then clamped per frame
    keys, was = ik.clamp_reach(shoulder("right"), np.array([k.wrist for k in track]), FRAC)
    assert was[0] and was[-1] and not was[1:-1].any()
    goals = tcb.evaluate(kt, keys, np.array([(k.tension, k.continuity, k.bias) for k in track]),
                         anim.times)
    reached, _ = ik.clamp_reach(shoulder("right"), goals, FRAC)
    np.testing.assert_allclose(anim.joint_positions("r_wrist"), reached, atol=1e-6)


def test_swivel_and_segment_lengths_over_all_frames() -> None:
    plan = GesturePlan(3.5, gesture_track("right"), gesture_track("left", t0=0.2))
    anim = animate(plan)
    for side, p in PREFIX.items():
        track = plan.track(side)
        sh, el, wr = (anim.joint_positions(f"{p}_{j}") for j in ("shoulder", "elbow", "wrist"))
        np.testing.assert_allclose(np.linalg.norm(el - sh, axis=1), UPPER_ARM_LENGTH, atol=1e-12)
        np.testing.assert_allclose(np.linalg.norm(wr - el, axis=1), FOREARM_LENGTH, atol=1e-12)
        kt = np.array([k.time for k in track])
        params = np.array([(k.tension, k.continuity, k.bias) for k in track])
        want = tcb.evaluate(kt, np.array([k.swivel for k in track]), params, anim.times)
        got = ik.swivel_from_pose(sh[0], el, wr, side)
        np.testing.assert_allclose(got, want, atol=1e-7)


def test_unreachable_plan_gives_finite_motion() -> None:
    far = (key(0.0, (5.0, 5.0, 5.0)), key(0.5, (-5.0, 0.617, -0.06)), key(1.0, (-0.191, 0.617, -0.06)))
    anim = animate(GesturePlan(1.5, far, far), reach_fraction=0.9)
    for p in "rl":
        d = np.linalg.norm(anim.joint_positions(f"{p}_wrist") - anim.joint_positions(f"{p}_shoulder"),
                           axis=1)
        assert np.isfinite(d).all()
        assert d.max() <= 0.9 * (UPPER_ARM_LENGTH + FOREARM_LENGTH) + 1e-9


def palm_dot(forearm: np.ndarray, want: np.ndarray, side: str, twist, bend) -> np.ndarray:
    """Dot product of the palm normal with ``want`` for wrist angles (any shape)."""
    hand = forearm @ palm.wrist_rotation(np.ravel(twist), np.ravel(bend))
    return (palm.palm_normal(hand, side) @ want).reshape(np.shape(twist))


@pytest.mark.parametrize("side", ["right", "left"])
@pytest.mark.parametrize("palm_name", ["up", "down", "inward", "outward", "forward", "backward"])
@pytest.mark.parametrize("offset", [(0.0, -0.1, 0.4), (0.12, -0.3, 0.25), (-0.1, 0.2, 0.3)])
def test_palm_normal_is_as_close_as_the_wrist_limits_allow(side: str, palm_name: str, offset) -> None:
    m = -1.0 if side == "right" else 1.0
    goal = shoulder(side) + np.array([m * offset[0], offset[1], offset[2]])
    track = (key(0.0, goal, 0.4, palm_name, "open"),)
    anim = animate(GesturePlan(0.0, track if side == "right" else (), track if side == "left" else ()))
    p = PREFIX[side]
    forearm = anim.global_rotations[0, SKEL.index[f"{p}_elbow"]]
    hand = anim.joint_rotations(f"{p}_wrist")[0]
    want = palm.palm_direction(palm_name, side)
    got = float(palm.palm_normal(hand, side) @ want)
    # the hand stays within the bend limit of the forearm line
    assert float(hand[:, 1] @ forearm[:, 1]) >= math.cos(palm.BEND_LIMIT) - 1e-9
    # independent check: brute force over the allowed twist x bend rectangle never does better
    tw, be = np.meshgrid(np.linspace(-palm.TWIST_LIMIT, palm.TWIST_LIMIT, 401),
                         np.linspace(-palm.BEND_LIMIT, palm.BEND_LIMIT, 241))
    assert got >= palm_dot(forearm, want, side, tw, be).max() - 1e-9


@pytest.mark.parametrize("side", ["right", "left"])
@pytest.mark.parametrize(
    ("palm_name", "twist_deg", "bend_deg", "angle_deg"),
    [
        # forearm hanging straight down, rest frame (palm normal = inward):
        ("inward", 0.0, 0.0, 0.0),
        ("forward", -90.0, 0.0, 0.0),  # quarter turn about the forearm
        ("backward", 90.0, 0.0, 0.0),
        ("outward", 100.0, 0.0, 80.0),  # half a turn needed: the twist stops at its 100 deg limit
        # (a tie between +-100; broken the same way on both sides, so the hands mirror)
        ("down", 0.0, -60.0, 30.0),  # along the forearm: the bend stops at 60 deg, 30 deg short
        ("up", 0.0, 60.0, 30.0),
    ],
)
def test_wrist_angles_by_hand(side, palm_name, twist_deg, bend_deg, angle_deg) -> None:
    m = 1.0 if side == "right" else -1.0
    twist, bend = palm.wrist_angles(np.eye(3)[None], palm.palm_direction(palm_name, side)[None], side)
    assert math.degrees(twist[0]) == pytest.approx(m * twist_deg, abs=1e-9)
    assert math.degrees(bend[0]) == pytest.approx(m * bend_deg, abs=1e-9)
    dot = palm_dot(np.eye(3), palm.palm_direction(palm_name, side), side, twist, bend)[0]
    assert math.degrees(math.acos(min(1.0, dot))) == pytest.approx(angle_deg, abs=1e-6)


def test_palm_at_rest_is_the_rest_hand() -> None:
    # hanging arm, palm inward: the palm already faces the thigh, so the wrist stays at identity
    track = (key(0.0, rest_wrist("right"), 0.0, "inward", "open"),)
    anim = animate(GesturePlan(0.0, track, ()))
    np.testing.assert_allclose(anim.rotations[0, SKEL.index["r_wrist"]], np.eye(3), atol=1e-9)


def test_palm_turns_smoothly_between_keys() -> None:
    # sampled at 1 kHz, the wrist never jumps: the twist is continuous (no flip at any frame),
    # even through the plan's half-turn from palm down to palm up within a 0.3 s stroke
    anim = animate(GesturePlan(3.5, gesture_track("right"), ()), fps=1000.0)
    r = anim.rotations[:, SKEL.index["r_wrist"]]
    rel = np.einsum("nji,njk->nik", r[:-1], r[1:])
    step = np.arccos(np.clip((np.trace(rel, axis1=1, axis2=2) - 1) / 2, -1, 1))
    assert step.max() < math.radians(1.5)


def test_hand_shapes_at_keys_and_monotone_between() -> None:
    track = gesture_track("right")
    anim = animate(GesturePlan(3.5, track, ()), fps=50.0)
    c = anim.hand_closure("right")
    for k in track:
        i = int(round(k.time * 50))
        assert c[i] == pytest.approx(float(hands.closure(hands.hand_pose(k.hand_shape, k.hand_blend))),
                                     abs=1e-6)
    # open -> fist between keys 2 and 3: closure rises monotonically and stays in [0, 1]
    i2, i3 = (int(round(track[j].time * 50)) for j in (2, 3))
    assert np.all(np.diff(c[i2 : i3 + 1]) >= -1e-9)
    assert c.min() >= 0.0 and c.max() <= 1.0


def test_pwr_blend_reaches_the_animation() -> None:
    def closure_of(blend: float) -> float:
        track = (key(0.0, shoulder("right") + [0, -0.2, 0.3], shape="relaxed", blend=blend),)
        return float(animate(GesturePlan(0.0, track, ())).hand_closure("right")[0])

    values = [closure_of(b) for b in (-1.0, -0.5, 0.0, 0.5, 1.0)]
    assert values[0] < values[2] < values[3] < values[4] == pytest.approx(1.0)
    assert values[1] < values[2]


def test_torso_root_and_empty_arm_stay_at_rest_and_plan_data_is_copied() -> None:
    g = RealisedGesture("beat_down", "beat", "right", 1, {"start": 0.4, "end": 2.9})
    plan = GesturePlan(3.5, gesture_track("right"), (), gestures=(g,), meta={"profile": "paper-2005"})
    anim = animate(plan)
    assert anim.gestures == (g,) and anim.meta["profile"] == "paper-2005"
    np.testing.assert_array_equal(anim.root_positions, 0.0)
    for j in ("pelvis", "spine", "chest", "neck", "head", "l_shoulder", "l_elbow", "l_wrist"):
        np.testing.assert_array_equal(anim.rotations[:, SKEL.index[j]], np.broadcast_to(np.eye(3), (anim.n_frames, 3, 3)))
    np.testing.assert_allclose(anim.joint_positions("l_wrist"),
                               np.tile(REST[SKEL.index["l_wrist"]], (anim.n_frames, 1)), atol=1e-12)
    np.testing.assert_allclose(anim.finger_flexion("left"),
                               np.tile(hands.SHAPES["relaxed"], (anim.n_frames, 1)), atol=1e-7)


def test_same_plan_same_animation() -> None:
    plan = GesturePlan(3.5, gesture_track("right"), gesture_track("left"))
    np.testing.assert_array_equal(animate(plan).rotations, animate(plan).rotations)


@pytest.mark.parametrize(
    ("bad", "match"),
    [
        ({"palm": "sideways"}, r"right arm key 1 .*unknown palm 'sideways'"),
        ({"hand_shape": "claw"}, r"right arm key 1 .*unknown hand shape 'claw'"),
        ({"tension": 1.5}, r"right arm key 1 .*tension"),
        ({"hand_blend": -2.0}, r"right arm key 1 .*hand_blend"),
        ({"time": 0.2}, r"right arm key 1 .*strictly increasing"),
        ({"wrist": (0.0, math.nan, 0.3)}, r"right arm key 1 .*wrist"),
        ({"swivel": math.inf}, r"right arm key 1 .*swivel"),
    ],
)
def test_bad_keys_name_arm_key_and_field(bad: dict, match: str) -> None:
    track = list(gesture_track("right"))
    fields = {f: getattr(track[1], f) for f in ArmKey.__dataclass_fields__}
    fields.update(bad)
    track[1] = ArmKey(**fields)
    with pytest.raises(ValueError, match=match):
        animate(GesturePlan(3.5, tuple(track), ()))


def test_bad_rate_and_duration() -> None:
    with pytest.raises(ValueError, match="fps"):
        animate(GesturePlan(1.0, (), ()), fps=0.0)
    with pytest.raises(ValueError, match="duration"):
        animate(GesturePlan(-1.0, (), ()))
    with pytest.raises(ValueError, match="reach_fraction"):
        animate(GesturePlan(1.0, (), ()), reach_fraction=0.0)


@pytest.mark.parametrize("palm_name", ["up", "down", "inward", "outward", "forward", "backward"])
def test_palm_rotation_of_the_left_hand_mirrors_the_right(palm_name: str) -> None:
    mirror = np.diag([-1.0, 1.0, 1.0])
    rng = np.random.default_rng(2)
    s = shoulder("right")
    goals = s + rng.uniform([-0.3, -0.4, 0.0], [0.2, 0.2, 0.45], (100, 3))
    theta = rng.uniform(0.0, 1.2, 100)
    wrist = {}
    for side, m in (("right", np.eye(3)), ("left", mirror)):
        arm = ik.solve_arm(s @ m, goals @ m, theta, side, FRAC)
        d = np.tile(palm.palm_direction(palm_name, side), (100, 1))
        wrist[side] = palm.wrist_rotation(*palm.wrist_angles(arm.forearm_global, d, side))
    np.testing.assert_allclose(wrist["left"], mirror @ wrist["right"] @ mirror, atol=1e-12)


def test_arm_stays_at_rest_through_a_long_pause_between_gestures():
    """Rest keys pin the arm: a long rest between two movements is not a spline excursion."""
    from synthesis.plan import ArmKey, GesturePlan

    rest = (-0.2, 0.07, 0.05)
    out = (-0.35, 0.45, 0.35)

    def key(t: float, w: tuple[float, float, float], phase: str) -> ArmKey:
        return ArmKey(time=t, wrist=w, swivel=0.35, palm="inward", hand_shape="relaxed",
                      phase=phase)

    track = (
        key(0.0, rest, "rest"), key(0.6, out, "stroke_end"), key(1.2, rest, "rest"),
        key(9.0, rest, "preparation"), key(9.6, out, "stroke_end"), key(10.2, rest, "rest"),
    )

    anim = animate(GesturePlan(duration=10.5, right=track, left=()))
    w = anim.joint_positions("r_wrist")
    during_rest = (anim.times >= 1.2) & (anim.times <= 9.0)
    # the wrist sits where the IK puts the rest key for the whole pause
    assert np.abs(w[during_rest] - w[during_rest][0]).max() < 1e-9
