"""Small synthetic studies for the rating tests (joint-only motions: no body model needed)."""

from __future__ import annotations

import numpy as np

from motionscope.engine.motion import Motion
from motionscope.engine.rating.study import StudyItem, StudySpec

COMPLETE_SINGLE = {"correct": "all_correct", "physical": "good"}
COMPLETE_MULTI = {"correct": "all_correct", "order": "yes", "transition": "seamless", "physical": "good"}


def standing_joints(frames: int = 40, joints: int = 22, seed: int = 0) -> np.ndarray:
    """(T, J, 3) a rest skeleton standing on y = 0 with small seeded sway."""
    from motionscope.engine.skeleton import SMPLX_NEUTRAL_REST_JOINTS

    rest = np.array([SMPLX_NEUTRAL_REST_JOINTS[j] for j in range(joints)], np.float64)
    rest[:, 1] -= rest[:, 1].min() - 0.03
    t = np.arange(frames)[:, None, None] / 30.0
    sway = 0.01 * np.sin(2 * np.pi * (0.5 + 0.1 * seed) * t) * np.array([1.0, 0.0, 0.0])
    return (rest[None] + sway).astype(np.float32)


def small_spec(
    name: str = "s",
    n_items: int = 4,
    methods=("a", "b", "c"),
    raters=("r1", "r2", "r3"),
    raters_per_item=None,
    seed: int = 7,
) -> StudySpec:
    items = []
    for i in range(n_items):
        actions = ("walk",) if i % 2 == 0 else ("walk", "wave")
        # meta as the procedural library writes it: a blind screen must not show any of it
        motions = {
            m: Motion(
                fps=30.0,
                joints=standing_joints(seed=10 * i + k),
                meta={"degradation": m, "segments": [[0, 40, actions[0]]], "labels": list(actions)},
            )
            for k, m in enumerate(methods)
        }
        items.append(
            StudyItem(
                key=f"item{i}",
                prompt=" then ".join(actions),
                actions=actions,
                motions=motions,
                family="locomotion" if i % 2 == 0 else "gesture",
            )
        )
    return StudySpec(name=name, items=items, raters=list(raters), raters_per_item=raters_per_item, seed=seed)


def complete_rating(assignment, score: int = 7) -> dict:
    labels = COMPLETE_MULTI if assignment.multi_action else COMPLETE_SINGLE
    return {side: {"labels": dict(labels), "score": score} for side in assignment.sides}
