"""Previews of a pair for the researcher: a contact sheet PNG and a side-by-side MP4.

They are made from the encoded clips (not re-rendered), so what the researcher looks at is exactly
what participants will see.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from .encode import encode_mp4, read_frames, write_png
from .manifest import read_manifest

GAP = 6  # px between panels
LABEL_H = 18


class PreviewError(ValueError):
    pass


def _pair(out_dir: Path, pair_id: str) -> tuple[dict, Path, Path, float]:
    m = read_manifest(out_dir)
    pairs = {p["id"]: p for p in m["pairs"]}
    if pair_id not in pairs:
        sample = ", ".join(list(pairs)[:5])
        raise PreviewError(f"unknown pair {pair_id!r} in {out_dir}/manifest.json (e.g. {sample})")
    p = pairs[pair_id]
    clips = {c["id"]: c for c in m["clips"]}
    a, b = clips[p["clip_a"]], clips[p["clip_b"]]
    return p, out_dir / a["file"], out_dir / b["file"], float(a.get("fps", 25))


def _label(img: np.ndarray, text: str) -> np.ndarray:
    h, w, _ = img.shape
    canvas = Image.new("RGB", (w, h + LABEL_H), (255, 255, 255))
    canvas.paste(Image.fromarray(img), (0, LABEL_H))
    ImageDraw.Draw(canvas).text((4, 3), text, fill=(30, 30, 30))
    return np.asarray(canvas)


def _moving_span(clips: list[list[np.ndarray]]) -> tuple[int, int]:
    """First and last frame where either clip differs from its first frame (else the whole clip):
    the sheet then samples the movement, not the padding."""
    lo, hi = None, None
    for frames in clips:
        ref = frames[0].astype(np.int16)
        moving = [i for i, f in enumerate(frames) if np.abs(f.astype(np.int16) - ref).mean() > 0.5]
        if moving:
            lo = moving[0] if lo is None else min(lo, moving[0])
            hi = moving[-1] if hi is None else max(hi, moving[-1])
    n = min(len(f) for f in clips)
    if lo is None or hi is None:
        return 0, n - 1
    return max(0, lo - 1), min(n - 1, hi + 1)


def contact_sheet(out_dir: str | Path, pair_id: str, path: str | Path | None = None,
                  n: int = 6) -> Path:
    """Two rows (A above B) of ``n`` frames at the same evenly spaced times."""
    root = Path(out_dir)
    pair, pa, pb, fps = _pair(root, pair_id)
    clips = [read_frames(pa)[0], read_frames(pb)[0]]
    lo, hi = _moving_span(clips)
    idx = np.linspace(lo, hi, n).round().astype(int)
    rows = []
    for role, frames in zip(("A", "B"), clips, strict=True):
        cells = [_label(frames[min(i, len(frames) - 1)], f"{role}  t={i / fps:.2f}s") for i in idx]
        sep = np.full((cells[0].shape[0], GAP, 3), 255, np.uint8)
        rows.append(np.concatenate(sum(([c, sep] for c in cells), [])[:-1], axis=1))
    sep = np.full((GAP, rows[0].shape[1], 3), 255, np.uint8)
    title = f"{pair['id']}  ({pair['kind']}, {pair.get('dimension')}, direction {pair.get('direction')})"
    sheet = _label(np.concatenate([rows[0], sep, rows[1]], axis=0), title)
    out = Path(path) if path else root / "previews" / f"{pair_id}.png"
    return write_png(sheet, out)


def side_by_side(out_dir: str | Path, pair_id: str, path: str | Path | None = None,
                 ) -> Path:
    """A and B playing next to each other in one MP4 (the shorter one holds its last frame)."""
    root = Path(out_dir)
    _pair_rec, pa, pb, fps = _pair(root, pair_id)
    fa, _ = read_frames(pa)
    fb, _ = read_frames(pb)
    n = max(len(fa), len(fb))
    h, w, _ = fa[0].shape
    sep = np.full((h + LABEL_H, GAP, 3), 255, np.uint8)

    def frames():
        for i in range(n):
            a = _label(fa[min(i, len(fa) - 1)], "A")
            b = _label(fb[min(i, len(fb) - 1)], "B")
            yield np.concatenate([a, sep, b], axis=1)

    width = 2 * w + GAP
    height = h + LABEL_H
    out = Path(path) if path else root / "previews" / f"{pair_id}.mp4"
    encode_mp4(frames(), out, fps, width, height)
    return out
