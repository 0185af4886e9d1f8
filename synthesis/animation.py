"""The result of synthesis: joint rotations over time on the shared skeleton, plus what was realised.

An :class:`Animation` is the single hand-over point from synthesis to everything downstream
(features, exports, the renderer). It stores only what cannot be derived (root positions and local
joint rotations per frame); global positions, frames and hand closure are computed on demand and
cached, so the object stays immutable and cheap to pass between processes.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from .skeleton import Skeleton, default_skeleton

DEFAULT_FPS = 25.0  # MPEG-4 rate used by GRETA (docs/reference.md, "Output")


@dataclass(frozen=True)
class RealisedGesture:
    """One gesture as it was actually performed (after oac filtering and stroke expansion)."""

    lexeme: str
    category: str
    side: str  # right | left | both
    strokes: int  # number of strokes performed (1 + repetitions)
    # BML sync-point times in seconds: start, ready, stroke_start, stroke, stroke_end, relax, end.
    phase_times: Mapping[str, float]
    stroke_ends: tuple[float, ...] = ()  # time of every stroke end, repetitions included
    tag_id: str | None = None  # the communicative-function tag it realises, if any
    expressivity: Mapping[str, float] = field(default_factory=dict)  # values in force

    def as_dict(self) -> dict[str, Any]:
        return {
            "lexeme": self.lexeme,
            "category": self.category,
            "side": self.side,
            "strokes": self.strokes,
            "phase_times": dict(self.phase_times),
            "stroke_ends": list(self.stroke_ends),
            "tag_id": self.tag_id,
            "expressivity": dict(self.expressivity),
        }


@dataclass(frozen=True, eq=False)
class Animation:
    """Frames of the skeleton sampled at ``fps``.

    ``rotations[t, j]`` is joint j's local 3x3 rotation at frame t (BVH convention: global =
    parent global @ local); ``root_positions[t]`` the pelvis position in the world frame (metres).
    """

    rotations: np.ndarray  # (N, J, 3, 3)
    root_positions: np.ndarray  # (N, 3)
    fps: float = DEFAULT_FPS
    skeleton: Skeleton = field(default_factory=default_skeleton)
    gestures: tuple[RealisedGesture, ...] = ()
    meta: Mapping[str, Any] = field(default_factory=dict)  # profile, expressivity, source, ...

    def __post_init__(self) -> None:
        rot = np.asarray(self.rotations, dtype=float)
        root = np.asarray(self.root_positions, dtype=float)
        n, j = rot.shape[0], len(self.skeleton)
        if rot.shape != (n, j, 3, 3):
            raise ValueError(f"rotations must have shape (N, {j}, 3, 3), got {rot.shape}")
        if root.shape != (n, 3):
            raise ValueError(f"root_positions must have shape ({n}, 3), got {root.shape}")
        if not (np.isfinite(rot).all() and np.isfinite(root).all()):
            raise ValueError("animation contains NaN or infinite values")
        if self.fps <= 0:
            raise ValueError(f"fps must be positive, got {self.fps}")
        rot.setflags(write=False)
        root.setflags(write=False)
        object.__setattr__(self, "rotations", rot)
        object.__setattr__(self, "root_positions", root)
        object.__setattr__(self, "meta", MappingProxyType(dict(self.meta)))

    # ----- time -----
    @property
    def n_frames(self) -> int:
        return int(self.rotations.shape[0])

    @cached_property
    def times(self) -> np.ndarray:
        """(N,) frame times in seconds, starting at 0."""
        t = np.arange(self.n_frames, dtype=float) / self.fps
        t.setflags(write=False)
        return t

    @property
    def duration(self) -> float:
        """Seconds from the first to the last frame."""
        return (self.n_frames - 1) / self.fps if self.n_frames else 0.0

    # ----- forward kinematics -----
    @cached_property
    def _global(self) -> tuple[np.ndarray, np.ndarray]:
        """(N, J, 3) global positions and (N, J, 3, 3) global rotations, vectorised over frames."""
        parents = self.skeleton.parents
        offsets = self.skeleton.offsets
        n, j = self.n_frames, len(self.skeleton)
        pos = np.empty((n, j, 3))
        rot = np.empty((n, j, 3, 3))
        for i in range(j):
            p = parents[i]
            if p < 0:
                rot[:, i] = self.rotations[:, i]
                pos[:, i] = self.root_positions + offsets[i]
            else:
                rot[:, i] = rot[:, p] @ self.rotations[:, i]
                pos[:, i] = pos[:, p] + rot[:, p] @ offsets[i]
        pos.setflags(write=False)
        rot.setflags(write=False)
        return pos, rot

    @property
    def global_positions(self) -> np.ndarray:
        """(N, J, 3) world positions of every joint, metres."""
        return self._global[0]

    @property
    def global_rotations(self) -> np.ndarray:
        """(N, J, 3, 3) world orientation of every joint's frame."""
        return self._global[1]

    def joint_positions(self, name: str) -> np.ndarray:
        """(N, 3) world position of joint ``name`` in metres (y up, agent faces +z)."""
        return self.global_positions[:, self.skeleton.index[self.skeleton[name].name]]

    def joint_rotations(self, name: str) -> np.ndarray:
        """(N, 3, 3) world orientation of joint ``name``."""
        return self.global_rotations[:, self.skeleton.index[self.skeleton[name].name]]

    # ----- hands -----
    def finger_flexion(self, side: str) -> np.ndarray:
        """(N, 15) flexion angle (rad) of each finger joint of one hand, FINGER_JOINTS order."""
        if side not in ("right", "left"):
            raise ValueError(f"side must be 'right' or 'left', got {side!r}")
        idx = [self.skeleton.index[n] for n in self.skeleton.finger_joint_names(side)]
        r = self.rotations[:, idx]
        cos = (np.trace(r, axis1=-2, axis2=-1) - 1.0) / 2.0
        return np.arccos(np.clip(cos, -1.0, 1.0))

    def hand_closure(self, side: str) -> np.ndarray:
        """(N,) 0 = open hand ... 1 = fist: mean finger flexion relative to the fist's."""
        fist = np.array(
            [self.skeleton[n].fist_flexion for n in self.skeleton.finger_joint_names(side)]
        )
        return np.clip((self.finger_flexion(side) / fist).mean(axis=1), 0.0, 1.0)

    # ----- exports (implemented in synthesis.export) -----
    def to_bvh(self, path: str | Path) -> Path:
        from .export import write_bvh

        return write_bvh(self, path)

    def to_json(self, path: str | Path) -> Path:
        from .export import write_json

        return write_json(self, path)

    def to_gltf(self, path: str | Path) -> Path:
        from .export import write_gltf

        return write_gltf(self, path)

    def to_bap(self, path: str | Path) -> Path:
        from .export import write_bap

        return write_bap(self, path)


def rest_animation(duration: float = 1.0, fps: float = DEFAULT_FPS) -> Animation:
    """The rest pose held for ``duration`` seconds (useful as a neutral clip and in tests)."""
    skel = default_skeleton()
    n = int(round(duration * fps)) + 1
    rot = np.broadcast_to(np.eye(3), (n, len(skel), 3, 3)).copy()
    return Animation(rotations=rot, root_positions=np.zeros((n, 3)), fps=fps, skeleton=skel)
