"""Body shape (betas) from target joints with the pose held: an exact linear least squares.

SMPL-X rest joints are linear in betas (``J_regressor @ (v_template + shapedirs @ betas)``),
and with the global joint rotations G fixed, each posed joint is
``p_k = transl + sum_{a in chain(k)} G_parent(a) (offset_a + D_a betas)``, where ``D_a`` is the
change of bone ``a`` per unit of each beta. So betas and the per-frame translations solve one
small linear system; translations are eliminated per frame (they absorb the mean residual).
"""

from __future__ import annotations

import torch

from motionscope.engine.fitting.targets import FitTargets, ancestors_or_self
from motionscope.engine.skeleton import NUM_JOINTS, SMPLX_PARENTS

Tensor = torch.Tensor


def joint_shapedirs(body) -> Tensor:
    """(55, 3, S) change of each rest joint per unit beta."""
    return torch.einsum("jv,vcs->jcs", body.J_regressor, body.shapedirs)


def solve_betas(body, targets: FitTargets, global_rotmats: Tensor, joints: Tensor,
                transl: Tensor, betas: Tensor, prior: float,
                limit: float | None = None) -> tuple[Tensor, Tensor]:
    """Best betas and translations for the current global rotations.

    Args:
        body: BodyModel.
        targets: prepared targets (T, F).
        global_rotmats: (T, 55, 3, 3) world rotations of the current state.
        joints: (T, 55, 3) current joints (made with ``betas`` and ``transl``).
        transl: (T, 3) current translation; betas: (S,) current betas.
        prior: ridge weight (m^2 per frame): cost += prior * T * |betas|^2.
        limit: when a beta would exceed +-limit, the ridge is tripled until none does.
    Returns:
        (betas (S,), transl (T, 3)).
    """
    sj = joint_shapedirs(body).to(joints.dtype)            # (55, 3, S)
    parents = torch.as_tensor([max(p, 0) for p in SMPLX_PARENTS], device=sj.device)
    bone = sj - sj[parents]
    bone[0] = sj[0]                                        # the root "bone" is the rest pelvis
    g_parent = global_rotmats[:, parents].clone()
    g_parent[:, 0] = torch.eye(3, dtype=joints.dtype, device=joints.device)
    moved = torch.einsum("tacd,ads->tacs", g_parent, bone)  # (T, 55, 3, S)
    chain = torch.zeros(len(targets.fit_ids), NUM_JOINTS, dtype=joints.dtype, device=joints.device)
    for k, joint in enumerate(targets.fit_ids):
        chain[k, ancestors_or_self(joint)] = 1.0
    q = torch.einsum("ka,tacs->tkcs", chain, moved)          # (T, F, 3, S) d p_k / d betas
    base = joints[:, list(targets.fit_ids)] - transl[:, None] - torch.einsum("tkcs,s->tkc", q, betas)
    m = targets.mask.to(joints.dtype)[..., None]           # (T, F, 1)
    count = m.sum(1, keepdim=True).clamp_min(1)            # (T, 1, 1)
    # Eliminate each frame's translation: centre residual and Jacobian on the frame's mean.
    y = targets.joints - base
    y_c = (y - (y * m).sum(1, keepdim=True) / count) * m
    q_c = (q - (q * m[..., None]).sum(1, keepdim=True) / count[..., None]) * m[..., None]
    a = q_c.reshape(-1, q.shape[-1])
    ata, aty = a.T @ a, a.T @ y_c.reshape(-1)
    eye = torch.eye(q.shape[-1], dtype=a.dtype, device=a.device)
    # The weakest ridge whose solution stays within +-limit: unbiased for plausible shapes,
    # bounded where the betas would absorb a skeleton's different joint placement.
    weight = prior
    for _ in range(12):
        new_betas = torch.linalg.solve(ata + weight * targets.num_frames * eye, aty)
        if limit is None or float(new_betas.abs().max()) <= limit:
            break
        weight *= 3.0
    pred = base + torch.einsum("tkcs,s->tkc", q, new_betas)
    new_transl = ((targets.joints - pred) * m).sum(1) / count[:, 0]
    return new_betas, new_transl
