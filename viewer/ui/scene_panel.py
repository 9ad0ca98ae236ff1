"""The scene panel: what is loaded, and how each motion is shown (visibility, colour, viewport,
mesh or skeleton), with the facts a researcher checks first (frames, fps, duration, source)."""

from __future__ import annotations

import os

from imgui_bundle import imgui

from motionscope.viewer.ui import actions as A
from motionscope.viewer.ui import theme
from motionscope.viewer.ui.panel import Panel
from motionscope.viewer.ui.probe import mark
from motionscope.viewer.ui.state import AppState, SceneItem

_VIEWPORT_NAMES = ("Left", "Right")


def draw(state: AppState) -> list[A.Action]:
    out: list[A.Action] = []
    for path in state.loading:
        imgui.text_disabled(f"Loading {os.path.basename(path)}...")
    if not state.items and not state.loading:
        imgui.spacing()
        imgui.text_disabled("No motion loaded.")
        imgui.text_disabled("File > Open (Ctrl+O), or drop")
        imgui.text_disabled("files on the window.")
        return out
    for item in state.items:
        imgui.push_id(item.uid)
        out.extend(_item(state, item))
        imgui.pop_id()
        imgui.spacing()
    return out


def _item(state: AppState, item: SceneItem) -> list[A.Action]:
    out: list[A.Action] = []
    changed, visible = imgui.checkbox("##visible", item.visible)
    mark(f"scene.{item.uid}.visible")
    if changed:
        out.append(A.EditItem(item.uid, {"visible": visible}))
    if imgui.is_item_hovered(imgui.HoveredFlags_.for_tooltip):
        imgui.set_tooltip("Show / hide")
    imgui.same_line()
    flags = imgui.ColorEditFlags_.no_inputs | imgui.ColorEditFlags_.no_label
    changed, colour = imgui.color_edit3("##colour", list(item.colour), flags)
    mark(f"scene.{item.uid}.colour")
    if changed:
        out.append(A.EditItem(item.uid, {"colour": tuple(float(c) for c in colour)}))
    imgui.same_line()
    opened = imgui.tree_node_ex(
        f"{item.name}##node", imgui.TreeNodeFlags_.default_open | imgui.TreeNodeFlags_.span_avail_width
    )
    mark(f"scene.{item.uid}.name", item.name)
    if not opened:
        return out

    motion = item.motion
    kind = "SMPL-X parameters" if motion.has_params else f"{motion.joints.shape[1]} joints"
    imgui.text_disabled(f"{item.num_frames} frames, {item.fps:g} fps, {motion.duration:.2f} s, {kind}")
    if item.fps != state.playback.fps:  # the timeline counts another motion's frames
        imgui.text_disabled(f"showing its frame {item.frame_at(state.playback.time)}")
    if item.path:
        imgui.text_disabled(item.path if len(item.path) < 48 else "..." + item.path[-45:])
        if imgui.is_item_hovered(imgui.HoveredFlags_.for_tooltip):
            imgui.set_tooltip(item.path)
    prompt = motion.meta.get("prompt")
    if prompt:
        imgui.push_text_wrap_pos(0.0)
        imgui.text(f"\u201c{prompt}\u201d")
        imgui.pop_text_wrap_pos()

    if motion.has_params:
        changed, show_mesh = imgui.checkbox("Mesh", item.show_mesh)
        if changed:
            out.append(A.EditItem(item.uid, {"show_mesh": show_mesh}))
        imgui.same_line()
    changed, show_skeleton = imgui.checkbox("Skeleton", item.show_skeleton or not motion.has_params)
    if changed and motion.has_params:
        out.append(A.EditItem(item.uid, {"show_skeleton": show_skeleton}))
    imgui.same_line()
    changed, show_labels = imgui.checkbox("Names", item.show_labels)
    mark(f"scene.{item.uid}.labels")
    if changed:
        out.append(A.EditItem(item.uid, {"show_labels": show_labels}))
    if imgui.is_item_hovered(imgui.HoveredFlags_.for_tooltip):
        imgui.set_tooltip("Label the main joints with their names")

    if state.num_viewports > 1:
        imgui.same_line()
        imgui.set_next_item_width(80)
        if imgui.begin_combo("##viewport", _VIEWPORT_NAMES[item.viewport]):
            for index, name in enumerate(_VIEWPORT_NAMES):
                if imgui.selectable(name, index == item.viewport)[0]:
                    out.append(A.EditItem(item.uid, {"viewport": index}))
            imgui.end_combo()
        mark(f"scene.{item.uid}.viewport")
    imgui.same_line()
    if imgui.small_button(f"{theme.ICON_TRASH}##remove"):
        out.append(A.RemoveItem(item.uid))
    mark(f"scene.{item.uid}.remove")
    if imgui.is_item_hovered(imgui.HoveredFlags_.for_tooltip):
        imgui.set_tooltip("Remove from the scene")
    imgui.tree_pop()
    return out


PANEL = Panel(title="Scene", draw=draw, dock="right")
