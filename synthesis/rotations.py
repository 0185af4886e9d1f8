"""Rotation conversions shared by the exporters: Euler angles, quaternions, mirroring.

All functions take and return arrays of any leading shape, ``(..., 3, 3)`` matrices,
``(..., 3)`` Euler angles in radians, ``(..., 4)`` quaternions in ``(x, y, z, w)`` order (the glTF
and scipy order). Euler sequences use scipy's spelling: upper case = intrinsic axes, so
``"ZXY"`` means ``R = Rz(a) @ Rx(b) @ Ry(c)``, which is exactly how a BVH channel list
``Zrotation Xrotation Yrotation`` composes.
"""

from __future__ import annotations

import warnings

import numpy as np
from scipy.spatial.transform import Rotation

# Mirror through the body's sagittal plane (x -> -x): maps the left arm onto the right one.
MIRROR_X = np.diag([-1.0, 1.0, 1.0])


def _flat(m: np.ndarray, tail: tuple[int, ...]) -> tuple[np.ndarray, tuple[int, ...]]:
    a = np.asarray(m, dtype=float)
    lead = a.shape[: a.ndim - len(tail)]
    if a.shape[a.ndim - len(tail) :] != tail:
        raise ValueError(f"expected trailing shape {tail}, got {a.shape}")
    return a.reshape((-1, *tail)), lead


def euler_from_matrix(m: np.ndarray, seq: str) -> np.ndarray:
    """(..., 3) Euler angles (rad) of rotation matrices for an intrinsic sequence such as "ZXY".

    At gimbal lock the decomposition is not unique; any valid one is returned (the composed
    rotation is still exact), so scipy's gimbal-lock warning is silenced on purpose.
    """
    flat, lead = _flat(m, (3, 3))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        # scipy-stubs accept only a literal sequence name; seq is checked by scipy at run time
        ang = Rotation.from_matrix(flat).as_euler(seq)  # type: ignore[call-overload]
    return ang.reshape((*lead, 3))


def matrix_from_euler(angles: np.ndarray, seq: str) -> np.ndarray:
    """(..., 3, 3) rotation matrices from (..., 3) Euler angles (rad), intrinsic sequence."""
    flat, lead = _flat(angles, (3,))
    return Rotation.from_euler(seq, flat).as_matrix().reshape((*lead, 3, 3))


def quat_from_matrix(m: np.ndarray) -> np.ndarray:
    """(..., 4) unit quaternions (x, y, z, w) of rotation matrices."""
    flat, lead = _flat(m, (3, 3))
    return Rotation.from_matrix(flat).as_quat().reshape((*lead, 4))


def matrix_from_quat(q: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotation matrices of (x, y, z, w) quaternions (normalised first)."""
    flat, lead = _flat(q, (4,))
    return Rotation.from_quat(flat).as_matrix().reshape((*lead, 3, 3))


def continuous_quats(q: np.ndarray, axis: int = 0) -> np.ndarray:
    """Flip signs along ``axis`` so consecutive quaternions lie in the same hemisphere.

    q and -q are the same rotation, but an interpolating player (glTF slerp) would take the long
    way round between samples of opposite sign.
    """
    q = np.moveaxis(np.array(q, dtype=float), axis, 0)
    for t in range(1, q.shape[0]):
        flip = np.sum(q[t] * q[t - 1], axis=-1) < 0.0
        q[t][flip] *= -1.0
    return np.moveaxis(q, 0, axis)


def mirror_rotation(m: np.ndarray) -> np.ndarray:
    """The rotation seen in the mirror x -> -x: ``M R M`` (maps a left-arm rotation to the right)."""
    return MIRROR_X @ np.asarray(m, dtype=float) @ MIRROR_X


def rotation_angle(m: np.ndarray) -> np.ndarray:
    """(...) rotation angle (rad, in [0, pi]) of rotation matrices."""
    m = np.asarray(m, dtype=float)
    cos = (np.trace(m, axis1=-2, axis2=-1) - 1.0) / 2.0
    return np.arccos(np.clip(cos, -1.0, 1.0))


def axis_angle_matrix(axis: np.ndarray, angle: np.ndarray | float) -> np.ndarray:
    """(..., 3, 3) rotation by ``angle`` (rad, any shape) about one fixed unit ``axis``."""
    ax = np.asarray(axis, dtype=float)
    ax = ax / np.linalg.norm(ax)
    ang = np.asarray(angle, dtype=float)
    rv = ang[..., None] * ax
    flat = rv.reshape(-1, 3)
    return Rotation.from_rotvec(flat).as_matrix().reshape((*ang.shape, 3, 3))
