"""``ClipBuilder``: the mutable working state of one clip while an action is synthesised.

An action fills in a pelvis trajectory, local rotations for the torso, head and arms
(joint-angle curves), and a foot plan; ``solve_legs`` turns the foot plan into hip, knee and
ankle rotations by analytic IK, ``solve_arm`` does the same for reaches, and ``to_motion``
converts everything into SMPL-X parameters (axis-angle, ``transl``) with forward-kinematics
checks through the body model.
"""

from __future__ import annotations

import numpy as np

from motionscope.assets_procedural.motions.feet import FootTrack, contact_intervals
from motionscope.assets_procedural.motions.kinematics import (
    exp_rotvec,
    log_rotmat,
    normalize,
    rot_x,
    rot_y,
    slerp_rotmats,
    two_bone_ik,
)
from motionscope.assets_procedural.motions.rig import ARM, ELBOW_AXIS, HEAD, KNEE_AXIS, LEG, NECK, SIDES, Rig
from motionscope.engine.motion import Motion
from motionscope.engine.skeleton import JOINT_ID

NUM_DRIVEN = 22  # pelvis + 21 body joints
_EYE = np.eye(3)


def continuous_rotvecs(rotvec: np.ndarray) -> np.ndarray:
    """(T,J,3) axis-angle -> the same rotations with no jumps between frames.

    ``log`` returns angles in [0, pi], so a joint turning through pi flips its vector to the
    opposite side; r and r -+ 2 pi r/|r| are the same rotation, and per frame we keep the one
    nearest the previous frame (what a network reading the parameters needs). The exception
    is a joint that has turned a full circle (the root in a cartwheel): when its rotation comes
    back near the identity it returns to the principal vector, one jump of 2 pi in the
    parameters (the rotation itself stays continuous)."""
    out = rotvec.copy()
    for t in range(1, len(out)):
        r, prev = rotvec[t], out[t - 1]
        angle = np.linalg.norm(r, axis=-1, keepdims=True)
        unit = r / np.maximum(angle, 1e-9)
        # candidates: the principal vector and its neighbours one full turn either way
        cands = np.stack([r, r - 2 * np.pi * unit, r + 2 * np.pi * unit], 0)  # (3, J, 3)
        best = np.argmin(np.linalg.norm(cands - prev, axis=-1), axis=0)
        chosen = np.take_along_axis(cands, best[None, :, None], 0)[0]
        # near a full turn (|r| ~ 2 pi) the vector's direction is ill-defined: a rotation close
        # to the identity, as at the end of a cartwheel, returns to the principal vector
        singular = (np.abs(np.linalg.norm(chosen, axis=-1) - 2 * np.pi) < 0.6) & (angle[:, 0] < 0.6)
        out[t] = np.where(singular[:, None], r, chosen)
    return out


#: Largest ankle rotation (rad) a swinging foot is given (plantarflexion ~50 deg).
ANKLE_RANGE = 0.87


def _clamp_angle(rot: np.ndarray, limit: float) -> np.ndarray:
    """(T,3,3) rotations with their angle clipped to ``limit`` (same axis)."""
    rotvec = log_rotmat(rot)
    angle = np.linalg.norm(rotvec, axis=-1, keepdims=True)
    scale = np.minimum(1.0, limit / np.maximum(angle, 1e-9))
    return exp_rotvec(rotvec * scale)


def joint_index(joint: int | str) -> int:
    return JOINT_ID[joint] if isinstance(joint, str) else int(joint)


class ClipBuilder:
    """Working state for a clip of ``frames`` frames at ``fps``.

    Attributes:
        local: (T,22,3,3) local joint rotations (index 0 is unused: see ``pelvis_rot``).
        pelvis_pos: (T,3) world pelvis position (m); pelvis_rot: (T,3,3) its world rotation.
        heading: (T,) yaw (rad) the body faces; 0 = +Z.
        feet: side -> ``FootTrack`` (set by the action before ``solve_legs``).
        knee_pole: side -> (T,3) world direction the knee points to (None = along the foot).
    """

    def __init__(self, rig: Rig, frames: int, fps: float = 30.0):
        self.rig = rig
        self.frames = int(frames)
        self.fps = float(fps)
        t = self.frames
        self.local = np.tile(_EYE, (t, NUM_DRIVEN, 1, 1))
        self.pelvis_pos = np.tile(rig.rest[0] - np.array([0.0, rig.floor_y, 0.0]), (t, 1))
        self.pelvis_rot = np.tile(_EYE, (t, 1, 1))
        self.heading = np.zeros(t)
        self.feet: dict[str, FootTrack] = {}
        self.knee_pole: dict[str, np.ndarray | None] = {s: None for s in SIDES}
        self.hand_contact: dict[str, np.ndarray] = {s: np.zeros(t, bool) for s in SIDES}
        self.ik_miss = 0.0

    @property
    def time(self) -> np.ndarray:
        """(T,) seconds."""
        return np.arange(self.frames) / self.fps

    # ------------------------------------------------------------------ rotations
    def set(self, joint: int | str, rot: np.ndarray) -> None:
        """Replace a joint's local rotation; ``rot`` is (3,3) or (T,3,3)."""
        self.local[:, joint_index(joint)] = rot

    def post(self, joint: int | str, rot: np.ndarray) -> None:
        """Apply ``rot`` in the parent's frame after the current local rotation."""
        j = joint_index(joint)
        self.local[:, j] = np.broadcast_to(rot, self.local[:, j].shape) @ self.local[:, j]

    def pre(self, joint: int | str, rot: np.ndarray) -> None:
        """Apply ``rot`` in the joint's own frame before the current local rotation."""
        j = joint_index(joint)
        self.local[:, j] = self.local[:, j] @ np.broadcast_to(rot, self.local[:, j].shape)

    def chain_world_rot(self, joint: int | str) -> np.ndarray:
        """(T,3,3) world rotation of a joint's frame from the current local rotations
        (rotations only: composing down the tree needs no positions)."""
        parents = self.rig.body.parents
        chain = []
        j = joint_index(joint)
        while j > 0:
            chain.append(j)
            j = int(parents[j])
        rot = self.pelvis_rot.copy()
        for j in reversed(chain):
            rot = rot @ self.local[:, j]
        return rot

    def full_local(self) -> np.ndarray:
        local = self.local.copy()
        local[:, 0] = self.pelvis_rot
        return local

    def fk(self) -> tuple[np.ndarray, np.ndarray]:
        """joints (T,55,3), world rotations (T,55,3,3) of the current state."""
        return self.rig.fk(self.full_local(), self.pelvis_pos)

    # ------------------------------------------------------------------ legs
    def hip_world(self, side: str) -> np.ndarray:
        hip = LEG[side][0]
        return self.pelvis_pos + np.einsum("tij,j->ti", self.pelvis_rot, self.rig.offset(hip, 0))

    def limit_pelvis_height(self, margin: float = 0.985, smooth_frames: float = 1.5) -> None:
        """Lower the pelvis where a foot target would be out of reach of a (nearly) straight
        leg, keeping the vertical curve smooth."""
        limit = np.full(self.frames, np.inf)
        for side in SIDES:
            hip, knee, ankle, _ = LEG[side]
            reach = (np.linalg.norm(self.rig.offset(knee, hip)) + np.linalg.norm(self.rig.offset(ankle, knee))) * margin
            hip_rel = np.einsum("tij,j->ti", self.pelvis_rot, self.rig.offset(hip, 0))
            target = self.feet[side].ankle
            dxz = target[:, [0, 2]] - self.pelvis_pos[:, [0, 2]] - hip_rel[:, [0, 2]]
            room = np.sqrt(np.maximum(reach**2 - np.sum(dxz**2, -1), 0.0))
            # only planted feet bound the pelvis; a swing foot out of reach just stays short
            planted = self.feet[side].contact
            limit = np.minimum(limit, np.where(planted, target[:, 1] - hip_rel[:, 1] + room, np.inf))
        y = np.minimum(self.pelvis_pos[:, 1], limit - 0.004)
        if smooth_frames > 0:
            from scipy.ndimage import gaussian_filter1d, minimum_filter1d

            width = int(np.ceil(3 * smooth_frames))
            y = gaussian_filter1d(minimum_filter1d(y, 2 * width + 1, mode="nearest"), smooth_frames, mode="nearest")
            y = np.minimum(y, limit)
        self.pelvis_pos[:, 1] = y

    def solve_legs(self, sides=SIDES, frames: np.ndarray | None = None) -> None:
        """Hip, knee, ankle (and toe) rotations that put each ankle on its target with the
        foot at its planned rotation; only on the ``frames`` mask (T,) bool when given."""
        if frames is not None:
            before = self.local.copy()
            self.solve_legs(sides)
            self.local = np.where(frames[:, None, None, None], self.local, before)
            return
        for side in sides:
            track = self.feet[side]
            hip, knee, ankle, foot = LEG[side]
            forward = np.einsum("tij,j->ti", track.flat_rot, np.array([0.0, 0.0, 1.0]))
            outward = np.einsum("tij,j->ti", track.flat_rot, np.array([1.0 if side == "left" else -1.0, 0, 0]))
            pole = self.knee_pole[side]
            if pole is None:
                pole = forward + 0.15 * outward
            r_hip, r_knee, miss = two_bone_ik(
                self.hip_world(side),
                self.pelvis_rot,
                self.rig.offset(knee, hip),
                self.rig.offset(ankle, knee),
                KNEE_AXIS,
                track.ankle,
                normalize(pole),
            )
            self.local[:, hip], self.local[:, knee] = r_hip, r_knee
            shin_world = self.pelvis_rot @ r_hip @ r_knee
            ankle_rot = np.swapaxes(shin_world, -1, -2) @ track.rot
            # in the air the foot only has to look natural: keep the ankle within its range
            ankle_rot = np.where((~track.contact)[:, None, None], _clamp_angle(ankle_rot, ANKLE_RANGE), ankle_rot)
            self.local[:, ankle] = ankle_rot
            # toes stay flat on the floor while the heel is up
            self.local[:, foot] = np.swapaxes(track.rot, -1, -2) @ np.where(
                (track.pitch < 0)[:, None, None], track.flat_rot, track.rot
            )
            self.ik_miss = max(self.ik_miss, float(miss.max()))

    # ------------------------------------------------------------------ arms
    def solve_arm(
        self, side: str, target: np.ndarray, pole: np.ndarray, weight: np.ndarray, hand_rot: np.ndarray | None = None
    ) -> None:
        """Blend the arm towards an IK solution that puts the wrist on ``target`` (T,3).

        ``weight`` (T,) in [0,1] fades between the current (FK) arm and the IK arm;
        ``pole`` (T,3) is where the elbow points; ``hand_rot`` optional (T,3,3) world wrist
        rotation.
        """
        collar, shoulder, elbow, wrist = ARM[side]
        joints, world = self.fk()
        parent_rot = world[:, collar]
        r_sh, r_el, _ = two_bone_ik(
            joints[:, shoulder],
            parent_rot,
            self.rig.offset(elbow, shoulder),
            self.rig.offset(wrist, elbow),
            ELBOW_AXIS[side],
            target,
            normalize(pole),
        )
        w = np.clip(weight, 0.0, 1.0)
        self.local[:, shoulder] = slerp_rotmats(self.local[:, shoulder], r_sh, w)
        self.local[:, elbow] = slerp_rotmats(self.local[:, elbow], r_el, w)
        if hand_rot is not None:
            fore = parent_rot @ self.local[:, shoulder] @ self.local[:, elbow]
            r_wr = np.swapaxes(fore, -1, -2) @ hand_rot
            self.local[:, wrist] = slerp_rotmats(self.local[:, wrist], r_wr, w)

    # ------------------------------------------------------------------ head
    def level_head(
        self, amount: float = 0.8, look_yaw: np.ndarray | float = 0.0, look_pitch: np.ndarray | float = 0.0
    ) -> None:
        """Counter-rotate neck and head so the gaze stays level along ``heading + look_yaw``
        (``amount`` of the correction; the rest of the torso motion shows through)."""
        spine_top = self.chain_world_rot(JOINT_ID["spine3"])
        want = rot_y(self.heading + look_yaw) @ rot_x(np.broadcast_to(look_pitch, (self.frames,)))
        rel = np.swapaxes(spine_top, -1, -2) @ want  # neck+head rotation that achieves it
        half = slerp_rotmats(np.tile(_EYE, (self.frames, 1, 1)), rel, np.full(self.frames, 0.5 * amount))
        self.local[:, NECK] = half
        self.local[:, HEAD] = half

    # ------------------------------------------------------------------ output
    def contacts(self) -> dict[str, list[tuple[int, int]]]:
        """Frame intervals [start, end) where each foot is planted (its ball fixed) and each
        hand is on the floor."""
        out = {f"{s}_foot": contact_intervals(self.feet[s].planted) for s in SIDES if s in self.feet}
        for s in SIDES:
            if self.hand_contact[s].any():
                out[f"{s}_hand"] = contact_intervals(self.hand_contact[s])
        return out

    def to_motion(self, meta: dict) -> Motion:
        """SMPL-X parameters of the current state (float32), meta attached."""
        local = self.full_local()
        rotvec = continuous_rotvecs(log_rotmat(local))  # (T,22,3)
        meta = dict(meta)
        meta.setdefault("contacts", self.contacts())
        return Motion(
            fps=self.fps,
            global_orient=rotvec[:, 0],
            body_pose=rotvec[:, 1:].reshape(self.frames, 63),
            transl=self.rig.transl_from_pelvis(self.pelvis_pos),
            betas=self.rig.betas,
            meta=meta,
        )
