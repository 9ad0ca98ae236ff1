"""The labels drawn on the 3D views, behind the UI: which motions each view shows (with their
colours), its camera preset, the active view's outline when cameras move independently, and
the hint in an empty app."""

from __future__ import annotations

from imgui_bundle import imgui

from motionscope.viewer.ui.state import AppState
from motionscope.viewer.ui.viewports import Viewports


def draw_viewport_labels(viewports: Viewports, state: AppState) -> None:
    """Labels on the viewports: what each shows and its camera; a hint when empty. Text sits
    on translucent dark pills so it reads over the sky and over the light floor alike."""
    draw_list = imgui.get_background_draw_list()
    text_col = imgui.get_color_u32(imgui.ImVec4(0.88, 0.9, 0.93, 0.95))
    dim_col = imgui.get_color_u32(imgui.ImVec4(0.68, 0.7, 0.74, 0.95))
    pill = imgui.get_color_u32(imgui.ImVec4(0.08, 0.09, 0.1, 0.62))
    line_h = imgui.get_text_line_height_with_spacing()
    for index, rect in enumerate(viewports.rects):
        items = [it for it in state.items_in(index) if it.visible]
        if items:
            width = max(imgui.calc_text_size(it.name).x for it in items)
            draw_list.add_rect_filled(
                (rect.x + 4, rect.y + 4), (rect.x + 32 + width, rect.y + 10 + line_h * len(items)), pill, 5.0
            )
        y = rect.y + 7
        for item in items:
            r, g, b = item.colour
            draw_list.add_rect_filled(
                (rect.x + 10, y + 4), (rect.x + 20, y + 14), imgui.get_color_u32(imgui.ImVec4(r, g, b, 1.0)), 2.0
            )
            draw_list.add_text((rect.x + 26, y), text_col, item.name)
            y += line_h
        if len(viewports.rects) > 1 and not state.link_cameras and index == state.active_viewport:
            # Which view the camera keys act on, when the views move independently.
            accent = imgui.get_color_u32(imgui.Col_.slider_grab)
            draw_list.add_rect(
                (rect.x + 1, rect.y + 1),
                (rect.x + rect.w - 1, rect.y + rect.h - 1),
                accent,
                rounding=0.0,
                thickness=2.0,
            )
        camera = viewports.preset_names[index].replace("_", "-")
        size = imgui.calc_text_size(camera)
        cx = rect.x + rect.w - size.x - 10
        draw_list.add_rect_filled((cx - 6, rect.y + 4), (cx + size.x + 6, rect.y + 10 + line_h), pill, 5.0)
        draw_list.add_text((cx, rect.y + 7), dim_col, camera)
        if not state.items and index == 0:
            hint = "Open a motion: File > Open (Ctrl+O), or drop files here"
            size = imgui.calc_text_size(hint)
            x, y = rect.x + (rect.w - size.x) / 2, rect.y + rect.h * 0.3
            draw_list.add_rect_filled((x - 14, y - 9), (x + size.x + 14, y + size.y + 9), pill, 8.0)
            draw_list.add_text((x, y), text_col, hint)
