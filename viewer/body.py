"""Scene nodes from motions: a skinned body mesh or a skeleton, computed once at load.

The body mesh is skinned on the GPU (``shaders/skinned_mesh.vert``): here we only run the
body model's forward kinematics once for all frames (batched, no vertices) and keep
per-frame joint transforms. SMPL-X pose correctives (``posedirs``) are not applied on the
GPU; for the real SMPL-X model that differs from ``BodyModel.forward`` by a few millimetres
around bent joints (the joints themselves are exact).
"""

from __future__ import annotations

import numpy as np

from motionscope.engine.skeleton import NUM_JOINTS
from motionscope.viewer.scene import BODY_COLORS, BodyMeshNode, SkeletonNode

SKIN_INFLUENCES = 4


def top_skin_weights(weights: np.ndarray, k: int = SKIN_INFLUENCES) -> tuple[np.ndarray, np.ndarray]:
    """(V, 55) skin weights -> (V, k) int32 joint ids and (V, k) float32 weights summing to 1."""
    w = np.asarray(weights, np.float64)
    ids = np.argsort(-w, axis=1)[:, :k]
    top = np.take_along_axis(w, ids, axis=1)
    top /= np.maximum(top.sum(axis=1, keepdims=True), 1e-12)
    return ids.astype(np.int32), top.astype(np.float32)


def joint_transforms(body_model, motion, batch: int = 1024) -> tuple[np.ndarray, np.ndarray]:
    """Per-frame world joint transforms of a parameter motion.

    Returns (T, 55, 3, 4) float32 affine [R_j | t_j] mapping a shaped rest vertex bound to
    joint j to its posed world position, and (T, 55, 3) float32 world joints.
    """
    import torch  # here: a joints-only motion is drawn without importing torch

    device, dtype = body_model.v_template.device, body_model.v_template.dtype
    betas = None if motion.betas is None else torch.as_tensor(motion.betas, device=device, dtype=dtype)
    with torch.no_grad():
        rest = body_model.rest_joints(betas)[0]  # (55, 3)
        transforms, joints = [], []
        params = {n: v for n, v in motion.params_dict().items() if n != "betas"}
        for s in range(0, motion.num_frames, batch):
            part = {n: torch.as_tensor(v[s : s + batch], device=device, dtype=dtype) for n, v in params.items()}
            out = body_model(betas=betas, **part)
            r = out.rotmats  # (B, 55, 3, 3) world rotations
            t = out.joints - torch.einsum("bjcd,jd->bjc", r, rest)
            transforms.append(torch.cat([r, t[..., None]], dim=-1).cpu().numpy())
            joints.append(out.joints.cpu().numpy())
    return np.concatenate(transforms).astype(np.float32), np.concatenate(joints).astype(np.float32)


def body_mesh_node(
    body_model, motion, color=BODY_COLORS[0], name: str = "body", like: BodyMeshNode | None = None
) -> BodyMeshNode:
    """A ``BodyMeshNode`` for a motion with SMPL-X parameters, through ``body_model``.

    ``like``: a node made earlier with the same body model (an edited version of the same
    clip): its faces and skin weights are reused, and its rest mesh and normals too when the
    shape is the same, so only the per-frame transforms are new (the token scrubber rebuilds
    the decoded body after every edit).
    """
    import torch  # here: a joints-only motion is drawn without importing torch

    device, dtype = body_model.v_template.device, body_model.v_template.dtype
    betas = None if motion.betas is None else torch.as_tensor(motion.betas, device=device, dtype=dtype)
    with torch.no_grad():
        rest_vertices = body_model.shaped_vertices(betas)[0].cpu().numpy()
    if like is not None:
        faces, ids, weights = like.faces, like.skin_joints, like.skin_weights
        same_shape = like.rest_vertices.shape == rest_vertices.shape and np.array_equal(
            like.rest_vertices, rest_vertices
        )
        normals = like.rest_normals if same_shape else None
    else:
        faces = np.asarray(body_model.faces, np.int32)
        ids, weights = top_skin_weights(body_model.lbs_weights.cpu().numpy())
        normals = None
    transforms, joints = joint_transforms(body_model, motion)
    return BodyMeshNode(
        rest_vertices, faces, ids, weights, transforms, joints, color=color, name=name, rest_normals=normals
    )


def skeleton_node(
    motion, body_model=None, color=None, name: str = "skeleton", body_joints_only: bool = False
) -> SkeletonNode:
    """A ``SkeletonNode`` for a motion: its joints, or joints computed through ``body_model``.

    ``body_joints_only`` keeps the pelvis + 21 body joints (and drops hands, jaw, eyes).
    """
    if motion.joints is not None:
        joints, ids = motion.joints, motion.joint_ids
    elif body_model is not None:
        joints, ids = motion.compute_joints(body_model), tuple(range(NUM_JOINTS))
    else:
        raise ValueError(f"{motion.meta.get('source', 'motion')}: has no joints; a body model is needed")
    if body_joints_only:
        keep = [c for c, j in enumerate(ids) if j < 22]
        joints, ids = joints[:, keep], tuple(ids[c] for c in keep)
    return SkeletonNode(joints, ids, color=color, name=name)
