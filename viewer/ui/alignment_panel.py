"""The alignment panel: judge vs mean human score for a store, live while a study runs, and
the place where disagreements get understood.

    view = AlignmentView(store, judge="heuristic")
    app = App(platform, panels=[alignment_panel(view)], layout="side-by-side")

It shows the scatter (implot; colours: single / multi-action) with the fit line and r, a
table of the overall, per-category and per-rater correlations and Krippendorff's alpha, and
the motions sorted by |judge - humans|. Clicking a point (or a row) selects that motion: its
judge assessment (labels, score, rationale) and every rater's rubric labels and score are
listed, and "Show" opens the item in the viewports -- the selected motion in A and the item's
best-rated other motion in B, named by method (this is the researcher's view, not blind).
The numbers are recomputed from the store every ``refresh_s`` seconds.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from imgui_bundle import imgui, implot

from motionscope.engine.rating.alignment import align_store
from motionscope.engine.rating.report import fit_label
from motionscope.viewer.ui.panel import Panel
from motionscope.viewer.ui.probe import mark

CATEGORY_COLOURS = {"single": (0.12, 0.47, 0.71, 1.0), "multi": (0.84, 0.15, 0.16, 1.0)}


class AlignmentView:
    """Alignment numbers for one study and judge of a ``Store``, refreshed on demand."""

    def __init__(self, store, judge: str | None = None, study: str | None = None, refresh_s: float = 2.0):
        self.store = store
        self.study_name = study
        self.judge = judge
        self.refresh_s = refresh_s
        self.result = None
        self.error = ""
        self.selected: int | None = None   #: sequence id
        self._last = -1e9
        self.refresh()

    def refresh(self) -> None:
        from motionscope.engine.rating.store import StoreError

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

    def point(self, sequence_id: int):
        return next((p for p in self.result.points if p.sequence_id == sequence_id), None) if self.result else None

    def nearest(self, g: float, h: float, max_distance: float = 0.6):
        """The paired point closest to (judge g, human h), within ``max_distance`` score units."""
        pts = self.result.paired() if self.result else []
        if not pts:
            return None
        d = [np.hypot(p.judge - g, p.human_mean - h) for p in pts]
        i = int(np.argmin(d))
        return pts[i] if d[i] <= max_distance else None

    def details(self, sequence_id: int) -> dict:
        """Judge assessment and every rater's latest labels and score for one motion."""
        study = self.store.study(self.result.study)
        judge = next((a for a in self.store.assessments(study.id, self.judge) if a["sequence_id"] == sequence_id), None)
        raters = {r["rater"]: r for r in self.store.rating_rows(study.id) if r["sequence_id"] == sequence_id}
        return {"judge": judge, "raters": raters}


@dataclass(frozen=True)
class _ShowSequences:
    """Show the given (name, Motion) pairs side by side, replacing what is shown."""

    motions: tuple

    def apply(self, app) -> None:
        for item in list(app.state.items):
            app.remove_item(item.uid)
        app.set_layout("side-by-side")
        for vp, (name, motion) in enumerate(self.motions):
            app.add_motion(motion, name, viewport=vp)
        app.state.playback.time = 0.0
        app.state.playback.playing = True


class _Panel:
    def __init__(self, view: AlignmentView):
        self.view = view

    def draw(self, state) -> list:
        if implot.get_current_context() is None:
            implot.create_context()
        v = self.view
        v.maybe_refresh()
        actions: list = []
        if v.result is None:
            imgui.text_wrapped(v.error or "no alignment yet")
            return actions
        r = v.result
        c = r.overall
        headline = (f"r = {c.pearson_r:.3f} (n = {c.n}, p = {c.p:.2g})" if c.ok else f"{c.status}: {c.reason}")
        imgui.text(f"{r.study} · judge {r.judge}: {headline}")
        mark("alignment.headline", headline)
        alpha = r.reliability
        imgui.text(f"Krippendorff's alpha (score, {alpha.level}): "
                   + (f"{alpha.alpha:.3f}" if alpha.alpha is not None else alpha.reason))
        if imgui.small_button("refresh"):
            v.refresh()
        self._scatter()
        self._table()
        actions += self._disagreements()
        actions += self._selected()
        return actions

    def _scatter(self) -> None:
        v, r = self.view, self.view.result
        size = imgui.ImVec2(-1, 220)
        if not implot.begin_plot("judge vs humans##alignment", size):
            return
        implot.setup_axes("judge score G", "mean human score H")
        implot.setup_legend(implot.Location_.south_east)
        implot.setup_axes_limits(-0.5, 10.5, 0.5, 10.5, imgui.Cond_.always)
        paired = r.paired()
        for cat, colour in CATEGORY_COLOURS.items():
            pts = [p for p in paired if p.category == cat]
            if pts:
                spec = implot.Spec()
                spec.marker = implot.Marker_.circle
                spec.marker_fill_color = imgui.ImVec4(*colour)
                spec.marker_line_color = imgui.ImVec4(*colour)
                implot.plot_scatter(cat, np.array([p.judge for p in pts], np.float64),
                                    np.array([p.human_mean for p in pts], np.float64), spec)
        if r.overall.ok:
            g = np.array([p.judge for p in paired])
            h = np.array([p.human_mean for p in paired])
            slope, intercept = np.polyfit(g, h, 1)
            xs = np.array([0.0, 10.0])
            implot.plot_line(f"fit: {fit_label(intercept, slope)}", xs, intercept + slope * xs)
        sel = v.point(v.selected) if v.selected is not None else None
        if sel is not None and sel.judge is not None and sel.humans:
            spec = implot.Spec()
            spec.marker = implot.Marker_.square
            spec.marker_size = 8
            implot.plot_scatter("selected", np.array([sel.judge]), np.array([sel.human_mean]), spec)
        if implot.is_plot_hovered() and imgui.is_mouse_clicked(imgui.MouseButton_.left):
            pos = implot.get_plot_mouse_pos()
            hit = v.nearest(pos.x, pos.y)
            if hit is not None:
                v.selected = hit.sequence_id
        implot.end_plot()
        mark("alignment.scatter")

    def _table(self) -> None:
        r = self.view.result
        rows = [("all", r.overall)] + list(r.per_category.items()) + list(r.per_evaluator.items())
        flags = imgui.TableFlags_.borders | imgui.TableFlags_.row_bg
        if imgui.begin_table("##alignment_table", 5, flags):
            for head in ("set / rater", "n", "r", "95% CI", "status"):
                imgui.table_setup_column(head)
            imgui.table_headers_row()
            for name, c in rows:
                imgui.table_next_row()
                cells = (name, str(c.n), f"{c.pearson_r:.2f}" if c.ok else "-",
                         f"[{c.ci_low:.2f}, {c.ci_high:.2f}]" if c.ci_low is not None else "-",
                         "ok" if c.ok else c.status)
                for i, text in enumerate(cells):
                    imgui.table_set_column_index(i)
                    imgui.text(text)
            imgui.end_table()

    def _disagreements(self) -> list:
        v = self.view
        imgui.text("Largest disagreements (|judge - humans|):")
        imgui.begin_child("##disagreements", imgui.ImVec2(-1, 110), imgui.ChildFlags_.borders)
        for i, p in enumerate(v.result.disagreements()):
            label = f"{p.judge - p.human_mean:+.1f}  {p.item} / {p.method}##dis{p.sequence_id}"
            if imgui.selectable(label, v.selected == p.sequence_id)[0]:
                v.selected = p.sequence_id
            mark(f"alignment.row.{i}", f"{p.item}/{p.method}")
        imgui.end_child()
        return []

    def _selected(self) -> list:
        v = self.view
        p = v.point(v.selected) if v.selected is not None else None
        if p is None:
            imgui.text_disabled("click a point or a row to see why the judge and the raters differ")
            return []
        actions = []
        imgui.separator()
        imgui.text_wrapped(f"{p.item} / {p.method}: \"{p.prompt}\"")
        mark("alignment.selected", f"{p.item}/{p.method}")
        if imgui.button("Show in the viewports"):
            actions.append(self._show(p))
        mark("alignment.show")
        d = v.details(p.sequence_id)
        j = d["judge"]
        if j is not None:
            labels = ", ".join(f"{k}={val}" for k, val in j["labels"].items())
            imgui.text_wrapped(f"judge {j['judge']} {j['score']:.1f}: {labels}"
                               + (f" (not judged: {', '.join(j['not_judged'])})" if j["not_judged"] else ""))
            if j["rationale"]:
                imgui.text_wrapped(j["rationale"])
        for rater, row in sorted(d["raters"].items()):
            labels = ", ".join(f"{k}={val}" for k, val in row["labels"].items())
            imgui.text_wrapped(f"{rater} {row['score']}: {labels}")
            mark(f"alignment.rater.{rater}", f"{row['score']}: {labels}")
        return actions

    def _show(self, p) -> _ShowSequences:
        v = self.view
        study = v.store.study(v.result.study)
        same_item = [s for s in v.store.sequences(study.id) if s["key"] == p.item]
        others = [s for s in same_item if s["id"] != p.sequence_id]
        mean = {q.sequence_id: (q.human_mean if q.human_mean is not None else -1) for q in v.result.points}
        pairs = [(p.method, v.store.sequence_motion(p.sequence_id))]
        if others:
            best = max(others, key=lambda s: mean.get(s["id"], -1))
            pairs.append((best["method"], v.store.sequence_motion(best["id"])))
        return _ShowSequences(tuple(pairs))


def alignment_panel(view: AlignmentView) -> Panel:
    return Panel("Alignment", _Panel(view).draw, dock="right")
