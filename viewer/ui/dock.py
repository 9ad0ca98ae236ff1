"""The app's dock space: the 3D views in its central area, the panels docked around it.

The first frame builds the default layout (Scene and the other "right" panels on the right,
the timeline along the bottom, "left" panels on the left) unless imgui.ini restored one;
View > Reset layout builds it again. ``slot(dock)`` is the node a panel the saved layout has
never seen docks into.
"""

from __future__ import annotations

from imgui_bundle import imgui

from motionscope.viewer.ui import scene_panel, timeline
from motionscope.viewer.ui.panel import Panel
from motionscope.viewer.ui.viewports import Rect

DOCKSPACE_ID = 0x6D730001  # fixed, so the saved layout (imgui.ini) finds its dock space


class DockLayout:
    """The dock space of one app (its imgui context current while it is used)."""

    def __init__(self) -> None:
        self._built = False
        self._slots: dict[str, int] = {}

    def reset(self) -> None:
        """Build the default layout again at the start of the next frame."""
        self._built = False

    def begin(self, panels: list[Panel], frame_count: int) -> Rect:
        """Submit the dock space for this frame (building the default layout when due) and
        return its central area, where the 3D views go."""
        # The central node is where the 3D views are: panels dock around it, never over it.
        flags = imgui.DockNodeFlags_.passthru_central_node | imgui.DockNodeFlags_.no_docking_over_central_node
        if not self._built:
            existing = imgui.internal.dock_builder_get_node(DOCKSPACE_ID)
            if frame_count > 0 or existing is None or not existing.is_split_node():
                self._build_default(panels)  # first run, or View > Reset layout
            self._built = True
        imgui.dock_space_over_viewport(DOCKSPACE_ID, imgui.get_main_viewport(), flags)
        return self.central_rect()

    def central_rect(self) -> Rect:
        node = imgui.internal.dock_builder_get_central_node(DOCKSPACE_ID)
        if node is None:
            vp = imgui.get_main_viewport()
            return Rect(vp.work_pos.x, vp.work_pos.y, vp.work_size.x, vp.work_size.y)
        return Rect(node.pos.x, node.pos.y, node.size.x, node.size.y)

    def slot(self, dock: str) -> int:
        """The dock node of slot ``dock``: from the default layout, else (a layout restored from
        imgui.ini) the node the built-in panel of that slot sits in; 0 when unknown."""
        slot = self._slots.get(dock, 0)
        if slot and imgui.internal.dock_builder_get_node(slot) is not None:
            return slot
        anchor = {"right": scene_panel.PANEL.title, "bottom": timeline.PANEL.title}.get(dock)
        window = imgui.internal.find_window_by_name(anchor) if anchor else None
        return int(window.dock_id) if window is not None and window.dock_id else 0

    def _build_default(self, panels: list[Panel]) -> None:
        """Scene (and other "right" panels) on the right, timeline along the bottom."""
        internal = imgui.internal
        vp = imgui.get_main_viewport()
        internal.dock_builder_remove_node(DOCKSPACE_ID)
        internal.dock_builder_add_node(
            DOCKSPACE_ID,
            imgui.DockNodeFlags_.passthru_central_node
            | imgui.DockNodeFlags_.no_docking_over_central_node
            | imgui.internal.DockNodeFlagsPrivate_.dock_space,
        )
        internal.dock_builder_set_node_size(DOCKSPACE_ID, vp.work_size)
        style = imgui.get_style()
        timeline_h = (
            imgui.get_frame_height_with_spacing()
            + 2 * style.item_spacing.y
            + timeline.SCRUB_HEIGHT
            + 2 * style.window_padding.y
        )
        bottom_h = timeline_h / max(vp.work_size.y, 1)
        bottom, rest = internal.dock_builder_split_node_py(DOCKSPACE_ID, imgui.Dir.down, min(bottom_h, 0.4))[1:]
        right_w = max([330] + [p.min_width for p in panels if p.dock == "right"])
        right, rest = internal.dock_builder_split_node_py(
            rest, imgui.Dir.right, min(right_w / max(vp.work_size.x, 1), 0.4)
        )[1:]
        # The timeline needs no title: hide its tab bar while it is alone (a small triangle
        # in its corner brings the tab back for re-docking).
        bottom_node = internal.dock_builder_get_node(bottom)
        if bottom_node is not None:
            bottom_node.set_local_flags(bottom_node.local_flags | imgui.DockNodeFlags_.auto_hide_tab_bar)
        left = None
        for panel in panels:
            if panel.dock == "left" and left is None:
                left, rest = internal.dock_builder_split_node_py(rest, imgui.Dir.left, 0.25)[1:]
            slot = {"right": right, "bottom": bottom, "left": left}[panel.dock]
            internal.dock_builder_dock_window(panel.title, slot)
        internal.dock_builder_finish(DOCKSPACE_ID)
        self._slots = {"right": right, "bottom": bottom, **({"left": left} if left else {})}
