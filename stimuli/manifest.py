"""Reading and writing ``manifest.json`` (docs/contracts.md, "Stimulus set"), always atomically.

The manifest is the only thing the study app reads, so a half-written one must never exist: it is
written to a temporary file in the same folder, flushed, fsynced and renamed over the old one.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

MANIFEST = "manifest.json"


class ManifestError(ValueError):
    """A manifest that is missing, not JSON, or lacks the contract's fields."""


def write_json_atomic(path: str | Path, data: Any) -> Path:
    """Write JSON to ``path`` via a temp file + rename, so readers see the old or the new file."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with open(tmp, "w", encoding="utf-8") as f:
        json.dump(data, f, indent=1, sort_keys=False, allow_nan=False)
        f.write("\n")
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
    return path


def write_manifest(out_dir: str | Path, manifest: dict[str, Any]) -> Path:
    return write_json_atomic(Path(out_dir) / MANIFEST, manifest)


def read_manifest(out_dir: str | Path) -> dict[str, Any]:
    """Load DIR/manifest.json and check the fields every consumer relies on."""
    path = Path(out_dir) / MANIFEST
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ManifestError(f"{path}: not found (build the stimulus set first)") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as e:
        raise ManifestError(f"{path}:{e.lineno}: invalid JSON: {e.msg}") from None
    if not isinstance(data, dict) or not isinstance(data.get("clips"), list) or not isinstance(
            data.get("pairs"), list):
        raise ManifestError(f"{path}: expected an object with lists 'clips' and 'pairs'")
    for i, c in enumerate(data["clips"]):
        for k in ("id", "file", "sha256", "duration_s", "fps", "width", "height", "base",
                  "expressivity"):
            if not isinstance(c, dict) or k not in c:
                raise ManifestError(f"{path}: clips[{i}] lacks field {k!r}")
    ids = {c["id"] for c in data["clips"]}
    for i, p in enumerate(data["pairs"]):
        for k in ("id", "base", "kind", "dimension", "direction", "magnitude", "clip_a", "clip_b"):
            if not isinstance(p, dict) or k not in p:
                raise ManifestError(f"{path}: pairs[{i}] lacks field {k!r}")
        for k in ("clip_a", "clip_b"):
            if p[k] not in ids:
                raise ManifestError(f"{path}: pairs[{i}] ({p['id']}): {k} {p[k]!r} is not a clip")
    return data
