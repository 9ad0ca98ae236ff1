"""Keyboard shortcuts: one table, used both to handle keys and to label menu items.

Space play/pause, Left/Right step a frame, Home/End first/last frame, F frame the body,
1-4 camera presets (front, side, top, follow), Ctrl+O open, Ctrl+P save a screenshot,
Ctrl+Q quit, L loop.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from imgui_bundle import imgui

from motionscope.viewer.ui import actions as A
from motionscope.viewer.ui.state import AppState


@dataclass(frozen=True)
class Shortcut:
    key: imgui.Key
    label: str  # what the menu shows, e.g. "Space", "Ctrl+O"
    make: Callable[[AppState], A.Action]
    ctrl: bool = False
    repeat: bool = False  # held key repeats (frame stepping)


K = imgui.Key
SHORTCUTS: dict[str, Shortcut] = {
    "play": Shortcut(K.space, "Space", lambda s: A.SetPlaying(None)),
    "step_back": Shortcut(K.left_arrow, "Left", lambda s: A.StepFrames(-1), repeat=True),
    "step_forward": Shortcut(K.right_arrow, "Right", lambda s: A.StepFrames(1), repeat=True),
    "first": Shortcut(K.home, "Home", lambda s: A.SeekFrame(0)),
    "last": Shortcut(K.end, "End", lambda s: A.SeekFrame(-1)),
    "loop": Shortcut(K.l, "L", lambda s: A.SetLoop(not s.playback.loop)),
    "frame_body": Shortcut(K.f, "F", lambda s: A.FrameBody()),
    "camera_front": Shortcut(K._1, "1", lambda s: A.camera_shortcut(1)),
    "camera_side": Shortcut(K._2, "2", lambda s: A.camera_shortcut(2)),
    "camera_top": Shortcut(K._3, "3", lambda s: A.camera_shortcut(3)),
    "camera_follow": Shortcut(K._4, "4", lambda s: A.camera_shortcut(4)),
    "open": Shortcut(K.o, "Ctrl+O", lambda s: OPEN_DIALOG, ctrl=True),
    "quit": Shortcut(K.q, "Ctrl+Q", lambda s: A.Quit(), ctrl=True),
    "screenshot": Shortcut(K.p, "Ctrl+P", lambda s: A.SaveScreenshot(), ctrl=True),
}


@dataclass(frozen=True)
class _OpenDialogRequest:
    """Ask the shell to show the open-file dialog (handled by the shell, not the state)."""

    def apply(self, app) -> None:
        app.shell.open_dialog.show()


OPEN_DIALOG = _OpenDialogRequest()


def label(name: str) -> str:
    return SHORTCUTS[name].label


def pressed(state: AppState) -> list[A.Action]:
    """Actions for the shortcuts pressed this frame. Nothing fires while a text field has the
    keyboard (typing "1" into the frame box must not switch cameras)."""
    io = imgui.get_io()
    if io.want_text_input:
        return []
    out = []
    for shortcut in SHORTCUTS.values():
        if shortcut.ctrl != io.key_ctrl:
            continue
        if imgui.is_key_pressed(shortcut.key, shortcut.repeat):
            out.append(shortcut.make(state))
    return out
