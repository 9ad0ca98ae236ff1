"""``motionscope view FILE...``: the interactive viewer.

Opens a window (glfw) with the files loaded; a file that cannot be read is reported in the
app, which keeps running. ``--screenshot`` saves a real capture of the window after
``--frames`` frames and exits; with ``--headless`` the same capture is made offscreen, with no
display (how the README's screenshots and CI captures are made).
"""

from __future__ import annotations

import os

from motionscope.cli.common import (UserError, add_body_model_argument, add_window_arguments, body_model_from_args,
                                     log, print_json)


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "view", help="open motion files in the interactive viewer",
        description="Open motion files (BVH, SMPL-X / AMASS / joint .npz, .npy) in the viewer. "
                    "Keys: Space play/pause, Left/Right step, Home/End, F frame the body, "
                    "1-4 camera presets (front, side, top, follow), Ctrl+O open, Ctrl+P screenshot.")
    p.add_argument("files", nargs="*", metavar="FILE", help="motion files to open")
    p.add_argument("--layout", choices=("single", "side-by-side"), default=None,
                   help="one view with every motion, or two views side by side "
                        "(default: side-by-side for exactly two files, else single)")
    add_body_model_argument(p)
    p.add_argument("--play", action="store_true", help="start playing")
    add_window_arguments(p, frames_note="default with --screenshot: 30")
    p.add_argument("--json", action="store_true",
                   help="with --screenshot: print the capture's path, size, the motions shown and "
                        "any load errors as one JSON object")
    p.set_defaults(func=run)


def parse_size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise UserError(f"--size: expected WxH (e.g. 1280x720), got {text!r}") from None
    if not (64 <= w <= 8192 and 64 <= h <= 8192):
        raise UserError(f"--size: {w}x{h} is outside 64..8192 pixels")
    return w, h


def run(args) -> int:
    for path in args.files:
        if not os.path.exists(path):
            raise UserError(f"{path}: no such file")
    if args.screenshot and not args.screenshot.lower().endswith(".png"):
        raise UserError(f"{args.screenshot}: --screenshot writes a PNG; give a .png path")
    if args.headless and not (args.screenshot or args.frames):
        raise UserError("--headless: nothing to show without a window; add --screenshot OUT.png (or --frames N)")
    if args.frames is not None and args.frames < 1:
        raise UserError(f"--frames: must be at least 1, got {args.frames}")
    size = parse_size(args.size)
    layout = args.layout or ("side-by-side" if len(args.files) == 2 else "single")
    body_model = body_model_from_args(args) if args.body_model else None
    frames = args.frames if args.frames is not None else (30 if args.screenshot else None)
    return view(args.files, layout=layout, body_model=body_model, size=size, play=args.play,
                screenshot=args.screenshot, frames=frames, headless=args.headless, as_json=args.json)


def view(files: list[str], layout: str = "single", body_model=None, size=(1600, 900), play: bool = False,
         screenshot: str | None = None, frames: int | None = None, headless: bool = False,
         motions=(), as_json: bool = False) -> int:
    """Open the app on ``files`` (and in-memory ``motions``: (Motion, name) pairs) and run it.

    Used by ``view`` and by ``demo``. Raises ``UserError`` when no window can be opened.
    """
    from motionscope.viewer.ui.app import App

    platform = _platform(size, headless, vsync=screenshot is None)
    app = App(platform, body_model=body_model, layout=layout, persist=not headless)
    try:
        for motion, name in motions:
            app.add_motion(motion, name)
        # Read in the background: the window draws (and says what it is loading) meanwhile.
        app.open_paths_async(list(files))
        if play:
            app.state.playback.playing = True
        if screenshot:
            shape = _capture(app, frames or 30, screenshot)
            if as_json:
                print_json({"screenshot": os.path.abspath(screenshot), "size": [shape[1], shape[0]],
                            "frame": app.state.playback.frame,
                            "motions": [it.path or it.name for it in app.state.items],
                            "errors": [text for text, is_error in app.state.messages if is_error]})
            else:
                print(os.path.abspath(screenshot))
        else:
            app.run(max_frames=frames)
    finally:
        app.close()
    return 0


def _platform(size, headless: bool, vsync: bool):
    from motionscope.viewer.context import ContextError, display_available

    if headless:
        from motionscope.viewer.ui.platform_headless import HeadlessPlatform

        try:
            return HeadlessPlatform(size)
        except ContextError as err:
            raise UserError(str(err)) from None
    from motionscope.viewer.ui.platform_glfw import GlfwPlatform

    if not display_available():
        raise UserError("no display to open a window on (DISPLAY / WAYLAND_DISPLAY unset); "
                        "use 'motionscope render' for images, or 'view --headless --screenshot OUT.png'")
    try:
        return GlfwPlatform(size, vsync=vsync)
    except ContextError as err:
        raise UserError(str(err)) from None


def _capture(app, frames: int, path: str) -> tuple[int, ...]:
    import imageio.v3 as iio

    from motionscope.engine.io._atomic import atomic_output

    app.wait_for_loads()
    for _ in range(max(frames - 1, 0)):
        if not app.step():
            break
    image = app.capture()
    with atomic_output(path) as handle:
        handle.write(iio.imwrite("<bytes>", image, extension=".png"))
    log(f"wrote {path} ({image.shape[1]}x{image.shape[0]})")
    return image.shape
