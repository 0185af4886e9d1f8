"""Golden capture of every shipped example's GesturePlan and Animation, for behaviour-preserving
refactors of the planner (issue 14).

The cases: every gesture of the shipped lexicon x every dimension at -1, 0, +1 (oac at 0, 0.5, 1)
x every agent under ``examples/agents`` (each with its own profile), and every utterance under
``examples/utterances`` x every agent x (the agent's own expressivity, and every dimension at the
same three values). A case whose planning raises records the error's type and message instead.

Two kinds of digest:

* ``digest_*`` (committed in ``golden_digests.json``, checked by ``test_golden.py``): sha256 of a
  canonical form with floats rounded to 9 decimals, so the digest does not depend on the last bit
  of a platform's libm or BLAS.
* ``capture`` with ``--npz`` additionally stores the exact plan text (floats as ``repr``) and the
  animation arrays, and ``compare`` checks a later run against them exactly and reports the largest
  deviation of any number where they differ.

Run from the repository root::

    PYTHONPATH=. python tests/synthesis/golden_plans.py capture --npz /tmp/golden_before.npz
    PYTHONPATH=. python tests/synthesis/golden_plans.py compare --npz /tmp/golden_before.npz
    PYTHONPATH=. python tests/synthesis/golden_plans.py write   # rewrite golden_digests.json
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from synthesis import api
from synthesis.agents import resolve_agent
from synthesis.animation import Animation
from synthesis.plan import GesturePlan
from synthesis.vocab import DIMENSIONS

ROOT = Path(__file__).resolve().parents[2]
AGENTS = sorted((ROOT / "examples" / "agents").glob("*.toml"))
UTTERANCES = sorted((ROOT / "examples" / "utterances").glob("*.xml"))
DIGESTS = Path(__file__).with_name("golden_digests.json")
LEVELS = (-1.0, 0.0, 1.0)
OAC_LEVELS = (0.0, 0.5, 1.0)

Planner = Callable[[], GesturePlan]


def _variants() -> list[tuple[str, dict[str, float] | None]]:
    """The agent's own expressivity, then each dimension at its three levels."""
    out: list[tuple[str, dict[str, float] | None]] = []
    for dim in DIMENSIONS:
        for v in OAC_LEVELS if dim == "oac" else LEVELS:
            out.append((f"{dim}={v:g}", {dim: v}))
    return out


def cases() -> Iterator[tuple[str, Planner]]:
    """(case id, function planning the case), in a fixed order."""
    lex = api.default_lexicon()
    agents = [(a.stem, resolve_agent(a)) for a in AGENTS]
    for name in lex.names():
        for agent_name, agent in agents:
            for label, e in _variants():
                yield (f"gesture:{name}:{agent_name}:{label}",
                       lambda name=name, e=e, agent=agent: api.plan_gesture(name, e, agent=agent))
    for utt in UTTERANCES:
        for agent_name, agent in agents:
            for label, e in [("agent", None), *_variants()]:
                yield (f"utterance:{utt.name}:{agent_name}:{label}",
                       lambda utt=utt, e=e, agent=agent: api.plan_utterance(utt, agent, e))


def _profile_of(plan: GesturePlan) -> str:
    return str(plan.meta["profile"])


def _num(x: Any, digits: int | None) -> Any:
    if isinstance(x, float):
        return repr(x) if digits is None else repr(round(x, digits) + 0.0)
    if isinstance(x, list | tuple):
        return [_num(v, digits) for v in x]
    if isinstance(x, dict):
        return {str(k): _num(v, digits) for k, v in sorted(x.items())}
    return x


def _portable(meta: dict[str, Any]) -> dict[str, Any]:
    """The plan's meta without where the checkout lives: a source file relative to the repository."""
    src = meta.get("source")
    if isinstance(src, str) and Path(src).resolve().is_relative_to(ROOT):
        meta["source"] = Path(src).resolve().relative_to(ROOT).as_posix()
    return meta


def plan_canonical(plan: GesturePlan, digits: int | None = None) -> str:
    """Everything in a plan as JSON text; floats as repr (exact) or rounded to ``digits``."""
    body = {
        "duration": plan.duration,
        "tracks": {arm: [[k.time, list(k.wrist), k.swivel, k.palm, k.hand_shape, k.hand_blend,
                          k.tension, k.continuity, k.bias, k.phase, k.gesture_index]
                         for k in plan.track(arm)] for arm in ("right", "left")},
        "gestures": [g.as_dict() for g in plan.gestures],
        "meta": _portable(dict(plan.meta)),
    }
    return json.dumps(_num(body, digits), sort_keys=True)


def plan_numbers(plan: GesturePlan) -> np.ndarray:
    """The numbers of both tracks as one array (for reporting a deviation)."""
    rows = [[k.time, *k.wrist, k.swivel, k.hand_blend, k.tension, k.continuity, k.bias]
            for arm in ("right", "left") for k in plan.track(arm)]
    return np.asarray(rows + [[plan.duration] * 9], dtype=float)


def _sha(text: bytes) -> str:
    return hashlib.sha256(text).hexdigest()[:16]


def digest_plan(plan: GesturePlan) -> str:
    return _sha(plan_canonical(plan, 9).encode())


def digest_animation(anim: Animation) -> str:
    h = hashlib.sha256()
    for a in (anim.rotations, anim.root_positions):
        h.update(np.ascontiguousarray(np.round(a, 9) + 0.0).tobytes())
    return h.hexdigest()[:16]


def run_case(plan_fn: Planner) -> tuple[GesturePlan | None, Animation | None, str | None]:
    """Plan and animate one case; a planning error is returned as text."""
    try:
        plan = plan_fn()
    except Exception as exc:  # noqa: BLE001 - the error itself is the behaviour captured
        return None, None, f"{type(exc).__name__}: {exc}"
    return plan, api.animate_plan(plan, _profile_of(plan)), None


def capture(npz: Path | None, animate_every: int = 1,
            only: Callable[[str], bool] | None = None) -> dict[str, dict[str, str]]:
    """Digests of every case (and, with ``npz``, the exact plans and arrays saved there)."""
    digests: dict[str, dict[str, str]] = {}
    arrays: dict[str, np.ndarray] = {}
    texts: dict[str, str] = {}
    for n, (cid, fn) in enumerate(cases()):
        if only is not None and not only(cid):
            continue
        if npz is None and n % animate_every:
            try:
                digests[cid] = {"plan": digest_plan(fn())}
            except Exception as exc:  # noqa: BLE001
                digests[cid] = {"error": f"{type(exc).__name__}: {exc}"}
            continue
        plan, anim, err = run_case(fn)
        if err is not None:
            digests[cid] = {"error": err}
            texts[cid] = err
            continue
        assert plan is not None and anim is not None
        digests[cid] = {"plan": digest_plan(plan), "animation": digest_animation(anim)}
        if npz is not None:
            texts[cid] = plan_canonical(plan)
            arrays[f"{cid}|plan"] = plan_numbers(plan)
            arrays[f"{cid}|rot"] = anim.rotations
            arrays[f"{cid}|root"] = anim.root_positions
    if npz is not None:
        np.savez_compressed(npz, **arrays,
                            **{"__texts__": np.array(json.dumps(texts))})
    return digests


def compare(npz: Path) -> int:
    """Re-run every case and compare with a capture: exact, else the largest deviation."""
    saved = np.load(npz)
    texts = json.loads(str(saved["__texts__"]))
    compared = identical = 0
    max_dev = 0.0
    problems: list[str] = []
    for cid, fn in cases():
        plan, anim, err = run_case(fn)
        compared += 1
        if err is not None or plan is None or anim is None:
            if texts.get(cid) == err:
                identical += 1
            else:
                problems.append(f"{cid}: error {err!r}, was {texts.get(cid)!r}"[:300])
            continue
        if cid not in texts:
            problems.append(f"{cid}: new case")
            continue
        same_plan = texts[cid] == plan_canonical(plan)
        rot, root = saved[f"{cid}|rot"], saved[f"{cid}|root"]
        same_anim = (rot.shape == anim.rotations.shape and np.array_equal(rot, anim.rotations)
                     and np.array_equal(root, anim.root_positions))
        if same_plan and same_anim:
            identical += 1
            continue
        old = saved[f"{cid}|plan"]
        new = plan_numbers(plan)
        if old.shape != new.shape or rot.shape != anim.rotations.shape:
            problems.append(f"{cid}: shape changed")
            continue
        dev = max(float(np.max(np.abs(old - new))),
                  float(np.max(np.abs(rot - anim.rotations))),
                  float(np.max(np.abs(root - anim.root_positions))))
        max_dev = max(max_dev, dev)
        old_s = json.loads(texts[cid])
        new_s = json.loads(plan_canonical(plan))
        labels_same = all(
            [k[3], k[4], k[9], k[10]] == [n[3], n[4], n[9], n[10]]
            for arm in ("right", "left")
            for k, n in zip(old_s["tracks"][arm], new_s["tracks"][arm], strict=True))
        problems.append(f"{cid}: max deviation {dev:.3g}"
                        + ("" if labels_same else " and key labels differ"))
    print(f"compared {compared} cases (plan + animation each; errors by message): "
          f"{identical} identical, {len(problems)} different, max deviation {max_dev:.3g}")
    for p in problems[:40]:
        print("  ", p)
    return 0 if not problems else 1


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    ap.add_argument("command", choices=("capture", "compare", "write"))
    ap.add_argument("--npz", type=Path, default=None)
    args = ap.parse_args(argv)
    if args.command == "compare":
        if args.npz is None:
            ap.error("compare needs --npz")
        return compare(args.npz)
    digests = capture(args.npz)
    if args.command == "write":
        DIGESTS.write_text(json.dumps(digests, indent=0, sort_keys=True) + "\n")
        print(f"wrote {len(digests)} digests to {DIGESTS}")
    else:
        print(f"captured {len(digests)} cases"
              + (f" into {args.npz}" if args.npz else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
