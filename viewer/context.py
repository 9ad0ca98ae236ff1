"""OpenGL contexts: headless (EGL, no display needed) or a glfw window.

Everything motionscope draws targets OpenGL 3.3 core, so the same code runs on macOS (which
stops at 4.1), on Mesa's llvmpipe with no GPU, and translates to WebGL2 later.

- ``create_headless_context()``: a moderngl standalone context through EGL. With Mesa
  (Debian packages libegl1, libegl-mesa0, libgl1-mesa-dri) it renders on the CPU (llvmpipe)
  on a machine with no display and no GPU; on an NVIDIA machine the same call uses the GPU.
  It has no default framebuffer: draw into an ``OffscreenTarget``.
- ``create_window()``: a glfw window with a 3.3 core context, then ``moderngl.create_context()``
  on it (under Xvfb this is llvmpipe too, which is how a real-window test runs in CI).
- ``OffscreenTarget``: a colour + depth framebuffer (optionally multisampled, resolved on read)
  whose pixels come back as an (H, W, 3) uint8 image in the usual top-row-first order.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any

import numpy as np

GL_VERSION = 330
_MESA_PACKAGES = "libegl1 libegl-mesa0 libgl1-mesa-dri"


class ContextError(RuntimeError):
    """No OpenGL 3.3 context could be created (the message says what to install or set)."""


def create_headless_context(require: int = GL_VERSION):
    """A moderngl context with no window, through EGL.

    Raises ``ContextError`` naming the Debian packages when EGL/Mesa is missing.
    """
    import moderngl

    try:
        return moderngl.create_standalone_context(backend="egl", require=require)
    except Exception as err:  # glcontext raises bare Exceptions with the loader's message
        raise ContextError(
            f"cannot create a headless OpenGL {require // 100}.{require // 10 % 10} context through EGL "
            f"({err}); on Debian/Ubuntu install: apt-get install {_MESA_PACKAGES}"
        ) from None


def display_available() -> bool:
    """True when a desktop session looks reachable (X11 or Wayland); glfw may still fail."""
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


@dataclass
class Window:
    """A glfw window and the moderngl context that draws into it.

    ``handle`` is the glfw window; ``ctx`` its context (``ctx.screen`` is the default
    framebuffer). Close with ``close()``; glfw is terminated with the last window.
    """

    handle: Any
    ctx: Any

    def framebuffer_size(self) -> tuple[int, int]:
        import glfw

        return tuple(glfw.get_framebuffer_size(self.handle))

    def should_close(self) -> bool:
        import glfw

        return bool(glfw.window_should_close(self.handle))

    def swap(self) -> None:
        import glfw

        glfw.swap_buffers(self.handle)

    def close(self) -> None:
        import glfw

        if self.handle is not None:
            glfw.destroy_window(self.handle)
            self.handle = None
            glfw.terminate()


def create_window(
    width: int = 1280,
    height: int = 720,
    title: str = "motionscope",
    visible: bool = True,
    vsync: bool = True,
    samples: int = 4,
) -> Window:
    """Open a glfw window with an OpenGL 3.3 core (forward-compatible, for macOS) context.

    Raises ``ContextError`` when there is no display or glfw cannot create the window.
    """
    import glfw
    import moderngl

    if not glfw.init():
        raise ContextError("cannot initialise glfw: no display? (set DISPLAY, or use the headless path)")
    glfw.window_hint(glfw.CONTEXT_VERSION_MAJOR, 3)
    glfw.window_hint(glfw.CONTEXT_VERSION_MINOR, 3)
    glfw.window_hint(glfw.OPENGL_PROFILE, glfw.OPENGL_CORE_PROFILE)
    glfw.window_hint(glfw.OPENGL_FORWARD_COMPAT, True)
    glfw.window_hint(glfw.VISIBLE, visible)
    glfw.window_hint(glfw.SAMPLES, samples)
    glfw.window_hint(glfw.SCALE_TO_MONITOR, True)
    handle = glfw.create_window(width, height, title, None, None)
    if not handle:
        glfw.terminate()
        raise ContextError("glfw could not create an OpenGL 3.3 core window")
    glfw.make_context_current(handle)
    glfw.swap_interval(1 if vsync else 0)
    ctx = moderngl.create_context(require=GL_VERSION)
    return Window(handle=handle, ctx=ctx)


class OffscreenTarget:
    """A framebuffer to render into without a window.

    Args:
        ctx: moderngl context.
        size: (width, height) in pixels.
        samples: MSAA samples (0 = none). A multisampled target is resolved into a plain one
            by ``read()`` / ``resolve()``; llvmpipe supports up to 4.

    ``fbo`` is what to pass as ``target`` to the renderer.
    """

    def __init__(self, ctx, size: tuple[int, int], samples: int = 4):
        self.ctx = ctx
        self.size = (int(size[0]), int(size[1]))
        if self.size[0] < 1 or self.size[1] < 1:
            raise ValueError(f"framebuffer size must be positive, got {self.size}")
        samples = int(min(samples, ctx.max_samples)) if samples else 0
        self.samples = samples
        self._color = ctx.renderbuffer(self.size, 4, samples=samples)
        self._depth = ctx.depth_renderbuffer(self.size, samples=samples)
        self.fbo = ctx.framebuffer([self._color], self._depth)
        if samples:
            self._resolved_color = ctx.renderbuffer(self.size, 4)
            self._resolved = ctx.framebuffer([self._resolved_color])
        else:
            self._resolved = self.fbo

    def resolve(self):
        """The single-sampled framebuffer holding the latest image."""
        if self.samples:
            self.ctx.copy_framebuffer(self._resolved, self.fbo)
        return self._resolved

    def read(self) -> np.ndarray:
        """(H, W, 3) uint8 RGB, first row at the top of the image."""
        fb = self.resolve()
        data = fb.read(components=3, alignment=1)
        img = np.frombuffer(data, dtype=np.uint8).reshape(self.size[1], self.size[0], 3)
        return np.ascontiguousarray(img[::-1])

    def release(self) -> None:
        for obj in (self.fbo, self._color, self._depth):
            obj.release()
        if self.samples:
            self._resolved.release()
            self._resolved_color.release()
