"""One rater's rating session on a study: the rating screen's model, with no drawing in it.

``RatingSession`` holds which assignment is shown, what the rater has entered for it (the
form), the time spent and the keyboard focus; the screen (``viewer/ui/screens/rating.py``)
draws it and calls its methods, and tests drive it directly::

    session = RatingSession(store, rater="ann")     # or rater=None and sign_in(name) later
    session.set_label("left", "physical", "good"); session.set_score("left", 7)
    ...
    session.submit()                                # committed to the store, then the next item

Blind by construction: ``motions()`` returns the motions without their metadata, and nothing
here reads the store's method names.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from motionscope import __version__
from motionscope.engine.rating.rubric import Dimension
from motionscope.engine.rating.store import Assignment, RatingError, Store, StoreError, utc_now

SIDE_NAMES = {"left": "A", "right": "B"}
#: What the first -/= gives an unset score: the middle of the 1-10 scale, rounded down.
SCORE_START = 5
PREFERENCE_CYCLE = (None, "left", "right", "tie")


@dataclass
class SideForm:
    labels: dict[str, str] = field(default_factory=dict)
    score: int | None = None


class RatingSession:
    """One rater's session on one study of a ``Store``.

    ``index`` is the assignment shown; it starts at the first one not yet rated (pick up where
    you left off). ``form`` holds what the rater has entered for the shown assignment (filled
    from the latest revision when revisiting a rated one).
    """

    def __init__(
        self, store: Store, rater: str | None = None, study: str | None = None, app_version: str = __version__
    ):
        self.store = store
        self.study = store.study(study)
        self.rubric = self.study.rubric
        self.app_version = app_version
        self.rater: str | None = None
        self.assignments: list = []
        self.index = 0
        self.form: dict[str, SideForm] = {}
        self.preference: str | None = None
        self.comment = ""
        self.time_spent = 0.0
        self.message = ""
        self.focus_side = "left"
        self.focus_field = 0
        if rater:
            self.sign_in(rater)

    # ------------------------------------------------------------------ navigation
    def sign_in(self, rater: str) -> None:
        """Sign in by name or by rater id; ``message`` says why when there is no such rater."""
        name = rater.strip()
        if name not in self.store.raters(self.study.id) and name.isdigit():
            name = self.store.rater_name(self.study.id, int(name)) or name  # signed in by rater id
        try:
            self.assignments = self.store.assignments(self.study.id, name)
        except StoreError:
            self.message = f"no rater '{name}' in study '{self.study.name}'"
            return
        self.rater = name
        first_open = next((i for i, a in enumerate(self.assignments) if a.revision == 0), len(self.assignments) - 1)
        self.go_to(max(first_open, 0))
        self.message = f"signed in as {name}"

    @property
    def signed_in(self) -> bool:
        return self.rater is not None and bool(self.assignments)

    @property
    def current(self) -> Assignment | None:
        return self.assignments[self.index] if self.signed_in else None

    @property
    def done(self) -> int:
        return sum(a.revision > 0 for a in self.assignments)

    def go_to(self, index: int) -> None:
        self.index = max(0, min(index, len(self.assignments) - 1))
        a = self.current
        self.assignments[self.index] = a = self.store.assignment(a.id)  # fresh revision count
        previous = self.store.submission(a.id) if a.revision else None
        self.form = {side: SideForm() for side in a.sides}
        self.preference = None
        self.comment = ""
        if previous:
            for side, r in previous["ratings"].items():
                self.form[side] = SideForm(dict(r["labels"]), int(r["score"]))
            self.preference = previous["preference"]
            self.comment = previous["comment"]
        self.time_spent = 0.0
        self.started_at = utc_now()
        self.focus_side, self.focus_field = "left", 0
        self._as_loaded = self._snapshot()

    def _snapshot(self) -> tuple:
        return (
            tuple((side, tuple(sorted(f.labels.items())), f.score) for side, f in sorted(self.form.items())),
            self.preference,
            self.comment,
        )

    def unsaved(self) -> str | None:
        """What leaving now would lose: None when the form is as stored (or empty)."""
        if not self.signed_in or self._snapshot() == self._as_loaded:
            return None
        return (
            f"Item {self.index + 1} has a rating that is not submitted yet; quitting discards it "
            "(Enter submits it once every field is set)."
        )

    def motions(self) -> dict[str, Any]:
        """side -> Motion of the shown assignment, without metadata (blind: no segment labels,
        no degradation name, no source)."""
        a = self.current
        return {side: self.store.sequence_motion(a.sequence_id(side), blind=True) for side in a.sides}

    # ------------------------------------------------------------------ the form
    def dimensions(self) -> tuple[Dimension, ...]:
        return self.rubric.applicable(self.current.multi_action)

    def fields(self) -> list[str]:
        return [d.key for d in self.dimensions()] + ["score"]

    def missing(self) -> list[str]:
        out = []
        for side in self.current.sides:
            f = self.form[side]
            out += [f"{SIDE_NAMES[side]}: {d.key}" for d in self.dimensions() if d.key not in f.labels]
            if f.score is None:
                out.append(f"{SIDE_NAMES[side]}: score")
        return out

    def set_label(self, side: str, dimension: str, label: str) -> None:
        self.form[side].labels[dimension] = label

    def set_score(self, side: str, score: int) -> None:
        self.form[side].score = max(1, min(10, int(score)))

    def nudge(self, delta: int) -> None:
        """Change the focused field's value by ``delta`` steps."""
        if self.focus_side not in self.form:
            return
        key = self.fields()[self.focus_field]
        f = self.form[self.focus_side]
        if key == "score":
            # An unset score starts at the middle of the 1-10 scale (5, rounded down), whichever
            # way the key points; later presses step by one.
            self.set_score(self.focus_side, f.score + delta if f.score else SCORE_START)
            return
        labels = self.rubric.dimension(key).label_keys
        i = labels.index(f.labels[key]) + delta if key in f.labels else (0 if delta > 0 else len(labels) - 1)
        f.labels[key] = labels[i % len(labels)]

    def cycle_preference(self) -> None:
        if len(self.current.sides) < 2:
            return
        self.preference = PREFERENCE_CYCLE[(PREFERENCE_CYCLE.index(self.preference) + 1) % len(PREFERENCE_CYCLE)]

    def submit(self) -> int | None:
        """Store the form (committed before this returns) and move to the next item; the
        revision number, or None (with ``message`` saying what is missing) when incomplete."""
        missing = self.missing()
        if missing:
            self.message = "not submitted: still to rate " + ", ".join(missing)
            return None
        a = self.current
        ratings = {side: {"labels": dict(self.form[side].labels), "score": self.form[side].score} for side in a.sides}
        try:
            revision = self.store.submit(
                a.id,
                ratings,
                preference=self.preference,
                time_spent_s=self.time_spent,
                app_version=self.app_version,
                client="desktop",
                rater=self.rater,
                comment=self.comment,
                started_at=self.started_at,
            )
        except RatingError as err:
            self.message = f"not submitted: {err}"
            return None
        self.message = f"saved item {self.index + 1}" + (f" (revision {revision})" if revision > 1 else "")
        self.assignments[self.index] = self.store.assignment(a.id)
        nxt = next(
            (i for i in range(self.index + 1, len(self.assignments)) if self.assignments[i].revision == 0),
            min(self.index + 1, len(self.assignments) - 1),
        )
        self.go_to(nxt)
        return revision
