"""Foot skating: how often a foot on the floor slides.

Of the pairs of consecutive frames in which a foot joint (ankles and feet, SMPL-X ids 7, 8, 10,
11, those present) stays within ``FOOT_HEIGHT`` (2.5 cm) of the clip's lowest foot-joint level
(the 1st percentile of their heights), the fraction in which it moves faster than
``SKATE_SPEED`` (0.5 m/s) horizontally; NaN when no foot joint is ever low. Measured from the
lowest foot-joint level rather than from y = 0, so clips recorded with a floor offset are
treated alike; for an SMPL-X body, whose planted toe joint sits ~2.6 cm above the sole, this is
the literature's "foot below ~5 cm" measure (``docs/architecture.md``). A dataset pools the
samples of all its clips (each clip weighted by its low samples).

``foot_contacts`` is the one definition of foot contact and foot speed: the physics judge
(``engine/rating/physics.py``) uses it too, against the floor plane.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from motionscope.engine.skeleton import FOOT_JOINTS
from motionscope.engine.stats.metrics.registry import Measurement, Metric

FOOT_HEIGHT = 0.025
SKATE_SPEED = 0.5


def _contacts(feet: np.ndarray, fps: float, floor: float | None, height: float) -> tuple[np.ndarray, np.ndarray]:
    """``foot_contacts`` of (T, F, 3) foot joints (F >= 1, T >= 2)."""
    level = np.nanpercentile(feet[..., 1], 1) if floor is None else float(floor)
    speed = np.linalg.norm(np.diff(feet[..., [0, 2]], axis=0), axis=-1) * fps  # (T-1, F)
    low = feet[..., 1] - level < height
    return speed, low[1:] & low[:-1] & np.isfinite(speed)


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
    return _contacts(joints[:, cols], fps, floor, height)


def foot_skating_counts(joints: np.ndarray, fps: float, joint_ids: Sequence[int] | None = None) -> tuple[int, int]:
    """(sliding, low): how many low foot-joint samples there are and how many of them slide
    (see module docstring). (0, 0) when the clip has no foot joints."""
    speed, low = foot_contacts(joints, fps, joint_ids)
    return int(np.sum(speed[low] > SKATE_SPEED)), int(low.sum())


def foot_skating_ratio(joints: np.ndarray, fps: float, joint_ids: Sequence[int] | None = None) -> float:
    """Fraction of low foot-joint samples that slide; NaN when there are none."""
    sliding, low = foot_skating_counts(joints, fps, joint_ids)
    return sliding / low if low else float("nan")


def _measure(feet: np.ndarray, fps: float) -> Measurement:
    if feet.shape[1] == 0 or feet.shape[0] < 2:
        return Measurement(float("nan"), 0.0)
    speed, low = _contacts(np.asarray(feet, np.float64), fps, None, FOOT_HEIGHT)
    sliding, n_low = int(np.sum(speed[low] > SKATE_SPEED)), int(low.sum())
    return Measurement(sliding / n_low if n_low else float("nan"), n_low)


METRIC = Metric(
    key="foot_skating_ratio",
    name="foot skating",
    unit="",
    short="skating",
    definition=f"fraction of foot-joint samples within {FOOT_HEIGHT * 100:.1f} cm of the clip's lowest foot-joint "
    f"level that move faster than {SKATE_SPEED} m/s horizontally",
    measure=_measure,
    joints=FOOT_JOINTS,
    digits=4,
    order=20,
)
