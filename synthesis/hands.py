"""Hand shapes as finger flexion angles, and the power (pwr) blend toward a fist or a lax hand.

Each shape is 15 flexion angles (rad) in skeleton.FINGER_JOINTS order (thumb1..3, index1..3,
middle1..3, ring1..3, pinky1..3; for each finger MCP, PIP, DIP). A finger joint's local rotation is
a rotation about its skeleton ``flex_axis`` by its angle, so Animation.finger_flexion reads the
angle back and Animation.hand_closure is the mean angle relative to the fist's. The skeleton has
flexion axes only, so "spread" (abduction) cannot be told from "open" by the fingers' rotations.

Power (docs/reference.md, "PWR", decision): where the hand shape is not fixed, the pose blends toward the
fist by max(pwr, 0) and toward the lax hand by max(-pwr, 0); the planner passes that as one number,
``blend`` in [-1, 1].
"""

from __future__ import annotations

import math

import numpy as np

from .ik import _rodrigues_joints, _skew
from .skeleton import FINGER_JOINTS, Skeleton, default_skeleton
from .vocab import HAND_SHAPES


def _fist() -> np.ndarray:
    skel = default_skeleton()
    return np.array([skel[n].fist_flexion for n in skel.finger_joint_names("right")])


def _pose(thumb: tuple[float, float, float], **fingers: tuple[float, float, float]) -> np.ndarray:
    rows = [thumb] + [fingers[f] for f in ("index", "middle", "ring", "pinky")]
    return np.array(rows, dtype=float).ravel()


FIST = _fist()
_F = tuple(FIST[3:6])  # a fisted finger (MCP, PIP, DIP)
_FT = tuple(FIST[0:3])  # the fisted thumb, folded over the fingers
# Relaxed: the natural rest curl, increasing from index to pinky (a resting hand's cascade).
RELAXED = _pose(
    (0.20, 0.15, 0.10),
    index=(0.30, 0.40, 0.20), middle=(0.35, 0.45, 0.25),
    ring=(0.40, 0.50, 0.25), pinky=(0.45, 0.55, 0.30),
)
LAX = 0.75 * RELAXED  # looser than relaxed: the fingers hang almost straight
SHAPES: dict[str, np.ndarray] = {
    "open": np.zeros(15),
    "spread": np.zeros(15),  # abduction is not modelled (flexion axes only)
    "relaxed": RELAXED,
    "lax": LAX,
    "cup": _pose(
        (0.40, 0.30, 0.20),
        index=(0.55, 0.60, 0.30), middle=(0.55, 0.60, 0.30),
        ring=(0.55, 0.60, 0.30), pinky=(0.55, 0.60, 0.30),
    ),
    "point": _pose(_FT, index=(0.0, 0.0, 0.0), middle=_F, ring=_F, pinky=_F),
    "pinch": _pose(
        (0.55, 0.50, 0.30),
        index=(0.75, 0.95, 0.55), middle=(0.20, 0.25, 0.10),
        ring=(0.20, 0.25, 0.10), pinky=(0.20, 0.25, 0.10),
    ),
    "fist": FIST.copy(),
    "thumbs_up": _pose((0.0, 0.0, 0.0), index=_F, middle=_F, ring=_F, pinky=_F),
}
if tuple(SHAPES) != HAND_SHAPES or len(FINGER_JOINTS) != 15:  # vocab and skeleton must agree
    raise RuntimeError("hands.SHAPES must cover vocab.HAND_SHAPES (15 finger joints each)")
for _a in SHAPES.values():
    _a.setflags(write=False)


def hand_pose(shape: str, blend: float = 0.0) -> np.ndarray:
    """(15,) flexion angles of ``shape`` blended toward the fist (blend > 0) or lax (blend < 0)."""
    try:
        base = SHAPES[shape]
    except KeyError:
        raise ValueError(
            f"unknown hand shape {shape!r}; known: {', '.join(HAND_SHAPES)}"
        ) from None
    b = float(blend)
    if math.isnan(b) or not -1.0 <= b <= 1.0:
        raise ValueError(f"hand blend must be in [-1, 1], got {blend!r}")
    target = FIST if b > 0 else LAX
    w = abs(b)
    return (1.0 - w) * base + w * target


_SHAPE_TABLE = np.array([SHAPES[s] for s in HAND_SHAPES])
_SHAPE_TABLE.setflags(write=False)


def _hand_poses(shapes: list[str], blends: np.ndarray) -> np.ndarray:
    """(K, 15) :func:`hand_pose` of K checked (shape, blend) pairs in one pass."""
    base = _SHAPE_TABLE[[HAND_SHAPES.index(s) for s in shapes]]
    b = np.asarray(blends, dtype=float)[:, None]
    w = np.abs(b)
    return (1.0 - w) * base + w * np.where(b > 0, FIST, LAX)


def closure(pose: np.ndarray) -> np.ndarray:
    """Hand closure of (..., 15) flexion angles: 0 open ... 1 fist (as Animation.hand_closure)."""
    return np.clip((np.asarray(pose) / FIST).mean(axis=-1), 0.0, 1.0)


def finger_rotations(
    angles: np.ndarray, side: str, skeleton: Skeleton | None = None
) -> np.ndarray:
    """(N, 15, 3, 3) finger local rotations for (N, 15) flexion angles of one hand."""
    skel = skeleton or default_skeleton()
    flat = _finger_axes(skel, (side,))
    ang = np.asarray(angles, dtype=float)
    ang = np.broadcast_to(ang, np.broadcast_shapes(ang.shape, (15,)))
    return _rodrigues_joints(flat, ang).reshape(*ang.shape, 3, 3)


_Flat = tuple[np.ndarray, np.ndarray, np.ndarray]
_AXES_CACHE: dict[tuple[int, tuple[str, ...]], tuple[Skeleton, _Flat]] = {}


def _finger_axes(skel: Skeleton, sides: tuple[str, ...]) -> _Flat:
    """Flat K, K @ K and identity entries (9 per joint) of the finger flexion axes of ``sides``
    (15 joints each, FINGER_JOINTS order), for ik._rodrigues_joints; built once per skeleton."""
    key = (id(skel), sides)
    hit = _AXES_CACHE.get(key)
    if hit is None or hit[0] is not skel:
        if len(_AXES_CACHE) > 32:  # only a few skeletons exist; never grow without bound
            _AXES_CACHE.clear()
        names = [n for side in sides for n in skel.finger_joint_names(side)]
        axes = np.array([skel[n].flex_axis for n in names], dtype=float)  # (15 * len(sides), 3)
        k, k2 = _skew(axes)
        flat = (k.ravel(), k2.ravel(), np.tile(np.eye(3).ravel(), len(names)))
        for a in flat:
            a.setflags(write=False)
        hit = _AXES_CACHE[key] = (skel, flat)
    return hit[1]
