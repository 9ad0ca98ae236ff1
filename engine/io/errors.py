"""The error every motion reader raises for a file it cannot read."""

from __future__ import annotations

import os
from motionscope.engine.motion import MotionError


class MotionFormatError(MotionError):
    """A motion file is unreadable, truncated, not the format it claims, or holds bad data.

    The message always starts with the file path, then the problem, e.g.
    ``"walk.bvh: truncated BVH: MOTION section has 120 frames, expected 524"``.
    A subclass of ``MotionError`` (itself a ``ValueError``), so one ``except MotionError``
    catches both unreadable files and inconsistent motion data.
    """

    def __init__(self, path: str | os.PathLike, problem: str):
        self.path = str(path)
        self.problem = problem
        super().__init__(f"{self.path}: {problem}")
