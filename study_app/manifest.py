"""The stimulus set as the app sees it: manifest.json only (the app never imports stimuli/synthesis).

Clips are looked up by id in the manifest; the file path is fixed here, at load time, and checked to
stay inside the stimulus directory, so no path from a request ever reaches the file system.
Participants see clips under an opaque key (a prefix of the clip's sha256), never the clip id,
because ids of generated clips often spell out the condition ("beat_spc+1") and would leak answers.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

from common.vocabulary import PARADIGMS, SET_ROLES, paradigm_settings

from .config import DIMENSIONS


class ManifestError(ValueError):
    """A manifest.json that cannot be used; the message names the file and the entry."""


@dataclass(frozen=True)
class Clip:
    id: str
    path: Path
    sha256: str
    duration_s: float
    width: int
    height: int
    base: str
    expressivity: dict[str, float]
    poster: Path | None = None
    has_audio: bool = False  # the clip carries a sound track (manifest `has_audio`)
    # the build's kinematic features (manifest `features`, numbers only): the simulated
    # participants answer the set-based paradigms from them (bots.py)
    features: dict[str, float] = field(default_factory=dict)

    @property
    def key(self) -> str:
        return self.sha256[:32]


@dataclass(frozen=True)
class Pair:
    id: str
    base: str
    kind: str
    dimension: str | None
    direction: int | None
    magnitude: float | None
    clip_a: str
    clip_b: str


PAIR_KINDS = ("test", "catch", "practice", "example")


@dataclass(frozen=True)
class SetClip:
    """One clip of a trial set and the role it plays (stimuli/paradigms.py names the roles)."""

    clip: str
    role: str
    condition: str


@dataclass(frozen=True)
class TrialSet:
    """The clips one trial of a set-based paradigm shows (intent ranking, preference, rating)."""

    id: str
    base: str
    kind: str           # test | practice
    paradigm: str
    clips: tuple[SetClip, ...]
    label: str | None = None   # intent_ranking: the preset whose description is shown


@dataclass(frozen=True)
class Manifest:
    root: Path
    clips: dict[str, Clip]
    pairs: dict[str, Pair]
    # (kept pair id, dropped pair id): pairs that showed the same two clips for the same dimension
    # (e.g. oac "up" = "down" reversed); the assignment shows the kept one in both orders.
    reconciled: tuple[tuple[str, str], ...] = ()
    paradigm: str = "dimension_choice"
    trial_sets: dict[str, TrialSet] = field(default_factory=dict)
    paradigm_settings: dict[str, Any] = field(default_factory=dict)
    labels: dict[str, str] = field(default_factory=dict)  # intent_ranking: label -> description
    # clips by cache key, filled in by load_manifest
    _keys: dict[str, Clip] = field(default_factory=dict, init=False, repr=False, compare=False)

    def by_key(self, key: str) -> Clip | None:
        return self._keys.get(key)

    def pairs_of(self, kind: str) -> list[Pair]:
        return sorted((p for p in self.pairs.values() if p.kind == kind), key=lambda p: p.id)

    # Both below are asked on every join and study description, and the manifest never changes
    # while the app runs: computed once.
    @cached_property
    def has_sound(self) -> bool:
        """Whether the study has sound: a clip of a test pair or test trial set carries audio."""
        return (any(self.clips[c].has_audio for p in self.pairs_of("test") for c in (p.clip_a, p.clip_b))
                or any(self.clips[c.clip].has_audio for t in self.trial_sets.values() if t.kind == "test"
                       for c in t.clips))

    @cached_property
    def _held_out(self) -> tuple[Pair, ...]:
        examples = self.pairs_of("example")
        if examples:
            return tuple(examples)
        test_clips = {c for p in self.pairs_of("test") for c in (p.clip_a, p.clip_b)}
        return tuple(p for p in self.pairs_of("practice") if not {p.clip_a, p.clip_b} & test_clips)

    def held_out_examples(self) -> list[Pair]:
        """Pairs the instructions may show with their answers: the design's example pairs, else
        practice pairs none of whose clips is shown in a test pair; never test material."""
        return list(self._held_out)


def load_manifest(stimuli_dir: str | Path) -> Manifest:
    """Read DIR/manifest.json; pairs whose check failed are dropped (never served)."""
    root = Path(stimuli_dir).resolve()
    mpath = root / "manifest.json"
    try:
        data = json.loads(mpath.read_text(encoding="utf-8"))
    except OSError as e:
        raise ManifestError(f"{mpath}: cannot read: {e.strerror or e}") from None
    except json.JSONDecodeError as e:
        raise ManifestError(f"{mpath}:{e.lineno}: invalid JSON: {e.msg}") from None
    if not isinstance(data, dict) or not isinstance(data.get("clips"), list) or not isinstance(data.get("pairs"), list):
        raise ManifestError(f"{mpath}: expected an object with lists 'clips' and 'pairs'")
    paradigm = data.get("paradigm", "dimension_choice")
    if paradigm not in PARADIGMS:
        raise ManifestError(f"{mpath}: paradigm {paradigm!r} is not one of {', '.join(PARADIGMS)}")
    clips: dict[str, Clip] = {}
    for i, c in enumerate(data["clips"]):
        where = f"{mpath}: clips[{i}]"
        try:
            cid = str(c["id"])
            rel = Path(str(c["file"]))
            sha = str(c["sha256"]).lower()
            poster_rel = Path(str(c["poster"])) if c.get("poster") else None
            clip = Clip(cid, (root / rel).resolve(), sha, float(c["duration_s"]), int(c["width"]),
                        int(c["height"]), str(c.get("base", "")),
                        {k: float(v) for k, v in (c.get("expressivity") or {}).items()},
                        None if poster_rel is None else (root / poster_rel).resolve(),
                        c.get("has_audio") is True, _numbers(c.get("features")))
        except (KeyError, TypeError, ValueError) as e:
            raise ManifestError(f"{where}: missing or malformed field ({e})") from None
        if rel.is_absolute() or not clip.path.is_relative_to(root):
            raise ManifestError(f"{where}: file {str(rel)!r} lies outside the stimulus directory")
        if clip.poster is not None and poster_rel is not None and (poster_rel.is_absolute() or not clip.poster.is_relative_to(root)):
            raise ManifestError(f"{where}: poster {str(poster_rel)!r} lies outside the stimulus directory")
        if len(sha) < 32 or any(ch not in "0123456789abcdef" for ch in sha):
            raise ManifestError(f"{where}: sha256 {sha!r} is not a hex digest")
        if cid in clips:
            raise ManifestError(f"{where}: duplicate clip id {cid!r}")
        clips[cid] = clip
    pairs: dict[str, Pair] = {}
    for i, p in enumerate(data["pairs"]):
        where = f"{mpath}: pairs[{i}]"
        try:
            check = p.get("check")
            if isinstance(check, dict) and check.get("passed") is False:
                continue
            kind = str(p["kind"])
            dim = p.get("dimension")
            direction = p.get("direction")
            mag = p.get("magnitude")
            pair = Pair(str(p["id"]), str(p.get("base", "")), kind, None if dim in (None, "") else str(dim),
                        None if direction in (None, 0) else int(direction),
                        None if mag is None else float(mag), str(p["clip_a"]), str(p["clip_b"]))
        except (KeyError, TypeError, ValueError, AttributeError) as e:
            raise ManifestError(f"{where}: missing or malformed field ({e})") from None
        if kind not in PAIR_KINDS:
            raise ManifestError(f"{where}: kind {kind!r} is not one of {', '.join(PAIR_KINDS)}")
        if kind != "catch" and (pair.dimension not in DIMENSIONS or pair.direction not in (1, -1)):
            raise ManifestError(f"{where}: a {kind} pair needs a dimension code and direction +1/-1")
        for role in (pair.clip_a, pair.clip_b):
            if role not in clips:
                raise ManifestError(f"{where}: clip {role!r} is not in the manifest's clips")
        if pair.id in pairs:
            raise ManifestError(f"{where}: duplicate pair id {pair.id!r}")
        pairs[pair.id] = pair
    pairs, reconciled = reconcile(pairs)
    sets = _trial_sets(data.get("trial_sets", []), clips, paradigm, mpath)
    labels = {str(lab.get("name")): str(lab.get("description", ""))
              for lab in data.get("labels", []) if isinstance(lab, dict)}
    settings = paradigm_settings(paradigm, data.get("paradigm_settings"))  # defaults filled in
    m = Manifest(root, clips, pairs, reconciled, paradigm, sets, settings, labels)
    object.__setattr__(m, "_keys", {c.key: c for c in clips.values()})
    return m


def _numbers(raw: Any) -> dict[str, float]:
    """The numeric entries of a clip's `features` (others, e.g. lists, are not used here)."""
    if not isinstance(raw, dict):
        return {}
    return {str(k): float(v) for k, v in raw.items()
            if isinstance(v, int | float) and not isinstance(v, bool)}


def _trial_sets(raw: Any, clips: dict[str, Clip], paradigm: str,
                mpath: Path) -> dict[str, TrialSet]:
    """The manifest's trial sets, checked; a set whose build check failed is dropped (never served)."""
    if not isinstance(raw, list):
        raise ManifestError(f"{mpath}: trial_sets must be a list")
    out: dict[str, TrialSet] = {}
    for i, t in enumerate(raw):
        where = f"{mpath}: trial_sets[{i}]"
        try:
            check = t.get("check")
            if isinstance(check, dict) and check.get("passed") is False:
                continue
            tset = TrialSet(str(t["id"]), str(t.get("base", "")), str(t["kind"]), str(t["paradigm"]),
                            tuple(SetClip(str(c["clip"]), str(c["role"]), str(c["condition"]))
                                  for c in t["clips"]),
                            None if t.get("label") is None else str(t["label"]))
        except (KeyError, TypeError, ValueError, AttributeError) as e:
            raise ManifestError(f"{where}: missing or malformed field ({e})") from None
        if tset.paradigm != paradigm:
            raise ManifestError(f"{where}: paradigm {tset.paradigm!r} in a {paradigm!r} stimulus set")
        if tset.kind not in ("test", "practice"):
            raise ManifestError(f"{where}: kind {tset.kind!r} is not test or practice")
        if len(tset.clips) < 2:
            raise ManifestError(f"{where}: a trial set shows at least two clips")
        for c in tset.clips:
            if c.clip not in clips:
                raise ManifestError(f"{where}: clip {c.clip!r} is not in the manifest's clips")
            if c.role not in SET_ROLES:
                raise ManifestError(f"{where}: role {c.role!r} is not one of {', '.join(SET_ROLES)}")
        if tset.id in out:
            raise ManifestError(f"{where}: duplicate trial set id {tset.id!r}")
        out[tset.id] = tset
    return out


def reconcile(pairs: dict[str, Pair]) -> tuple[dict[str, Pair], tuple[tuple[str, str], ...]]:
    """One pair per (kind, dimension, unordered clips): the rest would repeat a trial exactly.

    Designs built before gesturelab 0.2 list, for oac and rep of a lone gesture, an "up" pair that
    is the "down" pair reversed; the assignment chooses the order shown itself
    (docs/study-app.md, "Assignment"), so the second copy would be a duplicate trial. The pair kept
    is the one with direction +1, else the first by id.
    """
    kept: dict[tuple[str, str | None, frozenset[str]], Pair] = {}
    dropped: list[tuple[str, str]] = []
    for pid in sorted(pairs, key=lambda i: (pairs[i].direction != 1, i)):
        p = pairs[pid]
        if p.kind == "catch":
            kept[(p.kind, None, frozenset((p.id,)))] = p
            continue
        key = (p.kind, p.dimension, frozenset((p.clip_a, p.clip_b)))
        if key in kept:
            dropped.append((kept[key].id, p.id))
        else:
            kept[key] = p
    ids = {p.id for p in kept.values()}
    return {k: v for k, v in pairs.items() if k in ids}, tuple(sorted(dropped))


def as_json_dict(m: Manifest) -> dict[str, Any]:
    """A small summary for the dashboard."""
    kinds: dict[str, int] = {}
    for p in m.pairs.values():
        kinds[p.kind] = kinds.get(p.kind, 0) + 1
    return {"root": str(m.root), "clips": len(m.clips), "pairs": kinds,
            "reconciled": [list(r) for r in m.reconciled]}
