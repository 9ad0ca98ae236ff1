"""The SMPL-X kinematic tree: joint names, ids, parents, and the joint subsets the paper uses.

Every other module takes its joint ids from here. Ids follow the SMPL-X model's 55 regressed
joints: 0-21 body, 22 jaw, 23/24 eyes, 25-39 left hand, 40-54 right hand.
"""

from __future__ import annotations

import numpy as np

SMPLX_JOINT_NAMES: tuple[str, ...] = (
    "pelvis",
    "left_hip",
    "right_hip",
    "spine1",
    "left_knee",
    "right_knee",
    "spine2",
    "left_ankle",
    "right_ankle",
    "spine3",
    "left_foot",
    "right_foot",
    "neck",
    "left_collar",
    "right_collar",
    "head",
    "left_shoulder",
    "right_shoulder",
    "left_elbow",
    "right_elbow",
    "left_wrist",
    "right_wrist",
    "jaw",
    "left_eye_smplhf",
    "right_eye_smplhf",
    "left_index1",
    "left_index2",
    "left_index3",
    "left_middle1",
    "left_middle2",
    "left_middle3",
    "left_pinky1",
    "left_pinky2",
    "left_pinky3",
    "left_ring1",
    "left_ring2",
    "left_ring3",
    "left_thumb1",
    "left_thumb2",
    "left_thumb3",
    "right_index1",
    "right_index2",
    "right_index3",
    "right_middle1",
    "right_middle2",
    "right_middle3",
    "right_pinky1",
    "right_pinky2",
    "right_pinky3",
    "right_ring1",
    "right_ring2",
    "right_ring3",
    "right_thumb1",
    "right_thumb2",
    "right_thumb3",
)
NUM_JOINTS = 55
JOINT_ID: dict[str, int] = {name: i for i, name in enumerate(SMPLX_JOINT_NAMES)}

#: Parent of each of the 55 joints (-1 for the pelvis), the SMPL-X ``kintree_table[0]``.
SMPLX_PARENTS: tuple[int, ...] = (
    -1,
    0,
    0,
    0,
    1,
    2,
    3,
    4,
    5,
    6,
    7,
    8,
    9,
    9,
    9,
    12,
    13,
    14,
    16,
    17,
    18,
    19,
    15,
    15,
    15,
    20,
    25,
    26,
    20,
    28,
    29,
    20,
    31,
    32,
    20,
    34,
    35,
    20,
    37,
    38,
    21,
    40,
    41,
    21,
    43,
    44,
    21,
    46,
    47,
    21,
    49,
    50,
    21,
    52,
    53,
)

NUM_BODY_JOINTS = 21  # body_pose covers joints 1..21 (63 values)
NUM_HAND_JOINTS = 15  # per hand, 45 values
BODY_JOINTS_22: tuple[int, ...] = tuple(range(22))  # pelvis + 21 body joints; HumanML3D's 22

#: The 28 joints of the fitting loss (paper Table A1).
FIT_JOINTS_28: tuple[int, ...] = tuple(range(22)) + (23, 24, 25, 34, 40, 49)

#: Left/right mirror of every joint id, for symmetric procedural motion and augmentation.
MIRROR: tuple[int, ...] = tuple(
    JOINT_ID[n.replace("left", "@").replace("right", "left").replace("@", "right")] for n in SMPLX_JOINT_NAMES
)

FOOT_JOINTS: tuple[int, ...] = (7, 8, 10, 11)  # ankles and feet, for contact measures

#: Rest-pose joint positions of the SMPL-X neutral mean shape relative to the pelvis (metres),
#: for the joints the design notes publish. Y up, body facing +Z.
SMPLX_NEUTRAL_REST_JOINTS: dict[int, tuple[float, float, float]] = {
    0: (0.0, 0.0, 0.0),
    1: (0.056, -0.095, -0.024),
    2: (-0.058, -0.105, -0.017),
    3: (-0.001, 0.110, -0.038),
    4: (0.123, -0.491, -0.030),
    5: (-0.109, -0.485, -0.031),
    6: (0.009, 0.261, -0.034),
    7: (0.078, -0.913, -0.071),
    8: (-0.091, -0.920, -0.071),
    9: (0.000, 0.319, -0.011),
    10: (0.122, -0.974, 0.064),
    11: (-0.127, -0.980, 0.071),
    12: (-0.010, 0.485, -0.038),
    13: (0.042, 0.396, -0.016),
    14: (-0.046, 0.396, -0.019),
    15: (0.013, 0.646, -0.015),
    16: (0.183, 0.456, -0.031),
    17: (-0.177, 0.455, -0.032),
    18: (0.438, 0.380, -0.077),
    19: (-0.449, 0.409, -0.064),
    20: (0.710, 0.405, -0.077),
    21: (-0.712, 0.409, -0.076),
    23: (0.031, 0.691, 0.051),
    24: (-0.034, 0.691, 0.051),
    25: (0.816, 0.397, -0.056),
    34: (0.812, 0.396, -0.106),
    40: (-0.818, 0.397, -0.056),
    49: (-0.814, 0.396, -0.106),
}

#: Where the real SMPL-X neutral model's rest pelvis sits relative to the model origin (m).
SMPLX_NEUTRAL_PELVIS_SHIFT: tuple[float, float, float] = (0.001, -0.367, 0.013)


def parents_array() -> np.ndarray:
    """(55,) int64 parent ids, -1 for the root."""
    return np.asarray(SMPLX_PARENTS, dtype=np.int64)


def bones(
    parents: np.ndarray | tuple[int, ...] = SMPLX_PARENTS, joints: tuple[int, ...] | None = None
) -> list[tuple[int, int]]:
    """(parent, child) pairs of the tree, optionally restricted to a joint subset."""
    keep = set(range(len(parents))) if joints is None else set(joints)
    return [(int(p), j) for j, p in enumerate(parents) if p >= 0 and j in keep and p in keep]
