"""The app's chrome: main menu, status bar, open-file dialog, error popup.

Like panels, each ``draw_*`` reads state and returns actions. The only state kept here is
UI-local (the open dialog's text field and folder listing).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

from imgui_bundle import imgui

from motionscope.viewer.ui import actions as A
from motionscope.viewer.ui import theme
from motionscope.viewer.ui.panel import Panel
from motionscope.viewer.ui.probe import mark
from motionscope.viewer.ui.shortcuts import OPEN_DIALOG, label, was_pressed
from motionscope.viewer.ui.state import AppState

#: Extensions listed in the open dialog (load_motion decides by content, not by name).
MOTION_EXTENSIONS = (".bvh", ".npz", ".npy")
OPEN_POPUP = "Open motion files"
ERROR_POPUP = "Error"
QUIT_POPUP = "Quit?"
STATUS_HEIGHT = 26.0


@dataclass(frozen=True)
class SetPanelOpen:
    title: str
    open: bool

    def apply(self, app) -> None:
        for panel in app.panels:
            if panel.title == self.title:
                panel.open = self.open


@dataclass
class OpenDialog:
    """A path field plus a listing of the folder it points into (motion files and folders)."""

    path: str = ""
    visible: bool = False
    _want_open: bool = False
    _listing_of: str | None = None
    _listing: list[tuple[str, bool]] = field(default_factory=list)

    def show(self, start: str | None = None) -> None:
        if not self.path:
            self.path = str(Path(start or os.getcwd())) + os.sep
        self._want_open = True

    def folder(self) -> Path:
        p = Path(os.path.expanduser(self.path))
        return p if self.path.endswith(os.sep) or p.is_dir() else p.parent

    def listing(self) -> list[tuple[str, bool]]:
        """(name, is_folder) in the folder, folders first; re-read only when the folder changes."""
        folder = str(self.folder())
        if folder != self._listing_of:
            self._listing_of = folder
            entries = []
            try:
                with os.scandir(folder) as it:
                    for entry in it:
                        if entry.name.startswith("."):
                            continue
                        is_dir = entry.is_dir()
                        if is_dir or entry.name.lower().endswith(MOTION_EXTENSIONS):
                            entries.append((entry.name, is_dir))
            except OSError:
                pass
            self._listing = sorted(entries, key=lambda e: (not e[1], e[0].lower()))
        return self._listing

    def draw(self) -> list[A.Action]:
        out: list[A.Action] = []
        if self._want_open:
            imgui.open_popup(OPEN_POPUP)
            self._want_open = False
        viewport = imgui.get_main_viewport()
        imgui.set_next_window_size(
            imgui.ImVec2(min(640, viewport.size.x * 0.9), min(460, viewport.size.y * 0.8)), imgui.Cond_.appearing
        )
        imgui.set_next_window_pos(viewport.get_center(), imgui.Cond_.appearing, imgui.ImVec2(0.5, 0.5))
        opened, _ = imgui.begin_popup_modal(OPEN_POPUP, True)
        self.visible = opened
        if not opened:
            return out
        imgui.text_disabled("Type a path or pick a file (BVH, SMPL-X / AMASS / joint .npz, .npy).")
        imgui.set_next_item_width(-80)
        if imgui.is_window_appearing():
            imgui.set_keyboard_focus_here()
        entered, self.path = imgui.input_text("##path", self.path, imgui.InputTextFlags_.enter_returns_true)
        mark("open.path")
        imgui.same_line()
        clicked = imgui.button("Open", imgui.ImVec2(-1, 0))
        mark("open.ok")
        if (entered or clicked) and self.path.strip() and not self.path.endswith(os.sep):
            target = os.path.expanduser(self.path.strip())
            if os.path.isdir(target):
                self.path = target.rstrip(os.sep) + os.sep
            else:
                out.append(A.OpenFiles((target,)))
                imgui.close_current_popup()
        if imgui.begin_child(
            "##listing", imgui.ImVec2(0, -imgui.get_frame_height_with_spacing()), imgui.ChildFlags_.borders
        ):
            folder = self.folder()
            if imgui.selectable(f"{theme.ICON_FOLDER_OPEN}  ..", False)[0]:
                self.path = str(folder.parent).rstrip(os.sep) + os.sep
            for name, is_dir in self.listing():
                icon = theme.ICON_FOLDER_OPEN if is_dir else theme.ICON_FILE
                clicked, _ = imgui.selectable(f"{icon}  {name}", False, imgui.SelectableFlags_.allow_double_click)
                if clicked:
                    full = str(folder / name)
                    if is_dir:
                        self.path = full + os.sep
                    elif imgui.is_mouse_double_clicked(imgui.MouseButton_.left):
                        out.append(A.OpenFiles((full,)))
                        imgui.close_current_popup()
                    else:
                        self.path = full
        imgui.end_child()
        if imgui.button("Cancel") or was_pressed(imgui.Key.escape):
            imgui.close_current_popup()
        imgui.end_popup()
        return out


class Shell:
    """Menu bar, status bar and dialogs around the dock space."""

    def __init__(self) -> None:
        self.open_dialog = OpenDialog()
        self._show_shortcuts = False
        self._show_about = False

    # ------------------------------------------------------------------ menu
    def draw_menu_bar(self, state: AppState, panels: list[Panel]) -> list[A.Action]:
        out: list[A.Action] = []
        if not imgui.begin_main_menu_bar():
            return out
        if imgui.begin_menu("File"):
            if imgui.menu_item_simple(f"{theme.ICON_FOLDER_OPEN}  Open...", label("open")):
                out.append(OPEN_DIALOG)
            mark("menu.file.open")
            if imgui.begin_menu("Open Recent", bool(state.recent_files)):
                for n, path in enumerate(state.recent_files):
                    if imgui.menu_item_simple(path):
                        out.append(A.OpenFiles((path,)))
                    mark(f"menu.file.recent.{n}", path)
                imgui.separator()
                if imgui.menu_item_simple("Clear Recent"):
                    out.append(A.ClearRecent())
                imgui.end_menu()
            if imgui.menu_item_simple(f"{theme.ICON_CAMERA}  Save screenshot", label("screenshot")):
                out.append(A.SaveScreenshot())
            mark("menu.file.screenshot")
            imgui.separator()
            if imgui.menu_item_simple("Quit", label("quit")):
                out.append(A.Quit())
            mark("menu.file.quit")
            imgui.end_menu()
        mark("menu.file")
        if imgui.begin_menu("View"):
            imgui.separator_text("Layout")
            if imgui.menu_item_simple("Single view", None, state.layout == "single"):
                out.append(A.SetLayout("single"))
            mark("menu.view.single")
            if imgui.menu_item_simple("Side by side", None, state.layout == "side-by-side"):
                out.append(A.SetLayout("side-by-side"))
            mark("menu.view.side-by-side")
            if imgui.menu_item_simple("Link cameras", None, state.link_cameras, state.num_viewports > 1):
                out.append(A.SetLinkCameras(not state.link_cameras))
            imgui.separator_text("Camera")
            for name, title in (
                ("camera_front", "Front"),
                ("camera_side", "Side"),
                ("camera_top", "Top"),
                ("camera_follow", "Follow the root"),
            ):
                if imgui.menu_item_simple(title, label(name)):
                    out.append(A.CameraPreset(name.split("_", 1)[1]))
                mark(f"menu.view.{name}")
            if imgui.menu_item_simple("Frame the body", label("frame_body")):
                out.append(A.FrameBody())
            mark("menu.view.frame_body")
            imgui.separator_text("Panels")
            for panel in panels:
                if imgui.menu_item_simple(panel.title, None, panel.open):
                    out.append(SetPanelOpen(panel.title, not panel.open))
                mark(f"menu.view.panel.{panel.title}")
            if imgui.menu_item_simple("Reset layout"):
                out.append(A.ResetLayout())
            mark("menu.view.reset_layout")
            imgui.end_menu()
        mark("menu.view")
        if imgui.begin_menu("Playback"):
            pb = state.playback
            if imgui.menu_item_simple("Pause" if pb.playing else "Play", label("play")):
                out.append(A.SetPlaying(None))
            mark("menu.playback.play")
            if imgui.menu_item_simple("Step forward", label("step_forward")):
                out.append(A.StepFrames(1))
            if imgui.menu_item_simple("Step back", label("step_back")):
                out.append(A.StepFrames(-1))
            if imgui.menu_item_simple("First frame", label("first")):
                out.append(A.SeekFrame(0))
            if imgui.menu_item_simple("Last frame", label("last")):
                out.append(A.SeekFrame(-1))
            if imgui.menu_item_simple("Loop", label("loop"), pb.loop):
                out.append(A.SetLoop(not pb.loop))
            if imgui.begin_menu("Speed"):
                for speed in (0.1, 0.25, 0.5, 1.0, 2.0, 4.0):
                    if imgui.menu_item_simple(f"{speed:g}x", None, abs(pb.speed - speed) < 1e-6):
                        out.append(A.SetSpeed(speed))
                imgui.end_menu()
            imgui.end_menu()
        mark("menu.playback")
        if imgui.begin_menu("Help"):
            if imgui.menu_item_simple("Keyboard shortcuts"):
                self._show_shortcuts = True
            if imgui.menu_item_simple("About motionscope"):
                self._show_about = True
            imgui.end_menu()
        imgui.end_main_menu_bar()
        return out

    # ------------------------------------------------------------------ status bar
    def draw_status_bar(self, state: AppState) -> None:
        flags = imgui.WindowFlags_.no_scrollbar | imgui.WindowFlags_.no_saved_settings | imgui.WindowFlags_.menu_bar
        height = imgui.get_frame_height()
        if imgui.internal.begin_viewport_side_bar("##status", imgui.get_main_viewport(), imgui.Dir.down, height, flags):
            if imgui.begin_menu_bar():
                pb = state.playback
                imgui.text_disabled(f"{state.fps_measured:5.1f} fps")
                imgui.separator()
                imgui.text(f"frame {pb.frame} / {pb.num_frames - 1}")
                mark("status.frame", f"{pb.frame}")
                imgui.separator()
                names = ", ".join(it.name for it in state.items) or "no motion loaded"
                imgui.text_disabled(names if len(names) < 90 else names[:87] + "...")
                mark("status.files", names)
                if state.loading:
                    imgui.separator()
                    dots = "." * (1 + int(imgui.get_time() * 3) % 3)
                    names = ", ".join(os.path.basename(p) for p in state.loading)
                    imgui.text(f"loading {names}{dots}")
                    mark("status.loading", names)
                elif state.messages:
                    text, is_error = state.messages[-1]
                    imgui.separator()
                    if is_error:
                        imgui.text_colored(theme.ERROR_COLOUR, f"{theme.ICON_WARNING} {text}")
                    else:
                        imgui.text_disabled(text)
                    mark("status.message", text)
                imgui.end_menu_bar()
        imgui.end()

    # ------------------------------------------------------------------ dialogs
    def draw_dialogs(self, state: AppState) -> list[A.Action]:
        # Esc closes the top-most thing: a modal (each handles it) or else the shortcuts and
        # About windows.
        if was_pressed(imgui.Key.escape) and not imgui.is_popup_open("", imgui.PopupFlags_.any_popup_id):
            self._show_shortcuts = self._show_about = False
        out = self.open_dialog.draw()
        out.extend(self._error_popup(state))
        out.extend(self._confirm_quit_popup(state))
        self._shortcuts_window()
        self._about_window(state)
        return out

    def _about_window(self, state: AppState) -> None:
        if not self._show_about:
            return
        from motionscope import __version__

        imgui.set_next_window_size(imgui.ImVec2(420, 0), imgui.Cond_.appearing)
        expanded, self._show_about = imgui.begin(
            "About motionscope", self._show_about, imgui.WindowFlags_.no_docking | imgui.WindowFlags_.always_auto_resize
        )
        if expanded:
            imgui.text(f"motionscope {__version__}")
            imgui.text_disabled("Motion research toolkit and viewer")
            imgui.separator()
            import imgui_bundle

            imgui.text(f"imgui-bundle {imgui_bundle.__version__} (Dear ImGui {imgui.get_version()})")
            imgui.text(f"Rendering: {state.gl_info}")
            mark("about.gl", state.gl_info)
        imgui.end()

    def _error_popup(self, state: AppState) -> list[A.Action]:
        out: list[A.Action] = []
        imgui.set_next_window_size_constraints(imgui.ImVec2(320, 0), imgui.ImVec2(720, 400))
        if _centred_modal(ERROR_POPUP, state.pending_error is not None):
            imgui.text_colored(theme.ERROR_COLOUR, f"{theme.ICON_WARNING}  {state.pending_error_title}")
            imgui.spacing()
            imgui.push_text_wrap_pos(imgui.get_font_size() * 40)
            imgui.text(state.pending_error or "")
            imgui.pop_text_wrap_pos()
            mark("error.message", state.pending_error)
            imgui.spacing()
            if (
                imgui.button("OK", imgui.ImVec2(120, 0))
                or was_pressed(imgui.Key.enter)
                or was_pressed(imgui.Key.escape)
            ):
                out.append(A.DismissError())
                imgui.close_current_popup()
            mark("error.ok")
            imgui.set_item_default_focus()
            imgui.end_popup()
        return out

    def _confirm_quit_popup(self, state: AppState) -> list[A.Action]:
        out: list[A.Action] = []
        if _centred_modal(QUIT_POPUP, state.confirm_quit is not None):
            imgui.push_text_wrap_pos(imgui.get_font_size() * 30)
            imgui.text(state.confirm_quit or "")
            imgui.pop_text_wrap_pos()
            mark("quit.message", state.confirm_quit)
            imgui.spacing()
            if imgui.button("Discard and quit"):
                out.append(A.Quit(force=True))
                imgui.close_current_popup()
            mark("quit.discard")
            imgui.same_line()
            if imgui.button("Keep working") or was_pressed(imgui.Key.escape) or state.confirm_quit is None:
                out.append(A.CancelQuit())
                imgui.close_current_popup()
            mark("quit.cancel")
            imgui.set_item_default_focus()
            imgui.end_popup()
        return out

    def _shortcuts_window(self) -> None:
        if not self._show_shortcuts:
            return
        imgui.set_next_window_size(imgui.ImVec2(360, 0), imgui.Cond_.appearing)
        expanded, self._show_shortcuts = imgui.begin(
            "Keyboard shortcuts",
            self._show_shortcuts,
            imgui.WindowFlags_.no_docking | imgui.WindowFlags_.always_auto_resize,
        )
        if expanded:
            rows = (
                ("play", "Play / pause"),
                ("step_back", "Step back"),
                ("step_forward", "Step forward"),
                ("first", "First frame"),
                ("last", "Last frame"),
                ("loop", "Loop on/off"),
                ("frame_body", "Frame the body"),
                ("camera_front", "Camera: front"),
                ("camera_side", "Camera: side"),
                ("camera_top", "Camera: top"),
                ("camera_follow", "Camera: follow the root"),
                ("open", "Open files"),
                ("screenshot", "Save a screenshot"),
                ("quit", "Quit"),
            )
            if imgui.begin_table("##keys", 2, imgui.TableFlags_.row_bg):
                for name, text in rows:
                    imgui.table_next_row()
                    imgui.table_next_column()
                    imgui.text(label(name))
                    imgui.table_next_column()
                    imgui.text(text)
                imgui.end_table()
            imgui.text_disabled("Mouse: left-drag orbit, right/middle-drag pan, wheel zoom.")
        imgui.end()


def _centred_modal(name: str, wanted: bool) -> bool:
    """Open modal ``name`` while ``wanted`` (centred on the window, sized to its contents) and
    begin it; True when it is showing (then the caller draws it and calls ``end_popup``)."""
    if wanted and not imgui.is_popup_open(name):
        imgui.open_popup(name)
    viewport = imgui.get_main_viewport()
    imgui.set_next_window_pos(viewport.get_center(), imgui.Cond_.appearing, imgui.ImVec2(0.5, 0.5))
    opened, _ = imgui.begin_popup_modal(name, None, imgui.WindowFlags_.always_auto_resize)
    return opened
