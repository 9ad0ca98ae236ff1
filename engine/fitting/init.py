"""Initial SMPL-X parameters from target joints, batched over frames.

Two initialisations:

- ``kabsch_root_init`` (the paper's): a batched Kabsch alignment of joints 0, 1, 2 (pelvis,
  hips) of the body's rest pose onto the targets gives global_orient and the translation;
  the translation is then corrected for the pelvis shift (the rest pelvis's offset from the
  model origin); body_pose starts at zero.
- ``analytic_init`` (the default recipe's): every joint rotation, down the tree, from bone
  directions. A joint with two or more observed children is aligned to all of their
  directions at once (Procrustes); a joint with one child gets the smallest rotation (swing)
  that points its bone at the child, and hips/shoulders also get the twist that puts the
  knee/elbow hinge axis across the bend plane, so knees and elbows bend about their own axis.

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

#: Knee and elbow flexion axes in the rest frame, keyed by the joint above them (hip,
#: shoulder) with (hinge joint, its child). Positive flexion about these axes bends knees
#: backwards and elbows forwards, the anatomical direction.
HINGES: dict[int, tuple[int, int, tuple[float, float, float]]] = {
    1: (4, 7, (1.0, 0.0, 0.0)), 2: (5, 8, (1.0, 0.0, 0.0)),
    16: (18, 20, (0.0, -1.0, 0.0)), 17: (19, 21, (0.0, 1.0, 0.0)),
}
#: sin(bend) at which the hinge twist takes full effect; a straighter limb fades it out,
#: because the bend plane (and so the twist) is undefined for a straight limb.
HINGE_FULL_BEND_SIN = 0.25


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


def _twist_to_plane(b: Tensor, hinge: Tensor, normal: Tensor) -> Tensor:
    """Rotation about unit axis b (..., 3) turning ``hinge`` towards ``normal`` in the plane
    perpendicular to b, scaled down as ``normal``'s length (sin of the bend) shrinks."""
    strength = (normal.norm(dim=-1, keepdim=True) / HINGE_FULL_BEND_SIN).clamp(max=1.0)
    h = _unit(hinge - (hinge * b).sum(-1, keepdim=True) * b)
    n = _unit(normal - (normal * b).sum(-1, keepdim=True) * b)
    angle = torch.atan2((b * torch.cross(h, n, dim=-1)).sum(-1, keepdim=True), (h * n).sum(-1, keepdim=True))
    s = strength * strength * (3 - 2 * strength)  # smoothstep: no kink where it saturates
    return axis_angle_to_matrix(b * angle * s)


def _root_translation(pelvis_target: Tensor, rest_pelvis: Tensor) -> Tensor:
    """SMPL-X rotates about the rest pelvis, so transl = target pelvis - rest pelvis
    (the paper's "pelvis shift" correction)."""
    return pelvis_target - rest_pelvis


def kabsch_root_init(targets: FitTargets, rest: Tensor,
                     joints: tuple[int, ...] = PAPER_KABSCH_JOINTS) -> tuple[Tensor, Tensor]:
    """Global orientation and translation from a batched Kabsch of rest joints onto targets.

    Args:
        targets: prepared targets (must contain ``joints``; their filled positions are used).
        rest: (55, 3) rest joints of the body (with its betas), metres.
    Returns:
        (global_orient (T, 3, 3), transl (T, 3)).
    """
    cols = [targets.column(j) for j in joints]
    if any(c is None for c in cols):
        missing = [j for j, c in zip(joints, cols) if c is None]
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
        if not below:
            g = g_parent  # nothing observed below: the rotation cannot be seen; keep it at rest
        elif len(below) >= 2:
            src = _unit(rest[below] - rest[j]).expand(num_frames, -1, -1)
            dst = _unit(y[:, [targets.column(c) for c in below]] - pos[j].unsqueeze(1))
            g = align_vectors(src, dst)
        else:
            c = below[0]
            bone = _unit(y[:, targets.column(c)] - pos[j])
            carried = _unit((g_parent @ (rest[c] - rest[j]).unsqueeze(-1)).squeeze(-1))
            g = swing_rotation(carried, bone) @ g_parent
            hinge = HINGES.get(j)
            if hinge is not None and hinge[0] == c and hinge[1] in observed:
                lower = y[:, targets.column(hinge[1])] - y[:, targets.column(c)]
                normal = torch.cross(bone, _unit(lower), dim=-1)
                axis = (g @ torch.as_tensor(hinge[2], dtype=y.dtype, device=y.device)
                        .expand(num_frames, 3).unsqueeze(-1)).squeeze(-1)
                g = _twist_to_plane(bone, axis, normal) @ g
        glob[j] = g
        local.append(g_parent.transpose(-1, -2) @ g)
    transl = _root_translation(pos[0], rest[0])
    return torch.stack(local, dim=1), transl
