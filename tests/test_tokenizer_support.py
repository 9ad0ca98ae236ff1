"""Helpers for the tokenizer tests (no tests here): small folders of smooth SMPL-X parameter
clips written with ``save_motion``, the format ``motionscope fit`` and ``procedural`` write."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from motionscope.engine.io import save_motion
from motionscope.engine.motion import Motion


def smooth_clip(rng: np.random.Generator, frames: int, fps: float = 30.0) -> Motion:
    """Sinusoidal joint angles, a turning root and a forward drift (metres, radians)."""
    t = np.arange(frames) / fps
    freq = rng.uniform(0.3, 1.5, (1, 63))
    phase = rng.uniform(0, 2 * np.pi, (1, 63))
    amp = rng.uniform(0.0, 0.4, (1, 63))
    body_pose = amp * np.sin(2 * np.pi * freq * t[:, None] + phase)
    yaw = rng.uniform(-3, 3) + 0.3 * np.sin(t)
    global_orient = np.stack([np.zeros(frames), yaw, np.zeros(frames)], axis=1)
    speed = rng.uniform(0.0, 1.2)
    transl = np.stack([speed * t * np.sin(yaw), 0.9 + 0.02 * np.sin(6 * t), speed * t * np.cos(yaw)], axis=1)
    transl += np.array([rng.uniform(-2, 2), 0.0, rng.uniform(-2, 2)])
    return Motion(
        fps=fps, global_orient=global_orient, body_pose=body_pose, transl=transl, betas=rng.normal(0, 0.5, 10)
    )


def write_clips(folder: Path, count: int, frames: int = 80, seed: int = 0, fps: float = 30.0) -> Path:
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    for i in range(count):
        save_motion(smooth_clip(rng, frames, fps), str(folder / f"clip{i:03d}.npz"))
    return folder
