"""``motionscope rate STORE [--rater NAME]``: the rating screen for a human evaluator.

Opens the app with the rating panel: sign in (or ``--rater``), continue at the first item not
yet rated, rate both motions of each prompt (rubric labels and a 1-10 score; optional
preference), submit -- each rating is committed to STORE before the next item shows. The
motions are named A and B only (blind). Keys are listed in the panel (A/B, Up/Down, -/=, P,
Enter, PgUp/PgDn, R, ",", ".", V, 1-4, Space). ``--headless --screenshot OUT.png`` renders the
screen offscreen after ``--frames`` frames, for docs and checks.
"""

from __future__ import annotations

import argparse

from motionscope.cli.common import UserError, add_body_model_argument, add_window_arguments, body_model_from_args, log


def register(subparsers) -> None:
    p = subparsers.add_parser("rate", help="rate a study's motions (the blind side-by-side rating screen)",
                              description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("store", metavar="STORE", help="rating store (SQLite file)")
    p.add_argument("--rater", default=None, help="sign in as this rater (default: asked on screen)")
    p.add_argument("--study", default=None, help="study name (default: the store's only study)")
    add_body_model_argument(p)
    add_window_arguments(p, frames_default=30)
    p.set_defaults(func=run)


def run(args) -> int:
    from motionscope.cli.study import open_store
    from motionscope.cli.view import parse_size
    from motionscope.engine.rating.store import StoreError

    size = parse_size(args.size)
    if args.headless and not args.screenshot:
        raise UserError("--headless needs --screenshot OUT.png (there is no window to rate in)")
    if args.screenshot and not args.screenshot.lower().endswith(".png"):
        raise UserError(f"{args.screenshot}: --screenshot writes a PNG")
    store = open_store(args.store)
    try:
        from motionscope.viewer.ui.app import App
        from motionscope.viewer.ui.rating_screen import RatingSession, rating_panel

        try:
            session = RatingSession(store, rater=args.rater, study=args.study)
        except StoreError as err:
            raise UserError(str(err)) from None
        if args.rater and not session.signed_in:
            raise UserError(f"{args.store}: {session.message}")
        platform = _platform(size, args.headless)
        body = body_model_from_args(args)
        app = App(platform, body_model=body, panels=[rating_panel(session)], layout="side-by-side",
                  persist=not args.headless)
        try:
            if args.screenshot:
                import imageio.v3 as iio

                from motionscope.engine.io._atomic import atomic_output

                for _ in range(max(args.frames - 1, 0)):
                    app.step()
                image = app.capture()
                with atomic_output(args.screenshot) as handle:
                    handle.write(iio.imwrite("<bytes>", image, extension=".png"))
                log(f"wrote {args.screenshot} ({image.shape[1]}x{image.shape[0]})")
            else:
                app.run()
        finally:
            app.close()
        if session.signed_in:
            log(f"rate: {session.rater} has rated {session.done} of {len(session.assignments)} items")
    finally:
        store.close()
    return 0


def _platform(size, headless: bool):
    if headless:
        from motionscope.viewer.ui.platform_headless import HeadlessPlatform

        return HeadlessPlatform(size)
    from motionscope.viewer.context import ContextError, display_available
    from motionscope.viewer.ui.platform_glfw import GlfwPlatform

    if not display_available():
        raise UserError("no display to open a window on; rate in a desktop session "
                        "(or use --headless --screenshot OUT.png to check the screen)")
    try:
        return GlfwPlatform(size)
    except ContextError as err:
        raise UserError(str(err)) from None
