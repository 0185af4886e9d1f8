"""Check that Blender imports gesturelab's BVH and glTF exports and shows the same motion.

Why: docs/exports.md tells users how to open our files in Blender; this script proves it with
Blender's own importers (``bpy``, Blender as a Python module), not with our readers.

Run it with the Python of a SEPARATE venv holding ``bpy`` (about 900 MB installed; it is not a
project dependency and must not go into the project's .venv)::

    python3.11 -m venv /work/blender-venv
    /work/blender-venv/bin/pip install bpy==4.5.15          # Blender 4.5 LTS, needs Python 3.11

    mkdir -p /tmp/bc
    for L in wave_hello size_big; do for e in json bvh glb; do
        .venv/bin/gesturelab synth $L -o /tmp/bc/$L.$e; done; done

    /work/blender-venv/bin/python tools/blender_check.py /tmp/bc/*.json /tmp/bc/*.bvh /tmp/bc/*.glb

Arguments are files; they are grouped by stem (``wave_hello.json`` + ``wave_hello.bvh`` +
``wave_hello.glb``). Each group needs the ``.json`` (the reference) and a ``.bvh`` and/or ``.glb``,
all written by ``gesturelab synth LEXEME -o FILE`` with the same options. The script synthesises
nothing. The reference world positions come from the JSON through the project's own
``synthesis.export.read_json`` and forward kinematics, run in the project's venv
(``--project-python``, default ``<repo>/.venv/bin/python``), because ``bpy`` lives in another venv.

Each file is imported into an empty scene with the settings docs/exports.md recommends:

- BVH: ``bpy.ops.import_anim.bvh(global_scale=0.01, axis_forward='-Z', axis_up='Y',
  rotate_mode='QUATERNION', update_scene_fps=True, update_scene_duration=True)``
  (``--bvh-rotation QUATERNION NATIVE`` also checks the importer's default Euler mode, which is
  off by up to centimetres near gimbal lock, see docs/exports.md);
- glTF: scene frame rate set to the clip's (25 fps) first, then ``bpy.ops.import_scene.gltf()``
  with default options (glTF keys are in seconds; Blender turns them into frames at the scene's
  frame rate, default 24).

Checks (one table row each): the armature / node objects exist; bone / object count equals the
joint count (BVH End Sites are not bones); parent of every bone / object as in our skeleton; scene
frame rate; the animation's keyframe range holds exactly our frame count (BVH: frames 1..N, glTF:
0..N-1); world position of the right wrist (pose bone head in world space, node object's
``matrix_world``) at several frames, and of every joint at every frame, against the JSON's forward
kinematics mapped to Blender's axes (ours: y up, agent faces +z; Blender: z up, so
``(x, y, z) -> (x, -z, y)``, the agent faces -y, i.e. the front view), within ``--tol-mm`` (1 mm).

Exit status: 0 all checks pass, 1 a check failed, 2 bad arguments (or no bpy).
``--render PNG`` also renders a small workbench still of the first glTF (optional).
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
WRIST = "r_wrist"

# Runs in the project's venv: the reference motion from the JSON export, through our own reader.
_REFERENCE_HELPER = """
import json, sys
from synthesis.export import read_json
a = read_json(sys.argv[1])
s = a.skeleton
json.dump({"fps": a.fps, "n_frames": a.n_frames, "names": list(s.names),
           "parents": [None if p < 0 else s.names[p] for p in s.parents],
           "positions": a.global_positions.tolist()}, sys.stdout)
"""

BVH_SETTINGS = {
    "global_scale": 0.01, "axis_forward": "-Z", "axis_up": "Y",
    "update_scene_fps": True, "update_scene_duration": True,
}
# Quaternion is what docs/exports.md recommends. The importer's default, Euler (Native), re-derives
# Euler angles per bone in single precision and loses up to a few degrees where a bone is within
# ~0.01 deg of gimbal lock (a 90 deg elbow flexion in ZXY): check it with --bvh-rotation NATIVE.
BVH_ROTATE_MODES = ("QUATERNION",)


@dataclass(frozen=True)
class Reference:
    """The clip as gesturelab computes it, positions already in Blender's axes (m)."""

    fps: float
    n_frames: int
    names: tuple[str, ...]
    parents: dict[str, str | None]
    positions: tuple[tuple[tuple[float, float, float], ...], ...]  # [frame][joint] (x, y, z)


@dataclass
class Report:
    """Rows of the result table for one imported file."""

    file: Path
    label: str = ""
    rows: list[tuple[str, str, str, bool]] = field(default_factory=list)  # check, ours, Blender, ok

    def add(self, check: str, ours: object, theirs: object, ok: bool) -> None:
        self.rows.append((check, str(ours), str(theirs), ok))

    @property
    def ok(self) -> bool:
        return all(r[3] for r in self.rows)


def to_blender(p: list[float]) -> tuple[float, float, float]:
    """Our frame (y up, faces +z, +x = agent's left) to Blender's (z up, faces -y, +x = left)."""
    return (p[0], -p[2], p[1])


def load_reference(json_path: Path, project_python: Path) -> Reference:
    """Reference positions from the JSON export, via the project's read_json (project venv)."""
    proc = subprocess.run([str(project_python), "-c", _REFERENCE_HELPER, str(json_path)],
                          cwd=REPO, capture_output=True, text=True)
    if proc.returncode != 0:
        tail = proc.stderr.strip().splitlines()[-1:] or ["(no message)"]
        raise SystemExit(f"error: {json_path}: reading the reference failed: {tail[0]}")
    d = json.loads(proc.stdout)
    return Reference(
        fps=float(d["fps"]), n_frames=int(d["n_frames"]), names=tuple(d["names"]),
        parents=dict(zip(d["names"], d["parents"], strict=True)),
        positions=tuple(tuple(to_blender(p) for p in frame) for frame in d["positions"]),
    )


def sample_frames(n: int, k: int = 6) -> list[int]:
    """``k`` frame indices spread over the clip, first and last included."""
    return sorted({round(i * (n - 1) / (k - 1)) for i in range(k)}) if n > 1 else [0]


def dist_mm(a: tuple[float, float, float], b: tuple[float, float, float]) -> float:
    return 1000.0 * math.dist(a, b)


def _first_line(exc: Exception) -> str:
    """The operator's own message (bpy wraps it in a traceback and a Location: line)."""
    lines = [ln.strip() for ln in str(exc).splitlines()
             if ln.strip() and not ln.startswith("Location:")]
    return (lines[-1] if lines else type(exc).__name__)[:90]


def fmt(p: tuple[float, float, float]) -> str:
    return "(" + ", ".join(f"{v:+.4f}" for v in p) + ")"


# ----------------------------------------------------------------------------- Blender side


def empty_scene() -> Any:  # bpy.types.Scene; bpy is imported lazily
    import bpy

    bpy.ops.wm.read_factory_settings(use_empty=True)
    return bpy.context.scene


def keyframe_range(action: Any) -> tuple[float, float]:
    """First and last keyframe over all F-curves of an action (slotted actions included)."""
    lo, hi = math.inf, -math.inf
    curves = list(getattr(action, "fcurves", []) or [])
    for layer in getattr(action, "layers", []):
        for strip in layer.strips:
            for bag in getattr(strip, "channelbags", []):
                curves.extend(bag.fcurves)
    for fc in curves:
        for kp in fc.keyframe_points:
            lo, hi = min(lo, kp.co[0]), max(hi, kp.co[0])
    return lo, hi


def compare_positions(rep: Report, ref: Reference, tol_mm: float,
                      frame_of: Callable[[int], int],
                      world: Callable[[str], tuple[float, float, float]]) -> None:
    """Wrist rows at sample frames and a max-over-everything row; ``world(name)`` -> position."""
    import bpy

    scene = bpy.context.scene
    wi = ref.names.index(WRIST)
    wrist_at: dict[int, tuple[float, float, float]] = {}
    worst, worst_at = 0.0, ""
    for i in range(ref.n_frames):
        scene.frame_set(frame_of(i))
        for j, name in enumerate(ref.names):
            got = world(name)
            e = dist_mm(got, ref.positions[i][j])
            if e > worst:
                worst, worst_at = e, f"{name} @ frame {i}"
            if j == wi:
                wrist_at[i] = got
    for i in sample_frames(ref.n_frames):
        e = dist_mm(wrist_at[i], ref.positions[i][wi])
        rep.add(f"{WRIST} frame {i} (Blender {frame_of(i)}) err {e:.4f} mm",
                fmt(ref.positions[i][wi]), fmt(wrist_at[i]), e <= tol_mm)
    wrist_max = max(dist_mm(wrist_at[i], ref.positions[i][wi]) for i in range(ref.n_frames))
    rep.add(f"{WRIST} max error, all {ref.n_frames} frames", f"<= {tol_mm} mm",
            f"{wrist_max:.4f} mm", wrist_max <= tol_mm)
    rep.add(f"all {len(ref.names)} joints max error, all frames", f"<= {tol_mm} mm",
            f"{worst:.4f} mm ({worst_at})" if worst_at else f"{worst:.4f} mm", worst <= tol_mm)


def check_bvh(path: Path, ref: Reference, tol_mm: float, rotate_mode: str = "NATIVE") -> Report:
    import bpy

    rep = Report(path, f"rotate_mode={rotate_mode}")
    scene = empty_scene()
    try:
        res = bpy.ops.import_anim.bvh(filepath=str(path), rotate_mode=rotate_mode, **BVH_SETTINGS)
    except RuntimeError as exc:  # the operator reports its error this way
        rep.add("import_anim.bvh", "FINISHED", _first_line(exc), False)
        return rep
    arms = [o for o in scene.objects if o.type == "ARMATURE"]
    rep.add("import_anim.bvh", "FINISHED", ",".join(res), res == {"FINISHED"})
    rep.add("armature objects", 1, len(arms), len(arms) == 1)
    if len(arms) != 1:
        return rep
    arm = arms[0]
    bones = arm.data.bones
    rep.add("bones (End Sites are not bones)", len(ref.names), len(bones),
            len(bones) == len(ref.names))
    names_ok = set(bones.keys()) == set(ref.names)
    rep.add("bone names", "our joint names", "same" if names_ok else "differ", names_ok)
    if not names_ok:
        return rep
    bad = [b.name for b in bones if (b.parent.name if b.parent else None) != ref.parents[b.name]]
    rep.add("bone parents", "our skeleton", "same" if not bad else f"differ: {bad[:3]}", not bad)
    fps = scene.render.fps / scene.render.fps_base
    rep.add("scene fps (Update Scene FPS)", ref.fps, round(fps, 6), abs(fps - ref.fps) < 1e-6)
    act = arm.animation_data.action if arm.animation_data else None
    lo, hi = keyframe_range(act) if act else (math.nan, math.nan)
    n_keys = int(round(hi - lo)) + 1 if act else 0
    rep.add("action keyframes (frames 1..N)", f"1..{ref.n_frames}", f"{lo:g}..{hi:g}",
            (lo, hi) == (1.0, float(ref.n_frames)))
    rep.add("frame count", ref.n_frames, n_keys, n_keys == ref.n_frames)
    rep.add("scene range (info: importer only extends)", "-",
            f"{scene.frame_start}..{scene.frame_end}", True)
    mw = arm.matrix_world
    pose = arm.pose.bones
    compare_positions(rep, ref, tol_mm, frame_of=lambda i: 1 + i,
                      world=lambda name: tuple(mw @ pose[name].head))
    return rep


def check_glb(path: Path, ref: Reference, tol_mm: float, scene_fps: int | None = None) -> Report:
    """``scene_fps``: the scene's frame rate at import (default: the clip's, as documented)."""
    import bpy

    rep = Report(path)
    scene = empty_scene()
    scene.render.fps, scene.render.fps_base = scene_fps or round(ref.fps), 1.0
    try:
        res = bpy.ops.import_scene.gltf(filepath=str(path))
    except RuntimeError as exc:
        rep.add("import_scene.gltf", "FINISHED", _first_line(exc), False)
        return rep
    rep.add("import_scene.gltf", "FINISHED", ",".join(res), res == {"FINISHED"})
    objs = {o.name: o for o in scene.objects}
    rep.add("node objects", len(ref.names), len(objs), len(objs) == len(ref.names))
    names_ok = set(objs) == set(ref.names)
    rep.add("object names", "our joint names", "same" if names_ok else "differ", names_ok)
    if not names_ok:
        return rep
    bad = [n for n, o in objs.items() if (o.parent.name if o.parent else None) != ref.parents[n]]
    rep.add("object parents", "our skeleton", "same" if not bad else f"differ: {bad[:3]}", not bad)
    acts = {o.animation_data.action for o in objs.values()
            if o.animation_data and o.animation_data.action}
    lo, hi = math.inf, -math.inf
    for a in acts:
        a_lo, a_hi = keyframe_range(a)
        lo, hi = min(lo, a_lo), max(hi, a_hi)
    n_keys = int(round(hi - lo)) + 1 if acts else 0
    rep.add(f"action keyframes at scene {scene.render.fps} fps (0..N-1)", f"0..{ref.n_frames - 1}",
            f"{lo:.4f}..{hi:.4f}", acts != set() and abs(lo) < 1e-3
            and abs(hi - (ref.n_frames - 1)) < 1e-3)
    rep.add("frame count", ref.n_frames, n_keys, n_keys == ref.n_frames)
    compare_positions(rep, ref, tol_mm, frame_of=lambda i: i,
                      world=lambda name: tuple(objs[name].matrix_world.translation))
    return rep


def render_still(glb: Path, ref: Reference, out: Path, size: int = 360) -> str:
    """Workbench still of a glTF import at the frame where the right wrist is highest.

    The 8 mm joint markers are too small to see at this size, so bones are drawn as a thin
    curve between each joint and its parent (scene-only, nothing is written back).
    """
    import bpy

    scene = empty_scene()
    scene.render.fps = round(ref.fps)
    bpy.ops.import_scene.gltf(filepath=str(glb))
    wi = ref.names.index(WRIST)
    frame = max(range(ref.n_frames), key=lambda i: ref.positions[i][wi][2])
    scene.frame_set(frame)
    objs = {o.name: o for o in scene.objects}
    curve = bpy.data.curves.new("bones", "CURVE")
    curve.dimensions, curve.bevel_depth = "3D", 0.012
    for name, parent in ref.parents.items():
        if parent is None:
            continue
        sp = curve.splines.new("POLY")
        sp.points.add(1)
        for pt, nm in zip(sp.points, (parent, name), strict=True):
            pt.co = (*objs[nm].matrix_world.translation, 1.0)
    scene.collection.objects.link(bpy.data.objects.new("bones", curve))
    cam = bpy.data.objects.new("cam", bpy.data.cameras.new("cam"))
    cam.data.type, cam.data.ortho_scale = "ORTHO", 1.25
    cam.location, cam.rotation_euler = (0.0, -3.0, 0.4), (math.pi / 2, 0.0, 0.0)  # front view
    scene.collection.objects.link(cam)
    scene.camera = cam
    scene.render.engine = "BLENDER_WORKBENCH"
    scene.world = bpy.data.worlds.new("bg")
    scene.world.color = (0.8, 0.8, 0.8)
    scene.display.shading.light = "STUDIO"
    scene.display.shading.color_type = "SINGLE"
    scene.display.shading.single_color = (0.1, 0.25, 0.6)
    scene.render.resolution_x = scene.render.resolution_y = size
    scene.render.image_settings.file_format = "PNG"
    scene.render.image_settings.color_mode = "RGB"
    scene.render.image_settings.compression = 100
    scene.render.filepath = str(out)
    bpy.ops.render.render(write_still=True)
    return f"frame {frame}"


# ----------------------------------------------------------------------------- main


def print_report(rep: Report) -> None:
    w = [max(len(r[k]) for r in rep.rows) for k in range(3)]
    w = [max(w[0], 5), max(w[1], 4), max(w[2], 7)]
    print(f"\n{rep.file}" + (f"  [{rep.label}]" if rep.label else ""))
    print(f"  {'check':<{w[0]}}  {'ours':<{w[1]}}  {'Blender':<{w[2]}}  result")
    for check, ours, theirs, ok in rep.rows:
        print(f"  {check:<{w[0]}}  {ours:<{w[1]}}  {theirs:<{w[2]}}  {'OK' if ok else 'FAIL'}")


def group_files(paths: list[Path]) -> dict[str, dict[str, Path]]:
    """{stem: {suffix: path}}; exits 2 on unknown suffixes, missing files or a missing .json."""
    groups: dict[str, dict[str, Path]] = {}
    for p in paths:
        if p.suffix.lower() not in (".json", ".bvh", ".glb"):
            raise SystemExit(f"error: {p}: expected a .json, .bvh or .glb file")
        if not p.is_file():
            raise SystemExit(f"error: {p}: no such file")
        groups.setdefault(p.stem, {})[p.suffix.lower()] = p
    for stem, g in groups.items():
        if ".json" not in g:
            raise SystemExit(f"error: {stem}: no {stem}.json given (the reference positions)")
        if len(g) == 1:
            raise SystemExit(f"error: {stem}: give {stem}.bvh and/or {stem}.glb to check")
    return groups


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("files", nargs="+", type=Path, help=".json + .bvh / .glb files, by stem")
    ap.add_argument("--tol-mm", type=float, default=1.0, help="position tolerance (mm)")
    ap.add_argument("--project-python", type=Path, default=REPO / ".venv/bin/python",
                    help="python of the project venv, to read the JSON with read_json")
    ap.add_argument("--bvh-rotation", nargs="+", default=list(BVH_ROTATE_MODES),
                    choices=["NATIVE", "QUATERNION", "XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX"],
                    help="BVH importer Rotation setting(s) to check [default: QUATERNION]")
    ap.add_argument("--gltf-scene-fps", type=int,
                    help="scene frame rate before the glTF import (default: the clip's; try 24,"
                         " Blender's default, to see the timing go wrong)")
    ap.add_argument("--render", type=Path, help="also render a workbench still (PNG)")
    args = ap.parse_args(argv)
    try:
        import bpy
    except ImportError:
        print("error: no bpy here; run with the Blender venv's python (see the top of this file)",
              file=sys.stderr)
        return 2
    groups = group_files(args.files)
    print(f"Blender {bpy.app.version_string}, tolerance {args.tol_mm} mm, "
          f"BVH settings {BVH_SETTINGS}")
    reports: list[Report] = []
    first_glb: tuple[Path, Reference] | None = None
    for _stem, g in sorted(groups.items()):
        ref = load_reference(g[".json"], args.project_python)
        if ".bvh" in g:
            for mode in args.bvh_rotation:
                reports.append(check_bvh(g[".bvh"], ref, args.tol_mm, mode))
        if ".glb" in g:
            reports.append(check_glb(g[".glb"], ref, args.tol_mm, args.gltf_scene_fps))
            first_glb = first_glb or (g[".glb"], ref)
    for rep in reports:
        print_report(rep)
    failed = [f"{r.file.name}" + (f" [{r.label}]" if r.label else "") for r in reports
              if not r.ok]
    if args.render and first_glb:
        at = render_still(first_glb[0], first_glb[1], args.render.resolve())
        print(f"\nrendered {args.render} ({first_glb[0].name}, {at})")
    print(f"\n{len(reports) - len(failed)}/{len(reports)} imports OK"
          + (f"; FAILED: {', '.join(failed)}" if failed else ""))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
