"""McNeill gesture space: sector centres, SPC scaling, arm mirroring and the swivel formula.

Lexicon positions are in centimetres relative to the solar plexus, written for the right arm
(docs/reference.md, "Gesture space"). The planner scales them by spc (fixed axes untouched), mirrors them
for the left arm, and converts them to metres in the world frame (origin at the pelvis root).
"""

from __future__ import annotations

from collections.abc import Iterable

from .vocab import SECTOR_X, SECTOR_Y, SECTOR_Z

Vec3 = tuple[float, float, float]
AXES: tuple[str, ...] = ("x", "y", "z")


def sector_centre(x: str, y: str, z: str, z_factor_below: float) -> Vec3:
    """Centre (cm, right arm, solar-plexus frame) of the sector named by its X, Y, Z parts.

    Depth is multiplied by ``z_factor_below`` (the profile's ``spatial.z_factor_below``, 0.5 in
    both shipped profiles) where the Y centre lies below the solar plexus (engine: the lower
    sectors are shallower, the hands stay closer to the body there).
    """
    for name, table, axis in ((x, SECTOR_X, "X"), (y, SECTOR_Y, "Y"), (z, SECTOR_Z, "Z")):
        if name not in table:
            raise ValueError(f"unknown {axis} sector {name!r}; expected one of {', '.join(table)}")
    yc = SECTOR_Y[y]
    zc = SECTOR_Z[z] * (z_factor_below if yc < 0 else 1.0)
    return (SECTOR_X[x], yc, zc)


def spc_factors(spc: float, expand: Vec3, contract: Vec3) -> Vec3:
    """The agent's (f_h, f_v, f_f): expansion factors for spc >= 0, contraction ones below."""
    return expand if spc >= 0 else contract


def scale_position(p: Vec3, spc: float, factors: Vec3, fixed: Iterable[str] = ()) -> Vec3:
    """p' = diag(1 + spc*f_h, 1 + spc*f_v, 1 + spc*f_f) p, leaving the fixed axes as they are."""
    fixed_set = set(fixed)
    x, y, z = (
        c if axis in fixed_set else c * (1.0 + spc * f)
        for c, f, axis in zip(p, factors, AXES, strict=True)
    )
    return (x, y, z)


def mirror(p: Vec3, arm: str) -> Vec3:
    """Right-arm coordinates as used by ``arm`` (the left arm mirrors x)."""
    if arm == "right":
        return p
    if arm == "left":
        return (-p[0], p[1], p[2])
    raise ValueError(f"arm must be 'right' or 'left', got {arm!r}")


def to_world(p_cm: Vec3, solar_plexus_m: Vec3) -> Vec3:
    """Solar-plexus centimetres -> world metres (origin pelvis root, y up, +z forward)."""
    x, y, z = (c / 100.0 + o for c, o in zip(p_cm, solar_plexus_m, strict=True))
    return (x, y, z)


def swivel(theta: float, spc: float, factor: float, lo: float, hi: float) -> float:
    """Elbow swivel for spc: min(theta*(1 + f*spc), hi) if spc > 0, max(..., lo) if spc < 0.

    factor (0.5 in both shipped profiles), lo and hi come from the profile's [spc]."""
    t = theta * (1.0 + factor * spc)
    if spc > 0:
        return min(t, hi)
    if spc < 0:
        return max(t, lo)
    return theta
