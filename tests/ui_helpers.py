"""Shared pieces of the UI tests: small motions, and the one check for a GL context."""

from __future__ import annotations

import functools

import numpy as np
import pytest

from motionscope.engine.motion import Motion
from motionscope.engine.skeleton import SMPLX_NEUTRAL_REST_JOINTS

BODY_IDS = tuple(range(22))


@functools.lru_cache(maxsize=1)
def _gl_unavailable() -> str | None:
    """Why no headless OpenGL context can be made here (None: one can). Probed once."""
    from motionscope.viewer.context import ContextError, create_headless_context

    try:
        create_headless_context().release()
    except ContextError as err:
        return str(err)
    return None


def require_gl() -> None:
    """Skip the calling test when this machine cannot make a headless GL context (no EGL /
    Mesa), with the reason. Anything else that fails while a test builds its app is a
    failure, not a skip."""
    reason = _gl_unavailable()
    if reason is not None:
        pytest.skip(f"headless GL unavailable: {reason}")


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
