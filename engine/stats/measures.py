"""Per-clip motion quality measures on joint positions (metres, Y up).

Definitions (the numbers ``motionscope stats`` reports):

- **mean jerk** (m/s^3): with joint positions p_t (T, J, 3) sampled at the clip's own fps,
  the third finite difference ``d3_t = p_{t+3} - 3 p_{t+2} + 3 p_{t+1} - p_t`` times
  ``fps**3`` estimates the jerk; its Euclidean norm is averaged over the J joints and the
  T - 3 difference frames. J = the SMPL-X body joints 0-21 the clip has (all 22 for SMPL-X
  parameters; a BVH has those its mapping provides). A clip of fewer than 4 frames has no
  jerk (NaN). A dataset's mean jerk pools all (clip, frame, joint) samples: the per-clip
  values weighted by their T - 3 difference frames.
- **foot-skating ratio**: of the pairs of consecutive frames in which a foot joint (ankles
  and feet, SMPL-X ids 7, 8, 10, 11, those present) stays within ``FOOT_HEIGHT`` (2.5 cm) of
  the clip's lowest foot-joint level (the 1st percentile of their heights), the fraction in
  which it moves faster than ``SKATE_SPEED`` (0.5 m/s) horizontally. Measured from the
  lowest foot-joint level rather than from y = 0, so clips recorded with a floor offset are
  treated alike; for an SMPL-X body, whose planted toe joint sits ~2.6 cm above the sole,
  this is the literature's "foot below ~5 cm" measure (``docs/architecture.md``).
"""

from __future__ import annotations

from typing import Sequence
from dataclasses import dataclass

import numpy as np

from motionscope.engine.skeleton import BODY_JOINTS_22, FOOT_JOINTS

FOOT_HEIGHT = 0.025
SKATE_SPEED = 0.5


def resample_joints(joints: np.ndarray, fps: float, target_fps: float) -> np.ndarray:
    """(T', J, 3) joints linearly interpolated from ``fps`` to ``target_fps`` over the same
    duration (T' = floor((T - 1) * target / fps) + 1). Rate-dependent measures (jerk scales
    with fps^3 and amplifies capture noise: CMU mocap has ~2500 m/s^3 at 120 fps and ~150 at
    30 fps) are only comparable at one rate."""
    joints = np.asarray(joints, np.float64)
    if joints.ndim != 3 or joints.shape[2] != 3:
        raise ValueError(f"joints must have shape (T, J, 3), got {joints.shape}")
    if not (np.isfinite(fps) and fps > 0 and np.isfinite(target_fps) and target_fps > 0):
        raise ValueError(f"frame rates must be positive, got {fps} -> {target_fps}")
    if abs(fps - target_fps) < 1e-9 or joints.shape[0] < 2:
        return joints
    t_new = np.arange(int(np.floor((joints.shape[0] - 1) * target_fps / fps + 1e-9)) + 1) / target_fps
    pos = t_new * fps
    lo = np.minimum(np.floor(pos).astype(int), joints.shape[0] - 2)
    w = (pos - lo)[:, None, None]
    return joints[lo] * (1 - w) + joints[lo + 1] * w


def mean_jerk(joints: np.ndarray, fps: float) -> float:
    """Mean jerk magnitude (m/s^3) of (T, J, 3) positions at ``fps``; NaN for T < 4.
    NaN joints (missing) are left out of the average."""
    joints = np.asarray(joints, np.float64)
    if joints.ndim != 3 or joints.shape[-1] != 3:
        raise ValueError(f"joints must have shape (T, J, 3), got {joints.shape}")
    if joints.shape[0] < 4:
        return float("nan")
    d3 = joints[3:] - 3 * joints[2:-1] + 3 * joints[1:-2] - joints[:-3]
    mag = np.linalg.norm(d3, axis=-1) * float(fps) ** 3
    return float(np.nanmean(mag))


def foot_contacts(
    joints: np.ndarray,
    fps: float,
    joint_ids: Sequence[int] | None = None,
    floor: float | None = None,
    height: float = FOOT_HEIGHT,
) -> tuple[np.ndarray, np.ndarray]:
    """The one definition of foot contact and foot speed, for ``stats`` and the judges.

    Args:
        joints: (T, J, 3) metres, Y up; NaN = missing. ``joint_ids``: SMPL-X id of each
            column (default 0..J-1); the foot joints are ``skeleton.FOOT_JOINTS``.
        floor: the contact level (m); None = the clip's lowest foot-joint level (the 1st
            percentile of their heights, see the module docstring).
        height: a foot joint is low when less than this (m) above ``floor``.
    Returns:
        (speed (T-1, F) horizontal m/s, contact (T-1, F) bool: low in both frames of the
        pair and with a finite speed); F = 0 when the clip has no foot joints.
    """
    joints = np.asarray(joints, np.float64)
    ids = list(range(joints.shape[1])) if joint_ids is None else list(joint_ids)
    cols = [ids.index(j) for j in FOOT_JOINTS if j in ids]
    if not cols or joints.shape[0] < 2:
        return np.zeros((max(joints.shape[0] - 1, 0), 0)), np.zeros((max(joints.shape[0] - 1, 0), 0), bool)
    feet = joints[:, cols]
    level = np.nanpercentile(feet[..., 1], 1) if floor is None else float(floor)
    speed = np.linalg.norm(np.diff(feet[..., [0, 2]], axis=0), axis=-1) * fps  # (T-1, F)
    low = feet[..., 1] - level < height
    return speed, low[1:] & low[:-1] & np.isfinite(speed)


def foot_skating_counts(joints: np.ndarray, fps: float, joint_ids: Sequence[int] | None = None) -> tuple[int, int]:
    """(sliding, low): how many low foot-joint samples there are and how many of them slide
    (see module docstring). (0, 0) when the clip has no foot joints."""
    speed, low = foot_contacts(joints, fps, joint_ids)
    return int(np.sum(speed[low] > SKATE_SPEED)), int(low.sum())


def foot_skating_ratio(joints: np.ndarray, fps: float, joint_ids: Sequence[int] | None = None) -> float:
    """Fraction of low foot-joint samples that slide; NaN when there are none."""
    sliding, low = foot_skating_counts(joints, fps, joint_ids)
    return sliding / low if low else float("nan")


def body_joint_columns(joint_ids: Sequence[int]) -> list[int]:
    """Columns of a joint array that hold the 22 SMPL-X body joints (the ones present)."""
    ids = list(joint_ids)
    return [ids.index(j) for j in BODY_JOINTS_22 if j in ids]


@dataclass
class ClipStats:
    """What the statistics know about one clip."""

    file: str
    frames: int
    fps: float
    mean_jerk_m_s3: float
    skating_sliding: int  # low foot samples that slide
    skating_low: int  # low foot samples
    labels: list[str]

    @property
    def seconds(self) -> float:
        return self.frames / self.fps

    @property
    def foot_skating_ratio(self) -> float:
        return self.skating_sliding / self.skating_low if self.skating_low else float("nan")

    def as_dict(self) -> dict:
        return {
            "file": self.file,
            "frames": self.frames,
            "fps": self.fps,
            "seconds": round(self.seconds, 4),
            "mean_jerk_m_s3": finite_or_none(self.mean_jerk_m_s3),
            "foot_skating_ratio": finite_or_none(self.foot_skating_ratio),
            "labels": self.labels,
        }


def finite_or_none(v: float | None, digits: int = 6) -> float | None:
    """A JSON-ready number: rounded, or None for NaN/inf."""
    return None if v is None or not np.isfinite(v) else round(float(v), digits)


def clip_stats(
    file: str, joints: np.ndarray, joint_ids: Sequence[int], fps: float, labels: Sequence[str] = ()
) -> ClipStats:
    """Measures of one clip from its joints (T, J, 3) and their SMPL-X ids."""
    cols = body_joint_columns(joint_ids)
    body = joints[:, cols] if cols else joints
    sliding, low = foot_skating_counts(joints, fps, joint_ids)
    return ClipStats(
        file=file,
        frames=int(joints.shape[0]),
        fps=float(fps),
        mean_jerk_m_s3=mean_jerk(body, fps),
        skating_sliding=sliding,
        skating_low=low,
        labels=list(labels),
    )
