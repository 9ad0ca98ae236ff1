"""Skinning weights, the joint regressor and landmark placement for the procedural body.

- ``skinning_weights``: each vertex is moved by the joints its part allows, weighted by
  inverse distance to each joint's bone segments to the 4th power (scale-free: the blend
  zone at an elbow is about as long as the arm is thick, at a finger joint as the finger),
  diffused over the surface for a few rings, keeping the 4 strongest influences (less the 5th, so weights stay continuous), rows
  summing to 1.
- ``joint_regressor``: each joint is a convex combination of surface vertices around it
  (non-negative weights summing to 1), solved so that the rest joints come out exactly
  and move with the surface when the shape changes.
"""

from __future__ import annotations

import numpy as np
from scipy import sparse
from scipy.optimize import nnls

from motionscope.engine.skeleton import NUM_JOINTS


def point_segment_distance(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(N, 3) points -> (N,) distance to the segment a-b (a point when a == b)."""
    ab = b - a
    denom = float(ab @ ab)
    t = np.zeros(len(points)) if denom == 0.0 else np.clip((points - a) @ ab / denom, 0.0, 1.0)
    return np.linalg.norm(points - (a + t[:, None] * ab), axis=1)


def skinning_weights(
    vertices: np.ndarray,
    part_of_vertex: np.ndarray,
    part_joints: list[tuple[int, ...]],
    segments: dict[int, list[tuple[np.ndarray, np.ndarray]]],
    power: float = 4.0,
    max_influences: int = 4,
    faces: np.ndarray | None = None,
    smoothing_steps: int = 8,
) -> np.ndarray:
    """(V, 3) vertices -> (V, 55) weights, rows summing to 1.

    part_of_vertex: (V,) index into ``part_joints``, the joints allowed for each part.
    faces: (F, 3) the surface, for ``smoothing_steps`` rounds of neighbour averaging (parts
    share no edges, so weights never leak between fingers or from arm to chest).
    """
    dist = np.full((len(vertices), NUM_JOINTS), np.inf)
    for j, segs in segments.items():
        d = np.min([point_segment_distance(vertices, a, b) for a, b in segs], axis=0)
        dist[:, j] = d
    allowed = np.zeros((len(vertices), NUM_JOINTS), dtype=bool)
    for p, joints in enumerate(part_joints):
        allowed[np.ix_(part_of_vertex == p, list(joints))] = True
    w = np.where(allowed, 1.0 / np.maximum(dist, 1e-4) ** power, 0.0)
    w /= w.sum(axis=1, keepdims=True)
    if faces is not None and smoothing_steps:
        # Diffuse over the surface a few rings: the distance falloff alone changes by up to
        # half a unit across one ring of a coarse tube (wrist, collar), which creases bends.
        n = len(vertices)
        e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]], 0)
        adj = sparse.coo_matrix(
            (np.ones(len(e) * 2), (np.r_[e[:, 0], e[:, 1]], np.r_[e[:, 1], e[:, 0]])), shape=(n, n)
        ).tocsr()
        adj.data[:] = 1.0
        mean = sparse.diags(1.0 / np.asarray(adj.sum(axis=1)).ravel()) @ adj
        for _ in range(smoothing_steps):
            w = 0.5 * w + 0.5 * (mean @ w)
    if max_influences < NUM_JOINTS:
        # Subtract the (k+1)-th strongest weight rather than cutting at the k-th: the result
        # still has at most k influences but changes continuously where two swap rank.
        next_best = -np.sort(-w, axis=1)[:, max_influences : max_influences + 1]
        w = np.maximum(w - next_best, 0.0)
    return w / w.sum(axis=1, keepdims=True)


def _convex_weights(points: np.ndarray, target: np.ndarray, prior: np.ndarray) -> np.ndarray | None:
    """Non-negative w, sum 1, with points.T @ w == target, close to ``prior``; None if infeasible."""
    n = len(points)
    a = np.concatenate([points.T, np.ones((1, n))], 0)  # (4, n)
    b = np.concatenate([target, [1.0]])
    mu = 1e3
    scale = 1.0 / max(n, 1)
    c = np.concatenate([mu * a, np.sqrt(scale) * np.eye(n)], 0)
    d = np.concatenate([mu * b, np.sqrt(scale) * prior])
    w, _ = nnls(c, d, maxiter=50 * n)
    residual = a @ w - b
    if np.linalg.norm(residual) > 1e-6:
        return None
    # Remove the tiny leftover exactly with a minimum-norm correction on the support.
    support = w > 1e-9
    a_s = a[:, support]
    w[support] -= a_s.T @ np.linalg.solve(a_s @ a_s.T, a @ w - b)
    return w


def joint_regressor(vertices: np.ndarray, joints: np.ndarray, candidates: list[np.ndarray]) -> np.ndarray:
    """(55, V) regressor with ``regressor @ vertices == joints`` (to ~1e-12).

    candidates[j]: vertex ids joint j may be regressed from (the parts around it). The
    ball of vertices used grows from the nearest candidate until it encloses the joint.
    """
    reg = np.zeros((NUM_JOINTS, len(vertices)))
    for j in range(NUM_JOINTS):
        ids = np.asarray(candidates[j])
        d = np.linalg.norm(vertices[ids] - joints[j], axis=1)
        radius = max(1.6 * d.min(), 0.01)
        for _ in range(40):
            near = ids[d <= radius]
            if len(near) >= 4:
                dn = d[d <= radius]
                prior = np.exp(-((dn / radius) ** 2) * 2.0)
                prior /= prior.sum()
                w = _convex_weights(vertices[near], joints[j], prior)
                if w is not None:
                    reg[j, near] = w
                    break
            radius *= 1.2
        else:
            raise RuntimeError(f"joint {j}: no vertex set encloses it")
    return reg
