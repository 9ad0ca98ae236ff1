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
    p = subparsers.add_parser(
        "rate",
        help="rate a study's motions (the blind side-by-side rating screen)",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("store", metavar="STORE", help="rating store (SQLite file)")
    p.add_argument("--rater", default=None, help="sign in as this rater (default: asked on screen)")
    p.add_argument("--study", default=None, help="study name (default: the store's only study)")
    add_body_model_argument(p)
    add_window_arguments(p, frames_default=30)
    p.set_defaults(func=run)


def run(args) -> int:
    from motionscope.cli.study import open_store
    from motionscope.cli.screen import capture, open_platform, window_size
    from motionscope.engine.rating.store import StoreError

    size = window_size(args)
    if args.headless and not args.screenshot:
        raise UserError("--headless needs --screenshot OUT.png (there is no window to rate in)")
    if args.screenshot and not args.screenshot.lower().endswith(".png"):
        raise UserError(f"{args.screenshot}: --screenshot writes a PNG")
    store = open_store(args.store)
    try:
        from motionscope.engine.rating.session import RatingSession
        from motionscope.viewer.ui.screens.registry import open_app

        try:
            session = RatingSession(store, rater=args.rater, study=args.study)
        except StoreError as err:
            raise UserError(str(err)) from None
        if args.rater and not session.signed_in:
            raise UserError(f"{args.store}: {session.message}")
        platform = open_platform(size, args.headless, vsync=args.screenshot is None)
        body = body_model_from_args(args)
        app = open_app("rating", session, platform, body_model=body, persist=not args.headless)
        try:
            if args.screenshot:
                capture(app, args.frames, args.screenshot)
            else:
                app.run()
        finally:
            app.close()
        if session.signed_in:
            log(f"rate: {session.rater} has rated {session.done} of {len(session.assignments)} items")
    finally:
        store.close()
    return 0
