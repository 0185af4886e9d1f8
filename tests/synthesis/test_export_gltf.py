"""glTF 2.0 binary export: loaded by pygltflib, world positions recomputed from the file's own data,
and checked by the Khronos glTF validator (npm package gltf-validator) when node can run it."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pygltflib
import pytest

from synthesis import Animation, rest_animation
from synthesis.api import synthesize_gesture
from synthesis.export import gltf as gltf_mod
from synthesis.export import write_gltf
from synthesis.rotations import matrix_from_quat

VALIDATOR_VERSION = "2.0.0-dev.3.10"
VALIDATOR_HOME = Path(os.environ.get("GESTURELAB_NODE_CACHE", Path.home() / ".cache/gesturelab/node"))


@pytest.fixture(scope="module", params=["negation_sweep", "shrug"])
def anim(request: pytest.FixtureRequest) -> Animation:
    a = synthesize_gesture(request.param, {"spc": 1.0})
    # Move the root too, so the translation channel carries information.
    t = a.times
    return Animation(a.rotations, np.stack([0.1 * t, 0 * t, 0.05 * np.sin(t)], 1), skeleton=a.skeleton)


def accessor_data(g: pygltflib.GLTF2, blob: bytes, index: int) -> np.ndarray:
    acc = g.accessors[index]
    view = g.bufferViews[acc.bufferView]
    width = {"SCALAR": 1, "VEC3": 3, "VEC4": 4}[acc.type]
    assert acc.componentType == pygltflib.FLOAT
    start = (view.byteOffset or 0) + (acc.byteOffset or 0)
    arr = np.frombuffer(blob, dtype="<f4", count=acc.count * width, offset=start)
    return arr.reshape(acc.count, width) if width > 1 else arr


def world_from_glb(path: Path) -> tuple[np.ndarray, list[str], np.ndarray]:
    """(N, J, 3) positions from the glb's node tree and animation channels, node order."""
    g = pygltflib.GLTF2().load(str(path))
    blob = g.binary_blob()
    nodes = g.nodes
    anim = g.animations[0]
    times = None
    rot = {}
    trans = {}
    for ch in anim.channels:
        s = anim.samplers[ch.sampler]
        assert s.interpolation == "LINEAR"
        t = accessor_data(g, blob, s.input)
        times = t if times is None else times
        assert np.array_equal(t, times)
        data = accessor_data(g, blob, s.output)
        (rot if ch.target.path == "rotation" else trans)[ch.target.node] = data
    n = times.size
    parent = {c: i for i, nd in enumerate(nodes) for c in (nd.children or [])}
    pos = np.zeros((n, len(nodes), 3))
    glob = np.zeros((n, len(nodes), 3, 3))
    for i, nd in enumerate(nodes):  # parents precede children in our files
        local_r = matrix_from_quat(rot[i]) if i in rot else np.broadcast_to(np.eye(3), (n, 3, 3))
        local_t = trans.get(i, np.broadcast_to(np.array(nd.translation, dtype=float), (n, 3)))
        if i in parent:
            p = parent[i]
            glob[:, i] = glob[:, p] @ local_r
            pos[:, i] = pos[:, p] + np.einsum("nij,nj->ni", glob[:, p], local_t)
        else:
            glob[:, i] = local_r
            pos[:, i] = local_t
    return pos, [nd.name for nd in nodes], times


def test_pygltflib_loads_and_accessors_are_consistent(anim: Animation, tmp_path: Path) -> None:
    path = write_gltf(anim, tmp_path / "a.glb")
    g = pygltflib.GLTF2().load(str(path))
    assert g.asset.version == "2.0"
    assert len(g.nodes) == len(anim.skeleton)
    assert len(g.animations) == 1
    assert len(g.animations[0].channels) == len(anim.skeleton) + 1  # rotations + root translation
    blob = g.binary_blob()
    used = {k for smp in g.animations[0].samplers for k in (smp.input, smp.output)}
    assert len(used) == len(anim.skeleton) + 2  # shared times, J rotations, root translation
    for k in used:
        acc = g.accessors[k]
        assert acc.count == anim.n_frames
        data = accessor_data(g, blob, k).reshape(acc.count, -1)
        assert acc.min == pytest.approx(data.min(axis=0).tolist())
        assert acc.max == pytest.approx(data.max(axis=0).tolist())
    # Every joint node shows the same small marker mesh (octahedron: 6 vertices, 8 triangles).
    assert len(g.meshes) == 1 and all(nd.mesh == 0 for nd in g.nodes)
    prim = g.meshes[0].primitives[0]
    assert g.accessors[prim.attributes.POSITION].count == 6
    assert g.accessors[prim.indices].count == 24
    t_acc = g.accessors[g.animations[0].samplers[0].input]
    assert t_acc.min == [0.0] and t_acc.max[0] == pytest.approx(anim.duration, abs=1e-6)


def test_world_positions_recomputed_from_glb(anim: Animation, tmp_path: Path) -> None:
    path = write_gltf(anim, tmp_path / "a.glb")
    pos, names, times = world_from_glb(path)
    assert names == list(anim.skeleton.names)
    assert np.allclose(times, anim.times, atol=1e-6)
    assert np.abs(pos - anim.global_positions).max() < 1e-5  # float32 storage


def test_quaternions_are_sign_continuous(anim: Animation, tmp_path: Path) -> None:
    g = pygltflib.GLTF2().load(str(write_gltf(anim, tmp_path / "a.glb")))
    blob = g.binary_blob()
    for ch in g.animations[0].channels:
        if ch.target.path == "rotation":
            q = accessor_data(g, blob, g.animations[0].samplers[ch.sampler].output)
            assert (np.sum(q[1:] * q[:-1], axis=1) >= 0).all()


def test_write_is_atomic_on_failure(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = tmp_path / "keep.glb"
    path.write_bytes(b"old")
    monkeypatch.setattr(gltf_mod, "quat_from_matrix", lambda m: (_ for _ in ()).throw(OSError("x")))
    with pytest.raises(OSError):
        write_gltf(rest_animation(0.2), path)
    assert path.read_bytes() == b"old" and os.listdir(tmp_path) == ["keep.glb"]


def _validator() -> Path:
    """The gltf-validator npm package, installed into a user cache on first use."""
    if shutil.which("node") is None:
        pytest.skip("node is not installed: the Khronos glTF validator cannot run")
    pkg = VALIDATOR_HOME / "node_modules" / "gltf-validator"
    if not (pkg / "package.json").exists():
        npm = shutil.which("npm")
        if npm is None:
            pytest.skip("npm is missing: cannot install gltf-validator")
        VALIDATOR_HOME.mkdir(parents=True, exist_ok=True)
        r = subprocess.run(
            [npm, "install", "--no-audit", "--no-fund", "--prefix", str(VALIDATOR_HOME),
             f"gltf-validator@{VALIDATOR_VERSION}"],
            capture_output=True, text=True, timeout=300,
        )
        if r.returncode != 0 or not (pkg / "package.json").exists():
            pytest.skip(f"npm registry unreachable, gltf-validator not installed: {r.stderr[-300:]}")
    return pkg


_VALIDATE_JS = """
const v = require(process.argv[2]);
const data = new Uint8Array(require('fs').readFileSync(process.argv[3]));
v.validateBytes(data, {maxIssues: 200})
  .then(r => console.log(JSON.stringify(r.issues)))
  .catch(e => { console.error(String(e)); process.exit(2); });
"""


def test_khronos_validator_reports_no_errors_or_warnings(anim: Animation, tmp_path: Path) -> None:
    pkg = _validator()
    path = write_gltf(anim, tmp_path / "a.glb")
    script = tmp_path / "validate.js"
    script.write_text(_VALIDATE_JS)
    r = subprocess.run(["node", str(script), str(pkg), str(path)], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0, r.stderr
    issues = json.loads(r.stdout)
    assert issues["numErrors"] == 0 and issues["numWarnings"] == 0, issues["messages"]
    assert issues["numInfos"] == 0, issues["messages"]
    # The validator does see a broken file.
    broken = tmp_path / "broken.glb"
    broken.write_bytes(path.read_bytes()[:-16])
    r = subprocess.run(["node", str(script), str(pkg), str(broken)], capture_output=True,
                       text=True, timeout=120)
    assert json.loads(r.stdout)["numErrors"] > 0
