"""What the synthesiser needs to know about one body shape: rest joints, bone offsets, where
the soles are, and forward kinematics — all read off the ``BodyModel`` it is given.

Nothing here assumes the procedural default body: a real ``SMPLX_NEUTRAL.npz`` gives a rig the
same way, so clips are planted on the ground for whichever body renders them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch

from motionscope.engine.body_model import BodyModel
from motionscope.engine.skeleton import JOINT_ID, NUM_JOINTS

SIDES = ("left", "right")
NUM_BETAS = 10

#: Joint ids per side of the chains the synthesiser drives.
LEG = {s: (JOINT_ID[f"{s}_hip"], JOINT_ID[f"{s}_knee"], JOINT_ID[f"{s}_ankle"], JOINT_ID[f"{s}_foot"]) for s in SIDES}
ARM = {
    s: (JOINT_ID[f"{s}_collar"], JOINT_ID[f"{s}_shoulder"], JOINT_ID[f"{s}_elbow"], JOINT_ID[f"{s}_wrist"])
    for s in SIDES
}
SPINE = (JOINT_ID["spine1"], JOINT_ID["spine2"], JOINT_ID["spine3"])
NECK, HEAD = JOINT_ID["neck"], JOINT_ID["head"]

# Hinge axes in the mid joint's own frame (positive angle = flexion), left side; see
# kinematics.py for how these were checked.
KNEE_AXIS = np.array([1.0, 0.0, 0.0])
ELBOW_AXIS = {"left": np.array([0.0, -1.0, 0.0]), "right": np.array([0.0, 1.0, 0.0])}

# Used when the body has no mesh under a foot to measure (a joints-only body file).
_DEFAULT_ANKLE_HEIGHT = 0.08
_DEFAULT_HEEL_BACK = 0.05
#: Palm thickness below the wrist joint when a hand is planted (cartwheel), metres.
PALM_CLEARANCE = 0.03


@dataclass
class FootGeometry:
    """Where a flat foot touches the floor, relative to its ankle joint (rest frame, metres).

    heel: (3,) heel contact point minus ankle (y = -ankle_height); ball: (3,) the SMPL-X
    ``*_foot`` joint (the toes' hinge, where a rising heel pivots) minus ankle.
    """

    ankle_height: float
    heel: np.ndarray
    ball: np.ndarray
    toe_joint_height: float  # height of the *_foot joint above the floor, foot flat


@dataclass
class Rig:
    body: BodyModel
    betas: np.ndarray  # (10,) float32
    rest: np.ndarray = field(init=False)  # (55,3) float64 rest joints, zero translation
    floor_y: float = field(init=False)  # y of the soles in the rest pose
    feet: dict = field(init=False)  # side -> FootGeometry

    def __post_init__(self) -> None:
        self.betas = np.asarray(self.betas, np.float32).reshape(-1)
        dtype = self.body.v_template.dtype
        betas_t = torch.as_tensor(self.betas, dtype=dtype).unsqueeze(0)
        with torch.no_grad():
            verts = self.body.shaped_vertices(betas_t, 1)[0].double().numpy()
            self.rest = torch.einsum("jv,vc->jc", self.body.J_regressor.double(), torch.from_numpy(verts)).numpy()
        owner = self.body.lbs_weights.argmax(dim=1).numpy()
        self.feet = {}
        soles = []
        for side in SIDES:
            _, _, ankle, foot = LEG[side]
            mask = np.isin(owner, (ankle, foot))
            a = self.rest[ankle]
            if mask.sum() >= 8:  # a mesh: measure sole and heel from it
                fv = verts[mask]
                sole = float(fv[:, 1].min())
                heel_back = float(a[2] - fv[:, 2].min()) * 0.7
            else:
                sole = float(a[1] - _DEFAULT_ANKLE_HEIGHT)
                heel_back = _DEFAULT_HEEL_BACK
            soles.append(sole)
        self.floor_y = float(min(soles))
        for side in SIDES:
            _, _, ankle, foot = LEG[side]
            a, f = self.rest[ankle], self.rest[foot]
            h = float(a[1] - self.floor_y)
            self.feet[side] = FootGeometry(
                ankle_height=h,
                heel=np.array([0.0, -h, -heel_back]),
                ball=f - a,
                toe_joint_height=float(f[1] - self.floor_y),
            )

    # ------------------------------------------------------------------ measurements
    def offset(self, child: int, parent: int) -> np.ndarray:
        return self.rest[child] - self.rest[parent]

    @property
    def pelvis_height(self) -> float:
        """Pelvis above the floor in the rest pose (straight legs), metres."""
        return float(self.rest[0, 1] - self.floor_y)

    @property
    def leg_length(self) -> float:
        hip, knee, ankle, _ = LEG["left"]
        return float(
            np.linalg.norm(self.offset(knee, hip))
            + np.linalg.norm(self.offset(ankle, knee))
            + self.feet["left"].ankle_height
        )

    @property
    def height(self) -> float:
        """Rest stature from the floor to the head joint plus a head's half-height."""
        return float(self.rest[JOINT_ID["head"], 1] - self.floor_y + 0.1)

    def arm_slope(self, side: str) -> float:
        """How far (rad) the rest upper arm points below the horizontal (SMPL-X: ~15 deg)."""
        _, shoulder, elbow, _ = ARM[side]
        d = self.offset(elbow, shoulder)
        return float(np.arctan2(-d[1], abs(d[0])))

    def elbow_kink(self, side: str) -> float:
        """Angle (rad) by which the rest forearm points above the rest upper arm's line in the
        frontal plane; hanging arms would flare out by this much without a correction."""
        _, shoulder, elbow, wrist = ARM[side]
        up, fore = self.offset(elbow, shoulder), self.offset(wrist, elbow)
        return float(np.arctan2(fore[1], abs(fore[0])) - np.arctan2(up[1], abs(up[0])))

    # ------------------------------------------------------------------ kinematics
    def fk(self, local: np.ndarray, pelvis_pos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Forward kinematics through the body model.

        Args:
            local: (T,J,3,3) local joint rotations for the first J joints (joint 0 = pelvis
                world rotation); the rest are identity.
            pelvis_pos: (T,3) world pelvis position, metres.
        Returns:
            joints (T,55,3) and world rotations (T,55,3,3), float64.
        """
        t, j = local.shape[:2]
        dtype = self.body.v_template.dtype
        full = torch.eye(3, dtype=dtype).repeat(t, NUM_JOINTS, 1, 1)
        full[:, :j] = torch.as_tensor(local, dtype=dtype)
        transl = torch.as_tensor(pelvis_pos - self.rest[0], dtype=dtype)
        betas = torch.as_tensor(self.betas, dtype=dtype).unsqueeze(0)
        # joints only: the vertex-free path when the body model has it
        fk = getattr(self.body, "joints_from_rotmats", None) or self.body.forward_rotmats
        with torch.no_grad():
            out = fk(full, transl=transl, betas=betas)
        return out.joints.double().numpy(), out.rotmats.double().numpy()

    def transl_from_pelvis(self, pelvis_pos: np.ndarray) -> np.ndarray:
        """SMPL-X ``transl`` that puts the pelvis at ``pelvis_pos`` (T,3)."""
        return pelvis_pos - self.rest[0]
