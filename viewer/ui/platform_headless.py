"""The headless platform: the whole UI renders into an offscreen FBO and takes scripted input.

Used by the UI tests (click through the app with no display), the UI benchmark and
screenshots. Time is simulated: every frame advances by ``delta_time`` seconds, so a test that
presses play and runs 30 frames knows exactly how far playback moved.

    platform = HeadlessPlatform((1280, 720))
    app = App(platform)
    platform.input.mouse_pos(100, 200); app.step()
    platform.input.mouse_button(0, True); app.step()
    platform.input.mouse_button(0, False); app.step()
    image = platform.screenshot()          # (720, 1280, 3) uint8, top row first
"""

from __future__ import annotations

import moderngl
import numpy as np
from imgui_bundle import imgui

from motionscope.viewer.context import OffscreenTarget, create_headless_context
from motionscope.viewer.ui.platform import InputQueue


class HeadlessPlatform:
    """An offscreen framebuffer of ``size`` display pixels times ``framebuffer_scale``.

    Args:
        size: (width, height) in display units (what imgui lays out in).
        framebuffer_scale: pixels per display unit (2 simulates a high-DPI screen).
        delta_time: simulated seconds per frame.
        ctx: an existing context to draw with (default: a new standalone EGL context).
        samples: MSAA samples of the offscreen target (0 = none, the cheapest on llvmpipe).
    """

    def __init__(
        self,
        size: tuple[int, int] = (1280, 720),
        framebuffer_scale: float = 1.0,
        delta_time: float = 1.0 / 60.0,
        ctx: moderngl.Context | None = None,
        samples: int = 0,
    ):
        self.ctx = ctx if ctx is not None else create_headless_context()
        self._owns_ctx = ctx is None
        self.input = InputQueue()
        self.content_scale = 1.0
        self.delta_time = float(delta_time)
        self.framebuffer_scale = float(framebuffer_scale)
        self._close_requested = False
        self._dropped: list[str] = []
        self.samples = int(samples)
        self._target: OffscreenTarget | None = None
        self.resize(size)

    @property
    def size(self) -> tuple[int, int]:
        return self._size

    @property
    def framebuffer_size(self) -> tuple[int, int]:
        return (round(self._size[0] * self.framebuffer_scale), round(self._size[1] * self.framebuffer_scale))

    def resize(self, size: tuple[int, int]) -> None:
        """Change the display size (like a window resize); takes effect from the next frame."""
        self._size = (int(size[0]), int(size[1]))
        if self._target is not None:
            self._target.release()
        self._target = OffscreenTarget(self.ctx, self.framebuffer_size, samples=self.samples)

    def drop_files(self, paths: list[str]) -> None:
        """Simulate files dropped on the window."""
        self._dropped.extend(str(p) for p in paths)

    # ------------------------------------------------------------------ Platform protocol
    def attach(self) -> None:
        pass  # imgui's own in-memory clipboard is what scripted tests want

    def begin_frame(self, io: imgui.IO, wait: bool = False) -> None:
        # Simulated time: never wait.
        io.display_size = imgui.ImVec2(*self._size)
        io.display_framebuffer_scale = imgui.ImVec2(self.framebuffer_scale, self.framebuffer_scale)
        io.delta_time = self.delta_time
        self.input.flush(io)

    def framebuffer(self) -> moderngl.Framebuffer:
        return self._target.fbo

    def end_frame(self) -> None:
        pass

    def should_close(self) -> bool:
        return self._close_requested

    def request_close(self) -> None:
        self._close_requested = True

    def take_dropped_files(self) -> list[str]:
        dropped, self._dropped = self._dropped, []
        return dropped

    def screenshot(self) -> np.ndarray:
        """The last frame, (H, W, 3) uint8, top row first."""
        return self._target.read()

    def close(self) -> None:
        if self._target is not None:
            self._target.release()
            self._target = None
        if self._owns_ctx:
            self.ctx.release()
