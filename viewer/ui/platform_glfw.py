"""The desktop platform: a glfw window with an OpenGL 3.3 core context, read by moderngl.

Handles mouse, keyboard (named keys, modifiers, typed text), scroll, resize, high-DPI
(framebuffer scale on macOS-style displays, content scale on Windows/Linux ones) and files
dropped on the window. All native events go through the same :class:`InputQueue` as scripted
input does on the headless platform.
"""

from __future__ import annotations

import time

import glfw
import moderngl
from imgui_bundle import imgui

from motionscope.viewer.context import ContextError, create_window
from motionscope.viewer.ui.platform import InputQueue


#: Longest wait for input while nothing moves (the UI still refreshes this often).
IDLE_WAIT_S = 0.5


class WindowError(ContextError):
    """No window could be opened (no display, no OpenGL 3.3)."""


def _key_map() -> dict[int, imgui.Key]:
    K = imgui.Key
    keys = {getattr(glfw, f"KEY_{c}"): getattr(K, c.lower()) for c in "ABCDEFGHIJKLMNOPQRSTUVWXYZ"}
    keys.update({getattr(glfw, f"KEY_{d}"): getattr(K, f"_{d}") for d in range(10)})
    keys.update({getattr(glfw, f"KEY_F{n}"): getattr(K, f"f{n}") for n in range(1, 13)})
    keys.update({getattr(glfw, f"KEY_KP_{d}"): getattr(K, f"keypad{d}") for d in range(10)})
    named = {
        "TAB": K.tab,
        "BACKSPACE": K.backspace,
        "ENTER": K.enter,
        "ESCAPE": K.escape,
        "INSERT": K.insert,
        "DELETE": K.delete,
        "SPACE": K.space,
        "LEFT": K.left_arrow,
        "RIGHT": K.right_arrow,
        "UP": K.up_arrow,
        "DOWN": K.down_arrow,
        "PAGE_UP": K.page_up,
        "PAGE_DOWN": K.page_down,
        "HOME": K.home,
        "END": K.end,
        "KP_ENTER": K.keypad_enter,
        "KP_DECIMAL": K.keypad_decimal,
        "KP_ADD": K.keypad_add,
        "KP_SUBTRACT": K.keypad_subtract,
        "KP_MULTIPLY": K.keypad_multiply,
        "KP_DIVIDE": K.keypad_divide,
        "LEFT_CONTROL": K.left_ctrl,
        "RIGHT_CONTROL": K.right_ctrl,
        "LEFT_SHIFT": K.left_shift,
        "RIGHT_SHIFT": K.right_shift,
        "LEFT_ALT": K.left_alt,
        "RIGHT_ALT": K.right_alt,
        "LEFT_SUPER": K.left_super,
        "RIGHT_SUPER": K.right_super,
        "APOSTROPHE": K.apostrophe,
        "COMMA": K.comma,
        "MINUS": K.minus,
        "PERIOD": K.period,
        "SLASH": K.slash,
        "SEMICOLON": K.semicolon,
        "EQUAL": K.equal,
        "LEFT_BRACKET": K.left_bracket,
        "RIGHT_BRACKET": K.right_bracket,
        "BACKSLASH": K.backslash,
        "GRAVE_ACCENT": K.grave_accent,
    }
    keys.update({getattr(glfw, f"KEY_{name}"): key for name, key in named.items()})
    return keys


_MODIFIERS = {
    imgui.Key.left_ctrl: imgui.Key.mod_ctrl,
    imgui.Key.right_ctrl: imgui.Key.mod_ctrl,
    imgui.Key.left_shift: imgui.Key.mod_shift,
    imgui.Key.right_shift: imgui.Key.mod_shift,
    imgui.Key.left_alt: imgui.Key.mod_alt,
    imgui.Key.right_alt: imgui.Key.mod_alt,
    imgui.Key.left_super: imgui.Key.mod_super,
    imgui.Key.right_super: imgui.Key.mod_super,
}


class GlfwPlatform:
    """A resizable desktop window.

    Args:
        size: initial window size in screen units.
        title: window title.
        vsync: wait for the display's refresh on swap (off for benchmarks).
        visible: False creates a hidden window (still a real default framebuffer).
        samples: MSAA samples of the window's framebuffer (0 is the cheapest on llvmpipe).

    Raises:
        WindowError: when glfw cannot initialise (no display) or no 3.3 core context exists.
    """

    def __init__(
        self,
        size: tuple[int, int] = (1600, 900),
        title: str = "motionscope",
        vsync: bool = True,
        visible: bool = True,
        samples: int = 0,
    ):
        try:
            self._window = create_window(
                int(size[0]), int(size[1]), title=title, visible=visible, vsync=vsync, samples=samples
            )
        except ContextError as err:
            raise WindowError(f"cannot open a window: {err}") from None
        self.window = self._window.handle
        self.ctx = self._window.ctx
        self.input = InputQueue()
        self._keys = _key_map()
        self._dropped: list[str] = []
        self._last_time: float | None = None
        sx, sy = glfw.get_window_content_scale(self.window)
        win_w, _ = glfw.get_window_size(self.window)
        fb_w, _ = glfw.get_framebuffer_size(self.window)
        # On macOS the framebuffer is already denser than the window (imgui handles that through
        # the framebuffer scale); elsewhere the content scale says how much to enlarge the UI.
        self.content_scale = 1.0 if fb_w > win_w else max(float(sx), 1.0)
        self._install_callbacks()

    def _install_callbacks(self) -> None:
        w = self.window
        glfw.set_cursor_pos_callback(w, self._on_cursor)
        glfw.set_cursor_enter_callback(w, self._on_cursor_enter)
        glfw.set_mouse_button_callback(w, self._on_mouse_button)
        glfw.set_scroll_callback(w, self._on_scroll)
        glfw.set_key_callback(w, self._on_key)
        glfw.set_char_callback(w, self._on_char)
        glfw.set_window_focus_callback(w, self._on_focus)
        glfw.set_drop_callback(w, self._on_drop)

    # glfw callbacks (window handle first); each only queues an event.
    def _on_cursor(self, _window, x: float, y: float) -> None:
        self.input.mouse_pos(x, y)

    def _on_cursor_enter(self, _window, entered: int) -> None:
        if not entered:
            self.input.mouse_pos(-3.4e38, -3.4e38)  # imgui's "no mouse"

    def _on_mouse_button(self, _window, button: int, action: int, _mods: int) -> None:
        if button < 5:  # imgui tracks five buttons
            self.input.mouse_button(button, action == glfw.PRESS)

    def _on_scroll(self, _window, dx: float, dy: float) -> None:
        self.input.scroll(dx, dy)

    def _on_char(self, _window, codepoint: int) -> None:
        self.input.text(chr(codepoint))

    def _on_focus(self, _window, focused: int) -> None:
        self.input.focus(bool(focused))

    def _on_drop(self, _window, paths: list[str]) -> None:
        self._dropped.extend(paths)

    def _on_key(self, _window, glfw_key: int, _scancode: int, action: int, _mods: int) -> None:
        key = self._keys.get(glfw_key)
        if key is None or action == glfw.REPEAT:
            # imgui synthesises its own key repeat from held keys.
            return
        down = action == glfw.PRESS
        modifier = _MODIFIERS.get(key)
        if modifier is not None:
            self.input.key(modifier, down)
        self.input.key(key, down)

    # ------------------------------------------------------------------ Platform protocol
    @property
    def size(self) -> tuple[int, int]:
        return tuple(glfw.get_window_size(self.window))

    @property
    def framebuffer_size(self) -> tuple[int, int]:
        return tuple(glfw.get_framebuffer_size(self.window))

    def attach(self) -> None:
        """System clipboard and mouse cursor shapes for the current imgui context."""
        platform_io = imgui.get_platform_io()
        platform_io.platform_get_clipboard_text_fn = self._get_clipboard
        platform_io.platform_set_clipboard_text_fn = self._set_clipboard
        imgui.get_io().backend_flags |= imgui.BackendFlags_.has_mouse_cursors
        C = imgui.MouseCursor_
        shapes = {
            C.arrow: glfw.ARROW_CURSOR,
            C.text_input: glfw.IBEAM_CURSOR,
            C.resize_all: glfw.RESIZE_ALL_CURSOR,
            C.resize_ns: glfw.RESIZE_NS_CURSOR,
            C.resize_ew: glfw.RESIZE_EW_CURSOR,
            C.resize_nesw: glfw.RESIZE_NESW_CURSOR,
            C.resize_nwse: glfw.RESIZE_NWSE_CURSOR,
            C.hand: glfw.POINTING_HAND_CURSOR,
            C.not_allowed: glfw.NOT_ALLOWED_CURSOR,
        }
        self._cursors = {}
        for imgui_cursor, shape in shapes.items():
            try:
                cursor = glfw.create_standard_cursor(shape)
            except Exception:  # noqa: BLE001 - glfw.GLFWError: this cursor theme lacks the shape
                cursor = None
            if cursor:  # missing shapes fall back to the arrow
                self._cursors[int(imgui_cursor)] = cursor
        self._cursor_shown = None

    def _get_clipboard(self, _ctx) -> str:
        text = glfw.get_clipboard_string(self.window)
        return text.decode("utf-8", "replace") if isinstance(text, bytes) else (text or "")

    def _set_clipboard(self, _ctx, text: str) -> None:
        glfw.set_clipboard_string(self.window, text)

    def _update_cursor(self) -> None:
        wanted = int(imgui.get_mouse_cursor())
        if wanted == self._cursor_shown or not hasattr(self, "_cursors"):
            return
        self._cursor_shown = wanted
        if wanted == int(imgui.MouseCursor_.none):
            glfw.set_input_mode(self.window, glfw.CURSOR, glfw.CURSOR_HIDDEN)
            return
        glfw.set_input_mode(self.window, glfw.CURSOR, glfw.CURSOR_NORMAL)
        glfw.set_cursor(self.window, self._cursors.get(wanted, self._cursors.get(int(imgui.MouseCursor_.arrow))))

    def begin_frame(self, io: imgui.IO, wait: bool = False) -> None:
        if wait:
            glfw.wait_events_timeout(IDLE_WAIT_S)
        else:
            glfw.poll_events()
        while glfw.get_window_attrib(self.window, glfw.ICONIFIED) and not glfw.window_should_close(self.window):
            glfw.wait_events_timeout(0.25)  # minimised: draw nothing until restored
        win_w, win_h = glfw.get_window_size(self.window)
        fb_w, fb_h = glfw.get_framebuffer_size(self.window)
        io.display_size = imgui.ImVec2(win_w, win_h)
        if win_w > 0 and win_h > 0:
            io.display_framebuffer_scale = imgui.ImVec2(fb_w / win_w, fb_h / win_h)
        now = time.perf_counter()
        io.delta_time = max(now - self._last_time, 1e-4) if self._last_time is not None else 1.0 / 60.0
        self._last_time = now
        self.input.flush(io)

    def framebuffer(self) -> moderngl.Framebuffer:
        screen = self.ctx.screen
        screen.viewport = (0, 0, *glfw.get_framebuffer_size(self.window))
        return screen

    def end_frame(self) -> None:
        self._update_cursor()
        glfw.swap_buffers(self.window)

    def should_close(self) -> bool:
        return bool(glfw.window_should_close(self.window))

    def request_close(self) -> None:
        glfw.set_window_should_close(self.window, True)

    def take_dropped_files(self) -> list[str]:
        dropped, self._dropped = self._dropped, []
        return dropped

    def set_title(self, title: str) -> None:
        glfw.set_window_title(self.window, title)

    def screenshot(self):
        """The back buffer just drawn (call before :meth:`end_frame`), (H, W, 3) uint8 top row first."""
        import numpy as np

        w, h = self.framebuffer_size
        data = self.framebuffer().read(viewport=(0, 0, w, h), components=3, alignment=1)
        return np.frombuffer(data, np.uint8).reshape(h, w, 3)[::-1].copy()

    def close(self) -> None:
        if self.window is not None:
            for cursor in getattr(self, "_cursors", {}).values():
                glfw.destroy_cursor(cursor)
            self._cursors = {}
            self.ctx.release()
            self._window.close()
            self.window = None
