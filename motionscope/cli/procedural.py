"""``motionscope procedural --out DIR --n N --seed S``: write a procedural motion dataset.

Each clip is an SMPL-X parameter npz (``global_orient``, ``transl``, ``body_pose``, ``betas``,
``fps``, ``meta_json`` with prompt, labels, category, segments, contacts), named
``NNNNNN_<labels>.npz``; ``index.jsonl`` lists one clip per line (file, prompt, labels,
category, multi_action, frames, seconds). The same seed (and body model) gives byte-identical
files. Actions: walk, run, turn, jump, squat, kick, sit_stand, pick_up, cartwheel, slash,
wave, punch; with ``--multi-fraction F`` that fraction of clips are "A then B" compositions.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from motionscope.cli.common import UserError, add_body_model_argument, body_model_from_args, log, print_json

MANIFEST = "index.jsonl"


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "procedural",
        help="write a dataset of procedural SMPL-X motions",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--out", required=True, metavar="DIR", help="output folder (created if missing)")
    parser.add_argument("--n", type=int, default=100, metavar="N", help="number of clips (default 100)")
    parser.add_argument("--seed", type=int, default=0, metavar="S", help="random seed (default 0)")
    parser.add_argument(
        "--actions", default=None, metavar="A,B,...", help="comma-separated subset of actions (default: all)"
    )
    parser.add_argument(
        "--multi-fraction",
        type=float,
        default=0.3,
        metavar="F",
        help="fraction of clips that are two-action compositions (default 0.3)",
    )
    add_body_model_argument(parser)
    parser.add_argument("--json", action="store_true", help="print a summary as one JSON object")
    parser.set_defaults(func=run)


def _parse_actions(text: str | None) -> list[str] | None:
    from motionscope.assets_procedural.motions import ACTION_NAMES

    if text is None:
        return None
    names = [a.strip() for a in text.split(",") if a.strip()]
    unknown = [a for a in names if a not in ACTION_NAMES]
    if unknown or not names:
        raise UserError(
            f"--actions: unknown action(s) {', '.join(unknown) or '(none given)'}; "
            f"choose from {', '.join(ACTION_NAMES)}"
        )
    return names


def _write_manifest(folder: Path, rows: list[dict]) -> Path:
    path = folder / MANIFEST
    from motionscope.engine.io import atomic_output

    with atomic_output(path) as handle:
        handle.write("".join(json.dumps(row) + "\n" for row in rows).encode("utf-8"))
    return path


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from motionscope.assets_procedural.motions import generate_dataset
    from motionscope.engine.io import save_motion

    if args.n < 1:
        raise UserError(f"--n: need at least one clip, got {args.n}")
    if not 0.0 <= args.multi_fraction <= 1.0:
        raise UserError(f"--multi-fraction: must be in [0, 1], got {args.multi_fraction}")
    actions = _parse_actions(args.actions)
    folder = Path(args.out)
    if folder.exists() and not folder.is_dir():
        raise UserError(f"{folder}: exists and is not a folder")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise UserError(f"{folder}: cannot create the output folder ({err.strerror or err})") from None
    body = body_model_from_args(args)
    started = time.perf_counter()
    rows, seconds = [], 0.0
    clips = generate_dataset(args.n, args.seed, actions=actions, multi_fraction=args.multi_fraction, body=body)
    for motion in tqdm(clips, total=args.n, desc="procedural", unit="clip", file=None, disable=None):
        meta = motion.meta
        name = f"{meta['index']:06d}_{'+'.join(meta['labels'])}.npz"
        save_motion(motion, folder / name)
        rows.append(
            {
                "file": name,
                "prompt": meta["prompt"],
                "labels": meta["labels"],
                "category": meta["category"],
                "multi_action": meta["multi_action"],
                "frames": motion.num_frames,
                "seconds": round(motion.duration, 4),
            }
        )
        seconds += motion.duration
    manifest = _write_manifest(folder, rows)
    elapsed = time.perf_counter() - started
    summary = {
        "out": str(folder),
        "manifest": str(manifest),
        "clips": len(rows),
        "total_seconds": round(seconds, 2),
        "seed": args.seed,
        "elapsed_s": round(elapsed, 2),
    }
    if args.json:
        print_json(summary)
    else:
        log(f"wrote {len(rows)} clips ({seconds / 60:.1f} min of motion) in {elapsed:.1f} s")
        print(manifest)
    return 0
