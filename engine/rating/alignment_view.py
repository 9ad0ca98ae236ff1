"""The alignment screen's model: a study's judge-human alignment, recomputed while it runs.

    view = AlignmentView(store, judge="heuristic")
    view.maybe_refresh()                       # every ``refresh_s`` seconds, from the store
    view.nearest(7.5, 6.0)                     # the point under the mouse in (judge, human) units
    view.item_motions(view.selected)           # what "Show" puts side by side

No drawing here: ``viewer/ui/screens/alignment.py`` draws it.
"""

from __future__ import annotations

import time

import numpy as np

from motionscope.engine.motion import Motion
from motionscope.engine.rating.alignment import Alignment, Point, align_store
from motionscope.engine.rating.store import Store, StoreError


class AlignmentView:
    """Alignment numbers for one study and judge of a ``Store``, refreshed on demand."""

    def __init__(self, store: Store, judge: str | None = None, study: str | None = None, refresh_s: float = 2.0):
        self.store = store
        self.study_name = study
        self.judge = judge
        self.refresh_s = refresh_s
        self.result: Alignment | None = None
        self.error = ""
        self.selected: int | None = None  #: sequence id
        self._last = -1e9
        self.refresh()

    def refresh(self) -> None:
        try:
            # no bootstrap: it takes ~1 s a study, too long to redo every refresh_s (align --report has it)
            self.result = align_store(self.store, self.study_name, self.judge, resamples=0)
            self.judge = self.result.judge
            self.error = ""
        except StoreError as err:
            self.result, self.error = None, str(err)
        self._last = time.monotonic()

    def maybe_refresh(self) -> None:
        if time.monotonic() - self._last >= self.refresh_s:
            self.refresh()

    def point(self, sequence_id: int) -> Point | None:
        return next((p for p in self.result.points if p.sequence_id == sequence_id), None) if self.result else None

    def nearest(self, g: float, h: float, max_distance: float = 0.6) -> Point | None:
        """The paired point closest to (judge g, human h), within ``max_distance`` score units."""
        pts = self.result.paired() if self.result else []
        if not pts:
            return None
        d = [np.hypot(p.judge - g, p.human_mean - h) for p in pts]
        i = int(np.argmin(d))
        return pts[i] if d[i] <= max_distance else None

    def fit_line(self) -> tuple[float, float] | None:
        """(intercept, slope) of the least-squares line of human mean on judge score (None
        while the overall correlation is undefined)."""
        if self.result is None or not self.result.overall.ok:
            return None
        paired = self.result.paired()
        slope, intercept = np.polyfit([p.judge for p in paired], [p.human_mean for p in paired], 1)
        return float(intercept), float(slope)

    def item_motions(self, sequence_id: int) -> tuple[tuple[str, Motion], ...]:
        """What "Show" puts side by side, named by method: the motion ``sequence_id`` and the
        best-rated other motion of its item (if the item has another)."""
        p = self.point(sequence_id)
        if p is None or self.result is None:
            return ()
        study = self.store.study(self.result.study)
        others = [s for s in self.store.sequences(study.id) if s["key"] == p.item and s["id"] != sequence_id]
        mean = {q.sequence_id: (q.human_mean if q.human_mean is not None else -1) for q in self.result.points}
        pairs = [(p.method, self.store.sequence_motion(sequence_id))]
        if others:
            best = max(others, key=lambda s: mean.get(s["id"], -1))
            pairs.append((best["method"], self.store.sequence_motion(best["id"])))
        return tuple(pairs)

    def details(self, sequence_id: int) -> dict:
        """Judge assessment and every rater's latest labels and score for one motion."""
        study = self.store.study(self.result.study)
        judge = next((a for a in self.store.assessments(study.id, self.judge) if a["sequence_id"] == sequence_id), None)
        raters = {r["rater"]: r for r in self.store.rating_rows(study.id) if r["sequence_id"] == sequence_id}
        return {"judge": judge, "raters": raters}
