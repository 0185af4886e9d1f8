"""Palm orientation: from a palm name and the forearm's pose to the wrist's local rotation.

A key names where the palm normal should point (vocab.PALM_ORIENTATIONS). The hand roughly
continues the forearm: the wrist may *twist* about the forearm axis (pronation / supination, at most
TWIST_LIMIT either way from the neutral hand the IK gives) and *bend* (flexion / extension, about the
axis normal to both the hand and the palm, at most BEND_LIMIT). Within those limits the palm normal
is turned as close as possible to the named direction (closed form, exact, see docs/motion.md).
Both angles are measured in the forearm's own frame, so between keys they are interpolated as
scalars (synthesis.motion) and the hand turns with the arm.

Wrist local rotation = Ry(twist) @ Rz(bend): y is the forearm (hand) axis, z the axis normal to the
palm and the hand at rest (the hand's thumb side). Rest: palm normal +x right hand, -x left hand.
"""

from __future__ import annotations

import math

import numpy as np

from .ik import _rodrigues, _skew
from .vocab import PALM_ORIENTATIONS

# Forearm pronation / supination range from the neutral hand (about 85-90 deg in people; a little
# more here because the swivel, not the shoulder's free rotation, fixes the upper arm).
TWIST_LIMIT = math.radians(100.0)
# Wrist flexion / extension range used (people reach about 70-80 deg; kept lower so the hand
# still reads as continuing the forearm).
BEND_LIMIT = math.radians(60.0)

_FIXED: dict[str, tuple[float, float, float]] = {
    "up": (0.0, 1.0, 0.0),
    "down": (0.0, -1.0, 0.0),
    "forward": (0.0, 0.0, 1.0),
    "backward": (0.0, 0.0, -1.0),
}


def _mirror(side: str) -> float:
    if side not in ("right", "left"):
        raise ValueError(f"side must be 'right' or 'left', got {side!r}")
    return 1.0 if side == "right" else -1.0


def _directions(names: list[str], side: str) -> np.ndarray:
    """(K, 3) :func:`palm_direction` of each name (checked names), from a table built once."""
    return _DIRECTIONS[side][[PALM_ORIENTATIONS.index(n) for n in names]]


def palm_direction(name: str, side: str) -> np.ndarray:
    """(3,) world unit vector a palm name asks for; inward = toward the body midline."""
    m = _mirror(side)
    if name in _FIXED:
        return np.array(_FIXED[name])
    if name == "inward":
        return np.array([m, 0.0, 0.0])  # right hand lives at -x: inward is +x
    if name == "outward":
        return np.array([-m, 0.0, 0.0])
    raise ValueError(f"unknown palm orientation {name!r}; known: {', '.join(PALM_ORIENTATIONS)}")


def wrist_angles(
    forearm_global: np.ndarray,
    directions: np.ndarray,
    side: str,
    twist_limit: float = TWIST_LIMIT,
    bend_limit: float = BEND_LIMIT,
) -> tuple[np.ndarray, np.ndarray]:
    """(twist, bend), each (K,) rad, turning the palm normal as close as possible to ``directions``.

    ``forearm_global`` (K, 3, 3) is the world frame of the wrist's parent (the elbow joint),
    ``directions`` (K, 3) unit vectors. With p the direction in that frame and m = +-1 the side,
    the palm normal after Ry(t) Rz(b) is cos(b) c(t) + sin(b) m y with c(t) = Ry(t) (m, 0, 0), so
    its dot product with p is A(t) cos b + B sin b, A(t) = c(t).p, B = m p_y. A(t) peaks at
    t0 = atan2(-m p_z, m p_x); the best twist within the limit is t0 clipped to the nearer end,
    and for it the best bend is atan2(B, A) clipped to the bend limit (the optimum is exact).
    Computed for the right arm on the mirrored direction, then mirrored (t, b) -> (m t, m b).
    """
    return _wrist_angles(np.asarray(forearm_global, dtype=float), directions, _mirror(side),
                         twist_limit, bend_limit)


def _wrist_angles(
    forearm_global: np.ndarray,
    directions: np.ndarray,
    m: float | np.ndarray,
    twist_limit: float = TWIST_LIMIT,
    bend_limit: float = BEND_LIMIT,
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`wrist_angles` with the side as its sign ``m``: +-1, or (K,) for keys of both arms."""
    p = np.einsum("kji,kj->ki", forearm_global, directions)  # local
    # Solve in right-arm coordinates (x mirrored for the left) and mirror the angles back, so the
    # two hands are exact mirror images even in tie cases; "+ 0.0" turns -0.0 into +0.0 so that
    # atan2 breaks ties (a direction along the forearm, or straight opposite the palm) the same way.
    px, py, pz = m * p[:, 0] + 0.0, p[:, 1] + 0.0, -p[:, 2] + 0.0
    t0 = np.arctan2(pz, px)  # 0 when p lies along the forearm (no preferred twist)
    # nearest end of [-limit, limit] on the circle: the sign of t0 decides
    twist = np.where(np.abs(t0) <= twist_limit, t0, np.where(t0 < 0, -1.0, 1.0) * twist_limit)
    a = np.cos(twist) * px + np.sin(twist) * pz
    bend = np.minimum(np.maximum(np.arctan2(py, a), -bend_limit), bend_limit)  # np.clip
    return m * twist, m * bend


_Y_AXIS = _skew(np.array([0.0, 1.0, 0.0]))
_Z_AXIS = _skew(np.array([0.0, 0.0, 1.0]))


def wrist_rotation(twist: np.ndarray, bend: np.ndarray) -> np.ndarray:
    """(N, 3, 3) wrist local rotations Ry(twist) @ Rz(bend)."""
    ry = _rodrigues(*_Y_AXIS, np.asarray(twist, dtype=float))
    rz = _rodrigues(*_Z_AXIS, np.asarray(bend, dtype=float))
    return ry @ rz


def palm_normal(hand_global: np.ndarray, side: str) -> np.ndarray:
    """(N, 3) world palm normal of a hand (wrist joint) frame; used by tests and features."""
    return _mirror(side) * np.asarray(hand_global)[..., :, 0]


_DIRECTIONS = {s: np.array([palm_direction(n, s) for n in PALM_ORIENTATIONS])
               for s in ("right", "left")}
for _d in _DIRECTIONS.values():
    _d.setflags(write=False)
