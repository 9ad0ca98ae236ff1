"""``motionscope export FILE --to joints|params|smplx85 --out OUT.npz``: convert a motion file.

- ``joints``: npz with ``joints`` (T, J, 3) metres, ``joint_ids`` (J,), ``fps``. From SMPL-X
  parameters the 55 joints come from the body model (the default body, or ``--body-model``);
  a joint file (BVH, .npy, ...) is re-saved with its own joints.
- ``params``: the SMPL-X parameter npz (``motionscope.engine.io`` documents it). A joint-only
  input has no parameters: fit them with ``motionscope fit``.
- ``smplx85``: npz with ``smplx85`` (T, 85) float32 in the MotionMillion layout
  ([0:3] global_orient, [3:66] body_pose, [66:72] zeros, [72:75] transl, [75:85] betas) and
  ``fps`` (+ ``meta_json``). Needs SMPL-X parameters.

``--out X.npy`` writes the bare array instead, for a user's own tools: (T, J, 3) joints
(metres) or (T, 85) smplx85; a .npy keeps no fps or joint ids (stderr says so). Outputs are
written atomically (a temporary file in the same folder, then renamed), with the user's umask.
"""

from __future__ import annotations

import argparse

from motionscope.cli.common import (
    UserError,
    add_body_model_argument,
    add_input_arguments,
    body_model_from_args,
    log,
    print_json,
    read_input,
)

TARGETS = ("joints", "params", "smplx85")


def run(args: argparse.Namespace) -> int:
    from motionscope.engine.io import write_joints_npz, write_params_npz, write_smplx85_npz
    from motionscope.engine.motion import MotionError

    # A named body model is loaded up front (AMASS files use its pelvis); the default body
    # only when joints must be computed from parameters.
    body_model = body_model_from_args(args) if args.body_model else None
    motion = read_input(args, body_model)
    src = args.file
    if not motion.has_params and args.to != "joints":
        raise UserError(
            f"{src}: holds joints only, no SMPL-X parameters; to get {args.to} fit them "
            f"first: motionscope fit {src} --out FITTED.npz"
        )
    try:
        if args.out.lower().endswith(".npy"):
            return _write_bare_array(args, motion, body_model)
        if args.to == "joints":
            if motion.has_params:
                if body_model is None:
                    body_model = body_model_from_args(args)
                    if motion.meta.get("format") == "amass":  # its Z-up rotation uses this body's pelvis
                        motion = read_input(args, body_model)
                log(
                    f"{src}: computing 55 joints for {motion.num_frames} frames with body model "
                    f"{getattr(body_model, 'source', '<body model>')}"
                )
                out_motion = motion.with_joints(body_model)
            else:
                out_motion = motion
            write_joints_npz(out_motion, args.out)
        elif args.to == "params":
            write_params_npz(motion, args.out)
        else:
            write_smplx85_npz(motion, args.out)
    except MotionError as err:
        raise UserError(str(err)) from None
    result = {"file": src, "to": args.to, "out": args.out, "frames": motion.num_frames, "fps": float(motion.fps)}
    if args.to == "joints":
        result["joints"] = int(out_motion.joints.shape[1])
    if args.json:
        print_json(result)
    else:
        print(args.out)
    return 0


def _write_bare_array(args, motion, body_model) -> int:
    """``--out X.npy``: the bare array a user's own tools read with ``np.load``: (T, J, 3)
    joints (metres) or (T, 85) smplx85. A .npy holds one array, so fps and joint ids are not
    in it (said on stderr); parameters have no single array (exit 2: use .npz)."""
    import io

    import numpy as np

    from motionscope.engine.io import atomic_output

    if args.to == "params":
        raise UserError(
            f"{args.out}: SMPL-X parameters are several arrays; a .npy holds one (write .npz, "
            "or --to smplx85 for one (T, 85) array)"
        )
    if args.to == "joints":
        if motion.has_params:
            body_model = body_model or body_model_from_args(args)
            motion = motion.with_joints(body_model)
        array = np.asarray(motion.joints, np.float32)
        what = f"({array.shape[0]}, {array.shape[1]}, 3) joints in metres, SMPL-X ids {list(motion.joint_ids)[:4]}..."
    else:
        array = np.asarray(motion.to_smplx85(), np.float32)
        what = f"({array.shape[0]}, 85) smplx85"
    buffer = io.BytesIO()
    np.save(buffer, array)
    with atomic_output(args.out) as handle:
        handle.write(buffer.getvalue())
    log(
        f"{args.out}: the bare {what} array at {motion.fps:g} fps (a .npy keeps no fps or joint ids; "
        "write .npz to keep them)"
    )
    if args.json:
        print_json(
            {
                "file": args.file,
                "to": args.to,
                "out": args.out,
                "frames": int(array.shape[0]),
                "fps": float(motion.fps),
                "shape": list(array.shape),
            }
        )
    else:
        print(args.out)
    return 0


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "export",
        help="convert a motion file to joints, SMPL-X parameters or smplx85",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_input_arguments(parser)
    parser.add_argument("--to", required=True, choices=TARGETS, help="what to write")
    parser.add_argument("--out", required=True, metavar="OUT.npz", help="output file (.npz)")
    add_body_model_argument(parser)
    parser.add_argument("--json", action="store_true", help="print the result as one JSON object")
    parser.set_defaults(func=run)
