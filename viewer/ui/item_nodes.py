"""The scene nodes of one item the app shows, and how they are built from its motion.

An item's nodes are made once (a mesh and its x-ray skeleton for a parameter motion, a
skeleton for a joint motion) and uploaded once; the app only recolours them and picks which
to draw. Building them is numpy / torch only, so it runs on the app's loading thread too.
``describe_load_error`` is the one-line message for a file that could not be read.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, Callable

from motionscope.engine.motion import Motion
from motionscope.viewer.scene import BodyMeshNode, Node, Scene


@dataclass
class ItemNodes:
    """GPU-facing scene nodes of one item (built once; the renderer uploads them once)."""

    mesh: Node | None
    skeleton: Node | None
    #: Floor height under this motion (``motion_scene.place_ground``), metres.
    ground_height: float = 0.0
    #: Joint-name labels, made the first time they are asked for.
    labels: Node | None = None

    def label_node(self) -> Node:
        if self.labels is None:
            from motionscope.viewer.scene import LabelsNode, SkeletonNode, default_joint_labels

            base = self.skeleton if self.mesh is None else SkeletonNode(self.mesh.joints)
            ids = [j for j in default_joint_labels() if j in base.joint_ids]
            self.labels = LabelsNode.joint_names(base, ids, name="labels")
        return self.labels


def build_item_nodes(motion: Motion, body_model: Callable[[], Any], previous: ItemNodes | None = None) -> ItemNodes:
    """A motion's nodes, made once: a mesh plus its x-ray skeleton for parameter motions
    (the scene panel toggles which are drawn), a skeleton for joint motions. Colours are
    applied from the item when drawn. ``body_model``: called for the ``BodyModel`` only when
    the motion has SMPL-X parameters (loading one is slow). ``previous``: the nodes of the
    version this motion replaces (an edit): its mesh data and floor height are kept."""
    from motionscope.viewer.body import body_mesh_node, skeleton_node
    from motionscope.viewer.motion_scene import motion_nodes, place_ground

    like = previous.mesh if previous is not None and isinstance(previous.mesh, BodyMeshNode) else None
    if motion.has_params:
        if like is not None:
            mesh = body_mesh_node(body_model(), motion, color=like.color, name=like.name, like=like)
        else:
            (mesh,) = motion_nodes(motion, body_model(), show="mesh")
        # The x-ray skeleton from the mesh's joints: forward kinematics runs once, not twice
        # (it is most of the load time of a long clip).
        posed = dataclasses.replace(motion, joints=mesh.joints, joint_ids=tuple(range(mesh.joints.shape[1])))
        skeleton = skeleton_node(posed, body_joints_only=True, name=f"{mesh.name} skeleton")
        skeleton.joint_radius, skeleton.bone_radius = 0.018, 0.010  # thin: drawn inside the mesh
    else:
        mesh, (skeleton,) = None, motion_nodes(motion, None, show="skeleton")
    if previous is not None:  # an edited clip keeps its floor: no jumping while editing
        ground = previous.ground_height
    else:
        ground = place_ground(Scene(nodes=[n for n in (mesh, skeleton) if n is not None]))
    return ItemNodes(mesh=mesh, skeleton=skeleton, ground_height=ground)


def describe_load_error(path: str, err: Exception) -> str:
    """One line naming the file and the problem (loader messages already start with the path)."""
    text = str(err).strip() or type(err).__name__
    if isinstance(err, OSError) and err.strerror:
        text = err.strerror
    return text if text.startswith(path) else f"{path}: {text}"
