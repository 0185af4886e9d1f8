"""MPEG-4 Body Animation Parameters (BAP) in GRETA's text format, and a reader for it.

File layout (docs/exports.md)::

    <version> <name> <fps> <n_frames>          header; version 3.1 = 296 BAPs, 2.1 = 186 BAPs
    0 0 ... 1 1 ... 0                          mask line: one 0/1 per BAP id 1..n_baps
    <frame> v v v ...                          value line: frame index, then the masked BAPs'
    ...                                        values in id order, integers in 1e-5 rad

BAP ids follow ISO/IEC 14496-2 (1 = sacroiliac_tilt ... 186 = HumanoidRoot_rt_body_tilt;
187..296 are the extension BAPs, never masked here). Each mapped joint's *local* rotation is
decomposed in a joint basis whose axes are the BAP axes; left-side joints are mirrored
(``M R M``, x -> -x) first, so a positive value means the same anatomical motion on both sides.
The elbow has only flexion and twisting BAPs, so its rotation is decomposed as
``Ry(a) Rx(f) Ry(b)`` and the first twist ``a`` (a rotation about the upper arm's own axis, which
leaves the elbow where it is) is moved into the shoulder: every arm pose is represented exactly.
Finger joints use a basis built from the skeleton's own flexion axis (first angle = flexion,
then pivot, then twist about the bone); joints 2 and 3 have flexion only, and any other component
(the skeleton never produces one) is dropped. The metacarpal F0 flexions are not used. Root translation is not written (MPEG-4 has no angle unit for it; ours is static).
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..animation import Animation
from ..rotations import (
    MIRROR_X,
    axis_angle_matrix,
    euler_from_matrix,
    matrix_from_euler,
    mirror_rotation,
)
from ..skeleton import Skeleton, default_skeleton
from .atomic import write_atomic

UNIT_RAD = 1e-5  # one BAP unit for angles
VERSIONS = {296: "3.1", 186: "2.1"}
SEQ = "XZY"  # intrinsic, in the joint basis: first angle, then the third axis, then twist

# Basis columns (in the parent-frame/rest axes of the right side): b0 = first angle's axis,
# b1 = twist axis (along the segment), b2 = b0 x b1.
_ARM_BASIS = np.eye(3)  # x: flexion (sagittal), z: abduction (coronal), y: twist
_WRIST_BASIS = np.array([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])  # cols z, y, -x


@dataclass(frozen=True)
class BapJoint:
    """How one joint's local rotation maps to BAPs (ids for the right/unmirrored side)."""

    joint: str  # joint name without the side prefix for paired joints
    ids: tuple[int | None, int | None, int | None]  # BAP ids for angles (b0, b2, b1) of SEQ
    signs: tuple[float, float, float]
    basis: np.ndarray | None  # None: a finger joint, basis from its flexion axis (_finger_basis)
    paired: bool = True  # l_/r_ pair: the right id is the given one, the left one is id - 1


def _finger_basis(skel: Skeleton, name: str, mirrored: bool) -> np.ndarray:
    """Basis of a finger joint: b0 its flexion axis, b1 back up the bone (like +y at rest).

    Taken from the skeleton itself, after mirroring for the left hand (the thumbs' flexion axes
    are not exact mirror images of each other), so a pure flexion is always one BAP.
    """
    j = skel[name]
    kids = [c for c in skel.joints if c.parent == name]
    bone = np.asarray(kids[0].offset if kids else j.offset, dtype=float)
    flex = np.asarray(j.flex_axis, dtype=float)
    if mirrored:  # axes are pseudovectors: mirror = -M v; bones are plain vectors: M v
        flex = -(MIRROR_X @ flex)
        bone = MIRROR_X @ bone
    b0 = flex / np.linalg.norm(flex)
    up = -bone - b0 * (-bone @ b0)
    b1 = up / np.linalg.norm(up)
    return np.stack([b0, b1, np.cross(b0, b1)], axis=1)


# Finger BAP blocks: first id of the block (l side); r = l + 1. Offsets inside a block:
# 0 F0 flexion (metacarpal, unused), 2 F1 flexion, 4 F1 pivot, 6 F1 twisting, 8 F2, 10 F3 flexion.
_FINGER_BLOCK = {"pinky": 123, "ring": 135, "middle": 147, "index": 159}
_THUMB_BLOCK = 171  # 0 T1 flexion, 2 T1 pivot, 4 T1 twisting, 6 T2 flexion, 8 T3 flexion


def _mapping() -> tuple[BapJoint, ...]:
    m: list[BapJoint] = [
        # Body (unpaired): tilt about x (forward +), roll about z, torsion about y.
        BapJoint("pelvis", (1, 3, 2), (1.0, 1.0, 1.0), _ARM_BASIS, paired=False),
        BapJoint("spine", (110, 108, 109), (1.0, 1.0, 1.0), _ARM_BASIS, paired=False),  # vl1
        BapJoint("chest", (89, 87, 88), (1.0, 1.0, 1.0), _ARM_BASIS, paired=False),  # vt6
        BapJoint("neck", (62, 60, 61), (1.0, 1.0, 1.0), _ARM_BASIS, paired=False),  # vc4
        BapJoint("head", (50, 48, 49), (1.0, 1.0, 1.0), _ARM_BASIS, paired=False),  # skullbase
        # Arms (right ids; left = id - 1). Flexion forward +, abduction outward +.
        BapJoint("shoulder", (33, 35, 37), (-1.0, -1.0, 1.0), _ARM_BASIS),
        BapJoint("elbow", (39, None, 41), (-1.0, 1.0, 1.0), _ARM_BASIS),
        # Wrist: flexion about z (palm side +), pivot about -x, twisting about y.
        BapJoint("wrist", (43, 45, 47), (1.0, 1.0, 1.0), _WRIST_BASIS),
    ]
    for finger, block in _FINGER_BLOCK.items():
        r = block + 1
        m.append(BapJoint(f"{finger}1", (r + 2, r + 4, r + 6), (1.0, 1.0, 1.0), None))
        m.append(BapJoint(f"{finger}2", (r + 8, None, None), (1.0, 1.0, 1.0), None))
        m.append(BapJoint(f"{finger}3", (r + 10, None, None), (1.0, 1.0, 1.0), None))
    r = _THUMB_BLOCK + 1
    m.append(BapJoint("thumb1", (r, r + 2, r + 4), (1.0, 1.0, 1.0), None))
    m.append(BapJoint("thumb2", (r + 6, None, None), (1.0, 1.0, 1.0), None))
    m.append(BapJoint("thumb3", (r + 8, None, None), (1.0, 1.0, 1.0), None))
    return tuple(m)


MAPPING: tuple[BapJoint, ...] = _mapping()


def _targets(skel: Skeleton
             ) -> list[tuple[str, BapJoint, tuple[int | None, ...], bool, np.ndarray]]:
    """(joint, spec, BAP ids on that side, mirrored?, basis) for every mapped joint in ``skel``."""
    out = []
    for spec in MAPPING:
        sides = [("r_", 0, False), ("l_", -1, True)] if spec.paired else [("", 0, False)]
        for prefix, shift, mirrored in sides:
            name = prefix + spec.joint
            if name not in skel.index:
                continue
            if spec.basis is None and skel[name].flex_axis is None:
                continue  # a finger joint without a flexion axis cannot be mapped
            basis = spec.basis if spec.basis is not None else _finger_basis(skel, name, mirrored)
            ids = tuple(None if i is None else i + shift for i in spec.ids)
            out.append((name, spec, ids, mirrored, basis))
    return out


def bap_angles(anim: Animation) -> dict[int, np.ndarray]:
    """BAP id -> (N,) angle in radians (before quantisation), for every BAP written."""
    skel = anim.skeleton
    local = {n: anim.rotations[:, skel.index[n]] for n in skel.names}
    for side in ("r_", "l_"):  # move the elbow's first twist into the shoulder (exact)
        sh, el = side + "shoulder", side + "elbow"
        if sh in local and el in local:
            e = mirror_rotation(local[el]) if side == "l_" else local[el]
            a = euler_from_matrix(e, "YXY")[:, 0]
            # YXY returns flexion >= 0; the equivalent solution (a - pi, -f, b - pi) has the
            # smaller twist for a forward-bent elbow, so take whichever twist is nearer 0.
            a = np.where(np.abs(a) > np.pi / 2, a - np.sign(a) * np.pi, a)
            twist = axis_angle_matrix(np.array([0.0, 1.0, 0.0]), a)
            if side == "l_":
                twist = mirror_rotation(twist)
            local[sh] = local[sh] @ twist
            local[el] = np.swapaxes(twist, -1, -2) @ local[el]
    out: dict[int, np.ndarray] = {}
    for name, spec, ids, mirrored, b in _targets(skel):
        r = mirror_rotation(local[name]) if mirrored else local[name]
        ang = euler_from_matrix(b.T @ r @ b, SEQ)
        for k in range(3):
            if (bap_id := ids[k]) is not None:
                out[bap_id] = spec.signs[k] * ang[:, k]
    return out


def bap_text(anim: Animation, name: str = "gesturelab", n_baps: int = 296) -> str:
    """The BAP file content (see the module docstring)."""
    if n_baps not in VERSIONS:
        raise ValueError(f"n_baps must be 296 or 186, got {n_baps}")
    ang = bap_angles(anim)
    ids = sorted(ang)
    mask = np.zeros(n_baps, dtype=int)
    mask[np.array(ids) - 1] = 1
    values = np.rint(np.stack([ang[i] for i in ids], axis=1) / UNIT_RAD).astype(np.int64)
    safe = "".join(c if c.isalnum() or c in "-_." else "_" for c in name) or "gesturelab"
    out = io.StringIO()
    out.write(f"{VERSIONS[n_baps]} {safe} {anim.fps:g} {anim.n_frames}\n")
    mask_line = " ".join(map(str, mask))
    for f in range(anim.n_frames):
        out.write(mask_line)
        out.write("\n")
        out.write(f"{f} " + " ".join(map(str, values[f].tolist())) + "\n")
    return out.getvalue()


def write_bap(anim: Animation, path: str | Path, n_baps: int = 296) -> Path:
    """Write ``anim`` as MPEG-4 BAP text (GRETA format) atomically; returns the path."""
    return write_atomic(path, bap_text(anim, Path(path).stem, n_baps))


@dataclass(frozen=True)
class BapFile:
    """A parsed BAP file: header fields and per-frame values of the masked BAPs."""

    version: str
    name: str
    fps: float
    n_baps: int
    values: dict[int, np.ndarray]  # BAP id -> (N,) integer values (1e-5 rad), masked frames only
    masks: np.ndarray  # (N, n_baps) bool

    def angles(self) -> dict[int, np.ndarray]:
        """BAP id -> (N,) radians (NaN where the BAP is masked out in a frame)."""
        return {i: v * UNIT_RAD for i, v in self.values.items()}

    def to_animation(self, skeleton: Skeleton | None = None) -> Animation:
        """Rebuild local rotations from the BAPs (unmapped joints stay at rest)."""
        skel = skeleton or default_skeleton()
        n = self.masks.shape[0]
        rot = np.broadcast_to(np.eye(3), (n, len(skel), 3, 3)).copy()
        ang = {i: np.nan_to_num(a) for i, a in self.angles().items()}
        for name, spec, ids, mirrored, b in _targets(skel):
            e = np.zeros((n, 3))
            for k in range(3):
                if (bap_id := ids[k]) is not None and bap_id in ang:
                    e[:, k] = spec.signs[k] * ang[bap_id]
            r = b @ matrix_from_euler(e, SEQ) @ b.T
            rot[:, skel.index[name]] = mirror_rotation(r) if mirrored else r
        return Animation(rotations=rot, root_positions=np.zeros((n, 3)), fps=self.fps,
                         skeleton=skel, meta={"source": f"BAP {self.name}"})


def read_bap(path: str | Path) -> BapFile:
    """Parse a BAP text file; ``ValueError("<file>:<line>: <cause>")`` on malformed input."""
    p = Path(path)
    lines = p.read_text(encoding="utf-8").splitlines()
    if not lines:
        raise ValueError(f"{p}:1: empty file, expected a header line")
    head = lines[0].split()
    if len(head) != 4:
        raise ValueError(f"{p}:1: header must be '<version> <name> <fps> <n_frames>'")
    version, name = head[0], head[1]
    try:
        fps, n = float(head[2]), int(head[3])
    except ValueError:
        raise ValueError(f"{p}:1: fps and n_frames must be numbers, got {head[2:]!r}") from None
    if fps <= 0 or n < 0:
        raise ValueError(f"{p}:1: fps must be > 0 and n_frames >= 0")
    body = [(k + 2, ln) for k, ln in enumerate(lines[1:]) if ln.strip()]
    if len(body) != 2 * n:
        raise ValueError(f"{p}: expected {n} frames (2 lines each), found {len(body)} lines")
    masks: list[np.ndarray] = []
    vals: list[dict[int, int]] = []
    n_baps = 0
    for f in range(n):
        (lm, mline), (lv, vline) = body[2 * f], body[2 * f + 1]
        bits = mline.split()
        if any(b not in ("0", "1") for b in bits):
            raise ValueError(f"{p}:{lm}: mask line must contain only 0 and 1")
        if f == 0:
            n_baps = len(bits)
            if n_baps not in VERSIONS:
                raise ValueError(f"{p}:{lm}: mask has {n_baps} entries, expected 296 or 186")
        elif len(bits) != n_baps:
            raise ValueError(f"{p}:{lm}: mask has {len(bits)} entries, expected {n_baps}")
        mask = np.array([b == "1" for b in bits])
        toks = vline.split()
        try:
            nums = [int(t) for t in toks]
        except ValueError:
            raise ValueError(f"{p}:{lv}: value line must contain integers") from None
        if not nums or nums[0] != f:
            raise ValueError(f"{p}:{lv}: value line must start with the frame index {f}")
        if len(nums) - 1 != int(mask.sum()):
            raise ValueError(
                f"{p}:{lv}: {len(nums) - 1} values for {int(mask.sum())} masked BAPs"
            )
        masks.append(mask)
        vals.append(dict(zip((np.flatnonzero(mask) + 1).tolist(), nums[1:], strict=True)))
    all_ids = sorted({i for v in vals for i in v})
    values = {
        i: np.array([v.get(i, np.nan) for v in vals], dtype=float) for i in all_ids
    }
    return BapFile(version, name, fps, n_baps, values,
                   np.array(masks).reshape(n, n_baps) if n else np.zeros((0, n_baps), bool))
