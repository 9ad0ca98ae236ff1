"""The procedural body's skeleton: all 55 SMPL-X rest joints and the bone segments that skin it.

Positions are relative to the pelvis, metres, Y up, the body facing +Z, the subject's left
on +X (SMPL-X convention). The published joints in ``skeleton.SMPLX_NEUTRAL_REST_JOINTS``
(body, eyes, index1 and ring1 of each hand) are taken from there unchanged; the others
(jaw, the remaining finger joints, thumbs) are placed here with ordinary adult proportions:

- jaw: 2 cm below and 2.7 cm in front of the head joint, at the temporomandibular joint;
- fingers point along +X on the left hand (T-pose, palm down), spread by about 3 degrees
  between neighbours, phalanx lengths index 36/24/22 mm, middle 40/27/23, ring 38/26/22,
  pinky 29/20/19 (the last number is joint 3 to the finger tip);
- thumb1 sits 3.0 cm out, 1.8 cm down and 3.0 cm forward of the wrist, the thumb pointing
  out-forward-down with phalanges 30/26/22 mm;
- the right hand mirrors the left about x = 0, anchored at the published right wrist,
  index1 and ring1.

The sole of both feet lies on ``FLOOR_Y`` (1.0 m below the pelvis); the top of the head is
about 0.82 m above the pelvis, so the body is about 1.82 m tall.
"""

from __future__ import annotations

import numpy as np

from motionscope.engine.skeleton import (
    JOINT_ID,
    NUM_JOINTS,
    SMPLX_JOINT_NAMES,
    SMPLX_NEUTRAL_REST_JOINTS,
    SMPLX_PARENTS,
)

#: Height of the floor (the soles) relative to the pelvis, metres.
FLOOR_Y = -1.0

# Left-hand finger geometry relative to the left wrist (metres).
_FINGER_BASE_OFFSET = {  # finger1 joint minus wrist; index and ring come from the table
    "middle": (0.108, -0.006, -0.004),
    "pinky": (0.092, -0.012, -0.050),
}
_FINGER_DIRECTION = {  # unit-ish pointing direction of each finger (normalised below)
    "index": (1.0, -0.05, 0.05),
    "middle": (1.0, -0.05, 0.0),
    "ring": (1.0, -0.05, -0.05),
    "pinky": (1.0, -0.05, -0.10),
    "thumb": (0.78, -0.25, 0.58),
}
#: Phalanx lengths: joint1->2, joint2->3, joint3->tip (metres).
FINGER_LENGTHS = {
    "index": (0.036, 0.024, 0.022),
    "middle": (0.040, 0.027, 0.023),
    "ring": (0.038, 0.026, 0.022),
    "pinky": (0.029, 0.020, 0.019),
    "thumb": (0.030, 0.026, 0.022),
}
_THUMB1_OFFSET = (0.030, -0.018, 0.030)
FINGERS = ("index", "middle", "pinky", "ring", "thumb")  # SMPL-X joint order within a hand


def _unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v)


def _mirror(v) -> np.ndarray:
    return np.asarray(v, dtype=np.float64) * np.array([-1.0, 1.0, 1.0])


def finger_direction(side: str, finger: str) -> np.ndarray:
    """Unit pointing direction of a finger in the rest pose ('left'/'right')."""
    d = _unit(_FINGER_DIRECTION[finger])
    return d if side == "left" else _mirror(d)


def finger_tip(joints: np.ndarray, side: str, finger: str) -> np.ndarray:
    """Tip of a finger (beyond joint 3) in the rest pose, from the (55, 3) joints."""
    j3 = joints[JOINT_ID[f"{side}_{finger}3"]]
    return j3 + finger_direction(side, finger) * FINGER_LENGTHS[finger][2]


def rest_joints() -> np.ndarray:
    """(55, 3) float64 rest joint positions relative to the pelvis, metres."""
    j = np.full((NUM_JOINTS, 3), np.nan)
    for jid, xyz in SMPLX_NEUTRAL_REST_JOINTS.items():
        j[jid] = xyz
    head = j[JOINT_ID["head"]]
    j[JOINT_ID["jaw"]] = head + np.array([-0.013, -0.020, 0.027])  # on the midline
    for side in ("left", "right"):
        wrist = j[JOINT_ID[f"{side}_wrist"]]
        mirror = (lambda v: np.asarray(v, dtype=np.float64)) if side == "left" else _mirror
        for finger in FINGERS:
            name1 = f"{side}_{finger}1"
            if finger in ("middle", "pinky"):
                j[JOINT_ID[name1]] = wrist + mirror(_FINGER_BASE_OFFSET[finger])
            elif finger == "thumb":
                j[JOINT_ID[name1]] = wrist + mirror(_THUMB1_OFFSET)
            # index1 and ring1 are published
            d = finger_direction(side, finger)
            l12, l23, _ = FINGER_LENGTHS[finger]
            j[JOINT_ID[f"{side}_{finger}2"]] = j[JOINT_ID[name1]] + d * l12
            j[JOINT_ID[f"{side}_{finger}3"]] = j[JOINT_ID[f"{side}_{finger}2"]] + d * l23
    assert np.all(np.isfinite(j)), "every joint must be placed"
    return j


def skin_segments(joints: np.ndarray) -> dict[int, list[tuple[np.ndarray, np.ndarray]]]:
    """For each joint id, the bone segments (start, end) whose nearby skin it moves.

    Joint j's transform rotates the body part between j and its child, so its segment
    runs from j to the child; leaves get a short segment to a tip, and the pelvis owns
    the hip line and the short stretch below it.
    """
    children: dict[int, list[int]] = {i: [] for i in range(NUM_JOINTS)}
    for c, p in enumerate(SMPLX_PARENTS):
        if p >= 0:
            children[p].append(c)
    jid = JOINT_ID
    seg: dict[int, list[tuple[np.ndarray, np.ndarray]]] = {}
    pelvis = joints[0]
    seg[0] = [(joints[jid["left_hip"]], joints[jid["right_hip"]]), (pelvis, pelvis + np.array([0.0, -0.09, 0.0]))]
    for j in range(1, NUM_JOINTS):
        name = SMPLX_JOINT_NAMES[j]
        kids = children[j]
        if name.endswith("wrist"):
            side = name.split("_")[0]
            seg[j] = [(joints[j], joints[jid[f"{side}_middle1"]] * 0.8 + joints[j] * 0.2)]
        elif name == "spine3":
            seg[j] = [(joints[j], joints[jid["neck"]])]
        elif name == "head":
            seg[j] = [(joints[j] + np.array([0.0, 0.04, 0.0]), joints[j] + np.array([0.0, 0.16, 0.0]))]
        elif name == "jaw":
            seg[j] = [(joints[j], joints[j] + np.array([0.0, -0.03, 0.065]))]
        elif "eye" in name:
            seg[j] = [(joints[j], joints[j])]
        elif name.endswith("foot"):
            seg[j] = [(joints[j], joints[j] + np.array([0.0, -0.005, 0.06]))]
        elif name.endswith("3") and any(f in name for f in FINGERS):
            side, finger = name.split("_")[0], name.split("_")[1][:-1]
            seg[j] = [(joints[j], finger_tip(joints, side, finger))]
        else:
            seg[j] = [(joints[j], joints[kids[0]])]
    return seg
