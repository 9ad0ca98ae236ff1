"""The one body model: SMPL-X linear blend skinning over a file in the official SMPL-X npz format.

``BodyModel.forward`` takes SMPL-X parameters (batched over frames) and returns the 55
regressed joints and, on request, the skinned vertices — the same numbers the ``smplx``
package computes for the same file (tested against it). The default body motionscope ships
is not a second implementation: it is a generated file in this format
(``motionscope.assets_procedural.body``), loaded through this class like the real
``SMPLX_NEUTRAL.npz``.

Shapes below use B for the batch (usually frames), V for vertices, S for shape betas.
Units: metres, radians.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np
import torch

from motionscope.engine.rotations import axis_angle_to_matrix
from motionscope.engine.skeleton import NUM_BODY_JOINTS, NUM_JOINTS, SMPLX_PARENTS

Tensor = torch.Tensor

# key -> (description of the expected shape, check). V and S are read off the file.
_NUM_POSE_FEATURES = (NUM_JOINTS - 1) * 9  # 486 pose-corrective inputs


#: Keys the model reads; anything else in a file (pickled dicts, UV maps) is ignored.
_ARRAY_KEYS = (
    "v_template",
    "f",
    "weights",
    "J_regressor",
    "kintree_table",
    "shapedirs",
    "posedirs",
    "hands_meanl",
    "hands_meanr",
)


class BodyModelError(ValueError):
    """A body-model file is missing, unreadable, or has a wrong key or shape."""


@dataclass
class BodyOutput:
    """What ``BodyModel.forward`` returns.

    joints:   (B, 55, 3) world positions of the regressed SMPL-X joints, metres.
    vertices: (B, V, 3) skinned vertices, or None when not requested.
    rotmats:  (B, 55, 3, 3) world (global) rotation of each joint's frame.
    """

    joints: Tensor
    vertices: Tensor | None
    rotmats: Tensor


def _validate(data: Mapping[str, np.ndarray], source: str) -> None:
    def fail(msg: str) -> None:
        raise BodyModelError(f"{source}: {msg}")

    for key in ("v_template", "f", "weights", "J_regressor", "kintree_table", "shapedirs"):
        if key not in data:
            fail(
                f"missing key '{key}' (an SMPL-X npz needs v_template, f, weights, "
                "J_regressor, kintree_table, shapedirs)"
            )
    v = np.asarray(data["v_template"])
    if v.ndim != 2 or v.shape[1] != 3 or v.shape[0] < 1:
        fail(f"'v_template' must have shape (V, 3), got {v.shape}")
    n_verts = v.shape[0]
    expected = {
        "f": (None, 3),
        "weights": (n_verts, NUM_JOINTS),
        "J_regressor": (NUM_JOINTS, n_verts),
        "kintree_table": (2, NUM_JOINTS),
    }
    for key, shape in expected.items():
        arr = np.asarray(data[key])
        if arr.ndim != len(shape) or any(s is not None and s != a for s, a in zip(shape, arr.shape, strict=True)):
            want = "(" + ", ".join("N" if s is None else str(s) for s in shape) + ")"
            fail(f"'{key}' must have shape {want}, got {arr.shape}")
    sd = np.asarray(data["shapedirs"])
    if sd.ndim != 3 or sd.shape[:2] != (n_verts, 3):
        fail(f"'shapedirs' must have shape ({n_verts}, 3, S), got {sd.shape}")
    if "posedirs" in data:
        pd = np.asarray(data["posedirs"])
        if pd.shape != (n_verts, 3, _NUM_POSE_FEATURES):
            fail(f"'posedirs' must have shape ({n_verts}, 3, {_NUM_POSE_FEATURES}), got {pd.shape}")
    for key in ("hands_meanl", "hands_meanr"):
        if key in data and np.asarray(data[key]).reshape(-1).shape != (45,):
            fail(f"'{key}' must have 45 values, got shape {np.asarray(data[key]).shape}")
    faces = np.asarray(data["f"])
    if faces.size and (faces.min() < 0 or faces.max() >= n_verts):
        fail(f"'f' indexes vertices outside [0, {n_verts})")
    parents = np.asarray(data["kintree_table"])[0].astype(np.int64)
    parents[0] = -1
    if tuple(parents.tolist()) != SMPLX_PARENTS:
        fail("'kintree_table' is not the SMPL-X 55-joint tree")
    for key in ("v_template", "weights", "J_regressor", "shapedirs"):
        if not np.all(np.isfinite(np.asarray(data[key], dtype=np.float64))):
            fail(f"'{key}' contains NaN or inf")


class BodyModel(torch.nn.Module):
    """SMPL-X linear blend skinning, differentiable, batched.

    Args:
        data: arrays of an SMPL-X npz (see ``from_file``).
        num_betas: how many shape coefficients ``forward`` accepts (capped by the file).
        flat_hand_mean: like ``smplx``: when False, the file's ``hands_mean{l,r}`` is added
            to the hand poses, so zero hand pose means the relaxed mean hand.
        source: a name for error messages (the file path).
    """

    # Buffers (``register_buffer``), declared for the type checker.
    v_template: Tensor
    shapedirs: Tensor
    J_regressor: Tensor
    lbs_weights: Tensor
    posedirs: Tensor | None
    hands_meanl: Tensor
    hands_meanr: Tensor
    _joint_shapedirs: Tensor | None

    def __init__(
        self,
        data: Mapping[str, np.ndarray],
        num_betas: int = 10,
        flat_hand_mean: bool = False,
        source: str = "<body model>",
        dtype: torch.dtype = torch.float32,
    ):
        super().__init__()
        _validate(data, source)
        self.source = source
        f32 = lambda key: torch.as_tensor(np.asarray(data[key], dtype=np.float64), dtype=dtype)
        shapedirs = np.asarray(data["shapedirs"], dtype=np.float64)
        # As in smplx: a full SMPL-X shapedirs holds 300 shape then 100 expression
        # directions; a smaller one (the 10+10 release, our generated body) 10 shape first.
        shape_cols = 300 if shapedirs.shape[-1] >= 300 else min(10, shapedirs.shape[-1])
        self.num_betas = int(min(num_betas, shape_cols))
        n_verts = np.asarray(data["v_template"]).shape[0]

        self.register_buffer("v_template", f32("v_template"))
        self.register_buffer("shapedirs", torch.as_tensor(shapedirs[:, :, : self.num_betas], dtype=dtype))
        self.register_buffer("J_regressor", f32("J_regressor"))
        self.register_buffer("lbs_weights", f32("weights"))
        if "posedirs" in data and np.any(np.asarray(data["posedirs"])):
            pd = np.asarray(data["posedirs"], dtype=np.float64).reshape(n_verts * 3, -1).T
            self.register_buffer("posedirs", torch.as_tensor(pd, dtype=dtype))  # (486, V*3)
        else:
            self.posedirs = None
        zeros45 = np.zeros(45)
        use_mean = not flat_hand_mean
        self.register_buffer(
            "hands_meanl",
            torch.as_tensor(
                np.asarray(data.get("hands_meanl", zeros45), dtype=np.float64).reshape(45) * use_mean, dtype=dtype
            ),
        )
        self.register_buffer(
            "hands_meanr",
            torch.as_tensor(
                np.asarray(data.get("hands_meanr", zeros45), dtype=np.float64).reshape(45) * use_mean, dtype=dtype
            ),
        )
        self.faces = np.asarray(data["f"], dtype=np.int64)
        self.parents = np.asarray(SMPLX_PARENTS, dtype=np.int64)

        self._all_joints = tuple(range(NUM_JOINTS))
        self._chain_plans: dict[tuple[int, ...], tuple] = {}  # joint subset -> _chain_plan

    def content_hash(self) -> str:
        """SHA-256 (hex) of what this model computes with: its arrays, faces and number of
        betas, not its file name (a copied or renamed file hashes the same). A fit records it,
        so a rerun with another body model refits."""
        cached = getattr(self, "_content_hash", None)
        if cached is None:
            import hashlib

            h = hashlib.sha256(f"num_betas={self.num_betas}".encode())
            for name, buffer in sorted(self.named_buffers()):
                h.update(name.encode())
                h.update(buffer.detach().cpu().contiguous().numpy().tobytes())
            h.update(np.ascontiguousarray(self.faces).tobytes())
            cached = self._content_hash = h.hexdigest()
        return cached

    # ------------------------------------------------------------------ loading
    @classmethod
    def from_file(cls, path: str | os.PathLike, **kwargs: Any) -> "BodyModel":
        """Load an SMPL-X model file (``.npz``, official format). Errors name the file and key."""
        path = os.fspath(path)
        if not os.path.exists(path):
            raise BodyModelError(f"{path}: body model file not found")
        try:
            with np.load(path, allow_pickle=False) as npz:
                data = {}
                for k in npz.files:
                    try:
                        data[k] = npz[k]
                    except ValueError:
                        # The official files carry pickled dicts (joint2num, part2num) that the
                        # model does not use; never unpickle, only skip them.
                        if k in _ARRAY_KEYS:
                            raise BodyModelError(f"{path}: key '{k}' is a pickled object, not an array") from None
        except BodyModelError:
            raise
        except Exception as err:  # zipfile / format errors from numpy
            raise BodyModelError(f"{path}: not a readable SMPL-X .npz file ({err})") from None
        return cls(data, source=path, **kwargs)

    @property
    def num_vertices(self) -> int:
        return int(self.v_template.shape[0])

    # ------------------------------------------------------------------ pieces
    def shaped_vertices(self, betas: Tensor | None, batch: int = 1) -> Tensor:
        """(B, S) or (S,) betas -> (B, V, 3) rest vertices of that shape."""
        v = self.v_template.unsqueeze(0)
        if betas is None:
            return v.expand(batch, -1, -1)
        betas = self._betas(betas, batch)
        return v + torch.einsum("bs,vcs->bvc", betas, self.shapedirs)

    def rest_joints(self, betas: Tensor | None = None, batch: int = 1) -> Tensor:
        """(B, 55, 3) joint positions in the rest (T-) pose with zero translation."""
        return torch.einsum("jv,bvc->bjc", self.J_regressor, self.shaped_vertices(betas, batch))

    def _betas(self, betas: Tensor, batch: int) -> Tensor:
        betas = torch.as_tensor(betas, dtype=self.v_template.dtype, device=self.v_template.device)
        if betas.ndim == 1:
            betas = betas.unsqueeze(0)
        betas = betas[:, : self.num_betas]
        if betas.shape[1] < self.num_betas:
            betas = torch.nn.functional.pad(betas, (0, self.num_betas - betas.shape[1]))
        return betas.expand(batch, -1) if betas.shape[0] == 1 and batch > 1 else betas

    def full_pose_matrices(
        self,
        global_orient: Tensor,
        body_pose: Tensor,
        left_hand_pose: Tensor | None = None,
        right_hand_pose: Tensor | None = None,
        jaw_pose: Tensor | None = None,
        leye_pose: Tensor | None = None,
        reye_pose: Tensor | None = None,
    ) -> Tensor:
        """Axis-angle parameters -> (B, 55, 3, 3) local joint rotations in joint-id order.

        global_orient (B, 3), body_pose (B, 63); the optional jaw / eye (B, 3) and hand (B, 45)
        poses are zero when None, and the hands' mean pose (``flat_hand_mean``) is added as in
        ``forward``. When only the body is given (a fitter's optimisation loop), the other 33
        rotations are one constant block broadcast over the batch, not B x 33 conversions."""
        b = global_orient.shape[0]
        body = torch.cat([global_orient.reshape(b, 3), body_pose.reshape(b, 63)], dim=1)
        posed = axis_angle_to_matrix(body.reshape(b, NUM_BODY_JOINTS + 1, 3))
        rest = (jaw_pose, leye_pose, reye_pose, left_hand_pose, right_hand_pose)
        if all(p is None for p in rest):
            zeros = global_orient.new_zeros(9)
            tail = axis_angle_to_matrix(torch.cat([zeros, self.hands_meanl, self.hands_meanr]).reshape(-1, 3))
            return torch.cat([posed, tail.expand(b, -1, 3, 3)], dim=1)
        z3, z45 = global_orient.new_zeros(b, 3), global_orient.new_zeros(b, 45)
        tail = torch.cat(
            [
                (jaw_pose if jaw_pose is not None else z3).reshape(b, 3),
                (leye_pose if leye_pose is not None else z3).reshape(b, 3),
                (reye_pose if reye_pose is not None else z3).reshape(b, 3),
                (left_hand_pose if left_hand_pose is not None else z45).reshape(b, 45) + self.hands_meanl,
                (right_hand_pose if right_hand_pose is not None else z45).reshape(b, 45) + self.hands_meanr,
            ],
            dim=1,
        )
        return torch.cat([posed, axis_angle_to_matrix(tail.reshape(b, -1, 3))], dim=1)

    # ------------------------------------------------------------------ forward
    def forward(
        self,
        global_orient: Tensor,
        body_pose: Tensor,
        transl: Tensor | None = None,
        betas: Tensor | None = None,
        left_hand_pose: Tensor | None = None,
        right_hand_pose: Tensor | None = None,
        jaw_pose: Tensor | None = None,
        leye_pose: Tensor | None = None,
        reye_pose: Tensor | None = None,
        return_verts: bool = False,
    ) -> BodyOutput:
        """SMPL-X parameters -> joints (and vertices).

        Args:
            global_orient: (B, 3) axis-angle of the pelvis.
            body_pose: (B, 63) axis-angle of joints 1..21.
            transl: (B, 3) metres, added to everything (like ``smplx``).
            betas: (B, S) or (S,) shape coefficients.
            left_hand_pose / right_hand_pose: (B, 45); jaw_pose, leye_pose, reye_pose: (B, 3).
            return_verts: also skin the mesh (costs V x 55 per frame).
        """
        rotmats = self.full_pose_matrices(
            global_orient, body_pose, left_hand_pose, right_hand_pose, jaw_pose, leye_pose, reye_pose
        )
        return self.forward_rotmats(rotmats, transl=transl, betas=betas, return_verts=return_verts)

    def forward_rotmats(
        self, rotmats: Tensor, transl: Tensor | None = None, betas: Tensor | None = None, return_verts: bool = False
    ) -> BodyOutput:
        """Like ``forward`` but from (B, 55, 3, 3) local rotation matrices (for optimisers
        that parameterise rotations differently, e.g. 6D)."""
        if not return_verts:
            # Joints only: shape through the regressed shape directions (55 x 3 x S), never
            # the (B, V, 3) shaped mesh — 10,000 frames with betas would otherwise allocate 1.2 GB.
            return self.joints_from_rotmats(rotmats, transl=transl, betas=betas)
        b = rotmats.shape[0]
        v_shaped = self.shaped_vertices(betas, b)
        rest = torch.einsum("jv,bvc->bjc", self.J_regressor, v_shaped)
        glob_r, glob_p = self._kinematics(rotmats, rest)
        v_posed = v_shaped
        if self.posedirs is not None:
            eye = torch.eye(3, dtype=rotmats.dtype, device=rotmats.device)
            feat = (rotmats[:, 1:] - eye).reshape(b, -1)
            v_posed = v_posed + (feat @ self.posedirs).reshape(b, -1, 3)
        # Per-joint affine A_j(x) = R_j x + (p_j - R_j J_j), blended by the skin weights.
        offset = glob_p - torch.einsum("bjcd,bjd->bjc", glob_r, rest)
        a = torch.cat([glob_r.reshape(b, NUM_JOINTS, 9), offset], dim=-1)  # (B, 55, 12)
        blended = torch.einsum("vj,bjk->bvk", self.lbs_weights, a)
        r = blended[..., :9].reshape(b, -1, 3, 3)
        vertices = torch.einsum("bvcd,bvd->bvc", r, v_posed) + blended[..., 9:]
        joints = glob_p
        if transl is not None:
            t = transl.reshape(b, 1, 3)
            joints, vertices = joints + t, vertices + t
        return BodyOutput(joints=joints, vertices=vertices, rotmats=glob_r)

    def joints_from_rotmats(
        self,
        rotmats: Tensor,
        transl: Tensor | None = None,
        betas: Tensor | None = None,
        joint_ids: tuple[int, ...] | None = None,
        rest_offsets: Tensor | None = None,
    ) -> BodyOutput:
        """Joints-only ``forward_rotmats``, never touching the V vertices (for training losses
        over many frames). Shape enters through the J_regressor-projected shape directions
        (55, 3, S), exact because the regressor and the shape blend are both linear.

        Args:
            rotmats: (B, 55, 3, 3) local rotations, or (B, K, 3, 3) for the K ``joint_ids``.
            transl: (B, 3); betas: (B, S) or (S,).
            joint_ids: optional subset of joint ids that contains every member's parent
                (e.g. ``FIT_JOINTS_28``): only those joints are chained, in that order.
            rest_offsets: optional (55, 3) metres added to the rest joints (a fitter's
                retargeted skeleton, ``fitting.shape.rest_offsets``).
        Returns ``BodyOutput`` with joints (B, K, 3) and world rotmats (B, K, 3, 3), K = 55
        without ``joint_ids``.
        """
        b = rotmats.shape[0]
        rest = self.rest_joints(None, 1)
        if betas is not None:
            if getattr(self, "_joint_shapedirs", None) is None or self._joint_shapedirs.dtype != rest.dtype:
                self._joint_shapedirs = torch.einsum("jv,vcs->jcs", self.J_regressor, self.shapedirs)
            rest = rest + torch.einsum("bs,jcs->bjc", self._betas(betas, b), self._joint_shapedirs.to(rest.device))
        if rest_offsets is not None:
            rest = rest + rest_offsets.to(rest.dtype)
        rest = rest.expand(b, -1, -1)
        ids = None if joint_ids is None else tuple(int(j) for j in joint_ids)
        glob_r, glob_p = self._kinematics(rotmats, rest, ids)
        if transl is not None:
            glob_p = glob_p + transl.reshape(b, 1, 3)
        return BodyOutput(joints=glob_p, vertices=None, rotmats=glob_r)

    def _chain_plan(self, ids: tuple[int, ...]) -> tuple:
        """How to chain the parent-closed joint subset ``ids`` one tree depth at a time: level
        k's parents all lie in level k-1, so each level is one batched matmul (about a dozen
        for all 55 joints, not 55). Computed once per subset."""
        if ids not in self._chain_plans:
            pos = {j: i for i, j in enumerate(ids)}
            local_parent = []
            for j in ids:
                p = int(self.parents[j])
                if p >= 0 and p not in pos:
                    raise ValueError(f"joint_ids must contain every joint's parent: {j} lacks {p}")
                local_parent.append(pos[p] if p >= 0 else -1)
            parent_of = np.asarray(local_parent)
            depth = np.zeros(len(ids), np.int64)
            for i in np.argsort([self._depth_of(j) for j in ids], kind="stable"):
                depth[i] = 0 if parent_of[i] < 0 else depth[parent_of[i]] + 1
            levels = [np.flatnonzero(depth == d) for d in range(int(depth.max()) + 1)]
            in_level = np.zeros(len(ids), np.int64)
            for lv in levels:
                in_level[lv] = np.arange(len(lv))
            self._chain_plans[ids] = (
                torch.as_tensor(ids),
                [torch.as_tensor(lv) for lv in levels],
                [torch.as_tensor(in_level[parent_of[lv]]) for lv in levels[1:]],
                torch.as_tensor(np.argsort(np.concatenate(levels))),
                torch.as_tensor(parent_of),
            )
        return self._chain_plans[ids]

    def _depth_of(self, j: int) -> int:
        d = 0
        while self.parents[j] >= 0:
            j, d = int(self.parents[j]), d + 1
        return d

    def _kinematics(self, rotmats: Tensor, rest: Tensor, ids: tuple[int, ...] | None = None) -> tuple[Tensor, Tensor]:
        """Chain local rotations down the tree, over all 55 joints or the subset ``ids``.

        rotmats (B, 55, 3, 3) or (B, K, 3, 3) local, rest (B, 55, 3) rest joints ->
        global rotations (B, K, 3, 3) and positions (B, K, 3), without translation.
        """
        ids = self._all_joints if ids is None else ids
        sel, levels, parent_pos, unsort, local_parent = self._chain_plan(ids)
        if ids != self._all_joints:
            rest = rest[:, sel]
            if rotmats.shape[1] == NUM_JOINTS:
                rotmats = rotmats[:, sel]
        offsets = rest - rest[:, local_parent.clamp(min=0)]
        offsets = torch.where((local_parent < 0).view(1, -1, 1), rest, offsets)
        level_r = [rotmats[:, levels[0]]]
        level_p = [offsets[:, levels[0]]]
        for lv, ppos in zip(levels[1:], parent_pos, strict=True):
            pr = level_r[-1][:, ppos]
            level_r.append(pr @ rotmats[:, lv])
            level_p.append(level_p[-1][:, ppos] + torch.einsum("bjcd,bjd->bjc", pr, offsets[:, lv]))
        return torch.cat(level_r, dim=1)[:, unsort], torch.cat(level_p, dim=1)[:, unsort]
