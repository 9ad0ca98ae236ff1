"""``motionscope tokenizer``: train, evaluate and use the FSQ motion tokenizer.

    motionscope tokenizer train --data DIR... --out CKPT [--preset paper|demo] [--recipe motionscope|paper]
                                [--loss global|local|local+global] [--root rot6d|velocity|heading|absolute]
                                [--steps N] [--batch B] [--crop F] [--seed S] [--eval-data DIR...]
                                [--device auto|cpu|cuda]
    motionscope tokenizer eval [CKPT] --data DIR... [--split all|heldout] [--window F] [--json]
    motionscope tokenizer encode MOTION --out TOKENS [--checkpoint CKPT]
    motionscope tokenizer decode TOKENS --out MOTION [--checkpoint CKPT]

``eval``, ``encode`` and ``decode`` use the demo checkpoint shipped in the package
(``motionscope/data/tokenizer_demo.pt``) when none is named. How it was made (``DEMO_RECIPE``;
the README's tokenizer section names the held-out takes and gives its numbers):

    motionscope procedural --out PROC --n 1000 --seed 0
    motionscope fit CMU_BVH --out CMU --fit-bones --pose-prior 1e-3   # 61 CMU takes, 7 then moved to CMU_HELD
    motionscope tokenizer train --data PROC CMU --data-weights 3 1 --holdout 0 --eval-data CMU_HELD \
        --out tokenizer_demo.pt --preset demo --steps 16000 --threads 1

(preset demo: widths 64/128/256, 1,373,786 parameters; 16000 steps of 16 crops x 64 frames, a
quarter of them from the CMU fits; recipe motionscope: root rot6d, crops at random headings,
rotation std floor 0.1, loss local+global + root velocity (0.25) + latent-range penalty (0.1);
AdamW lr 1e-3, warm-up then cosine; seed 0; about an hour on one thread of a busy 2-core CPU).
With the same thread count on the same machine type the run is bit-for-bit reproducible.
``eval`` reports whole clips (flat keys) and ``--window``-frame windows each put back at its
true start position and heading (``"windowed"``; ``engine/tokenizer/evaluation.py``).
Multi-process training:
``torchrun --nproc_per_node N -m motionscope tokenizer train ...`` (``engine/tokenizer/distributed.py``).
Metric definitions: ``engine/tokenizer/metrics.py``; token file format: ``engine/tokenizer/codec.py``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from motionscope.cli.common import UserError, add_threads_argument, body_model_from_args, log, print_json

DEMO_CHECKPOINT = Path(__file__).resolve().parent.parent / "data" / "tokenizer_demo.pt"

#: How the shipped demo checkpoint was made (README, tokenizer section, has the folder set-up).
DEMO_RECIPE = (
    "motionscope procedural --out PROC --n 1000 --seed 0 && "
    "motionscope fit CMU_BVH --out CMU --fit-bones --pose-prior 1e-3 && "
    "motionscope tokenizer train --data PROC CMU --data-weights 3 1 --holdout 0 --eval-data CMU_HELD "
    "--out tokenizer_demo.pt --preset demo --steps 16000 --threads 1"
)


def load_checkpoint_arg(path):
    from motionscope.engine.tokenizer.checkpoint import CheckpointError, load_checkpoint

    path = path or DEMO_CHECKPOINT
    try:
        return load_checkpoint(path)
    except CheckpointError as err:
        hint = (
            " (the shipped demo checkpoint is missing: reinstall motionscope)" if Path(path) == DEMO_CHECKPOINT else ""
        )
        raise UserError(f"{err}{hint}") from None


def _threads(args) -> None:
    from motionscope.cli.common import LARGE_INPUT_FRAMES, use_threads

    # training is large work; the other actions run a clip or a few at a time
    use_threads(args, LARGE_INPUT_FRAMES if getattr(args, "tokenizer_command", None) == "train" else None)


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "tokenizer",
        help="train, evaluate and use the FSQ motion tokenizer",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = parser.add_subparsers(dest="tokenizer_command", metavar="ACTION")
    parser.set_defaults(func=lambda a: (parser.print_help(sys.stderr), 2)[1])

    common = argparse.ArgumentParser(add_help=False)
    common.add_argument(
        "--body-model",
        default=None,
        metavar="NPZ",
        help="SMPL-X .npz for forward kinematics (default: the procedural default body)",
    )
    add_threads_argument(common)

    t = sub.add_parser(
        "train",
        parents=[common],
        help="train a tokenizer on folders of SMPL-X parameter files",
        description="Train (or resume) an FSQ tokenizer. Resumes from OUT.resume.pt when it "
        "exists and was written with the same settings.",
    )
    t.add_argument(
        "--data",
        nargs="+",
        required=True,
        metavar="DIR",
        help="folders (searched recursively, shard sub-folders allowed) of .npz parameter files "
        "from `motionscope procedural` or `motionscope fit`",
    )
    t.add_argument(
        "--data-weights",
        nargs="+",
        type=float,
        default=None,
        metavar="W",
        help="share of each batch per --data folder, in order (e.g. 3 1); default: in proportion to their frames",
    )
    t.add_argument("--out", required=True, metavar="CKPT", help="checkpoint to write (.pt)")
    t.add_argument(
        "--preset",
        choices=("paper", "demo", "tiny"),
        default="paper",
        help="architecture widths: paper (256/512/1024, 21.6 M parameters; default), "
        "demo (64/128/256, 1.37 M; the shipped checkpoint), tiny (tests)",
    )
    t.add_argument(
        "--recipe",
        choices=("motionscope", "paper"),
        default="motionscope",
        help="what fills the settings below left unset: motionscope (default: root rot6d, random-heading "
        "crops, rotation std floor 0.1, loss local+global, root-velocity weight 0.25, latent penalty 0.1) or "
        "paper (the appendix as written: root absolute, crops facing +Z, floor 1e-4, loss global, no extra terms)",
    )
    t.add_argument(
        "--loss",
        choices=("global", "local", "local+global"),
        default=None,
        help="training loss (Table A2; default: the recipe's)",
    )
    t.add_argument(
        "--steps", type=int, default=None, help="optimiser steps (default: paper 20000, demo 3000, tiny 100)"
    )
    t.add_argument(
        "--batch",
        type=int,
        default=None,
        help="global batch in crops, summed over processes (default: paper 32, demo 16, tiny 4)",
    )
    t.add_argument("--crop", type=int, default=64, help="frames per training crop (default 64)")
    t.add_argument(
        "--lr", type=float, default=None, help="peak learning rate (default: paper 2e-4, demo and tiny 1e-3)"
    )
    t.add_argument("--seed", type=int, default=0, help="seed: initialisation and batches (default 0)")
    t.add_argument("--fps", type=float, default=30.0, help="token rate; clips are resampled to it (default 30)")
    t.add_argument(
        "--root",
        choices=("rot6d", "velocity", "heading", "absolute"),
        default=None,
        help="how the root enters the network (default: the recipe's). rot6d: absolute 6D root rotation, "
        "x/z displacements in each frame's heading frame; velocity: x/z displacements in the first frame's "
        "axes; heading: HumanML3D's root (summed heading changes); absolute: the smplx_85 layout taken "
        "literally. See engine/tokenizer/representation.py",
    )
    t.add_argument(
        "--random-heading",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="turn every training crop to a uniformly random heading (default: the recipe's)",
    )
    t.add_argument(
        "--rot-std-floor",
        type=float,
        default=None,
        metavar="S",
        help="smallest normalisation std of a rotation channel (default: the recipe's)",
    )
    t.add_argument(
        "--root-vel-weight",
        type=float,
        default=None,
        metavar="W",
        help="weight of the root-velocity loss term, m/s (default: the recipe's)",
    )
    t.add_argument(
        "--latent-weight",
        type=float,
        default=None,
        metavar="W",
        help="weight of the latent-range penalty relu(|z| - 2)^2 before FSQ (default: the recipe's)",
    )
    t.add_argument(
        "--eval-data",
        nargs="+",
        default=None,
        metavar="DIR",
        help="held-out folders or files to evaluate on during training; every --data file then trains "
        "(default: hold out --holdout of --data by path hash)",
    )
    t.add_argument("--holdout", type=float, default=0.1, help="fraction of files held out for evaluation (default 0.1)")
    t.add_argument("--eval-every", type=int, default=500, help="evaluate every N steps (default 500)")
    t.add_argument("--ckpt-every", type=int, default=250, help="write the checkpoint every N steps (default 250)")
    t.add_argument("--device", default="auto", help="auto (cuda if available), cpu, cuda (default auto)")
    t.add_argument(
        "--shard-by-rank",
        action="store_true",
        help="with torchrun: each process reads only its share of the shard sub-folders",
    )
    t.add_argument("--fresh", action="store_true", help="ignore OUT.resume.pt and start over")
    t.add_argument("--no-progress", action="store_true", help="no progress bar")
    t.add_argument("--json", action="store_true", help="print the result as JSON")
    t.set_defaults(func=run_train)

    e = sub.add_parser(
        "eval",
        parents=[common],
        help="Table A2's metrics of a checkpoint on motion files",
        description="Reconstruct every clip (encode, decode) and print local/global rotation "
        "and position errors, velocity error, codebook usage and perplexity "
        "(definitions: motionscope.engine.tokenizer.metrics).",
    )
    e.add_argument("checkpoint", nargs="?", default=None, metavar="CKPT", help="checkpoint (default: the shipped demo)")
    e.add_argument("--data", nargs="+", required=True, metavar="DIR", help="folders or files of parameter .npz")
    e.add_argument(
        "--split",
        choices=("all", "heldout"),
        default="all",
        help="all files, or only those the training hold-out rule keeps aside (default all)",
    )
    e.add_argument("--holdout", type=float, default=0.1, help="hold-out fraction for --split heldout (default 0.1)")
    e.add_argument(
        "--window",
        type=int,
        default=64,
        metavar="F",
        help="frames per window of the windowed protocol (default 64; 0: whole clips only)",
    )
    e.add_argument("--json", action="store_true", help="print one JSON object")
    e.set_defaults(func=run_eval)

    en = sub.add_parser(
        "encode",
        help="motion file -> token file",
        description="Encode a parameter-form motion into one token per frame (at the "
        "checkpoint's fps). Token file format: motionscope.engine.tokenizer.codec.",
    )
    en.add_argument("motion", metavar="MOTION", help="motion .npz with SMPL-X parameters")
    en.add_argument("--out", required=True, metavar="TOKENS", help="token file to write (.npz)")
    en.add_argument("--checkpoint", default=None, metavar="CKPT", help="checkpoint (default: the shipped demo)")
    en.add_argument("--json", action="store_true", help="print a JSON summary")
    en.set_defaults(func=run_encode)

    de = sub.add_parser("decode", help="token file -> motion file")
    de.add_argument("tokens", metavar="TOKENS", help="token file from `tokenizer encode`")
    de.add_argument("--out", required=True, metavar="MOTION", help="parameter .npz to write")
    de.add_argument("--checkpoint", default=None, metavar="CKPT", help="checkpoint (default: the shipped demo)")
    de.add_argument("--json", action="store_true", help="print a JSON summary")
    de.set_defaults(func=run_decode)


def run_train(args) -> int:
    from motionscope.engine.tokenizer.checkpoint import CheckpointError
    from motionscope.engine.tokenizer.data import DataError
    from motionscope.engine.tokenizer.train import TrainSettings, train

    _threads(args)
    try:
        settings = TrainSettings(
            preset=args.preset,
            recipe=args.recipe,
            loss=args.loss,
            steps=args.steps,
            batch=args.batch,
            crop=args.crop,
            lr=args.lr,
            seed=args.seed,
            fps=args.fps,
            holdout=args.holdout,
            eval_every=args.eval_every,
            ckpt_every=args.ckpt_every,
            shard_by_rank=args.shard_by_rank,
            root=args.root,
            random_heading=args.random_heading,
            rot_std_floor=args.rot_std_floor,
            root_vel_weight=args.root_vel_weight,
            latent_weight=args.latent_weight,
            data_weights=args.data_weights,
        )
    except ValueError as err:
        raise UserError(f"tokenizer train: {err}") from None
    body = body_model_from_args(args)
    try:
        result = train(
            settings,
            args.data,
            args.out,
            body,
            device=args.device,
            fresh=args.fresh,
            progress=not args.no_progress,
            log=log,
            eval_dirs=args.eval_data,
        )
    except (DataError, CheckpointError) as err:
        raise UserError(str(err)) from None
    except ValueError as err:
        raise UserError(f"tokenizer train: {err}") from None
    if result["checkpoint_id"] is None:  # not the main process
        return 0
    summary = {
        "checkpoint": str(args.out),
        "checkpoint_id": result["checkpoint_id"],
        "steps": settings.steps,
        "final_loss": result["history"][-1] if result["history"] else None,
        "eval": result["eval"],
    }
    if args.json:
        print_json(summary)
    else:
        print(f"{args.out}: id {result['checkpoint_id']}, {settings.steps} steps, final loss {summary['final_loss']}")
        evaluated = result["eval"] or {}
        for k, v in evaluated.items():
            if k != "windowed":
                print(f"  {k}: {v:.4g}")
        for k, v in evaluated.get("windowed", {}).items():
            print(f"  windowed {k}: {v:.4g}")
    return 0


def run_eval(args) -> int:
    from motionscope.engine.tokenizer.data import DataError, find_motion_files, load_clips, split_holdout
    from motionscope.engine.tokenizer.train import evaluate

    _threads(args)
    ckpt = load_checkpoint_arg(args.checkpoint)
    try:
        files = find_motion_files(args.data)
        if args.split == "heldout":
            files = split_holdout(files, args.holdout)[1]
            if not files:
                raise DataError(f"{', '.join(args.data)}: the hold-out rule keeps no file aside")
        clips = load_clips(files, ckpt.fps)
    except DataError as err:
        raise UserError(str(err)) from None
    if args.window < 0:
        raise UserError(f"tokenizer eval: --window must be >= 0, got {args.window}")
    body = body_model_from_args(args)
    result = evaluate(ckpt.model, ckpt.normalizer, clips, body, ckpt.root, args.window or None)
    result.update(checkpoint=str(ckpt.path), checkpoint_id=ckpt.id, clips=len(clips))
    if args.json:
        print_json(result)
        return 0
    rows = [
        ("local rotation error", "local_rot_deg", "deg"),
        ("local position error", "local_pos_cm", "cm"),
        ("global rotation error", "global_rot_deg", "deg"),
        ("global position error", "global_pos_cm", "cm"),
        ("velocity error", "vel_cm_s", "cm/s"),
        ("codebook usage", "codebook_usage", "fraction"),
        ("perplexity", "perplexity", "codes"),
    ]
    windowed = result.get("windowed", {})
    print(f"{ckpt.path} (id {ckpt.id}) on {len(clips)} clips, {result['frames']} frames at {ckpt.fps:g} fps")
    head = f"  {'':24s} {'whole clips':>12s}"
    print(head + (f" {windowed['window']:>5d}-frame windows" if windowed else ""))
    for label, key, unit in rows:
        line = f"  {label:24s} {result[key]:12.4g}"
        if key in windowed:
            line += f" {windowed[key]:19.4g}"
        print(f"{line} {unit}")
    print(f"  {'codes used':24s} {result['codes_used']:12d} of {ckpt.model.codebook_size}")
    return 0


def run_encode(args) -> int:
    from motionscope.engine.io import load_motion
    from motionscope.engine.motion import MotionError
    from motionscope.engine.tokenizer.codec import MotionTokenizer, save_tokens
    from motionscope.engine.tokenizer.data import DataError

    ckpt = load_checkpoint_arg(args.checkpoint)
    try:
        motion = load_motion(args.motion)
        tokens = MotionTokenizer(ckpt).encode(motion, source=str(args.motion))
    except (MotionError, DataError) as err:
        raise UserError(str(err)) from None
    try:
        save_tokens(args.out, tokens)
    except OSError as err:
        raise UserError(f"{args.out}: cannot write ({err.strerror or err})") from None
    summary = {
        "tokens": str(args.out),
        "frames": tokens.num_frames,
        "fps": tokens.fps,
        "checkpoint_id": tokens.checkpoint_id,
        "distinct_ids": int(len(set(tokens.ids.tolist()))),
    }
    print_json(summary) if args.json else print(
        f"{args.out}: {tokens.num_frames} tokens at {tokens.fps:g} fps, {summary['distinct_ids']} distinct, "
        f"checkpoint {tokens.checkpoint_id}"
    )
    return 0


def run_decode(args) -> int:
    from motionscope.engine.io import save_motion
    from motionscope.engine.motion import MotionError
    from motionscope.engine.tokenizer.codec import MotionTokenizer, TokenFileError, load_tokens

    try:
        tokens = load_tokens(args.tokens)
    except TokenFileError as err:
        raise UserError(str(err)) from None
    ckpt = load_checkpoint_arg(args.checkpoint)
    if tokens.checkpoint_id != ckpt.id:
        log(f"warning: {args.tokens}: written by checkpoint {tokens.checkpoint_id}, decoding with {ckpt.id}")
    try:
        motion = MotionTokenizer(ckpt).decode(tokens)
        save_motion(motion, args.out)
    except (MotionError, TokenFileError) as err:
        raise UserError(str(err)) from None
    summary = {"motion": str(args.out), "frames": motion.num_frames, "fps": motion.fps, "checkpoint_id": ckpt.id}
    print_json(summary) if args.json else print(f"{args.out}: {motion.num_frames} frames at {motion.fps:g} fps")
    return 0
