"""Edits panels ask for. A panel returns a list of these; the app applies them after drawing.

Every change a panel, menu, keyboard shortcut or test asks of the app (what is shown, the
clock, the layout, a camera preset) goes through an action, so there is one place where each
kind of change happens. Two kinds of change do not: the mouse's camera drags belong to the
viewports (``Viewports.handle_mouse``), and a screen changes its own model through that
model's methods. An action is any object with ``apply(app)``; a screen defines its own in its
module (``screens/common.py`` holds the shared ones).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol

from motionscope.engine.motion import Motion
from motionscope.viewer.options import LAYOUTS
from motionscope.viewer.ui.state import CAMERA_SHORTCUTS, SPEED_RANGE

if TYPE_CHECKING:
    from motionscope.viewer.ui.app import App


class Action(Protocol):
    def apply(self, app: "App") -> None: ...


# ---------------------------------------------------------------------- playback
@dataclass(frozen=True)
class SetPlaying:
    """Start (True), pause (False) or toggle (None) playback. Playing at the last frame
    without loop restarts from the first."""

    playing: bool | None = None

    def apply(self, app: "App") -> None:
        pb = app.state.playback
        playing = (not pb.playing) if self.playing is None else self.playing
        if playing and not pb.loop and pb.frame >= pb.num_frames - 1:
            pb.seek_frame(0)
        pb.playing = playing


@dataclass(frozen=True)
class SeekFrame:
    """Show reference frame ``frame`` (clamped; -1 means the last)."""

    frame: int

    def apply(self, app: "App") -> None:
        pb = app.state.playback
        pb.seek_frame(pb.num_frames - 1 if self.frame < 0 else self.frame)


@dataclass(frozen=True)
class StepFrames:
    """Move ``delta`` reference frames (pauses playback: stepping is for looking closely)."""

    delta: int

    def apply(self, app: "App") -> None:
        pb = app.state.playback
        pb.playing = False
        target = pb.frame + self.delta
        if pb.loop and pb.num_frames > 1:
            target %= pb.num_frames
        pb.seek_frame(target)


@dataclass(frozen=True)
class SetSpeed:
    speed: float

    def apply(self, app: "App") -> None:
        lo, hi = SPEED_RANGE
        app.state.playback.speed = float(min(max(self.speed, lo), hi))


@dataclass(frozen=True)
class SetLoop:
    loop: bool

    def apply(self, app: "App") -> None:
        app.state.playback.loop = bool(self.loop)


# ---------------------------------------------------------------------- files
@dataclass(frozen=True)
class OpenFiles:
    """Load motion files in the background; a file that cannot be read becomes an error
    message, never a crash."""

    paths: tuple[str, ...]

    def apply(self, app: "App") -> None:
        app.open_paths_async(list(self.paths))


@dataclass(frozen=True)
class AddMotion:
    """Show an in-memory motion (demo clips, decoded tokens, fit results)."""

    motion: Motion
    name: str
    viewport: int | None = None

    def apply(self, app: "App") -> None:
        app.add_motion(self.motion, self.name, viewport=self.viewport)


@dataclass(frozen=True)
class ReplaceMotion:
    """Swap the motion an item shows, keeping its colour, viewport and camera (live edits)."""

    uid: int
    motion: Motion

    def apply(self, app: "App") -> None:
        app.replace_motion(self.uid, self.motion)


@dataclass(frozen=True)
class RemoveItem:
    uid: int

    def apply(self, app: "App") -> None:
        app.remove_item(self.uid)


@dataclass(frozen=True)
class SaveScreenshot:
    """Save the next drawn frame as a PNG (``path`` None: a timestamped name in the current folder)."""

    path: str | None = None

    def apply(self, app: "App") -> None:
        app.request_screenshot(self.path)


@dataclass(frozen=True)
class ClearRecent:
    def apply(self, app: "App") -> None:
        app.recent.clear()
        app.state.recent_files = app.recent.paths


# ---------------------------------------------------------------------- scene and view
@dataclass(frozen=True)
class EditItem:
    """Change how an item is shown: ``visible``, ``colour`` (RGB 0-1), ``viewport``,
    ``show_mesh``, ``show_skeleton``, ``show_labels``, ``name``."""

    uid: int
    changes: dict[str, Any] = field(default_factory=dict)

    _ALLOWED = ("visible", "colour", "viewport", "show_mesh", "show_skeleton", "show_labels", "name")

    def apply(self, app: "App") -> None:
        item = app.state.item(self.uid)
        if item is None:
            return
        for key, value in self.changes.items():
            if key not in self._ALLOWED:
                raise ValueError(f"EditItem: unknown field {key!r}")
            setattr(item, key, tuple(value) if key == "colour" else value)


@dataclass(frozen=True)
class SetLayout:
    layout: str

    def apply(self, app: "App") -> None:
        if self.layout not in LAYOUTS:
            raise ValueError(f"unknown layout {self.layout!r} (choose from {', '.join(LAYOUTS)})")
        app.set_layout(self.layout)


@dataclass(frozen=True)
class CameraPreset:
    """Put a viewport's camera at a preset (front, side, top, follow, three_quarter) and frame
    the body; ``viewport`` None means the active one (all of them when cameras are linked)."""

    name: str
    viewport: int | None = None

    def apply(self, app: "App") -> None:
        app.set_camera_preset(self.name, self.viewport)


@dataclass(frozen=True)
class FrameBody:
    """Move the camera so the viewport's motions fill the view at the current frame."""

    viewport: int | None = None

    def apply(self, app: "App") -> None:
        app.frame_body(self.viewport)


@dataclass(frozen=True)
class SetLinkCameras:
    linked: bool

    def apply(self, app: "App") -> None:
        app.state.link_cameras = bool(self.linked)
        if self.linked:  # the active view's angle for all, framed on the union of their motions
            app.copy_camera_to_all(app.state.active_viewport)
            app.frame_body()


@dataclass(frozen=True)
class ResetLayout:
    """Put every panel back where the default layout docks it (and reopen closed ones)."""

    def apply(self, app: "App") -> None:
        app.reset_layout()


@dataclass(frozen=True)
class DismissError:
    def apply(self, app: "App") -> None:
        app.state.pending_error = None


@dataclass(frozen=True)
class Quit:
    """Quit; unless ``force``, a screen with unsaved work (``App.quit_guards``) first asks."""

    force: bool = False

    def apply(self, app: "App") -> None:
        reasons = [] if self.force else [r for r in (guard() for guard in app.quit_guards) if r]
        if reasons:
            app.state.confirm_quit = " ".join(reasons)
        else:
            app.state.confirm_quit = None
            app.state.quit_requested = True


@dataclass(frozen=True)
class CancelQuit:
    def apply(self, app: "App") -> None:
        app.state.confirm_quit = None


def camera_shortcut(number: int) -> CameraPreset:
    """Keys 1-4: front, side, top, follow."""
    return CameraPreset(CAMERA_SHORTCUTS[number - 1])
