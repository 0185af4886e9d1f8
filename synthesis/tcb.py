"""Cubic Hermite curves through timed keys: non-uniform Kochanek-Bartels (TCB) and monotone cubics.

The paper interpolates wrist positions with Kochanek-Bartels splines whose tension, continuity and
bias come from pwr and flt (docs/reference.md, "FLT", "PWR"). Keys sit at their real times, which are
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
    return _kb_core(t, p, _check_tcb(tcb, t.size), end)


def _ends(starts: tuple[int, ...], k: int) -> list[int]:
    """Rows of the first and the last key of every stacked track."""
    return [*starts, *(s - 1 for s in starts[1:]), k - 1]


def _kb_core(t: np.ndarray, p: np.ndarray, q: np.ndarray, end: str = "clamped",
             starts: tuple[int, ...] = (0,)) -> tuple[np.ndarray, np.ndarray]:
    """:func:`kb_tangents` on keys already checked: (K,) times, (K, D) values, (K, 3) TCB.

    ``starts``: first rows of several tracks stacked one after the other (both arms of a plan),
    each with its own clamped ends; row for row the same arithmetic as one call per track.
    """
    k = t.size
    m_in = np.zeros_like(p)
    m_out = np.zeros_like(p)
    if k < 2:
        return m_in, m_out
    dt = (t[1:] - t[:-1])[:, None]  # (K-1, 1)
    if len(starts) > 1:  # chords from one track into the next: any finite value, unused
        dt[[s - 1 for s in starts[1:]]] = 1.0
    vel = (p[1:] - p[:-1]) / dt  # chord velocities (K-1, D)
    if k > 2:
        one_t = 1 - q[1:-1, 0:1]
        tc_p, tc_m = one_t * (1 + q[1:-1, 1:2]), one_t * (1 - q[1:-1, 1:2])
        b_p, b_m = 1 + q[1:-1, 2:3], 1 - q[1:-1, 2:3]
        a, b, c, d = tc_p * b_p, tc_m * b_m, tc_m * b_p, tc_p * b_m
        dm, dp = dt[:-1], dt[1:]
        vm, vp = vel[:-1], vel[1:]
        ds = dm + dp
        m_in[1:-1] = (c * dp * vm + d * dm * vp) / ds
        m_out[1:-1] = (a * dp * vm + b * dm * vp) / ds
    if end == "natural":
        if k == 2:
            m_out[0] = m_in[1] = vel[0]
        else:
            # Zero second derivative at the end of a Hermite segment with the other tangent known.
            m_out[0] = 1.5 * vel[0] - 0.5 * m_in[1]
            m_in[-1] = 1.5 * vel[-1] - 0.5 * m_out[-2]
    # Tangents not used by any segment mirror their partner so both arrays are meaningful.
    m_in[0], m_out[-1] = m_out[0], m_in[-1]
    if len(starts) > 1:  # clamped ends of every stacked track
        e = _ends(starts, k)
        m_in[e] = 0.0
        m_out[e] = 0.0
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
    out = _hermite_core(p, m_out, m_in, _basis(t, tq))
    return out[:, 0] if scalar else out


# (segment of each query or None for a single key, the next key of each query, then the four
# Hermite weights, each (Q, 1), the tangent ones already multiplied by the segment length):
# computed once per query grid and shared by every curve through the same key times (wrist,
# swivel, palm and fingers of both arms).
_Basis = tuple[np.ndarray | None, np.ndarray | None, np.ndarray, np.ndarray, np.ndarray, np.ndarray]


def _basis(t: np.ndarray, tq: np.ndarray, starts: tuple[int, ...] = (0,)) -> _Basis:
    """Hermite weights of (Q,) queries ``tq`` on checked (K,) key times ``t``.

    With several stacked tracks (``starts``: first row of each) the result has Q rows per track,
    track after track, with segments indexing the stacked keys; a one-key track is held.
    """
    if len(starts) == 1:
        if t.size == 1:
            ones = np.ones((tq.size, 1))
            return None, None, ones, ones, ones, ones
        tq = np.minimum(np.maximum(tq, t[0]), t[-1])
        seg = np.minimum(np.maximum(np.searchsorted(t, tq, side="right") - 1, 0), t.size - 2)
        nxt = seg + 1
    else:
        bounds = (*starts, t.size)
        qs, segs, nxts = [], [], []
        for a, b in zip(bounds[:-1], bounds[1:], strict=False):
            ta = t[a:b]
            q = np.minimum(np.maximum(tq, ta[0]), ta[-1])
            if b - a == 1:  # held: segment length 1 at s = 0 gives the weights (1, 0, 0, 0)
                seg = np.full(tq.size, a)
                nx = seg
            else:
                seg = np.minimum(np.maximum(np.searchsorted(ta, q, side="right") - 1, 0),
                                 b - a - 2) + a
                nx = seg + 1
            qs.append(q)
            segs.append(seg)
            nxts.append(nx)
        tq, seg, nxt = np.concatenate(qs), np.concatenate(segs), np.concatenate(nxts)
    t_lo = t[seg]
    h = (t[nxt] - t_lo)[:, None]
    if len(starts) > 1:
        h[seg == nxt] = 1.0
    s = ((tq - t_lo) / h[:, 0])[:, None]
    s2 = s * s
    s3 = s2 * s
    h00 = 2 * s3 - 3 * s2 + 1
    h10 = s3 - 2 * s2 + s
    h01 = -2 * s3 + 3 * s2
    h11 = s3 - s2
    return seg, nxt, h00, h10 * h, h01, h11 * h


def _hermite_core(p: np.ndarray, m_out: np.ndarray, m_in: np.ndarray, basis: _Basis) -> np.ndarray:
    """(Q, D) Hermite curve of checked (K, D) keys and tangents with precomputed ``basis``."""
    seg, nxt, h00, h10h, h01, h11h = basis
    if seg is None or nxt is None:  # one key: held
        return np.broadcast_to(p[0], (h00.shape[0], p.shape[1])).copy()
    return h00 * p[seg] + h10h * m_out[seg] + h01 * p[nxt] + h11h * m_in[nxt]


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
    return _monotone_core(t, p)


def _monotone_core(t: np.ndarray, p: np.ndarray, starts: tuple[int, ...] = (0,)) -> np.ndarray:
    """:func:`monotone_tangents` on keys already checked: (K,) times, (K, D) values.

    ``starts`` as in :func:`_kb_core`: stacked tracks, each with held ends.
    """
    m = np.zeros_like(p)
    if t.size < 3:
        return m
    h = (t[1:] - t[:-1])[:, None]
    if len(starts) > 1:  # chords from one track into the next: any finite value, unused
        h[[s - 1 for s in starts[1:]]] = 1.0
    delta = (p[1:] - p[:-1]) / h
    dm, dp = delta[:-1], delta[1:]
    hm, hp = h[:-1], h[1:]
    w1 = 2 * hp + hm
    w2 = hp + 2 * hm
    same = dm * dp > 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        hm_ = (w1 + w2) / (w1 / dm + w2 / dp)
    m[1:-1] = np.where(same, hm_, 0.0)
    if len(starts) > 1:
        m[_ends(starts, t.size)] = 0.0
    return m


def monotone(times: np.ndarray, values: np.ndarray, t_query: np.ndarray) -> np.ndarray:
    """Monotone cubic interpolation of keys at ``t_query`` (holds outside the key range)."""
    m = monotone_tangents(times, values)
    return hermite(times, values, m, m, t_query)
