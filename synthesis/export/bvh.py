"""Biovision Hierarchy (BVH) export and import.

Layout written (see docs/exports.md):
- HIERARCHY: one JOINT per skeleton joint, ``pelvis`` as ROOT, parents before children;
  OFFSETs in **centimetres** (the usual BVH unit; Blender's importer takes a scale factor);
  leaf joints (head, finger tips) end in an ``End Site``.
- Channels: the root has ``Xposition Yposition Zposition Zrotation Xrotation Yrotation``, every
  other joint ``Zrotation Xrotation Yrotation``; angles in degrees; the channel order is the
  rotation order, i.e. ``R_local = Rz(z) @ Rx(x) @ Ry(y)`` (intrinsic Z-X-Y).
- MOTION: ``Frames: N`` and ``Frame Time: 1/fps``.
Axes are the skeleton's: y up, the agent faces +z, +x is the agent's left.
"""

from __future__ import annotations

import io
import math
from pathlib import Path

import numpy as np

from ..animation import Animation
from ..rotations import euler_from_matrix, matrix_from_euler
from ..skeleton import Joint, Skeleton, default_skeleton
from .atomic import write_atomic

CM_PER_M = 100.0
EULER_SEQ = "ZXY"  # intrinsic, matches the channel order below
ROT_CHANNELS = ("Zrotation", "Xrotation", "Yrotation")
POS_CHANNELS = ("Xposition", "Yposition", "Zposition")
_AXIS_OF = {"X": 0, "Y": 1, "Z": 2}


def _end_site(skel: Skeleton, i: int) -> np.ndarray:
    """End-site offset (m) of a leaf joint: the head's crown, or a finger's distal phalanx."""
    j = skel.joints[i]
    if j.name == "head":
        return np.array([0.0, 0.12, 0.0])
    off = np.asarray(j.offset, dtype=float)
    return 0.8 * off if np.linalg.norm(off) > 0 else np.array([0.0, 0.02, 0.0])


def _fmt(v: np.ndarray) -> str:
    return " ".join(f"{x:.6f}" for x in v)


def bvh_text(anim: Animation) -> str:
    """The whole BVH file as a string (used by :func:`write_bvh`)."""
    skel = anim.skeleton
    children: dict[int, list[int]] = {i: [] for i in range(len(skel))}
    for i, p in enumerate(skel.parents):
        if p >= 0:
            children[int(p)].append(i)
    roots = [i for i, p in enumerate(skel.parents) if p < 0]
    if len(roots) != 1:
        raise ValueError(f"BVH needs exactly one root joint, the skeleton has {len(roots)}")
    order: list[int] = []  # joints in the order their channels appear (depth first)
    out = io.StringIO()
    out.write("HIERARCHY\n")

    def emit(i: int, depth: int) -> None:
        ind = "\t" * depth
        j = skel.joints[i]
        kind = "ROOT" if depth == 0 else "JOINT"
        out.write(f"{ind}{kind} {j.name}\n{ind}{{\n")
        out.write(f"{ind}\tOFFSET {_fmt(np.asarray(j.offset) * CM_PER_M)}\n")
        chans = (POS_CHANNELS + ROT_CHANNELS) if depth == 0 else ROT_CHANNELS
        out.write(f"{ind}\tCHANNELS {len(chans)} {' '.join(chans)}\n")
        order.append(i)
        if children[i]:
            for c in children[i]:
                emit(c, depth + 1)
        else:
            out.write(f"{ind}\tEnd Site\n{ind}\t{{\n")
            out.write(f"{ind}\t\tOFFSET {_fmt(_end_site(skel, i) * CM_PER_M)}\n{ind}\t}}\n")
        out.write(f"{ind}}}\n")

    emit(roots[0], 0)
    n = anim.n_frames
    deg = np.degrees(euler_from_matrix(anim.rotations[:, order], EULER_SEQ))  # (N, J, 3)
    # BVH places the root at OFFSET + position channels, as Animation does (offset + root_positions).
    root = anim.root_positions * CM_PER_M
    table = np.concatenate([root, deg.reshape(n, 3 * len(order))], axis=1)
    out.write(f"MOTION\nFrames: {n}\nFrame Time: {1.0 / anim.fps:.8f}\n")
    if n:
        np.savetxt(out, table, fmt="%.6f", delimiter=" ")
    return out.getvalue()


def write_bvh(anim: Animation, path: str | Path) -> Path:
    """Write ``anim`` as BVH (cm, degrees, ZXY) atomically; returns the path."""
    return write_atomic(path, bvh_text(anim))


# ----------------------------------------------------------------------------- reading


class _Tokens:
    """Whitespace tokens with their line numbers, for error messages that point at the file."""

    def __init__(self, text: str, path: str) -> None:
        self.path = path
        self.items: list[tuple[str, int]] = []
        self.pos = 0
        self.motion_line = 0
        for ln, line in enumerate(text.splitlines(), start=1):
            for tok in line.split():
                self.items.append((tok, ln))

    def error(self, msg: str) -> ValueError:
        ln = self.items[min(self.pos, len(self.items) - 1)][1] if self.items else 1
        return ValueError(f"{self.path}:{ln}: {msg}")

    def next(self, what: str) -> str:
        if self.pos >= len(self.items):
            raise self.error(f"unexpected end of file, expected {what}")
        tok = self.items[self.pos][0]
        self.pos += 1
        return tok

    def expect(self, word: str) -> None:
        tok = self.next(repr(word))
        if tok != word:
            self.pos -= 1
            raise self.error(f"expected {word!r}, found {tok!r}")

    def number(self, what: str) -> float:
        tok = self.next(what)
        try:
            v = float(tok)
        except ValueError:
            self.pos -= 1
            raise self.error(f"expected a number for {what}, found {tok!r}") from None
        if not math.isfinite(v):
            self.pos -= 1
            raise self.error(f"{what} is not finite: {tok!r}")
        return v


def read_bvh(path: str | Path) -> Animation:
    """Read a BVH file into an :class:`Animation` (the inverse of :func:`write_bvh`).

    Any rotation channel order is accepted. If the hierarchy is gesturelab's own skeleton (same
    names and parents, offsets within 1e-6 m) the default skeleton object is reused, so finger
    flexion axes and hand closure stay available; otherwise a skeleton is built from the file.
    Errors are ``ValueError("<file>:<line>: <cause>")``.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise ValueError(f"{p}: not a text file ({exc})") from None
    tk = _Tokens(text, str(p))
    names: list[str] = []
    parents: list[int] = []
    offsets: list[np.ndarray] = []
    channels: list[list[str]] = []
    tk.expect("HIERARCHY")
    tk.expect("ROOT")

    def joint(parent: int) -> None:
        name = tk.next("a joint name")
        if name in names:
            raise tk.error(f"duplicate joint name {name!r}")
        idx = len(names)
        names.append(name)
        parents.append(parent)
        tk.expect("{")
        tk.expect("OFFSET")
        offsets.append(np.array([tk.number(f"{name} OFFSET") for _ in range(3)]) / CM_PER_M)
        tk.expect("CHANNELS")
        nch_tok = tk.next("channel count")
        if not nch_tok.isdigit():
            raise tk.error(f"channel count must be an integer, found {nch_tok!r}")
        chans = [tk.next("a channel name") for _ in range(int(nch_tok))]
        for c in chans:
            if c not in ROT_CHANNELS + POS_CHANNELS:
                tk.pos -= 1
                raise tk.error(f"unknown channel {c!r} in joint {name!r}")
        channels.append(chans)
        while True:
            tok = tk.next("JOINT, End Site or '}'")
            if tok == "JOINT":
                joint(idx)
            elif tok == "End":
                tk.expect("Site")
                tk.expect("{")
                tk.expect("OFFSET")
                for _ in range(3):
                    tk.number("End Site OFFSET")
                tk.expect("}")
            elif tok == "}":
                return
            else:
                tk.pos -= 1
                raise tk.error(f"expected JOINT, End Site or '}}' in joint {name!r}, found {tok!r}")

    joint(-1)
    tk.expect("MOTION")
    tk.expect("Frames:")
    n_tok = tk.next("frame count")
    if not n_tok.isdigit():
        raise tk.error(f"frame count must be a non-negative integer, found {n_tok!r}")
    n = int(n_tok)
    tk.expect("Frame")
    tk.expect("Time:")
    ft = tk.number("Frame Time")
    if ft <= 0:
        raise tk.error(f"Frame Time must be positive, got {ft}")
    n_ch = sum(len(c) for c in channels)
    first_line = tk.items[tk.pos][1] if tk.pos < len(tk.items) else 0
    values = tk.items[tk.pos :]
    if len(values) != n * n_ch:
        raise ValueError(
            f"{p}:{first_line}: MOTION has {len(values)} values, expected {n} frames x {n_ch}"
            " channels"
        )
    try:
        data = np.array([float(v) for v, _ in values], dtype=float).reshape(n, n_ch)
    except ValueError:
        bad = next(((v, ln) for v, ln in values if not _is_float(v)), ("?", first_line))
        raise ValueError(f"{p}:{bad[1]}: not a number in MOTION: {bad[0]!r}") from None
    if not np.isfinite(data).all():
        raise ValueError(f"{p}:{first_line}: MOTION contains non-finite values")

    skel = _skeleton_for(names, parents, offsets)
    order = [skel.index[nm] for nm in names]
    rot = np.broadcast_to(np.eye(3), (n, len(names), 3, 3)).copy()
    root = np.zeros((n, 3))
    col = 0
    for k, chans in enumerate(channels):
        rot_axes = [c[0] for c in chans if c in ROT_CHANNELS]
        local = np.broadcast_to(np.eye(3), (n, 3, 3)).copy()
        ang = []
        for c in chans:
            if c in POS_CHANNELS and parents[k] < 0:
                root[:, _AXIS_OF[c[0]]] = data[:, col] / CM_PER_M
            elif c in ROT_CHANNELS:
                ang.append(np.radians(data[:, col]))
            col += 1
        if rot_axes:
            local = matrix_from_euler(np.stack(ang, axis=1), "".join(rot_axes))
        rot[:, order[k]] = local
    return Animation(rotations=rot, root_positions=root, fps=1.0 / ft, skeleton=skel,
                     meta={"source": str(p)})


def _is_float(s: str) -> bool:
    try:
        float(s)
    except ValueError:
        return False
    return True


def _skeleton_for(names: list[str], parents: list[int], offsets: list[np.ndarray]) -> Skeleton:
    """The default skeleton if the file describes it, else a skeleton built from the file."""
    default = default_skeleton()
    if set(names) == set(default.names):
        same = all(
            (parents[k] < 0 and default[nm].parent is None)
            or (parents[k] >= 0 and default[nm].parent == names[parents[k]])
            for k, nm in enumerate(names)
        ) and all(
            np.allclose(offsets[k], default[nm].offset, atol=1e-6) for k, nm in enumerate(names)
        )
        if same:
            return default
    joints = [
        Joint(nm, None if parents[k] < 0 else names[parents[k]],
              (float(offsets[k][0]), float(offsets[k][1]), float(offsets[k][2])))
        for k, nm in enumerate(names)
    ]
    return Skeleton(tuple(joints))
