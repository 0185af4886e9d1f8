"""glTF 2.0 binary (.glb) export: the skeleton as a node tree with one node animation.

glTF's frame is ours (metres, +y up, the asset faces +z, +x is its left), so nothing is converted.
Each joint is a node whose ``translation`` is its rest offset; the animation has one ``rotation``
channel per joint (unit quaternions x, y, z, w, sign-continuous) and one ``translation`` channel
for the root, all sampled at the frame times (seconds) with LINEAR interpolation (slerp for
rotations). No skin: every joint node carries the same tiny octahedron mesh (optional) so any
viewer shows the moving skeleton (Blender: File > Import > glTF 2.0). The file is written by hand (JSON chunk + BIN chunk) so the runtime needs no glTF
library; tests read it back with pygltflib and, when node is available, the Khronos validator.
"""

from __future__ import annotations

import json
import struct
from pathlib import Path

import numpy as np

from ..animation import Animation
from ..rotations import continuous_quats, quat_from_matrix
from .atomic import write_atomic

FLOAT = 5126  # glTF componentType
GLB_MAGIC = 0x46546C67  # "glTF"
CHUNK_JSON = 0x4E4F534A
CHUNK_BIN = 0x004E4942


def _pad(b: bytes, fill: bytes) -> bytes:
    return b + fill * ((4 - len(b) % 4) % 4)


# Octahedron: vertices +x -x +y -y +z -z; faces counter-clockwise seen from outside.
_OCTA_VERTS = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]],
                       dtype=float)
_OCTA_FACES = np.array([[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4],
                        [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]])


def glb_bytes(anim: Animation, name: str = "gesturelab", joint_markers: bool = True,
              marker_size: float = 0.008) -> bytes:
    """The .glb file content of ``anim``.

    ``joint_markers``: attach a small octahedron (``marker_size`` m) to every joint node so that
    any viewer shows the moving skeleton; the animation itself does not depend on it.
    """
    skel = anim.skeleton
    n, nj = anim.n_frames, len(skel)
    if n < 1:
        raise ValueError("glTF export needs at least one frame")
    children: dict[int, list[int]] = {i: [] for i in range(nj)}
    for i, p in enumerate(skel.parents):
        if p >= 0:
            children[int(p)].append(i)
    roots = [i for i, p in enumerate(skel.parents) if p < 0]

    quats = continuous_quats(quat_from_matrix(anim.rotations), axis=0).astype(np.float32)
    times = anim.times.astype(np.float32)
    root_tr = (anim.root_positions + skel.offsets[roots[0]]).astype(np.float32)

    blobs: list[bytes] = []
    views: list[dict] = []
    accessors: list[dict] = []
    offset = 0

    def add(arr: np.ndarray, kind: str) -> int:
        nonlocal offset
        data = np.ascontiguousarray(arr, dtype=np.float32).tobytes()
        views.append({"buffer": 0, "byteOffset": offset, "byteLength": len(data)})
        flat = arr.reshape(arr.shape[0], -1)
        accessors.append({
            "bufferView": len(views) - 1, "componentType": FLOAT, "count": int(arr.shape[0]),
            "type": kind, "min": [float(x) for x in flat.min(axis=0)],
            "max": [float(x) for x in flat.max(axis=0)],
        })
        blobs.append(data)
        offset += len(data)  # float32 data keeps 4-byte alignment
        return len(accessors) - 1

    t_acc = add(times, "SCALAR")
    marker = None
    if joint_markers:
        # One tiny octahedron, shared by every node, so viewers show the joints (no skin needed).
        pos_acc = add(_OCTA_VERTS * marker_size, "VEC3")
        idx = _OCTA_FACES.astype("<u2").tobytes()
        views[-1]["target"] = 34962  # ARRAY_BUFFER
        views.append({"buffer": 0, "byteOffset": offset, "byteLength": len(idx),
                      "target": 34963})  # ELEMENT_ARRAY_BUFFER
        accessors.append({"bufferView": len(views) - 1, "componentType": 5123,
                          "count": int(_OCTA_FACES.size), "type": "SCALAR"})
        blobs.append(_pad(idx, b"\x00"))
        offset += len(blobs[-1])
        marker = {"name": "joint_marker", "primitives": [
            {"attributes": {"POSITION": pos_acc}, "indices": len(accessors) - 1, "mode": 4}]}
    samplers: list[dict] = []
    channels: list[dict] = []
    for i in range(nj):
        a = add(quats[:, i], "VEC4")
        samplers.append({"input": t_acc, "output": a, "interpolation": "LINEAR"})
        channels.append({"sampler": len(samplers) - 1, "target": {"node": i, "path": "rotation"}})
    for r in roots:
        a = add(root_tr, "VEC3")
        samplers.append({"input": t_acc, "output": a, "interpolation": "LINEAR"})
        channels.append({"sampler": len(samplers) - 1, "target": {"node": r, "path": "translation"}})

    nodes = []
    for i, j in enumerate(skel.joints):
        node: dict = {"name": j.name}
        if marker is not None:
            node["mesh"] = 0
        tr = root_tr[0] if i in roots else skel.offsets[i]
        node["translation"] = [float(x) for x in tr]
        node["rotation"] = [float(x) for x in quats[0, i]]
        if children[i]:
            node["children"] = children[i]
        nodes.append(node)
    binary = b"".join(blobs)
    doc = {
        "asset": {"version": "2.0", "generator": "gesturelab synthesis.export.gltf"},
        "scene": 0,
        "scenes": [{"name": name, "nodes": roots}],
        "nodes": nodes,
        "buffers": [{"byteLength": len(binary)}],
        "bufferViews": views,
        "accessors": accessors,
        "animations": [{"name": name, "samplers": samplers, "channels": channels}],
        **({"meshes": [marker]} if marker is not None else {}),
        "extras": {"fps": float(anim.fps), "n_frames": n},
    }
    js = _pad(json.dumps(doc, separators=(",", ":")).encode("utf-8"), b" ")
    bn = _pad(binary, b"\x00")
    total = 12 + 8 + len(js) + 8 + len(bn)
    return b"".join([
        struct.pack("<III", GLB_MAGIC, 2, total),
        struct.pack("<II", len(js), CHUNK_JSON), js,
        struct.pack("<II", len(bn), CHUNK_BIN), bn,
    ])


def write_gltf(anim: Animation, path: str | Path, joint_markers: bool = True) -> Path:
    """Write ``anim`` as a glTF 2.0 binary (.glb) atomically; returns the path."""
    return write_atomic(path, glb_bytes(anim, Path(path).stem or "gesturelab", joint_markers))
