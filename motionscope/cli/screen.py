"""Running an app screen from a command: the window (or headless) platform, the
``--screenshot`` / ``--frames`` / ``--headless`` checks, and the capture.

``view``, ``debug-fit``, ``scrub-tokens``, ``rate`` and ``align --view`` all open the app
through ``open_platform`` and capture it with ``capture``. Not a subcommand.
"""

from __future__ import annotations

import os

from motionscope.cli.common import MIN_WINDOW_SIZE, UserError, log, parse_size


def window_size(args) -> tuple[int, int]:
    """``args.size`` as a window size."""
    return parse_size(args.size, minimum=MIN_WINDOW_SIZE)


def check_capture_args(args) -> None:
    """The shared rules of ``add_window_arguments``' options (a bad combination exits 2)."""
    if args.screenshot and not args.screenshot.lower().endswith(".png"):
        raise UserError(f"{args.screenshot}: --screenshot writes a PNG; give a .png path")
    if args.headless and not (args.screenshot or args.frames):
        raise UserError("--headless: nothing to show without a window; add --screenshot OUT.png (or --frames N)")
    if args.frames is not None and args.frames < 1:
        raise UserError(f"--frames: must be at least 1, got {args.frames}")


def open_platform(size: tuple[int, int], headless: bool, vsync: bool = True):
    """A ``HeadlessPlatform`` (offscreen, no display needed) or a glfw window of ``size``;
    no display or no GL context is a ``UserError`` that says what to do instead."""
    from motionscope.viewer.context import ContextError, display_available

    if headless:
        from motionscope.viewer.ui.platform_headless import HeadlessPlatform

        try:
            return HeadlessPlatform(size)
        except ContextError as err:
            raise UserError(str(err)) from None
    from motionscope.viewer.ui.platform_glfw import GlfwPlatform

    if not display_available():
        raise UserError(
            "no display to open a window on (DISPLAY / WAYLAND_DISPLAY unset); "
            "use --headless --screenshot OUT.png for a capture (or 'motionscope render' for images)"
        )
    try:
        return GlfwPlatform(size, vsync=vsync)
    except ContextError as err:
        raise UserError(str(err)) from None


def capture(app, frames: int, path: str) -> tuple[int, ...]:
    """Wait for the app's loads, run ``frames`` frames and write the last one to ``path`` (PNG,
    atomically). Returns the image's shape."""
    import imageio.v3 as iio

    from motionscope.engine.io import atomic_output

    app.wait_for_loads()
    for _ in range(max(frames - 1, 0)):
        if not app.step():
            break
    image = app.capture()
    with atomic_output(path) as handle:
        handle.write(iio.imwrite("<bytes>", image, extension=".png"))
    log(f"wrote {path} ({image.shape[1]}x{image.shape[0]})")
    return image.shape


def run_screen(panel, args, layout: str, body_model=None, before_capture=None) -> int:
    """Open the app with ``panel`` (a screen) and run it, or capture it (``args.screenshot``)."""
    from motionscope.viewer.ui.app import App

    platform = open_platform(window_size(args), args.headless, vsync=args.screenshot is None)
    app = App(platform, body_model=body_model, layout=layout, panels=[panel], persist=not args.headless)
    try:
        app.step()
        app.step()
        if getattr(args, "frame", 0):
            app.state.playback.seek_frame(args.frame)
        if args.screenshot:
            if before_capture is not None:
                before_capture()
            capture(app, args.frames or 10, args.screenshot)
            print(os.path.abspath(args.screenshot))
        else:
            app.run(max_frames=args.frames)
    finally:
        app.close()
    return 0
