"""Study design files (TOML): which bases, dimensions, magnitudes and pair scheme make the stimulus set.

The design is the researcher's single statement of intent; everything the build renders follows
from it deterministically (the seed only picks catch and practice pairs). Every semantic error
names the file and the line of the offending key (docs/design-format.md).
"""

from __future__ import annotations

import random
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Literal, overload

from common.errors import InputError
from common.spec import REQUIRED, Table, choice, flag, integer, list_of, number, text
from common.tomlfile import TomlDoc, read_toml
from common.vocabulary import DIMENSION_DEFAULTS, DIMENSION_RANGES, DIMENSIONS, PARADIGMS
from synthesis.errors import SynthesisInputError
from synthesis.expressivity import expressivity_table

from .festival import DEFAULT_VOICE, VOICES
from .paradigms import (
    CONDITION,
    PARADIGM_TABLES,
    Condition,
    TrialSetSpec,
    check_paradigm,
    intent_ranking_sets,
    pairwise_preference_sets,
    rating_sets,
)
from .perceptibility import PERCEPTIBILITY
from .render import AVATARS, RENDER_SPEC, RenderSettings

SCHEMES = ("neutral_vs_modified", "low_vs_high")


class DesignError(InputError):
    """A design file that cannot be used; the message is ``file:line: key: cause``."""


@dataclass(frozen=True)
class Levels:
    """The values a dimension takes at magnitude 1 on each side of its neutral value."""

    low: float
    neutral: float
    high: float

    def value(self, side: int, magnitude: float) -> float:
        end = self.high if side > 0 else self.low
        return round(self.neutral + magnitude * (end - self.neutral), 6)


# Bipolar dimensions: -1 .. 0 .. +1. oac: for single gestures only "no gesture" (0) vs "the
# gesture" (1) exists; for utterances the defaults keep some but not all tags (docs/design-format.md).
GESTURE_OAC = Levels(0.0, 1.0, 1.0)
UTTERANCE_OAC = Levels(0.4, 0.7, 1.0)
# rep of a speech-free gesture: rep = 0 expands strokes only within the rheme, which a lone
# gesture does not have, so rep <= 0 all mean "no repetition"; the contrast is 0 vs > 0.
GESTURE_REP = Levels(0.0, 0.0, 1.0)


def default_levels(dim: str, base_kind: str) -> Levels:
    if dim == "oac":
        return GESTURE_OAC if base_kind == "gesture" else UTTERANCE_OAC
    if dim == "rep" and base_kind == "gesture":
        return GESTURE_REP
    lo, hi = DIMENSION_RANGES[dim]
    return Levels(lo, DIMENSION_DEFAULTS[dim], hi)


@dataclass(frozen=True)
class Base:
    id: str
    kind: str  # gesture | utterance
    source: str  # lexeme name, or utterance file path (resolved)
    agent: str | None = None
    expressivity: tuple[tuple[str, float], ...] = ()
    dimensions: tuple[str, ...] | None = None  # restrict the design's dimensions for this base
    practice_only: bool = False  # only practice pairs are drawn from it (no test/catch pairs)


@dataclass(frozen=True)
class ClipSpec:
    """One clip to synthesise and render: a base at a full set of six values, and the condition
    (profile, agent) it is made with when the design compares conditions (None: the design's)."""

    base: str
    expressivity: tuple[tuple[str, float], ...]  # all six codes, DIMENSIONS order
    condition: str | None = None

    def values(self) -> dict[str, float]:
        return dict(self.expressivity)


@dataclass(frozen=True)
class PairSpec:
    id: str
    base: str
    kind: str  # test | catch | practice | example
    dimension: str | None
    direction: int | None  # sign(B - A) in ``dimension``; None for catch pairs
    magnitude: float
    a: ClipSpec
    b: ClipSpec


@dataclass(frozen=True)
class CheckSettings:
    margin: float | None = None  # required relative change; None = scaled from the profile claim
    tolerance: float = 0.25  # max relative change of other dimensions' claimed features
    tolerances: tuple[tuple[str, float], ...] = ()  # per-feature overrides
    margins: tuple[tuple[str, float], ...] = ()  # per-dimension overrides of margin
    exempt_others: tuple[str, ...] = ("oac",)  # dimensions whose pairs skip the "others" check
    # Features a dimension's pairs may move besides its own (a consequence, not a confound:
    # more repetitions last longer), per dimension.
    allow: tuple[tuple[str, tuple[str, ...]], ...] = ()
    # Which of the profile's claims (its feature or one of its ``also``) the check tests, per
    # dimension: a spoken turn lasts as long as its speech, so tmp is tested on speed there.
    claims: tuple[tuple[str, str], ...] = ()

    def tolerance_for(self, feature: str) -> float:
        return dict(self.tolerances).get(feature, self.tolerance)


@dataclass(frozen=True)
class Design:
    path: str
    name: str
    description: str
    seed: int
    profile: str
    scheme: str
    dimensions: tuple[str, ...]
    magnitudes: tuple[float, ...]
    counterbalance: bool
    catch_per_base: int
    practice: int
    practice_bases: tuple[str, ...]
    bases: tuple[Base, ...]
    render: RenderSettings
    lead_in_s: float = 0.3
    tail_s: float = 0.3
    speech: bool = False
    checks: CheckSettings = field(default_factory=CheckSettings)
    level_overrides: tuple[tuple[str, Levels], ...] = ()
    example_bases: tuple[str, ...] = ()  # held-out bases the instructions' worked examples come from
    paradigm: str = "dimension_choice"
    paradigm_settings: tuple[tuple[str, Any], ...] = ()  # the paradigm's table, checked
    conditions: tuple[Condition, ...] = ()
    # [perceptibility]: measure every pair, and the least changed_fraction per dimension
    tts: str = "festival"
    voice: str = DEFAULT_VOICE
    perceptibility_enabled: bool = True
    perceptibility_thresholds: tuple[tuple[str, float], ...] = ()

    def base(self, base_id: str) -> Base:
        return next(b for b in self.bases if b.id == base_id)

    def condition(self, name: str) -> Condition:
        return next(c for c in self.conditions if c.name == name)

    def settings(self) -> dict[str, Any]:
        """The paradigm's table as plain values (lists for the list-valued keys)."""
        return {k: list(v) if isinstance(v, tuple) else v for k, v in self.paradigm_settings}

    def trial_sets(self) -> list[TrialSetSpec]:
        """The trial sets of a set-based paradigm (none for dimension_choice), test bases first,
        then the practice bases' (kind "practice")."""
        if self.paradigm == "dimension_choice":
            return []
        bases = [(b.id, "test") for b in self.bases if not b.practice_only]
        bases += [(b.id, "practice") for b in self.bases if b.practice_only and b.id in self.practice_bases]
        if self.paradigm == "intent_ranking":
            return intent_ranking_sets(bases, self.settings(), self._set_clip)
        if self.paradigm == "pairwise_preference":
            return pairwise_preference_sets(bases, self.conditions, self._set_clip)
        return rating_sets(bases, self.conditions, self.settings(), self._set_clip)

    def _set_clip(self, base_id: str, values: dict[str, float], condition: str | None) -> ClipSpec:
        """A trial-set clip: the base's neutral clip with ``values`` set, made under ``condition``."""
        base = self.base(base_id)
        vals = self._clip(base).values()
        vals.update(values)
        return ClipSpec(base.id, tuple((d, float(vals[d])) for d in DIMENSIONS), condition)

    def levels(self, dim: str, base: Base) -> Levels:
        return dict(self.level_overrides).get(dim, default_levels(dim, base.kind))

    def _clip(self, base: Base, dim: str | None = None, value: float | None = None) -> ClipSpec:
        vals = {d: self.levels(d, base).neutral for d in DIMENSIONS}
        vals.update(dict(base.expressivity))
        if dim is not None and value is not None:
            vals[dim] = value
        return ClipSpec(base.id, tuple((d, float(vals[d])) for d in DIMENSIONS))

    def _pair_values(self, dim: str, base: Base, direction: int, m: float) -> tuple[float, float]:
        lv = self.levels(dim, base)
        neutral = dict(base.expressivity).get(dim, lv.neutral)
        if self.scheme == "low_vs_high":
            lo, hi = lv.value(-1, m), lv.value(+1, m)
            return (lo, hi) if direction > 0 else (hi, lo)
        v = lv.value(direction, m)
        if v != neutral:
            return neutral, v
        # No room on this side of neutral (e.g. oac of a lone gesture): same contrast, reversed.
        other = lv.value(-direction, m)
        return other, neutral

    def pairs(self) -> list[PairSpec]:
        """All pairs in a stable order: test pairs per base and dimension, then catch, practice
        (dimension_choice only: the other paradigms' trials are :meth:`trial_sets`)."""
        out: list[PairSpec] = []
        if self.paradigm != "dimension_choice":
            return out
        for base in self.bases:
            if not base.practice_only:
                out.extend(self._test_pairs(base))
        rng = random.Random(self.seed)
        for base in (b for b in self.bases if not b.practice_only):
            clips = sorted({p.a for p in out if p.base == base.id} |
                           {p.b for p in out if p.base == base.id}, key=repr)
            if not clips:
                clips = [self._clip(base)]
            for k in range(self.catch_per_base):
                c = clips[rng.randrange(len(clips))]
                out.append(PairSpec(f"{base.id}-catch-{k + 1}", base.id, "catch", None, None, 0.0,
                                    c, c))
        pool = [p for b in self.bases if b.id in self.practice_bases for p in self._test_pairs(b)]
        picks = self._practice_picks(pool, rng)
        for k, p in enumerate(picks):
            out.append(PairSpec(f"practice-{k + 1}-{p.id}", p.base, "practice", p.dimension,
                                p.direction, p.magnitude, p.a, p.b))
        for b in self.bases:
            if b.id in self.example_bases:
                out.extend(PairSpec(f"example-{p.id}", p.base, "example", p.dimension, p.direction,
                                    p.magnitude, p.a, p.b) for p in self._test_pairs(b))
        return out

    def _practice_picks(self, pool: list[PairSpec], rng: random.Random) -> list[PairSpec]:
        """``practice`` pairs of the practice bases: the largest magnitude first (a smaller one
        only when those run out), and one per dimension before any dimension comes twice.

        Practice teaches the task, with feedback: a half-size change may be under the
        perceptibility bar (paper-study1's lone practice gesture: pwr at 0.5 changes 1.2-1.4 % of
        the figure's pixels), and feedback on a change the participant could not see teaches
        guessing; the former random draw also gave two of four practice trials to one dimension."""
        picks: list[PairSpec] = []
        for m in sorted({p.magnitude for p in pool}, reverse=True):
            by_dim: dict[str, list[PairSpec]] = {}
            for p in pool:
                if p.magnitude == m:
                    by_dim.setdefault(p.dimension or "", []).append(p)
            dims = sorted(by_dim)
            rng.shuffle(dims)
            for d in dims:
                rng.shuffle(by_dim[d])
            while len(picks) < self.practice and any(by_dim.values()):
                for d in dims:
                    if by_dim[d] and len(picks) < self.practice:
                        picks.append(by_dim[d].pop())
        return picks

    def reconciled(self) -> list[tuple[str, str]]:
        """(kept id, dropped id) of the pairs that would show the same clips as another pair.

        In `neutral_vs_modified`, a dimension with room on one side of neutral only (oac and rep
        of a lone gesture) gives an "up" pair that is the "down" pair reversed, and
        `counterbalance` lists every pair reversed; the study app chooses the order a pair is
        shown in, per participant, so one pair is kept (docs/design-format.md, "Pairs").
        """
        if self.paradigm != "dimension_choice":
            return []
        return [x for b in self.bases for x in self._test_pairs(b, dropped=True)]

    def warnings(self) -> list[str]:
        """Problems that do not stop a build but that a reviewer would object to."""
        out: list[str] = []
        if self.paradigm != "dimension_choice":  # the rest is about study 1's pairs and examples
            return out
        held_out = {b.id for b in self.bases if b.practice_only}
        if not self.example_bases:
            out.append("no example_bases: the study's instructions will show no worked examples "
                       "(declare a practice_only base as example_bases; docs/design-format.md)")
        for name, ids in (("practice_bases", self.practice_bases), ("example_bases", self.example_bases)):
            shared = [i for i in ids if i not in held_out]
            if shared and (name == "example_bases" or self.practice):
                out.append(f"{name} {', '.join(shared)} also give test pairs: participants would "
                           f"see test stimuli before the test (use practice_only bases)")
        if self.counterbalance:
            out.append("counterbalance = true lists each pair reversed, which the study app already "
                       "does per participant: the reversed copies are dropped")
        return out

    @overload
    def _test_pairs(self, base: Base, dropped: Literal[False] = False) -> list[PairSpec]: ...
    @overload
    def _test_pairs(self, base: Base, dropped: Literal[True]) -> list[tuple[str, str]]: ...

    def _test_pairs(
        self, base: Base, dropped: bool = False
    ) -> list[PairSpec] | list[tuple[str, str]]:
        """The base's test pairs, one per dimension, magnitude and pair of clips (see `reconciled`);
        with `dropped`, the (kept id, dropped id) list instead."""
        out: list[PairSpec] = []
        seen: dict[tuple[str, frozenset[ClipSpec]], str] = {}
        skipped: list[tuple[str, str]] = []

        def add(p: PairSpec) -> None:
            key = (p.dimension or "", frozenset((p.a, p.b)))
            if key in seen:
                skipped.append((seen[key], p.id))
            else:
                seen[key] = p.id
                out.append(p)

        for dim in base.dimensions or self.dimensions:
            for m in self.magnitudes:
                if dim == "oac" and base.kind == "gesture" and m < 1.0:
                    continue  # a lone gesture is on (oac > 0) or off: only magnitude 1 differs
                for direction in (1, -1):
                    va, vb = self._pair_values(dim, base, direction, m)
                    if va == vb:
                        continue
                    a, b = self._clip(base, dim, va), self._clip(base, dim, vb)
                    word = "up" if direction > 0 else "down"
                    pid = f"{base.id}-{dim}-{word}-{m:g}"
                    add(PairSpec(pid, base.id, "test", dim, 1 if vb > va else -1, m, a, b))
                    if self.counterbalance:
                        add(PairSpec(f"{pid}-r", base.id, "test", dim, 1 if va > vb else -1, m, b, a))
        return skipped if dropped else out

    def clips(self) -> list[ClipSpec]:
        """Unique clips needed by all pairs and trial sets, in first-use order."""
        seen: dict[ClipSpec, None] = {}
        for p in self.pairs():
            seen.setdefault(p.a)
            seen.setdefault(p.b)
        for t in self.trial_sets():
            for c in t.clips:
                seen.setdefault(c.clip)
        return list(seen)


# ------------------------------------------------------------------------------------- the format
def _dimension_list(default: Any = None) -> Any:
    return list_of(choice(DIMENSIONS), default, min_len=1, unique=True)


_BASE_ID = r"[A-Za-z0-9_.]+"
BASE = Table({
    "id": text(REQUIRED, pattern=_BASE_ID, pattern_doc="letters, digits, '_' or '.'"),
    "gesture": text(doc="a lexeme of the lexicon (`gesturelab lexicon`)"),
    "utterance": text(doc="an utterance file, relative to the design file"),
    "agent": text(doc="an agent file, relative to the design file"),
    "expressivity": expressivity_table(),
    "dimensions": _dimension_list(),
    "practice_only": flag(False),
})
_LEVELS = Table({k: number() for k in ("low", "neutral", "high")})
CHECKS = Table({
    "margin": number(0, None, None, doc="required relative change; absent = from the profile's claim"),
    "tolerance": number(0, None, 0.25),
    "tolerances": Table(other=number(0), what="feature"),
    "margins": Table(other=number(0), other_keys=DIMENSIONS, what="dimension",
                     doc="per-dimension required relative change, over margin"),
    "exempt_others": _dimension_list(["oac"]),
    "allow": Table(other=list_of(text()), other_keys=DIMENSIONS, what="dimension"),
    "claims": Table(other=text(min_len=1), other_keys=DIMENSIONS, what="dimension",
                    doc="per dimension, the profile claim's feature (primary or also) to test"),
})
RENDER = Table({**RENDER_SPEC.fields,
                "lead_in_s": number(0, 5, 0.3, doc="rest pose shown before the movement"),
                "tail_s": number(0, 5, 0.3, doc="rest pose shown after it"),
                "speech": flag(False),
                "tts": choice(("festival", "espeak"), "festival",
                              doc="festival: its word and stress times place the strokes; espeak: the model's times"),
                "voice": choice(tuple(VOICES), DEFAULT_VOICE, doc="the Festival voice")},
               what="render setting")
DESIGN = Table({
    "name": text(None, min_len=1),
    "description": text(""),
    "seed": integer(None, None, 0),
    "profile": text("paper-2005"),
    "scheme": choice(SCHEMES, "neutral_vs_modified"),
    "dimensions": _dimension_list(list(DIMENSIONS)),
    "magnitudes": list_of(number(0, 1, low_open=True), [1.0], min_len=1),
    "counterbalance": flag(False),
    "catch_per_base": integer(0, 100, 1),
    "practice": integer(0, 100, 0),
    "practice_bases": list_of(text()),
    "example_bases": list_of(text()),
    "levels": Table(other=_LEVELS, other_keys=DIMENSIONS, what="dimension"),
    "render": RENDER,
    "checks": CHECKS,
    "bases": list_of(BASE, REQUIRED, min_len=1),
    "avatar": choice(AVATARS, "mannequin",
                     doc="who performs every clip: the mannequin or the character (docs/character.md)"),
    "paradigm": choice(PARADIGMS, "dimension_choice",
                       doc="what a trial asks; the paradigms are described in docs/design-format.md"),
    "conditions": list_of(CONDITION, [], doc="[[conditions]]: the systems a preference or rating design compares"),
    "perceptibility": PERCEPTIBILITY,
    **{name: replace(table, optional=True) for name, table in PARADIGM_TABLES.items()},
})
"""A design file: every key, type, range and default (docs/design-format.md)."""


# ------------------------------------------------------------------------------------- loading
def load_design(path: str | Path) -> Design:
    """Read and validate a design file; raises :class:`DesignError` with file, line and key."""
    p = Path(path)
    doc = read_toml(p, DesignError)
    return _build(DESIGN.parse(doc.data, doc, error=DesignError), doc, p)


def _build(v: dict[str, Any], doc: TomlDoc, path: Path) -> Design:
    """A Design from checked values: the rules between keys and against other files."""
    def fail(cause: str, *where: Any) -> InputError:
        return doc.error(cause, *where, error=DesignError)

    try:
        from synthesis.profiles import load_profile

        load_profile(v["profile"])
    except (SynthesisInputError, ValueError) as e:
        raise fail(str(e), "profile") from None
    rt = v["render"]
    render_kw: dict[str, Any] = {k: tuple(x) if isinstance(x, list) else x
                                 for k, x in rt.items() if k in RENDER_SPEC.fields}
    # The avatar is a factor of the study (one per design): every clip of the set shows it.
    render_kw["avatar"] = v["avatar"]
    settings = RenderSettings(**render_kw)
    ct = v["checks"]
    checks = CheckSettings(ct["margin"], ct["tolerance"], tuple(ct["tolerances"].items()),
                           tuple(ct["margins"].items()), tuple(ct["exempt_others"]),
                           tuple((d, tuple(f)) for d, f in ct["allow"].items()),
                           tuple(ct["claims"].items()))
    if checks.claims:
        prof = load_profile(v["profile"])
        for dim, feature in checks.claims:
            c = prof.claims[dim]
            known = [x.feature for x in (c, *c.also)]
            if feature not in known:
                raise fail(f"profile {v['profile']} claims no {feature} for {dim}; its claims for "
                           f"{dim}: {', '.join(known)}", "checks", "claims", dim)
    overrides = [(dim, _levels(dim, lv, fail)) for dim, lv in v["levels"].items()]
    bases = [_base(b, i, path, fail) for i, b in enumerate(v["bases"])]
    ids = [b.id for b in bases]
    for i, b in enumerate(bases):
        if ids.index(b.id) != i:
            raise fail(f"duplicate base id {b.id!r}", "bases", i, "id")
    pbases = ids[:1] if v["practice_bases"] is None else v["practice_bases"]
    for pb in pbases:
        if pb not in ids:
            raise fail(f"unknown base {pb!r}; bases: {', '.join(ids)}", "practice_bases")
    held_out = [b.id for b in bases if b.practice_only]
    ebases = v["example_bases"]
    if ebases is None:
        ebases = [b for b in pbases if b in held_out]
    for eb in ebases:
        if eb not in ids:
            raise fail(f"unknown base {eb!r}; bases: {', '.join(ids)}", "example_bases")
        if eb not in held_out:
            raise fail(f"base {eb!r} also gives test pairs, so the instructions would show test "
                       "stimuli with their answers; set practice_only = true on it or name a "
                       "practice_only base", "example_bases")

    paradigm = v["paradigm"]
    for name in PARADIGM_TABLES:
        if v[name] is not None and name != paradigm:
            raise fail(f"[{name}] is the table of paradigm {name!r}, but paradigm = {paradigm!r}",
                       name)
    # the chosen paradigm's table, its defaults where the file has none (dimension_choice: none)
    paradigm_table: dict[str, Any] = {} if paradigm not in PARADIGM_TABLES else (
        v[paradigm] or PARADIGM_TABLES[paradigm].parse({}, doc, (paradigm,), DesignError))
    conditions = tuple(_condition(c, i, path, fail) for i, c in enumerate(v["conditions"]))
    check_paradigm(paradigm, paradigm_table, conditions, fail)

    design = Design(
        path=str(path), name=v["name"] or path.stem, description=v["description"], seed=v["seed"],
        profile=v["profile"], scheme=v["scheme"], dimensions=tuple(v["dimensions"]),
        magnitudes=tuple(v["magnitudes"]), counterbalance=v["counterbalance"],
        catch_per_base=v["catch_per_base"], practice=v["practice"], practice_bases=tuple(pbases),
        bases=tuple(bases), render=settings, lead_in_s=rt["lead_in_s"], tail_s=rt["tail_s"],
        speech=rt["speech"], tts=rt["tts"], voice=rt["voice"], checks=checks, level_overrides=tuple(overrides),
        example_bases=tuple(ebases), paradigm=paradigm,
        paradigm_settings=tuple((k, tuple(x) if isinstance(x, list) else x)
                                for k, x in paradigm_table.items()),
        conditions=conditions, perceptibility_enabled=v["perceptibility"]["enabled"],
        perceptibility_thresholds=tuple(v["perceptibility"]["thresholds"].items()))
    for b in bases:  # every pair must be realisable with the levels in force
        for dim in b.dimensions or design.dimensions:
            lv = design.levels(dim, b)
            if lv.low == lv.high:
                raise fail(f"dimension {dim} has no contrast for base {b.id!r}", "bases",
                           ids.index(b.id))
    return design


def _condition(raw: dict[str, Any], i: int, path: Path, fail: Any) -> Condition:
    """A checked [[conditions]] table; its agent file is relative to the design and must exist."""
    agent = raw["agent"]
    if agent is not None:
        resolved = (path.parent / agent).resolve()
        if not resolved.is_file():
            raise fail(f"file not found: {resolved}", "conditions", i, "agent")
        agent = str(resolved)
    if raw["profile"] is not None:
        from synthesis.profiles import load_profile

        try:
            load_profile(raw["profile"])
        except (SynthesisInputError, ValueError) as e:
            raise fail(str(e), "conditions", i, "profile") from None
    vals = tuple((k, x) for k, x in raw["expressivity"].items() if x is not None)
    return Condition(raw["name"], raw["description"], raw["profile"], agent, raw["preset"], vals)


def _levels(dim: str, lv: dict[str, Any], fail: Any) -> Levels:
    """A dimension's level override: missing ends from the defaults, inside the dimension's range."""
    d = default_levels(dim, "utterance")
    vals = {k: getattr(d, k) if lv[k] is None else lv[k] for k in ("low", "neutral", "high")}
    lo, hi = DIMENSION_RANGES[dim]
    for k, x in vals.items():
        if not lo <= x <= hi:
            raise fail(f"must be a number in [{lo:g}, {hi:g}], got {x!r}", "levels", dim, k)
    if not vals["low"] <= vals["neutral"] <= vals["high"] or vals["low"] == vals["high"]:
        raise fail("needs low <= neutral <= high and low < high", "levels", dim)
    return Levels(float(vals["low"]), float(vals["neutral"]), float(vals["high"]))


def _design_file(value: str, key: str, path: Path, fail: Any, i: int) -> str:
    """A base's file (utterance, agent): a path relative to the design file that must exist."""
    resolved = (path.parent / value).resolve()
    if not resolved.is_file():
        raise fail(f"file not found: {resolved}", "bases", i, key)
    return str(resolved)


def _base(raw: dict[str, Any], i: int, path: Path, fail: Any) -> Base:
    bid = raw["id"]
    has_g, has_u = raw["gesture"] is not None, raw["utterance"] is not None
    if has_g == has_u:
        raise fail(f"base {bid!r} needs exactly one of gesture = \"LEXEME\" or utterance = \"FILE\"",
                   "bases", i)
    if has_g:
        kind, source = "gesture", raw["gesture"]
        from synthesis import load_lexicon

        if source not in set(load_lexicon().names()):
            raise fail(f"unknown gesture {source!r}; see `gesturelab lexicon`", "bases", i,
                       "gesture")
    else:
        kind = "utterance"
        source = _design_file(raw["utterance"], "utterance", path, fail, i)
    agent = raw["agent"]
    if agent is not None:
        agent = _design_file(agent, "agent", path, fail, i)
    vals = tuple((k, x) for k, x in raw["expressivity"].items() if x is not None)
    dims = raw["dimensions"]
    return Base(bid, kind, source, agent, vals, None if dims is None else tuple(dims),
                raw["practice_only"])
