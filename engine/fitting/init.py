"""Initial SMPL-X parameters from target joints, batched over frames.

Two initialisations:

- ``kabsch_root_init`` (the paper's): a batched Kabsch alignment of joints 0, 1, 2 (pelvis,
  hips) of the body's rest pose onto the targets gives global_orient and the translation;
  the translation is then corrected for the pelvis shift (the rest pelvis's offset from the
  model origin); body_pose starts at zero.
- ``analytic_init`` (the default recipe's): every joint rotation, down the tree, from bone
  directions. A joint with two or more observed children is aligned to all of their
  directions at once (Procrustes, grandchildren added at a lower weight to keep it well
  posed); a joint with one child gets the smallest rotation (swing) that points its bone at
  the child; an unobserved joint keeps its rest rotation (its parent aims through it). The twist about such a bone is invisible in joint positions; the minimal swing
  keeps it continuous over time (no flips for the optimiser to undo).

Shapes: T frames, P = 22 posed joints (pelvis + 21 body joints), rotations (T, P, 3, 3) local.
"""

from __future__ import annotations

import torch

from motionscope.engine.fitting.targets import POSED_JOINTS, FitTargets
from motionscope.engine.rotations import align_vectors, axis_angle_to_matrix, kabsch
from motionscope.engine.skeleton import SMPLX_PARENTS

Tensor = torch.Tensor

#: Joints the paper's Kabsch aligns (pelvis, left hip, right hip).
PAPER_KABSCH_JOINTS: tuple[int, ...] = (0, 1, 2)

#: Weight of grandchildren relative to children when a joint with several observed children
#: is aligned to their directions: they keep the alignment well-posed when children coincide
#: with the joint (e.g. a mocap skeleton whose clavicles start at the spine's end). Used only
#: in frames where fewer than two children give a direction.
GRANDCHILD_WEIGHT = 0.01
#: Offsets shorter than this (m) carry no direction and are left out of the alignment.
MIN_BONE = 1e-3


def _unit(v: Tensor, eps: float = 1e-9) -> Tensor:
    return v / v.norm(dim=-1, keepdim=True).clamp_min(eps)


def swing_rotation(a: Tensor, b: Tensor) -> Tensor:
    """Smallest rotation taking unit vectors a (..., 3) to b (..., 3) -> (..., 3, 3).

    Antiparallel inputs get a half turn about an axis perpendicular to a.
    """
    cross = torch.cross(a, b, dim=-1)
    sin = cross.norm(dim=-1, keepdim=True)
    cos = (a * b).sum(-1, keepdim=True)
    angle = torch.atan2(sin, cos)
    # A perpendicular fallback axis for a ~ -b (and harmless otherwise: angle ~ 0 when a ~ b).
    helper = torch.zeros_like(a)
    helper[..., 0] = 1.0
    alt = torch.cross(a, helper, dim=-1)
    helper2 = torch.zeros_like(a)
    helper2[..., 1] = 1.0
    alt = torch.where(alt.norm(dim=-1, keepdim=True) < 1e-3, torch.cross(a, helper2, dim=-1), alt)
    axis = torch.where(sin > 1e-7, cross / sin.clamp_min(1e-12), _unit(alt))
    return axis_angle_to_matrix(axis * angle)


def _root_translation(pelvis_target: Tensor, rest_pelvis: Tensor) -> Tensor:
    """SMPL-X rotates about the rest pelvis, so transl = target pelvis - rest pelvis
    (the paper's "pelvis shift" correction)."""
    return pelvis_target - rest_pelvis


def kabsch_root_init(
    targets: FitTargets, rest: Tensor, joints: tuple[int, ...] = PAPER_KABSCH_JOINTS
) -> tuple[Tensor, Tensor]:
    """Global orientation and translation from a batched Kabsch of rest joints onto targets.

    Args:
        targets: prepared targets (must contain ``joints``; their filled positions are used).
        rest: (55, 3) rest joints of the body (with its betas), metres.
    Returns:
        (global_orient (T, 3, 3), transl (T, 3)).
    """
    cols = [targets.column(j) for j in joints]
    if any(c is None for c in cols):
        missing = [j for j, c in zip(joints, cols, strict=True) if c is None]
        raise ValueError(f"Kabsch initialisation needs joints {joints}; the input lacks {missing}")
    template = rest[list(joints)] - rest[0]  # pelvis-centred template
    tgt = targets.filled[:, cols]
    rot, t = kabsch(template.expand(tgt.shape[0], -1, -1), tgt)
    # The template's pelvis is at the origin, so t is where the pelvis goes.
    return rot, _root_translation(t, rest[0])


def analytic_init(targets: FitTargets, rest: Tensor) -> tuple[Tensor, Tensor]:
    """Every posed joint's rotation from bone directions, root first.

    Args:
        targets: prepared targets.
        rest: (55, 3) rest joints of the body (with its betas), metres.
    Returns:
        (local rotations (T, 22, 3, 3) of ``POSED_JOINTS``, transl (T, 3)).
    """
    y = targets.filled
    num_frames = y.shape[0]
    eye = torch.eye(3, dtype=y.dtype, device=y.device).expand(num_frames, 3, 3)
    observed = set(targets.fit_ids)

    # Nearest observed joints strictly below each joint (through unobserved ones).
    def observed_below(j: int) -> list[int]:
        out = []
        for c, p in enumerate(SMPLX_PARENTS):
            if p == j:
                out.extend([c] if c in observed else observed_below(c))
        return out

    glob: dict[int, Tensor] = {}
    pos: dict[int, Tensor] = {}  # pivot positions: the target where observed, else predicted
    local = []
    for j in POSED_JOINTS:
        parent = SMPLX_PARENTS[j]
        g_parent = eye if parent < 0 else glob[parent]
        if j in observed:
            pos[j] = y[:, targets.column(j)]
        else:  # carried down from the parent's frame
            pos[j] = pos[parent] + (g_parent @ (rest[j] - rest[parent]).unsqueeze(-1)).squeeze(-1)
        below = observed_below(j)
        if not below or (j not in observed and parent >= 0):
            # Nothing observed below: the rotation cannot be seen. An unobserved joint between
            # observed ones (CMU has no spine2) stays at rest too: its parent already aimed the
            # rest chain through it at the observed joint; swinging it as well folds the chain
            # wherever the target's segment is shorter than the body's.
            g = g_parent
        elif len(below) >= 2:
            deeper = [k for c in below for k in observed_below(c)]
            joints = below + deeper
            src = rest[joints] - rest[j]
            dst = y[:, [targets.column(c) for c in joints]] - pos[j].unsqueeze(1)
            weight = torch.tensor(
                [1.0] * len(below) + [GRANDCHILD_WEIGHT] * len(deeper), dtype=y.dtype, device=y.device
            )
            weight = weight * (src.norm(dim=-1) > MIN_BONE) * (dst.norm(dim=-1) > MIN_BONE)
            # Grandchildren only where fewer than two children give a direction.
            enough = (weight[:, : len(below)] > 0).sum(-1, keepdim=True) >= 2
            weight = torch.cat([weight[:, : len(below)], torch.where(enough, 0.0, weight[:, len(below) :])], dim=1)
            g = align_vectors(_unit(src).expand(num_frames, -1, -1), _unit(dst), weight)
        else:
            c = below[0]
            bone = y[:, targets.column(c)] - pos[j]
            carried = _unit((g_parent @ (rest[c] - rest[j]).unsqueeze(-1)).squeeze(-1))
            # Smallest rotation pointing the bone at its child: twist about the bone cannot be
            # seen from one child; keeping it minimal keeps it continuous over time.
            swing = swing_rotation(carried, _unit(bone))
            ok = (bone.norm(dim=-1) > MIN_BONE)[:, None, None]
            g = torch.where(ok, swing @ g_parent, g_parent)
        glob[j] = g
        local.append(g_parent.transpose(-1, -2) @ g)
    transl = _root_translation(pos[0], rest[0])
    return torch.stack(local, dim=1), transl
