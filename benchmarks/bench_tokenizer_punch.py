"""What the token scrubber shows on its procedural punch, as numbers: how far the decoded body
is from the original, and whether one token is held while the original's arms move.

    python benchmarks/bench_tokenizer_punch.py [--checkpoint CKPT] [--action punch] [--seed 0] [--json]

The clip is the one ``motionscope demo --action punch`` shows (``cli.demo.demo_motion``),
encoded and decoded exactly as ``scrub-tokens`` does on opening it (``TokenSession``: the
motion resampled to the checkpoint's rate, encoded, decoded in full). Reported:

- ``mean_mm`` / ``max_mm``: the scrubber's error strip, root-relative (its default): per frame
  the mean distance of the 22 body joints to the original's after both have their pelvis
  subtracted, in millimetres; the mean and max over frames.
- ``world_mean_mm``: the same with world positions (root drift included).
- runs of one token: maximal runs of frames that share one id. Over a run the decoded pose
  can barely change, so a run is a problem when the original's wrists (SMPL-X joints 20, 21,
  root-relative) move more than ``WRIST_LIMIT_M`` from where they were at the run's first
  frame. ``longest_run``, ``runs_over_limit`` and ``worst_run`` (frames, wrist movement in cm).

Goals (issue 14): ``mean_mm`` <= 30 and no run over the limit.
"""

from __future__ import annotations

import argparse
import json

import numpy as np
import torch

WRIST_LIMIT_M = 0.10
WRISTS = (20, 21)


def token_runs(ids: np.ndarray) -> list[tuple[int, int]]:
    """Maximal [start, stop) runs of equal consecutive ids."""
    cuts = np.flatnonzero(np.diff(ids) != 0) + 1
    edges = np.concatenate([[0], cuts, [len(ids)]])
    return [(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:], strict=True)]


def measure(checkpoint: str | None, action: str, seed: int) -> dict:
    from motionscope.cli.demo import demo_motion
    from motionscope.cli.tokenizer import DEMO_CHECKPOINT
    from motionscope.defaults import load_body_model
    from motionscope.engine.tokenizer import MotionTokenizer, load_checkpoint
    from motionscope.engine.tokenizer.data import motion_to_clip
    from motionscope.engine.tokenizer.representation import features_to_motion

    body = load_body_model()
    ckpt = load_checkpoint(checkpoint or DEMO_CHECKPOINT)
    tok = MotionTokenizer(ckpt)
    motion = demo_motion(body, action, seed)
    tokens = tok.encode(motion, source=action)
    clip = motion_to_clip(motion, ckpt.fps, action)
    original = features_to_motion(clip.features, clip.fps, clip.origin, clip.heading).compute_joints(body)[:, :22]
    decoded = tok.decode(tokens).compute_joints(body)[:, :22]
    rel_o, rel_d = original - original[:, :1], decoded - decoded[:, :1]
    per_frame = 1000 * np.linalg.norm(rel_o - rel_d, axis=-1).mean(axis=1)
    world = 1000 * np.linalg.norm(original - decoded, axis=-1).mean(axis=1)
    runs = []
    for a, b in token_runs(tokens.ids):
        wrists = rel_o[a:b, list(WRISTS)]
        moved = float(np.linalg.norm(wrists - wrists[:1], axis=-1).max())
        runs.append({"start": a, "frames": b - a, "wrist_move_cm": 100 * moved})
    over = [r for r in runs if r["wrist_move_cm"] > 100 * WRIST_LIMIT_M]
    worst = max(runs, key=lambda r: r["wrist_move_cm"])
    return {
        "checkpoint": str(ckpt.path),
        "checkpoint_id": ckpt.id,
        "clip": f"procedural:{action}:{seed}",
        "frames": int(len(tokens.ids)),
        "distinct_tokens": int(len(set(tokens.ids.tolist()))),
        "mean_mm": float(per_frame.mean()),
        "max_mm": float(per_frame.max()),
        "world_mean_mm": float(world.mean()),
        "longest_run": max(r["frames"] for r in runs),
        "runs_over_limit": len(over),
        "worst_run": worst,
        "goals_met": bool(per_frame.mean() <= 30.0 and not over),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--checkpoint", default=None, help="tokenizer checkpoint (default: the shipped demo)")
    ap.add_argument("--action", default="punch")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    out = measure(args.checkpoint, args.action, args.seed)
    if args.json:
        print(json.dumps(out))
        return
    w = out["worst_run"]
    print(f"{out['clip']}, {out['frames']} frames, {out['distinct_tokens']} distinct tokens ({out['checkpoint']})")
    print(f"  root-relative joint error: mean {out['mean_mm']:.1f} mm, max {out['max_mm']:.1f} mm (goal: mean <= 30)")
    print(f"  world joint error: mean {out['world_mean_mm']:.1f} mm")
    print(
        f"  longest run of one token {out['longest_run']} frames; runs where the wrists move > "
        f"{100 * WRIST_LIMIT_M:.0f} cm: {out['runs_over_limit']} (worst: {w['frames']} frames from {w['start']}, "
        f"{w['wrist_move_cm']:.1f} cm)"
    )


if __name__ == "__main__":
    main()
