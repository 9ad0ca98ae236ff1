"""How long a command takes to start: wall time of fresh ``motionscope`` processes.

Each command runs ``--repeat`` times in a fresh interpreter (the first run warms the disk
cache and is not counted); prints min / median / max seconds and the goal:

- ``--help``, ``--version``: goal <= 0.3 s;
- ``info`` on a CMU BVH: goal <= 1 s;
- ``view FILE --headless --screenshot`` with ``--frames 1``: start, read the file, draw the
  first frame with the motion in it and write it (the time to the first frame a user sees;
  a window adds its own creation on top);
- ``python -c "import torch"``, for scale.

The load on the machine while it ran is printed too (1-minute load average, 2 cores). The
commands run with Python's bytecode cache on, as an installed command does (the first,
uncounted run writes it).

    .venv/bin/python benchmarks/bench_startup.py [--repeat 7] [--bvh ../shared/data/cmu/12_01.bvh]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

MOTIONSCOPE = [sys.executable, "-m", "motionscope"]


#: As an installed command runs: with Python's bytecode cache (this sandbox sets
#: PYTHONDONTWRITEBYTECODE, which makes every start recompile every module it imports).
ENV = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}


def timed(argv: list[str], repeat: int) -> list[float]:
    times = []
    for i in range(repeat + 1):
        start = time.perf_counter()
        res = subprocess.run(argv, capture_output=True, text=True, env=ENV)
        elapsed = time.perf_counter() - start
        if res.returncode != 0:
            raise SystemExit(f"{' '.join(argv)} failed ({res.returncode}): {res.stderr.strip()[-400:]}")
        if i:
            times.append(elapsed)
    return times


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=7)
    default_bvh = Path(
        os.environ.get("MOTIONSCOPE_CMU_DIR", Path(__file__).resolve().parents[1].parent / "shared" / "data" / "cmu")
    )
    parser.add_argument("--bvh", default=str(default_bvh / "12_01.bvh"))
    args = parser.parse_args()
    if not Path(args.bvh).is_file():
        raise SystemExit(f"{args.bvh}: no such BVH (give --bvh)")
    shot = Path(tempfile.mkdtemp()) / "first.png"
    cases = [
        ("motionscope --help", MOTIONSCOPE + ["--help"], 0.3),
        ("motionscope --version", MOTIONSCOPE + ["--version"], 0.3),
        (f"motionscope info {Path(args.bvh).name}", MOTIONSCOPE + ["info", args.bvh], 1.0),
        (
            f"motionscope view {Path(args.bvh).name} --headless, first frame written",
            MOTIONSCOPE
            + ["view", args.bvh, "--headless", "--screenshot", str(shot), "--frames", "1", "--size", "1280x720"],
            None,
        ),
        ("python -c pass (the interpreter alone)", [sys.executable, "-c", "pass"], None),
        ("python -c 'import torch' (for scale)", [sys.executable, "-c", "import torch"], None),
    ]
    print(f"load average before: {os.getloadavg()[0]:.2f} (1 min, {os.cpu_count()} cores)")
    for name, argv, goal in cases:
        t = timed(argv, args.repeat)
        verdict = (
            "" if goal is None else (f"  goal <= {goal} s: " + ("met" if statistics.median(t) <= goal else "MISSED"))
        )
        print(
            f"{name:<58} median {statistics.median(t):.3f} s  (min {min(t):.3f}, max {max(t):.3f}, n={len(t)}){verdict}"
        )
    print(f"load average after: {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
