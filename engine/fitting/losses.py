"""Loss terms and error measures of the joint fit.

The paper's objective (A.1), on T frames and the F fitting joints present:

    loss = joint_mse + angvel_weight * angular_velocity

- ``joint_mse``: mean squared error (m^2) between predicted and target joints, averaged over
  every observed coordinate (what ``torch.nn.functional.mse_loss`` does on the valid entries).
- ``angular_velocity``: for each posed joint (pelvis + 21 body joints) and consecutive frame
  pair, the relative local rotation ``R_t^T R_{t+1}``, mapped to axis-angle by the SO(3) log,
  its magnitude divided by the time step (rad/s), averaged over pairs and joints.

The default recipe uses the same two quantities in least-squares form (sums of squares), see
``least_squares_cost``.
"""

from __future__ import annotations

import torch

from motionscope.engine.rotations import matrix_to_axis_angle

Tensor = torch.Tensor


def joint_mse(pred: Tensor, target: Tensor, mask: Tensor) -> Tensor:
    """Mean squared error over observed coordinates. pred, target (T, F, 3); mask (T, F) -> ()."""
    m = mask.unsqueeze(-1).to(pred.dtype)
    return (((pred - target) * m) ** 2).sum() / (3 * m.sum()).clamp_min(1)


def relative_rotations(local_rotmats: Tensor) -> Tensor:
    """(T, P, 3, 3) local rotations -> (T-1, P, 3) axis-angle of R_t^T R_{t+1}."""
    rel = local_rotmats[:-1].transpose(-1, -2) @ local_rotmats[1:]
    return matrix_to_axis_angle(rel)


def angular_velocity(local_rotmats: Tensor, fps: float, pair_mask: Tensor | None = None) -> Tensor:
    """Mean angular speed (rad/s) of the joints' local rotations.

    Args:
        local_rotmats: (T, P, 3, 3).
        fps: frames per second (the time step is 1 / fps).
        pair_mask: optional (T-1,) bool, False for frame pairs that must not be compared
            (the boundary between two sequences fitted in one batch).
    Returns:
        () tensor; 0 for a single frame.
    """
    if local_rotmats.shape[0] < 2:
        return local_rotmats.new_zeros(())
    speed = relative_rotations(local_rotmats).norm(dim=-1) * fps  # (T-1, P)
    if pair_mask is None:
        return speed.mean()
    m = pair_mask.to(speed.dtype).unsqueeze(-1).expand_as(speed)
    return (speed * m).sum() / m.sum().clamp_min(1)


def paper_loss(
    pred: Tensor,
    target: Tensor,
    mask: Tensor,
    local_rotmats: Tensor,
    fps: float,
    angvel_weight: float,
    pair_mask: Tensor | None = None,
) -> dict[str, Tensor]:
    """The paper's objective and its terms: {'total', 'joint_mse', 'angular_velocity'}."""
    mse = joint_mse(pred, target, mask)
    av = angular_velocity(local_rotmats, fps, pair_mask)
    return {"total": mse + angvel_weight * av, "joint_mse": mse, "angular_velocity": av}


def per_frame_joint_error(pred: Tensor, target: Tensor, mask: Tensor) -> Tensor:
    """(T, F) Euclidean joint error in metres, NaN where the target is missing."""
    err = (pred - target).norm(dim=-1)
    return torch.where(mask, err, torch.full_like(err, float("nan")))


def per_joint_error(pred: Tensor, target: Tensor, mask: Tensor) -> Tensor:
    """(F,) mean Euclidean error (m) of each fitting joint over the frames where it is observed."""
    err = (pred - target).norm(dim=-1) * mask
    return err.sum(0) / mask.sum(0).clamp_min(1)


def mpjpe(pred: Tensor, target: Tensor, mask: Tensor) -> Tensor:
    """() mean per-joint position error (m) over all observed (frame, joint) entries."""
    err = (pred - target).norm(dim=-1) * mask
    return err.sum() / mask.sum().clamp_min(1)
