"""The gesture planner: from tags (or one lexeme) and expressivity to a timed GesturePlan.

Steps, each a mapping of the paper (constants from the mapping profile):
1. OAC filter: a tag is gestured only if activation > 1 - oac (strict, see profile).
2. Lexicon matching of the tag's communicative function.
3. Geometry: key poses in McNeill sectors, scaled by spc (fixed axes untouched), mirrored for the
   left arm, in world metres; elbow swivel from spc; hand blend from pwr where the hand is not fixed;
   TCB parameters from flt and pwr.
4. Timing: the (first) stroke end on the stressed word; stroke, pre-stroke hold and preparation
   backwards by Fitts' law; post-stroke hold and retraction forwards.
5. Stroke expansion (rep): repeated strokes on the following accents inside the horizon, with a
   hold key at 20 % and a retraction key at 70 % of each interval.
6. Arms: two-handed gestures take both arms; one-handed ones the dominant arm, or the other arm when
   the dominant one is still busy. Between two gestures on an arm: back to rest if the pause exceeds
   1.0 + 1.0*flt s, else the retraction of the first joins the preparation of the next.
Impossible timing (a stroke that cannot be reached from the previous one on either arm) raises
:class:`SynthesisInputError` naming both tags and their lines, or drops the later gesture when
``conflicts="drop"``.

Key phases in the produced tracks: rest, preparation (incl. the rest key where it starts),
pre_stroke_hold (arrival at the stroke-start pose), stroke_start (and any keys inside the stroke),
stroke_end (every stroke end, repetitions included), post_stroke_hold (end of a hold at a stroke
end: the relax key and the 20 % hold key of a repetition), retraction (lexicon retraction keys and
the 70 % key of a repetition).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any

from .agents import Agent
from .animation import RealisedGesture
from .errors import SynthesisInputError, UnmatchedFunctionsError
from .expressivity import Expressivity
from .fitts import distance_cm, fitts_b, segment_duration, speed_step
from .lexicon import ArmPose, Gesture, Lexicon
from .markup import FunctionTag, Utterance
from .plan import ArmKey, GesturePlan
from .profiles import Profile
from .sectors import mirror, scale_position, spc_factors, swivel, to_world

Vec3 = tuple[float, float, float]
EPS = 1e-6


# ------------------------------------------------------------------ pure mappings


def oac_passes(activation: float, oac: float, strict: bool = True) -> bool:
    """OAC filter: activation > 1 - oac (strict) or >= (engine); oac = 0 never passes strictly."""
    threshold = 1.0 - oac
    if strict:
        return activation > threshold + 1e-12
    return activation >= threshold - 1e-12


def continuity(flt: float, profile: Profile) -> float:
    """Kochanek-Bartels continuity of the wrist spline: gain * flt + offset, clamped to [-1, 1]."""
    c = profile.fluidity.continuity_gain * flt + profile.fluidity.continuity_offset
    return max(-1.0, min(1.0, c))


def tension(pwr: float, profile: Profile) -> float:
    return max(-1.0, min(1.0, profile.power.tension_gain * pwr))


def bias(pwr: float, profile: Profile) -> float:
    return max(-1.0, min(1.0, profile.power.bias_gain * pwr))


def hand_blend(pwr: float, profile: Profile, fixed: bool) -> float:
    """Toward the fist by fist_gain*max(pwr, 0), toward lax by lax_gain*max(-pwr, 0); 0 if fixed."""
    if fixed:
        return 0.0
    b = profile.power.fist_gain * max(pwr, 0.0) - profile.power.lax_gain * max(-pwr, 0.0)
    return max(-1.0, min(1.0, b))


def repetition_retraction(pwr: float, profile: Profile) -> float:
    """Fraction of the stroke travelled back between repeated strokes: 0.6 + 0.3*pwr."""
    return profile.power.retraction_base + profile.power.retraction_pwr * pwr


def rest_threshold(flt: float, profile: Profile) -> float:
    """Pause (s) above which the arm returns to rest between gestures: 1.0 + 1.0*flt."""
    return profile.fluidity.rest_threshold_base + profile.fluidity.rest_threshold_flt * flt


def hold_duration(base: float, tmp: float, profile: Profile) -> float:
    return max(0.0, base * (1.0 - profile.timing.hold_tmp_k * tmp))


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


# ------------------------------------------------------------------ geometry


@dataclass(frozen=True)
class GKey:
    """A lexicon key pose resolved for one arm and one expressivity."""

    phase: str
    wrist: Vec3
    palm: str
    hand: str
    hand_fixed: bool
    speed: str


def resolve_pose(pose: ArmPose, fixed: frozenset[str], arm: str, spc: float, factors: Vec3,
                 profile: Profile) -> Vec3:
    """Sector/position (cm, right arm) -> spc-scaled, mirrored, world metres."""
    p = scale_position(pose.position, spc, factors, fixed)
    return to_world(mirror(p, arm), profile.spatial.solar_plexus)


def gesture_keys(g: Gesture, role: str, arm: str, e: Expressivity, agent: Agent,
                 profile: Profile) -> list[GKey]:
    factors = agent.factors(e.spc, profile.spatial.expand, profile.spatial.contract)
    factors = spc_factors(e.spc, factors, factors)
    out = []
    for k in g.keys:
        pose = k.pose_for(role)
        out.append(GKey(k.phase, resolve_pose(pose, k.fixed, arm, e.spc, factors, profile),
                        pose.palm, pose.hand, "hand" in k.fixed, k.speed))
    return out


# ------------------------------------------------------------------ instances


@dataclass
class Instance:
    """One gesture to perform: what, when (anchor = first stroke end) and how."""

    gesture: Gesture
    anchor: float
    e: Expressivity
    accents: tuple[float, ...] = ()
    horizon_end: float = -math.inf
    tag: FunctionTag | None = None
    arms: tuple[str, ...] = ()  # assigned arms
    roles: dict[str, str] = field(default_factory=dict)  # arm -> "main" | "second"
    keys: dict[str, list[GKey]] = field(default_factory=dict)
    stroke_ends: tuple[float, ...] = ()
    t_ss: float = 0.0
    t_ready: float = 0.0
    t_relax: float = 0.0

    @property
    def label(self) -> str:
        if self.tag is None:
            return f"gesture {self.gesture.name!r}"
        return f"tag {self.tag.id!r} ({self.tag.name}, line {self.tag.line})"


class Planner:
    """Schedules instances on the two arms and builds the key tracks."""

    def __init__(self, profile: Profile, agent: Agent, conflicts: str = "error",
                 source: str = "") -> None:
        if conflicts not in ("error", "drop"):
            raise ValueError("conflicts must be 'error' or 'drop'")
        self.p = profile
        self.agent = agent
        self.conflicts = conflicts
        self.source = source
        self.rest = {"right": profile.body.rest_wrist_right, "left": profile.body.rest_wrist_left}
        self.dropped: list[str] = []
        # Pure per-plan lookups, kept for the planner's lifetime (one plan): the resolved key
        # poses of a gesture (an instance is prepared once per arm option, and a single gesture
        # twice), and the TCB triple and default swivel of an expressivity. Keyed by identity;
        # the value holds the key objects so an id cannot be reused while cached.
        self._keys_memo: dict[tuple[int, str, str, int], tuple[Gesture, Expressivity, list[GKey]]] = {}
        self._e_memo: dict[int, tuple[Expressivity, tuple[float, float, float], float]] = {}

    # --- timing helpers
    def seg(self, a: Vec3, b: Vec3, e: Expressivity, speed: str, stroke: bool = False) -> float:
        """Fitts duration of one linear segment a -> b arriving at a key of ``speed``."""
        t = self.p.timing
        s = speed_step(speed) + (t.stroke_speed_bonus if stroke else 0.0)
        s = max(-2.0, min(2.0, s))
        try:
            bb = fitts_b(e.tmp, t.fitts_b, t.tmp_k, s, t.speed_scale)
        except ValueError as exc:
            raise SynthesisInputError(f"profile {self.p.name!r}: {exc} (timing.tmp_k, timing.speed_scale)",
                                      self.p.path or None) from None
        return segment_duration(distance_cm(a, b), t.fitts_a, bb, t.min_movement_cm)

    def chain(self, points: Sequence[Vec3], speeds: Sequence[str], e: Expressivity,
              stroke: bool = False) -> list[float]:
        """Durations of the segments points[i] -> points[i+1] (speed of the arriving key)."""
        return [self.seg(points[i], points[i + 1], e, speeds[i + 1], stroke)
                for i in range(len(points) - 1)]

    def pre_hold(self, e: Expressivity) -> float:
        return hold_duration(self.p.timing.pre_stroke_hold, e.tmp, self.p)

    def post_hold(self, e: Expressivity) -> float:
        return hold_duration(self.p.timing.post_stroke_hold, e.tmp, self.p)

    # --- per-instance geometry and core timing
    def prepare(self, inst: Instance, arms: tuple[str, ...], roles: dict[str, str]) -> None:
        inst.arms, inst.roles = arms, roles
        inst.keys = {a: self._gesture_keys(inst.gesture, roles[a], a, inst.e) for a in arms}
        stroke_d = max(sum(self.stroke_durations(inst, a)) for a in arms)
        inst.t_ss = inst.anchor - stroke_d
        inst.t_ready = inst.t_ss - self.pre_hold(inst.e)
        if not inst.stroke_ends:
            inst.stroke_ends = select_repetitions(
                inst.anchor, inst.accents, inst.horizon_end, self.p.repetition.min_repeat_interval)
        inst.t_relax = inst.stroke_ends[-1] + self.post_hold(inst.e)

    def _gesture_keys(self, g: Gesture, role: str, arm: str, e: Expressivity) -> list[GKey]:
        """:func:`gesture_keys` for this planner's agent and profile, computed once per plan."""
        key = (id(g), role, arm, id(e))
        hit = self._keys_memo.get(key)
        if hit is None or hit[0] is not g or hit[1] is not e:
            hit = self._keys_memo[key] = (g, e, gesture_keys(g, role, arm, e, self.agent, self.p))
        return list(hit[2])

    def _e_params(self, e: Expressivity) -> tuple[tuple[float, float, float], float]:
        """(tension, continuity, bias) and the default elbow swivel at ``e``, once per plan."""
        hit = self._e_memo.get(id(e))
        if hit is None or hit[0] is not e:
            sp = self.p.spatial
            sw = swivel(sp.swivel_default, e.spc, sp.swivel_spc_factor, sp.swivel_min, sp.swivel_max)
            hit = self._e_memo[id(e)] = (e, self.tcb(e), sw)
        return hit[1], hit[2]

    def stroke_keys(self, inst: Instance, arm: str) -> list[GKey]:
        g = inst.gesture
        ks = inst.keys[arm]
        return ks[g.index_of("stroke_start"): g.index_of("stroke_end") + 1]

    def stroke_durations(self, inst: Instance, arm: str) -> list[float]:
        sk = self.stroke_keys(inst, arm)
        return self.chain([k.wrist for k in sk], [k.speed for k in sk], inst.e, stroke=True)

    def prep_keys(self, inst: Instance, arm: str) -> list[GKey]:
        return inst.keys[arm][: inst.gesture.index_of("stroke_start")]

    def retr_keys(self, inst: Instance, arm: str) -> list[GKey]:
        return inst.keys[arm][inst.gesture.index_of("stroke_end") + 1:]

    def ss_key(self, inst: Instance, arm: str) -> GKey:
        return inst.keys[arm][inst.gesture.index_of("stroke_start")]

    def se_key(self, inst: Instance, arm: str) -> GKey:
        return inst.keys[arm][inst.gesture.index_of("stroke_end")]

    def prep_from(self, inst: Instance, arm: str, origin: Vec3) -> list[float]:
        pts = [origin] + [k.wrist for k in self.prep_keys(inst, arm)] + [self.ss_key(inst, arm).wrist]
        sp = ["normal"] + [k.speed for k in self.prep_keys(inst, arm)] + [self.ss_key(inst, arm).speed]
        return self.chain(pts, sp, inst.e)

    def retract_to(self, inst: Instance, arm: str, target: Vec3) -> list[float]:
        rk = self.retr_keys(inst, arm)
        pts = [self.se_key(inst, arm).wrist] + [k.wrist for k in rk] + [target]
        sp = ["normal"] + [k.speed for k in rk] + ["normal"]
        return self.chain(pts, sp, inst.e)

    def fits_after(self, prev: Instance, cur: Instance, arm: str) -> bool:
        """Can ``arm`` go from prev's last stroke end to cur's stroke start in time?"""
        if arm not in cur.keys:
            return True
        need = self.seg(self.se_key(prev, arm).wrist, self.ss_key(cur, arm).wrist, cur.e,
                        "normal")
        return cur.t_ss - prev.stroke_ends[-1] >= need - EPS

    def arms_for(self, g: Gesture) -> tuple[tuple[str, ...], dict[str, str]]:
        """The arms (and roles) a gesture uses on this agent: dominant first for one hand."""
        dominant = self.agent.handedness
        other = "left" if dominant == "right" else "right"
        if g.two_handed:
            return (dominant, other), {dominant: "main", other: "second"}
        a = dominant if g.side == "right" else other
        return (a,), {a: "main"}

    def anchor_offset(self, g: Gesture, e: Expressivity, sync: str) -> float:
        """Seconds from the chosen sync point to the first stroke end (0 for the stroke end).

        A tag may bind another BML sync point to its stressed word; the preparation is then timed
        from rest, the stroke and hold as usual.
        """
        if sync in ("stroke", "stroke_end"):
            return 0.0
        probe = Instance(g, 0.0, e)
        arms, roles = self.arms_for(g)
        self.prepare(probe, arms, roles)
        if sync == "stroke_start":
            return -probe.t_ss
        if sync == "ready":
            return -probe.t_ready
        return max(sum(self.prep_from(probe, a, self.rest[a])) for a in arms) - probe.t_ready

    # --- scheduling
    def schedule(self, instances: list[Instance]) -> list[Instance]:
        dominant = self.agent.handedness
        other = "left" if dominant == "right" else "right"
        last: dict[str, Instance | None] = {"right": None, "left": None}
        done: list[Instance] = []
        for inst in sorted(instances, key=lambda i: (i.anchor, i.tag.line if i.tag else 0)):
            g = inst.gesture
            options: list[tuple[tuple[str, ...], dict[str, str]]]
            if g.two_handed:
                options = [((dominant, other), {dominant: "main", other: "second"})]
            else:
                first = dominant if g.side == "right" else other
                second = other if first == dominant else dominant
                options = [((first,), {first: "main"}), ((second,), {second: "main"})]
            placed = False
            for arms, roles in options:
                self.prepare(inst, arms, roles)
                if all(self._make_room(last[a], inst, a) for a in arms):
                    placed = True
                    break
            if not placed:
                arms, roles = options[0]
                self.prepare(inst, arms, roles)
                prev = next(p for a in arms if (p := last[a]) is not None
                            and not self.fits_after(p, inst, a))
                msg = (f"impossible timing: the stroke of {inst.label} at {inst.anchor:.2f} s "
                       f"cannot be reached after the stroke of {prev.label} ending at "
                       f"{prev.stroke_ends[-1]:.2f} s on either arm (the strokes overlap)")
                if self.conflicts == "error":
                    raise SynthesisInputError(msg, self.source or None,
                                              inst.tag.line if inst.tag else None)
                self.dropped.append(msg)
                continue
            for a in inst.arms:
                last[a] = inst
            done.append(inst)
        return done

    def _make_room(self, prev: Instance | None, cur: Instance, arm: str) -> bool:
        """True if cur fits after prev on arm, dropping prev's trailing repetitions if needed."""
        if prev is None:
            return True
        if self.fits_after(prev, cur, arm):
            return True
        ends = prev.stroke_ends
        while len(ends) > 1:
            ends = ends[:-1]
            trial = Instance(prev.gesture, prev.anchor, prev.e, keys=prev.keys, stroke_ends=ends)
            if self.fits_after(trial, cur, arm):
                prev.stroke_ends = ends
                prev.t_relax = ends[-1] + self.post_hold(prev.e)
                return True
        return False

    # --- tracks
    def tcb(self, e: Expressivity) -> tuple[float, float, float]:
        return tension(e.pwr, self.p), continuity(e.flt, self.p), bias(e.pwr, self.p)

    def build(self, instances: list[Instance], speech_end: float = 0.0,
              meta: dict[str, Any] | None = None) -> GesturePlan:
        """Shift so the first movement starts after the lead-in, then lay out both arm tracks."""
        starts = []
        for arm in ("right", "left"):
            mine = [i for i in instances if arm in i.arms]
            if mine:
                first = mine[0]
                starts.append(first.t_ready - sum(self.prep_from(first, arm, self.rest[arm])))
        shift = round(max(0.0, self.p.timing.lead_in - min(starts)), 9) if starts else 0.0
        for inst in instances:
            inst.anchor += shift
            inst.t_ss += shift
            inst.t_ready += shift
            inst.t_relax += shift
            inst.stroke_ends = tuple(t + shift for t in inst.stroke_ends)
        tracks: dict[str, list[ArmKey]] = {}
        phases: dict[int, dict[str, float]] = {i: {} for i in range(len(instances))}
        ends: list[float] = [speech_end + shift]
        for arm in ("right", "left"):
            keys, end = self._track(arm, instances, phases)
            tracks[arm] = keys
            ends.append(end)
        duration = max(ends) + self.p.timing.tail
        for arm in ("right", "left"):
            k = tracks[arm]
            if duration > k[-1].time + EPS:
                k.append(_replace_time(k[-1], duration, "rest", None))
        gestures = []
        for i, inst in enumerate(instances):
            pt = phases[i]
            gestures.append(RealisedGesture(
                lexeme=inst.gesture.name, category=inst.gesture.category,
                side="both" if len(inst.arms) == 2 else inst.arms[0],
                strokes=len(inst.stroke_ends),
                phase_times={k: round(pt[k], 6) for k in
                             ("start", "ready", "stroke_start", "stroke", "stroke_end", "relax",
                              "end")},
                stroke_ends=tuple(round(t, 6) for t in inst.stroke_ends),
                tag_id=inst.tag.id if inst.tag else None,
                expressivity=inst.e.as_dict(),
            ))
        m = dict(meta or {})
        if "words" in m:  # speech moves with the gestures onto the animation's time axis
            m["words"] = [(w, s + shift, e + shift) for w, s, e in m["words"]]
        m["time_offset"] = round(shift, 9)
        m["dropped"] = list(self.dropped)
        return GesturePlan(duration, tuple(tracks["right"]), tuple(tracks["left"]),
                           tuple(gestures), m)

    def _key(self, t: float, wrist: Vec3, gk: GKey | None, phase: str, e: Expressivity,
             gi: int | None, arm: str, sw: float | None = None, palm: str | None = None,
             hand: str | None = None, blend: float | None = None) -> ArmKey:
        (tt, cc, bb), sw_default = self._e_params(e)
        if sw is None:
            sw = sw_default
        if gk is not None:
            palm = palm or gk.palm
            hand = hand or gk.hand
            blend = hand_blend(e.pwr, self.p, gk.hand_fixed) if blend is None else blend
        wx, wy, wz = map(float, wrist)
        return ArmKey(time=t, wrist=(wx, wy, wz), swivel=sw,
                      palm=palm or self.p.body.rest_palm, hand_shape=hand or self.p.body.rest_hand,
                      hand_blend=0.0 if blend is None else blend, tension=tt, continuity=cc,
                      bias=bb, phase=phase, gesture_index=gi)

    def _rest_key(self, t: float, arm: str, e: Expressivity, phase: str,
                  gi: int | None) -> ArmKey:
        return self._key(t, self.rest[arm], None, phase, e, gi, arm,
                         sw=self.p.spatial.swivel_default)

    def _track(self, arm: str, instances: list[Instance],
               phases: dict[int, dict[str, float]]) -> tuple[list[ArmKey], float]:
        mine = [(i, inst) for i, inst in enumerate(instances) if arm in inst.arms]
        first_e = mine[0][1].e if mine else Expressivity()
        keys: list[ArmKey] = [self._rest_key(0.0, arm, first_e, "rest", None)]

        def add(k: ArmKey) -> None:
            if k.time <= keys[-1].time + EPS:
                if math.dist(k.wrist, keys[-1].wrist) < 1e-9 and k.time >= keys[-1].time - EPS:
                    keys[-1] = _replace_time(k, keys[-1].time, k.phase, k.gesture_index)
                    return
                raise SynthesisInputError(
                    f"internal timing error on the {arm} arm: key at {k.time:.4f} s after "
                    f"{keys[-1].time:.4f} s", self.source or None)
            keys.append(k)

        end = 0.0
        for n, (gi, inst) in enumerate(mine):
            e = inst.e
            ss, se = self.ss_key(inst, arm), self.se_key(inst, arm)
            prev = mine[n - 1][1] if n > 0 else None
            t_ready, t_ss = inst.t_ready, inst.t_ss
            if prev is None:
                prep_d = self.prep_from(inst, arm, self.rest[arm])
                t0 = t_ready - sum(prep_d)
                add(self._rest_key(t0, arm, e, "preparation", gi))
                self._lay_prep(inst, arm, gi, t_ready, prep_d, add)
                phases[gi]["start"] = min(phases[gi].get("start", t0), t0)
            else:
                pgi = mine[n - 1][0]
                t_ready = self._between(prev, pgi, inst, gi, arm, add, phases)
            if t_ss - t_ready > EPS:
                add(self._key(t_ready, ss.wrist, ss, "pre_stroke_hold", e, gi, arm))
            phases[gi].setdefault("ready", t_ready)
            phases[gi]["ready"] = min(phases[gi]["ready"], t_ready)
            # stroke
            sk = self.stroke_keys(inst, arm)
            sd = self.stroke_durations(inst, arm)
            total = sum(sd)
            scale = (inst.anchor - t_ss) / total if total > 0 else 1.0
            t = t_ss
            add(self._key(t, ss.wrist, ss, "stroke_start", e, gi, arm))
            for k, d in zip(sk[1:-1], sd[:-1], strict=False):
                t += d * scale
                add(self._key(t, k.wrist, k, "stroke_start", e, gi, arm))
            add(self._key(inst.anchor, se.wrist, se, "stroke_end", e, gi, arm))
            phases[gi].update(stroke_start=t_ss, stroke=inst.anchor)
            # repetitions (stroke expansion)
            r = repetition_retraction(e.pwr, self.p)
            (sx, sy, sz), (ax, ay, az) = se.wrist, ss.wrist
            back = (sx + r * (ax - sx), sy + r * (ay - sy), sz + r * (az - sz))
            for t_a, t_b in zip(inst.stroke_ends, inst.stroke_ends[1:], strict=False):
                dt = t_b - t_a
                add(self._key(t_a + self.p.power.repeat_hold_fraction * dt, se.wrist, se,
                              "post_stroke_hold", e, gi, arm))
                add(self._key(t_a + self.p.power.repeat_retraction_fraction * dt, back, ss,
                              "retraction", e, gi, arm))
                add(self._key(t_b, se.wrist, se, "stroke_end", e, gi, arm))
            phases[gi]["stroke_end"] = inst.stroke_ends[-1]
            relax = inst.t_relax
            nxt = mine[n + 1][1] if n + 1 < len(mine) else None
            if nxt is not None:
                relax = min(relax, self._relax_before(inst, nxt, arm))
            if relax - inst.stroke_ends[-1] > EPS:
                add(self._key(relax, se.wrist, se, "post_stroke_hold", e, gi, arm))
            phases[gi]["relax"] = max(phases[gi].get("relax", relax), relax)
            if nxt is None:
                retr_d = self.retract_to(inst, arm, self.rest[arm])
                t = relax
                for k, dd in zip(self.retr_keys(inst, arm), retr_d, strict=False):
                    t += dd
                    add(self._key(t, k.wrist, k, "retraction", e, gi, arm))
                t += retr_d[-1]
                add(self._rest_key(t, arm, e, "rest", gi))
                phases[gi]["end"] = max(phases[gi].get("end", t), t)
                end = t
        return keys, end

    def _lay_prep(self, inst: Instance, arm: str, gi: int, t_ready: float, d: list[float],
                  add: Any) -> None:
        """Preparation keys backwards from the ready time (d: durations origin -> ... -> ss)."""
        pk = self.prep_keys(inst, arm)
        t = t_ready
        times = []
        for dd in reversed(d[1:]):
            t -= dd
            times.append(t)
        for k, tk in zip(pk, reversed(times), strict=True):
            add(self._key(tk, k.wrist, k, "preparation", inst.e, gi, arm))

    def _relax_before(self, prev: Instance, cur: Instance, arm: str) -> float:
        """prev's relax time, shortened (holds compressed) when cur follows closely."""
        ready = self._ready_after(prev, cur, arm)
        need = self.seg(self.se_key(prev, arm).wrist, self.ss_key(cur, arm).wrist, cur.e, "normal")
        if ready - prev.t_relax >= need - EPS:
            return prev.t_relax
        slack = cur.t_ss - prev.stroke_ends[-1] - need
        post, pre = self.post_hold(prev.e), self.pre_hold(cur.e)
        share = post / (post + pre) if post + pre > 0 else 0.5
        return prev.stroke_ends[-1] + max(slack, 0.0) * share

    def _ready_after(self, prev: Instance, cur: Instance, arm: str) -> float:
        need = self.seg(self.se_key(prev, arm).wrist, self.ss_key(cur, arm).wrist, cur.e, "normal")
        if cur.t_ready - prev.t_relax >= need - EPS:
            return cur.t_ready
        slack = cur.t_ss - prev.stroke_ends[-1] - need
        post, pre = self.post_hold(prev.e), self.pre_hold(cur.e)
        share = pre / (post + pre) if post + pre > 0 else 0.5
        return cur.t_ss - max(slack, 0.0) * share

    def _between(self, prev: Instance, pgi: int, cur: Instance, gi: int, arm: str, add: Any,
                 phases: dict[int, dict[str, float]]) -> float:
        """Lay out prev's retraction and cur's preparation; returns cur's ready time."""
        relax = self._relax_before(prev, cur, arm)
        ready = self._ready_after(prev, cur, arm)
        pause = ready - relax
        rest = self.rest[arm]
        retr = self.retract_to(prev, arm, rest)
        prep = self.prep_from(cur, arm, rest)
        if pause > rest_threshold(prev.e.flt, self.p) and sum(retr) + sum(prep) <= pause + EPS:
            t = relax
            for k, dd in zip(self.retr_keys(prev, arm), retr, strict=False):
                t += dd
                add(self._key(t, k.wrist, k, "retraction", prev.e, pgi, arm))
            t += retr[-1]
            add(self._rest_key(t, arm, prev.e, "rest", pgi))
            phases[pgi]["end"] = max(phases[pgi].get("end", t), t)
            t0 = ready - sum(prep)
            if t0 > t + EPS:
                add(self._rest_key(t0, arm, cur.e, "preparation", gi))
            phases[gi]["start"] = min(phases[gi].get("start", t0), t0)
            self._lay_prep(cur, arm, gi, ready, prep, add)
            return ready
        # join: prev's retraction keys, then cur's preparation keys, no rest in between
        rk, pk = self.retr_keys(prev, arm), self.prep_keys(cur, arm)
        se, ss = self.se_key(prev, arm), self.ss_key(cur, arm)
        pts = [se.wrist] + [k.wrist for k in rk] + [k.wrist for k in pk] + [ss.wrist]
        sp = ["normal"] + [k.speed for k in rk] + [k.speed for k in pk] + [ss.speed]
        d = self.chain(pts, sp, cur.e)
        if sum(d) > pause + EPS:
            rk, pk = [], []  # not enough time: straight from the relax pose to the ready pose
        t = relax
        for k, dd in zip(rk, d, strict=False):
            t += dd
            add(self._key(t, k.wrist, k, "retraction", prev.e, pgi, arm))
        phases[pgi]["end"] = max(phases[pgi].get("end", t), t)
        t2 = ready
        times = []
        for dd in reversed(d[len(d) - len(pk):]):
            t2 -= dd
            times.append(t2)
        t_start = min(times) if times else t
        phases[gi]["start"] = min(phases[gi].get("start", t_start), t_start)
        for k, tk in zip(pk, reversed(times), strict=True):
            add(self._key(tk, k.wrist, k, "preparation", cur.e, gi, arm))
        return ready


def _replace_time(k: ArmKey, t: float, phase: str, gi: int | None) -> ArmKey:
    return replace(k, time=t, phase=phase, gesture_index=gi)


# ------------------------------------------------------------------ entry points


def plan_single(g: Gesture, e: Expressivity, profile: Profile, agent: Agent,
                meta: dict[str, Any] | None = None) -> GesturePlan:
    """A lone gesture with speech-free timing, from rest to rest.

    Without speech there are no accents; stroke expansion uses virtual accents every
    ``speechless_accent_interval`` s after the stroke, and the virtual rheme runs from the start of
    the preparation to the stroke end, so rep = 0 performs one stroke and rep > 0 adds repetitions.
    The gesture counts as a tag of activation 1: at oac = 0 it is filtered out and the plan holds
    the rest pose for as long as the gesture would have lasted (so paired clips match in length).
    """
    pl = Planner(profile, agent, source=g.file)
    inst = Instance(g, 0.0, e)
    arms, roles = pl.arms_for(g)
    pl.prepare(inst, arms, roles)
    t0 = min(inst.t_ready - sum(pl.prep_from(inst, a, pl.rest[a])) for a in arms)
    anchor = profile.timing.lead_in - t0
    step = profile.repetition.speechless_accent_interval
    accents = tuple(anchor + step * (k + 1) for k in range(profile.repetition.speechless_accents))
    t_rheme = anchor - profile.timing.lead_in
    horizon = profile.timing.lead_in + horizon_length(e.rep, t_rheme, profile.repetition.horizon_x)
    inst = Instance(g, anchor, e, accents, horizon)
    pl.prepare(inst, arms, roles)
    plan = pl.build([inst], 0.0, meta)
    if oac_passes(1.0, e.oac, profile.activation.strict):
        return plan
    m = dict(meta or {})
    m.update(filtered_tags=[g.name])
    return Planner(profile, agent, source=g.file).build(
        [], plan.duration - profile.timing.tail, m)


def plan_tags(u: Utterance, lexicon: Lexicon, turn: Expressivity, profile: Profile, agent: Agent,
              conflicts: str = "error", meta: dict[str, Any] | None = None,
              allow_empty: bool = False) -> GesturePlan:
    """Plan every tag of an utterance that passes the OAC filter and has a lexicon gesture.

    Raises :class:`UnmatchedFunctionsError` when the utterance has function tags, none of them
    (filtered or not) matches the lexicon, and some passed the OAC filter: the plan would be empty
    for a reason that is not the expressivity. Not raised for an utterance without tags (speech
    only is legitimate), nor when the OAC filter removed every tag (the rest clip of a low oac), nor
    with ``allow_empty``; tags that match nothing beside matching ones are only listed in
    ``meta["unmatched_tags"]``.
    """
    pl = Planner(profile, agent, conflicts, u.source)
    anchor_fraction = profile.timing.anchor_fraction

    def accent_time(word_index: int) -> float:
        w = u.words[word_index]
        return w.start + anchor_fraction * w.duration

    accents = tuple(accent_time(e.first) for e in u.emphases)
    filtered: list[str] = []
    unmatched: list[str] = []
    instances: list[Instance] = []
    any_match = False
    for tag in u.functions:
        g = lexicon.match(tag.name)
        any_match = any_match or g is not None
        oac = tag.expressivity.get("oac", turn.oac)
        if not oac_passes(tag.activation, oac, profile.activation.strict):
            filtered.append(tag.id)
            continue
        if g is None:
            unmatched.append(f"{tag.id}:{tag.name}")
            continue
        e = Expressivity.from_mapping(tag.expressivity, base=turn)
        stressed = u.stressed_word(tag)
        anchor = accent_time(stressed.index) + pl.anchor_offset(g, e, tag.sync)
        clause = u.clause_of(tag)
        c0, c1 = (clause.start, clause.end) if clause else (u.words[0].start, u.duration)
        horizon = c0 + horizon_length(e.rep, c1 - c0, profile.repetition.horizon_x)
        instances.append(Instance(g, anchor, e, (), horizon, tag))
    if unmatched and not any_match and not allow_empty:
        names = [f"{t.id}:{t.name}" for t in u.functions]
        raise UnmatchedFunctionsError(u.source, names, u.functions[0].line)
    # Accents a gesture may repeat on: those before the next gesture's anchor (that one takes over).
    instances.sort(key=lambda i: (i.anchor, i.tag.line if i.tag else 0))
    for n, inst in enumerate(instances):
        limit = instances[n + 1].anchor if n + 1 < len(instances) else math.inf
        inst.accents = tuple(a for a in accents if inst.anchor + EPS < a < limit - EPS)
    done = pl.schedule(instances)
    m = dict(meta or {})
    m.update(filtered_tags=filtered, unmatched_tags=unmatched)
    return pl.build(done, u.duration, m)


def keys_with_gesture(plan: GesturePlan, index: int) -> list[tuple[str, ArmKey]]:
    """(arm, key) of every key belonging to gesture ``index`` (handy for tests and features)."""
    return [(arm, k) for arm in ("right", "left") for k in plan.track(arm)
            if k.gesture_index == index]


__all__ = [
    "GKey", "Instance", "Planner", "continuity", "hand_blend", "hold_duration",
    "horizon_length", "keys_with_gesture", "oac_passes", "plan_single", "plan_tags",
    "repetition_retraction", "rest_threshold", "select_repetitions", "tension", "bias",
]
