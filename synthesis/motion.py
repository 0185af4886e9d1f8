"""From a GesturePlan (timed key poses per arm) to an Animation (joint rotations per frame).

Per arm, vectorised over all frames at once:
1. wrist goal (xyz, unreachable keys pulled back inside reach first) and swivel: non-uniform
   Kochanek-Bartels splines with each key's tension, continuity and bias (synthesis.tcb, clamped
   ends: the arm leaves and reaches its held end poses at zero velocity);
2. analytic IK with swivel and reach clamp (synthesis.ik) -> shoulder and elbow local rotations;
3. palm: per key, the wrist twist / bend that turns the palm toward the named direction given the
   forearm at that key (synthesis.palm), interpolated between keys by a monotone cubic;
4. fingers: each key's hand pose (shape blended toward fist / lax, synthesis.hands), interpolated
   between keys by a monotone cubic (never overshoots a fist, a repeated pose is held exactly).
Before an arm's first key and after its last, the arm holds that key. An arm without keys stays in
the rest pose with a relaxed hand. Torso, neck and head stay at identity and the root does not
move, so two clips differ only in what their plans differ in (no idle motion).
"""

from __future__ import annotations

import math

import numpy as np

from . import hands, ik, palm, tcb
from .animation import Animation
from .plan import ArmKey, GesturePlan
from .skeleton import FOREARM_LENGTH, UPPER_ARM_LENGTH, Skeleton, default_skeleton
from .vocab import HAND_SHAPES, PALM_ORIENTATIONS

_PREFIX = {"right": "r", "left": "l"}


def frame_times(duration: float, fps: float) -> np.ndarray:
    """Frame times 0, 1/fps, ... up to the first frame at or after ``duration``."""
    if not (math.isfinite(fps) and fps > 0):
        raise ValueError(f"fps must be a positive number, got {fps!r}")
    if not (math.isfinite(duration) and duration >= 0):
        raise ValueError(f"plan duration must be a non-negative number of seconds, got {duration!r}")
    n = int(math.ceil(duration * fps - 1e-9)) + 1
    return np.arange(n, dtype=float) / fps


def _check_track(track: tuple[ArmKey, ...], arm: str) -> None:
    """Reject keys that would make nonsense motion, naming the arm, key and field."""
    prev = -math.inf
    for i, k in enumerate(track):
        where = f"{arm} arm key {i} (t = {k.time!r})"
        try:
            kt = float(k.time)
        except (TypeError, ValueError):
            kt = math.nan
        if not math.isfinite(kt):
            raise ValueError(f"{where}: time must be a finite number")
        if kt <= prev:
            raise ValueError(f"{where}: key times must be strictly increasing (previous {prev:g} s)")
        prev = kt
        w = np.asarray(k.wrist, dtype=float)
        if w.shape != (3,) or not np.isfinite(w).all():
            raise ValueError(f"{where}: wrist must be three finite coordinates, got {k.wrist!r}")
        if not math.isfinite(float(k.swivel)):
            raise ValueError(f"{where}: swivel must be finite, got {k.swivel!r}")
        if k.palm not in PALM_ORIENTATIONS:
            raise ValueError(
                f"{where}: unknown palm {k.palm!r}; known: {', '.join(PALM_ORIENTATIONS)}"
            )
        if k.hand_shape not in HAND_SHAPES:
            raise ValueError(
                f"{where}: unknown hand shape {k.hand_shape!r}; known: {', '.join(HAND_SHAPES)}"
            )
        for name in ("hand_blend", "tension", "continuity", "bias"):
            v = float(getattr(k, name))
            if not (math.isfinite(v) and -1.0 <= v <= 1.0):
                raise ValueError(f"{where}: {name} must be in [-1, 1], got {v!r}")


def _at_rest(track: tuple[ArmKey, ...]) -> np.ndarray:
    """Mask of keys where the arm is at rest: a ``rest`` key and a key leaving that same pose.

    An arm at rest does not move, so these keys get zero spline tangents (tension 1). Without
    this, a long rest between two gestures is one Kochanek-Bartels segment whose end tangents
    come from the neighbouring movements, and the wrist wanders tens of centimetres during the
    "rest" (28 cm behind the body was measured on accents.xml at oac = 0.25).
    """
    mask = np.zeros(len(track), dtype=bool)
    for i, k in enumerate(track):
        leaving = i > 0 and track[i - 1].phase == "rest" and tuple(k.wrist) == tuple(track[i - 1].wrist)
        mask[i] = k.phase == "rest" or leaving
    return mask


def _arm_frames(
    track: tuple[ArmKey, ...],
    side: str,
    t: np.ndarray,
    skel: Skeleton,
    reach_fraction: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
    """(shoulder, elbow, wrist) local rotations (N, 3, 3) each and finger angles (N, 15)."""
    if not track:
        return None
    shoulder = skel.rest_positions()[skel.index[f"{_PREFIX[side]}_shoulder"]]
    kt = np.array([k.time for k in track], dtype=float)
    wrist = np.array([k.wrist for k in track], dtype=float)
    swivel = np.array([k.swivel for k in track], dtype=float)
    params = np.array([(k.tension, k.continuity, k.bias) for k in track], dtype=float)
    params[_at_rest(track)] = (1.0, 0.0, 0.0)

    # Unreachable key targets are pulled back first (REFERENCE.md "Gesture space"), so the spline
    # runs through reachable keys; IK clamps again per frame where the spline itself overshoots.
    wrist, _ = ik.clamp_reach(shoulder, wrist, UPPER_ARM_LENGTH, FOREARM_LENGTH, reach_fraction)
    goals = tcb.evaluate(kt, wrist, params, t)
    theta = tcb.evaluate(kt, swivel, params, t)
    pose = ik.solve_arm(
        shoulder, goals, theta, side, UPPER_ARM_LENGTH, FOREARM_LENGTH, reach_fraction
    )

    # Palm: wrist angles at the keys, from the arm pose at each key (the splines hit the keys).
    # Both stay within their limits (less than pi), so interpolating them directly takes the
    # anatomically possible way round.
    key_pose = ik.solve_arm(
        shoulder, wrist, swivel, side, UPPER_ARM_LENGTH, FOREARM_LENGTH, reach_fraction
    )
    dirs = np.array([palm.palm_direction(k.palm, side) for k in track])
    twist, bend = palm.wrist_angles(key_pose.forearm_global, dirs, side)
    angles = tcb.monotone(kt, np.column_stack([twist, bend]), t)
    wrist_local = palm.wrist_rotation(angles[:, 0], angles[:, 1])

    poses = np.array([hands.hand_pose(k.hand_shape, k.hand_blend) for k in track])
    fingers = tcb.monotone(kt, poses, t)
    return pose.shoulder_local, pose.elbow_local, wrist_local, fingers


def animate(plan: GesturePlan, fps: float = 25.0, reach_fraction: float = 0.99) -> Animation:
    """Sample ``plan`` at ``fps`` over [0, plan.duration] into an Animation on the default skeleton.

    Raises ValueError naming the arm, key and field for invalid keys (unknown palm or hand shape,
    non-increasing times, non-finite values, TCB or blend outside [-1, 1]).
    """
    if not 0.0 < reach_fraction <= 1.0:
        raise ValueError(f"reach_fraction must be in (0, 1], got {reach_fraction!r}")
    t = frame_times(plan.duration, fps)
    skel = default_skeleton()
    n = t.size
    rot = np.empty((n, len(skel), 3, 3))
    rot[:] = np.eye(3)
    for side in ("right", "left"):
        track = plan.track(side)
        _check_track(track, side)
        s = _PREFIX[side]
        finger_idx = [skel.index[name] for name in skel.finger_joint_names(side)]
        frames = _arm_frames(track, side, t, skel, reach_fraction)
        if frames is None:
            fingers = np.broadcast_to(hands.SHAPES["relaxed"], (n, 15))
        else:
            sh, el, wr, fingers = frames
            rot[:, skel.index[f"{s}_shoulder"]] = sh
            rot[:, skel.index[f"{s}_elbow"]] = el
            rot[:, skel.index[f"{s}_wrist"]] = wr
        rot[:, finger_idx] = hands.finger_rotations(fingers, side, skel)
    return Animation(
        rotations=rot,
        root_positions=np.zeros((n, 3)),
        fps=fps,
        skeleton=skel,
        gestures=tuple(plan.gestures),
        meta=dict(plan.meta),
    )
