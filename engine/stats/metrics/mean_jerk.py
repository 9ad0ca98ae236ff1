"""Mean jerk (m/s^3): how smooth a motion is.

With joint positions p_t (T, J, 3) sampled at the clip's own fps, the third finite difference
``d3_t = p_{t+3} - 3 p_{t+2} + 3 p_{t+1} - p_t`` times ``fps**3`` estimates the jerk; its
Euclidean norm is averaged over the J joints and the T - 3 difference frames. J = the SMPL-X
body joints 0-21 the clip has (all 22 for SMPL-X parameters; a BVH has those its mapping
provides). A clip of fewer than 4 frames has no jerk (NaN). A dataset's mean jerk pools all
(clip, frame, joint) samples: the per-clip values weighted by their T - 3 difference frames;
the dataset summary gives the median clip's too (``median_clip_jerk_m_s3``).

Jerk grows with the sampling rate (capture noise differentiated three times: CMU mocap has
~2500 m/s^3 at 120 fps and ~150 at 30 fps), so datasets compare only at one rate
(``motionscope stats --measure-fps``).
"""

from __future__ import annotations

import numpy as np

from motionscope.engine.skeleton import BODY_JOINTS_22
from motionscope.engine.stats.metrics.registry import Measurement, Metric


def mean_jerk(joints: np.ndarray, fps: float) -> float:
    """Mean jerk magnitude (m/s^3) of (T, J, 3) positions at ``fps``; NaN for T < 4 or no
    joints. NaN joints (missing) are left out of the average."""
    joints = np.asarray(joints, np.float64)
    if joints.ndim != 3 or joints.shape[-1] != 3:
        raise ValueError(f"joints must have shape (T, J, 3), got {joints.shape}")
    if joints.shape[0] < 4 or joints.shape[1] == 0:
        return float("nan")
    d3 = joints[3:] - 3 * joints[2:-1] + 3 * joints[1:-2] - joints[:-3]
    mag = np.linalg.norm(d3, axis=-1) * float(fps) ** 3
    return float(np.nanmean(mag))


def _measure(joints: np.ndarray, fps: float) -> Measurement:
    return Measurement(mean_jerk(joints, fps), max(joints.shape[0] - 3, 0))


def _median_clip(values: np.ndarray, weights: np.ndarray) -> dict[str, float]:
    finite = values[np.isfinite(values)]
    return {"median_clip_jerk_m_s3": float(np.median(finite)) if finite.size else float("nan")}


METRIC = Metric(
    key="mean_jerk_m_s3",
    name="mean jerk",
    unit="m/s³",
    short="jerk",
    definition="third finite difference of the body-joint positions at each clip's own fps, times fps³, "
    "norm averaged over joints and frames (all clips' samples pooled)",
    measure=_measure,
    joints=BODY_JOINTS_22,
    extra=_median_clip,
    digits=2,
    chart="Mean jerk (lower is smoother)",
    order=10,
)
