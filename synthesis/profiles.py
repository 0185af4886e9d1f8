"""Mapping profiles: every constant that turns expressivity values into animation parameters.

A profile is a TOML file (``synthesis/data/profiles/*.toml``) in which each constant is an inline
table ``{ value = ..., source = "paper|engine|decision|measurement: why" }``, so a reader can check
where every number of a clip comes from. ``paper-2005`` is the paper's model taken literally (with
the documented TMP sign decision); ``refined`` fixes its known flaws (see docs/profiles.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from functools import cached_property
from pathlib import Path
from typing import Any

from common.spec import REQUIRED, Field, Table, choice, flag, integer, list_of, number, text
from common.tomlfile import TomlDoc, read_toml

from .body import BodyVolume, Solid
from .errors import SynthesisInputError
from .vocab import DIMENSION_RANGES, DIMENSIONS, HAND_SHAPES, PALM_ORIENTATIONS

PROFILE_DIR = Path(__file__).parent / "data" / "profiles"
SOURCES = ("paper", "engine", "decision", "measurement")

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class SpatialParams:
    """SPC: sector scaling factors and elbow swivel (docs/reference.md, "SPC")."""

    expand: Vec3  # (f_h, f_v, f_f) used when spc >= 0
    contract: Vec3  # used when spc < 0
    swivel_default: float  # rad
    swivel_spc_factor: float  # theta' = theta * (1 + factor * spc)
    swivel_max: float  # rad, clamp for spc > 0
    swivel_min: float  # rad, clamp for spc < 0
    solar_plexus: Vec3  # m above the pelvis root, origin of the sector coordinates
    z_factor_below: float  # Z sector depth factor where the Y sector centre is below 0


@dataclass(frozen=True)
class TimingParams:
    """TMP: Fitts' law segment durations, holds and speech anchoring (docs/reference.md, "TMP")."""

    fitts_a: float  # s
    fitts_b: float  # s/bit for average speed
    tmp_k: float  # b = b0 * (1 - tmp_k * tmp)
    speed_scale: float  # b *= 1 - speed_scale * s, s = -2..2
    stroke_speed_bonus: float  # extra speed steps added to stroke segments (0 = none)
    stroke_duration_factor: float  # stroke movement durations are multiplied by this (1 = none)
    transition_duration_factor: float  # preparation, retraction, joining durations times this
    pre_stroke_hold: float  # s
    post_stroke_hold: float  # s
    hold_tmp_k: float  # holds *= 1 - hold_tmp_k * tmp (0 = holds unaffected by tmp)
    min_movement_cm: float  # shorter movements take fitts_a
    anchor_fraction: float  # stroke end at word start + fraction * word duration
    lead_in: float  # s of rest before the first movement
    tail: float  # s of rest after the last movement


@dataclass(frozen=True)
class FluidityParams:
    """FLT: continuity of the wrist spline and the rest/joining threshold (docs/reference.md, "FLT")."""

    continuity_gain: float  # continuity = gain * flt + offset
    continuity_offset: float
    continuity_max: float  # upper clamp of the continuity (1 = the whole KB range)
    hold_tension_offset: float  # keys bounding a hold: tension + offset + flt_gain*flt + pwr_gain*pwr
    hold_tension_flt: float
    hold_flt_k: float  # holds *= 1 - hold_flt_k * flt (0 = holds unaffected by flt)
    rest_threshold_base: float  # s
    rest_threshold_flt: float  # s per unit flt


@dataclass(frozen=True)
class PowerParams:
    """PWR: tension, bias, hand blending and the retraction of repeated strokes."""

    tension_gain: float  # tension = gain * pwr
    bias_gain: float  # bias = gain * pwr
    hold_tension_pwr: float  # pwr term of the hold keys' tension (see FluidityParams)
    stroke_end_tension_pwr: float  # a stroke end's tension is the hold's minus this * max(pwr, 0)
    stroke_end_continuity_pwr: float  # its continuity the gesture's minus this * max(pwr, 0)
    fist_gain: float  # hand_blend = fist_gain * max(pwr, 0) when the hand is not fixed
    lax_gain: float  # hand_blend = -lax_gain * max(-pwr, 0)
    retraction_base: float  # repeated stroke: back by base + per_pwr * pwr of the stroke
    retraction_pwr: float
    repeat_hold_fraction: float  # hold key at this fraction of the interval between stroke ends
    repeat_retraction_fraction: float  # retraction key at this fraction
    # The arm's motion (refined, issue 13); the defaults are paper-2005's (no effect).
    stroke_duration_pwr: float = 0.0  # stroke durations *= 1 - this * max(pwr, 0), end kept
    windup_pwr: float = 0.0  # stroke start pulled back by this * max(pwr, 0) of its first segment
    shortfall_pwr: float = 0.0  # stroke end pulled back along its last segment by this * max(-pwr, 0)
    sag_pwr: float = 0.0  # m; the stroke's keys (and so its holds) lowered by this * max(-pwr, 0)


@dataclass(frozen=True)
class RepetitionParams:
    """REP: stroke expansion horizon, and the virtual accents used for speech-free gestures."""

    horizon_x: float  # horizon = x * (1 + rep) * t_rheme for rep > 0
    speechless_accent_interval: float  # s between virtual accents after a lone gesture's stroke
    speechless_accents: int  # how many virtual accents follow it
    min_repeat_interval: float  # s; accents closer than this to the previous stroke end are skipped


@dataclass(frozen=True)
class ActivationParams:
    """OAC: the tag filter (strict: activation > 1 - oac)."""

    strict: bool


Solid7 = tuple[float, float, float, float, float, float, float]
BODY_SOLIDS = ("pelvis", "abdomen", "chest", "neck", "head", "thigh")


@dataclass(frozen=True)
class BodyParams:
    """Reach clamp, the rest pose the arms return to, and the body volume they keep out of."""

    reach_fraction: float
    rest_wrist_right: Vec3  # m, world frame
    rest_wrist_left: Vec3
    rest_palm: str
    rest_hand: str
    clearance: float  # m between the arm's surface and the body (synthesis.body)
    clearance_blend: float  # m over which the push fades in
    forearm_radius: tuple[float, float]  # m at the elbow and at the wrist
    hand_reach: float  # m beyond the wrist of the hand's sample
    hand_radius: float  # m
    # Rounded boxes [cx, cy, cz, hx, hy, hz, radius], m, world frame at rest; the thigh is the
    # right one (the left is its mirror).
    pelvis: Solid7
    abdomen: Solid7
    chest: Solid7
    neck: Solid7
    head: Solid7
    thigh: Solid7

    @cached_property
    def volume(self) -> BodyVolume:
        """The body volume of synthesis.body built from these constants."""
        solids = []
        for name in BODY_SOLIDS:
            cx, cy, cz, hx, hy, hz, r = getattr(self, name)
            solids.append(Solid(name, (cx, cy, cz), (hx, hy, hz), r))
            if name == "thigh":
                solids.append(Solid("thigh_left", (-cx, cy, cz), (hx, hy, hz), r))
        fr = self.forearm_radius
        return BodyVolume(tuple(solids), self.clearance, self.clearance_blend, (fr[0], fr[1]),
                          self.hand_reach, self.hand_radius)


@dataclass(frozen=True)
class Claim:
    """What a dimension must do to an objective feature (the manipulation check of a stimulus).

    Over the sweep ``sweep = (lo, hi)`` of the dimension (everything else generic), the relative
    change ``sign * (f(hi) - f(lo)) / max(|f(lo)|, |f(hi)|)`` (bounded in [-2, 2], defined when
    f(lo) = 0) is at least ``min_relative_change``. ``monotone`` says whether the feature is also
    claimed to be monotone (Spearman rho >= 0.9 over -1, -0.5, 0, 0.5, 1 of the sweep).
    """

    dimension: str
    feature: str
    sign: int
    min_relative_change: float
    monotone: bool = True
    source: str = ""
    also: tuple[Claim, ...] = ()
    sweep: tuple[float, float] = (-1.0, 1.0)

    def relative_change(self, f_lo: float, f_hi: float) -> float:
        """sign * (f_hi - f_lo) / max(|f_lo|, |f_hi|); 0 when both are 0."""
        m = max(abs(f_lo), abs(f_hi))
        return 0.0 if m == 0 else self.sign * (f_hi - f_lo) / m

    def holds(self, f_lo: float, f_hi: float) -> bool:
        return self.relative_change(f_lo, f_hi) >= self.min_relative_change


@dataclass(frozen=True)
class Profile:
    name: str
    description: str
    spatial: SpatialParams
    timing: TimingParams
    fluidity: FluidityParams
    power: PowerParams
    repetition: RepetitionParams
    activation: ActivationParams
    body: BodyParams
    claims: dict[str, Claim]
    path: str = ""
    sources: dict[str, str] = field(default_factory=dict)  # "section.key" -> source note

    def __hash__(self) -> int:  # dict field: hash by identity of the file it came from
        return hash((self.name, self.path))


_SECTIONS: dict[str, type] = {
    "spatial": SpatialParams,
    "timing": TimingParams,
    "fluidity": FluidityParams,
    "power": PowerParams,
    "repetition": RepetitionParams,
    "activation": ActivationParams,
    "body": BodyParams,
}
_ANGLES = {("spatial", "swivel_default"), ("spatial", "swivel_max"), ("spatial", "swivel_min")}


def available_profiles() -> list[str]:
    """Names of the shipped profiles (files in synthesis/data/profiles)."""
    return sorted(p.stem for p in PROFILE_DIR.glob("*.toml"))


def _resolve(name_or_path: str | Path) -> Path:
    p = Path(name_or_path)
    if p.suffix == ".toml" or p.exists():
        return p
    candidate = PROFILE_DIR / f"{name_or_path}.toml"
    if not candidate.exists():
        raise SynthesisInputError(
            f"unknown profile {str(name_or_path)!r}; available: {', '.join(available_profiles())}"
        )
    return candidate


_CACHE: dict[tuple[str, float], Profile] = {}


def load_profile(name_or_path: str | Path = "paper-2005") -> Profile:
    """Load and check a mapping profile by shipped name or file path (cached per file version)."""
    path = _resolve(name_or_path)
    try:
        key = (str(path.resolve()), path.stat().st_mtime)
    except OSError:
        raise SynthesisInputError("file not found", path) from None
    if key not in _CACHE:
        _CACHE[key] = _parse(path)
    return _CACHE[key]


# ------------------------------------------------------------------ the file format, declared once
def _source(v: str) -> str | None:
    if v.split(":", 1)[0].strip() in SOURCES:
        return None
    return f"must start with one of {', '.join(SOURCES)} (then ': why'), got {v!r}"


def _value_rule(section: str, name: str, ftype: Any) -> Field:
    """The rule of one constant's ``value``: its type, and a range where the model needs one."""
    special = _VALUE_RULES.get((section, name))
    if special is not None:
        return special
    if "tuple" in str(ftype) or ftype == "Vec3":
        return list_of(number(), REQUIRED, min_len=3, max_len=3)
    return {"float": number(default=REQUIRED), "bool": flag(REQUIRED), "str": text(REQUIRED),
            "int": integer(default=REQUIRED)}[str(ftype)]


_VALUE_RULES: dict[tuple[str, str], Field] = {
    ("body", "reach_fraction"): number(0, 1, REQUIRED, low_open=True,
                                       doc="the fraction of the arm's length a wrist goal may reach"),
    ("body", "rest_palm"): choice(PALM_ORIENTATIONS, REQUIRED),
    ("body", "rest_hand"): choice(HAND_SHAPES, REQUIRED),
    ("body", "forearm_radius"): list_of(number(0), REQUIRED, min_len=2, max_len=2,
                                        doc="[at the elbow, at the wrist], m"),
    ("body", "clearance"): number(0, None, REQUIRED),
    ("power", "stroke_duration_pwr"): number(0, 1, REQUIRED, high_open=True,
                                             doc="the share of the stroke's time pwr = +1 removes"),
    ("power", "windup_pwr"): number(0, 1, REQUIRED,
                                    doc="the fraction of the stroke's first segment pulled back"),
    ("power", "shortfall_pwr"): number(0, 0.5, REQUIRED,
                                           doc="the fraction of the stroke's last segment"
                                               " pwr = -1 leaves out"),
    ("power", "sag_pwr"): number(0, 0.2, REQUIRED, doc="m the stroke sits lower at pwr = -1"),
    ("body", "clearance_blend"): number(0, None, REQUIRED),
    **{("body", name): list_of(number(), REQUIRED, min_len=7, max_len=7,
                               doc="[cx, cy, cz, hx, hy, hz, radius], m")
       for name in BODY_SOLIDS},
}


def _constant_rule(section: str, name: str, ftype: Any) -> Table:
    return Table({"value": _value_rule(section, name, ftype),
                  "source": Field("str", REQUIRED, check=_source,
                                  doc="paper, engine, decision or measurement, then ': why'"),
                  "unit": text(), "note": text()},
                 required=True, doc='an inline table { value = ..., source = "..." }')


def _claim_rule(nested: bool) -> Table:
    fields_: dict[str, Field | Table] = {
        "feature": text(REQUIRED, min_len=1),
        "sign": choice((-1, 1), REQUIRED, doc="+1: the feature rises with the dimension"),
        "min_relative_change": number(0, None, 0.0),
        "monotone": flag(True),
        "source": text(""),
        "note": text(),
        "sweep": list_of(number(), None, min_len=2, max_len=2, doc="[lo, hi] inside the dimension's range"),
    }
    if not nested:
        fields_["also"] = list_of(_claim_rule(True), [])
    return Table(fields_, what="claim field")


PROFILE_FILE = Table({
    "profile": Table({"name": text(None, min_len=1), "description": text("")}),
    **{sec: Table({f.name: _constant_rule(sec, f.name, f.type) for f in fields(cls)},
                  required=True, what="constant", doc=f"the [{sec}] table of constants")
       for sec, cls in _SECTIONS.items()},
    "claims": Table(other=_claim_rule(False), other_keys=DIMENSIONS, what="dimension"),
}, what="section")
"""A mapping profile file (docs/profiles.md): every section, constant, its value's type and its source."""


def _parse(path: Path) -> Profile:
    doc = read_toml(path, SynthesisInputError)
    v = PROFILE_FILE.parse(doc.data, doc, error=SynthesisInputError)
    sources: dict[str, str] = {}
    built: dict[str, Any] = {}
    for sec, cls in _SECTIONS.items():
        kwargs: dict[str, Any] = {}
        for name, entry in v[sec].items():
            sources[f"{sec}.{name}"] = entry["source"]
            value = entry["value"]
            if isinstance(value, list):
                value = tuple(value)
            elif (sec, name) in _ANGLES:
                value = math.radians(value)  # angles are written in degrees, used in radians
            kwargs[name] = value
        built[sec] = cls(**kwargs)
    claims = {dim: _claim(dim, raw, doc) for dim, raw in v["claims"].items()}
    missing = [d for d in DIMENSIONS if d not in claims]
    if missing:
        raise doc.error(f"missing for {', '.join(missing)}", "claims", error=SynthesisInputError)
    meta = v["profile"]
    return Profile(
        name=meta["name"] or path.stem,
        description=meta["description"],
        claims=claims,
        path=str(path),
        sources=sources,
        **built,
    )


def _claim(dim: str, raw: dict[str, Any], doc: TomlDoc, *where: Any) -> Claim:
    """A checked claim table as a Claim; its sweep must lie inside the dimension's range."""
    lo, hi = DIMENSION_RANGES[dim]
    sweep = raw["sweep"] if raw["sweep"] is not None else [lo, hi]
    if not lo <= sweep[0] < sweep[1] <= hi:
        raise doc.error(f"must be [lo, hi] with lo < hi inside [{lo:g}, {hi:g}], got {sweep!r}",
                        "claims", dim, *where, "sweep", error=SynthesisInputError)
    also = tuple(_claim(dim, a, doc, "also", i) for i, a in enumerate(raw.get("also", [])))
    return Claim(dim, raw["feature"], raw["sign"], raw["min_relative_change"], raw["monotone"],
                 raw["source"], also, (float(sweep[0]), float(sweep[1])))
