"""The paper's expressivity mappings as pure functions, and the key poses they resolve.

Every function here maps expressivity values (and the mapping profile's constants) to one number
or one pose; none knows about time lines, arms in use or other gestures. The scheduler
(:mod:`synthesis.schedule`) and the track layout (:mod:`synthesis.tracks`) are built on them;
:mod:`synthesis.planner` re-exports them, where tests and docs import them from.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

from .agents import Agent
from .expressivity import Expressivity
from .lexicon import ArmPose, Gesture
from .profiles import Profile
from .sectors import mirror, scale_position, to_world

Vec3 = tuple[float, float, float]
EPS = 1e-6  # s; times closer than this count as equal throughout planning


# ------------------------------------------------------------------ OAC, PWR, FLT, TMP, REP


def oac_passes(activation: float, oac: float, strict: bool = True) -> bool:
    """OAC filter: activation > 1 - oac (strict) or >= (engine); oac = 0 never passes strictly."""
    threshold = 1.0 - oac
    if strict:
        return activation > threshold + 1e-12
    return activation >= threshold - 1e-12


def continuity(flt: float, profile: Profile) -> float:
    """Kochanek-Bartels continuity of the wrist spline: gain * flt + offset, clamped to
    [-1, continuity_max] (continuity_max is 1 in paper-2005: the whole range)."""
    fl = profile.fluidity
    c = fl.continuity_gain * flt + fl.continuity_offset
    return max(-1.0, min(1.0, fl.continuity_max, c))


def tension(pwr: float, profile: Profile) -> float:
    """Kochanek-Bartels tension: tension_gain * pwr, clamped to [-1, 1]."""
    return max(-1.0, min(1.0, profile.power.tension_gain * pwr))


def bias(pwr: float, profile: Profile) -> float:
    """Kochanek-Bartels bias: bias_gain * pwr, clamped to [-1, 1]."""
    return max(-1.0, min(1.0, profile.power.bias_gain * pwr))


def hold_tension(flt: float, pwr: float, profile: Profile) -> float:
    """Tension of the keys that bound a hold (arrival at and departure from a held pose):
    tension(pwr) + hold_tension_offset + hold_tension_flt*flt + hold_tension_pwr*pwr, clamped
    to [-1, 1]. paper-2005: offsets 0, the gesture's tension. 1 makes the hold still and the
    movements into and out of it ease in and out; lower lets the hand flow through it."""
    fl = profile.fluidity
    t = (tension(pwr, profile) + fl.hold_tension_offset + fl.hold_tension_flt * flt
         + profile.power.hold_tension_pwr * pwr)
    return max(-1.0, min(1.0, t))


def stroke_end_tension(flt: float, pwr: float, profile: Profile) -> float:
    """Tension of a stroke end followed by a hold: the hold's minus
    stroke_end_tension_pwr*max(pwr, 0), clamped to [-1, 1]. Below 1 the stroke arrives at speed
    (accelerating into the end) and stops sharply or overshoots a little into the hold."""
    t = hold_tension(flt, pwr, profile) - profile.power.stroke_end_tension_pwr * max(pwr, 0.0)
    return max(-1.0, min(1.0, t))


def stroke_end_continuity(flt: float, pwr: float, profile: Profile) -> float:
    """Continuity of a stroke end followed by a hold: the gesture's minus
    stroke_end_continuity_pwr*max(pwr, 0), clamped to [-1, 1]. Toward -1 (with a tension
    below 1) the hand arrives at speed and stops dead at the stroke end: an impact."""
    c = continuity(flt, profile) - profile.power.stroke_end_continuity_pwr * max(pwr, 0.0)
    return max(-1.0, min(1.0, c))


def tcb(e: Expressivity, profile: Profile) -> tuple[float, float, float]:
    """(tension, continuity, bias) of every key of a gesture performed with ``e``."""
    return tension(e.pwr, profile), continuity(e.flt, profile), bias(e.pwr, profile)


def hand_blend(pwr: float, profile: Profile, fixed: bool) -> float:
    """Toward the fist by fist_gain*max(pwr, 0), toward lax by lax_gain*max(-pwr, 0); 0 if fixed."""
    if fixed:
        return 0.0
    b = profile.power.fist_gain * max(pwr, 0.0) - profile.power.lax_gain * max(-pwr, 0.0)
    return max(-1.0, min(1.0, b))


def repetition_retraction(pwr: float, profile: Profile) -> float:
    """Fraction of the stroke travelled back between repeated strokes: 0.6 + 0.3*pwr."""
    return profile.power.retraction_base + profile.power.retraction_pwr * pwr


def stroke_duration_scale(pwr: float, profile: Profile) -> float:
    """Factor of the stroke's movement durations: 1 - stroke_duration_pwr*max(pwr, 0). A
    powerful stroke is quicker; its end stays on the anchor and the time it saves goes to the
    pre-stroke hold (tension before the strike). 1 in paper-2005 and at pwr <= 0."""
    return 1.0 - profile.power.stroke_duration_pwr * max(pwr, 0.0)


def rest_threshold(flt: float, profile: Profile) -> float:
    """Pause (s) above which the arm returns to rest between gestures: 1.0 + 1.0*flt."""
    return profile.fluidity.rest_threshold_base + profile.fluidity.rest_threshold_flt * flt


def hold_duration(base: float, tmp: float, profile: Profile, flt: float = 0.0) -> float:
    """A pre- or post-stroke hold of ``base`` s shortened by tmp and by flt:
    base * (1 - hold_tmp_k*tmp) * (1 - hold_flt_k*flt), never below 0."""
    k = profile.fluidity.hold_flt_k
    return max(0.0, base * (1.0 - profile.timing.hold_tmp_k * tmp) * (1.0 - k * flt))


def horizon_length(rep: float, t_rheme: float, x: float) -> float:
    """Look-ahead span from the rheme start for stroke expansion (docs/reference.md, "REP").

    ``x`` is the profile's ``repetition.horizon_x`` (the paper only says x > 1).

    rep = -1: 0 (no expansion); -1 < rep <= 0: (1 + rep) * t_rheme (rep = 0: the rheme);
    rep > 0: x * (1 + rep) * t_rheme, beyond the rheme's end.
    """
    if rep <= -1.0:
        return 0.0
    if rep <= 0.0:
        return (1.0 + rep) * t_rheme
    return x * (1.0 + rep) * t_rheme


def select_repetitions(anchor: float, accents: Sequence[float], horizon_end: float,
                       min_interval: float) -> tuple[float, ...]:
    """Stroke-end times: the anchor, then each later accent up to the horizon that is at least
    ``min_interval`` after the previous stroke end."""
    ends = [anchor]
    for a in sorted(accents):
        if a <= anchor + EPS or a > horizon_end + EPS:
            continue
        if a - ends[-1] >= min_interval - EPS:
            ends.append(a)
    return tuple(ends)


# ------------------------------------------------------------------ SPC: key poses in space


@dataclass(frozen=True)
class ResolvedKey:
    """A lexicon key pose resolved for one arm and one expressivity (world metres)."""

    phase: str  # the lexicon phase: preparation | stroke_start | stroke | stroke_end | retraction
    wrist: Vec3  # m, world frame, spc-scaled and mirrored for the left arm
    palm: str
    hand: str
    hand_fixed: bool  # the hand shape is fixed: pwr does not blend it
    speed: str  # qualitative speed of the movement arriving at this key


def powered_stroke(keys: tuple[ResolvedKey, ...], gesture: Gesture, pwr: float,
                   profile: Profile) -> tuple[ResolvedKey, ...]:
    """The key poses of ``gesture`` with pwr's shaping of its stroke, or ``keys`` itself when
    nothing changes (paper-2005, pwr = 0).

    pwr > 0, wind-up (anticipation): the stroke-start pose is pulled back against the stroke's
    first segment by windup_pwr*pwr of that segment, so the preparation ends there, the
    pre-stroke hold holds it and the strike travels further. pwr < 0, a weak stroke: it falls
    short, its end pulled back along the stroke's last segment by shortfall_pwr*(-pwr) of it,
    and it sags, every stroke pose (start, inner keys, end, and so both holds) sag_pwr*(-pwr) m
    lower: the arm's weight is not held up. A key's fixed position axes (an emblem's) are never moved."""
    pw = profile.power
    windup = pw.windup_pwr * max(pwr, 0.0)
    shortfall = pw.shortfall_pwr * max(-pwr, 0.0)
    sag = pw.sag_pwr * max(-pwr, 0.0)
    start, end = gesture.index_of("stroke_start"), gesture.index_of("stroke_end")
    if (windup == 0.0 and shortfall == 0.0 and sag == 0.0) or end <= start:
        return keys
    out = list(keys)

    def moved(i: int, delta: Vec3) -> None:
        fixed = gesture.keys[i].fixed
        w = out[i].wrist
        out[i] = replace(out[i], wrist=(w[0] + (0.0 if "x" in fixed else delta[0]),
                                        w[1] + (0.0 if "y" in fixed else delta[1]),
                                        w[2] + (0.0 if "z" in fixed else delta[2])))

    if windup > 0.0:
        (sx, sy, sz), (nx, ny, nz) = keys[start].wrist, keys[start + 1].wrist
        moved(start, (-windup * (nx - sx), -windup * (ny - sy), -windup * (nz - sz)))
    if shortfall > 0.0:
        (px, py, pz), (ex, ey, ez) = keys[end - 1].wrist, keys[end].wrist
        moved(end, (-shortfall * (ex - px), -shortfall * (ey - py), -shortfall * (ez - pz)))
    if sag > 0.0:
        for i in range(start, end + 1):
            moved(i, (0.0, -sag, 0.0))
    return tuple(out)


def resolve_pose(pose: ArmPose, fixed: frozenset[str], arm: str, spc: float, factors: Vec3,
                 profile: Profile) -> Vec3:
    """Sector/position (cm, right arm) -> spc-scaled, mirrored, world metres."""
    p = scale_position(pose.centimetres(profile.spatial.z_factor_below), spc, factors, fixed)
    return to_world(mirror(p, arm), profile.spatial.solar_plexus)


def resolve_keys(gesture: Gesture, role: str, arm: str, e: Expressivity, agent: Agent,
                 profile: Profile) -> tuple[ResolvedKey, ...]:
    """Every key pose of ``gesture`` as performed by ``arm`` in ``role`` ("main" | "second")."""
    factors = agent.factors(e.spc, profile.spatial.expand, profile.spatial.contract)
    out = []
    for k in gesture.keys:
        pose = k.pose_for(role)
        out.append(ResolvedKey(k.phase, resolve_pose(pose, k.fixed, arm, e.spc, factors, profile),
                               pose.palm, pose.hand, "hand" in k.fixed, k.speed))
    return tuple(out)
