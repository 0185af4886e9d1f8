"""Motion sources and design snippets for the stimuli tests (imported via conftest's sys.path).

``arm_synth`` is not a mock of synthesis: it produces real ``Animation`` objects on the real
skeleton (the interface the renderer consumes) whose right arm rises further with spc and whose
clip is longer for low tmp, so build, cache and check behaviour can be tested independently of the
gesture planner. The smoke-design test uses the real synthesis package.
"""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np

from synthesis import Animation
from synthesis.skeleton import default_skeleton


def rot_z(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rot_axis(axis: tuple[float, float, float], angle: float) -> np.ndarray:
    a = np.asarray(axis, dtype=float)
    a /= np.linalg.norm(a)
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k


def pose_animation(n: int = 3, joint_angles: dict[str, np.ndarray] | None = None,
                   fist: str | None = None) -> Animation:
    """``n`` frames of one pose: local rotations per joint name, optional fist on one hand."""
    skel = default_skeleton()
    rot = np.broadcast_to(np.eye(3), (n, len(skel), 3, 3)).copy()
    for name, r in (joint_angles or {}).items():
        rot[:, skel.index[name]] = r
    if fist:
        for jn in skel.finger_joint_names(fist):
            j = skel[jn]
            rot[:, skel.index[jn]] = rot_axis(j.flex_axis, j.fist_flexion)
    return Animation(rotations=rot, root_positions=np.zeros((n, 3)))


def arm_synth(design, spec) -> Animation:  # noqa: ANN001 - build_stimuli's synthesizer hook
    """Right arm raised forward-sideways by (0.8 + 0.5 spc) rad; slower (longer) for low tmp."""
    v = spec.values()
    skel = default_skeleton()
    n = int(20 - 6 * v["tmp"]) if v["oac"] > 0 else 6
    amp = (0.8 + 0.5 * v["spc"]) if v["oac"] > 0 else 0.0
    phase = np.sin(np.linspace(0.0, np.pi, n))
    rot = np.broadcast_to(np.eye(3), (n, len(skel), 3, 3)).copy()
    for t in range(n):
        rot[t, skel.index["r_shoulder"]] = rot_z(-amp * phase[t]) @ rot_axis((1, 0, 0),
                                                                              -0.6 * phase[t])
    return Animation(rotations=rot, root_positions=np.zeros((n, 3)), fps=design.render.fps)


def write_design(path: Path, body: str) -> Path:
    path.write_text(textwrap.dedent(body).lstrip(), encoding="utf-8")
    return path


TINY = """
name = "tiny"
seed = 3
dimensions = ["spc", "tmp"]
magnitudes = [1.0]
catch_per_base = 1
practice = 1

[render]
width = 96
height = 72
lead_in_s = 0.0
tail_s = 0.08

[checks]
tolerance = 10.0

[[bases]]
id = "g1"
gesture = "{gesture}"
"""
