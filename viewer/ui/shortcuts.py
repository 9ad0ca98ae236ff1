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


#: The key presses of the current frame, (key, ctrl held), from the platform's event callbacks
#: (``InputQueue.last_presses``); the app sets them at the start of each frame.
_frame_presses: list[tuple[imgui.Key, bool]] = []


def begin_frame(presses: list[tuple[imgui.Key, bool]]) -> None:
    """Take this frame's key presses (the app calls it once a frame, before building the UI)."""
    _frame_presses[:] = presses


def was_pressed(key: imgui.Key, ctrl: bool = False) -> int:
    """How many times ``key`` went down this frame with Ctrl held (``ctrl``) or not, counted
    from the platform's key events: a press released within the same frame counts too, which
    polling imgui's key state once a frame misses at low frame rates."""
    return sum(1 for k, c in _frame_presses if k == key and c == ctrl)


def key_presses(key: imgui.Key, ctrl: bool = False, repeat: bool = False) -> int:
    """``was_pressed``, plus (``repeat``) one for each key repeat while the key is held."""
    count = was_pressed(key, ctrl)
    if (
        not count
        and repeat
        and imgui.get_io().key_ctrl == ctrl
        and imgui.is_key_pressed(key, True)
        and not imgui.is_key_pressed(key, False)
    ):
        count = 1  # a repeat of a held key (its first press came through the events)
    return count


def pressed(state: AppState) -> list[A.Action]:
    """Actions for the shortcuts pressed this frame, one per press. Nothing fires while a text
    field has the keyboard (typing "1" into the frame box must not switch cameras). Held keys
    of ``repeat`` shortcuts repeat at imgui's key-repeat rate."""
    io = imgui.get_io()
    if io.want_text_input:
        return []
    out = []
    for shortcut in SHORTCUTS.values():
        count = key_presses(shortcut.key, shortcut.ctrl, shortcut.repeat)
        out.extend(shortcut.make(state) for _ in range(count))
    return out
