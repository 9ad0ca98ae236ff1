"""The demo rating study, made from the procedural motion library.

For each prompt (half single actions, half "A then B" compositions, spread over the four
action families) the study holds the clean clip and degraded versions, so ratings have real
differences to find:

- ``clean``: the library's clip;
- ``jitter``: per-frame noise on every joint rotation and the root (``degrade.jitter``);
- ``foot_sliding``: the body glides sideways while the legs keep stepping (``degrade.foot_sliding``);
- ``abrupt_cut``: the transition frames removed, so the pose snaps from the first action into
  the second (for a single action: a skip in the middle) (``degrade.abrupt_cut``);
- ``wrong_action``: the clean clip of another prompt's action(s), under this prompt;
- ``tokenizer``: the clean clip encoded to FSQ tokens and decoded again -- only when a
  tokenizer checkpoint is given or the shipped one (``motionscope/data/tokenizer_demo.pt``)
  exists; otherwise this degradation is left out.

Gold items (``num_gold``, default 4): each a clean clip of its own against one degraded on
purpose so clearly that its rubric label is known -- the raters' gold checks
(``StudyItem.gold``):

- foot sliding (a walk): ``physical`` = ``major_issues``;
- strong jitter (a wave; 0.08 rad per frame): ``physical`` = ``major_issues``;
- penetration (a jump, 15 cm into the floor): ``physical`` = ``major_issues``;
- a missing action (a walk then a wave, cut after the walk): ``correct`` = ``partially_correct``;

and each clean clip ``correct`` = ``all_correct``, ``physical`` = ``good``. Each rater sees
every gold item once; ``repeats`` of each rater's other trials come back later, sides swapped.

``demo_study(...)`` returns a ``StudySpec``; the same arguments give the same study.
"""

from __future__ import annotations

import dataclasses
import importlib.resources
from pathlib import Path
from typing import Sequence

from motionscope.assets_procedural import degrade
from motionscope.engine.motion import Motion
from motionscope.engine.rating.rubric import Rubric
from motionscope.engine.rating.study import StudyItem, StudySpec

#: The prompts, in order: singles and compositions alternate so any prefix is balanced.
DEMO_PROMPTS: tuple[tuple[str, ...], ...] = (
    ("walk",),
    ("cartwheel", "slash"),
    ("wave",),
    ("walk", "sit_stand"),
    ("pick_up",),
    ("run", "jump"),
    ("jump",),
    ("punch", "kick"),
    ("squat",),
    ("walk", "wave"),
    ("slash",),
    ("turn", "pick_up"),
)
#: Gold items: (actions, defect, the defect's known labels), in order.
GOLD_DEFECTS: tuple[tuple[tuple[str, ...], str, dict[str, str]], ...] = (
    (("walk",), "foot_sliding", {"physical": "major_issues"}),
    (("wave",), "jitter", {"physical": "major_issues"}),
    (("jump",), "penetration", {"physical": "major_issues"}),
    (("walk", "wave"), "missing_action", {"correct": "partially_correct"}),
)
GOLD_CLEAN = {"correct": "all_correct", "physical": "good"}
# Package data of the top-level package: found the same way in a checkout and in an installed wheel.
SHIPPED_TOKENIZER = Path(str(importlib.resources.files("motionscope") / "data" / "tokenizer_demo.pt"))


def _clip(actions: Sequence[str], seed: int, body) -> Motion:
    from motionscope.assets_procedural.motions.library import generate_clip, generate_composition

    if len(actions) == 1:
        return generate_clip(actions[0], seed, body=body)
    return generate_composition(actions[0], actions[1], seed, body=body)


def _tokenizer(checkpoint: str | Path | None):
    path = Path(checkpoint) if checkpoint else SHIPPED_TOKENIZER
    if not path.exists():
        if checkpoint:
            raise FileNotFoundError(f"{path}: tokenizer checkpoint not found")
        return None
    from motionscope.engine.tokenizer.checkpoint import load_checkpoint
    from motionscope.engine.tokenizer.codec import MotionTokenizer

    return MotionTokenizer(load_checkpoint(path))


def _reconstructed(tokenizer, clip: Motion) -> Motion:
    decoded = tokenizer.decode(tokenizer.encode(clip))
    meta = dict(clip.meta)
    meta["degradation"] = "tokenizer"
    return dataclasses.replace(decoded, meta=meta)


def _degraded(defect: str, clip: Motion, seed: int) -> Motion:
    if defect == "jitter":
        return degrade.jitter(clip, seed=seed, rotation_sigma_rad=0.08, root_sigma_m=0.02)
    return getattr(degrade, defect)(clip)


def gold_items(num_gold: int, seed: int, body) -> list[StudyItem]:
    """The first ``num_gold`` of ``GOLD_DEFECTS`` as gold items (clips of their own seeds)."""
    if not 0 <= num_gold <= len(GOLD_DEFECTS):
        raise ValueError(f"num_gold must be between 0 and {len(GOLD_DEFECTS)}, got {num_gold}")
    items = []
    for g, (actions, defect, known) in enumerate(GOLD_DEFECTS[:num_gold]):
        clip = _clip(actions, seed * 1000 + 500 + g, body)
        items.append(
            StudyItem(
                key=f"g{g + 1:02d}-{'-'.join(actions)}",
                prompt=clip.meta["prompt"],
                actions=actions,
                motions={"clean": clip, defect: _degraded(defect, clip, seed * 1000 + 500 + g)},
                family=clip.meta.get("category", ""),
                gold={"clean": dict(GOLD_CLEAN), defect: dict(known)},
            )
        )
    return items


def demo_study(
    name: str = "demo",
    raters: Sequence[str] = ("rater1", "rater2", "rater3", "rater4"),
    raters_per_item: int | None = None,
    seed: int = 0,
    num_prompts: int = 8,
    rubric: Rubric | None = None,
    body=None,
    tokenizer_checkpoint: str | Path | None = None,
    num_gold: int = 4,
    repeats: int | None = None,
    repeat_gap: int | None = None,
    core_items: int = 0,
) -> StudySpec:
    """The demo ``StudySpec``: ``num_prompts`` prompts (at most ``len(DEMO_PROMPTS)``), each
    with the clean clip and its degraded versions, and ``num_gold`` gold items; ``seed``
    drives the clips and the study's assignment order; ``repeats``, ``repeat_gap`` and
    ``core_items`` are the design's (``StudySpec``; by default 2 repeats at least 3 trials
    after their original, and 1 repeat at least 2 after it in a one-prompt study, whose few
    trials leave no room for more). ``body`` is the BodyModel the clips are made for
    (default: the procedural default body)."""
    if not 1 <= num_prompts <= len(DEMO_PROMPTS):
        raise ValueError(f"num_prompts must be between 1 and {len(DEMO_PROMPTS)}, got {num_prompts}")
    prompts = DEMO_PROMPTS[:num_prompts]
    if repeats is None:
        repeats = 2 if num_prompts > 1 else 1
    if repeat_gap is None:
        repeat_gap = 3 if num_prompts > 1 else 2
    tokenizer = _tokenizer(tokenizer_checkpoint)
    clean = [_clip(actions, seed * 1000 + i, body) for i, actions in enumerate(prompts)]
    items = []
    for i, (actions, clip) in enumerate(zip(prompts, clean, strict=True)):
        # the wrong action: the next prompt with the same number of actions, but other actions
        others = [
            j for j in range(len(prompts)) if len(prompts[j]) == len(actions) and not set(prompts[j]) & set(actions)
        ]
        if others:
            wrong = clean[min(others, key=lambda j: (j - i) % len(prompts))]
        else:  # a one-prompt study: make another action up
            wrong = _clip(("wave",) if actions[0] != "wave" else ("walk",), seed * 1000 + 999, body)
        wrong_meta = dict(wrong.meta)
        wrong_meta.update(degradation="wrong_action", shown_actions=list(wrong.meta.get("labels", [])))
        motions = {
            "clean": clip,
            "jitter": degrade.jitter(clip, seed=seed * 1000 + i),
            "foot_sliding": degrade.foot_sliding(clip),
            "abrupt_cut": degrade.abrupt_cut(clip),
            "wrong_action": dataclasses.replace(wrong, meta=wrong_meta),
        }
        if tokenizer is not None:
            motions["tokenizer"] = _reconstructed(tokenizer, clip)
        family = clip.meta.get("category", "")
        items.append(
            StudyItem(
                key=f"p{i + 1:02d}-{'-'.join(actions)}",
                prompt=clip.meta["prompt"],
                actions=tuple(actions),
                motions=motions,
                family=family,
            )
        )
    description = (
        f"Demo study from the procedural library: clean clips and degraded versions ({', '.join(items[0].motions)})."
    )
    gold = gold_items(num_gold, seed, body)
    if gold:
        defects = ", ".join(method for g in gold for method in g.motions if method != "clean")
        description += f" {len(gold)} gold items: a clean clip against {defects}."
    return StudySpec(
        name=name,
        items=items + gold,
        raters=list(raters),
        raters_per_item=raters_per_item,
        seed=seed,
        rubric=rubric or Rubric.default(),
        description=description,
        core_items=core_items,
        repeats=repeats,
        repeat_gap=repeat_gap,
    )
