"""torch CPU threads: 1 against all cores, small and large inputs, quiet and under load.

What ``--threads`` (fit, tokenizer, stats, judge) defaults to comes from these numbers. Each
case runs in-process after a warm-up, ``--repeat`` times, alternating the thread counts so
drifting load hits both alike; "under load" adds one busy process per core (what another
user's job does to a shared machine). Prints median seconds and the ratio.

Cases: the default fit on a 200-frame procedural walk (small) and on CMU 01_01, 2752 frames
(large); forward kinematics of 300 and 10,000 frames (what ``stats`` and ``judge`` run per
clip); tokenizer encode+decode of 600 frames with the demo checkpoint.

    .venv/bin/python benchmarks/bench_threads.py [--repeat 5] [--no-load]
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import torch


def _spin() -> None:
    while True:
        pass


def timed(fn, threads: int) -> float:
    torch.set_num_threads(threads)
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


def cases(body, cmu_dir: Path | None):
    from motionscope.cli.demo import demo_motion
    from motionscope.engine.fitting import fit_joints
    from motionscope.engine.io import load_motion

    walk = demo_motion(body).with_joints(body)
    out = [("fit, 160-frame procedural walk", lambda: fit_joints(walk.joints, walk.joint_ids, walk.fps, body))]
    if cmu_dir is not None and (cmu_dir / "01_01.bvh").is_file():
        cmu = load_motion(cmu_dir / "01_01.bvh")
        out.append(
            (f"fit, CMU 01_01 ({cmu.num_frames} frames)", lambda: fit_joints(cmu.joints, cmu.joint_ids, cmu.fps, body))
        )
    rng = np.random.default_rng(0)
    for frames in (300, 10_000):
        params = {
            "global_orient": torch.as_tensor(rng.normal(0, 0.3, (frames, 3)), dtype=torch.float32),
            "body_pose": torch.as_tensor(rng.normal(0, 0.3, (frames, 63)), dtype=torch.float32),
            "transl": torch.zeros(frames, 3),
        }

        def fk(p=params):
            with torch.no_grad():
                body(**p)

        out.append((f"forward kinematics, {frames} frames (stats, judge)", fk))
    try:
        from motionscope.cli.tokenizer import DEMO_CHECKPOINT
        from motionscope.engine.tokenizer.checkpoint import load_checkpoint
        from motionscope.engine.tokenizer.codec import MotionTokenizer

        tok = MotionTokenizer(load_checkpoint(DEMO_CHECKPOINT))
        clip = demo_motion(body, "walk")
        long = clip.__class__(
            fps=clip.fps,
            global_orient=np.tile(clip.global_orient, (4, 1)),
            body_pose=np.tile(clip.body_pose, (4, 1)),
            transl=np.tile(clip.transl, (4, 1)),
            betas=clip.betas,
        )

        def tokens():
            tok.decode(tok.encode(long))

        out.append((f"tokenizer encode + decode, {long.num_frames} frames (demo)", tokens))
    except Exception as err:  # noqa: BLE001 - the tokenizer's API belongs to another module
        print(f"(tokenizer case skipped: {err})", file=sys.stderr)
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--no-load", action="store_true", help="only the quiet runs")
    args = parser.parse_args()
    from motionscope.defaults import load_body_model

    body = load_body_model()
    cmu = Path(os.environ.get("MOTIONSCOPE_CMU_DIR", Path(__file__).resolve().parents[1].parent / "shared/data/cmu"))
    all_threads = os.cpu_count() or 1
    work = cases(body, cmu if cmu.is_dir() else None)
    print(f"{all_threads} cores; torch {torch.__version__}; load average {os.getloadavg()[0]:.2f} at start")
    for loaded in [False] if args.no_load else [False, True]:
        spinners = [mp.Process(target=_spin, daemon=True) for _ in range(all_threads)] if loaded else []
        for p in spinners:
            p.start()
        try:
            print(f"\n{'under load: one busy process per core' if loaded else 'no added load'}")
            for name, fn in work:
                timed(fn, 1)  # warm-up (allocations, first-call paths)
                times = {1: [], all_threads: []}
                for _ in range(args.repeat):
                    for n in times:
                        times[n].append(timed(fn, n))
                one, many = statistics.median(times[1]), statistics.median(times[all_threads])
                print(
                    f"  {name:<52} 1 thread {one:8.3f} s   {all_threads} threads {many:8.3f} s   "
                    f"{all_threads} / 1 = {many / one:5.2f}"
                )
        finally:
            for p in spinners:
                p.terminate()
    print(f"\nload average at the end {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
