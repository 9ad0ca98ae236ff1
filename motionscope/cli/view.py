"""``motionscope view FILE...``: the interactive viewer.

Opens a window (glfw) with the files loaded; a file that cannot be read is reported in the
app, which keeps running. ``--screenshot`` saves a real capture of the window after
``--frames`` frames and exits; with ``--headless`` the same capture is made offscreen, with no
display (how the README's screenshots and CI captures are made).
"""

from __future__ import annotations

import os

from motionscope.cli.common import (
    UserError,
    add_body_model_argument,
    add_bvh_arguments,
    add_window_arguments,
    body_model_from_args,
    bvh_options,
    print_json,
)
from motionscope.cli.screen import capture, check_capture_args, open_platform, window_size
from motionscope.viewer.options import LAYOUTS


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "view",
        help="open motion files in the interactive viewer",
        description="Open motion files (BVH, SMPL-X / AMASS / joint .npz, .npy) in the viewer. "
        "Keys: Space play/pause, Left/Right step, Home/End, F frame the body, "
        "1-4 camera presets (front, side, top, follow), Ctrl+O open, Ctrl+P screenshot.",
    )
    p.add_argument("files", nargs="*", metavar="FILE", help="motion files to open")
    p.add_argument(
        "--layout",
        choices=LAYOUTS,
        default=None,
        help="one view with every motion, or two views side by side "
        "(default: side-by-side for exactly two files, else single)",
    )
    add_bvh_arguments(p)
    add_body_model_argument(p)
    p.add_argument("--play", action="store_true", help="start playing")
    add_window_arguments(p, frames_note="default with --screenshot: 30")
    p.add_argument(
        "--json",
        action="store_true",
        help="with --screenshot: print the capture's path, size, the motions shown and "
        "any load errors as one JSON object",
    )
    p.set_defaults(func=run)


def run(args) -> int:
    for path in args.files:
        if not os.path.exists(path):
            raise UserError(f"{path}: no such file")
    check_capture_args(args)
    size = window_size(args)
    layout = args.layout or ("side-by-side" if len(args.files) == 2 else "single")
    body_model = body_model_from_args(args) if args.body_model else None
    frames = args.frames if args.frames is not None else (30 if args.screenshot else None)
    return view(
        args.files,
        layout=layout,
        body_model=body_model,
        size=size,
        play=args.play,
        screenshot=args.screenshot,
        frames=frames,
        headless=args.headless,
        as_json=args.json,
        load_options=bvh_options(args),
    )


def view(
    files: list[str],
    layout: str = "single",
    body_model=None,
    size=(1600, 900),
    play: bool = False,
    screenshot: str | None = None,
    frames: int | None = None,
    headless: bool = False,
    motions=(),
    as_json: bool = False,
    load_options: dict | None = None,
) -> int:
    """Open the app on ``files`` (and in-memory ``motions``: (Motion, name) pairs) and run it.

    ``load_options``: ``load_motion`` keywords for the files (``bvh_options``). Used by ``view``
    and by ``demo``. Raises ``UserError`` when no window can be opened.
    """
    from motionscope.viewer.ui.app import App

    platform = open_platform(size, headless, vsync=screenshot is None)
    app = App(platform, body_model=body_model, layout=layout, persist=not headless, load_options=load_options)
    if files:
        from motionscope.cli import STARTED

        app.report_first_frame_since = STARTED
    try:
        for motion, name in motions:
            app.add_motion(motion, name)
        # Read in the background: the window draws (and says what it is loading) meanwhile.
        app.open_paths_async(list(files))
        if play:
            app.state.playback.playing = True
        if screenshot:
            shape = capture(app, frames or 30, screenshot)
            errors = [text for text, is_error in app.state.messages if is_error]
            if as_json:
                print_json(
                    {
                        "screenshot": os.path.abspath(screenshot),
                        "size": [shape[1], shape[0]],
                        "frame": app.state.playback.frame,
                        "motions": [it.path or it.name for it in app.state.items],
                        "errors": errors,
                    }
                )
            else:
                print(os.path.abspath(screenshot))
            if errors:  # the capture shows the error; the exit status says it, as for any bad input
                return 2
        else:
            app.run(max_frames=frames)
    finally:
        app.close()
    return 0
