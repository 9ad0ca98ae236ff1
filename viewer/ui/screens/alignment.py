"""The alignment screen: judge vs mean human score for a store, live while a study runs, and
the place where disagreements get understood.

    view = AlignmentView(store, judge="heuristic")         # engine.rating.alignment_view
    app = App(platform, panels=[panel(view)], layout="side-by-side")

It shows the scatter (implot; colours: single / multi-action) with the fit line and r, a
table of the overall, per-category and per-rater correlations and Krippendorff's alpha, and
the motions sorted by |judge - humans|. Clicking a point (or a row) selects that motion: its
judge assessment (labels, score, rationale) and every rater's rubric labels and score are
listed, and "Show" opens the item in the viewports -- the selected motion in A and the item's
best-rated other motion in B, named by method (this is the researcher's view, not blind).
The numbers are recomputed from the store every ``refresh_s`` seconds.
"""

from __future__ import annotations

import numpy as np
from imgui_bundle import imgui, implot

from motionscope.engine.rating.alignment_view import AlignmentView
from motionscope.engine.rating.report import fit_label
from motionscope.viewer.ui.panel import Panel
from motionscope.viewer.ui.probe import mark
from motionscope.viewer.ui.screens.common import ShowSideBySide
from motionscope.viewer.ui.screens.registry import ScreenEntry

CATEGORY_COLOURS = {"single": (0.12, 0.47, 0.71, 1.0), "multi": (0.84, 0.15, 0.16, 1.0)}


class _Screen:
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
        headline = f"r = {c.pearson_r:.3f} (n = {c.n}, p = {c.p:.2g})" if c.ok else f"{c.status}: {c.reason}"
        imgui.text(f"{r.study} · judge {r.judge}: {headline}")
        mark("alignment.headline", headline)
        alpha = r.reliability
        imgui.text(
            f"Krippendorff's alpha (score, {alpha.level}): "
            + (f"{alpha.alpha:.3f}" if alpha.alpha is not None else alpha.reason)
        )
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
                implot.plot_scatter(
                    cat,
                    np.array([p.judge for p in pts], np.float64),
                    np.array([p.human_mean for p in pts], np.float64),
                    spec,
                )
        line = v.fit_line()
        if line is not None:
            intercept, slope = line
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
                cells = (
                    name,
                    str(c.n),
                    f"{c.pearson_r:.2f}" if c.ok else "-",
                    f"[{c.ci_low:.2f}, {c.ci_high:.2f}]" if c.ci_low is not None else "-",
                    "ok" if c.ok else c.status,
                )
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
        imgui.text_wrapped(f'{p.item} / {p.method}: "{p.prompt}"')
        mark("alignment.selected", f"{p.item}/{p.method}")
        if imgui.button("Show in the viewports"):
            actions.append(ShowSideBySide(v.item_motions(p.sequence_id)))
        mark("alignment.show")
        d = v.details(p.sequence_id)
        j = d["judge"]
        if j is not None:
            labels = ", ".join(f"{k}={val}" for k, val in j["labels"].items())
            imgui.text_wrapped(
                f"judge {j['judge']} {j['score']:.1f}: {labels}"
                + (f" (not judged: {', '.join(j['not_judged'])})" if j["not_judged"] else "")
            )
            if j["rationale"]:
                imgui.text_wrapped(j["rationale"])
        for rater, row in sorted(d["raters"].items()):
            labels = ", ".join(f"{k}={val}" for k, val in row["labels"].items())
            imgui.text_wrapped(f"{rater} {row['score']}: {labels}")
            mark(f"alignment.rater.{rater}", f"{row['score']}: {labels}")
        return actions


def panel(view: AlignmentView) -> Panel:
    """The alignment screen as a panel docked on the right of the app."""
    return Panel(SCREEN.title, _Screen(view).draw, dock="right")


SCREEN = ScreenEntry(
    "alignment",
    "Alignment",
    "judge vs human scores of a study, live (motionscope align --view)",
    panel,
    layout="side-by-side",
)
