"""A simulated study with raters of known behaviour, rated through the real store.

Every sequence has a true quality (1-10) and true rubric labels; gold motions' labels are the
truth. Raters:

- ``cara``, ``dev``, ``eli``: consistent -- the true score plus Gaussian noise (sd 0.6-0.9),
  the true labels 92 % of the time, the preference that follows their own scores, ~20-30 s
  an item;
- ``rand``: answers at random (score, labels and preference uniform) in ~2.5 s an item;
- ``lefty``: scores like a consistent rater but adds 2 points to the left motion, and always
  prefers the left one;
- ``zoe``: enrolled, rates nothing.
"""

from __future__ import annotations

import numpy as np

from motionscope.engine.motion import Motion
from motionscope.engine.rating.store import Store
from motionscope.engine.rating.study import StudyItem, StudySpec
from rating_fixtures import standing_joints

RATERS = ("cara", "dev", "eli", "rand", "lefty", "zoe")
CONSISTENT = {"cara": 0.6, "dev": 0.9, "eli": 0.8}
GOLD_CLEAN = {"correct": "all_correct", "physical": "good"}
GOLD_DEFECT = {"physical": "major_issues"}


def simulated_spec(seed: int = 0, n_items: int = 20, n_gold: int = 4) -> tuple[StudySpec, dict]:
    """The spec and the truth: {(item key, method): (quality, labels)}."""
    rng = np.random.default_rng([seed, 1])
    items, truth = [], {}
    for i in range(n_items + n_gold):
        multi = i % 2 == 1
        actions = ("walk", "wave") if multi else ("walk",)
        gold = i >= n_items
        key = f"{'g' if gold else 'p'}{i:02d}"
        motions = {
            m: Motion(30.0, joints=standing_joints(frames=20, seed=2 * i + k), meta={"method": m})
            for k, m in enumerate(("clean", "defect"))
        }
        clean_q, defect_q = float(rng.uniform(6.5, 9.5)), float(rng.uniform(1.5, 5.0))
        clean_labels = dict(GOLD_CLEAN) | ({"order": "yes", "transition": "seamless"} if multi else {})
        defect_labels = {"correct": "all_correct", "physical": "major_issues" if defect_q < 3.5 else "minor_issues"}
        if multi:
            defect_labels |= {"order": "yes", "transition": "abrupt"}
        if gold:
            defect_labels["physical"] = "major_issues"
        truth[(key, "clean")] = (clean_q, clean_labels)
        truth[(key, "defect")] = (defect_q, defect_labels)
        items.append(
            StudyItem(
                key,
                " then ".join(actions),
                actions,
                motions,
                family="locomotion",
                gold={"clean": dict(GOLD_CLEAN), "defect": dict(GOLD_DEFECT)} if gold else {},
            )
        )
    spec = StudySpec(
        "simulated", items, raters=list(RATERS), raters_per_item=3, seed=seed, core_items=10, repeats=4, repeat_gap=3
    )
    return spec, truth


def _labels(rng, rubric, multi: bool, true: dict, accuracy: float | None) -> dict:
    """The true label with probability ``accuracy``, else another; ``None``: uniform at random."""
    out = {}
    for d in rubric.applicable(multi):
        if accuracy is None:
            out[d.key] = str(rng.choice(d.label_keys))
        elif rng.random() < accuracy:
            out[d.key] = true[d.key]
        else:
            out[d.key] = str(rng.choice([lab for lab in d.label_keys if lab != true[d.key]]))
    return out


def rate(store: Store, truth: dict, seed: int = 0) -> None:
    """Every rater but zoe rates every one of their trials, as their behaviour says."""
    study = store.study()
    rubric = study.rubric
    method = {s["id"]: (s["key"], s["method"]) for s in store.sequences(study.id)}
    for r_index, rater in enumerate(RATERS):
        if rater == "zoe":
            continue
        rng = np.random.default_rng([seed, 100 + r_index])
        for a in store.assignments(study.id, rater):
            ratings, scores = {}, {}
            for side in a.sides:
                quality, labels = truth[method[a.sequence_id(side)]]
                if rater == "rand":
                    score = int(rng.integers(1, 11))
                    lab = _labels(rng, rubric, a.multi_action, labels, None)
                else:
                    noise = CONSISTENT.get(rater, 0.7)
                    bonus = 2.0 if rater == "lefty" and side == "left" else 0.0
                    score = int(np.clip(round(quality + bonus + rng.normal(0, noise)), 1, 10))
                    lab = _labels(rng, rubric, a.multi_action, labels, 0.92)
                ratings[side] = {"labels": lab, "score": score}
                scores[side] = score
            if len(a.sides) < 2:
                preference = None
            elif rater == "rand":
                preference = str(rng.choice(["left", "right", "tie"]))
            elif rater == "lefty":
                preference = "left"
            else:
                d = scores["left"] - scores["right"]
                preference = "tie" if d == 0 else ("left" if d > 0 else "right")
            seconds = (
                float(rng.lognormal(np.log(2.5), 0.3))
                if rater == "rand"
                else float(rng.lognormal(np.log(20 + 4 * r_index), 0.35))
            )
            store.submit(
                a.id,
                ratings,
                preference=preference,
                time_spent_s=seconds,
                app_version="simulation",
                client="web" if r_index % 2 else "desktop",
            )


def simulated_store(path, seed: int = 0) -> Store:
    store = Store(path, create=True)
    spec, truth = simulated_spec(seed)
    store.create_study(spec)
    rate(store, truth, seed)
    return store
