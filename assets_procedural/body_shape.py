"""Shape directions of the procedural body: each beta is one named, roughly linear change.

One unit of a beta is about one standard deviation of that measure in adults. Displacements
are defined as smooth fields over the rest surface (coordinates relative to the pelvis,
floor at ``FLOOR_Y``), masked by the skinning weights where a change belongs to one body
region; the joint regressor then moves the joints with the surface. ``SHAPE_DIRECTIONS``
lists them in beta order, see ``shape_directions``.
"""

from __future__ import annotations

import numpy as np

from motionscope.assets_procedural.body_rig import FLOOR_Y
from motionscope.engine.skeleton import JOINT_ID

#: (name, what one unit does) in beta order; the remaining columns up to 20 are zero.
SHAPE_DIRECTIONS: tuple[tuple[str, str], ...] = (
    ("height", "uniform scale about the floor point under the pelvis, +4% (about +7 cm)"),
    ("leg_length", "legs stretched between ankle and hip, +4 cm hip-to-ankle; the body above rises"),
    ("arm_length", "arms stretched between shoulder and wrist, +3 cm; hands carried out"),
    ("shoulder_width", "shoulders and arms moved outward, +2 cm per side at the arm"),
    ("girth", "limbs and trunk thickened about their bones, +8%"),
    ("torso_length", "trunk stretched between pelvis and spine3, +3 cm; chest, arms, head rise"),
    ("head_size", "head scaled about its centre, +6%"),
    ("hip_width", "legs moved outward, +1.5 cm per side, the pelvis widening with them: hip joints +2 cm apart"),
    ("hand_size", "hands scaled about the wrist, +8%"),
    ("foot_length", "feet stretched front to back about the ankle, +6%"),
)
NUM_SHAPE_COLUMNS = 20  # 10 shape + 10 expression (zero), the layout of SMPL-X's 10+10 release


def _smoothstep(x: np.ndarray, lo: float, hi: float) -> np.ndarray:
    t = np.clip((x - lo) / (hi - lo), 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def _ramp(x: np.ndarray, lo: float, hi: float) -> np.ndarray:
    return np.clip((x - lo) / (hi - lo), 0.0, 1.0)


def _weight_sum(weights: np.ndarray, names: list[str]) -> np.ndarray:
    return weights[:, [JOINT_ID[n] for n in names]].sum(axis=1)


def _bone_projection(vertices: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ab = b - a
    denom = float(ab @ ab)
    t = np.zeros(len(vertices)) if denom == 0 else np.clip((vertices - a) @ ab / denom, 0, 1)
    return a + t[:, None] * ab


def shape_directions(
    vertices: np.ndarray,
    joints: np.ndarray,
    weights: np.ndarray,
    segments: dict[int, list[tuple[np.ndarray, np.ndarray]]],
) -> np.ndarray:
    """(V, 3) rest vertices (relative to the pelvis), (55, 3) joints, (V, 55) skin weights
    -> (V, 3, 20) shapedirs, metres per unit beta."""
    v = vertices
    x, y, z = v[:, 0], v[:, 1], v[:, 2]
    side = np.sign(x)
    jy = lambda name: float(joints[JOINT_ID[name]][1])  # noqa: E731
    jx = lambda name: abs(float(joints[JOINT_ID[name]][0]))  # noqa: E731
    dirs = np.zeros((len(v), 3, NUM_SHAPE_COLUMNS))

    # 0 height: scale about the floor point below the pelvis.
    dirs[:, :, 0] = 0.04 * (v - np.array([0.0, FLOOR_Y, 0.0]))

    # 1 leg length: vertical ramp from the ankles (fixed) to the hips (+4 cm), rigid above.
    ankle_y = 0.5 * (jy("left_ankle") + jy("right_ankle"))
    hip_y = 0.5 * (jy("left_hip") + jy("right_hip"))
    dirs[:, 1, 1] = 0.04 * _ramp(y, ankle_y, hip_y)

    # 2 arm length: stretch along x between shoulder and wrist, hands carried; arm level only.
    shoulder_x = 0.5 * (jx("left_shoulder") + jx("right_shoulder"))
    wrist_x = 0.5 * (jx("left_wrist") + jx("right_wrist"))
    arm_level = _smoothstep(y, 0.15, 0.28)
    dirs[:, 0, 2] = 0.03 * side * _ramp(np.abs(x), shoulder_x, wrist_x) * arm_level

    # 3 shoulder width: outward shift ramping in from the sternum to the shoulder joint.
    # Shoulder level only: up from the chest, and not the neck and head above the shoulders.
    shoulder_level = _smoothstep(y, 0.18, 0.30) * (1.0 - _smoothstep(y, jy("neck") + 0.01, jy("neck") + 0.07))
    dirs[:, 0, 3] = 0.02 * side * _ramp(np.abs(x), 0.03, shoulder_x) * shoulder_level

    # 4 girth: push each vertex away from its bones (blended by the skin weights); head,
    # hands and feet (from the ankles down, so the soles stay on the floor) keep their size.
    # The trunk grows horizontally about the spine line (so it gets no taller); limbs about
    # their bone segments.
    trunk = [JOINT_ID[n] for n in ("pelvis", "spine1", "spine2", "spine3", "neck")]
    spine = joints[trunk]
    spine_z = np.interp(y, spine[:, 1], spine[:, 2])
    trunk_radial = np.stack([x - np.interp(y, spine[:, 1], spine[:, 0]), np.zeros_like(y), z - spine_z], 1)
    radial = np.zeros_like(v)
    for j, segs in segments.items():
        if j in trunk:
            radial += weights[:, j : j + 1] * trunk_radial
        else:
            a, b = segs[0]
            radial += weights[:, j : j + 1] * (v - _bone_projection(v, a, b))
    rigid = _weight_sum(
        weights,
        [
            "head",
            "jaw",
            "left_eye_smplhf",
            "right_eye_smplhf",
            "left_foot",
            "right_foot",
            "left_ankle",
            "right_ankle",
            "left_wrist",
            "right_wrist",
        ]
        + [n for n in JOINT_ID if n.endswith(("1", "2", "3")) and "spine" not in n],
    )
    above_ankles = _smoothstep(y, ankle_y - 0.01, ankle_y + 0.05)
    dirs[:, :, 4] = 0.08 * radial * ((1.0 - rigid) * above_ankles)[:, None]

    # 5 torso length: vertical ramp from the pelvis to spine3, rigid above (below the arms).
    dirs[:, 1, 5] = 0.03 * _ramp(y, 0.0, jy("spine3"))

    # 6 head size: scale about the head centre, head region only.
    head_mask = _weight_sum(weights, ["head", "jaw", "left_eye_smplhf", "right_eye_smplhf"])
    head_centre = joints[JOINT_ID["head"]] + np.array([0.0, 0.07, 0.0])
    dirs[:, :, 6] = 0.06 * (v - head_centre) * head_mask[:, None]

    # 7 hip width: each leg moved outward by its own skin weight; what the legs don't own
    # below the waist (the pelvis) widens with a ramp across the hips.
    left_leg = _weight_sum(weights, ["left_hip", "left_knee", "left_ankle", "left_foot"])
    right_leg = _weight_sum(weights, ["right_hip", "right_knee", "right_ankle", "right_foot"])
    pelvis_part = (1.0 - left_leg - right_leg) * (1.0 - _smoothstep(y, hip_y + 0.08, hip_y + 0.22))
    dirs[:, 0, 7] = 0.015 * (left_leg - right_leg + pelvis_part * np.clip(x / jx("left_hip"), -1.0, 1.0))

    # 8 hand size: scale about each wrist, hand region only.
    for s in ("left", "right"):
        hand = [f"{s}_wrist"] + [n for n in JOINT_ID if n.startswith(f"{s}_") and n[-1] in "123"]
        mask = _weight_sum(weights, hand) * (np.abs(x) > jx(f"{s}_wrist") - 0.03) * (side == (1 if s == "left" else -1))
        dirs[:, :, 8] += 0.08 * (v - joints[JOINT_ID[f"{s}_wrist"]]) * mask[:, None]

    # 9 foot length: stretch in z about the ankle, below the ankle only.
    for s in ("left", "right"):
        ankle = joints[JOINT_ID[f"{s}_ankle"]]
        mask = (
            _weight_sum(weights, [f"{s}_ankle", f"{s}_foot"])
            * (1.0 - _smoothstep(y, ankle[1] - 0.03, ankle[1] + 0.02))
            * (side == (1 if s == "left" else -1))
        )
        dirs[:, 2, 9] += 0.06 * (z - ankle[2]) * mask
    return dirs
