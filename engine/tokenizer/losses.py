"""Training losses of Table A2: ``global``, ``local`` and ``local+global``.

All three compare a decoded clip with its target after both are turned back into SMPL-X
parameters (de-normalised ``smplx_85``) and, for positions, run through forward kinematics of
the body model that is passed in (``BodyModel.joints_from_rotmats``, joints only, differentiable).
Inputs are (B, T, 85) de-normalised features in the canonical frame of ``representation.py``.

- ``global`` (the paper's choice, the default): L1 between world joint positions (metres)
  of the 28 fitting joints (``FIT_JOINTS_28``: body, eyes and two knuckles per hand, which
  carry the head's and wrists' twist).
- ``local``: what each joint does relative to its parent, with no accumulation along the
  kinematic chain: L1 between root-relative joint positions (joint - pelvis, metres, same
  28 joints) + L1 between the local rotation matrices of the 22 body joints (the root's
  local rotation is global_orient) + L1 between root translations (metres).
- ``local+global``: the sum of the two.

Beside the kind, two terms any kind can add (weights in ``TrainSettings``):

- ``root_vel`` (``root_vel_weight``): L1 between the root's per-frame velocity (m/s, transl
  differences x fps) of the decoded and target clips. Root x/z leave the network as per-frame
  displacements that are summed; the position terms see a bias of a few millimetres a frame
  only once it has added up, this term sees it at every frame.
- ``latent_range_penalty`` (``latent_weight``): ``relu(|z| - bound)^2`` on the encoder's
  latents before FSQ's tanh. Past |z| of about 2 the tanh is flat (a code's level no longer
  moves), and a latent that drifts there stays saturated: most frames then share the
  extreme levels and few codes are used.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import torch
from torch import Tensor

from motionscope.engine.motion import SMPLX85_SLICES
from motionscope.engine.rotations import axis_angle_to_matrix
from motionscope.engine.skeleton import FIT_JOINTS_28

if TYPE_CHECKING:
    from motionscope.engine.body_model import BodyModel

LOSSES = ("global", "local", "local+global")
N_BODY_ROT = 22  # global_orient + 21 body joints


def _kinematics(features: Tensor, body_model: BodyModel) -> tuple[Tensor, Tensor, Tensor]:
    """(B, T, 85) -> local rotmats (B*T, 22, 3, 3) of the body joints, world positions
    (B*T, 28, 3) and world rotmats (B*T, 28, 3, 3) of ``FIT_JOINTS_28`` (ids 0-21 first).

    Only the 28 joints are chained (``joint_ids``): the six extra ones are leaves whose
    positions depend on their parents alone, so they get identity rotations."""
    b, t, _ = features.shape
    flat = features.reshape(b * t, -1).float()
    rot = torch.cat([flat[:, SMPLX85_SLICES["global_orient"]], flat[:, SMPLX85_SLICES["body_pose"]]], dim=1)
    local = axis_angle_to_matrix(rot.reshape(b * t, N_BODY_ROT, 3))
    leaves = torch.eye(3, dtype=local.dtype, device=local.device).expand(b * t, len(FIT_JOINTS_28) - N_BODY_ROT, 3, 3)
    out = body_model.joints_from_rotmats(
        torch.cat([local, leaves], dim=1),
        transl=flat[:, SMPLX85_SLICES["transl"]],
        betas=flat[:, SMPLX85_SLICES["betas"]],
        joint_ids=FIT_JOINTS_28,
    )
    return local, out.joints, out.rotmats


def reconstruction_loss(
    pred: Tensor,
    target: Tensor,
    body_model: BodyModel,
    kind: str = "global",
    root_vel_weight: float = 0.0,
    fps: float = 30.0,
) -> dict[str, Tensor]:
    """Loss terms for de-normalised (B, T, 85) ``pred`` and ``target``.

    Returns a dict with ``loss`` (the scalar to minimise) and its parts (``global_pos``,
    ``local_pos``, ``local_rot``, ``root_transl``: whichever the kind uses; ``root_vel``
    when ``root_vel_weight`` > 0, weighted), each an L1 mean.
    """
    if kind not in LOSSES:
        raise ValueError(f"unknown loss {kind!r}; choose one of {', '.join(LOSSES)}")
    pred_rot, pred_j, _ = _kinematics(pred, body_model)
    with torch.no_grad():
        tgt_rot, tgt_j, _ = _kinematics(target, body_model)
    terms: dict[str, Tensor] = {}
    tr = SMPLX85_SLICES["transl"]
    if kind in ("global", "local+global"):
        terms["global_pos"] = (pred_j - tgt_j).abs().mean()
    if kind in ("local", "local+global"):
        rel_p = pred_j - pred_j[:, :1]
        rel_t = tgt_j - tgt_j[:, :1]
        terms["local_pos"] = (rel_p - rel_t).abs().mean()
        terms["local_rot"] = (pred_rot - tgt_rot).abs().mean()
        terms["root_transl"] = (pred[..., tr].float() - target[..., tr].float()).abs().mean()
    if root_vel_weight > 0 and pred.shape[1] > 1:
        vel_p = pred[:, 1:, tr].float() - pred[:, :-1, tr].float()
        vel_t = target[:, 1:, tr].float() - target[:, :-1, tr].float()
        terms["root_vel"] = root_vel_weight * fps * (vel_p - vel_t).abs().mean()
    parts = list(terms.values())
    total = parts[0]
    for part in parts[1:]:  # summed in this order, as ``sum`` would (bit for bit)
        total = total + part
    terms["loss"] = total
    return terms


def latent_range_penalty(z: Tensor, bound: float = 2.0) -> Tensor:
    """Mean of ``relu(|z| - bound)^2`` over the (B, T, D) latents before FSQ (0 inside the bound)."""
    return torch.relu(z.float().abs() - bound).pow(2).mean()
