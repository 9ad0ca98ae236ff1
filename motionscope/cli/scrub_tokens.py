"""``motionscope scrub-tokens``: the live token scrubber.

    motionscope scrub-tokens walk.npz                        # encode with the shipped demo checkpoint
    motionscope scrub-tokens walk.tokens.npz --checkpoint my.pt
    motionscope scrub-tokens walk.npz --splice jump.npz     # a second motion to splice tokens from

A joints-only input (BVH, joint npz) is first fitted to SMPL-X parameters with the default
recipe (the tokenizer reads parameters). ``--headless --screenshot OUT.png`` captures offscreen.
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
    log,
)


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "scrub-tokens",
        help="edit a motion's tokens and watch the decoded motion (the token scrubber)",
        description="Show a motion's FSQ tokens along the timeline, edit them (set ids, nudge a digit, "
        "copy-paste, splice from a second motion) and see the decoded motion update live, "
        "with its reconstruction error per frame; save the edited tokens and decoded motion.",
    )
    p.add_argument("input", metavar="FILE", help="a motion (SMPL-X npz, BVH, joints) or a token file (.npz)")
    p.add_argument(
        "--checkpoint", metavar="CKPT", default=None, help="tokenizer checkpoint (default: the shipped demo checkpoint)"
    )
    p.add_argument("--splice", metavar="FILE", default=None, help="a second motion (or token file) to splice from")
    p.add_argument("--frame", type=int, default=0, metavar="F", help="frame to show first")
    add_body_model_argument(p)
    add_bvh_arguments(p)
    add_window_arguments(p)
    p.set_defaults(func=run)


def read_input(path: str, tokenizer, body_model, options: dict | None = None):
    """(motion, tokens): exactly one of them set. Token files are told apart by their format key;
    ``options``: ``load_motion``'s BVH keywords (``common.bvh_options``)."""
    import numpy as np

    from motionscope.engine.io import load_motion, npz_tag
    from motionscope.engine.tokenizer.codec import TOKENS_FORMAT, TokenFileError, load_tokens

    if not os.path.exists(path):
        raise UserError(f"{path}: no such file")
    if path.endswith(".npz"):
        try:
            with np.load(path, allow_pickle=False) as z:
                is_tokens = npz_tag(z) == TOKENS_FORMAT
        except Exception:  # noqa: BLE001 - let the motion loader say what is wrong
            is_tokens = False
        if is_tokens:
            try:
                tokens = load_tokens(path)
            except TokenFileError as err:
                raise UserError(str(err)) from None
            if tuple(tokens.levels) != tuple(tokenizer.model.config.levels):
                raise UserError(
                    f"{path}: FSQ levels {list(tokens.levels)} do not match the checkpoint's "
                    f"{list(tokenizer.model.config.levels)}"
                )
            if tokens.checkpoint_id != tokenizer.ckpt.id:
                log(
                    f"warning: {path} was written by checkpoint {tokens.checkpoint_id}, decoding with {tokenizer.ckpt.id}"
                )
            return None, tokens
    try:
        motion = load_motion(path, body_model=body_model, **(options or {}))
    except (OSError, ValueError) as err:
        raise UserError(str(err) if str(err).startswith(path) else f"{path}: {err}") from None
    if not motion.has_params:
        from motionscope.engine.fitting import fit_joints

        log(f"{path}: joints only; fitting SMPL-X parameters (default recipe) first")
        result = fit_joints(motion.joints, motion.joint_ids, motion.fps, body_model)
        motion = result.to_motion(dict(motion.meta))
    return motion, None


def run(args) -> int:
    from motionscope.cli.screen import check_capture_args, run_screen, window_size
    from motionscope.cli.tokenizer import load_checkpoint_arg
    from motionscope.engine.tokenizer.codec import MotionTokenizer

    check_capture_args(args)
    window_size(args)
    body = body_model_from_args(args)
    tokenizer = MotionTokenizer(load_checkpoint_arg(args.checkpoint))
    options = bvh_options(args)
    motion, tokens = read_input(args.input, tokenizer, body, options)
    second = None
    if args.splice:
        m2, t2 = read_input(args.splice, tokenizer, body, options)
        second = t2 if t2 is not None else m2
    from motionscope.engine.token_session import TokenSession
    from motionscope.viewer.ui.screens.registry import get

    name = os.path.basename(args.input).split(".")[0]
    try:
        session = TokenSession(
            tokenizer, body, motion=motion, tokens=tokens, second=second, name=name, source=args.input
        )
    except ValueError as err:
        raise UserError(f"{args.input}: {err}") from None
    screen = get("token-scrubber")
    return run_screen(screen.panel(session), args, layout=screen.layout_for(session), body_model=body)
