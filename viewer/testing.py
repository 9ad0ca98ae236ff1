"""Reference-image checks for renderer tests (used by tests/test_render*.py and the UI tests).

A rendered image matches its reference when few pixels differ noticeably: software
rasterisers of different Mesa versions move edges by a pixel and shade a level or two apart,
so an exact comparison would break on every upgrade, while a changed pose, colour, camera or
missing drawable changes thousands of pixels.

Regenerate references after an intended visual change with::

    MOTIONSCOPE_UPDATE_REFERENCES=1 .venv/bin/python -m pytest tests/test_render*.py

then look at every changed PNG in tests/reference/ before committing it.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np


@dataclass
class ImageDiff:
    """How two (H, W, 3) uint8 images differ."""

    mean_abs: float  # mean absolute difference over all channels, 0..255
    changed_fraction: float  # fraction of pixels whose largest channel difference > threshold

    def within(self, max_changed: float = 0.003, max_mean: float = 1.5) -> bool:
        return self.changed_fraction <= max_changed and self.mean_abs <= max_mean

    def describe(self) -> str:
        return f"mean |diff| {self.mean_abs:.2f}/255, {100 * self.changed_fraction:.2f}% of pixels changed"


def image_diff(a: np.ndarray, b: np.ndarray, threshold: int = 32) -> ImageDiff:
    if a.shape != b.shape:
        raise ValueError(f"image sizes differ: {a.shape} vs {b.shape}")
    d = np.abs(a.astype(np.int16) - b.astype(np.int16))
    return ImageDiff(float(d.mean()), float((d.max(axis=-1) > threshold).mean()))


def check_reference(
    image: np.ndarray, path: str | os.PathLike, max_changed: float = 0.003, max_mean: float = 1.5
) -> ImageDiff:
    """Compare ``image`` with the PNG at ``path``; raise AssertionError when it differs more
    than ``max_changed`` (fraction of pixels) or ``max_mean`` (mean level).

    With ``MOTIONSCOPE_UPDATE_REFERENCES=1`` the reference is (re)written instead. On a
    mismatch the rendered image is saved next to the reference as ``<name>.actual.png``.
    """
    import imageio.v3 as iio

    path = Path(path)
    if os.environ.get("MOTIONSCOPE_UPDATE_REFERENCES") == "1":
        path.parent.mkdir(parents=True, exist_ok=True)
        iio.imwrite(path, image)
        return ImageDiff(0.0, 0.0)
    if not path.exists():
        raise AssertionError(
            f"{path}: no reference image; run with MOTIONSCOPE_UPDATE_REFERENCES=1 to create it (and look at it)"
        )
    diff = reference_diff(image, path)
    if not diff.within(max_changed, max_mean):
        actual = path.with_suffix(".actual.png")
        iio.imwrite(actual, image)
        raise AssertionError(f"{path.name}: render differs from the reference ({diff.describe()}); see {actual}")
    return diff


def reference_diff(image: np.ndarray, path: str | os.PathLike) -> ImageDiff:
    """How ``image`` differs from the reference PNG at ``path`` (read only, never written)."""
    import imageio.v3 as iio

    return image_diff(image, iio.imread(path)[..., :3])


def blob_centroid(mask: np.ndarray) -> tuple[float, float] | None:
    """(x, y) pixel-centre centroid of a boolean (H, W) mask, None when empty."""
    ys, xs = np.nonzero(mask)
    if xs.size == 0:
        return None
    return float(xs.mean() + 0.5), float(ys.mean() + 0.5)


def known_pose_joints() -> tuple[np.ndarray, tuple[int, ...]]:
    """A fixed, asymmetric pose for render tests, independent of any body model file.

    The published SMPL-X neutral rest joints (``skeleton.SMPLX_NEUTRAL_REST_JOINTS``, 28
    joints) posed by forward kinematics: left arm lowered, right forearm raised, left knee
    bent, a slight turn; standing on y = 0. Returns (28, 3) positions and their joint ids.
    """
    from scipy.spatial.transform import Rotation

    from motionscope.engine.skeleton import SMPLX_NEUTRAL_REST_JOINTS, SMPLX_PARENTS

    ids = tuple(sorted(SMPLX_NEUTRAL_REST_JOINTS))
    rest = {j: np.asarray(SMPLX_NEUTRAL_REST_JOINTS[j], np.float64) for j in ids}
    local = {j: np.eye(3) for j in ids}
    local[0] = Rotation.from_euler("y", 20, degrees=True).as_matrix()
    local[16] = Rotation.from_euler("z", -65, degrees=True).as_matrix()  # left shoulder down
    local[17] = Rotation.from_euler("z", 20, degrees=True).as_matrix()  # right shoulder slightly
    local[19] = Rotation.from_euler("y", 80, degrees=True).as_matrix()  # right elbow bent
    local[1] = Rotation.from_euler("x", -35, degrees=True).as_matrix()  # left hip flexed
    local[4] = Rotation.from_euler("x", 60, degrees=True).as_matrix()  # left knee bent
    glob_r, glob_p = {}, {}
    for j in ids:
        p = SMPLX_PARENTS[j]
        while p >= 0 and p not in rest:
            p = SMPLX_PARENTS[p]
        if p < 0:
            glob_r[j], glob_p[j] = local[j], rest[j]
        else:
            glob_r[j] = glob_r[p] @ local[j]
            glob_p[j] = glob_p[p] + glob_r[p] @ (rest[j] - rest[p])
    joints = np.stack([glob_p[j] for j in ids])
    joints[:, 1] -= joints[:, 1].min() - 0.02  # lowest joint 2 cm above the floor
    return joints.astype(np.float32), ids
