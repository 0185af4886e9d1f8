"""Mapping profiles: every constant that turns expressivity values into animation parameters.

A profile is a TOML file (``synthesis/data/profiles/*.toml``) in which each constant is an inline
table ``{ value = ..., source = "paper|engine|decision|measurement: why" }``, so a reader can check
where every number of a clip comes from. ``paper-2005`` is the paper's model taken literally (with
the documented TMP sign decision); ``refined`` fixes its known flaws (see docs/profiles.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from .errors import SynthesisInputError, TomlLines, load_toml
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
    rest_threshold_base: float  # s
    rest_threshold_flt: float  # s per unit flt


@dataclass(frozen=True)
class PowerParams:
    """PWR: tension, bias, hand blending and the retraction of repeated strokes."""

    tension_gain: float  # tension = gain * pwr
    bias_gain: float  # bias = gain * pwr
    fist_gain: float  # hand_blend = fist_gain * max(pwr, 0) when the hand is not fixed
    lax_gain: float  # hand_blend = -lax_gain * max(-pwr, 0)
    retraction_base: float  # repeated stroke: back by base + per_pwr * pwr of the stroke
    retraction_pwr: float
    repeat_hold_fraction: float  # hold key at this fraction of the interval between stroke ends
    repeat_retraction_fraction: float  # retraction key at this fraction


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


@dataclass(frozen=True)
class BodyParams:
    """Reach clamp and the rest pose the arms return to."""

    reach_fraction: float
    rest_wrist_right: Vec3  # m, world frame
    rest_wrist_left: Vec3
    rest_palm: str
    rest_hand: str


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


def _constant(data: dict[str, Any], lines: TomlLines, path: Path, section: str, key: str,
              ftype: Any, sources: dict[str, str]) -> Any:
    table = data.get(section, {})
    if key not in table:
        raise SynthesisInputError(
            f"[{section}] is missing the constant {key!r}", path, lines.line(section)
        )
    entry = table[key]
    line = lines.line(section, key)
    if not isinstance(entry, dict) or "value" not in entry or "source" not in entry:
        raise SynthesisInputError(
            f"{section}.{key} must be an inline table {{ value = ..., source = \"...\" }}", path, line
        )
    unknown = set(entry) - {"value", "source", "unit", "note"}
    if unknown:
        raise SynthesisInputError(f"{section}.{key}: unknown field(s) {sorted(unknown)}", path, line)
    src = str(entry["source"])
    if src.split(":", 1)[0].strip() not in SOURCES:
        raise SynthesisInputError(
            f"{section}.{key}: source must start with one of {', '.join(SOURCES)}, got {src!r}",
            path, line,
        )
    sources[f"{section}.{key}"] = src
    v = entry["value"]
    try:
        if ftype is bool:
            if not isinstance(v, bool):
                raise TypeError
            return v
        if ftype is str:
            if not isinstance(v, str):
                raise TypeError
            return v
        if ftype is int:
            if isinstance(v, bool) or not isinstance(v, int):
                raise TypeError
            return v
        if ftype == "vec3":
            if not (isinstance(v, list) and len(v) == 3):
                raise TypeError
            vec = tuple(float(x) for x in v)
            if not all(math.isfinite(x) for x in vec):
                raise TypeError
            return vec
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise TypeError
        out = float(v)
        if (section, key) in _ANGLES:
            out = math.radians(out)  # angles are written in degrees, used in radians
        return out
    except (TypeError, ValueError):
        want = {"vec3": "a list of 3 numbers", bool: "true or false", str: "a string",
                int: "an integer"}.get(ftype, "a finite number")
        raise SynthesisInputError(f"{section}.{key}: value must be {want}, got {v!r}", path,
                                  line) from None


def _parse(path: Path) -> Profile:
    data, lines, _ = load_toml(path)
    known = {"profile", "claims", *_SECTIONS}
    for sec in data:
        if sec not in known:
            raise SynthesisInputError(
                f"unknown section [{sec}]; expected {', '.join(sorted(known))}", path, lines.line(sec)
            )
    meta = data.get("profile", {})
    sources: dict[str, str] = {}
    built: dict[str, Any] = {}
    for sec, cls in _SECTIONS.items():
        table = data.get(sec)
        if not isinstance(table, dict):
            raise SynthesisInputError(f"missing section [{sec}]", path, 1)
        names = {f.name for f in fields(cls)}
        for k in table:
            if k not in names:
                raise SynthesisInputError(
                    f"[{sec}] has unknown constant {k!r}; expected {', '.join(sorted(names))}",
                    path, lines.line(sec, k),
                )
        kwargs = {}
        for f in fields(cls):
            ftype = "vec3" if "tuple" in str(f.type) or f.type == "Vec3" else {
                "float": float, "bool": bool, "str": str, "int": int}[str(f.type)]
            kwargs[f.name] = _constant(data, lines, path, sec, f.name, ftype, sources)
        built[sec] = cls(**kwargs)
    body: BodyParams = built["body"]
    for attr, allowed in (("rest_palm", PALM_ORIENTATIONS), ("rest_hand", HAND_SHAPES)):
        if getattr(body, attr) not in allowed:
            raise SynthesisInputError(
                f"body.{attr} must be one of {', '.join(allowed)}", path, lines.line("body", attr)
            )
    if not 0.0 < body.reach_fraction <= 1.0:
        raise SynthesisInputError("body.reach_fraction must be in (0, 1]", path,
                                  lines.line("body", "reach_fraction"))
    claims = _parse_claims(data.get("claims", {}), lines, path)
    return Profile(
        name=str(meta.get("name", path.stem)),
        description=str(meta.get("description", "")),
        claims=claims,
        path=str(path),
        sources=sources,
        **built,
    )


def _claim(dim: str, raw: Any, lines: TomlLines, path: Path, *where: Any) -> Claim:
    line = lines.line("claims", dim, *where)
    if not isinstance(raw, dict):
        raise SynthesisInputError(f"claims.{dim} must be a table", path, line)
    allowed = {"feature", "sign", "min_relative_change", "monotone", "source", "also", "note",
               "sweep"}
    unknown = set(raw) - allowed
    if unknown:
        raise SynthesisInputError(f"claims.{dim}: unknown field(s) {sorted(unknown)}", path, line)
    try:
        feature = str(raw["feature"])
        sign = int(raw["sign"])
        mrc = float(raw.get("min_relative_change", 0.0))
    except (KeyError, TypeError, ValueError) as exc:
        raise SynthesisInputError(
            f"claims.{dim} needs feature (string), sign (+1/-1) and min_relative_change: {exc}",
            path, line,
        ) from None
    if sign not in (-1, 1):
        raise SynthesisInputError(f"claims.{dim}.sign must be +1 or -1, got {sign}", path, line)
    lo_hi = DIMENSION_RANGES[dim]
    sweep = raw.get("sweep", list(lo_hi))
    if not (isinstance(sweep, list) and len(sweep) == 2
            and all(isinstance(v, int | float) and not isinstance(v, bool) for v in sweep)
            and lo_hi[0] <= sweep[0] < sweep[1] <= lo_hi[1]):
        raise SynthesisInputError(
            f"claims.{dim}.sweep must be [lo, hi] inside [{lo_hi[0]:g}, {lo_hi[1]:g}]", path, line)
    also = tuple(
        _claim(dim, a, lines, path, "also") for a in raw.get("also", [])
    ) if not where else ()
    return Claim(dim, feature, sign, mrc, bool(raw.get("monotone", True)),
                 str(raw.get("source", "")), also, (float(sweep[0]), float(sweep[1])))


def _parse_claims(table: Any, lines: TomlLines, path: Path) -> dict[str, Claim]:
    out: dict[str, Claim] = {}
    for dim, raw in table.items():
        if dim not in DIMENSIONS:
            raise SynthesisInputError(
                f"claims for unknown dimension {dim!r}; known: {', '.join(DIMENSIONS)}",
                path, lines.line("claims", dim),
            )
        out[dim] = _claim(dim, raw, lines, path)
    missing = [d for d in DIMENSIONS if d not in out]
    if missing:
        raise SynthesisInputError(f"[claims] missing for {', '.join(missing)}", path,
                                  lines.line("claims") or 1)
    return out
