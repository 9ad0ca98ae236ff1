"""Per-clip statistics on joint positions (metres, Y up): ``clip_stats`` measures a clip with
every registered metric (``engine/stats/metrics/``: mean jerk, foot skating, ...; each
module's docstring defines its measure), and the helpers the measures share.

The metric functions the judges use are re-exported here (``measures.mean_jerk``,
``measures.foot_contacts``): one definition of each measure.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from motionscope.engine.stats.metrics import Measurement, available
from motionscope.engine.stats.metrics.foot_skating import (  # noqa: F401  (re-exported)
    FOOT_HEIGHT,
    SKATE_SPEED,
    foot_contacts,
    foot_skating_counts,
    foot_skating_ratio,
)
from motionscope.engine.stats.metrics.mean_jerk import mean_jerk  # noqa: F401  (re-exported)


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


@dataclass
class ClipStats:
    """What the statistics know about one clip: its length and each metric's measurement
    (by the metric's key; ``stats.mean_jerk_m_s3`` reads a metric's value as an attribute)."""

    file: str
    frames: int
    fps: float
    labels: list[str]
    measurements: dict[str, Measurement]

    @property
    def seconds(self) -> float:
        return self.frames / self.fps

    def __getattr__(self, name: str) -> float:
        measurements = self.__dict__.get("measurements")
        if measurements is not None and name in measurements:
            return measurements[name].value
        raise AttributeError(f"{type(self).__name__} has no attribute or metric '{name}'")

    def as_dict(self) -> dict:
        return {
            "file": self.file,
            "frames": self.frames,
            "fps": self.fps,
            "seconds": round(self.seconds, 4),
            **{key: finite_or_none(m.value) for key, m in self.measurements.items()},
            "labels": self.labels,
        }


def finite_or_none(v: float | None, digits: int = 6) -> float | None:
    """A JSON-ready number: rounded, or None for NaN/inf."""
    return None if v is None or not np.isfinite(v) else round(float(v), digits)


def clip_stats(
    file: str, joints: np.ndarray, joint_ids: Sequence[int], fps: float, labels: Sequence[str] = ()
) -> ClipStats:
    """Every registered metric of one clip from its joints (T, J, 3) and their SMPL-X ids."""
    joints = np.asarray(joints, np.float64)
    return ClipStats(
        file=file,
        frames=int(joints.shape[0]),
        fps=float(fps),
        labels=list(labels),
        measurements={key: metric.of(joints, float(fps), joint_ids) for key, metric in available().items()},
    )
