"""The timeline panel: transport buttons, loop, speed (0.1-4x), frame entry, and a scrub bar.

The scrub bar is drawn by hand (track, frame ticks, labelled segments of the reference motion,
playhead) over one invisible button: press anywhere on it to jump, drag to scrub.
"""

from __future__ import annotations

import math

from imgui_bundle import imgui

from motionscope.viewer.ui import actions as A
from motionscope.viewer.ui import theme
from motionscope.viewer.ui.panel import Panel
from motionscope.viewer.ui.probe import mark
from motionscope.viewer.ui.shortcuts import label
from motionscope.viewer.ui.state import SPEED_RANGE, AppState

SCRUB_HEIGHT = 34.0
#: Segment bands (ImU32 is 0xAABBGGRR): blue, green, purple, orange, teal, translucent.
_SEGMENT_COLOURS = (0x66D68542, 0x666AC75F, 0x66E678A0, 0x665A90E6, 0x66BEBE46)


def _icon_button(icon: str, tooltip: str, name: str, width: float = 0.0, active: bool = False) -> bool:
    if active:
        imgui.push_style_color(imgui.Col_.button, imgui.get_style().color_(imgui.Col_.header_active))
    clicked = imgui.button(f"{icon}##{name}", imgui.ImVec2(width, 0))
    if active:
        imgui.pop_style_color()
    mark(f"timeline.{name}")
    if imgui.is_item_hovered(imgui.HoveredFlags_.for_tooltip):
        imgui.set_tooltip(tooltip)
    return clicked


def draw(state: AppState) -> list[A.Action]:
    out: list[A.Action] = []
    pb = state.playback
    last = pb.num_frames - 1
    button_w = imgui.get_frame_height() * 1.25

    if _icon_button(theme.ICON_FIRST, f"First frame ({label('first')})", "first", button_w):
        out.append(A.SeekFrame(0))
    imgui.same_line(0, 2)
    if _icon_button(theme.ICON_STEP_BACK, f"Step back ({label('step_back')})", "step_back", button_w):
        out.append(A.StepFrames(-1))
    imgui.same_line(0, 2)
    icon = theme.ICON_PAUSE if pb.playing else theme.ICON_PLAY
    if _icon_button(
        icon, f"{'Pause' if pb.playing else 'Play'} ({label('play')})", "play", button_w * 1.6, active=pb.playing
    ):
        out.append(A.SetPlaying(None))
    imgui.same_line(0, 2)
    if _icon_button(theme.ICON_STEP_FORWARD, f"Step forward ({label('step_forward')})", "step_forward", button_w):
        out.append(A.StepFrames(1))
    imgui.same_line(0, 2)
    if _icon_button(theme.ICON_LAST, f"Last frame ({label('last')})", "last", button_w):
        out.append(A.SeekFrame(-1))
    imgui.same_line(0, 12)
    if _icon_button(theme.ICON_REPEAT, f"Loop ({label('loop')})", "loop", button_w, active=pb.loop):
        out.append(A.SetLoop(not pb.loop))

    imgui.same_line(0, 18)
    imgui.align_text_to_frame_padding()
    imgui.text_disabled("Speed")
    imgui.same_line()
    imgui.set_next_item_width(130)
    changed, speed = imgui.slider_float(
        "##speed", pb.speed, SPEED_RANGE[0], SPEED_RANGE[1], "%.2fx", imgui.SliderFlags_.logarithmic
    )
    mark("timeline.speed")
    if changed:
        out.append(A.SetSpeed(speed))
    if imgui.is_item_hovered(imgui.HoveredFlags_.for_tooltip):
        imgui.set_tooltip("Playback speed. Ctrl+click to type a value; right-click for 1x.")
    if imgui.is_item_clicked(imgui.MouseButton_.right):
        out.append(A.SetSpeed(1.0))

    imgui.same_line(0, 18)
    imgui.text_disabled("Frame")
    imgui.same_line()
    imgui.set_next_item_width(imgui.calc_text_size("000000").x + 2 * imgui.get_style().frame_padding.x)
    # No +/- buttons: the transport buttons step; this box is for typing a frame number.
    changed, frame = imgui.input_int("##frame", pb.frame, 0, 0, imgui.InputTextFlags_.enter_returns_true)
    mark("timeline.frame_input")
    if changed:
        out.append(A.SeekFrame(min(max(frame, 0), last)))
    imgui.same_line()
    imgui.text_disabled(f"/ {last}")
    imgui.same_line(0, 18)
    imgui.text_disabled(f"{_clock(pb.time)} / {_clock(pb.duration)}   {pb.fps:g} fps")

    seek = _scrub_bar(state)
    if seek is not None:
        out.append(A.SeekFrame(seek))
    return out


def _clock(seconds: float) -> str:
    minutes, rest = divmod(max(seconds, 0.0), 60.0)
    return f"{int(minutes)}:{rest:05.2f}"


def _tick_step(num_frames: int, width: float, min_spacing: float = 70.0) -> int:
    """A 1-2-5 step in frames so that labelled ticks are at least ``min_spacing`` px apart."""
    if num_frames <= 1 or width <= 0:
        return 1
    raw = min_spacing * num_frames / width
    magnitude = 10 ** math.floor(math.log10(max(raw, 1.0)))
    for factor in (1, 2, 5, 10):
        if factor * magnitude >= raw:
            return int(factor * magnitude)
    return int(10 * magnitude)


def _scrub_bar(state: AppState) -> int | None:
    pb = state.playback
    last = max(pb.num_frames - 1, 1)
    imgui.spacing()
    cursor = imgui.get_cursor_screen_pos()
    x0, y0 = cursor.x, cursor.y
    width = max(imgui.get_content_region_avail().x, 10.0)
    imgui.invisible_button("##scrub", imgui.ImVec2(width, SCRUB_HEIGHT))
    mark("timeline.scrub")
    seek = None
    if imgui.is_item_active() and pb.num_frames > 1:
        fx = (imgui.get_mouse_pos().x - x0) / width
        target = int(round(min(max(fx, 0.0), 1.0) * last))
        if target != pb.frame:
            seek = target
    hovered = imgui.is_item_hovered()

    draw_list = imgui.get_window_draw_list()
    col = imgui.get_color_u32
    track_top, track_bottom = y0 + 14.0, y0 + SCRUB_HEIGHT - 2.0
    draw_list.add_rect_filled((x0, track_top), (x0 + width, track_bottom), col(imgui.Col_.frame_bg), 3.0)

    # Labelled segments of the reference motion (e.g. a multi-action prompt's actions).
    reference = max(state.items, key=lambda it: it.num_frames / it.fps, default=None)
    segments = (reference.motion.meta.get("segments") or []) if reference is not None else []
    for i, seg in enumerate(segments):
        try:
            start, end, text = int(seg[0]), int(seg[1]), str(seg[2])
        except (TypeError, ValueError, IndexError):
            continue
        sx0, sx1 = x0 + width * start / last, x0 + width * min(end, last) / last
        draw_list.add_rect_filled(
            (sx0, track_top), (sx1, track_bottom), _SEGMENT_COLOURS[i % len(_SEGMENT_COLOURS)], 2.0
        )
        draw_list.add_line((sx0, track_top), (sx0, track_bottom), col(imgui.Col_.window_bg), 2.0)
        draw_list.push_clip_rect((sx0, track_top), (sx1, track_bottom), True)
        draw_list.add_text((sx0 + 4.0, track_top + 2.0), col(imgui.Col_.text), text)
        draw_list.pop_clip_rect()

    progress_x = x0 + width * pb.frame / last
    draw_list.add_rect_filled((x0, track_bottom - 3.0), (progress_x, track_bottom), col(imgui.Col_.slider_grab), 1.5)

    step = _tick_step(pb.num_frames, width)
    text_col = col(imgui.Col_.text_disabled)
    for f in range(0, pb.num_frames, step):
        tx = x0 + width * f / last
        draw_list.add_line((tx, y0 + 11.0), (tx, track_top + 4.0), text_col, 1.0)
        if tx + 30.0 < x0 + width or f == 0:
            draw_list.add_text((tx + 3.0, y0 - 2.0), text_col, str(f))

    head_col = col(imgui.Col_.slider_grab_active if (hovered or imgui.is_item_active()) else imgui.Col_.text)
    draw_list.add_line((progress_x, y0 + 8.0), (progress_x, track_bottom), head_col, 2.0)
    draw_list.add_triangle_filled(
        (progress_x - 5.0, y0 + 6.0), (progress_x + 5.0, y0 + 6.0), (progress_x, y0 + 13.0), head_col
    )
    if hovered and not imgui.is_item_active() and pb.num_frames > 1:
        fx = min(max((imgui.get_mouse_pos().x - x0) / width, 0.0), 1.0)
        imgui.set_tooltip(f"frame {int(round(fx * last))}")
    return seek


PANEL = Panel(
    title="Timeline",
    draw=draw,
    dock="bottom",
    window_flags=imgui.WindowFlags_.no_scrollbar | imgui.WindowFlags_.no_scroll_with_mouse,
)
