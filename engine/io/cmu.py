"""From a BVH skeleton (the CMU mocap one above all) to SMPL-X joints.

``bvh_to_motion`` runs forward kinematics (``bvh.world_positions``) and keeps the BVH joints
that correspond to an SMPL-X joint, by name. Names are matched case-insensitively after
dropping any ``prefix:`` (``mixamorig:Hips`` -> ``hips``). Each SMPL-X joint lists synonyms in
priority order and is resolved in the order of the table; a BVH joint is used at most once.
Two CMU conversions exist and reuse names for different joints (``Neck``, ``LeftShoulder``), so
the order matters: in 01_01/12_01 ``LeftShoulder`` is the collar and ``LeftArm`` the shoulder;
in 131_* ``LeftCollar`` is the collar and ``LeftShoulder`` the shoulder.

=========================  ================================  ===================================
SMPL-X joint (id)          01_01 / 12_01 conversion           131_* conversion
=========================  ================================  ===================================
pelvis (0)                 Hips                               Hips
left_hip / right_hip (1/2) LeftUpLeg / RightUpLeg             LeftHip / RightHip
left_knee / right (4/5)    LeftLeg / RightLeg                 LeftKnee / RightKnee
left_ankle / right (7/8)   LeftFoot / RightFoot               LeftAnkle / RightAnkle
left_foot / right (10/11)  LeftToeBase / RightToeBase         LeftToe / RightToe
spine1 (3)                 Spine                              Chest
spine3 (9)                 Spine1                             Chest2
neck (12)                  Neck1                              Neck
head (15)                  Head                               Head
left/right_collar (13/14)  LeftShoulder / RightShoulder       LeftCollar / RightCollar
left/right_shoulder(16/17) LeftArm / RightArm                 LeftShoulder / RightShoulder
left/right_elbow (18/19)   LeftForeArm / RightForeArm         LeftElbow / RightElbow
left/right_wrist (20/21)   LeftHand / RightHand               LeftWrist / RightWrist
left/right_middle1 (28/43) LeftHandIndex1 (12_01) or          LFingers / RFingers
                           LFingers (01_01), right alike
=========================  ================================  ===================================

Not mapped (no SMPL-X counterpart, or a zero-length helper bone at the same place as its
parent): LHipJoint/RHipJoint, LowerBack/lowerback, Neck (01/12) / lowerneck (131),
LeftFingerBase / lhand, LThumb/RThumb (at the wrist in these files), the End Sites.
SMPL-X spine2 (6), jaw, eyes and the other finger joints have no CMU counterpart.
``*_middle1`` is approximate: CMU's single "finger" bone starts about 4 cm past the wrist,
SMPL-X's middle knuckle about 10 cm. Mixamo names (Spine/Spine1/Spine2, LeftArm, ...) map too.

Axes: the CMU files are Y-up and the character's rest pose faces +Z with its left side
towards +X (LeftUpLeg's OFFSET has x > 0, the toes' OFFSET z > 0) — the SMPL-X convention,
so no rotation is applied. The floor is y = 0: in contact the toe joints (the ball of the
foot; the toe End Site is not kept) sit 3-6 cm above it (5th percentile of the lowest joint per
frame: 01_01 6.0, 12_01 3.2, 131_01 4.0, 131_03 5.7 cm). With the CMU scale the head joint
stands 1.31-1.44 m high (median over each clip). Frame 0 of 01_01 and 12_01 is an
added T-pose (all rotations whole degrees, the root where frame 1 has it); it is kept and
recorded as ``meta['tpose_frames'] = [0]``.
"""

from __future__ import annotations

import numpy as np

from motionscope.engine.io.bvh import CMU_SCALE, BVHData, world_positions
from motionscope.engine.io.errors import MotionFormatError
from motionscope.engine.motion import Motion
from motionscope.engine.skeleton import JOINT_ID

#: (SMPL-X joint name, BVH name synonyms in priority order), resolved top to bottom.
BVH_TO_SMPLX_SYNONYMS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("pelvis", ("hips", "pelvis")),
    ("left_hip", ("leftupleg", "lefthip", "leftthigh")),
    ("right_hip", ("rightupleg", "righthip", "rightthigh")),
    ("left_knee", ("leftleg", "leftknee", "leftshin")),
    ("right_knee", ("rightleg", "rightknee", "rightshin")),
    ("left_ankle", ("leftfoot", "leftankle")),
    ("right_ankle", ("rightfoot", "rightankle")),
    ("left_foot", ("lefttoebase", "lefttoe")),
    ("right_foot", ("righttoebase", "righttoe")),
    ("spine3", ("spine2", "spine1", "chest2")),
    ("spine2", ("spine1",)),
    ("spine1", ("spine", "chest")),
    ("neck", ("neck1", "neck")),
    ("head", ("head",)),
    ("left_collar", ("leftcollar", "leftshoulder")),
    ("right_collar", ("rightcollar", "rightshoulder")),
    ("left_shoulder", ("leftarm", "leftshoulder", "leftupperarm")),
    ("right_shoulder", ("rightarm", "rightshoulder", "rightupperarm")),
    ("left_elbow", ("leftforearm", "leftelbow", "leftlowerarm")),
    ("right_elbow", ("rightforearm", "rightelbow", "rightlowerarm")),
    ("left_wrist", ("lefthand", "leftwrist")),
    ("right_wrist", ("righthand", "rightwrist")),
    ("left_middle1", ("lefthandindex1", "lfingers")),
    ("right_middle1", ("righthandindex1", "rfingers")),
)


def _normalise(name: str) -> str:
    return name.rsplit(":", 1)[-1].lower()


def smplx_mapping(names: list[str]) -> list[tuple[int, int]]:
    """[(SMPL-X joint id, BVH joint index)], sorted by SMPL-X id, for the BVH ``names``."""
    index: dict[str, int] = {}
    for i, name in enumerate(names):
        index.setdefault(_normalise(name), i)
    used: set[int] = set()
    pairs = []
    for smplx_name, synonyms in BVH_TO_SMPLX_SYNONYMS:
        for syn in synonyms:
            i = index.get(syn)
            if i is not None and i not in used:
                used.add(i)
                pairs.append((JOINT_ID[smplx_name], i))
                break
    return sorted(pairs)


def added_tpose_frames(bvh: BVHData) -> list[int]:
    """[0] when frame 0 is CMU's added T-pose: every rotation channel a whole number of
    degrees, frame 1 not, and the root position channels equal to frame 1's. Else []."""
    if bvh.num_frames < 2:
        return []
    rot_cols, pos_cols = [], []
    for chans, cols in zip(bvh.channels, bvh.channel_columns(), strict=False):
        for name, col in zip(chans, cols, strict=False):
            (rot_cols if name.endswith("rotation") else pos_cols).append(col)
    if not rot_cols:
        return []
    f0, f1 = bvh.values[0], bvh.values[1]
    whole = lambda v: np.all(np.abs(v - np.round(v)) < 1e-9)
    if whole(f0[rot_cols]) and not whole(f1[rot_cols]) and np.allclose(f0[pos_cols], f1[pos_cols], atol=1e-6):
        return [0]
    return []


def bvh_to_motion(bvh: BVHData, path: str, scale: float = CMU_SCALE, fps: float | None = None) -> Motion:
    """A Motion with ``joints`` (T, K, 3) metres at the SMPL-X ids the BVH names map to.

    ``fps`` overrides the file's Frame Time. ``meta``: source, skeleton ('cmu' when the names
    are CMU's), ``bvh_joint_names`` (the BVH joint of each column), ``bvh_unmapped``,
    ``bvh_scale``, ``tpose_frames``.
    """
    pairs = smplx_mapping(bvh.names)
    if not pairs:
        raise MotionFormatError(
            path,
            "no BVH joint name maps to an SMPL-X joint (joints: "
            f"{', '.join(bvh.names[:8])}{', ...' if len(bvh.names) > 8 else ''})",
        )
    positions, _ = world_positions(bvh, scale=scale, path=path)
    ids = [p[0] for p in pairs]
    cols = [p[1] for p in pairs]
    mapped = {c for c in cols}
    lower = {_normalise(n) for n in bvh.names}
    meta = {
        "source": path,
        "skeleton": "cmu" if {"hips", "lhipjoint", "rhipjoint"} <= lower else "bvh",
        "bvh_joint_names": [bvh.names[c] for c in cols],
        "bvh_unmapped": [n for i, n in enumerate(bvh.names) if i not in mapped],
        "bvh_scale": float(scale),
        "tpose_frames": added_tpose_frames(bvh),
    }
    return Motion(
        fps=bvh.fps if fps is None else fps,
        joints=positions[:, cols].astype(np.float32),
        joint_ids=tuple(ids),
        meta=meta,
    )
