"""The fit debugger's plots (implot): each fit's loss curves with a cursor at the shown
iteration, and the per-joint error of the shown frame. Drawing only, from the screen's views
of its fits (``fit_debugger._FitView``: a ``FitRun`` and the record shown)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Sequence

import numpy as np
from imgui_bundle import imgui, implot

from motionscope.viewer.ui.probe import mark

if TYPE_CHECKING:
    from motionscope.viewer.ui.screens.fit_debugger import _FitView

#: Bar colours of the first and second fit in the per-joint chart.
BAR_COLOURS = ((0.98, 0.55, 0.18), (0.45, 0.65, 0.98))


def _vec4(rgb, a: float = 1.0) -> imgui.ImVec4:
    return imgui.ImVec4(rgb[0], rgb[1], rgb[2], a)


def loss_plots(views: Sequence[_FitView]) -> None:
    """One plot per fit (small multiples): its own iteration axis, from 0 to its last (or,
    running, its planned last) iteration, so a 5-iteration fit spans its plot as a
    300-iteration one does; a log y range that holds every curve; and each recipe's own
    loss units (the default recipe's sums of squares, the paper's means) on its own axis."""
    shown = [(i, v) for i, v in enumerate(views) if v.run.num_records and v.run.loss_names]
    for n, (i, v) in enumerate(shown):
        run = v.run
        imgui.spacing()
        y = np.asarray(run.losses, np.float64)
        positive = y[np.isfinite(y) & (y > 0)]
        lo, hi = (float(positive.min()), float(positive.max())) if positive.size else (1e-6, 1.0)
        x = run.iterations.astype(np.float64)
        x_end = float(max(run.max_iterations if run.running else 0, x[-1], 1))
        kind = "sums of squares" if any(name.endswith("_sse") for name in run.loss_names) else "means of squares"
        title = f"{run.recipe}: loss, {kind} (log)##fit{i}"
        if implot.begin_plot(title, imgui.ImVec2(-1, 150 + 16 * len(run.loss_names)), implot.Flags_.no_mouse_text):
            implot.setup_axes("iteration", "")
            implot.setup_axis_limits(implot.ImAxis_.x1, 0.0, x_end, implot.Cond_.always)
            implot.setup_axis_scale(implot.ImAxis_.y1, implot.Scale_.log10)
            implot.setup_axis_limits(implot.ImAxis_.y1, lo / 2.0, hi * 2.0, implot.Cond_.always)
            implot.setup_legend(
                implot.Location_.south,
                implot.LegendFlags_.outside | implot.LegendFlags_.no_highlight_item | implot.LegendFlags_.horizontal,
            )
            for k, name in enumerate(run.loss_names):
                implot.plot_line(name, x, np.ascontiguousarray(np.maximum(y[:, k], lo / 2.0)))
            cursor = np.array([float(run.iterations[min(v.record, run.num_records - 1)])])
            implot.plot_inf_lines(
                f"##cursor{i}", cursor, implot.Spec(line_color=imgui.ImVec4(1, 1, 1, 0.8), line_weight=1.5)
            )
            implot.end_plot()
        mark(f"fit.loss_plot.{i}", f"{lo / 2.0!r} {hi * 2.0!r} 0 {x_end!r}")  # the axes limits
        if n == 0:
            mark("fit.loss_plot")


def joint_error_bars(views: Sequence[_FitView], frame: int) -> None:
    run = views[0].run
    if not run.num_records:
        return
    names = run.joint_names()
    height = 12.0 * len(names) + 44
    if implot.begin_plot(
        "Joint error at this frame (mm)##fit",
        imgui.ImVec2(-1, height),
        implot.Flags_.no_legend | implot.Flags_.no_mouse_text,
    ):
        implot.setup_axes("", "", implot.AxisFlags_.auto_fit, implot.AxisFlags_.auto_fit | implot.AxisFlags_.invert)
        implot.setup_axis_ticks(implot.ImAxis_.y1, np.arange(len(names), dtype=np.float64), names, False)
        for i, v in enumerate(views):
            r = v.run
            if not r.num_records:
                continue
            e = np.nan_to_num(r.error[min(v.record, r.num_records - 1), min(frame, r.num_frames - 1)]) * 1e3
            width = 0.8 / len(views)
            shift = (i - (len(views) - 1) / 2) * width
            implot.plot_bars(
                r.recipe,
                np.ascontiguousarray(e, np.float64),
                width,
                shift,
                implot.Spec(
                    flags=implot.BarsFlags_.horizontal,
                    fill_color=_vec4(BAR_COLOURS[i]),
                    line_color=_vec4(BAR_COLOURS[i]),
                ),
            )
        implot.end_plot()
    mark("fit.joint_bars")
