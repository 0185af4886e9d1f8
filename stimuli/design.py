"""Study design files (TOML): which bases, dimensions, magnitudes and pair scheme make the stimulus set.

The design is the researcher's single statement of intent; everything the build renders follows
from it deterministically (the seed only picks catch and practice pairs). Every semantic error
names the file and the line of the offending key (docs/design-format.md).
"""

from __future__ import annotations

import random
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, overload

from synthesis.errors import SynthesisInputError, TomlLines, load_toml
from synthesis.vocab import DIMENSION_DEFAULTS, DIMENSION_RANGES, DIMENSIONS

from .render import AVATARS, RenderSettings

SCHEMES = ("neutral_vs_modified", "low_vs_high")
_TOP_KEYS = {"name", "description", "seed", "profile", "scheme", "dimensions", "magnitudes",
             "counterbalance", "catch_per_base", "practice", "practice_bases", "example_bases",
             "levels", "render", "checks", "bases", "avatar"}
_RENDER_KEYS = {"width", "height", "fps", "background", "supersample", "crf", "yfov_deg",
                "margin", "lead_in_s", "tail_s", "speech"}
_CHECK_KEYS = {"margin", "tolerance", "tolerances", "exempt_others", "allow"}
_BASE_KEYS = {"id", "gesture", "utterance", "agent", "expressivity", "dimensions",
              "practice_only"}


class DesignError(ValueError):
    """A design file that cannot be used; the message is ``file:line: cause``."""

    def __init__(self, cause: str, file: str | Path | None = None, line: int | None = None) -> None:
        self.cause, self.file, self.line = cause, None if file is None else str(file), line
        where = self.file or ""
        if line is not None:
            where = f"{where}:{line}" if where else f"line {line}"
        super().__init__(f"{where}: {cause}" if where else cause)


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
    """One clip to synthesise and render: a base at a full set of six values."""

    base: str
    expressivity: tuple[tuple[str, float], ...]  # all six codes, DIMENSIONS order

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
    exempt_others: tuple[str, ...] = ("oac",)  # dimensions whose pairs skip the "others" check
    # Features a dimension's pairs may move besides its own (a consequence, not a confound:
    # more repetitions last longer), per dimension.
    allow: tuple[tuple[str, tuple[str, ...]], ...] = ()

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

    def base(self, base_id: str) -> Base:
        return next(b for b in self.bases if b.id == base_id)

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
        """All pairs in a stable order: test pairs per base and dimension, then catch, practice."""
        out: list[PairSpec] = []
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
        picks = rng.sample(pool, min(self.practice, len(pool))) if pool else []
        for k, p in enumerate(picks):
            out.append(PairSpec(f"practice-{k + 1}-{p.id}", p.base, "practice", p.dimension,
                                p.direction, p.magnitude, p.a, p.b))
        for b in self.bases:
            if b.id in self.example_bases:
                out.extend(PairSpec(f"example-{p.id}", p.base, "example", p.dimension, p.direction,
                                    p.magnitude, p.a, p.b) for p in self._test_pairs(b))
        return out

    def reconciled(self) -> list[tuple[str, str]]:
        """(kept id, dropped id) of the pairs that would show the same clips as another pair.

        In `neutral_vs_modified`, a dimension with room on one side of neutral only (oac and rep
        of a lone gesture) gives an "up" pair that is the "down" pair reversed, and
        `counterbalance` lists every pair reversed; the study app chooses the order a pair is
        shown in, per participant, so one pair is kept (docs/design-format.md, "Pairs").
        """
        return [x for b in self.bases for x in self._test_pairs(b, dropped=True)]

    def warnings(self) -> list[str]:
        """Problems that do not stop a build but that a reviewer would object to."""
        out = []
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
        """Unique clips needed by all pairs, in first-use order."""
        seen: dict[ClipSpec, None] = {}
        for p in self.pairs():
            seen.setdefault(p.a)
            seen.setdefault(p.b)
        return list(seen)


# ------------------------------------------------------------------------------------- loading
def load_design(path: str | Path) -> Design:
    """Read and validate a design file; raises :class:`DesignError` with file and line."""
    p = Path(path)
    try:
        data, lines, _ = load_toml(p)
    except SynthesisInputError as e:
        raise DesignError(e.cause, p, e.line) from None
    return _parse(data, lines, p)


def _parse(data: dict[str, Any], lines: TomlLines, path: Path) -> Design:
    def fail(cause: str, *where: Any) -> DesignError:
        return DesignError(cause, path, lines.line(*where) if where else None)

    def unknown(table: dict[str, Any], allowed: set[str], *where: Any) -> None:
        for k in table:
            if k not in allowed:
                raise fail(f"unknown key {k!r}; allowed: {', '.join(sorted(allowed))}", *where, k)

    unknown(data, _TOP_KEYS)

    def get(table: dict[str, Any], key: str, kind: type | tuple[type, ...], default: Any,
            *where: Any) -> Any:
        if key not in table:
            return default
        v = table[key]
        if isinstance(v, bool) and kind in (int, float, (int, float)):
            raise fail(f"{key} must be a number, got {v!r}", *where, key)
        if not isinstance(v, kind):
            name = kind.__name__ if isinstance(kind, type) else " or ".join(k.__name__ for k in kind)
            raise fail(f"{key} must be of type {name}, got {v!r}", *where, key)
        return v

    name = get(data, "name", str, path.stem)
    seed = get(data, "seed", int, 0)
    profile = get(data, "profile", str, "paper-2005")
    try:
        from synthesis.profiles import load_profile

        load_profile(profile)
    except (SynthesisInputError, ValueError) as e:
        raise fail(f"profile: {e}", "profile") from None
    scheme = get(data, "scheme", str, "neutral_vs_modified")
    if scheme not in SCHEMES:
        raise fail(f"scheme must be one of {', '.join(SCHEMES)}, got {scheme!r}", "scheme")
    dims = get(data, "dimensions", list, list(DIMENSIONS))
    dims = _dimensions(dims, fail, "dimensions")
    mags = get(data, "magnitudes", list, [1.0])
    if not mags:
        raise fail("magnitudes must list at least one value", "magnitudes")
    for m in mags:
        if isinstance(m, bool) or not isinstance(m, int | float) or not 0 < m <= 1:
            raise fail(f"magnitudes must be numbers in (0, 1], got {m!r}", "magnitudes")
    catch = get(data, "catch_per_base", int, 1)
    practice = get(data, "practice", int, 0)
    if catch < 0 or catch > 100:
        raise fail(f"catch_per_base must be in [0, 100], got {catch}", "catch_per_base")
    if practice < 0 or practice > 100:
        raise fail(f"practice must be in [0, 100], got {practice}", "practice")

    rt = get(data, "render", dict, {})
    unknown(rt, _RENDER_KEYS, "render")
    kwargs = {k: rt[k] for k in ("width", "height", "fps", "supersample", "crf", "yfov_deg",
                                  "margin") if k in rt}
    if "background" in rt:
        bg = rt["background"]
        if not isinstance(bg, list) or not all(isinstance(c, float | int) and not isinstance(c, bool)
                                               for c in bg):
            raise fail("background must be a list of 3 or 4 floats in [0, 1]", "render",
                       "background")
        kwargs["background"] = tuple(float(c) for c in bg)
    # The avatar is a factor of the study (one per design): every clip of the set shows it.
    avatar = get(data, "avatar", str, "mannequin")
    if avatar not in AVATARS:
        raise fail(f"avatar must be one of {', '.join(AVATARS)}, got {avatar!r}", "avatar")
    kwargs["avatar"] = avatar
    try:
        settings = RenderSettings(**kwargs)
    except (ValueError, TypeError) as e:
        bad = next((k for k in kwargs if k in str(e)), None)
        raise fail(str(e), "render", *( [bad] if bad else [])) from None
    lead_in = get(rt, "lead_in_s", (int, float), 0.3, "render")
    tail = get(rt, "tail_s", (int, float), 0.3, "render")
    for k, v in (("lead_in_s", lead_in), ("tail_s", tail)):
        if not 0 <= v <= 5:
            raise fail(f"{k} must be in [0, 5] seconds, got {v}", "render", k)
    speech = get(rt, "speech", bool, False, "render")

    ct = get(data, "checks", dict, {})
    unknown(ct, _CHECK_KEYS, "checks")
    margin = get(ct, "margin", (int, float), None, "checks")
    tol = get(ct, "tolerance", (int, float), 0.25, "checks")
    if tol < 0 or (margin is not None and margin < 0):
        raise fail("checks.margin and checks.tolerance must be >= 0", "checks")
    tols = get(ct, "tolerances", dict, {}, "checks")
    for k, v in tols.items():
        if isinstance(v, bool) or not isinstance(v, int | float) or v < 0:
            raise fail(f"tolerance for {k!r} must be a number >= 0, got {v!r}", "checks",
                       "tolerances", k)
    exempt = _dimensions(get(ct, "exempt_others", list, ["oac"], "checks"), fail, "checks",
                         "exempt_others")
    allow = []
    for dim, feats in get(ct, "allow", dict, {}, "checks").items():
        if dim not in DIMENSIONS:
            raise fail(f"checks.allow: unknown dimension {dim!r}", "checks", "allow", dim)
        if not isinstance(feats, list) or not all(isinstance(f, str) for f in feats):
            raise fail(f"checks.allow.{dim} must be a list of feature names", "checks", "allow",
                       dim)
        allow.append((dim, tuple(feats)))
    checks = CheckSettings(None if margin is None else float(margin), float(tol),
                           tuple((str(k), float(v)) for k, v in tols.items()), tuple(exempt),
                           tuple(allow))

    overrides = []
    for dim, lv in get(data, "levels", dict, {}).items():
        if dim not in DIMENSIONS:
            raise fail(f"levels: unknown dimension {dim!r}; known: {', '.join(DIMENSIONS)}",
                       "levels", dim)
        if not isinstance(lv, dict) or set(lv) - {"low", "neutral", "high"}:
            raise fail("levels.<dim> must be a table with low, neutral, high", "levels", dim)
        d = default_levels(dim, "utterance")
        vals = {k: lv.get(k, getattr(d, k)) for k in ("low", "neutral", "high")}
        lo, hi = DIMENSION_RANGES[dim]
        for k, v in vals.items():
            if isinstance(v, bool) or not isinstance(v, int | float) or not lo <= v <= hi:
                raise fail(f"levels.{dim}.{k} must be a number in [{lo:g}, {hi:g}], got {v!r}",
                           "levels", dim, k)
        if not vals["low"] <= vals["neutral"] <= vals["high"] or vals["low"] == vals["high"]:
            raise fail(f"levels.{dim} needs low <= neutral <= high and low < high", "levels", dim)
        overrides.append((dim, Levels(float(vals["low"]), float(vals["neutral"]),
                                      float(vals["high"]))))

    raw_bases = data.get("bases")
    if not isinstance(raw_bases, list) or not raw_bases:
        raise fail("the design needs at least one [[bases]] table", *(["bases"] if raw_bases else []))
    bases = [_base(b, i, path, fail, unknown) for i, b in enumerate(raw_bases)]
    ids = [b.id for b in bases]
    for i, b in enumerate(bases):
        if ids.index(b.id) != i:
            raise fail(f"duplicate base id {b.id!r}", "bases", i, "id")
    pbases = get(data, "practice_bases", list, ids[:1])
    for pb in pbases:
        if pb not in ids:
            raise fail(f"practice_bases: unknown base {pb!r}; bases: {', '.join(ids)}",
                       "practice_bases")
    held_out = [b.id for b in bases if b.practice_only]
    ebases = get(data, "example_bases", list, [b for b in pbases if b in held_out])
    for eb in ebases:
        if eb not in ids:
            raise fail(f"example_bases: unknown base {eb!r}; bases: {', '.join(ids)}",
                       "example_bases")
        if eb not in held_out:
            raise fail(f"example_bases: base {eb!r} also gives test pairs, so the instructions "
                       "would show test stimuli with their answers; set practice_only = true on it "
                       "or name a practice_only base", "example_bases")

    design = Design(
        path=str(path), name=name, description=get(data, "description", str, ""), seed=seed,
        profile=profile, scheme=scheme, dimensions=tuple(dims),
        magnitudes=tuple(float(m) for m in mags), counterbalance=get(data, "counterbalance", bool,
                                                                     False),
        catch_per_base=catch, practice=practice, practice_bases=tuple(pbases),
        bases=tuple(bases), render=settings, lead_in_s=float(lead_in), tail_s=float(tail),
        speech=speech, checks=checks, level_overrides=tuple(overrides), example_bases=tuple(ebases))
    for b in bases:  # every pair must be realisable with the levels in force
        for dim in b.dimensions or design.dimensions:
            lv = design.levels(dim, b)
            if lv.low == lv.high:
                raise fail(f"dimension {dim} has no contrast for base {b.id!r}", "bases",
                           ids.index(b.id))
    return design


def _dimensions(dims: Any, fail: Any, *where: Any) -> list[str]:
    if not isinstance(dims, list) or not dims:
        raise fail("must be a non-empty list of dimension codes", *where)
    for d in dims:
        if d not in DIMENSIONS:
            raise fail(f"unknown dimension {d!r}; known codes: {', '.join(DIMENSIONS)}", *where)
    if len(set(dims)) != len(dims):
        raise fail("dimensions are listed twice", *where)
    return list(dims)


def _design_file(value: Any, key: str, path: Path, fail: Any, i: int) -> str:
    """A base's file (utterance, agent): a path relative to the design file that must exist."""
    if not isinstance(value, str):
        raise fail(f"{key} must be a file path (string)", "bases", i, key)
    resolved = (path.parent / value).resolve()
    if not resolved.is_file():
        raise fail(f"{key} file not found: {resolved}", "bases", i, key)
    return str(resolved)


def _base(raw: Any, i: int, path: Path, fail: Any, unknown: Any) -> Base:
    if not isinstance(raw, dict):
        raise fail("each [[bases]] entry must be a table", "bases", i)
    unknown(raw, _BASE_KEYS, "bases", i)
    bid = raw.get("id")
    if not isinstance(bid, str) or not bid or not all(c.isalnum() or c in "_." for c in bid):
        raise fail(f"bases.id must be a non-empty name of letters, digits, '_' or '.', got {bid!r}",
                   "bases", i, "id")
    has_g, has_u = "gesture" in raw, "utterance" in raw
    if has_g == has_u:
        raise fail(f"base {bid!r} needs exactly one of gesture = \"LEXEME\" or utterance = \"FILE\"",
                   "bases", i)
    if has_g:
        kind, source = "gesture", raw["gesture"]
        if not isinstance(source, str):
            raise fail("gesture must be a lexeme name (string)", "bases", i, "gesture")
        try:
            from synthesis import load_lexicon

            names = set(load_lexicon().names())
        except ImportError:
            names = None
        if names is not None and source not in names:
            raise fail(f"unknown gesture {source!r}; see `gesturelab lexicon`", "bases", i,
                       "gesture")
    else:
        kind = "utterance"
        source = _design_file(raw["utterance"], "utterance", path, fail, i)
    agent = raw.get("agent")
    if agent is not None:
        agent = _design_file(agent, "agent", path, fail, i)
    ex = raw.get("expressivity", {})
    if not isinstance(ex, dict):
        raise fail("expressivity must be a table of dimension = value", "bases", i, "expressivity")
    vals = []
    for k, v in ex.items():
        lo, hi = DIMENSION_RANGES.get(k, (0, 0))
        if k not in DIMENSIONS:
            raise fail(f"unknown dimension {k!r}; known codes: {', '.join(DIMENSIONS)}", "bases", i,
                       "expressivity")
        if isinstance(v, bool) or not isinstance(v, int | float) or not lo <= v <= hi:
            raise fail(f"{k} must be a number in [{lo:g}, {hi:g}], got {v!r}", "bases", i,
                       "expressivity")
        vals.append((k, float(v)))
    dims = raw.get("dimensions")
    if dims is not None:
        dims = tuple(_dimensions(dims, fail, "bases", i, "dimensions"))
    po = raw.get("practice_only", False)
    if not isinstance(po, bool):
        raise fail("practice_only must be true or false", "bases", i, "practice_only")
    return Base(bid, kind, source, agent, tuple(vals), dims, po)
