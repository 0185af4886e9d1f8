"""gesturelab's own animation file: JSON, lossless, documented in docs/exports.md.

Schema (``format = "gesturelab-animation"``, ``version = 1``)::

    {"format": "gesturelab-animation", "version": 1,
     "fps": 25.0, "n_frames": N,
     "joints": [{"name": "pelvis", "parent": null, "offset": [x, y, z],
                 "flex_axis": null | [x, y, z], "fist_flexion": 0.0}, ...],
     "root_positions": [[x, y, z], ...],                    # N rows, metres, world frame
     "rotations": [[[qx, qy, qz, qw], ...J...], ...N...],   # local rotations, unit quaternions
     "gestures": [RealisedGesture.as_dict(), ...],
     "meta": {...}}

Floats are written with Python's shortest round-trip repr, so reading gives back the same
quaternions bit for bit; forward kinematics then agrees with the original to ~1e-15 m.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ..animation import Animation, RealisedGesture
from ..rotations import matrix_from_quat, quat_from_matrix
from ..skeleton import Joint, Skeleton, default_skeleton
from .atomic import write_atomic

FORMAT = "gesturelab-animation"
VERSION = 1
_GESTURE_KEYS = ("lexeme", "category", "side", "strokes", "phase_times")


def _jsonable(obj: Any) -> Any:
    """Meta values as JSON: mappings, sequences, numbers and strings; anything else as str."""
    if isinstance(obj, Mapping):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if obj is None or isinstance(obj, bool | int | str):
        return obj
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    return str(obj)


def animation_to_dict(anim: Animation) -> dict[str, Any]:
    """The JSON document of ``anim`` as plain Python objects."""
    skel = anim.skeleton
    joints = [
        {
            "name": j.name,
            "parent": j.parent,
            "offset": list(j.offset),
            "flex_axis": None if j.flex_axis is None else list(j.flex_axis),
            "fist_flexion": j.fist_flexion,
        }
        for j in skel.joints
    ]
    quats = quat_from_matrix(anim.rotations) if anim.n_frames else np.zeros((0, len(skel), 4))
    return {
        "format": FORMAT,
        "version": VERSION,
        "fps": float(anim.fps),
        "n_frames": anim.n_frames,
        "joints": joints,
        "root_positions": anim.root_positions.tolist(),
        "rotations": quats.tolist(),
        "gestures": [_jsonable(g.as_dict()) for g in anim.gestures],
        "meta": _jsonable(dict(anim.meta)),
    }


def write_json(anim: Animation, path: str | Path) -> Path:
    """Write ``anim`` as gesturelab JSON (schema above) atomically; returns the path."""
    text = json.dumps(animation_to_dict(anim), separators=(",", ":"), allow_nan=False)
    return write_atomic(path, text + "\n")


def _need(doc: dict, key: str, kind: type | tuple[type, ...], where: str) -> Any:
    if key not in doc:
        raise ValueError(f"{where}: missing key {key!r}")
    val = doc[key]
    if not isinstance(val, kind) or isinstance(val, bool) and kind is not bool:
        raise ValueError(f"{where}: {key!r} has the wrong type ({type(val).__name__})")
    return val


def _vec3(v: Any, where: str) -> tuple[float, float, float]:
    if not (isinstance(v, list) and len(v) == 3 and all(_is_num(x) for x in v)):
        raise ValueError(f"{where}: expected a list of 3 numbers, got {v!r}")
    return (float(v[0]), float(v[1]), float(v[2]))


def _is_num(x: Any) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)


def animation_from_dict(doc: Any, where: str = "<json>") -> Animation:
    """Validate a JSON document and build the :class:`Animation`; errors name ``where``."""
    if not isinstance(doc, dict):
        raise ValueError(f"{where}: top level must be an object, got {type(doc).__name__}")
    fmt = doc.get("format")
    if fmt != FORMAT:
        raise ValueError(f"{where}: not a gesturelab animation (format {fmt!r}, expected {FORMAT!r})")
    version = doc.get("version")
    if version != VERSION:
        raise ValueError(f"{where}: unsupported version {version!r}; this reader knows {VERSION}")
    fps = _need(doc, "fps", (int, float), where)
    if not (_is_num(fps) and fps > 0):
        raise ValueError(f"{where}: fps must be a positive number, got {fps!r}")
    n = _need(doc, "n_frames", int, where)
    if n < 0:
        raise ValueError(f"{where}: n_frames must be >= 0, got {n}")
    raw_joints = _need(doc, "joints", list, where)
    joints: list[Joint] = []
    seen: set[str] = set()
    for k, jd in enumerate(raw_joints):
        jw = f"{where}: joints[{k}]"
        if not isinstance(jd, dict):
            raise ValueError(f"{jw}: must be an object")
        name = _need(jd, "name", str, jw)
        parent = jd.get("parent")
        if parent is not None and parent not in seen:
            raise ValueError(f"{jw}: parent {parent!r} of {name!r} is not an earlier joint")
        if name in seen:
            raise ValueError(f"{jw}: duplicate joint name {name!r}")
        seen.add(name)
        axis = jd.get("flex_axis")
        fist = jd.get("fist_flexion", 0.0)
        if not _is_num(fist):
            raise ValueError(f"{jw}: fist_flexion must be a number, got {fist!r}")
        joints.append(Joint(name, parent, _vec3(jd.get("offset"), f"{jw}.offset"),
                            None if axis is None else _vec3(axis, f"{jw}.flex_axis"), float(fist)))
    if sum(j.parent is None for j in joints) != 1:
        raise ValueError(f"{where}: joints must contain exactly one root (parent null)")
    skel = Skeleton(tuple(joints))
    if skel == default_skeleton():
        skel = default_skeleton()
    try:
        root = np.asarray(_need(doc, "root_positions", list, where), dtype=float)
        quats = np.asarray(_need(doc, "rotations", list, where), dtype=float)
    except (TypeError, ValueError) as exc:
        if str(exc).startswith(where):
            raise
        raise ValueError(f"{where}: root_positions/rotations are not numeric arrays ({exc})") from None
    if root.shape != (n, 3) and not (n == 0 and root.size == 0):
        raise ValueError(f"{where}: root_positions has shape {root.shape}, expected ({n}, 3)")
    if quats.shape != (n, len(joints), 4) and not (n == 0 and quats.size == 0):
        raise ValueError(
            f"{where}: rotations has shape {quats.shape}, expected ({n}, {len(joints)}, 4)"
        )
    if not (np.isfinite(root).all() and np.isfinite(quats).all()):
        raise ValueError(f"{where}: root_positions/rotations contain non-finite values")
    if n:
        norms = np.linalg.norm(quats, axis=-1)
        if np.abs(norms - 1.0).max() > 1e-6:
            f, j = np.unravel_index(np.argmax(np.abs(norms - 1.0)), norms.shape)
            raise ValueError(f"{where}: rotations[{f}][{j}] is not a unit quaternion")
        rot = matrix_from_quat(quats)
    else:
        rot = np.zeros((0, len(joints), 3, 3))
        root = np.zeros((0, 3))
    gestures = []
    for k, gd in enumerate(doc.get("gestures", [])):
        gw = f"{where}: gestures[{k}]"
        if not isinstance(gd, dict) or any(key not in gd for key in _GESTURE_KEYS):
            raise ValueError(f"{gw}: needs keys {', '.join(_GESTURE_KEYS)}")
        try:
            gestures.append(RealisedGesture(
                lexeme=str(gd["lexeme"]), category=str(gd["category"]), side=str(gd["side"]),
                strokes=int(gd["strokes"]),
                phase_times={str(a): float(b) for a, b in dict(gd["phase_times"]).items()},
                stroke_ends=tuple(float(x) for x in gd.get("stroke_ends", [])),
                tag_id=None if gd.get("tag_id") is None else str(gd["tag_id"]),
                expressivity={str(a): float(b) for a, b in dict(gd.get("expressivity", {})).items()},
            ))
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{gw}: {exc}") from None
    meta = doc.get("meta", {})
    if not isinstance(meta, dict):
        raise ValueError(f"{where}: meta must be an object")
    return Animation(rotations=rot, root_positions=root, fps=float(fps), skeleton=skel,
                     gestures=tuple(gestures), meta=meta)


def read_json(path: str | Path) -> Animation:
    """Read a gesturelab JSON animation; ``ValueError`` names the file and the problem."""
    p = Path(path)
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except UnicodeDecodeError as exc:
        raise ValueError(f"{p}: not UTF-8 text ({exc})") from None
    except json.JSONDecodeError as exc:
        raise ValueError(f"{p}:{exc.lineno}:{exc.colno}: malformed JSON: {exc.msg}") from None
    return animation_from_dict(doc, str(p))
