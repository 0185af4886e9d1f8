"""The gesture plan: the hand-over from the planner (what, when, where) to motion (how it moves).

The planner resolves every expressivity mapping that acts on *keys* (oac filtering, sector scaling,
swivel, Fitts timing, stroke expansion, retraction or joining, TCB parameters, how far the hand
shape blends toward fist or lax); ``synthesis.motion.animate`` turns these timed keys into frames
(TCB interpolation, IK, hand and palm posing). Everything here is in the world frame of
``synthesis.skeleton`` (metres, pelvis root origin, y up, +z forward, +x agent's left).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from .animation import RealisedGesture


@dataclass(frozen=True)
class ArmKey:
    """One key pose of one arm at one instant."""

    time: float  # s from the start of the animation; strictly increasing within an arm track
    wrist: tuple[float, float, float]  # wrist goal, m, world frame (already spc-scaled)
    swivel: float  # elbow swivel angle, rad, this arm's convention (already spc-adjusted)
    palm: str  # a vocab.PALM_ORIENTATIONS name
    hand_shape: str  # a vocab.HAND_SHAPES name
    # Blend of the finger flexion toward the fist (> 0) or toward the lax hand (< 0), in [-1, 1];
    # the planner sets 0 when the hand shape is fixed (docs/reference.md, "PWR").
    hand_blend: float = 0.0
    # Kochanek-Bartels parameters of the wrist and swivel splines at this key.
    tension: float = 0.0
    continuity: float = 0.0
    bias: float = 0.0
    # Phase this key opens: rest | preparation | pre_stroke_hold | stroke_start | stroke_end |
    # post_stroke_hold | retraction (the last key of a retraction is a rest or a joining key).
    phase: str = "rest"
    gesture_index: int | None = None  # index into GesturePlan.gestures, None for rest keys


@dataclass(frozen=True)
class GesturePlan:
    """Timed key tracks for both arms plus the gestures they realise."""

    duration: float  # s; the animation covers [0, duration]
    right: tuple[ArmKey, ...]
    left: tuple[ArmKey, ...]
    gestures: tuple[RealisedGesture, ...] = ()
    meta: Mapping[str, Any] = field(default_factory=dict)  # profile name, expressivity, source

    def track(self, arm: str) -> tuple[ArmKey, ...]:
        if arm not in ("right", "left"):
            raise ValueError(f"arm must be 'right' or 'left', got {arm!r}")
        return self.right if arm == "right" else self.left
