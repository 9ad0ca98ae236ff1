"""Per-frame strips drawn along the timeline: one column per frame (frame f at
``x0 + width * f / (T - 1)``), with the playhead, at the bottom of the 3D views.

``timeline_strip(app, name, height)`` opens an undecorated window just above the Timeline
panel, spanning the 3D views (not the whole scrub bar: a panel docked on the right would
cover its end); inside it ``value_strip`` draws bars (errors, coloured green ->
yellow -> red) and ``cell_strip`` draws coloured cells (token ids), both clickable.
No state here: the callers keep theirs.
"""

from __future__ import annotations

from contextlib import contextmanager

import numpy as np
from imgui_bundle import imgui

from motionscope.engine.token_session import fsq_digits
from motionscope.viewer.ui.probe import mark

STRIP_FLAGS = (
    imgui.WindowFlags_.no_title_bar
    | imgui.WindowFlags_.no_resize
    | imgui.WindowFlags_.no_move
    | imgui.WindowFlags_.no_docking
    | imgui.WindowFlags_.no_saved_settings
    | imgui.WindowFlags_.no_scrollbar
    | imgui.WindowFlags_.no_focus_on_appearing
    | imgui.WindowFlags_.no_bring_to_front_on_focus
    | imgui.WindowFlags_.no_nav
)


def u32(r: float, g: float, b: float, a: float = 1.0) -> int:
    """RGBA 0..1 -> ImU32 (0xAABBGGRR)."""
    c = [int(round(min(max(v, 0.0), 1.0) * 255)) for v in (r, g, b, a)]
    return c[0] | (c[1] << 8) | (c[2] << 16) | (c[3] << 24)


def error_ramp(values: np.ndarray, full: float) -> np.ndarray:
    """(N,) errors -> (N, 3) RGB: green at 0, yellow at full / 2, red at ``full`` and above
    (the same reading as the 3D error vectors, ``LinesNode.ramp_length``)."""
    t = np.clip(np.nan_to_num(np.asarray(values, np.float64) / max(full, 1e-9)), 0.0, 1.0)
    r = np.clip(2.0 * t, 0.0, 1.0) * 0.92 + 0.05
    g = np.clip(2.0 * (1.0 - t), 0.0, 1.0) * 0.78 + 0.1
    b = np.full_like(t, 0.18)
    return np.stack([r, g, b], axis=-1)


def frame_colours(ids: np.ndarray, levels: tuple[int, ...] | None = None, digit: int | None = None) -> np.ndarray:
    """(T,) token ids -> (T, 3) RGB. With ``digit`` None: a hue per id (golden-ratio hashing,
    so neighbouring ids differ); else the value of that FSQ digit on a dark-to-bright ramp."""
    ids = np.asarray(ids, np.int64)
    if digit is None:
        hue = (ids * 0.6180339887) % 1.0
        return _hsv(hue, 0.55 + 0.25 * ((ids // 7) % 2), 0.78 + 0.17 * ((ids // 3) % 2))
    value = fsq_digits(ids, levels)[:, digit] / max(levels[digit] - 1, 1)
    return np.stack([0.15 + 0.25 * value, 0.22 + 0.6 * value, 0.35 + 0.6 * value], axis=-1)


def _hsv(h, s, v) -> np.ndarray:
    h, s, v = np.broadcast_arrays(np.asarray(h, float), np.asarray(s, float), np.asarray(v, float))
    i = np.floor(h * 6.0).astype(int) % 6
    f = h * 6.0 - np.floor(h * 6.0)
    p, q, t = v * (1 - s), v * (1 - f * s), v * (1 - (1 - f) * s)
    table = [(v, t, p), (q, v, p), (p, v, t), (p, q, v), (t, p, v), (v, p, q)]
    rgb = np.zeros(h.shape + (3,))
    for k, (r, g, b) in enumerate(table):
        sel = i == k
        rgb[sel] = np.stack([r[sel], g[sel], b[sel]], axis=-1)
    return rgb


@contextmanager
def timeline_strip(app, name: str, height: float, rows_above: int = 0):
    """An undecorated window above the Timeline panel, aligned with its scrub bar; yields
    (x0, width) of the frame axis, or None when the timeline is not drawn (first frame,
    closed panel) — draw nothing then. ``rows_above`` stacks several strips."""
    timeline = imgui.internal.find_window_by_name("Timeline")
    rects = app.viewports.rects if app is not None else []
    if not rects or timeline is None or not timeline.active or rects[0].w < 20:
        yield None
        return
    pad, margin = 4.0, 6.0
    left, right = rects[0].x + margin, rects[-1].x + rects[-1].w - margin
    top = min(timeline.pos.y, rects[0].y + rects[0].h) - (rows_above + 1) * (height + 2 * pad + 2.0) - 2.0
    imgui.set_next_window_pos(imgui.ImVec2(left, top))
    imgui.set_next_window_size(imgui.ImVec2(right - left, height + 2 * pad))
    imgui.set_next_window_bg_alpha(0.82)
    imgui.push_style_var(imgui.StyleVar_.window_padding, imgui.ImVec2(pad, pad))
    imgui.push_style_var(imgui.StyleVar_.window_rounding, 3.0)
    imgui.begin(f"##strip.{name}", None, STRIP_FLAGS)
    try:
        yield left + pad, right - left - 2 * pad
    finally:
        imgui.end()
        imgui.pop_style_var(2)


def _x_of(frame, x0: float, width: float, num_frames: int):
    return x0 + width * np.asarray(frame, np.float64) / max(num_frames - 1, 1)


def frame_at_mouse(x0: float, width: float, num_frames: int) -> int:
    fx = (imgui.get_mouse_pos().x - x0) / max(width, 1.0)
    return int(round(min(max(fx, 0.0), 1.0) * max(num_frames - 1, 0)))


def value_strip(
    name: str,
    values: np.ndarray,
    frame: int,
    x0: float,
    width: float,
    height: float,
    full: float,
    unit_scale: float = 1e3,
    unit: str = "mm",
    label: str = "",
    highlight: tuple[int, int] | None = None,
) -> int | None:
    """Bars of ``values`` (T,) (NaN = none) over the frame axis, height relative to the largest,
    coloured by ``error_ramp(values, full)``; the playhead as a line; the worst frame marked.
    Returns the frame clicked, else None. Marked as ``name`` for scripted clicks."""
    values = np.asarray(values, np.float64)
    n = len(values)
    imgui.set_cursor_screen_pos(imgui.ImVec2(x0, imgui.get_cursor_screen_pos().y))
    y0 = imgui.get_cursor_screen_pos().y
    imgui.invisible_button(f"##{name}", imgui.ImVec2(width, height))
    mark(name)
    clicked = frame_at_mouse(x0, width, n) if imgui.is_item_clicked() and n else None
    hovered = imgui.is_item_hovered()
    dl = imgui.get_window_draw_list()
    dl.add_rect_filled((x0, y0), (x0 + width, y0 + height), u32(0.1, 0.105, 0.12, 1.0), 2.0)
    if highlight is not None:
        lo, hi = highlight
        dl.add_rect_filled(
            (_x_of(lo, x0, width, n) - 1, y0),
            (_x_of(max(hi - 1, lo), x0, width, n) + 1, y0 + height),
            u32(0.95, 0.8, 0.3, 0.22),
        )
    finite = np.isfinite(values)
    top = float(np.nanmax(values)) if finite.any() else 0.0
    # Heights are relative to the largest value, but never to less than a tenth of ``full``:
    # rounding noise (0.00 mm) draws as flat, not as a wall of full-height bars.
    scale = max(top, full / 10.0)
    if top > 0:
        colours = error_ramp(values, full)
        xs = _x_of(np.arange(n), x0, width, n)
        half = max(width / max(n, 1) / 2.0, 0.5)
        for f in np.flatnonzero(finite):
            h = (height - 3.0) * values[f] / scale
            dl.add_rect_filled((xs[f] - half, y0 + height - h), (xs[f] + half, y0 + height), u32(*colours[f], 0.95))
        worst = int(np.nanargmax(values))
        wx = xs[worst]
        dl.add_triangle_filled((wx - 4, y0), (wx + 4, y0), (wx, y0 + 6), u32(1.0, 0.35, 0.3))
    px = float(_x_of(frame, x0, width, n))
    dl.add_line((px, y0), (px, y0 + height), u32(0.95, 0.95, 0.97, 0.9), 1.5)
    text = (
        f"{label}  max {top * unit_scale:.{1 if top * unit_scale >= 0.1 or top == 0 else 3}f} {unit}" if label else ""
    )
    if text:
        dl.add_text((x0 + 4, y0 + 1), u32(0.85, 0.87, 0.9, 0.85), text)
    if hovered and n:
        f = frame_at_mouse(x0, width, n)
        v = values[f]
        imgui.set_tooltip(
            f"frame {f}: "
            + (f"{v * unit_scale:.1f} {unit}" if np.isfinite(v) else "no data")
            + "\nclick to go to this frame"
        )
    return clicked


def cell_strip(
    name: str,
    colours: np.ndarray,
    frame: int,
    x0: float,
    width: float,
    height: float,
    selection: tuple[int, int] | None = None,
    highlight: tuple[int, int] | None = None,
    tooltip=None,
) -> tuple[str, int] | None:
    """One coloured cell per frame (``colours`` (T, 3)); the selection outlined, edited frames
    underlined. Returns ("press", f) when the mouse goes down on frame f, ("drag", f) while
    it is held and moved, ("release", f) when released, else None."""
    n = len(colours)
    imgui.set_cursor_screen_pos(imgui.ImVec2(x0, imgui.get_cursor_screen_pos().y))
    y0 = imgui.get_cursor_screen_pos().y
    imgui.invisible_button(f"##{name}", imgui.ImVec2(width, height))
    mark(name)
    event = None
    if n:
        f = frame_at_mouse(x0, width, n)
        if imgui.is_item_activated():
            event = ("press", f)
        elif imgui.is_item_active() and imgui.is_mouse_dragging(0, 1.0):
            event = ("drag", f)
        elif imgui.is_item_deactivated():
            event = ("release", f)
        if imgui.is_item_hovered() and tooltip is not None:
            imgui.set_tooltip(tooltip(f))
    dl = imgui.get_window_draw_list()
    edges = x0 + width * (np.arange(n + 1) - 0.5) / max(n - 1, 1)
    edges = np.clip(edges, x0, x0 + width)
    for f in range(n):
        dl.add_rect_filled((edges[f], y0), (max(edges[f + 1], edges[f] + 1.0), y0 + height), u32(*colours[f]))
    if highlight is not None:
        lo, hi = highlight
        dl.add_rect_filled((edges[lo], y0 + height - 3), (edges[min(hi, n)], y0 + height), u32(1.0, 0.78, 0.2))
    if selection is not None:
        lo, hi = selection
        dl.add_rect((edges[lo], y0), (edges[min(hi, n)], y0 + height), u32(1, 1, 1), 0.0, 2.0)
    px = float(_x_of(frame, x0, width, n))
    dl.add_line((px, y0 - 1), (px, y0 + height + 1), u32(0.05, 0.05, 0.06), 3.0)
    dl.add_line((px, y0 - 1), (px, y0 + height + 1), u32(1, 1, 1), 1.0)
    return event
