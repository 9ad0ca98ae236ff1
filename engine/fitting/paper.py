"""The paper's optimiser (A.1): Adam on axis-angle global_orient, transl and body_pose, all
frames together, loss = joint MSE over the fitting joints + weight x angular velocity.

Kept faithful on purpose, as the baseline the default recipe is measured against: with
lr 1e-3 each parameter moves about 1e-3 per step, so in 300 steps a zero-initialised joint
turns at most ~0.3 rad; bent knees and elbows stay far off (``docs/architecture.md``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING
import torch

from motionscope.engine.fitting.init import kabsch_root_init
from motionscope.engine.fitting.losses import paper_loss, per_frame_joint_error
from motionscope.engine.fitting.targets import POSED_JOINTS, FitTargets
from motionscope.engine.rotations import matrix_to_axis_angle

if TYPE_CHECKING:
    from motionscope.engine.body_model import BodyModel
    from motionscope.engine.fitting.history import FitHistory
    from motionscope.engine.fitting.recipes import PaperRecipe

Tensor = torch.Tensor


def fit_paper(
    body: BodyModel,
    targets: FitTargets,
    fps: float,
    recipe: PaperRecipe,
    fit_shape: bool = False,
    betas: Tensor | None = None,
    history: FitHistory | None = None,
    pair_mask: Tensor | None = None,
) -> dict:
    """Run the paper recipe. Returns a dict of tensors: global_orient (T, 3), transl (T, 3),
    body_pose (T, 63), betas (S,) or None, joints (T, 55, 3), losses, iterations.
    ``pair_mask`` (T-1,) is False between sequences fitted together in one batch."""
    t = targets.num_frames
    dtype, device = targets.joints.dtype, targets.joints.device
    rest = body.rest_joints(betas)[0] if betas is not None else body.rest_joints()[0]
    root_rot, transl0 = kabsch_root_init(targets, rest, recipe.kabsch_joints)
    global_orient = matrix_to_axis_angle(root_rot).detach().clone().requires_grad_(True)
    transl = transl0.detach().clone().requires_grad_(True)
    body_pose = torch.zeros(t, 63, dtype=dtype, device=device, requires_grad=True)
    params = [global_orient, transl, body_pose]
    if fit_shape:
        betas = (
            torch.zeros(body.num_betas, dtype=dtype, device=device) if betas is None else betas.detach().clone()
        ).requires_grad_(True)
        params.append(betas)
    optimizer = torch.optim.Adam(params, lr=recipe.lr)
    fit_idx = list(targets.fit_ids)

    def evaluate():
        rot = body.full_pose_matrices(global_orient, body_pose)
        out = body.joints_from_rotmats(rot, transl, betas)
        losses = paper_loss(
            out.joints[:, fit_idx],
            targets.joints,
            targets.mask,
            rot[:, : len(POSED_JOINTS)],
            fps,
            recipe.angvel_weight,
            pair_mask,
        )
        return out.joints, losses

    for it in range(recipe.iterations + 1):
        optimizer.zero_grad(set_to_none=True)
        joints, losses = evaluate()
        if history is not None:
            pred = joints[:, fit_idx].detach()
            history.maybe_record(
                it,
                pred,
                per_frame_joint_error(pred, targets.joints, targets.mask),
                {k: float(v.detach()) for k, v in losses.items()},
            )
        if it == recipe.iterations:
            break  # the last evaluation is the final state; no step after it
        losses["total"].backward()
        optimizer.step()
    return {
        "global_orient": global_orient.detach(),
        "transl": transl.detach(),
        "body_pose": body_pose.detach(),
        "betas": None if betas is None else betas.detach(),
        "joints": joints.detach(),
        "losses": {k: float(v.detach()) for k, v in losses.items()},
        "iterations": recipe.iterations,
    }
