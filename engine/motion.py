"""``Motion``: one clip, in SMPL-X parameter form, joint form, or both, always with its fps.

Arrays are numpy float32 at this boundary (files, CLI, viewer); computation converts to
torch where it needs gradients. Shapes, with T frames:

- ``global_orient`` (T, 3) axis-angle, ``transl`` (T, 3) metres, ``body_pose`` (T, 63)
- optional ``betas`` (S,), ``left_hand_pose``/``right_hand_pose`` (T, 45),
  ``jaw_pose``/``leye_pose``/``reye_pose`` (T, 3)
- or ``joints`` (T, J, 3) metres, with ``joint_ids`` saying which SMPL-X joint each of the
  J columns is (all 55, the 28 fitting joints, or HumanML3D's first 22).

Y is up; the body faces +Z in its rest pose.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, TYPE_CHECKING

import numpy as np

from motionscope.engine.skeleton import NUM_JOINTS

if TYPE_CHECKING:
    from motionscope.engine.body_model import BodyModel

SMPLX85_DIM = 85
#: Slices of the MotionMillion ``smplx_85`` layout (``docs/architecture.md``, Conventions).
SMPLX85_SLICES = {
    "global_orient": slice(0, 3),
    "body_pose": slice(3, 66),
    "hand_root_zeros": slice(66, 72),
    "transl": slice(72, 75),
    "betas": slice(75, 85),
}

PARAM_FIELDS = (
    "global_orient",
    "transl",
    "body_pose",
    "left_hand_pose",
    "right_hand_pose",
    "jaw_pose",
    "leye_pose",
    "reye_pose",
)
#: Values per frame of each parameter field (axis-angle: 3 per joint).
PARAM_WIDTH = {
    "global_orient": 3,
    "transl": 3,
    "body_pose": 63,
    "left_hand_pose": 45,
    "right_hand_pose": 45,
    "jaw_pose": 3,
    "leye_pose": 3,
    "reye_pose": 3,
}


class MotionError(ValueError):
    """A motion's data is inconsistent (wrong shapes, NaN, non-positive fps, no frames)."""


@dataclass
class Motion:
    fps: float
    global_orient: np.ndarray | None = None
    transl: np.ndarray | None = None
    body_pose: np.ndarray | None = None
    betas: np.ndarray | None = None
    left_hand_pose: np.ndarray | None = None
    right_hand_pose: np.ndarray | None = None
    jaw_pose: np.ndarray | None = None
    leye_pose: np.ndarray | None = None
    reye_pose: np.ndarray | None = None
    joints: np.ndarray | None = None
    joint_ids: tuple[int, ...] | None = None
    #: Free-form metadata: ``prompt``, ``labels`` (list of actions), ``category``,
    #: ``segments`` (list of (start_frame, end_frame, label)), ``source`` (file path).
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name in PARAM_FIELDS + ("joints",):
            value = getattr(self, name)
            if value is not None:
                setattr(self, name, np.asarray(value, dtype=np.float32))
        if self.betas is not None:
            self.betas = np.asarray(self.betas, dtype=np.float32).reshape(-1)
        if self.joints is not None and self.joint_ids is None and self.joints.ndim == 3:
            self.joint_ids = tuple(range(self.joints.shape[1]))
        if self.joint_ids is not None:
            self.joint_ids = tuple(int(j) for j in self.joint_ids)
        self.validate()

    # ------------------------------------------------------------------ properties
    @property
    def has_params(self) -> bool:
        return self.body_pose is not None

    @property
    def has_joints(self) -> bool:
        return self.joints is not None

    @property
    def num_frames(self) -> int:
        ref = self.body_pose if self.body_pose is not None else self.joints
        return int(ref.shape[0])

    @property
    def duration(self) -> float:
        """Seconds covered: frames / fps."""
        return self.num_frames / self.fps

    def validate(self, source: str | None = None) -> None:
        """Raise ``MotionError`` naming ``source`` (or meta['source']) on inconsistent data."""
        where = source or self.meta.get("source") or "motion"

        def fail(msg: str) -> None:
            raise MotionError(f"{where}: {msg}")

        fps = self.fps
        if not isinstance(fps, (int, float, np.number)) or not np.isfinite(fps) or fps <= 0:
            fail(f"fps must be a positive number, got {fps!r}")
        if self.body_pose is None and self.joints is None:
            fail("has neither SMPL-X parameters nor joints")
        frames = None
        if self.body_pose is not None:
            for name in ("global_orient", "body_pose"):
                if getattr(self, name) is None:
                    fail(f"'{name}' is required with SMPL-X parameters")
            if self.transl is None:
                self.transl = np.zeros((self.body_pose.shape[0], 3), np.float32)
            for name in PARAM_FIELDS:
                arr = getattr(self, name)
                if arr is None:
                    continue
                width = PARAM_WIDTH[name]
                if arr.ndim != 2 or arr.shape[1] != width:
                    fail(f"'{name}' must have shape (T, {width}), got {arr.shape}")
                if frames is None:
                    frames = arr.shape[0]
                elif arr.shape[0] != frames:
                    fail(f"'{name}' has {arr.shape[0]} frames, expected {frames}")
                if not np.all(np.isfinite(arr)):
                    fail(f"'{name}' contains NaN or inf")
            if self.betas is not None and not np.all(np.isfinite(self.betas)):
                fail("'betas' contains NaN or inf")
        if self.joints is not None:
            j = self.joints
            if j.ndim != 3 or j.shape[2] != 3:
                fail(f"'joints' must have shape (T, J, 3), got {j.shape}")
            if frames is not None and j.shape[0] != frames:
                fail(f"'joints' has {j.shape[0]} frames, parameters have {frames}")
            frames = j.shape[0]
            if len(self.joint_ids) != j.shape[1]:
                fail(f"'joint_ids' names {len(self.joint_ids)} joints, array has {j.shape[1]}")
            if any(i < 0 or i >= NUM_JOINTS for i in self.joint_ids):
                fail("'joint_ids' must be SMPL-X joint ids in [0, 55)")
            if np.any(np.isinf(j)):
                fail("'joints' contains inf (NaN marks a missing joint; inf is not allowed)")
            if np.all(np.isnan(j)):
                fail("'joints' is all NaN")
        if not frames:
            fail("has zero frames")

    # ------------------------------------------------------------------ edits
    def slice(self, start: int, stop: int) -> "Motion":
        """Frames [start, stop) as a new Motion (metadata copied)."""
        changes = {n: getattr(self, n)[start:stop] for n in PARAM_FIELDS + ("joints",) if getattr(self, n) is not None}
        return dataclasses.replace(self, meta=dict(self.meta), **changes)

    def params_dict(self) -> dict[str, np.ndarray]:
        """The SMPL-X parameters present, as a dict (betas included when set)."""
        out = {n: getattr(self, n) for n in PARAM_FIELDS if getattr(self, n) is not None}
        if self.betas is not None:
            out["betas"] = self.betas
        return out

    # ------------------------------------------------------------------ conversions
    def to_smplx85(self) -> np.ndarray:
        """(T, 85) float32 in the ``smplx_85`` layout; betas padded/cut to 10."""
        if not self.has_params:
            raise MotionError(
                f"{self.meta.get('source', 'motion')}: smplx_85 needs SMPL-X parameters (fit joints first)"
            )
        t = self.num_frames
        out = np.zeros((t, SMPLX85_DIM), np.float32)
        out[:, SMPLX85_SLICES["global_orient"]] = self.global_orient
        out[:, SMPLX85_SLICES["body_pose"]] = self.body_pose
        out[:, SMPLX85_SLICES["transl"]] = self.transl
        if self.betas is not None:
            b = self.betas[:10]
            out[:, 75 : 75 + len(b)] = b
        return out

    @classmethod
    def from_smplx85(cls, array: np.ndarray, fps: float, meta: dict | None = None) -> "Motion":
        """Inverse of ``to_smplx85``. Betas are averaged over frames (one shape per clip)."""
        array = np.asarray(array, dtype=np.float32)
        if array.ndim != 2 or array.shape[1] != SMPLX85_DIM:
            raise MotionError(f"smplx_85 array must have shape (T, 85), got {array.shape}")
        return cls(
            fps=fps,
            global_orient=array[:, 0:3],
            body_pose=array[:, 3:66],
            transl=array[:, 72:75],
            betas=array[:, 75:85].mean(axis=0),
            meta=dict(meta or {}),
        )

    def compute_joints(self, body_model: BodyModel, batch: int = 4096) -> np.ndarray:
        """(T, 55, 3) float32 joint positions through ``body_model`` (a ``BodyModel``)."""
        if not self.has_params:
            raise MotionError(f"{self.meta.get('source', 'motion')}: has no SMPL-X parameters")
        import torch  # here, not at the top: reading a file needs no torch

        device = body_model.v_template.device
        dtype = body_model.v_template.dtype
        out = []
        with torch.no_grad():
            for s in range(0, self.num_frames, batch):
                part = {
                    n: torch.as_tensor(v[s : s + batch], device=device, dtype=dtype)
                    for n, v in self.params_dict().items()
                    if n != "betas"
                }
                betas = None if self.betas is None else torch.as_tensor(self.betas, device=device, dtype=dtype)
                out.append(body_model(betas=betas, **part).joints.cpu().numpy())
        return np.concatenate(out).astype(np.float32)

    def with_joints(self, body_model: BodyModel) -> "Motion":
        """This motion with ``joints`` (all 55) filled from its parameters."""
        return dataclasses.replace(
            self, joints=self.compute_joints(body_model), joint_ids=tuple(range(NUM_JOINTS)), meta=dict(self.meta)
        )
