"""Shared pieces of the UI tests: small motions and a headless app."""

from __future__ import annotations

import numpy as np

from motionscope.engine.motion import Motion
from motionscope.engine.skeleton import SMPLX_NEUTRAL_REST_JOINTS

BODY_IDS = tuple(range(22))


def walking_joints(frames: int = 90, fps: float = 30.0, speed: float = 0.8, name: str = "walk") -> Motion:
    """A joint motion: the published rest skeleton (22 body joints, pelvis 0.95 m up) moving
    forward along +Z at ``speed`` m/s with its arms swinging, so every frame looks different."""
    rest = np.array([SMPLX_NEUTRAL_REST_JOINTS[j] for j in BODY_IDS], np.float32) + (0.0, 0.95, 0.0)
    t = np.arange(frames, dtype=np.float32) / fps
    joints = np.repeat(rest[None], frames, axis=0)
    joints[:, :, 2] += speed * t[:, None]
    swing = 0.25 * np.sin(2.0 * np.pi * t)
    for wrist, elbow, sign in ((20, 18, 1.0), (21, 19, -1.0)):
        joints[:, wrist, 2] += sign * swing
        joints[:, elbow, 2] += 0.5 * sign * swing
    return Motion(fps=fps, joints=joints, joint_ids=BODY_IDS, meta={"source": name})
