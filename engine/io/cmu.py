"""From a BVH skeleton to SMPL-X joints: the rig's name map, the length unit, the root, an
added T-pose; and the CMU skeletons' name table.

``bvh_to_motion`` runs forward kinematics (``bvh.world_positions``) and keeps the BVH joints
that correspond to an SMPL-X joint. Which joint is which comes from the rig, detected from the
joint names, or from the user's joint map (``rigs.py``: Character Creator, CMU and Mixamo-style
names, the ``--joint-map`` JSON format). Then, in this order:

- **Units.** ``scale`` (metres per file unit) is given, or detected from the skeleton's size:
  the length of the bones from the head joint down to each ankle (OFFSETs only, so any pose
  and any rest frame), in file units, says which of ``BVH_UNITS`` makes it a person
  (``HUMAN_HEAD_TO_ANKLE_M``, 0.7-2.6 m; SMPL-X's neutral body measures 1.59 m, the CMU takes
  23.6-24.8 units = 1.33-1.40 m, the CC rig 170.5 cm). A skeleton without a mapped head and ankle, or of a size no unit explains, is read
  in CMU units (the format's old default) and ``meta['bvh_units']`` says so.
- **Root.** The BVH format says a root's position channels replace its OFFSET (CMU roots have
  OFFSET 0, so it is moot there). Character Creator's exporter writes them as a displacement
  from the OFFSET instead (OFFSET 0 105 0 cm, Yposition ~5 cm: read as the format says, the feet
  stand 1 m below the floor). When the root has both, the OFFSET is added if that puts the
  body's lowest joint nearer the floor y = 0 and the plain reading leaves it more than 20 cm
  away (median over frames); ``meta['bvh_root_offset_added']`` records it.
- **Added T-pose.** Exporters and retargeters put a T-pose before the take: CMU's 01_01 and
  12_01 (frame 0), and the CC rig's 07_03-07_12 (frame 0) and 03_02 (frames 0-24: the arms
  held in the T-pose while the legs walk, then a snap). ``added_tpose_frames`` finds a leading
  run of frames whose arms are straight and level (``tpose_frame``) that ends in a snap (a
  joint jumping ``SNAP_M`` and 5 times the clip's median frame-to-frame motion). They are
  dropped unless ``keep_tpose``; ``meta['bvh_tpose_frames']`` lists them (file frames),
  ``meta['tpose_dropped']`` says whether they went, and ``meta['tpose_frames']`` lists the
  ones still in the motion (what ``engine.stats`` leaves out).

The CMU conversions reuse names for different joints (``Neck``, ``LeftShoulder``), so the
synonym table's order matters: in 01_01/12_01 ``LeftShoulder`` is the collar and ``LeftArm``
the shoulder; in 131_* ``LeftCollar`` is the collar and ``LeftShoulder`` the shoulder.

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
added T-pose (all rotations whole degrees, the root where frame 1 has it), dropped on read.
"""

from __future__ import annotations

import numpy as np

from motionscope.engine.io.bvh import CMU_SCALE, BVHData, world_positions
from motionscope.engine.io.errors import MotionFormatError
from motionscope.engine.io.rigs import JointMap, JointMapError, match_rig
from motionscope.engine.motion import Motion
from motionscope.engine.skeleton import JOINT_ID

#: Length units a BVH may be in: (name, metres per unit). A unit is taken when it makes the
#: head-to-ankle bone length ``HUMAN_HEAD_TO_ANKLE_M``; the ranges are disjoint.
BVH_UNITS: tuple[tuple[str, float], ...] = (
    ("metres", 1.0),
    ("CMU units", CMU_SCALE),
    ("centimetres", 0.01),
    ("millimetres", 0.001),
)
#: Head-to-ankle bone length (m) that makes a skeleton a person, from a small child to a tall
#: adult (SMPL-X's neutral body: 1.59 m).
HUMAN_HEAD_TO_ANKLE_M = (0.7, 2.6)

#: A T-pose arm: shoulder -> wrist at least this fraction of the upper arm + forearm (straight)...
TPOSE_STRAIGHT = 0.97
#: ... and within this angle (degrees) of horizontal, the two arms pointing apart.
TPOSE_LEVEL_DEG = 12.0
#: The snap that ends an added T-pose: some joint (relative to the root) moves at least this
#: far (m) in one frame, and 5 times the clip's median frame-to-frame motion.
SNAP_M = 0.15
#: An added T-pose is at most this long (s).
MAX_TPOSE_S = 2.0

_HEADS = ("head", "neck")
_ANKLES = ("left_ankle", "right_ankle", "left_knee", "right_knee")


def _tree_path_length(bvh: BVHData, a: int, b: int) -> float:
    """Sum of the OFFSET lengths on the tree path between joints a and b (file units)."""
    lengths = np.linalg.norm(bvh.offsets, axis=1)

    def up(j: int) -> list[int]:
        chain = [j]
        while bvh.parents[chain[-1]] >= 0:
            chain.append(int(bvh.parents[chain[-1]]))
        return chain

    chain_a, chain_b = up(a), up(b)
    common = next(j for j in chain_a if j in set(chain_b))
    on_path = chain_a[: chain_a.index(common)] + chain_b[: chain_b.index(common)]
    return float(lengths[on_path].sum())


def head_to_ankle_length(bvh: BVHData, pairs: list[tuple[int, int]]) -> float | None:
    """Mean bone length from the head (or neck) joint to the ankles (or knees), file units;
    None when the mapped joints include no such pair."""
    by_id = dict(pairs)
    head = next((by_id[JOINT_ID[n]] for n in _HEADS if JOINT_ID[n] in by_id), None)
    feet = [by_id[JOINT_ID[n]] for n in _ANKLES[:2] if JOINT_ID[n] in by_id]
    feet = feet or [by_id[JOINT_ID[n]] for n in _ANKLES[2:] if JOINT_ID[n] in by_id]
    if head is None or not feet:
        return None
    return float(np.mean([_tree_path_length(bvh, head, f) for f in feet]))


def detect_scale(bvh: BVHData, pairs: list[tuple[int, int]]) -> tuple[float, str]:
    """(metres per file unit, what was found) from the skeleton's head-to-ankle length."""
    length = head_to_ankle_length(bvh, pairs)
    if length is None:
        return CMU_SCALE, "CMU units (assumed: no head and ankle joints to measure)"
    lo, hi = HUMAN_HEAD_TO_ANKLE_M
    for name, metres in BVH_UNITS:
        if lo <= length * metres <= hi:
            return metres, f"{name} (detected: head to ankle {length:.4g} units)"
    return CMU_SCALE, f"CMU units (assumed: head to ankle {length:.4g} units fits no unit)"


def _root_offset_shift(bvh: BVHData, positions: np.ndarray, scale: float) -> np.ndarray | None:
    """The root OFFSET (metres) to add to every joint when the exporter wrote the root's
    position channels as a displacement from it (module docstring), else None."""
    root = int(np.flatnonzero(bvh.parents < 0)[0])
    has_position = any(c.endswith("position") for c in bvh.channels[root])
    offset = bvh.offsets[root] * scale
    if not has_position or not np.any(offset) or positions.shape[0] == 0:
        return None
    floor_plain = float(np.median(positions[..., 1].min(axis=1)))
    floor_added = floor_plain + float(offset[1])
    if abs(floor_plain) > 0.2 and abs(floor_added) < abs(floor_plain):
        return offset
    return None


def tpose_frame(joints: np.ndarray, joint_ids: tuple[int, ...]) -> np.ndarray:
    """(T,) bool: frames whose arms are in a T-pose, straight and level, pointing apart.
    ``joints`` (T, K, 3) metres at SMPL-X ``joint_ids``; all False without both arms."""
    col = {j: k for k, j in enumerate(joint_ids)}
    arms = [(JOINT_ID[f"{s}_shoulder"], JOINT_ID[f"{s}_elbow"], JOINT_ID[f"{s}_wrist"]) for s in ("left", "right")]
    if not all(j in col for arm in arms for j in arm):
        return np.zeros(joints.shape[0], dtype=bool)
    ok = np.ones(joints.shape[0], dtype=bool)
    directions = []
    with np.errstate(invalid="ignore", divide="ignore"):
        for shoulder, elbow, wrist in arms:
            s, e, w = (joints[:, col[j]] for j in (shoulder, elbow, wrist))
            reach = np.linalg.norm(w - s, axis=-1)
            bones = np.linalg.norm(e - s, axis=-1) + np.linalg.norm(w - e, axis=-1)
            direction = (w - s) / reach[:, None]
            ok &= (reach >= TPOSE_STRAIGHT * bones) & (np.abs(direction[:, 1]) <= np.sin(np.deg2rad(TPOSE_LEVEL_DEG)))
            directions.append(direction)
        ok &= (directions[0] * directions[1]).sum(-1) < -np.cos(np.deg2rad(2 * TPOSE_LEVEL_DEG))
    return ok & np.isfinite(joints).all(axis=(1, 2))


def added_tpose_frames(joints: np.ndarray, joint_ids: tuple[int, ...], fps: float) -> list[int]:
    """The leading frames [0, k) that are an added T-pose (module docstring), else [].
    ``joints`` (T, K, 3) metres at SMPL-X ``joint_ids``."""
    t = joints.shape[0]
    if t < 3 or JOINT_ID["pelvis"] not in joint_ids:
        return []
    is_tpose = tpose_frame(joints, joint_ids)
    if not is_tpose[0]:
        return []
    k = int(np.argmin(is_tpose)) if not is_tpose.all() else t
    if k >= t or k > MAX_TPOSE_S * fps:
        return []
    relative = joints - joints[:, [joint_ids.index(JOINT_ID["pelvis"])]]
    step = np.linalg.norm(np.diff(relative, axis=0), axis=-1).max(axis=1)  # (T-1,) largest joint move
    snap = float(step[k - 1])
    if snap >= SNAP_M and snap >= 5 * float(np.median(step)):
        return list(range(k))
    return []


def bvh_to_motion(
    bvh: BVHData,
    path: str,
    scale: float | None = None,
    fps: float | None = None,
    joint_map: JointMap | None = None,
    keep_tpose: bool = False,
) -> Motion:
    """A Motion with ``joints`` (T, K, 3) metres at the SMPL-X ids the BVH joints map to.

    ``scale``: metres per file unit (None: detected, module docstring). ``fps`` overrides the
    file's Frame Time. ``joint_map``: the user's map (``rigs.read_joint_map``) instead of the
    detected rig's. ``keep_tpose`` keeps an added T-pose. ``meta``: source, skeleton (the rig:
    ``cmu``, ``character_creator``, ``bvh``, ``joint_map``), ``bvh_joint_names`` (the BVH joint of
    each column), ``bvh_unmapped``, ``bvh_scale``, ``bvh_units``, ``bvh_root_offset_added``,
    ``bvh_tpose_frames``, ``tpose_dropped``, ``tpose_frames``.
    """
    try:
        rig = match_rig(bvh.names, joint_map)
    except JointMapError as err:
        raise MotionFormatError(path, f"the joint map {err}") from None
    pairs = list(rig.pairs)
    if not pairs:
        raise MotionFormatError(
            path,
            "no BVH joint name maps to an SMPL-X joint (joints: "
            f"{', '.join(bvh.names[:8])}{', ...' if len(bvh.names) > 8 else ''}); "
            "give a joint map (--joint-map FILE, a JSON object from BVH joint names to SMPL-X names)",
        )
    if scale is None:
        scale, units = detect_scale(bvh, pairs)
    else:
        units = "given"
    positions, _ = world_positions(bvh, scale=scale, path=path)
    ids = tuple(p[0] for p in pairs)
    cols = [p[1] for p in pairs]
    joints = positions[:, cols]
    shift = _root_offset_shift(bvh, positions, scale)
    if shift is not None:
        joints = joints + shift
    fps = bvh.fps if fps is None else fps
    tpose = added_tpose_frames(joints, ids, fps)
    dropped = bool(tpose) and not keep_tpose
    if dropped:
        joints = joints[len(tpose) :]
    mapped = set(cols)
    meta = {
        "source": path,
        "skeleton": rig.rig,
        "bvh_joint_names": [bvh.names[c] for c in cols],
        "bvh_unmapped": [n for i, n in enumerate(bvh.names) if i not in mapped],
        "bvh_scale": float(scale),
        "bvh_units": units,
        "bvh_root_offset_added": shift is not None,
        "bvh_tpose_frames": tpose,
        "tpose_dropped": dropped,
        "tpose_frames": [] if dropped else tpose,
    }
    return Motion(fps=fps, joints=joints.astype(np.float32), joint_ids=ids, meta=meta)
