"""Quality checks of a built stimulus set, before any participant sees it.

Why each check: a clip that does not match its hash is not the clip the manifest describes; a pair
whose clips differ in length, rate, size or framing leaks the answer; a test pair whose intended
dimension does not move its claimed feature (profile ``claims``) in the stated direction, or that
also moves another dimension's feature, does not test what it claims. Failing pairs are reported and
marked ``"check": {"passed": false, "reasons": [...]}`` in the manifest; the study app drops them.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from common.vocabulary import DIMENSION_RANGES

from .cache import file_sha256
from .encode import EncodeError, probe
from .manifest import read_manifest


@dataclass
class CheckReport:
    clip_problems: list[str] = field(default_factory=list)
    pair_results: dict[str, dict[str, Any]] = field(default_factory=dict)
    kinds: dict[str, str] = field(default_factory=dict)  # pair id -> kind
    set_results: dict[str, dict[str, Any]] = field(default_factory=dict)  # trial set id -> result

    @property
    def failed_sets(self) -> list[str]:
        """Trial sets (other paradigms) whose clips cannot be told apart or leak a cue."""
        return [sid for sid, r in self.set_results.items() if not r["passed"]]

    @property
    def failed_pairs(self) -> list[str]:
        """Failing test, catch and practice pairs: the set does not test what it claims."""
        return [pid for pid, r in self.pair_results.items()
                if not r["passed"] and self.kinds.get(pid) != "example"]

    @property
    def dropped_examples(self) -> list[str]:
        """Failing example pairs: not shown in the instructions (an example that also moves another
        dimension's feature would teach the wrong cue), but no reason to fail the set; the study
        app shows that dimension's other example reversed instead."""
        return [pid for pid, r in self.pair_results.items()
                if not r["passed"] and self.kinds.get(pid) == "example"]

    @property
    def passed(self) -> bool:
        return not self.clip_problems and not self.failed_pairs and not self.failed_sets

    def lines(self) -> list[str]:
        out = [f"clip: {p}" for p in self.clip_problems]
        for pid in self.failed_pairs:
            out.extend(f"pair {pid}: {r}" for r in self.pair_results[pid]["reasons"])
        for sid in self.failed_sets:
            out.extend(f"trial set {sid}: {r}" for r in self.set_results[sid]["reasons"])
        return out

    def warnings(self) -> list[str]:
        return [f"example {pid} is not shown: {'; '.join(self.pair_results[pid]['reasons'])}"
                for pid in self.dropped_examples]


def relative_change(lo: float, hi: float, floor: float = 0.0) -> float:
    """(hi - lo) / max(|lo|, floor), with |hi| as the scale when that is 0 (0 -> x counts as a
    full change)."""
    scale = max(abs(lo), floor)
    scale = scale if scale > 1e-12 else abs(hi)
    return 0.0 if scale <= 1e-12 else (hi - lo) / scale


# Features bounded in [0, 1] whose low end is a common value: their changes are measured against
# at least a tenth of that range. Hand closure is 0 for an open hand; an utterance of open-hand
# gestures (the first market.xml: 0.013) moves it by 0.006-0.023 when the share of its in-use frames spent
# blending from the rest hand (0.25) into the open shape changes (fewer repetitions, gestures
# joining), which is 1-2 % of the range but 50-180 % of 0.013: a confound of the arithmetic, not
# of the hands. A fist against an open hand still changes it by 8 to 10 of these units.
SCALE_FLOORS: dict[str, float] = {
    "mean_hand_closure": 0.1, "max_hand_closure": 0.1,
    "hand_closure_right": 0.1, "hand_closure_left": 0.1,
}

# Dimensions that select what the turn performs, and the clip-level count that shows it (from the
# manifest's realised gestures): oac which tags are gestured (activation > 1 - oac), rep how many
# strokes each gesture performs (1 + the accents it expands onto). Speed peaks (n_strokes) also
# split and merge with how the gestures join and with the strokes' shape (spc, pwr), so where the
# clips record their gestures these counts replace the profile's n_strokes claim for oac and rep,
# in their own test and in the other dimensions' tests.
COUNTED: dict[str, str] = {"oac": "performed_gestures", "rep": "performed_strokes"}


def counted_features(clip: dict[str, Any]) -> dict[str, float]:
    """performed_gestures and performed_strokes of a clip that records its realised gestures
    (manifest ``gestures`` and ``strokes``); {} otherwise."""
    out: dict[str, float] = {}
    gestures = clip.get("gestures")
    if gestures is not None:
        out["performed_gestures"] = float(len(gestures))
    strokes = clip.get("strokes")
    if strokes is not None:
        out["performed_strokes"] = float(sum(strokes))
    return out


def claims_tested(claims: dict[str, Any], config: dict[str, Any]) -> dict[str, Any]:
    """The claim tested per dimension: the profile's primary claim, or the one of its ``also``
    claims that the design's ``[checks] claims`` names for the dimension (a spoken turn lasts as
    long as its speech, so tmp's duration_s cannot hold there; its p90_wrist_speed_ms can)."""
    chosen = dict(config.get("claims") or {})
    out = dict(claims)
    for dim, feature in chosen.items():
        c = claims.get(dim)
        if c is None:
            continue
        pick = next((x for x in (c, *c.also) if x.feature == feature), None)
        if pick is None:
            raise ValueError(f"[checks] claims: the profile claims no {feature} for {dim} "
                             f"(its claims: {', '.join(x.feature for x in (c, *c.also))})")
        out[dim] = pick
    return out


def check_clip(root: Path, clip: dict[str, Any], deep: bool = True) -> list[str]:
    """Problems of one clip: missing file, hash mismatch, wrong codec/pixel format/size/frames."""
    cid = clip["id"]
    path = root / clip["file"]
    if not path.is_file():
        return [f"{cid}: file {clip['file']} is missing"]
    problems = []
    if file_sha256(path) != clip["sha256"]:
        problems.append(f"{cid}: {clip['file']} does not match its sha256 (modified or corrupted)")
        return problems
    if not deep:
        return problems
    try:
        info = probe(path)
    except EncodeError as e:
        return [f"{cid}: {e}"]
    if info.codec != "h264" or info.pix_fmt != "yuv420p":
        problems.append(f"{cid}: codec/pix_fmt {info.codec}/{info.pix_fmt}, expected h264/yuv420p")
    if (info.width, info.height) != (clip["width"], clip["height"]):
        problems.append(f"{cid}: size {info.width}x{info.height} != manifest "
                        f"{clip['width']}x{clip['height']}")
    if abs(info.fps - float(clip["fps"])) > 1e-3:
        problems.append(f"{cid}: {info.fps} fps != manifest {clip['fps']}")
    if "frames" in clip and info.n_frames != clip["frames"]:
        problems.append(f"{cid}: {info.n_frames} frames != manifest {clip['frames']}")
    if not info.faststart:
        problems.append(f"{cid}: moov atom is not before mdat (no +faststart)")
    return problems


def same_presentation(a: dict[str, Any], b: dict[str, Any]) -> list[str]:
    """Differences between two clips that a viewer could use instead of the motion: length, rate,
    size, framing."""
    reasons = [f"clips differ in {k}: {a.get(k)} vs {b.get(k)}"
               for k in ("duration_s", "fps", "width", "height", "frames") if a.get(k) != b.get(k)]
    fa_, fb_ = (c.get("render", {}).get("framing") for c in (a, b))
    if fa_ != fb_:
        reasons.append(f"clips are framed differently ({fa_} vs {fb_})")
    return reasons


def check_trial_set(tset: dict[str, Any], clips: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """One trial set of a set-based paradigm: every clip presented alike, and no two clips in
    different roles identical (a ranking of two identical clips measures nothing but position),
    except the hidden reference, which is the reference condition's clip again by design."""
    reasons: list[str] = []
    shown = [(c["role"], c["condition"], clips.get(c["clip"])) for c in tset["clips"]]
    if any(c is None for _, _, c in shown):
        return {"passed": False, "reasons": ["unknown clip id"]}
    first = shown[0][2]
    for _, _, c in shown[1:]:
        assert first is not None and c is not None
        reasons.extend(same_presentation(first, c))
    seen: dict[str, str] = {}
    for role, cond, c in shown:
        assert c is not None
        if role == "reference":
            continue
        other = seen.get(c["sha256"])
        if other is not None and other != cond:
            reasons.append(f"{cond} ({role}) and {other} give identical clips: a participant "
                           "cannot tell them apart")
        seen.setdefault(c["sha256"], cond)
    return {"passed": not reasons, "reasons": reasons}


def feats(clip: dict[str, Any]) -> dict[str, float]:
    """A clip's motion features with its counted ones (``counted_features``)."""
    return {**clip.get("features", {}), **counted_features(clip)}


def check_pair(pair: dict[str, Any], a: dict[str, Any], b: dict[str, Any],
               claims: dict[str, Any], config: dict[str, Any]) -> dict[str, Any]:
    """Check one pair; returns {"passed", "reasons", "claim"?}."""
    reasons = same_presentation(a, b)
    result: dict[str, Any] = {"passed": True, "reasons": reasons}
    if pair["kind"] == "catch":
        if a["id"] != b["id"] and a["sha256"] != b["sha256"]:
            reasons.append("catch pair clips are not identical")
        result["passed"] = not reasons
        return result
    if a["sha256"] == b["sha256"]:
        reasons.append("clips A and B are identical: the change produced no different motion")
    dim = pair["dimension"]
    va, vb = a["expressivity"].get(dim), b["expressivity"].get(dim)
    if va is None or vb is None or va == vb:
        reasons.append(f"clips do not differ in {dim} ({va} vs {vb})")
    else:
        sign = 1 if vb > va else -1
        if sign != pair["direction"]:
            reasons.append(f"direction {pair['direction']} but {dim} goes {va} -> {vb}")
        for other in a["expressivity"]:
            if other != dim and a["expressivity"][other] != b["expressivity"].get(other):
                reasons.append(f"{other} also changes ({a['expressivity'][other]} -> "
                               f"{b['expressivity'].get(other)})")
        claims = claims_tested(claims, config)
        fa, fb = feats(a), feats(b)
        claim = claims.get(dim)
        if claim is not None and not (claim.sweep[0] - 1e-9 <= min(va, vb)
                                      and max(va, vb) <= claim.sweep[1] + 1e-9):
            # the profile claims the feature over its sweep only (pwr: hand closure over 0..1,
            # a lax hand being more flexed than an open one): nothing is claimed outside it
            result["claim"] = {"feature": claim.feature, "outside_sweep": list(claim.sweep)}
            claim = None
        if claim is not None and not claim.monotone and not (
                abs(min(va, vb) - claim.sweep[0]) < 1e-9 and abs(max(va, vb) - claim.sweep[1]) < 1e-9):
            # the profile states the feature is NOT monotone in the dimension (paper-2005 flt:
            # KB continuity c = flt inverts corners for c > 0, so ldlj peaks near flt = 0): it
            # claims the change between the sweep's ends only, nothing about a pair inside it
            result["claim"] = {"feature": claim.feature, "not_monotone": list(claim.sweep)}
            claim = None
        if claim is not None:
            lo_f, hi_f = (fa, fb) if va < vb else (fb, fa)
            f = COUNTED.get(dim, claim.feature)
            if f not in lo_f or f not in hi_f:
                f = claim.feature  # clips that do not record their gestures
            if f not in lo_f or f not in hi_f:
                reasons.append(f"feature {f} (claimed for {dim}) is missing from the clips")
            else:
                rel = claim.sign * relative_change(lo_f[f], hi_f[f], SCALE_FLOORS.get(f, 0.0))
                lo, hi = DIMENSION_RANGES[dim]
                margin = (config.get("margins") or {}).get(dim, config.get("margin"))
                required = (float(margin) if margin is not None
                            else claim.min_relative_change * abs(vb - va) / (hi - lo))
                result["claim"] = {"feature": f, "sign": claim.sign,
                                   "relative_change": round(rel, 6),
                                   "required": round(required, 6)}
                if rel < required or rel <= 0:
                    reasons.append(
                        f"{dim} should move {f} {'up' if claim.sign > 0 else 'down'} by >= "
                        f"{required:.3g} (relative) from low to high {dim}, moved {rel:+.3g}")
        if dim not in config.get("exempt_others", []):
            tol_default = float(config.get("tolerance", 0.25))
            tols = config.get("tolerances", {}) or {}
            own = {claims[dim].feature, COUNTED.get(dim)} if dim in claims else set()
            allowed = set((config.get("allow") or {}).get(dim, []))
            for odim, oc in claims.items():
                f = COUNTED.get(odim, oc.feature)
                if f not in fa or f not in fb:
                    f = oc.feature
                if odim == dim or f in own or f in allowed or f not in fa or f not in fb:
                    continue
                change = abs(relative_change(fa[f], fb[f], SCALE_FLOORS.get(f, 0.0)))
                tol = float(tols.get(f, tol_default))
                if change > tol:
                    reasons.append(f"{f} (the {odim} feature) changes by {change:.3g} > tolerance "
                                   f"{tol:.3g}")
    result["passed"] = not reasons
    return result


def check_stimuli(out_dir: str | Path, manifest: dict[str, Any] | None = None,
                  deep: bool = True) -> CheckReport:
    """Run every check on DIR (its manifest.json unless ``manifest`` is given)."""
    root = Path(out_dir)
    m = manifest if manifest is not None else read_manifest(root)
    report = CheckReport()
    clips = {c["id"]: c for c in m["clips"]}
    # each clip's probe is an ffprobe process (~0.1 s, mostly waiting): a few at a time, the
    # problems kept in the manifest's clip order
    with ThreadPoolExecutor(max(1, min(4, len(m["clips"])))) as pool:
        for problems in pool.map(lambda c: check_clip(root, c, deep=deep), m["clips"]):
            report.clip_problems.extend(problems)
    claims: dict[str, Any] = {}
    if m.get("profile"):
        from synthesis.profiles import load_profile

        claims = dict(load_profile(m["profile"]).claims)
    config = m.get("checks_config") or {}
    for p in m["pairs"]:
        report.kinds[p["id"]] = p.get("kind", "")
        a, b = clips.get(p["clip_a"]), clips.get(p["clip_b"])
        if a is None or b is None:
            report.pair_results[p["id"]] = {"passed": False, "reasons": ["unknown clip id"]}
            continue
        report.pair_results[p["id"]] = check_pair(p, a, b, claims, config)
    for t in m.get("trial_sets", []):
        report.set_results[t["id"]] = check_trial_set(t, clips)
    return report


def mark_manifest(out_dir: str | Path, report: CheckReport) -> None:
    """Write the check results into DIR/manifest.json (atomically)."""
    from .manifest import write_manifest

    m = read_manifest(out_dir)
    for p in m["pairs"]:
        p["check"] = report.pair_results.get(p["id"], {"passed": False, "reasons": ["not checked"]})
    for t in m.get("trial_sets", []):
        t["check"] = report.set_results.get(t["id"], {"passed": False, "reasons": ["not checked"]})
    m["check"] = {"passed": report.passed, "clip_problems": report.clip_problems,
                  "failed_pairs": report.failed_pairs, "dropped_examples": report.dropped_examples,
                  "failed_sets": report.failed_sets}
    write_manifest(out_dir, m)
