"""Scripted input for an app on any platform: click widgets by name, drag, press keys, type.

Each gesture spreads its events over frames the way a person's would (move, then press, then
release), so imgui sees hover before a click and a drag's motion between press and release.

    drive = Driver(app)
    drive.click("timeline.play")
    drive.frames(30)
    drive.drag("timeline.scrub", (0.1, 0.5), (0.8, 0.5))
    drive.press(imgui.Key.right_arrow)
    drive.type_text("walk.bvh")
"""

from __future__ import annotations

from imgui_bundle import imgui

from motionscope.viewer.ui.probe import Mark


class Driver:
    def __init__(self, app):
        self.app = app
        self.input = app.platform.input

    def frames(self, count: int = 1) -> None:
        for _ in range(count):
            self.app.step()

    def wait(self, timeout: float = 120.0) -> None:
        """Run frames until files opened from the UI have loaded (or failed)."""
        self.app.wait_for_loads(timeout)

    def widget(self, name: str) -> Mark:
        """The widget's rectangle from the last frame (KeyError naming what was drawn)."""
        marks = self.app.widgets
        if name not in marks:
            raise KeyError(f"widget {name!r} was not drawn in the last frame; drawn: {sorted(marks)}")
        return marks[name]

    def move(self, x: float, y: float, frames: int = 1) -> None:
        self.input.mouse_pos(x, y)
        self.frames(frames)

    def click_at(self, x: float, y: float, button: int = 0) -> None:
        self.move(x, y)
        self.input.mouse_button(button, True)
        self.frames(1)
        self.input.mouse_button(button, False)
        self.frames(1)

    def click(self, name: str, fx: float = 0.5, fy: float = 0.5, button: int = 0) -> None:
        """Click widget ``name`` at fractions (fx, fy) of its rectangle."""
        self.click_at(*self.widget(name).at(fx, fy), button=button)

    def drag_between(
        self, start: tuple[float, float], end: tuple[float, float], steps: int = 6, button: int = 0
    ) -> None:
        self.move(*start)
        self.input.mouse_button(button, True)
        self.frames(1)
        for i in range(1, steps + 1):
            t = i / steps
            self.move(start[0] + t * (end[0] - start[0]), start[1] + t * (end[1] - start[1]))
        self.input.mouse_button(button, False)
        self.frames(1)

    def drag(
        self, name: str, start: tuple[float, float], end: tuple[float, float], steps: int = 6, button: int = 0
    ) -> None:
        """Drag inside widget ``name`` between fractional positions of its rectangle."""
        mark = self.widget(name)
        self.drag_between(mark.at(*start), mark.at(*end), steps=steps, button=button)

    def press(self, key: imgui.Key, ctrl: bool = False) -> None:
        """Press and release ``key`` (with Ctrl held when ``ctrl``)."""
        if ctrl:
            self.input.key(imgui.Key.mod_ctrl, True)
            self.input.key(imgui.Key.left_ctrl, True)
        self.input.key(key, True)
        self.frames(1)
        self.input.key(key, False)
        if ctrl:
            self.input.key(imgui.Key.left_ctrl, False)
            self.input.key(imgui.Key.mod_ctrl, False)
        self.frames(1)

    def type_text(self, text: str) -> None:
        self.input.text(text)
        self.frames(1)

    def scroll(self, x: float, y: float, dy: float) -> None:
        self.move(x, y)
        self.input.scroll(0.0, dy)
        self.frames(1)
