"""Dataset statistics throughput on a procedural dataset (default 10,000 clips).

Writes the dataset once (``motionscope procedural``'s generator; reused when the folder
already holds it), then streams ``engine.stats`` over it and prints clips/s for:

- generation (synthesis + npz writing), the first time only;
- the streamed per-clip pass (load npz, forward kinematics through the default body, jerk,
  skating, pose features, reservoir sample);
- the t-SNE on the reservoir sample (``--tsne-sample`` pose frames).

Timings on a shared machine are inflated by whatever else runs; re-measure on a quiet one.

    .venv/bin/python benchmarks/bench_stats.py [--n 10000] [--data DIR] [--seed 0]
        [--tsne-sample 1000] [--threads 1]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import torch

from motionscope.defaults import cache_dir, load_body_model


def ensure_dataset(folder: Path, n: int, seed: int, body) -> float | None:
    """Write ``n`` procedural clips into ``folder`` unless it already holds them; returns the
    generation rate (clips/s) when it wrote them."""
    from motionscope.assets_procedural.motions import generate_dataset
    from motionscope.engine.io import save_motion

    stamp = folder / "bench.json"
    if stamp.is_file() and json.loads(stamp.read_text()) == {"n": n, "seed": seed}:
        return None
    folder.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    for i, motion in enumerate(generate_dataset(n, seed, body=body)):
        save_motion(motion, folder / f"{i:06d}.npz")
        if (i + 1) % 1000 == 0:
            print(f"  generated {i + 1}/{n} ({(i + 1) / (time.perf_counter() - start):.1f} clips/s)", flush=True)
    rate = n / (time.perf_counter() - start)
    stamp.write_text(json.dumps({"n": n, "seed": seed}))
    return rate


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--n", type=int, default=10_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--data", type=Path, default=None, help="dataset folder (default: in the cache folder)")
    parser.add_argument("--tsne-sample", type=int, default=1000)
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    from motionscope.engine.stats import compute_dataset_stats, tsne_embedding

    body = load_body_model()
    folder = args.data or cache_dir() / f"bench_procedural_{args.n}_{args.seed}"
    gen_rate = ensure_dataset(folder, args.n, args.seed, body)
    if gen_rate is not None:
        print(f"generation: {gen_rate:.1f} clips/s ({args.n} clips into {folder})")
    start = time.perf_counter()
    ds = compute_dataset_stats(folder, name="procedural", body_model=body, tsne_sample=args.tsne_sample)
    elapsed = time.perf_counter() - start
    start = time.perf_counter()
    emb = tsne_embedding([ds])
    tsne_s = time.perf_counter() - start
    s = ds.summary()
    print(
        f"stats pass: {s['clips']} clips, {s['total_seconds'] / 3600:.2f} h of motion in {elapsed:.1f} s "
        f"= {s['clips'] / elapsed:.1f} clips/s ({s['frames'] / elapsed:.0f} frames/s), threads={args.threads}"
    )
    print(f"t-SNE of {len(emb.get('procedural', []))} pose frames: {tsne_s:.1f} s")
    print(
        f"mean jerk {s['mean_jerk_m_s3']:.2f} m/s^3, foot skating {s['foot_skating_ratio']:.4f}, "
        f"{len(s['actions'])} actions, failed {len(s['failed'])}"
    )


if __name__ == "__main__":
    main()
