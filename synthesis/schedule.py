"""Pure scheduling: which gesture when, on which arm, with which phase times.

Input: :class:`GestureRequest` values (a lexicon gesture, the time of its first stroke end, its
expressivity, the accents it may repeat on). Output: a :class:`Schedule` value, every gesture
placed on one or both arms with its phase times (ready, stroke start, every stroke end, relax), and
per arm the :class:`Transition` between consecutive gestures: back to rest, or the retraction of
one joined to the preparation of the next. Nothing here makes key frames; :mod:`synthesis.tracks`
lays the keys out from a schedule. Every function returns new values and leaves its inputs alone.

The timing rules (paper, constants from the mapping profile):

* stroke end on the anchor; stroke, pre-stroke hold and preparation backwards by Fitts' law
  (:class:`MovementTiming`), post-stroke hold forwards; repeated strokes on later accents;
* two-handed gestures take both arms; a one-handed one its own side (right = the dominant arm),
  else the other arm when that one is still busy (:func:`arm_options`);
* a gesture that cannot be reached after the previous one on an arm first costs the previous
  one its trailing repetitions; if it still cannot be reached it is an error (or dropped);
* holds between close gestures are shortened in proportion to their lengths (:func:`hold_split`);
* between two gestures the arm rests if the pause exceeds ``rest_threshold`` (1.0 + 1.0*flt s)
  and both movements fit in it, else the movements join (:func:`transition_between`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from functools import cached_property

from .agents import Agent
from .errors import SynthesisInputError
from .expressivity import Expressivity
from .fitts import distance_cm, fitts_b, segment_duration, speed_step
from .lexicon import Gesture
from .mappings import (
    EPS,
    ResolvedKey,
    hold_duration,
    powered_stroke,
    resolve_keys,
    rest_threshold,
    select_repetitions,
    stroke_duration_scale,
)
from .markup import FunctionTag
from .profiles import Profile

Vec3 = tuple[float, float, float]
ARMS: tuple[str, str] = ("right", "left")


def other_arm(arm: str) -> str:
    """The arm that is not ``arm``."""
    return "left" if arm == "right" else "right"


# ------------------------------------------------------------------ arms


@dataclass(frozen=True)
class ArmAssignment:
    """The arms a gesture is performed with, and each arm's role in the lexicon entry."""

    arms: tuple[str, ...]  # the main arm first
    roles: tuple[str, ...]  # "main" | "second", one per arm

    def role(self, arm: str) -> str:
        """Which of the lexicon's poses ``arm`` takes: the main one, or the second hand's."""
        return self.roles[self.arms.index(arm)]


def arm_options(gesture: Gesture, handedness: str) -> tuple[ArmAssignment, ...]:
    """The arm assignments to try for ``gesture``, preferred first.

    The lexicon is written for a right-handed agent: ``side = "right"`` means the dominant arm.
    Two-handed gestures have one option (the dominant arm plays the main role); one-handed ones
    may fall back to the other arm when their own is busy.
    """
    dominant, other = handedness, other_arm(handedness)
    if gesture.two_handed:
        return (ArmAssignment((dominant, other), ("main", "second")),)
    own = dominant if gesture.side == "right" else other
    return (ArmAssignment((own,), ("main",)), ArmAssignment((other_arm(own),), ("main",)))


# ------------------------------------------------------------------ movement durations


@dataclass(frozen=True)
class MovementTiming:
    """Fitts' law durations of wrist movements and the tmp-scaled holds of one profile."""

    profile: Profile

    def segment(self, a: Vec3, b: Vec3, e: Expressivity, speed: str,
                stroke: bool = False, transition: bool = False) -> float:
        """Duration of one straight movement a -> b arriving at a key of ``speed``.

        ``stroke``: a stroke movement (``timing.stroke_speed_bonus`` steps faster, the duration
        then times ``timing.stroke_duration_factor``); ``transition``: a preparation, retraction
        or joining movement through its keys (duration times
        ``timing.transition_duration_factor``). The shortest movement between two gestures
        (:func:`travel_time`) is neither."""
        t = self.profile.timing
        step = speed_step(speed) + (t.stroke_speed_bonus if stroke else 0.0)
        step = max(-2.0, min(2.0, step))
        try:
            b_slope = fitts_b(e.tmp, t.fitts_b, t.tmp_k, step, t.speed_scale)
        except ValueError as exc:
            raise SynthesisInputError(
                f"profile {self.profile.name!r}: {exc} (timing.tmp_k, timing.speed_scale)",
                self.profile.path or None) from None
        d = distance_cm(a, b)
        duration = segment_duration(d, t.fitts_a, b_slope, t.min_movement_cm)
        if d < t.min_movement_cm:  # too short for Fitts' law: a alone, whatever the phase
            return duration
        if stroke:
            return duration * t.stroke_duration_factor
        return duration * t.transition_duration_factor if transition else duration

    def chain(self, points: Sequence[Vec3], speeds: Sequence[str], e: Expressivity,
              stroke: bool = False, transition: bool = False) -> tuple[float, ...]:
        """Durations of the movements points[i] -> points[i+1] (at the arriving key's speed)."""
        return tuple(self.segment(points[i], points[i + 1], e, speeds[i + 1], stroke, transition)
                     for i in range(len(points) - 1))

    def through(self, origin: Vec3, keys: Sequence[ResolvedKey], target: Vec3,
                target_speed: str, e: Expressivity) -> tuple[float, ...]:
        """Durations origin -> keys... -> target; the first movement leaves at normal speed."""
        points = [origin, *(k.wrist for k in keys), target]
        speeds = ["normal", *(k.speed for k in keys), target_speed]
        return self.chain(points, speeds, e, transition=True)

    def pre_stroke_hold(self, e: Expressivity) -> float:
        return hold_duration(self.profile.timing.pre_stroke_hold, e.tmp, self.profile, e.flt)

    def post_stroke_hold(self, e: Expressivity) -> float:
        return hold_duration(self.profile.timing.post_stroke_hold, e.tmp, self.profile, e.flt)


# ------------------------------------------------------------------ gestures


@dataclass(frozen=True)
class GestureRequest:
    """A gesture asked for: what, when its first stroke should end, and how."""

    gesture: Gesture
    anchor: float  # s, requested time of the first stroke end
    expressivity: Expressivity
    accents: tuple[float, ...] = ()  # later accents it may repeat its stroke on
    horizon_end: float = -math.inf  # s, no repetition after this
    tag: FunctionTag | None = None  # the markup tag it realises, if any

    @property
    def label(self) -> str:
        """How error messages name it: by its tag (and line) if it has one, else by lexeme."""
        if self.tag is None:
            return f"gesture {self.gesture.name!r}"
        return f"tag {self.tag.id!r} ({self.tag.name}, line {self.tag.line})"

    @property
    def line(self) -> int:
        return self.tag.line if self.tag else 0


@dataclass(frozen=True)
class ScheduledGesture:
    """A request placed on arms, with its key poses and phase times (s)."""

    request: GestureRequest
    assignment: ArmAssignment
    keys: Mapping[str, tuple[ResolvedKey, ...]]  # arm -> resolved key poses, lexicon order
    stroke_durations: Mapping[str, tuple[float, ...]]  # arm -> Fitts durations of the stroke
    stroke_start: float  # the stroke leaves the stroke-start pose (all arms together)
    ready: float  # the stroke-start pose is reached: stroke_start minus the pre-stroke hold
    stroke_ends: tuple[float, ...]  # every stroke end, repetitions included; [0] is the anchor
    relax: float  # the post-stroke hold after the last stroke end is over

    @property
    def gesture(self) -> Gesture:
        return self.request.gesture

    @property
    def expressivity(self) -> Expressivity:
        return self.request.expressivity

    @property
    def arms(self) -> tuple[str, ...]:
        return self.assignment.arms

    @property
    def anchor(self) -> float:
        """The first stroke end (the requested anchor, moved with the schedule's offset)."""
        return self.stroke_ends[0]

    @property
    def last_stroke_end(self) -> float:
        return self.stroke_ends[-1]

    def _index(self, phase: str) -> int:
        return self.gesture.index_of(phase)

    def preparation_keys(self, arm: str) -> tuple[ResolvedKey, ...]:
        return self.keys[arm][: self._index("stroke_start")]

    def stroke_keys(self, arm: str) -> tuple[ResolvedKey, ...]:
        """stroke_start, any stroke keys, stroke_end."""
        return self.keys[arm][self._index("stroke_start"): self._index("stroke_end") + 1]

    def retraction_keys(self, arm: str) -> tuple[ResolvedKey, ...]:
        return self.keys[arm][self._index("stroke_end") + 1:]

    def stroke_start_key(self, arm: str) -> ResolvedKey:
        return self.keys[arm][self._index("stroke_start")]

    def stroke_end_key(self, arm: str) -> ResolvedKey:
        return self.keys[arm][self._index("stroke_end")]

    def shifted(self, offset: float) -> ScheduledGesture:
        """The same gesture ``offset`` s later."""
        return replace(self, stroke_start=self.stroke_start + offset, ready=self.ready + offset,
                       stroke_ends=tuple(t + offset for t in self.stroke_ends),
                       relax=self.relax + offset)

    def with_stroke_ends(self, stroke_ends: tuple[float, ...],
                         timing: MovementTiming) -> ScheduledGesture:
        """The same gesture with fewer repetitions (the hold follows the new last stroke)."""
        return replace(self, stroke_ends=stroke_ends,
                       relax=stroke_ends[-1] + timing.post_stroke_hold(self.expressivity))


@dataclass(frozen=True)
class PlanContext:
    """What every step of one plan needs: the profile, the agent and the file being planned.

    Key poses are resolved once per (gesture, role, arm, expressivity) and remembered for the
    plan's lifetime: a request is placed once per arm option, a lone gesture twice. The cache is
    keyed by identity and holds the objects, so an id cannot be reused while cached.
    """

    profile: Profile
    agent: Agent
    source: str = ""
    _key_cache: dict[tuple[int, str, str, int],
                     tuple[Gesture, Expressivity, tuple[ResolvedKey, ...]]] = field(
        default_factory=dict, init=False, repr=False, compare=False)

    @cached_property
    def timing(self) -> MovementTiming:
        return MovementTiming(self.profile)

    @cached_property
    def rest(self) -> Mapping[str, Vec3]:
        """The rest wrist position of each arm (world metres)."""
        body = self.profile.body
        return {"right": body.rest_wrist_right, "left": body.rest_wrist_left}

    def keys_for(self, gesture: Gesture, role: str, arm: str,
                 e: Expressivity) -> tuple[ResolvedKey, ...]:
        """:func:`resolve_keys` for this plan's agent and profile."""
        memo_key = (id(gesture), role, arm, id(e))
        hit = self._key_cache.get(memo_key)
        if hit is None or hit[0] is not gesture or hit[1] is not e:
            keys = resolve_keys(gesture, role, arm, e, self.agent, self.profile)
            hit = self._key_cache[memo_key] = (gesture, e, keys)
        return hit[2]


def place(request: GestureRequest, assignment: ArmAssignment, ctx: PlanContext) -> ScheduledGesture:
    """The request performed with ``assignment``: its keys, and phase times around its anchor.

    The stroke ends on the anchor and takes as long as the slower arm's Fitts chain; the
    pre-stroke hold comes before it, the post-stroke hold after the last repetition. pwr shapes
    the stroke (refined; :func:`~synthesis.mappings.powered_stroke` for its poses): a strong
    stroke takes :func:`~synthesis.mappings.stroke_duration_scale` of that time, its end still
    on the anchor, and the time saved lengthens the pre-stroke hold (``ready`` stays where the
    unscaled stroke puts it).
    """
    e = request.expressivity
    start, end = request.gesture.index_of("stroke_start"), request.gesture.index_of("stroke_end")
    keys = {arm: powered_stroke(ctx.keys_for(request.gesture, assignment.role(arm), arm, e),
                                request.gesture, e.pwr, ctx.profile)
            for arm in assignment.arms}
    stroke_durations = {
        arm: ctx.timing.chain([k.wrist for k in ks[start:end + 1]],
                              [k.speed for k in ks[start:end + 1]], e, stroke=True)
        for arm, ks in keys.items()}
    stroke_start = request.anchor - max(sum(d) for d in stroke_durations.values())
    ready = stroke_start - ctx.timing.pre_stroke_hold(e)
    scale = stroke_duration_scale(e.pwr, ctx.profile)
    if scale != 1.0:  # a quicker stroke, same end: the time saved lengthens the pre-stroke hold
        stroke_durations = {arm: tuple(d * scale for d in ds)
                            for arm, ds in stroke_durations.items()}
        stroke_start = request.anchor - max(sum(d) for d in stroke_durations.values())
    stroke_ends = select_repetitions(request.anchor, request.accents, request.horizon_end,
                                     ctx.profile.repetition.min_repeat_interval)
    return ScheduledGesture(
        request, assignment, keys, stroke_durations, stroke_start,
        ready=ready, stroke_ends=stroke_ends,
        relax=stroke_ends[-1] + ctx.timing.post_stroke_hold(e))


def preparation_from_rest(g: ScheduledGesture, arm: str, ctx: PlanContext) -> tuple[float, ...]:
    """Durations rest -> preparation keys -> stroke-start pose on ``arm``."""
    ss = g.stroke_start_key(arm)
    return ctx.timing.through(ctx.rest[arm], g.preparation_keys(arm), ss.wrist, ss.speed,
                              g.expressivity)


def retraction_to_rest(g: ScheduledGesture, arm: str, ctx: PlanContext) -> tuple[float, ...]:
    """Durations stroke-end pose -> retraction keys -> rest on ``arm``."""
    return ctx.timing.through(g.stroke_end_key(arm).wrist, g.retraction_keys(arm),
                              ctx.rest[arm], "normal", g.expressivity)


def start_from_rest(g: ScheduledGesture, arm: str, ctx: PlanContext) -> float:
    """When ``arm`` leaves rest to be ready for ``g`` on time."""
    return g.ready - sum(preparation_from_rest(g, arm, ctx))


# ------------------------------------------------------------------ consecutive gestures


def travel_time(before: ScheduledGesture, after: ScheduledGesture, arm: str,
                timing: MovementTiming) -> float:
    """The shortest time ``arm`` needs from the last stroke end of ``before`` to ``after``'s
    stroke-start pose (one straight movement at normal speed)."""
    return timing.segment(before.stroke_end_key(arm).wrist, after.stroke_start_key(arm).wrist,
                          after.expressivity, "normal")


def fits_after(before: ScheduledGesture, after: ScheduledGesture, arm: str,
               timing: MovementTiming) -> bool:
    """Can ``arm`` get from ``before``'s last stroke end to ``after``'s stroke start in time?"""
    return after.stroke_start - before.last_stroke_end >= travel_time(before, after, arm,
                                                                      timing) - EPS


def hold_split(before: ScheduledGesture, after: ScheduledGesture, arm: str,
               timing: MovementTiming) -> tuple[float, float]:
    """(relax of ``before``, ready of ``after``) on ``arm`` when ``after`` follows on it.

    If the full holds leave time for the movement between them, both stay as scheduled; else the
    time left after that movement (the slack) is shared between the post-stroke hold of
    ``before`` and the pre-stroke hold of ``after`` in proportion to their lengths.
    """
    need = travel_time(before, after, arm, timing)
    slack = max(after.stroke_start - before.last_stroke_end - need, 0.0)
    post = timing.post_stroke_hold(before.expressivity)
    pre = timing.pre_stroke_hold(after.expressivity)

    def slack_share(hold: float) -> float:
        return slack * (hold / (post + pre) if post + pre > 0 else 0.5)

    if after.ready - before.relax >= need - EPS:
        ready = after.ready
    else:
        ready = after.stroke_start - slack_share(pre)
    if ready - before.relax >= need - EPS:
        relax = before.relax
    else:
        relax = before.last_stroke_end + slack_share(post)
    return relax, ready


def make_room(before: ScheduledGesture, after: ScheduledGesture, arm: str,
              timing: MovementTiming) -> ScheduledGesture | None:
    """``before`` as it can stay when ``after`` follows on ``arm``: unchanged if ``after`` fits,
    else with as few trailing repetitions dropped as make it fit; None if even one stroke is too
    many."""
    if fits_after(before, after, arm, timing):
        return before
    need = travel_time(before, after, arm, timing)
    ends = before.stroke_ends
    while len(ends) > 1:
        ends = ends[:-1]
        if after.stroke_start - ends[-1] >= need - EPS:
            return before.with_stroke_ends(ends, timing)
    return None


def place_all(requests: Sequence[GestureRequest], ctx: PlanContext,
              conflicts: str = "error") -> tuple[tuple[ScheduledGesture, ...], tuple[str, ...]]:
    """Place the requests on the arms in time order: (placed gestures, dropped-gesture messages).

    Each request takes the first of its :func:`arm_options` on which it fits after the gestures
    already there (:func:`make_room` may shorten their repetitions). One that fits nowhere raises
    :class:`SynthesisInputError` naming both tags, or with ``conflicts="drop"`` is left out and
    its message returned. A repetition cut for the first arm of a two-handed option stays cut even
    when the second arm then fails.
    """
    placed: list[ScheduledGesture] = []
    dropped: list[str] = []
    last_on: dict[str, int] = {}  # arm -> index in ``placed`` of its latest gesture
    for request in sorted(requests, key=lambda r: (r.anchor, r.line)):
        options = arm_options(request.gesture, ctx.agent.handedness)
        chosen: ScheduledGesture | None = None
        for assignment in options:
            candidate = place(request, assignment, ctx)
            fits, placed = _room_on_arms(candidate, placed, last_on, ctx.timing)
            if fits:
                chosen = candidate
                break
        if chosen is None:
            msg = _conflict_message(place(request, options[0], ctx), placed, last_on, ctx.timing)
            if conflicts == "error":
                raise SynthesisInputError(msg, ctx.source or None, request.tag.line
                                          if request.tag else None)
            dropped.append(msg)
            continue
        for arm in chosen.arms:
            last_on[arm] = len(placed)
        placed.append(chosen)
    return tuple(placed), tuple(dropped)


def _room_on_arms(candidate: ScheduledGesture, placed: list[ScheduledGesture],
                  last_on: Mapping[str, int],
                  timing: MovementTiming) -> tuple[bool, list[ScheduledGesture]]:
    """Whether ``candidate`` fits after the latest gesture of each of its arms, and the placed
    gestures with the repetitions cut that made it fit (arm by arm, up to a failing arm)."""
    kept_all = list(placed)
    for arm in candidate.arms:
        if arm not in last_on:
            continue
        kept = make_room(kept_all[last_on[arm]], candidate, arm, timing)
        if kept is None:
            return False, kept_all
        kept_all[last_on[arm]] = kept
    return True, kept_all


def _conflict_message(candidate: ScheduledGesture, placed: Sequence[ScheduledGesture],
                      last_on: Mapping[str, int], timing: MovementTiming) -> str:
    before = next(p for arm in candidate.arms if arm in last_on
                  and not fits_after(p := placed[last_on[arm]], candidate, arm, timing))
    return (f"impossible timing: the stroke of {candidate.request.label} at "
            f"{candidate.anchor:.2f} s cannot be reached after the stroke of "
            f"{before.request.label} ending at {before.last_stroke_end:.2f} s on either arm "
            f"(the strokes overlap)")


# ------------------------------------------------------------------ the schedule


@dataclass(frozen=True)
class Transition:
    """How one arm moves between two of its gestures (or from or to rest).

    ``kind``: ``from_rest`` (before the arm's first gesture), ``to_rest`` (after its last),
    ``rest`` (retract to rest, then prepare from rest), ``joined`` (the retraction keys of the
    earlier gesture run into the preparation keys of the later one) or ``direct`` (not even time
    for those keys: straight from the held stroke-end pose to the ready pose).
    """

    kind: str
    before: int | None  # index into Schedule.gestures of the gesture left, None from rest
    after: int | None  # index of the gesture approached, None to rest
    relax: float  # s, the earlier gesture's hold ends on this arm (unused from rest)
    ready: float  # s, the later gesture's stroke-start pose is reached (unused to rest)
    retraction: tuple[float, ...] = ()  # durations stroke end -> retraction keys -> rest
    preparation: tuple[float, ...] = ()  # durations rest -> preparation keys -> stroke start
    joined: tuple[float, ...] = ()  # joined: stroke end -> retraction -> preparation -> start


@dataclass(frozen=True)
class ArmSchedule:
    """One arm's gestures in time order and the transitions around them.

    ``transitions[i]`` leads into ``gestures[i]``; the last one leads back to rest, so there is
    one transition more than gestures (none at all for an arm without gestures).
    """

    arm: str
    gestures: tuple[int, ...]  # indices into Schedule.gestures
    transitions: tuple[Transition, ...]


@dataclass(frozen=True)
class Schedule:
    """Every placed gesture on the animation's time axis and what each arm does between them."""

    gestures: tuple[ScheduledGesture, ...]
    right: ArmSchedule
    left: ArmSchedule
    time_offset: float  # s every gesture was moved by so that movement starts after the lead-in
    dropped: tuple[str, ...] = ()  # messages of gestures left out (conflicts="drop")

    def arm(self, arm: str) -> ArmSchedule:
        return self.right if arm == "right" else self.left


def lead_in_offset(gestures: Sequence[ScheduledGesture], ctx: PlanContext) -> float:
    """Seconds to move every gesture by so that the first movement starts after the lead-in."""
    starts = []
    for arm in ARMS:
        first = next((g for g in gestures if arm in g.arms), None)
        if first is not None:
            starts.append(start_from_rest(first, arm, ctx))
    if not starts:
        return 0.0
    return round(max(0.0, ctx.profile.timing.lead_in - min(starts)), 9)


def transition_between(before: ScheduledGesture, after: ScheduledGesture, indices: tuple[int, int],
                       arm: str, ctx: PlanContext) -> Transition:
    """Rest between the two gestures if the pause is long enough and both movements fit in it;
    else join the retraction of ``before`` to the preparation of ``after``, without their keys
    when even the joined movement does not fit."""
    relax, ready = hold_split(before, after, arm, ctx.timing)
    pause = ready - relax
    retraction = retraction_to_rest(before, arm, ctx)
    preparation = preparation_from_rest(after, arm, ctx)
    if (pause > rest_threshold(before.expressivity.flt, ctx.profile)
            and sum(retraction) + sum(preparation) <= pause + EPS):
        return Transition("rest", *indices, relax, ready, retraction, preparation)
    ss = after.stroke_start_key(arm)
    joined = ctx.timing.through(before.stroke_end_key(arm).wrist,
                                before.retraction_keys(arm) + after.preparation_keys(arm),
                                ss.wrist, ss.speed, after.expressivity)
    kind = "direct" if sum(joined) > pause + EPS else "joined"
    return Transition(kind, *indices, relax, ready, joined=joined)


def arm_schedule(arm: str, gestures: Sequence[ScheduledGesture], ctx: PlanContext) -> ArmSchedule:
    """The gestures that use ``arm`` and the transitions from rest, between them, and to rest."""
    mine = tuple(i for i, g in enumerate(gestures) if arm in g.arms)
    if not mine:
        return ArmSchedule(arm, (), ())
    first, last = gestures[mine[0]], gestures[mine[-1]]
    transitions = [Transition("from_rest", None, mine[0], first.ready, first.ready,
                              preparation=preparation_from_rest(first, arm, ctx))]
    for i, j in zip(mine, mine[1:], strict=False):
        transitions.append(transition_between(gestures[i], gestures[j], (i, j), arm, ctx))
    transitions.append(Transition("to_rest", mine[-1], None, last.relax, last.relax,
                                  retraction=retraction_to_rest(last, arm, ctx)))
    return ArmSchedule(arm, mine, tuple(transitions))


def build_schedule(placed: Sequence[ScheduledGesture], ctx: PlanContext,
                   dropped: Sequence[str] = ()) -> Schedule:
    """The placed gestures moved after the lead-in, with each arm's transitions."""
    offset = lead_in_offset(placed, ctx)
    gestures = tuple(g.shifted(offset) for g in placed)
    return Schedule(gestures, arm_schedule("right", gestures, ctx),
                    arm_schedule("left", gestures, ctx), offset, tuple(dropped))
