"""A rating study: what is rated, by whom, in which order and on which side -- all from a seed.

Vocabulary:

- an **item** is one prompt (with its category, action family and action labels) and one or
  more motions of it, each from a named **method** (``"clean"``, ``"jitter"``, a model...);
- a **sequence** is one (item, method) motion: the unit that gets a human score h_ij and a
  judge score G_i in the alignment analysis (paper C.3);
- a **trial** (stored as an *assignment*) is what one rater sees at once: one item's prompt
  and two of its sequences side by side (one, when an item has an odd count left over).

Study design, beyond plain items:

- **gold items** (``StudyItem.gold``): items whose rubric labels are known, e.g. a clean
  motion against one degraded on purpose (``assets_procedural/degrade.py``). ``gold`` maps a
  method to the labels known for it (``{"foot_sliding": {"physical": "major_issues"}}``);
  a dimension left out is not known. Every rater sees every gold item, so gold accuracy
  compares raters on the same checks. Gold items are quality control: the agreement and
  alignment statistics leave them out.
- **planned overlap** (``StudySpec.core_items`` = K): K items, drawn from ``seed`` among the
  non-gold ones, form a common core every rater sees; the rest are split, each going to
  ``raters_per_item`` raters (1 when left unset). Without a core, ``raters_per_item`` applies
  to every item (None: every rater sees every item).
- **repeat trials** (``StudySpec.repeats`` = R per rater): R of a rater's two-motion trials
  (not gold ones) are shown again later with the sides swapped, at least ``repeat_gap``
  (>= 2) positions after the first showing, so never back to back. They measure each
  rater's test-retest consistency and side bias. Nothing a rater is shown marks a trial as a
  repeat or as gold (``Trial.repeat_of`` is stored apart from what the screens read).

``plan_assignments`` makes every rater's trials. Which raters see a split item: raters are
put in an order drawn from ``seed`` and the i-th split item goes to the ``raters_per_item``
raters starting at position ``i * raters_per_item`` (cyclically), so the load is balanced.
Per rater, from ``(seed, rater index)``: each item's sequences are shuffled and cut into pairs
(the shuffle decides left and right), and the rater's trials are shuffled into their
presentation order; then the repeats are drawn and inserted (their own random stream, so a
study without repeats gets the same plan as when repeats did not exist). The same seed gives the same plan.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np

from motionscope.engine.motion import Motion
from motionscope.engine.rating.rubric import Rubric

CATEGORIES = ("single", "multi")
MIN_REPEAT_GAP = 2  #: a repeat is at least this many positions after its original: never back to back
DEFAULT_REPEAT_GAP = 5


class StudyError(ValueError):
    """A study definition is inconsistent; the message names the item or field."""


@dataclass
class StudyItem:
    key: str  #: unique within the study, e.g. "p03-walk"
    prompt: str
    actions: tuple[str, ...]  #: the prompt's actions, in order; one = single-action
    motions: dict[str, Motion]  #: method name -> motion
    family: str = ""  #: action family: locomotion / manipulation / gesture / full-body
    category: str = ""  #: "single" or "multi"; derived from ``actions`` when empty
    #: gold: method -> {dimension: label} known for that motion; empty: not a gold item
    gold: dict[str, dict[str, str]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.actions = tuple(self.actions)
        if not self.category:
            self.category = "multi" if len(self.actions) > 1 else "single"

    @property
    def is_gold(self) -> bool:
        return bool(self.gold)


@dataclass
class StudySpec:
    name: str
    items: list[StudyItem]
    raters: list[str]
    raters_per_item: int | None = None  #: None: every rater sees every item (see core_items)
    seed: int = 0
    rubric: Rubric = field(default_factory=Rubric.default)
    description: str = ""
    core_items: int = 0  #: planned overlap: K non-gold items every rater sees
    repeats: int = 0  #: per rater: trials shown again later, sides swapped
    repeat_gap: int = DEFAULT_REPEAT_GAP  #: positions from a trial to its repeat, at least 2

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
            validate_gold(it.gold, it.motions, self.rubric, it.category == "multi", where)
        names = list(self.raters)
        if len(set(names)) != len(names) or any(not n.strip() for n in names):
            raise StudyError(f"study '{self.name}': rater names must be unique and non-empty")
        if self.raters_per_item is not None and not (1 <= self.raters_per_item <= max(1, len(names))):
            raise StudyError(
                f"study '{self.name}': raters_per_item must be between 1 and {len(names)}, got {self.raters_per_item}"
            )
        plain = sum(not it.is_gold for it in self.items)
        if not isinstance(self.core_items, int) or not 0 <= self.core_items <= plain:
            raise StudyError(
                f"study '{self.name}': core_items must be between 0 and {plain} "
                f"(the items that are not gold), got {self.core_items!r}"
            )
        if not isinstance(self.repeats, int) or self.repeats < 0:
            raise StudyError(f"study '{self.name}': repeats must be a non-negative integer, got {self.repeats!r}")
        if not isinstance(self.repeat_gap, int) or self.repeat_gap < MIN_REPEAT_GAP:
            raise StudyError(
                f"study '{self.name}': repeat_gap must be at least {MIN_REPEAT_GAP} "
                f"(a repeat is never shown right after its original), got {self.repeat_gap!r}"
            )

    @property
    def split_raters_per_item(self) -> int | None:
        """Raters per item outside the core and gold: ``raters_per_item``, or 1 when a core is
        planned and it is unset (None: every rater sees every item)."""
        return 1 if self.core_items and self.raters_per_item is None else self.raters_per_item

    @property
    def design(self) -> dict[str, int]:
        """What the store keeps of the design, to enrol later raters the same way."""
        return {"core_items": self.core_items, "repeats": self.repeats, "repeat_gap": self.repeat_gap}


def validate_gold(
    gold: Mapping[str, Mapping[str, str]],
    methods: Sequence[str] | Mapping,
    rubric: Rubric,
    multi_action: bool,
    where: str,
) -> None:
    """Check an item's gold labels: known methods, rubric dimensions that apply, rubric labels."""
    if not isinstance(gold, Mapping):
        raise StudyError(f"{where}: gold must map methods to {{dimension: label}}")
    for method, labels in gold.items():
        if method not in methods:
            raise StudyError(
                f"{where}: gold names method '{method}', which the item does not have "
                f"(has: {', '.join(sorted(methods))})"
            )
        if not isinstance(labels, Mapping) or not labels:
            raise StudyError(f"{where}: gold '{method}': give at least one {{dimension: label}}")
        for dim, label in labels.items():
            if dim not in rubric.keys:
                raise StudyError(
                    f"{where}: gold '{method}': unknown dimension '{dim}' "
                    f"(rubric {rubric.identity} has: {', '.join(rubric.keys)})"
                )
            d = rubric.dimension(dim)
            if not d.applies(multi_action):
                raise StudyError(
                    f"{where}: gold '{method}': dimension '{dim}' does not apply to a "
                    f"{'multi' if multi_action else 'single'}-action prompt"
                )
            if label not in d.label_keys:
                raise StudyError(
                    f"{where}: gold '{method}': dimension '{dim}': unknown label {label!r} "
                    f"(allowed: {', '.join(d.label_keys)})"
                )


@dataclass(frozen=True)
class Trial:
    """One planned assignment: rater, position in their order, item, and the methods shown.
    ``repeat_of``: for a repeat trial, the position of the trial it repeats (sides swapped)."""

    rater: str
    position: int
    item_key: str
    left: str
    right: str | None
    repeat_of: int | None = None


@dataclass(frozen=True)
class StudyDesign:
    """A stored study's design, read back (``Store.study_design``): for the analyses, never
    for the rating screens."""

    core_items: int
    repeats: int
    repeat_gap: int
    raters_per_item: int | None
    core: frozenset[str]  #: item keys in the planned overlap
    gold_items: frozenset[str]  #: item keys of gold items
    gold: dict[int, dict[str, str]]  #: sequence id -> its known labels
    repeat_of: dict[int, int]  #: repeat assignment id -> the assignment it repeats


def core_item_keys(items: Sequence[StudyItem], core_items: int, seed: int) -> frozenset[str]:
    """The K items of the planned overlap, drawn from ``seed`` among the non-gold items."""
    plain = [it.key for it in items if not it.is_gold]
    order = np.random.default_rng([seed, 0xC0DE]).permutation(len(plain))
    return frozenset(plain[i] for i in order[:core_items])


def item_raters(
    num_items: int, raters: Sequence[str], raters_per_item: int | None, seed: int, shared: Sequence[bool] | None = None
) -> list[list[str]]:
    """For each item, the raters who see it (balanced, seeded). ``shared[i]``: item i goes to
    every rater (gold and core items); the others are split ``raters_per_item`` ways."""
    shared = list(shared) if shared is not None else [False] * num_items
    if raters_per_item is None or raters_per_item >= len(raters):
        return [list(raters) for _ in range(num_items)]
    order = np.random.default_rng([seed, 0x5EED]).permutation(len(raters))
    k = raters_per_item
    out, split = [], 0
    for i in range(num_items):
        if shared[i]:
            out.append(list(raters))
            continue
        out.append([raters[order[(split * k + j) % len(raters)]] for j in range(k)])
        split += 1
    return out


def plan_rater_trials(
    rater: str,
    rater_index: int,
    items: Sequence[tuple[str, Sequence[str]]],
    seed: int,
    repeats: int = 0,
    repeat_gap: int = DEFAULT_REPEAT_GAP,
    not_repeated: frozenset[str] = frozenset(),
) -> list[Trial]:
    """One rater's trials: ``items`` are (item key, method names) of the items this rater
    sees; ``repeats`` of the two-motion trials whose item is not in ``not_repeated`` (gold) are
    shown again, sides swapped, at least ``repeat_gap`` positions later."""
    rng = np.random.default_rng([seed, 1 + rater_index])
    pairs: list[tuple[str, str, str | None]] = []
    for key, methods in items:
        shuffled = [methods[i] for i in rng.permutation(len(methods))]
        for s in range(0, len(shuffled), 2):
            chunk = shuffled[s : s + 2]
            pairs.append((key, chunk[0], chunk[1] if len(chunk) > 1 else None))
    order = rng.permutation(len(pairs))
    base = [Trial(rater, pos, *pairs[i]) for pos, i in enumerate(order)]
    if repeats == 0:
        return base
    return _insert_repeats(
        base, repeats, repeat_gap, not_repeated, np.random.default_rng([seed, 1 + rater_index, 0x2E9])
    )


def _insert_repeats(
    base: list[Trial], repeats: int, gap: int, not_repeated: frozenset[str], rng: np.random.Generator
) -> list[Trial]:
    """Insert ``repeats`` sides-swapped copies into ``base`` (positions 0..N-1).

    An original at base position p is eligible when it has two sides, its item may be
    repeated, and p + gap <= N. Its copy goes in just before base trial s, s drawn from
    [p + gap, N] (N: at the end), so at least gap - 1 base trials lie between the two showings
    and the final distance is at least ``gap``.
    """
    n = len(base)
    rater = base[0].rater if base else "?"
    eligible = [
        t.position for t in base if t.right is not None and t.item_key not in not_repeated and t.position + gap <= n
    ]
    if len(eligible) < repeats:
        raise StudyError(
            f"rater '{rater}': {repeats} repeat(s) at least {gap} trials after their original "
            f"need {repeats} two-motion trials early enough in {n} trials; only {len(eligible)} are "
            "(lower repeats or repeat_gap, or give this rater more items)"
        )
    chosen = sorted(int(p) for p in rng.choice(eligible, size=repeats, replace=False))
    slots = {p: int(rng.integers(p + gap, n + 1)) for p in chosen}
    # sort key: (slot, 0 = the inserted copies before the base trial at that slot, random tie-break)
    keyed: list[tuple[tuple[int, int, float], Trial, int | None]] = [((t.position, 1, 0.0), t, None) for t in base]
    keyed += [((slots[p], 0, float(rng.random())), base[p], p) for p in chosen]
    keyed.sort(key=lambda k: k[0])
    final_pos = {}
    out: list[Trial] = []
    for pos, (_, t, original) in enumerate(keyed):
        if original is None:
            final_pos[t.position] = pos
            out.append(Trial(t.rater, pos, t.item_key, t.left, t.right))
        else:
            out.append(Trial(t.rater, pos, t.item_key, t.right, t.left, repeat_of=original))
    out = [
        Trial(t.rater, t.position, t.item_key, t.left, t.right, final_pos[t.repeat_of])
        if t.repeat_of is not None
        else t
        for t in out
    ]
    check_repeats(out, gap)
    return out


def check_repeats(trials: Sequence[Trial], gap: int = MIN_REPEAT_GAP) -> None:
    """Raise ``StudyError`` unless every repeat comes ``gap`` or more positions after its
    original, shows the same two motions with the sides swapped, and repeats a non-repeat."""
    by_pos = {t.position: t for t in trials}
    for t in trials:
        if t.repeat_of is None:
            continue
        o = by_pos.get(t.repeat_of)
        if o is None or o.repeat_of is not None or t.position - o.position < gap:
            raise StudyError(f"rater '{t.rater}': repeat at {t.position} of {t.repeat_of} breaks the design")
        if (o.item_key, o.left, o.right) != (t.item_key, t.right, t.left):
            raise StudyError(f"rater '{t.rater}': repeat at {t.position} does not swap the sides of {t.repeat_of}")


def plan_assignments(spec: StudySpec) -> list[Trial]:
    """Every rater's trials for ``spec`` (see the module docstring for the rules)."""
    spec.validate()
    core = core_item_keys(spec.items, spec.core_items, spec.seed)
    per_item = spec.split_raters_per_item
    shared = [it.is_gold or it.key in core for it in spec.items]
    who = item_raters(len(spec.items), spec.raters, per_item, spec.seed, shared)
    gold = frozenset(it.key for it in spec.items if it.is_gold)
    trials: list[Trial] = []
    for r_index, rater in enumerate(spec.raters):
        mine = [(it.key, sorted(it.motions)) for it, rs in zip(spec.items, who, strict=True) if rater in rs]
        trials.extend(plan_rater_trials(rater, r_index, mine, spec.seed, spec.repeats, spec.repeat_gap, gold))
    return trials
