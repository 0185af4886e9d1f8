"""Analytic inverse kinematics of a two-segment arm with an elbow swivel angle (IKAN construction).

Tolani, Goswami & Badler (2000): with the shoulder and the wrist goal fixed, the elbow can only lie
on a circle about the shoulder-wrist axis; one angle, the swivel theta, picks the point. The paper
drives spatial extent partly through theta (docs/reference.md, "SPC"). Convention agreed with the
planner: theta = 0 puts the elbow at the lowest point of the circle, positive theta swings it
outward / up, away from the body (toward -x for the right arm, +x for the left), radians.

Positions are then turned into the skeleton's *local* joint rotations (skeleton.py: global =
parent_global @ local, arms hang along -y at rest): the shoulder gets a full 3-DOF rotation, the
elbow a pure hinge about its local -x axis (flexion brings the forearm forward at rest). Any
forearm twist the palm needs is put in the wrist (synthesis.palm). Construction: docs/motion.md.
All functions are vectorised over frames.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .skeleton import FOREARM_LENGTH, UPPER_ARM_LENGTH

# Tightest elbow the arm may take; goals nearer the shoulder than this allows are pushed out along
# the shoulder-goal line (the human elbow flexes to roughly 145-150 degrees).
MAX_ELBOW_FLEXION = math.radians(150.0)
# Near-vertical arms: the "lowest point" of the elbow circle is undefined there, so within
# VERTICAL_CAP (sine of the angle to the vertical) the reference blends toward behind (arm
# down) or in front (arm up); REFERENCE_BLEND sets how strongly. See docs/motion.md.
VERTICAL_CAP = 0.5
REFERENCE_BLEND = 4.0
# Elbow hinge axis in the upper arm's local frame: positive flexion rotates -y toward +z.
ELBOW_AXIS = np.array([-1.0, 0.0, 0.0])

_SIDES = ("right", "left")


def _check_side(side: str) -> None:
    if side not in _SIDES:
        raise ValueError(f"side must be 'right' or 'left', got {side!r}")


def _norm(v: np.ndarray) -> np.ndarray:
    """(...) Euclidean norm over the last axis (as np.linalg.norm, without its dispatch cost)."""
    return np.sqrt(np.add.reduce(v * v, axis=-1))


def _unit(v: np.ndarray, eps: float = 1e-12) -> np.ndarray:
    return v / np.maximum(_norm(v), eps)[..., None]


_CYC1 = np.array([1, 2, 0])
_CYC2 = np.array([2, 0, 1])


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(..., 3) cross product, the same arithmetic as np.cross (a1 b2 - a2 b1, ...) at less cost."""
    return a.take(_CYC1, -1) * b.take(_CYC2, -1) - a.take(_CYC2, -1) * b.take(_CYC1, -1)


def _skew(axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(K, K @ K) for unit axes (..., 3): K the cross-product matrix of each axis."""
    k = np.asarray(axis, dtype=float)
    x, y, z = k[..., 0], k[..., 1], k[..., 2]
    K = np.zeros((*k.shape[:-1], 3, 3))
    K[..., 0, 1], K[..., 0, 2] = -z, y
    K[..., 1, 0], K[..., 1, 2] = z, -x
    K[..., 2, 0], K[..., 2, 1] = -y, x
    return K, K @ K


_EYE9 = np.eye(3).reshape(9)
_EYE9.setflags(write=False)


def _rodrigues(K: np.ndarray, K2: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """I + sin(a) K + (1 - cos(a)) K^2 for precomputed K, K^2 (see :func:`axis_rotation`).

    Computed on the nine matrix entries as one flat axis (numpy's broadcasting loops are slow
    over two trailing axes of three).
    """
    s = np.sin(angle)[..., None]
    c = (1.0 - np.cos(angle))[..., None]
    r = _EYE9 + s * K.reshape(*K.shape[:-2], 9) + c * K2.reshape(*K2.shape[:-2], 9)
    return r.reshape(*r.shape[:-1], 3, 3)


def _rodrigues_joints(flat: tuple[np.ndarray, np.ndarray, np.ndarray], angle: np.ndarray,
                      out: np.ndarray | None = None) -> np.ndarray:
    """:func:`_rodrigues` of (..., J) angles about J fixed axes, as (..., 9 J) matrix entries.

    ``flat`` holds the (9 J,) entries of K, K^2 and the identity, joint after joint. Repeating each
    angle's sine and cosine nine times keeps every numpy loop long and contiguous (the same
    arithmetic, in the same order, as I + s K + c K^2 per matrix). ``out``: a (..., 9 J) view.
    """
    k1, k2, eye = flat
    s = np.repeat(np.sin(angle), 9, axis=-1)
    c = np.repeat(1.0 - np.cos(angle), 9, axis=-1)
    if out is None:
        out = s
    np.multiply(s, k1, out=out)
    out += eye  # s K + I = I + s K exactly (addition commutes)
    c *= k2
    out += c
    return out


def axis_rotation(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotations by ``angle`` (rad, shape (...)) about unit ``axis`` ((3,) or (..., 3)).

    Rodrigues: R = I + sin(a) K + (1 - cos(a)) K^2, K the cross-product matrix of the axis; the
    axis broadcasts against the angles, so one axis per joint serves every frame.
    """
    return _rodrigues(*_skew(axis), np.asarray(angle, dtype=float))


def reach_limits(
    reach_fraction: float,
    upper: float = UPPER_ARM_LENGTH,
    fore: float = FOREARM_LENGTH,
) -> tuple[float, float]:
    """(min, max) shoulder-wrist distance the solver accepts, metres.

    ``reach_fraction`` is the profile's ``body.reach_fraction`` (no default: it is a mapping
    constant, and the profile is its one home)."""
    if not (upper > 0 and fore > 0):
        raise ValueError(f"segment lengths must be positive, got {upper!r} and {fore!r}")
    if not 0.0 < reach_fraction <= 1.0:
        raise ValueError(f"reach_fraction must be in (0, 1], got {reach_fraction!r}")
    interior = math.pi - MAX_ELBOW_FLEXION
    lo = math.sqrt(upper**2 + fore**2 - 2 * upper * fore * math.cos(interior))
    hi = reach_fraction * (upper + fore)
    return min(lo, hi), hi


def clamp_reach(
    shoulder: np.ndarray,
    goals: np.ndarray,
    reach_fraction: float,
    upper: float = UPPER_ARM_LENGTH,
    fore: float = FOREARM_LENGTH,
) -> tuple[np.ndarray, np.ndarray]:
    """Pull goals into the reachable shell along the shoulder-goal line.

    Returns ((N, 3) reachable goals, (N,) bool: was clamped). A goal exactly at the shoulder has no
    line; it is placed straight below the shoulder.
    """
    s = np.asarray(shoulder, dtype=float)
    g = np.atleast_2d(np.asarray(goals, dtype=float))
    if not np.isfinite(g).all():
        raise ValueError("wrist goals must be finite")
    lo, hi = reach_limits(reach_fraction, upper, fore)
    d = g - s
    dist = _norm(d)
    n = np.where(dist[:, None] > 1e-12, d / np.maximum(dist, 1e-12)[:, None], _DOWN)
    clamped_dist = np.minimum(np.maximum(dist, lo), hi)  # np.clip, lo <= hi
    changed = np.abs(clamped_dist - dist) > 1e-12
    return s + n * clamped_dist[:, None], changed


_DOWN = np.array([0.0, -1.0, 0.0])
_DOWN.setflags(write=False)


def swivel_basis(axis: np.ndarray, side: str) -> tuple[np.ndarray, np.ndarray]:
    """Orthonormal (u, v), each (N, 3), spanning the plane normal to the unit shoulder-wrist axis.

    u: where theta = 0 puts the elbow (the circle's lowest point, blended toward behind / in front
    near the vertical); v: where theta = +pi/2 puts it (outward: -x-ish for the right arm).
    """
    _check_side(side)
    n = np.atleast_2d(np.asarray(axis, dtype=float))
    u = _swivel_u(n)
    return u, (_cross(u, n) if side == "right" else _cross(n, u))


def _swivel_u(n: np.ndarray) -> np.ndarray:
    """The u of :func:`swivel_basis` for (N, 3) unit axes (the same for both arms)."""
    # lowest-point direction, vanishes when n is vertical: down - (n . down) n, n . down = -n_y
    pd = _DOWN - (n @ _DOWN)[:, None] * n
    p = _norm(pd)
    w = REFERENCE_BLEND * np.maximum(1.0 - p / VERTICAL_CAP, 0.0) ** 2
    # behind (-z) for a hanging arm, in front (+z) for a raised one
    ref = np.zeros_like(n)
    ref[:, 2] = np.where(n[:, 1] > 0.0, 1.0, -1.0)
    pr = ref - np.add.reduce(ref * n, axis=-1)[:, None] * n
    u_raw = pd + w[:, None] * pr
    # The one direction where the blend cancels (hand ~20 deg behind the hanging line) is never
    # used by gestures; guard it anyway so the solver cannot produce NaN.
    nu = _norm(u_raw)
    bad = nu < 1e-9
    if bad.any():
        side_ref = np.array([1.0, 0.0, 0.0])
        u_raw[bad] = side_ref - (n[bad] @ side_ref)[:, None] * n[bad]
        nu = _norm(u_raw)
    return u_raw / np.maximum(nu, 1e-12)[:, None]


@dataclass(frozen=True)
class ArmPose:
    """IK solution per frame: joint positions and the skeleton-local rotations that produce them."""

    shoulder: np.ndarray  # (3,) world
    elbow: np.ndarray  # (N, 3) world
    wrist: np.ndarray  # (N, 3) world, the (possibly clamped) goal actually reached
    clamped: np.ndarray  # (N,) bool: goal was outside the reachable shell
    flexion: np.ndarray  # (N,) elbow flexion, rad (0 = straight arm)
    shoulder_local: np.ndarray  # (N, 3, 3)
    elbow_local: np.ndarray  # (N, 3, 3), a pure rotation about ELBOW_AXIS
    forearm_global: np.ndarray  # (N, 3, 3) world frame of the elbow joint (parent of the wrist)


def solve_arm(
    shoulder: np.ndarray,
    goals: np.ndarray,
    swivel: np.ndarray,
    side: str,
    reach_fraction: float,
    upper: float = UPPER_ARM_LENGTH,
    fore: float = FOREARM_LENGTH,
    parent_global: np.ndarray | None = None,
) -> ArmPose:
    """Solve the arm for (N, 3) wrist goals and (N,) swivel angles (rad).

    ``parent_global`` is the (3, 3) or (N, 3, 3) world rotation of the shoulder's parent (the
    chest; identity when the torso does not move). Never returns NaN: unreachable goals are
    clamped first (see :func:`clamp_reach`).
    """
    _check_side(side)
    s = np.asarray(shoulder, dtype=float).reshape(3)
    g, clamped = clamp_reach(s, goals, reach_fraction, upper, fore)
    theta = np.broadcast_to(np.asarray(swivel, dtype=float), (g.shape[0],))
    if not np.isfinite(theta).all():
        raise ValueError("swivel angles must be finite")
    elbow, flex, rs, re = _solve(s, g, theta, ((side, g.shape[0]),), upper, fore)
    if parent_global is None:
        shoulder_local = rs
    else:
        pg = np.asarray(parent_global, dtype=float)
        shoulder_local = np.swapaxes(pg, -1, -2) @ rs
    return ArmPose(
        shoulder=s,
        elbow=elbow,
        wrist=g,
        clamped=clamped,
        flexion=flex,
        shoulder_local=shoulder_local,
        elbow_local=re,
        forearm_global=rs @ re,
    )


_ELBOW_K = _skew(ELBOW_AXIS)


def _solve(
    s: np.ndarray,
    g: np.ndarray,
    theta: np.ndarray,
    blocks: tuple[tuple[str, int], ...],
    upper: float,
    fore: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The solver on checked, reachable goals: (elbow, flexion, shoulder global, elbow local).

    Rows are independent, so several solves share one pass (the motion layer solves every frame
    and key of both arms at once): ``s`` is (3,) or one shoulder per row (M, 3), ``g`` (M, 3),
    ``theta`` (M,); ``blocks`` gives the arm of consecutive rows as (side, row count) pairs.
    """
    d = g - s
    L = _norm(d)
    n = d / L[:, None]
    # Elbow circle: centre at distance a along n, radius r.
    a_len = (L**2 + upper**2 - fore**2) / (2.0 * L)
    r = np.sqrt(np.maximum(upper**2 - a_len**2, 0.0))
    u = _swivel_u(n)
    if len(blocks) == 1:
        v = _cross(u, n) if blocks[0][0] == "right" else _cross(n, u)
    else:
        v = np.empty_like(u)
        i = 0
        for side, rows in blocks:
            j = i + rows
            v[i:j] = _cross(u[i:j], n[i:j]) if side == "right" else _cross(n[i:j], u[i:j])
            i = j
    ct, st = np.cos(theta)[:, None], np.sin(theta)[:, None]
    radial = ct * u + st * v
    elbow = s + a_len[:, None] * n + r[:, None] * radial
    a = (elbow - s) / upper  # upper-arm direction
    # Hinge axis, world: normal of the arm plane, a x (wrist - shoulder) normalised; written from
    # the circle basis so it stays defined for a (nearly) straight arm.
    h = _unit(_cross(radial, n))
    cos_int = np.minimum(np.maximum((upper**2 + fore**2 - L**2) / (2.0 * upper * fore), -1.0), 1.0)
    flex = np.pi - np.arccos(cos_int)
    # Shoulder global rotation: local -x -> h, local -y -> a, local z -> h x a.
    rs = np.empty((g.shape[0], 3, 3))
    rs[:, :, 0] = -h
    rs[:, :, 1] = -a
    rs[:, :, 2] = _cross(h, a)
    return elbow, flex, rs, _rodrigues(*_ELBOW_K, flex)


def swivel_from_pose(
    shoulder: np.ndarray, elbow: np.ndarray, wrist: np.ndarray, side: str
) -> np.ndarray:
    """(N,) swivel angle (rad) of given joint positions, in the same convention as the solver."""
    s = np.asarray(shoulder, dtype=float)
    e = np.atleast_2d(np.asarray(elbow, dtype=float))
    w = np.atleast_2d(np.asarray(wrist, dtype=float))
    n = _unit(w - s)
    u, v = swivel_basis(n, side)
    rel = e - s
    return np.arctan2(np.sum(rel * v, axis=-1), np.sum(rel * u, axis=-1))
