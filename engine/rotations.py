"""Rotation conversions, SO(3) exp/log maps, geodesic angles and batched Kabsch.

A thin, documented layer over ``roma`` (maintained, pure PyTorch) so that the rest of
motionscope has one place to get rotations from. All functions are batched over any
leading dimensions and differentiable.

Conventions: axis-angle = rotation vector (axis * angle, radians) as in SMPL-X files;
quaternions are **(x, y, z, w)** (roma's order); 6D is the first two columns of the
rotation matrix (Zhou et al. 2019), flattened as ``(c0x, c1x, c0y, c1y, c0z, c1z)``
i.e. ``R[..., :, :2].reshape(..., 6)``.
"""

from __future__ import annotations

import roma
import torch

Tensor = torch.Tensor


def axis_angle_to_matrix(axis_angle: Tensor) -> Tensor:
    """SO(3) exponential map. (..., 3) rotation vectors -> (..., 3, 3) matrices.

    Its gradient at the zero vector is the skew-symmetric generator (a zero-initialised
    joint can move under gradient descent); tested in ``tests/test_rotations.py``.
    """
    return roma.rotvec_to_rotmat(axis_angle)


def matrix_to_axis_angle(matrix: Tensor) -> Tensor:
    """SO(3) logarithm. (..., 3, 3) -> (..., 3) rotation vectors with angle in [0, pi].

    Goes through a unit quaternion, which stays accurate near pi where the trace-based
    formula (and PyTorch3D 0.7.4's ``so3_log_map``) breaks down.
    """
    return roma.rotmat_to_rotvec(matrix)


def matrix_to_6d(matrix: Tensor) -> Tensor:
    """(..., 3, 3) -> (..., 6): the first two columns, flattened row-major."""
    return matrix[..., :, :2].reshape(*matrix.shape[:-2], 6)


def rotation_6d_to_matrix(d6: Tensor) -> Tensor:
    """(..., 6) -> (..., 3, 3) by Gram-Schmidt on the two columns (always a rotation)."""
    return roma.special_gramschmidt(d6.reshape(*d6.shape[:-1], 3, 2))


def axis_angle_to_quaternion(axis_angle: Tensor) -> Tensor:
    """(..., 3) -> (..., 4) unit quaternions, (x, y, z, w)."""
    return roma.rotvec_to_unitquat(axis_angle)


def quaternion_to_axis_angle(quat: Tensor) -> Tensor:
    """(..., 4) unit quaternions (x, y, z, w) -> (..., 3) rotation vectors, angle in [0, pi]."""
    return roma.unitquat_to_rotvec(quat)


def matrix_to_quaternion(matrix: Tensor) -> Tensor:
    """(..., 3, 3) -> (..., 4) unit quaternions (x, y, z, w)."""
    return roma.rotmat_to_unitquat(matrix)


def quaternion_to_matrix(quat: Tensor) -> Tensor:
    """(..., 4) unit quaternions (x, y, z, w) -> (..., 3, 3)."""
    return roma.unitquat_to_rotmat(quat)


def geodesic_angle(r1: Tensor, r2: Tensor) -> Tensor:
    """Angle (radians, in [0, pi]) of the relative rotation between (..., 3, 3) matrices."""
    return roma.rotmat_geodesic_distance(r1, r2)


def kabsch(source: Tensor, target: Tensor, weights: Tensor | None = None) -> tuple[Tensor, Tensor]:
    """Best rigid transform mapping ``source`` points onto ``target`` (least squares).

    Args:
        source: (..., N, 3) points.
        target: (..., N, 3) points.
        weights: optional (..., N) non-negative point weights.
    Returns:
        ``(R, t)`` with R (..., 3, 3) a proper rotation (det +1, never a reflection) and
        t (..., 3), such that ``target ≈ source @ R.T + t``.
    """
    return roma.rigid_points_registration(source, target, weights=weights, compute_scaling=False)


def align_vectors(source: Tensor, target: Tensor, weights: Tensor | None = None) -> Tensor:
    """Rotation best mapping direction vectors ``source`` onto ``target`` (no centring,
    unlike ``kabsch``: the vectors are offsets from a common pivot, e.g. bones from a joint).

    Args:
        source, target: (..., N, 3) vectors; N >= 2 non-parallel ones for a unique answer.
        weights: optional (..., N) non-negative weights.
    Returns:
        (..., 3, 3) proper rotation R minimising ``sum w |target - R source|^2``.
    """
    if weights is not None:
        target = target * weights[..., None]
    return roma.special_procrustes(target.transpose(-1, -2) @ source)
