"""What the app needs from a platform (a window, or an offscreen framebuffer), and the input queue.

A platform owns the GL context and the framebuffer the app draws into, and turns its native
input into imgui events. Both platforms queue events as plain tuples and hand them to imgui at
the start of a frame (:meth:`InputQueue.flush`), so imgui only ever sees input while the app's
imgui context is current, and scripted input in tests goes through exactly the path a real
mouse does.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import moderngl
from imgui_bundle import imgui


_MODIFIER_KEYS = frozenset(
    (
        imgui.Key.left_ctrl,
        imgui.Key.right_ctrl,
        imgui.Key.left_shift,
        imgui.Key.right_shift,
        imgui.Key.left_alt,
        imgui.Key.right_alt,
        imgui.Key.left_super,
        imgui.Key.right_super,
        imgui.Key.mod_ctrl,
        imgui.Key.mod_shift,
        imgui.Key.mod_alt,
        imgui.Key.mod_super,
    )
)


@dataclass
class InputQueue:
    """Input events waiting for the next frame, in arrival order."""

    events: list[tuple] = field(default_factory=list)
    #: How many events the last ``flush`` delivered (0 = the frame had no input).
    last_flush_count: int = 0
    #: Every key press (key, ctrl held) the last ``flush`` delivered, in order, as the event
    #: callbacks saw them. A press and its release inside one frame (a quick Ctrl+O at a low
    #: frame rate) is here even when imgui's key state never shows it down.
    last_presses: list[tuple] = field(default_factory=list)
    _presses: list[tuple] = field(default_factory=list)
    _ctrl: bool = False

    def mouse_pos(self, x: float, y: float) -> None:
        """Cursor position in display (window) coordinates, origin top-left; (-inf) = outside."""
        self.events.append(("pos", float(x), float(y)))

    def mouse_button(self, button: int, down: bool) -> None:
        """button: 0 left, 1 right, 2 middle."""
        self.events.append(("button", int(button), bool(down)))

    def scroll(self, dx: float, dy: float) -> None:
        self.events.append(("wheel", float(dx), float(dy)))

    def key(self, key: imgui.Key, down: bool) -> None:
        """A named key (``imgui.Key.space``) or a modifier (``imgui.Key.mod_ctrl``)."""
        self.events.append(("key", key, bool(down)))
        if key == imgui.Key.mod_ctrl:
            self._ctrl = bool(down)
        elif down and key not in _MODIFIER_KEYS:
            self._presses.append((key, self._ctrl))

    def text(self, text: str) -> None:
        """Typed characters (what a text field receives), separate from key presses."""
        self.events.append(("text", text))

    def focus(self, focused: bool) -> None:
        self.events.append(("focus", bool(focused)))

    def flush(self, io: imgui.IO) -> None:
        self.last_flush_count = len(self.events)
        self.last_presses, self._presses = self._presses, []
        for event in self.events:
            kind = event[0]
            if kind == "pos":
                io.add_mouse_pos_event(event[1], event[2])
            elif kind == "button":
                io.add_mouse_button_event(event[1], event[2])
            elif kind == "wheel":
                io.add_mouse_wheel_event(event[1], event[2])
            elif kind == "key":
                io.add_key_event(event[1], event[2])
            elif kind == "text":
                io.add_input_characters_utf8(event[1])
            elif kind == "focus":
                io.add_focus_event(event[1])
        self.events.clear()


class Platform(Protocol):
    """The window or offscreen target an :class:`~motionscope.viewer.ui.app.App` runs on."""

    ctx: moderngl.Context
    input: InputQueue
    #: UI scale from the monitor's content scale (1 on ordinary screens, 2 on most high-DPI).
    content_scale: float

    def attach(self) -> None:
        """Hook into the current imgui context (clipboard, mouse cursors); called once by the app."""

    def begin_frame(self, io: imgui.IO, wait: bool = False) -> None:
        """Poll native events, set display size, framebuffer scale, delta time, flush input.
        ``wait``: nothing is animating, so block until input arrives (or a short timeout)
        instead of drawing frames nobody needs."""

    def framebuffer(self) -> moderngl.Framebuffer:
        """The framebuffer to draw this frame into (pixels = display size x framebuffer scale)."""

    def end_frame(self) -> None:
        """Present the frame (swap buffers); no-op offscreen."""

    def should_close(self) -> bool:
        """True once the user asked to close the window (or :meth:`request_close` was called)."""

    def request_close(self) -> None: ...

    def take_dropped_files(self) -> list[str]:
        """Paths dropped on the window since the last call."""

    def close(self) -> None:
        """Destroy the window / context."""
