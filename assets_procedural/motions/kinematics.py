"""Rotation builders and analytic two-bone IK for the motion synthesiser (numpy, batched).

SMPL-X joint frames are aligned with the world in the rest (T-) pose: Y up, the body faces
+Z, its left is +X. In those frames (signs checked on forward kinematics):

- hip flexion (leg forward) is a rotation about -x, knee flexion about +x, ankle
  dorsiflexion (toes up) about -x; spine / neck flexion (bend forward) about +x;
- twisting the torso or head to the body's left is a rotation about +y;
- the left arm lies along +x: lowering it is a rotation about -z, left elbow flexion is
  about -y. Right-side joints use the mirror image (``mirror``): x kept, y and z negated.

Everything here is float64 numpy with a leading frame axis T.
"""

from __future__ import annotations

import numpy as np
import torch

from motionscope.engine.rotations import axis_angle_to_matrix, matrix_to_axis_angle

#: Reflection across the sagittal plane (x -> -x).
_MIRROR = np.diag([-1.0, 1.0, 1.0])


def rot_axis(axis: np.ndarray, angle) -> np.ndarray:
    """(3,) or (T,3) unit axis, (T,) or scalar angle (rad) -> (T,3,3)."""
    angle = np.atleast_1d(np.asarray(angle, dtype=np.float64))
    axis = np.broadcast_to(np.asarray(axis, dtype=np.float64), angle.shape + (3,))
    return exp_rotvec(axis * angle[..., None])


def rot_x(angle) -> np.ndarray:
    return rot_axis(np.array([1.0, 0.0, 0.0]), angle)


def rot_y(angle) -> np.ndarray:
    return rot_axis(np.array([0.0, 1.0, 0.0]), angle)


def rot_z(angle) -> np.ndarray:
    return rot_axis(np.array([0.0, 0.0, 1.0]), angle)


def mirror(rot: np.ndarray) -> np.ndarray:
    """The mirror image of a left-side rotation, for the right side: M R M, M = diag(-1,1,1)."""
    return _MIRROR @ rot @ _MIRROR


def side_rot(rot_left: np.ndarray, side: str) -> np.ndarray:
    """``rot_left`` for side 'left', its mirror for 'right'."""
    return rot_left if side == "left" else mirror(rot_left)


def normalize(v: np.ndarray, eps: float = 1e-12) -> np.ndarray:
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), eps)


def _frame(primary: np.ndarray, secondary: np.ndarray) -> np.ndarray:
    """Orthonormal frame (T,3,3) with columns (e1, e2, e1 x e2), e1 along ``primary`` and
    e2 the part of ``secondary`` orthogonal to it."""
    e1 = normalize(primary)
    e2 = normalize(secondary - np.sum(secondary * e1, -1, keepdims=True) * e1)
    return np.stack([e1, e2, np.cross(e1, e2)], -1)


def two_bone_ik(
    root_pos: np.ndarray,
    parent_rot: np.ndarray,
    offset_mid: np.ndarray,
    offset_end: np.ndarray,
    hinge_axis: np.ndarray,
    target: np.ndarray,
    pole: np.ndarray,
    max_reach: float = 0.999,
    max_flex: float = 2.4,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Analytic IK for a hip-knee-ankle or shoulder-elbow-wrist chain.

    Args:
        root_pos: (T,3) world position of the upper joint (hip / shoulder).
        parent_rot: (T,3,3) world rotation of the upper joint's parent (pelvis / collar).
        offset_mid: (3,) rest offset upper -> mid joint; offset_end: (3,) rest offset mid -> end.
        hinge_axis: (3,) unit axis in the mid joint's frame; positive angles flex the chain.
        target: (T,3) world position the end joint should reach.
        pole: (T,3) world direction the mid joint (knee / elbow) should point to.
        max_reach: fraction of the straight-chain length a target is clipped to.
        max_flex: most the mid joint bends (rad, from straight; 2.4 = 137 deg), a human limit.
    Returns:
        upper local rotation (T,3,3), mid local rotation (T,3,3) and the distance (T,) by which
        the end joint misses the target (0 when reachable).
    """
    a = normalize(np.asarray(hinge_axis, np.float64))
    o1 = np.asarray(offset_mid, np.float64)
    o2 = np.asarray(offset_end, np.float64)
    to_target = target - root_pos
    dist = np.linalg.norm(to_target, axis=-1)
    # |o1 + R(a, k) o2|^2 = |o1|^2 + |o2|^2 + 2 (c0 + A cos k + B sin k)   (Rodrigues)
    c0 = (a @ o1) * (a @ o2)
    big_a = o1 @ o2 - c0
    big_b = o1 @ np.cross(a, o2)
    amp = np.hypot(big_a, big_b)
    phi = np.arctan2(big_b, big_a)  # k = phi is the straightest the chain gets
    d_max = np.sqrt(o1 @ o1 + o2 @ o2 + 2 * (c0 + amp))
    d_min = np.sqrt(max(o1 @ o1 + o2 @ o2 + 2 * (c0 - amp), 0.0))
    d = np.clip(dist, d_min * 1.05 + 1e-6, d_max * max_reach)
    rhs = (d * d - o1 @ o1 - o2 @ o2) / 2 - c0
    k = phi + np.minimum(np.arccos(np.clip(rhs / amp, -1.0, 1.0)), max_flex)
    r_mid = rot_axis(a, k)
    v = o1 + np.einsum("tij,j->ti", r_mid, o2)  # upper -> end in the upper joint's frame
    t_local = np.einsum("tji,tj->ti", parent_rot, to_target)
    p_local = np.einsum("tji,tj->ti", parent_rot, pole)
    # The hinge axis must end up normal to the (upper, end, pole) plane, on the side that
    # bends the mid joint towards the pole.
    n_local = np.cross(p_local, normalize(t_local))
    rest_frame = _frame(v, np.broadcast_to(a, v.shape))
    target_frame = _frame(t_local, n_local)
    r_upper = target_frame @ np.swapaxes(rest_frame, -1, -2)
    miss = np.abs(dist - np.linalg.norm(v, axis=-1))
    return r_upper, r_mid, miss


def slerp_rotmats(r0: np.ndarray, r1: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Geodesic blend of (...,3,3) rotations with weights w (...,) in [0,1] (0 -> r0)."""
    rel = np.swapaxes(r0, -1, -2) @ r1
    rotvec = log_rotmat(rel)
    return r0 @ exp_rotvec(rotvec * np.asarray(w)[..., None])


def exp_rotvec(rotvec: np.ndarray) -> np.ndarray:
    """(...,3) rotation vectors -> (...,3,3), through ``engine.rotations``."""
    return axis_angle_to_matrix(torch.from_numpy(np.ascontiguousarray(rotvec, np.float64))).numpy()


def log_rotmat(rot: np.ndarray) -> np.ndarray:
    """(...,3,3) -> (...,3) rotation vectors (angle in [0, pi]), through ``engine.rotations``."""
    return matrix_to_axis_angle(torch.from_numpy(np.ascontiguousarray(rot, np.float64))).numpy()
