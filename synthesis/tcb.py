"""Cubic Hermite curves through timed keys: non-uniform Kochanek-Bartels (TCB) and monotone cubics.

The paper interpolates wrist positions with Kochanek-Bartels splines whose tension, continuity and
bias come from pwr and flt (REFERENCE.md "FLT", "PWR"). Keys sit at their real times, which are
uneven (Fitts' law), so tangents are built from *velocities* of the neighbouring chords, weighted by
the neighbouring intervals (the non-uniform form; on a uniform grid it reduces to the textbook KB
formulas, and with t = c = b = 0 to Catmull-Rom). Hand poses and wrist twist use a monotone cubic
instead (no overshoot, a repeated key is held exactly). Formulas: docs/motion.md.

Everything is vectorised: keys are evaluated at all query times at once (no loop per frame).
Outside the key range the curve holds the first / last key.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

EndCondition = Literal["clamped", "natural"]
_END_CONDITIONS: tuple[str, ...] = ("clamped", "natural")


def _check_keys(times: np.ndarray, values: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool]:
    """Validate key times / values; returns values as (K, D) and whether they were scalars."""
    t = np.asarray(times, dtype=float)
    v = np.asarray(values, dtype=float)
    if t.ndim != 1 or t.size == 0:
        raise ValueError(f"key times must be a non-empty 1-D sequence, got shape {t.shape}")
    if not np.isfinite(t).all():
        raise ValueError("key times must be finite")
    if t.size > 1:
        bad = np.flatnonzero(np.diff(t) <= 0.0)
        if bad.size:
            i = int(bad[0])
            raise ValueError(
                f"key times must be strictly increasing: key {i + 1} at {t[i + 1]:g} s "
                f"does not follow key {i} at {t[i]:g} s"
            )
    scalar = v.ndim == 1
    if scalar:
        v = v[:, None]
    if v.ndim != 2 or v.shape[0] != t.size:
        raise ValueError(f"values must have shape ({t.size},) or ({t.size}, D), got {v.shape}")
    if not np.isfinite(v).all():
        raise ValueError("key values must be finite")
    return t, v, scalar


def _check_tcb(tcb: np.ndarray | tuple[float, float, float], k: int) -> np.ndarray:
    p = np.asarray(tcb, dtype=float)
    if p.shape == (3,):
        p = np.broadcast_to(p, (k, 3))
    if p.shape != (k, 3):
        raise ValueError(f"tcb must have shape (3,) or ({k}, 3), got {p.shape}")
    ok = np.isfinite(p) & (np.abs(p) <= 1.0)
    if not ok.all():
        i = int(np.flatnonzero(~ok.all(axis=1))[0])
        raise ValueError(
            f"tension, continuity and bias must lie in [-1, 1]; key {i} has {tuple(p[i])}"
        )
    return p


def kb_tangents(
    times: np.ndarray,
    values: np.ndarray,
    tcb: np.ndarray | tuple[float, float, float] = (0.0, 0.0, 0.0),
    end: EndCondition = "clamped",
) -> tuple[np.ndarray, np.ndarray]:
    """Incoming and outgoing tangents (value per second), each (K, D), of a non-uniform KB spline.

    Interior key k, with chord velocities v- = (P_k - P_k-1)/d-, v+ = (P_k+1 - P_k)/d+:
    incoming = (c d+ v- + d d- v+)/(d- + d+), outgoing = (a d+ v- + b d- v+)/(d- + d+), where
    a = (1-T)(1+C)(1+B), b = (1-T)(1-C)(1-B), c = (1-T)(1-C)(1+B), d = (1-T)(1+C)(1-B).
    End keys: ``clamped`` = zero velocity (the arm starts from / settles into its held pose without
    a jump in velocity); ``natural`` = zero second derivative. The end keys' TCB values are unused.
    With two keys, ``natural`` is the straight line and ``clamped`` the cubic ease in/out.
    """
    if end not in _END_CONDITIONS:
        raise ValueError(f"end condition must be one of {', '.join(_END_CONDITIONS)}, got {end!r}")
    t, p, _ = _check_keys(times, values)
    k = t.size
    q = _check_tcb(tcb, k)
    m_in = np.zeros_like(p)
    m_out = np.zeros_like(p)
    if k < 2:
        return m_in, m_out
    dt = np.diff(t)[:, None]  # (K-1, 1)
    vel = np.diff(p, axis=0) / dt  # chord velocities (K-1, D)
    if k > 2:
        T, C, B = (q[1:-1, i : i + 1] for i in range(3))
        a = (1 - T) * (1 + C) * (1 + B)
        b = (1 - T) * (1 - C) * (1 - B)
        c = (1 - T) * (1 - C) * (1 + B)
        d = (1 - T) * (1 + C) * (1 - B)
        dm, dp = dt[:-1], dt[1:]
        vm, vp = vel[:-1], vel[1:]
        m_in[1:-1] = (c * dp * vm + d * dm * vp) / (dm + dp)
        m_out[1:-1] = (a * dp * vm + b * dm * vp) / (dm + dp)
    if end == "natural":
        if k == 2:
            m_out[0] = m_in[1] = vel[0]
        else:
            # Zero second derivative at the end of a Hermite segment with the other tangent known.
            m_out[0] = 1.5 * vel[0] - 0.5 * m_in[1]
            m_in[-1] = 1.5 * vel[-1] - 0.5 * m_out[-2]
    # Tangents not used by any segment mirror their partner so both arrays are meaningful.
    m_in[0], m_out[-1] = m_out[0], m_in[-1]
    return m_in, m_out


def hermite(
    times: np.ndarray,
    values: np.ndarray,
    m_out: np.ndarray,
    m_in: np.ndarray,
    t_query: np.ndarray,
) -> np.ndarray:
    """Evaluate the piecewise cubic Hermite curve through (times, values) at ``t_query``.

    Segment k uses outgoing tangent ``m_out[k]`` and incoming tangent ``m_in[k+1]`` (value per
    second). Queries outside [times[0], times[-1]] hold the end key. Returns (Q, D) or (Q,) to
    match the values' shape.
    """
    t, p, scalar = _check_keys(times, values)
    m_out = np.asarray(m_out, dtype=float).reshape(p.shape)
    m_in = np.asarray(m_in, dtype=float).reshape(p.shape)
    tq = np.asarray(t_query, dtype=float).ravel()
    if t.size == 1:
        out = np.broadcast_to(p[0], (tq.size, p.shape[1])).copy()
        return out[:, 0] if scalar else out
    tq = np.clip(tq, t[0], t[-1])
    seg = np.clip(np.searchsorted(t, tq, side="right") - 1, 0, t.size - 2)
    h = (t[seg + 1] - t[seg])[:, None]
    s = ((tq - t[seg]) / h[:, 0])[:, None]
    s2, s3 = s * s, s * s * s
    h00 = 2 * s3 - 3 * s2 + 1
    h10 = s3 - 2 * s2 + s
    h01 = -2 * s3 + 3 * s2
    h11 = s3 - s2
    out = h00 * p[seg] + h10 * h * m_out[seg] + h01 * p[seg + 1] + h11 * h * m_in[seg + 1]
    return out[:, 0] if scalar else out


def evaluate(
    times_keys: np.ndarray,
    values: np.ndarray,
    tcb: np.ndarray | tuple[float, float, float],
    t_query: np.ndarray,
    end: EndCondition = "clamped",
) -> np.ndarray:
    """Non-uniform Kochanek-Bartels spline through the keys, evaluated at ``t_query``.

    ``values`` is (K,) for a scalar (swivel) or (K, D) for vectors (wrist xyz); ``tcb`` is one
    (tension, continuity, bias) triple or one per key, each in [-1, 1]. Keys are interpolated
    exactly; before the first / after the last key the end value is held.
    """
    m_in, m_out = kb_tangents(times_keys, values, tcb, end)
    return hermite(times_keys, values, m_out, m_in, t_query)


def monotone_tangents(times: np.ndarray, values: np.ndarray) -> np.ndarray:
    """(K, D) tangents of a shape-preserving (Fritsch-Carlson / Brodlie) monotone cubic.

    Interior: the weighted harmonic mean of the neighbouring chord slopes, zero at a local extremum
    or a flat chord; end keys: zero (held). The curve never leaves the range of its two keys.
    """
    t, p, _ = _check_keys(times, values)
    m = np.zeros_like(p)
    if t.size < 3:
        return m
    h = np.diff(t)[:, None]
    delta = np.diff(p, axis=0) / h
    dm, dp = delta[:-1], delta[1:]
    hm, hp = h[:-1], h[1:]
    w1 = 2 * hp + hm
    w2 = hp + 2 * hm
    same = dm * dp > 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        hm_ = (w1 + w2) / (w1 / dm + w2 / dp)
    m[1:-1] = np.where(same, hm_, 0.0)
    return m


def monotone(times: np.ndarray, values: np.ndarray, t_query: np.ndarray) -> np.ndarray:
    """Monotone cubic interpolation of keys at ``t_query`` (holds outside the key range)."""
    m = monotone_tangents(times, values)
    return hermite(times, values, m, m, t_query)
