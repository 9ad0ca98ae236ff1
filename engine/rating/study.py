"""A rating study: what is rated, by whom, in which order and on which side -- all from a seed.

Vocabulary:

- an **item** is one prompt (with its category, action family and action labels) and one or
  more motions of it, each from a named **method** (``"clean"``, ``"jitter"``, a model...);
- a **sequence** is one (item, method) motion: the unit that gets a human score h_ij and a
  judge score G_i in the alignment analysis (paper C.3);
- a **trial** (stored as an *assignment*) is what one rater sees at once: one item's prompt
  and two of its sequences side by side (one, when an item has an odd count left over).

``plan_assignments`` makes every rater's trials. Which raters see an item: raters are put in
an order drawn from ``seed`` and item ``i`` goes to the ``raters_per_item`` raters starting at
position ``i * raters_per_item`` (cyclically), so the load is balanced. Per rater, from
``(seed, rater index)``: each item's sequences are shuffled and cut into pairs (the shuffle
decides left and right), and the rater's trials are shuffled into their presentation order.
The same seed gives the same plan.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from motionscope.engine.motion import Motion
from motionscope.engine.rating.rubric import Rubric

CATEGORIES = ("single", "multi")


class StudyError(ValueError):
    """A study definition is inconsistent; the message names the item or field."""


@dataclass
class StudyItem:
    key: str                      #: unique within the study, e.g. "p03-walk"
    prompt: str
    actions: tuple[str, ...]      #: the prompt's actions, in order; one = single-action
    motions: dict[str, Motion]    #: method name -> motion
    family: str = ""              #: action family: locomotion / manipulation / gesture / full-body
    category: str = ""            #: "single" or "multi"; derived from ``actions`` when empty

    def __post_init__(self) -> None:
        self.actions = tuple(self.actions)
        if not self.category:
            self.category = "multi" if len(self.actions) > 1 else "single"


@dataclass
class StudySpec:
    name: str
    items: list[StudyItem]
    raters: list[str]
    raters_per_item: int | None = None   #: None: every rater sees every item
    seed: int = 0
    rubric: Rubric = field(default_factory=Rubric.default)
    description: str = ""

    def validate(self) -> None:
        if not self.name or not isinstance(self.name, str):
            raise StudyError("study: needs a name")
        if not self.items:
            raise StudyError(f"study '{self.name}': has no items")
        keys = [it.key for it in self.items]
        dup = {k for k in keys if keys.count(k) > 1}
        if dup:
            raise StudyError(f"study '{self.name}': duplicate item key(s) {sorted(dup)}")
        for it in self.items:
            where = f"study '{self.name}', item '{it.key}'"
            if not it.prompt.strip():
                raise StudyError(f"{where}: empty prompt")
            if not it.actions:
                raise StudyError(f"{where}: needs at least one action label")
            if not it.motions:
                raise StudyError(f"{where}: has no motions")
            if it.category not in CATEGORIES:
                raise StudyError(f"{where}: category must be one of {CATEGORIES}, got {it.category!r}")
            if (it.category == "multi") != (len(it.actions) > 1):
                raise StudyError(f"{where}: category '{it.category}' does not match {len(it.actions)} action(s)")
        names = list(self.raters)
        if len(set(names)) != len(names) or any(not n.strip() for n in names):
            raise StudyError(f"study '{self.name}': rater names must be unique and non-empty")
        if self.raters_per_item is not None and not (1 <= self.raters_per_item <= max(1, len(names))):
            raise StudyError(f"study '{self.name}': raters_per_item must be between 1 and {len(names)}, "
                             f"got {self.raters_per_item}")


@dataclass(frozen=True)
class Trial:
    """One planned assignment: rater, position in their order, item, and the methods shown."""

    rater: str
    position: int
    item_key: str
    left: str
    right: str | None


def item_raters(num_items: int, raters: Sequence[str], raters_per_item: int | None, seed: int) -> list[list[str]]:
    """For each item, the raters who see it (balanced, seeded)."""
    if raters_per_item is None or raters_per_item >= len(raters):
        return [list(raters) for _ in range(num_items)]
    order = np.random.default_rng([seed, 0x5EED]).permutation(len(raters))
    k = raters_per_item
    return [[raters[order[(i * k + j) % len(raters)]] for j in range(k)] for i in range(num_items)]


def plan_rater_trials(rater: str, rater_index: int, items: Sequence[tuple[str, Sequence[str]]], seed: int) -> list[Trial]:
    """One rater's trials: ``items`` are (item key, method names) of the items this rater sees."""
    rng = np.random.default_rng([seed, 1 + rater_index])
    pairs: list[tuple[str, str, str | None]] = []
    for key, methods in items:
        shuffled = [methods[i] for i in rng.permutation(len(methods))]
        for s in range(0, len(shuffled), 2):
            chunk = shuffled[s:s + 2]
            pairs.append((key, chunk[0], chunk[1] if len(chunk) > 1 else None))
    order = rng.permutation(len(pairs))
    return [Trial(rater, pos, *pairs[i]) for pos, i in enumerate(order)]


def plan_assignments(spec: StudySpec) -> list[Trial]:
    """Every rater's trials for ``spec`` (see the module docstring for the rules)."""
    spec.validate()
    who = item_raters(len(spec.items), spec.raters, spec.raters_per_item, spec.seed)
    trials: list[Trial] = []
    for r_index, rater in enumerate(spec.raters):
        mine = [(it.key, sorted(it.motions)) for it, rs in zip(spec.items, who) if rater in rs]
        trials.extend(plan_rater_trials(rater, r_index, mine, spec.seed))
    return trials
