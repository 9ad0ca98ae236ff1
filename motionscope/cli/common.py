"""Helpers every subcommand shares: user-facing errors, stderr logging, JSON output."""

from __future__ import annotations

import json
import os
import sys
from typing import Any


class UserError(Exception):
    """Bad usage or bad input. The CLI prints the message on one line and exits with 2.

    The message must name the file (or argument) and the problem.
    """


def log(message: str) -> None:
    """Write one log line to stderr (stdout is reserved for results)."""
    print(message, file=sys.stderr, flush=True)


def print_json(obj: Any) -> None:
    """Print one JSON object on one line of stdout."""
    print(json.dumps(obj, sort_keys=False, default=_json_default), flush=True)


def _json_default(value: Any) -> Any:
    try:
        import numpy as np

        if isinstance(value, np.generic):
            return value.item()
        if isinstance(value, np.ndarray):
            return value.tolist()
    except ImportError:  # pragma: no cover - numpy is a hard dependency
        pass
    if hasattr(value, "__fspath__"):
        return str(value)
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def add_body_model_argument(parser) -> None:
    """Add ``--body-model PATH`` to an argparse parser (value: a path or None).

    Resolve it with ``motionscope.defaults.load_body_model(args.body_model)``: None means
    the generated procedural default body.
    """
    parser.add_argument(
        "--body-model",
        metavar="PATH",
        default=None,
        help="SMPL-X model file (.npz, e.g. the licensed SMPLX_NEUTRAL.npz) or a folder holding "
        "SMPLX_NEUTRAL.npz; default: the generated procedural body (cached in "
        "$MOTIONSCOPE_CACHE or ~/.cache/motionscope)",
    )


def load_body(path=None, **kwargs):
    """``motionscope.defaults.load_body_model(path)`` (None: the default body) for a command:
    a missing or malformed file becomes a ``UserError`` naming the file and the problem.
    kwargs go to ``BodyModel`` (``num_betas``, ``dtype``...)."""
    from motionscope.defaults import load_body_model
    from motionscope.engine.body_model import BodyModelError

    try:
        return load_body_model(path, **kwargs)
    except BodyModelError as err:
        raise UserError(str(err)) from None


def body_model_from_args(args, **kwargs):
    """The ``BodyModel`` named by ``args.body_model`` (None: the default body); see ``load_body``."""
    return load_body(getattr(args, "body_model", None), **kwargs)


def add_input_arguments(parser) -> None:
    """``FILE``, ``--fps``, ``--input-format`` and the BVH options (``add_bvh_arguments``): how
    every command that reads one motion file takes it (read it with ``read_input``)."""
    from motionscope.engine.io.formats import INPUT_FORMATS

    parser.add_argument(
        "file",
        metavar="FILE",
        help="motion file: .npz (SMPL-X parameters, AMASS, joints, smplx85), .npy joints (T, J, 3), or .bvh",
    )
    parser.add_argument(
        "--fps",
        type=float,
        default=None,
        help="frame rate of the input; overrides the file's (needed for joint "
        "arrays that carry none; HumanML3D 22-joint files default to 20)",
    )
    parser.add_argument(
        "--input-format",
        choices=INPUT_FORMATS,
        default="auto",
        help="input format (default: decided by the file's content)",
    )
    add_bvh_arguments(parser)


def add_bvh_arguments(parser) -> None:
    """``--bvh-scale``, ``--joint-map``, ``--keep-tpose``: how a BVH is read, for every command
    that reads motion files (pass ``bvh_options(args)`` to ``load_motion``)."""
    from motionscope.engine.io.formats import CMU_SCALE

    group = parser.add_argument_group("BVH input")
    group.add_argument(
        "--bvh-scale",
        type=float,
        default=None,
        metavar="M",
        help="BVH length unit in metres (default: detected from the skeleton's size: metres, "
        f"CMU units = {CMU_SCALE}, centimetres = 0.01 or millimetres = 0.001)",
    )
    group.add_argument(
        "--joint-map",
        metavar="FILE",
        default=None,
        help="JSON object from BVH joint names to SMPL-X joint names, e.g. "
        '{"Hips": "pelvis", "LeftUpLeg": "left_hip"}, for a rig motionscope does not know '
        "(known: CMU, Character Creator CC_Base_*, Mixamo-style names)",
    )
    group.add_argument(
        "--keep-tpose",
        action="store_true",
        help="keep a T-pose added before the take (detected and dropped by default)",
    )


def bvh_options(args) -> dict:
    """``load_motion``'s BVH keywords from ``add_bvh_arguments``' values (the joint map read
    and checked here: a bad one is a ``UserError`` naming the map and the problem)."""
    from motionscope.engine.io.rigs import JointMapError, read_joint_map

    scale = getattr(args, "bvh_scale", None)
    if scale is not None and not scale > 0:
        raise UserError(f"--bvh-scale: BVH scale must be a positive number of metres per unit, got {scale}")
    joint_map = None
    if getattr(args, "joint_map", None) is not None:
        try:
            joint_map = read_joint_map(args.joint_map)
        except JointMapError as err:
            raise UserError(f"--joint-map {err}") from None
    return {"bvh_scale": scale, "joint_map": joint_map, "keep_tpose": bool(getattr(args, "keep_tpose", False))}


def read_input(args, body_model=None):
    """``load_motion`` with ``add_input_arguments``' values; bad input becomes a one-line UserError."""
    from motionscope.engine.io import load_motion
    from motionscope.engine.motion import MotionError

    options = bvh_options(args)
    try:
        return load_motion(args.file, fps=args.fps, input_format=args.input_format, body_model=body_model, **options)
    except MotionError as err:
        raise UserError(str(err)) from None


#: Smallest window the app lays out in (its panels need room); renders may be smaller.
MIN_WINDOW_SIZE = 64


def parse_size(text: str, option: str = "--size", minimum: int = 16) -> tuple[int, int]:
    """'WxH' -> (W, H), each within ``minimum``..8192 pixels; else a ``UserError``."""
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise UserError(f"{option}: expected WIDTHxHEIGHT such as 1280x720, got {text!r}") from None
    if not (minimum <= w <= 8192 and minimum <= h <= 8192):
        raise UserError(f"{option}: width and height must be between {minimum} and 8192, got {text!r}")
    return w, h


def add_window_arguments(parser, frames_default: int | None = None, frames_note: str = "") -> None:
    """The options every app command shares: ``--size``, ``--screenshot``, ``--frames``,
    ``--headless`` (a capture without a display is how tests and READMEs get real screenshots)."""
    parser.add_argument("--size", default="1600x900", metavar="WxH", help="window size (default 1600x900)")
    parser.add_argument("--screenshot", metavar="OUT.png", help="save a capture after --frames frames and exit")
    frames_help = "run N frames, then exit" + (
        f" (default {frames_default})" if frames_default is not None else f" ({frames_note})" if frames_note else ""
    )
    parser.add_argument("--frames", type=int, default=frames_default, metavar="N", help=frames_help)
    parser.add_argument(
        "--headless", action="store_true", help="render offscreen (no display needed); use with --screenshot"
    )


#: Work (frames) from which a fit or forward kinematics may use more than one thread.
LARGE_INPUT_FRAMES = 5000


def add_threads_argument(parser) -> None:
    """``--threads N``: torch's CPU threads (see ``use_threads`` for the default)."""
    parser.add_argument(
        "--threads",
        type=int,
        default=None,
        metavar="N",
        help="torch CPU threads (default: 1, or for large inputs the cores left idle by "
        "the machine's load; torch's own default, every core, runs many times slower "
        "on a busy machine)",
    )


def default_threads(frames: int | None = None) -> int:
    """1 thread for inputs under ``LARGE_INPUT_FRAMES`` frames; above, the cores the 1-minute
    load average leaves idle (at least 1).

    On this project's 2-core machine, with other jobs running, 2 threads made a 160-frame fit
    14 times slower than 1 and a 2,752-frame fit 2.9 times slower (benchmarks/bench_threads.py):
    threads that wait for a busy core spin and stall each other. One thread is never far
    from the best on a small input; a large one gains from cores that are really free."""
    if frames is None or frames < LARGE_INPUT_FRAMES:
        return 1
    cores = os.cpu_count() or 1
    try:
        busy = os.getloadavg()[0]
    except OSError:  # no load average on this platform
        busy = 0.0
    return max(1, min(cores, int(cores - busy + 0.5)))


def use_threads(args, frames: int | None = None) -> int:
    """Set torch's CPU threads from ``args.threads`` (or ``default_threads(frames)``); returns it."""
    import torch

    n = getattr(args, "threads", None)
    if n is not None and n < 1:
        raise UserError(f"--threads: must be at least 1, got {n}")
    n = n or default_threads(frames)
    if torch.get_num_threads() != n:
        torch.set_num_threads(n)
    return n
