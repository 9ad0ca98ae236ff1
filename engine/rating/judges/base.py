"""The judge interface: (motion, prompt, actions) -> a rubric assessment and its 0-10 score.

A judge has a ``name`` and a ``version`` (recorded with every assessment, so a changed judge
is never mistaken for the old one) and scores against a ``Rubric``.
"""

from __future__ import annotations

import hashlib
from abc import ABC, abstractmethod
from dataclasses import asdict, dataclass, field
from typing import Any, Sequence

import numpy as np

from motionscope.engine.motion import PARAM_FIELDS, Motion
from motionscope.engine.rating.rubric import Rubric


class JudgeError(RuntimeError):
    """A judge could not produce an assessment (API error, unusable answer, missing input)."""


@dataclass
class Assessment:
    """One judge's verdict on one motion.

    ``labels``: dimension -> label for the dimensions scored; ``not_judged``: dimensions the
    judge does not look at; ``score``: the rubric score, 0..rubric.max_score; ``details``:
    whatever backs the verdict (measurements, the raw model answer).
    """

    judge: str
    judge_version: str
    rubric: str
    labels: dict[str, str]
    score: float
    not_judged: tuple[str, ...] = ()
    rationale: str = ""
    details: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["not_judged"] = list(self.not_judged)
        return d


def is_multi_action(actions: Sequence[str]) -> bool:
    return len(actions) > 1


class Judge(ABC):
    name: str = "judge"
    version: str = "0"

    def __init__(self, rubric: Rubric | None = None):
        self.rubric = rubric or Rubric.default()

    @abstractmethod
    def assess(self, motion: Motion, prompt: str, actions: Sequence[str]) -> Assessment:
        """Judge ``motion`` against ``prompt``; ``actions`` are the prompt's action labels in
        order (one entry: a single-action prompt, which has no order or transition)."""


def motion_content_hash(motion: Motion) -> str:
    """sha256 (hex) of a motion's numbers and fps: equal clips hash equal whatever their meta."""
    h = hashlib.sha256()
    h.update(f"fps={float(motion.fps)!r};".encode())
    for name in PARAM_FIELDS + ("betas", "joints"):
        arr = getattr(motion, name)
        if arr is None:
            continue
        arr = np.ascontiguousarray(arr, dtype=np.float32)
        h.update(f"{name}{arr.shape};".encode())
        h.update(arr.tobytes())
    if motion.joint_ids is not None and motion.joints is not None:
        h.update(f"ids={motion.joint_ids};".encode())
    return h.hexdigest()
