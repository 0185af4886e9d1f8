"""TMP: segment durations from a simplified Fitts' law (docs/reference.md, "TMP").

T = a + b * log2(D + 1), D in centimetres; b = b0 * (1 - k*tmp) * (1 - s_scale*s) where s is the
transition's qualitative speed (-2 very slow .. +2 very fast). Movements shorter than the minimum
take a alone (the log term of a tiny movement is noise).
"""

from __future__ import annotations

import math

from .vocab import SPEEDS


def speed_step(speed: str | int) -> int:
    """The integer step of a qualitative speed name (slow = -1, fast = +1, ...)."""
    if isinstance(speed, int):
        if not -2 <= speed <= 2:
            raise ValueError(f"speed step must be in [-2, 2], got {speed}")
        return speed
    try:
        return SPEEDS[speed]
    except KeyError:
        raise ValueError(f"unknown speed {speed!r}; expected one of {', '.join(SPEEDS)}") from None


def fitts_b(tmp: float, b0: float, k: float, step: float, speed_scale: float) -> float:
    """Velocity coefficient b = b0 * (1 - k*tmp) * (1 - speed_scale*s); tmp = +1 is quick.

    `step` is the qualitative speed step s (`speed_step(name)`, -2 .. 2, plus a stroke's bonus);
    b0, k and speed_scale come from the profile's [timing] (docs/reference.md, "TMP"): no
    defaults here, so a profile cannot be bypassed by accident."""
    b = b0 * (1.0 - k * tmp) * (1.0 - speed_scale * step)
    if b <= 0:
        raise ValueError(f"Fitts b = {b:g} <= 0 at tmp = {tmp:g}, speed step {step:g}: lower tmp_k or speed_scale")
    return b


def segment_duration(distance_cm: float, a: float, b: float, min_movement_cm: float) -> float:
    """T = a + b*log2(D + 1) for a linear segment of D cm; a alone below the minimum movement."""
    if distance_cm < 0 or not math.isfinite(distance_cm):
        raise ValueError(f"distance must be a finite non-negative number, got {distance_cm}")
    if distance_cm < min_movement_cm:
        return a
    return a + b * math.log2(distance_cm + 1.0)


def distance_cm(p: tuple[float, float, float], q: tuple[float, float, float]) -> float:
    """Euclidean distance between two world points in metres, returned in centimetres."""
    return 100.0 * math.dist(p, q)
