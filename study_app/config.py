"""Study configuration: a TOML file validated into a frozen `StudyConfig`.

Errors name the file, the line and the cause, because a researcher editing a config by hand must be
able to fix it without reading this code. Everything has a default, so an empty file is a valid
(if bland) study; docs/study-config.md documents every key.
"""

from __future__ import annotations

import os
import re
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

from analysis.exclude import RT_ORIGINS, ExclusionRules

DIMENSIONS: tuple[str, ...] = ("oac", "spc", "tmp", "flt", "pwr", "rep")

# Plain words a non-expert understands: "in B compared to A, the movements are ..."
DEFAULT_OPTIONS: dict[str, dict[str, str]] = {
    "oac": {"plus": "more gestures, more active overall", "minus": "fewer gestures, less active overall"},
    "spc": {"plus": "bigger, wider movements", "minus": "smaller, more contracted movements"},
    "tmp": {"plus": "quicker movements", "minus": "slower, more sustained movements"},
    "flt": {"plus": "smoother, more flowing movements", "minus": "jerkier, more abrupt movements"},
    "pwr": {"plus": "stronger, more forceful movements", "minus": "weaker, more relaxed movements"},
    "rep": {"plus": "more repeated strokes", "minus": "fewer repeated strokes"},
}
DEFAULT_EXPLANATIONS: dict[str, str] = {
    "oac": "Overall activation: how much the agent gestures at all.",
    "spc": "Spatial extent: how much space the arms use, from small and close to the body to wide.",
    "tmp": "Temporal extent: how fast the arm moves from one position to the next.",
    "flt": "Fluidity: whether the movement flows smoothly or is jerky with sudden stops.",
    "pwr": "Power: how strong, tense and forceful the movement looks (fists, sharp accelerations).",
    "rep": "Repetition: how often the main stroke of a gesture is repeated.",
}
DEFAULT_TEXTS: dict[str, str] = {
    "welcome": "Welcome! In this study you will watch short animations of a virtual character "
               "gesturing and tell us how two versions differ.",
    "consent": "Participation is voluntary. We record your answers, reaction times and screen size, "
               "but nothing that identifies you beyond your recruitment platform ID. "
               "You may stop at any time by closing the page.",
    "instructions": "Each trial shows two videos, A and B, of the same gesture. They differ in at most "
                    "one way. Watch both to the end, then choose how the movement in B differs from A.",
    "debrief": "Thank you for taking part!",
}
NO_DIFFERENCE_LABEL = "no difference"


class ConfigError(ValueError):
    """A study config that cannot be used; the message names file, line and cause."""


# The [exclusions] table is one definition shared with the analysis (the dashboard applies the
# very rules the final analysis applies); this module only adds line-numbered validation.
Exclusions = ExclusionRules


@dataclass(frozen=True)
class Option:
    """One answer button: a dimension and a direction (both None = "no difference")."""

    dimension: str | None
    direction: int | None
    label: str
    key: str

    def as_json(self) -> dict[str, Any]:
        return {"dimension": self.dimension, "direction": self.direction, "label": self.label,
                "key": self.key}


# Keyboard shortcuts: top row = more (+1), home row = less (-1), in dimension order; n = no difference.
PLUS_KEYS = "qwerty"
MINUS_KEYS = "asdfgh"


@dataclass(frozen=True)
class StudyConfig:
    """Everything the app needs to know about one study, validated."""

    name: str = "study"
    title: str = "Gesture study"
    stimuli: Path | None = None
    texts: Mapping[str, str] = field(default_factory=lambda: dict(DEFAULT_TEXTS))
    option_labels: Mapping[str, Mapping[str, str]] = field(default_factory=lambda: dict(DEFAULT_OPTIONS))
    explanations: Mapping[str, str] = field(default_factory=lambda: dict(DEFAULT_EXPLANATIONS))
    dimensions: tuple[str, ...] = DIMENSIONS
    no_difference: bool = True
    trials_per_participant: int = 0          # test trials; 0 = every test pair once
    trials_per_dimension: int = 0            # instead: this many test trials of each dimension
    practice_trials: int = 2
    practice_feedback: bool = True
    catch_trials: int = 2
    attention_trials: int = 1
    replay_limit: int = 2
    must_watch: bool = True
    target_participants: int = 40
    completion_code: str = "GESTURELAB"
    redirect_url: str | None = None
    reservation_timeout_min: float = 60.0
    max_video_failures: int = 3
    # new runs per client address (keyed hash) within join_window_hours; 0 = no limit. 50 lets a
    # lab's participants share one NAT address but stops one client taking the whole design.
    max_joins_per_address: int = 50
    join_window_hours: float = 24.0
    allow_bots: bool = False
    # pre-flight device rules (checked by the page before joining; see docs/study-config.md)
    desktop_only: bool = False
    min_viewport_width: int = 0
    min_viewport_height: int = 0
    streak_flag: int = 8
    exclusions: Exclusions = field(default_factory=Exclusions)
    trusted_proxies: int = 0                 # [server]: reverse proxies whose X-Forwarded-For is believed
    source: str | None = None

    @cached_property
    def options(self) -> tuple[Option, ...]:
        """The answer options (computed once per config: the trial JSON carries them each time)."""
        out = []
        for i, dim in enumerate(self.dimensions):
            labels = self.option_labels[dim]
            out.append(Option(dim, 1, labels["plus"], PLUS_KEYS[i]))
            out.append(Option(dim, -1, labels["minus"], MINUS_KEYS[i]))
        if self.no_difference:
            out.append(Option(None, None, NO_DIFFERENCE_LABEL, "n"))
        return tuple(out)

    @cached_property
    def _labels(self) -> dict[tuple[str | None, int | None], str]:
        return {(o.dimension, o.direction): o.label for o in self.options}

    @property
    def n_options(self) -> int:
        return len(self.options)

    def label_of(self, dimension: str | None, direction: int | None) -> str:
        return self._labels.get((dimension, direction), NO_DIFFERENCE_LABEL)


# key -> (type, check, message); table "study" holds the scalars.
_SCALARS: dict[str, tuple[type | tuple[type, ...], Any]] = {
    "name": (str, lambda v: bool(re.fullmatch(r"[A-Za-z0-9_.-]{1,64}", v))),
    "title": (str, lambda v: 0 < len(v) <= 200),
    "stimuli": (str, lambda v: len(v) > 0),
    "no_difference": (bool, None),
    "trials_per_participant": (int, lambda v: 0 <= v <= 10000),
    "trials_per_dimension": (int, lambda v: 0 <= v <= 10000),
    "practice_trials": (int, lambda v: 0 <= v <= 100),
    "practice_feedback": (bool, None),
    "catch_trials": (int, lambda v: 0 <= v <= 100),
    "attention_trials": (int, lambda v: 0 <= v <= 100),
    "replay_limit": (int, lambda v: 0 <= v <= 100),
    "must_watch": (bool, None),
    "target_participants": (int, lambda v: 1 <= v <= 1_000_000),
    "completion_code": (str, lambda v: bool(re.fullmatch(r"[A-Za-z0-9_-]{1,64}", v))),
    "redirect_url": (str, lambda v: v.startswith(("https://", "http://"))),
    "reservation_timeout_min": ((int, float), lambda v: 0 < v <= 7 * 24 * 60),
    "max_video_failures": (int, lambda v: 0 <= v <= 100),
    "max_joins_per_address": (int, lambda v: 0 <= v <= 1_000_000),
    "join_window_hours": ((int, float), lambda v: 0 < v <= 24 * 366),
    "allow_bots": (bool, None),
    "desktop_only": (bool, None),
    "min_viewport_width": (int, lambda v: 0 <= v <= 10000),
    "min_viewport_height": (int, lambda v: 0 <= v <= 10000),
    "streak_flag": (int, lambda v: 2 <= v <= 1000),
    "dimensions": (list, lambda v: len(v) > 0 and all(d in DIMENSIONS for d in v) and len(set(v)) == len(v)),
}
_EXCLUSIONS: dict[str, tuple[type | tuple[type, ...], Any]] = {
    "min_catch_accuracy": ((int, float), lambda v: 0 <= v <= 1),
    "min_attention_accuracy": ((int, float), lambda v: 0 <= v <= 1),
    "rt_floor_ms": ((int, float), lambda v: 0 <= v <= 600_000),
    "max_speeder_fraction": ((int, float), lambda v: 0 <= v <= 1),
    "require_complete": (bool, None),
    "rt_origin": (str, lambda v: v in RT_ORIGINS),
}
MAX_TRUSTED_PROXIES = 10
_SERVER: dict[str, tuple[type | tuple[type, ...], Any]] = {
    "trusted_proxies": (int, lambda v: 0 <= v <= MAX_TRUSTED_PROXIES),
}
_TABLES = {"study", "texts", "options", "explanations", "exclusions", "server"}


def _line_of(text: str | None, table: str | None, key: str) -> int | None:
    """Best-effort line number of `key` inside `[table]` (or a dotted table) in the TOML text."""
    if not text:
        return None
    current: str | None = None
    for n, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        m = re.match(r"^\[+\s*([^\]]+?)\s*\]+", line)
        if m:
            current = m.group(1).replace('"', "")
            if (table and current == f"{table}.{key}") or (table is None and current == key):
                return n
            continue
        if re.match(rf'^"?{re.escape(key)}"?\s*=', line) and (table is None or current == table):
            return n
    return None


class _Ctx:
    def __init__(self, source: str, text: str | None) -> None:
        self.source, self.text = source, text

    def fail(self, table: str | None, key: str, cause: str) -> ConfigError:
        line = _line_of(self.text, table, key)
        where = f"{self.source}:{line}" if line else self.source
        name = f"{table}.{key}" if table else key
        return ConfigError(f"{where}: {name}: {cause}")


def _check(ctx: _Ctx, table: str, key: str, value: Any, spec: tuple[Any, Any]) -> Any:
    typ, ok = spec
    types = typ if isinstance(typ, tuple) else (typ,)
    if isinstance(value, bool) and bool not in types:
        raise ctx.fail(table, key, f"expected {'/'.join(t.__name__ for t in types)}, got a boolean")
    if not isinstance(value, types):
        raise ctx.fail(table, key, f"expected {'/'.join(t.__name__ for t in types)}, got {type(value).__name__} {value!r}")
    if ok is not None and not ok(value):
        raise ctx.fail(table, key, f"value {value!r} is out of range or malformed")
    return value


def parse_config(data: Mapping[str, Any], *, source: str = "<config>", text: str | None = None,
                 base_dir: Path | None = None) -> StudyConfig:
    """Validate a parsed TOML mapping into a StudyConfig (unknown keys are errors: typos matter)."""
    ctx = _Ctx(source, text)
    for top in data:
        if top not in _TABLES:
            raise ctx.fail(None, str(top), f"unknown table; expected one of {', '.join(sorted(_TABLES))}")
        if not isinstance(data[top], Mapping):
            raise ctx.fail(None, str(top), "must be a table")
    kw: dict[str, Any] = {}
    study = data.get("study", {})
    for key, value in study.items():
        if key not in _SCALARS:
            raise ctx.fail("study", key, f"unknown key; expected one of {', '.join(sorted(_SCALARS))}")
        kw[key] = _check(ctx, "study", key, value, _SCALARS[key])
    if "dimensions" in kw:
        kw["dimensions"] = tuple(kw["dimensions"])
    if "stimuli" in kw:
        p = Path(kw["stimuli"])
        kw["stimuli"] = p if p.is_absolute() or base_dir is None else (base_dir / p)
    for k in ("reservation_timeout_min", "join_window_hours"):
        if k in kw:
            kw[k] = float(kw[k])
    texts = dict(DEFAULT_TEXTS)
    for key, value in data.get("texts", {}).items():
        if key not in DEFAULT_TEXTS:
            raise ctx.fail("texts", key, f"unknown text; expected one of {', '.join(DEFAULT_TEXTS)}")
        texts[key] = _check(ctx, "texts", key, value, (str, lambda v: 0 < len(v) <= 20000))
    kw["texts"] = texts
    labels = {d: dict(v) for d, v in DEFAULT_OPTIONS.items()}
    for dim, table in data.get("options", {}).items():
        if dim not in DIMENSIONS:
            raise ctx.fail("options", dim, f"unknown dimension; expected one of {', '.join(DIMENSIONS)}")
        if not isinstance(table, Mapping):
            raise ctx.fail("options", dim, "must be a table with keys plus and minus")
        for k, v in table.items():
            if k not in ("plus", "minus"):
                raise ctx.fail(f"options.{dim}", k, "unknown key; expected plus or minus")
            labels[dim][k] = _check(ctx, f"options.{dim}", k, v, (str, lambda s: 0 < len(s) <= 200))
    kw["option_labels"] = labels
    expl = dict(DEFAULT_EXPLANATIONS)
    for dim, v in data.get("explanations", {}).items():
        if dim not in DIMENSIONS:
            raise ctx.fail("explanations", dim, f"unknown dimension; expected one of {', '.join(DIMENSIONS)}")
        expl[dim] = _check(ctx, "explanations", dim, v, (str, lambda s: 0 < len(s) <= 2000))
    kw["explanations"] = expl
    ex: dict[str, Any] = {}
    for key, value in data.get("exclusions", {}).items():
        if key not in _EXCLUSIONS:
            raise ctx.fail("exclusions", key, f"unknown rule; expected one of {', '.join(_EXCLUSIONS)}")
        if key == "rt_origin" and isinstance(value, str) and value not in RT_ORIGINS:
            raise ctx.fail("exclusions", key, f"unknown time origin {value!r}; expected one of "
                           f"{', '.join(RT_ORIGINS)} (from playback end = rt_ms, from trial shown = rt_shown_ms)")
        ex[key] = _check(ctx, "exclusions", key, value, _EXCLUSIONS[key])
    for k in ("min_catch_accuracy", "min_attention_accuracy", "rt_floor_ms", "max_speeder_fraction"):
        if k in ex:
            ex[k] = float(ex[k])
    kw["exclusions"] = Exclusions(**ex)
    for key, value in data.get("server", {}).items():
        if key not in _SERVER:
            raise ctx.fail("server", key, f"unknown key; expected one of {', '.join(_SERVER)}")
        kw[key] = _check(ctx, "server", key, value, _SERVER[key])
    cfg = StudyConfig(source=source, **kw)
    if cfg.trials_per_participant and cfg.trials_per_dimension:
        raise ctx.fail("study", "trials_per_dimension",
                       "set either trials_per_participant or trials_per_dimension, not both")
    if cfg.catch_trials and not cfg.no_difference:
        raise ctx.fail("study", "catch_trials",
                       "catch trials need the 'no difference' option (set no_difference = true)")
    return cfg


def load_config(path: str | Path) -> StudyConfig:
    """Read and validate a study config TOML file; relative `stimuli` is relative to the file."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as e:
        raise ConfigError(f"{p}: cannot read: {e.strerror or e}") from None
    except UnicodeDecodeError as e:
        raise ConfigError(f"{p}: not UTF-8 text ({e.reason} at byte {e.start})") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{p}: invalid TOML: {e}") from None
    return parse_config(data, source=str(p), text=text, base_dir=p.parent)


def config_from(config: Mapping[str, Any] | str | Path | StudyConfig | None) -> StudyConfig:
    """The factory's view: a StudyConfig, a mapping, a file path, or None (GESTURELAB_CONFIG or defaults)."""
    if isinstance(config, StudyConfig):
        return config
    if config is None:
        env = os.environ.get("GESTURELAB_CONFIG")
        return load_config(env) if env else StudyConfig()
    if isinstance(config, str | Path):
        return load_config(config)
    return parse_config(config)
