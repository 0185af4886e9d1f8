"""The agent's upper-body skeleton: joint hierarchy, rest offsets and finger flexion axes.

World frame (everywhere in gesturelab): metres, origin at the pelvis root, y up, the agent faces +z,
+x is the agent's left (so the right arm lives at negative x). Rest pose: upright torso, arms
hanging straight down, palms facing the thighs, fingers extended. Offsets use the GRETA engine's
shoulder positions and arm segment lengths (docs/reference.md, "Gesture space").

Convention (as in BVH): a joint's global rotation is ``R_parent @ R_local`` and its global position
is ``p_parent + R_parent @ offset``; the root's position is animated separately.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

UPPER_ARM_LENGTH = 0.303  # m, engine value
FOREARM_LENGTH = 0.270  # m, engine value
SOLAR_PLEXUS = (0.0, 0.20, 0.0)  # m above the pelvis root (engine: 20 cm)
RIGHT_SHOULDER = (-0.191, 0.617, -0.060)  # m, relative to the pelvis root (engine)
LEFT_SHOULDER = (0.203, 0.616, -0.066)

FINGERS: tuple[str, ...] = ("thumb", "index", "middle", "ring", "pinky")
# 15 finger joints per hand, in this order everywhere (hands.py poses, Animation.fingers).
FINGER_JOINTS: tuple[str, ...] = tuple(f"{f}{i}" for f in FINGERS for i in (1, 2, 3))


@dataclass(frozen=True)
class Joint:
    name: str
    parent: str | None
    offset: tuple[float, float, float]  # m, in the parent's frame at rest
    # Finger joints only: unit axis (parent frame at rest) about which positive flexion curls the
    # finger toward the palm, and the flexion (rad) of that joint in a full fist.
    flex_axis: tuple[float, float, float] | None = None
    fist_flexion: float = 0.0


def _hand_joints(side: str) -> list[Joint]:
    """Finger chains hanging from the wrist; the palm faces the body's midline at rest."""
    s = "r" if side == "right" else "l"
    mirror = 1.0 if side == "right" else -1.0  # right palm normal points +x (toward the body)
    # Rest: hand hangs down (-y); index toward the front (+z); palm normal = mirror * +x.
    # Curling the fingers toward the palm rotates -y toward mirror*x: about +z for the right hand.
    flex = (0.0, 0.0, mirror * 1.0)
    knuckles = {"index": 0.030, "middle": 0.010, "ring": -0.010, "pinky": -0.028}
    lengths = {
        "index": (0.040, 0.025, 0.020),
        "middle": (0.045, 0.028, 0.021),
        "ring": (0.042, 0.026, 0.020),
        "pinky": (0.033, 0.019, 0.017),
    }
    fist = (1.45, 1.65, 1.10)  # MCP, PIP, DIP flexion in a fist, rad
    joints: list[Joint] = []
    for finger, z in knuckles.items():
        l1, l2, l3 = lengths[finger]
        joints.append(Joint(f"{s}_{finger}1", f"{s}_wrist", (mirror * 0.005, -0.090, z), flex, fist[0]))
        joints.append(Joint(f"{s}_{finger}2", f"{s}_{finger}1", (0.0, -l1, 0.0), flex, fist[1]))
        joints.append(Joint(f"{s}_{finger}3", f"{s}_{finger}2", (0.0, -l2, 0.0), flex, fist[2]))
        del l3
    # Thumb: from the base of the palm, pointing down and forward; it flexes across the palm
    # about an axis tilted between the finger axis and the forward axis.
    t_axis = np.array([0.0, 0.45, mirror * 1.0])
    t_axis /= np.linalg.norm(t_axis)
    ta = (float(t_axis[0]), float(t_axis[1]), float(t_axis[2]))
    joints.insert(0, Joint(f"{s}_thumb3", f"{s}_thumb2", (0.0, -0.030, 0.012), ta, 0.9))
    joints.insert(0, Joint(f"{s}_thumb2", f"{s}_thumb1", (0.0, -0.032, 0.014), ta, 0.8))
    joints.insert(0, Joint(f"{s}_thumb1", f"{s}_wrist", (mirror * 0.012, -0.028, 0.030), ta, 0.7))
    return joints


def _body_joints() -> list[Joint]:
    chest = (0.0, 0.45, -0.05)
    rs = (RIGHT_SHOULDER[0] - chest[0], RIGHT_SHOULDER[1] - chest[1], RIGHT_SHOULDER[2] - chest[2])
    ls = (LEFT_SHOULDER[0] - chest[0], LEFT_SHOULDER[1] - chest[1], LEFT_SHOULDER[2] - chest[2])
    return [
        Joint("pelvis", None, (0.0, 0.0, 0.0)),
        Joint("spine", "pelvis", SOLAR_PLEXUS),
        Joint("chest", "spine", (0.0, chest[1] - SOLAR_PLEXUS[1], chest[2])),
        Joint("neck", "chest", (0.0, 0.21, -0.01)),
        Joint("head", "neck", (0.0, 0.09, 0.02)),
        Joint("r_shoulder", "chest", rs),
        Joint("r_elbow", "r_shoulder", (0.0, -UPPER_ARM_LENGTH, 0.0)),
        Joint("r_wrist", "r_elbow", (0.0, -FOREARM_LENGTH, 0.0)),
        Joint("l_shoulder", "chest", ls),
        Joint("l_elbow", "l_shoulder", (0.0, -UPPER_ARM_LENGTH, 0.0)),
        Joint("l_wrist", "l_elbow", (0.0, -FOREARM_LENGTH, 0.0)),
    ]


@dataclass(frozen=True)
class Skeleton:
    """An ordered joint list in which every parent precedes its children."""

    joints: tuple[Joint, ...]

    @cached_property
    def names(self) -> tuple[str, ...]:
        return tuple(j.name for j in self.joints)

    @cached_property
    def index(self) -> dict[str, int]:
        return {n: i for i, n in enumerate(self.names)}

    @cached_property
    def parents(self) -> np.ndarray:
        """Parent index per joint, -1 for the root."""
        return np.array([-1 if j.parent is None else self.index[j.parent] for j in self.joints])

    @cached_property
    def offsets(self) -> np.ndarray:
        return np.array([j.offset for j in self.joints], dtype=float)

    def __len__(self) -> int:
        return len(self.joints)

    def __getitem__(self, name: str) -> Joint:
        try:
            return self.joints[self.index[name]]
        except KeyError:
            raise KeyError(f"unknown joint {name!r}; joints: {', '.join(self.names)}") from None

    def finger_joint_names(self, side: str) -> tuple[str, ...]:
        """The 15 finger joints of one hand in FINGER_JOINTS order."""
        s = {"right": "r", "left": "l"}[side]
        return tuple(f"{s}_{j}" for j in FINGER_JOINTS)

    def rest_positions(self) -> np.ndarray:
        """(J, 3) global joint positions of the rest pose (all local rotations identity)."""
        pos = np.zeros((len(self), 3))
        for i, p in enumerate(self.parents):
            pos[i] = self.offsets[i] if p < 0 else pos[p] + self.offsets[i]
        return pos


def default_skeleton() -> Skeleton:
    """The GRETA-proportioned mannequin skeleton every gesturelab animation uses."""
    return _DEFAULT


_DEFAULT = Skeleton(tuple(_body_joints() + _hand_joints("right") + _hand_joints("left")))
