"""``motionscope debug-fit``: the fit debugger.

    motionscope debug-fit out/walk.npz                    # a result of `fit --history` (its history beside it)
    motionscope debug-fit out/paper/walk.npz out/default/walk.npz    # two recipes side by side
    motionscope debug-fit --joints walk.bvh --recipe both  # fit now, on a worker thread, and watch
    motionscope debug-fit                                  # pick a joints file in the app and fit it there

``--headless --screenshot OUT.png`` captures the screen offscreen (a live fit is waited for).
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
)
from motionscope.cli.screen import check_capture_args, run_screen, window_size


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "debug-fit",
        help="inspect a joints -> SMPL-X fit iteration by iteration (the fit debugger)",
        description="Open fit results with their histories (from 'motionscope fit --history'), or fit a "
        "joints file live, in the fit debugger: target vs predicted joints with error vectors, "
        "iteration slider, loss curves, per-joint and per-frame errors.",
    )
    p.add_argument(
        "results",
        nargs="*",
        metavar="RESULT.npz",
        help="one or two fit results (or .history.npz files); two are shown side by side",
    )
    p.add_argument("--joints", metavar="FILE", help="fit this joints file (npz/npy/BVH) in the app instead")
    p.add_argument(
        "--recipe",
        choices=("default", "paper", "both"),
        default="both",
        help="with --joints: which recipe(s) to run (default: both, side by side)",
    )
    p.add_argument(
        "--iterations",
        type=int,
        default=None,
        metavar="N",
        help="with --joints: iteration budget (default: each recipe's own)",
    )
    p.add_argument(
        "--lowpass",
        type=float,
        default=None,
        metavar="HZ",
        help="with --joints: low-pass the joints at HZ before fitting, as 'motionscope fit "
        "--lowpass' does (the targets shown are the filtered ones)",
    )
    p.add_argument(
        "--fit-bones",
        action="store_true",
        help="with --joints: the default recipe also fits bone lengths, as 'motionscope fit "
        "--fit-bones' does (for BVH); the paper recipe's run, if any, does not",
    )
    p.add_argument("--frame", type=int, default=0, metavar="F", help="frame to show first")
    add_bvh_arguments(p)
    add_body_model_argument(p)
    add_window_arguments(p)
    p.set_defaults(func=run)


def run(args) -> int:
    if args.results and args.joints:
        raise UserError("debug-fit: give fit results (RESULT.npz) or --joints FILE, not both")
    if len(args.results) > 2:
        raise UserError(f"debug-fit: at most two results side by side, got {len(args.results)}")
    for path in args.results + ([args.joints] if args.joints else []):
        if not os.path.exists(path):
            raise UserError(f"{path}: no such file")
    if args.lowpass is not None and not (args.joints and args.lowpass > 0):
        raise UserError("--lowpass: needs --joints FILE and a positive frequency in Hz")
    if args.fit_bones and not args.joints:
        raise UserError("--fit-bones: needs --joints FILE (a fit made now)")
    if args.fit_bones and args.recipe == "paper":
        raise UserError("--fit-bones: only the default recipe fits bone lengths (use --recipe default or both)")
    check_capture_args(args)
    window_size(args)  # a bad --size exits before any fitting starts
    from motionscope.viewer.ui.screens.fit_debugger import FitDebugger, panel

    body = None
    if args.joints:
        from motionscope.engine.io import load_motion

        body = body_model_from_args(args)
        try:
            motion = load_motion(args.joints, body_model=body, **bvh_options(args))
        except (OSError, ValueError) as err:
            raise UserError(str(err) if str(err).startswith(args.joints) else f"{args.joints}: {err}") from None
        recipes = ("paper", "default") if args.recipe == "both" else (args.recipe,)
        overrides = {"iterations": args.iterations} if args.iterations else {}
        try:
            debugger = FitDebugger.start(
                motion, body, recipes, lowpass_hz=args.lowpass, fit_bones=args.fit_bones, **overrides
            )
        except ValueError as err:  # e.g. a cut-off above half the file's frame rate
            raise UserError(f"{args.joints}: {err}") from None
    else:
        body = None if not args.body_model else body_model_from_args(args)
        try:
            debugger = FitDebugger.from_files(args.results)
        except ValueError as err:
            raise UserError(str(err)) from None
    try:
        return run_screen(
            panel(debugger),
            args,
            layout=debugger.layout,
            body_model=body,
            before_capture=lambda: [r.wait() for r in debugger.runs],
        )
    finally:
        debugger.stop()
