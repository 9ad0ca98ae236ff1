"""Rig maps: which joint of a BVH skeleton is which SMPL-X joint, for every rig motionscope knows
and for a map the user writes.

``match_rig(names, joint_map)`` returns the rig and the [(SMPL-X id, BVH joint index)] pairs.
A user's map (``read_joint_map``, ``--joint-map FILE``) is used as it is; otherwise the rig is
detected from the joint names, first match in ``RIGS``:

- ``character_creator``: Reallusion Character Creator / iClone rigs (any ``CC_Base_*`` joint);
  table ``CC_TO_SMPLX``.
- ``cmu``: CMU's own skeletons (``Hips`` with ``LHipJoint`` and ``RHipJoint``); and ``bvh``: any
  other hierarchy. Both use ``BVH_TO_SMPLX_SYNONYMS`` (CMU's two conversions, Mixamo-style
  names), whose table and caveats are in ``cmu.py``.

Synonym tables are matched case-insensitively after dropping any ``prefix:``
(``mixamorig:Hips`` -> ``hips``); each SMPL-X joint lists synonyms in priority order, resolved
in the order of the table, and a BVH joint is used at most once.

Character Creator (``CC_TO_SMPLX``), chosen by where the joints sit, not by their names:

=================================  =========================================================
SMPL-X joint                       CC joint
=================================  =========================================================
pelvis                             CC_Base_Waist (not CC_Base_Hip: see below)
spine1, spine3                     CC_Base_Spine01, CC_Base_Spine02 (spine2: none)
neck, head                         CC_Base_NeckTwist01, CC_Base_Head
left/right_hip, knee, ankle, foot  CC_Base_L/R_Thigh, _Calf, _Foot, _ToeBase
left/right_collar                  CC_Base_L/R_Clavicle
left/right_shoulder, elbow, wrist  CC_Base_L/R_Upperarm, _Forearm, _Hand
left/right_eye_smplhf              CC_Base_L/R_Eye
fingers (index, middle, ring,      CC_Base_L/R_Index1-3, Mid1-3, Ring1-3, Pinky1-3, Thumb1-3
pinky, thumb; 1-3)
=================================  =========================================================

Joint centres, measured on the T-pose of ``cmu_more/ccrig/07_03`` against SMPL-X's neutral rest
joints (heights above the hip joints): ``CC_Base_Hip`` (and ``CC_Base_Pelvis``, at the same
place) sits 2 cm above the hip joints, SMPL-X's pelvis 10 cm; ``CC_Base_Waist`` sits 10 cm
above them and is carried by the hip bone, as SMPL-X's pelvis is, so it is the pelvis.
``CC_Base_Spine01`` (14 cm) is the lumbar joint, spine1 (20 cm); ``CC_Base_Spine02`` (29 cm),
where the clavicles hang, is spine3 (42 cm, where the collars start). Spine2 is left
unmapped, as in the CMU table: mapping Spine01 to spine2 instead (4 cm above the waist,
tilted 37 degrees forward at rest) bent the fitted spine. Fitting the same takes on CMU's
own skeleton (``cmu_more/cmu31``) and on this rig with ``--fit-bones --pose-prior 1e-3``, this
table brings the two fits' root-relative SMPL-X joints within 5.7 cm (02_01) and 8.0 cm (05_06)
of each other, against 7.2 and 11.7 cm with pelvis = Hip, spine1-3 = Waist, Spine01, Spine02
(``tests/test_rigs.py``; the only paired takes, which the table was chosen with, so not a
held-out figure). The CC knuckles sit within 3 cm of SMPL-X's (relative to the wrist), the thumb's
first joint 7 cm from the wrist against SMPL-X's 4.6 cm.

Not mapped: ``RL_BoneRoot`` (the exporter's scene root), ``CC_Base_Hip`` and
``CC_Base_Pelvis`` (above), every ``*Twist*`` and ``*ShareBone`` helper (they sit on their
parent's bone) but ``NeckTwist01``, which is the neck, the toes (``*Toe1``), the face (jaw,
teeth, tongue: SMPL-X's jaw joint is the jaw's hinge, which the CC rig has no joint for) and
the breasts.

A joint map file (``--joint-map FILE``) is a JSON object from BVH joint names, exactly as the
file writes them, to SMPL-X joint names (``engine.skeleton.SMPLX_JOINT_NAMES``)::

    {"Hips": "pelvis", "LeftUpLeg": "left_hip", "LeftLeg": "left_knee", "Head": "head"}

BVH joints it leaves out are not used. A map that is not such an object, names an SMPL-X joint
twice or one that does not exist, or names BVH joints the file lacks is refused with a message
naming the map file and the problem.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from motionscope.engine.io.json_files import read_json
from motionscope.engine.skeleton import JOINT_ID

#: (SMPL-X joint name, BVH name synonyms in priority order), resolved top to bottom. The CMU
#: conversions' names and what they mean are tabled in ``cmu.py``.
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


def _cc_side(side: str) -> tuple[tuple[str, tuple[str, ...]], ...]:
    s, cc = ("left", "l") if side == "left" else ("right", "r")
    rows = [
        (f"{s}_hip", (f"cc_base_{cc}_thigh",)),
        (f"{s}_knee", (f"cc_base_{cc}_calf",)),
        (f"{s}_ankle", (f"cc_base_{cc}_foot",)),
        (f"{s}_foot", (f"cc_base_{cc}_toebase",)),
        (f"{s}_collar", (f"cc_base_{cc}_clavicle",)),
        (f"{s}_shoulder", (f"cc_base_{cc}_upperarm",)),
        (f"{s}_elbow", (f"cc_base_{cc}_forearm",)),
        (f"{s}_wrist", (f"cc_base_{cc}_hand",)),
        (f"{s}_eye_smplhf", (f"cc_base_{cc}_eye",)),
    ]
    for smplx_finger, cc_finger in (("index", "index"), ("middle", "mid"), ("ring", "ring"), ("pinky", "pinky")):
        rows += [(f"{s}_{smplx_finger}{k}", (f"cc_base_{cc}_{cc_finger}{k}",)) for k in (1, 2, 3)]
    rows += [(f"{s}_thumb{k}", (f"cc_base_{cc}_thumb{k}",)) for k in (1, 2, 3)]
    return tuple(rows)


#: Character Creator rig -> SMPL-X, same form as ``BVH_TO_SMPLX_SYNONYMS`` (table above).
CC_TO_SMPLX: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("pelvis", ("cc_base_waist",)),
    ("spine1", ("cc_base_spine01",)),
    ("spine3", ("cc_base_spine02",)),
    ("neck", ("cc_base_necktwist01",)),
    ("head", ("cc_base_head",)),
    *_cc_side("left"),
    *_cc_side("right"),
)


@dataclass(frozen=True)
class RigMap:
    """A rig motionscope knows: its name (``meta['skeleton']``), how it is recognised (every
    name in ``requires``, or a name starting with ``prefix``, after normalising) and its table."""

    name: str
    table: tuple[tuple[str, tuple[str, ...]], ...]
    requires: frozenset[str] = frozenset()
    prefix: str = ""

    def matches(self, normalised: set[str]) -> bool:
        if self.prefix:
            return any(n.startswith(self.prefix) for n in normalised)
        return self.requires <= normalised


#: Tried in order; ``bvh`` (no requirement) catches every other hierarchy.
RIGS: tuple[RigMap, ...] = (
    RigMap("character_creator", CC_TO_SMPLX, prefix="cc_base_"),
    RigMap("cmu", BVH_TO_SMPLX_SYNONYMS, requires=frozenset({"hips", "lhipjoint", "rhipjoint"})),
    RigMap("bvh", BVH_TO_SMPLX_SYNONYMS),
)


class JointMapError(ValueError):
    """A joint map file that cannot be used; the message starts with the map's path."""


@dataclass(frozen=True)
class JointMap:
    """A user's map: ``pairs`` (BVH joint name, SMPL-X joint name) in the file's order."""

    path: str
    pairs: tuple[tuple[str, str], ...]


@dataclass(frozen=True)
class RigMatch:
    """The rig of a BVH skeleton: its name (a ``RIGS`` name, or ``joint_map`` for a user's map)
    and [(SMPL-X id, BVH joint index)] sorted by SMPL-X id."""

    rig: str
    pairs: tuple[tuple[int, int], ...]


def normalise(name: str) -> str:
    """The form synonym tables match: any ``prefix:`` dropped, lower case."""
    return name.rsplit(":", 1)[-1].lower()


def read_joint_map(path: str | os.PathLike) -> JointMap:
    """Read and check a joint map file (format in the module docstring)."""
    path = str(path)
    value = read_json(Path(path), JointMapError)
    if not isinstance(value, dict):
        raise JointMapError(
            f"{path}: a joint map is a JSON object from BVH joint names to SMPL-X joint names, "
            f"not a JSON {type(value).__name__}"
        )
    if not value:
        raise JointMapError(f"{path}: the joint map is empty")
    bad = [k for k, v in value.items() if not isinstance(v, str)]
    if bad:
        raise JointMapError(f"{path}: the SMPL-X joint for {bad[0]!r} must be a name (a JSON string)")
    unknown = sorted({v for v in value.values() if v not in JOINT_ID})
    if unknown:
        raise JointMapError(
            f"{path}: not SMPL-X joint names: {', '.join(unknown[:5])} "
            "(names as in engine/skeleton.py, e.g. pelvis, left_hip, spine1, left_wrist)"
        )
    seen: dict[str, str] = {}
    for bvh_name, smplx_name in value.items():
        if smplx_name in seen:
            raise JointMapError(f"{path}: {seen[smplx_name]!r} and {bvh_name!r} both map to {smplx_name}")
        seen[smplx_name] = bvh_name
    return JointMap(path, tuple(value.items()))


def _synonym_pairs(names: list[str], table: tuple[tuple[str, tuple[str, ...]], ...]) -> list[tuple[int, int]]:
    index: dict[str, int] = {}
    for i, name in enumerate(names):
        index.setdefault(normalise(name), i)
    used: set[int] = set()
    pairs = []
    for smplx_name, synonyms in table:
        for syn in synonyms:
            i = index.get(syn)
            if i is not None and i not in used:
                used.add(i)
                pairs.append((JOINT_ID[smplx_name], i))
                break
    return sorted(pairs)


def detect_rig(names: list[str]) -> RigMap:
    """The first of ``RIGS`` whose names the skeleton has."""
    normalised = {normalise(n) for n in names}
    return next(rig for rig in RIGS if rig.matches(normalised))


def match_rig(names: list[str], joint_map: JointMap | None = None) -> RigMatch:
    """The rig of a skeleton with BVH joint ``names`` and its SMPL-X pairs (may be empty).

    With ``joint_map``, the map is used as written; a BVH name it gives that ``names`` lacks
    raises ``JointMapError``."""
    if joint_map is not None:
        position = {n: i for i, n in enumerate(names)}
        missing = [b for b, _ in joint_map.pairs if b not in position]
        if missing:
            shown = ", ".join(names[:8]) + (", ..." if len(names) > 8 else "")
            raise JointMapError(
                f"{joint_map.path}: names BVH joints the file lacks: {', '.join(missing[:5])}"
                f"{' ...' if len(missing) > 5 else ''} (the file's joints: {shown})"
            )
        return RigMatch("joint_map", tuple(sorted((JOINT_ID[s], position[b]) for b, s in joint_map.pairs)))
    rig = detect_rig(names)
    return RigMatch(rig.name, tuple(_synonym_pairs(names, rig.table)))


def smplx_mapping(names: list[str]) -> list[tuple[int, int]]:
    """[(SMPL-X joint id, BVH joint index)], sorted by SMPL-X id, for the BVH ``names`` (the
    detected rig's table)."""
    return list(match_rig(names).pairs)
