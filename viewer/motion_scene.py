"""Scenes from motions: what ``motionscope render``, ``demo`` and the app show for a file.

``motion_scene([motion, ...], body_model)`` makes one scene holding every motion (overlaid,
each in its own colour); for side by side, make one scene per motion. Motions with SMPL-X
parameters show as a skinned body mesh, joint-only motions as a skeleton (``show`` picks).
Frame a scene's camera with ``camera.frame_camera(scene.extent(), aspect, preset)``.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from motionscope.viewer.body import body_mesh_node, skeleton_node
from motionscope.viewer.options import SHOW_CHOICES
from motionscope.viewer.scene import BODY_COLORS, BodyMeshNode, LabelsNode, Scene, SkeletonNode, default_joint_labels

# Skeleton colours when several skeletons share one scene (the first keeps left/right colours).
_OVERLAY_COLORS = (None, (0.86, 0.36, 0.40), (0.30, 0.66, 0.45), (0.58, 0.44, 0.80))


def motion_nodes(motion, body_model=None, show: str = "auto", index: int = 0, labels: bool = False) -> list:
    """Scene nodes for one motion.

    Args:
        motion: a ``Motion``.
        body_model: a ``BodyModel``; needed for the mesh, and for a skeleton of a
            parameter-only motion.
        show: ``auto`` (mesh when the motion has parameters, else skeleton), ``mesh``,
            ``skeleton`` or ``both``.
        index: which colour of the palette (several motions in one scene).
        labels: also label the main joints with their names.
    """
    if show not in SHOW_CHOICES:
        raise ValueError(f"show must be one of {', '.join(SHOW_CHOICES)}, got {show!r}")
    source = motion.meta.get("source", "motion")
    want_mesh = show in ("mesh", "both") or (show == "auto" and motion.has_params)
    want_skeleton = show in ("skeleton", "both") or (show == "auto" and not motion.has_params)
    if want_mesh and not motion.has_params:
        raise ValueError(f"{source}: has joints only, so there is no body mesh to show (use the skeleton)")
    if want_mesh and body_model is None:
        raise ValueError(f"{source}: a body model is needed to show the mesh")
    nodes = []
    if want_mesh:
        nodes.append(
            body_mesh_node(
                body_model, motion, color=BODY_COLORS[index % len(BODY_COLORS)], name=f"{_short(source)} body"
            )
        )
    if want_skeleton:
        color = _OVERLAY_COLORS[index % len(_OVERLAY_COLORS)]
        skeleton = skeleton_node(
            motion, body_model, color=color, name=f"{_short(source)} skeleton", body_joints_only=want_mesh
        )
        if want_mesh:  # drawn inside the mesh: thinner so it reads as an x-ray guide
            skeleton.joint_radius, skeleton.bone_radius = 0.018, 0.010
        nodes.append(skeleton)
    if labels:
        base = next(n for n in nodes if isinstance(n, (SkeletonNode, BodyMeshNode)))
        if isinstance(base, BodyMeshNode):
            base = SkeletonNode(base.joints)
        ids = [j for j in default_joint_labels() if j in base.joint_ids]
        nodes.append(LabelsNode.joint_names(base, ids, name=f"{_short(source)} labels"))
    return nodes


def motion_scene(motions: Sequence, body_model=None, show: str = "auto", labels: bool = False) -> Scene:
    """One scene with every motion in ``motions`` overlaid; fps from the first one; the
    ground placed under the bodies (``place_ground``)."""
    scene = Scene(fps=float(motions[0].fps))
    for i, motion in enumerate(motions):
        for node in motion_nodes(motion, body_model, show, index=i, labels=labels):
            scene.add(node)
    place_ground(scene)
    return scene


def lowest_points(node) -> np.ndarray:
    """(T',) lowest y of a node over a sample of up to 64 of its frames, metres.

    For a body mesh this skins the rest vertices on the CPU for those frames (the GPU does
    it for drawing); for point nodes it is the lowest point.
    """
    pts = node.points()
    t = pts.shape[0]
    frames = np.unique(np.linspace(0, t - 1, min(t, 64)).astype(int))
    if isinstance(node, BodyMeshNode):
        row_y = node.transforms[frames][:, :, 1, :]  # (F, 55, 4): the y row of each [R | t]
        rest = np.concatenate([node.rest_vertices, np.ones((len(node.rest_vertices), 1), np.float32)], axis=1)
        y = np.zeros((len(frames), len(rest)), np.float32)
        for k in range(node.skin_joints.shape[1]):
            y += node.skin_weights[:, k] * np.einsum("fvc,vc->fv", row_y[:, node.skin_joints[:, k]], rest)
        return y.min(axis=1)
    low = np.nanmin(pts[frames][..., 1], axis=1)
    radius = getattr(node, "joint_radius", 0.0)
    return low - radius


def place_ground(scene: Scene, below: float = -0.08) -> float:
    """Put the floor at y = 0 unless the bodies are clearly below it (e.g. a root-centred
    joint file, or a zero-translation parameter clip): then at their typical lowest point.
    A body floating above y = 0 keeps the floor at 0 — floating is worth seeing.

    Returns the chosen ground height (also set on ``scene``).
    """
    lows = [lowest_points(n) for n in scene.nodes if n.points() is not None]
    lows = [l[np.isfinite(l)] for l in lows]
    lows = [l for l in lows if l.size]
    height = 0.0
    if lows:
        low = float(np.percentile(np.concatenate(lows), 10))
        if low < below:
            height = low
    scene.ground_height = height
    return height


def _short(path: str) -> str:
    import os

    return os.path.basename(str(path))
