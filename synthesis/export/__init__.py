"""Exporters of an :class:`~synthesis.animation.Animation`: BVH, glTF 2.0 binary, MPEG-4 BAP, JSON.

Every writer builds the whole file in memory first and then replaces the target in one
``os.replace``, so a failed export never leaves a partial file. Formats: docs/exports.md.
"""

from __future__ import annotations

from pathlib import Path

from ..animation import Animation
from .bap import read_bap, write_bap
from .bvh import read_bvh, write_bvh
from .gltf import write_gltf
from .jsonio import read_json, write_json

FORMATS: dict[str, str] = {"bvh": ".bvh", "gltf": ".glb", "bap": ".bap", "json": ".json"}
_WRITERS = {"bvh": write_bvh, "gltf": write_gltf, "bap": write_bap, "json": write_json}


def write_animation(anim: Animation, path: str | Path, fmt: str | None = None) -> Path:
    """Write ``anim`` in ``fmt`` (bvh | gltf | bap | json), or the format named by the suffix."""
    p = Path(path)
    if fmt is None:
        by_suffix = {v: k for k, v in FORMATS.items()} | {".gltf": "gltf"}
        fmt = by_suffix.get(p.suffix.lower())
        if fmt is None:
            raise ValueError(f"{p}: cannot tell the format from the suffix; use one of "
                             f"{', '.join(FORMATS.values())} or give fmt")
    if fmt not in _WRITERS:
        raise ValueError(f"unknown export format {fmt!r}; known: {', '.join(FORMATS)}")
    return _WRITERS[fmt](anim, p)


def read_animation(path: str | Path) -> Animation:
    """Read a gesturelab JSON (.json) or BVH (.bvh) animation, chosen by the suffix."""
    p = Path(path)
    if not p.is_file():
        raise ValueError(f"{p}: no such file")
    suffix = p.suffix.lower()
    if suffix == ".json":
        return read_json(p)
    if suffix == ".bvh":
        return read_bvh(p)
    raise ValueError(f"{p}: can read .json and .bvh animations, not {suffix or 'no suffix'!r}")


__all__ = [
    "FORMATS", "read_animation", "read_bap", "read_bvh", "read_json", "write_animation",
    "write_bap", "write_bvh", "write_gltf", "write_json",
]
