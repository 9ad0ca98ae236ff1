"""Rating-store write throughput and submit latency: one writer vs several writer processes.

    .venv/bin/python benchmarks/bench_rating_store.py [--writers 4] [--items 30]

Each writer is one rater submitting every assignment (a validated rating committed with
synchronous=FULL). Prints submissions/s and p50/p99 submit latency for 1 writer and for N
concurrent writers, measured in the same run. Figures depend on the disk and on what else
the machine is doing: re-measure on a quiet machine before quoting them.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
from rating_fixtures import complete_rating, small_spec  # noqa: E402

from motionscope.engine.rating.store import Store  # noqa: E402


def writer(path: str, rater: str, queue) -> None:
    s = Store(path, timeout_s=120)
    study = s.study()
    latencies = []
    for a in s.assignments(study.id, rater):
        t0 = time.perf_counter()
        s.submit(a.id, complete_rating(a, 5), app_version="bench", time_spent_s=1.0)
        latencies.append(time.perf_counter() - t0)
    s.close()
    queue.put(latencies)


def run(writers: int, items: int, folder: Path) -> tuple[float, np.ndarray]:
    path = folder / f"bench_{writers}.db"
    raters = [f"r{i}" for i in range(writers)]
    with Store(path, create=True) as s:
        s.create_study(small_spec(name="bench", n_items=items, methods=("a", "b"), raters=raters))
    queue = mp.get_context("fork").Queue()
    procs = [mp.get_context("fork").Process(target=writer, args=(str(path), r, queue)) for r in raters]
    t0 = time.perf_counter()
    for p in procs:
        p.start()
    lat = np.concatenate([queue.get() for _ in procs])
    for p in procs:
        p.join()
    wall = time.perf_counter() - t0
    with Store(path) as s:
        stored = s.submission_count()
        assert stored == len(lat), (stored, len(lat))
    return len(lat) / wall, lat


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--writers", type=int, default=4)
    ap.add_argument("--items", type=int, default=30)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        for n in (1, args.writers):
            rate, lat = run(n, args.items, Path(tmp))
            print(
                f"{n} writer(s): {len(lat)} submissions, {rate:.0f} submissions/s, "
                f"p50 {1e3 * np.percentile(lat, 50):.1f} ms, p99 {1e3 * np.percentile(lat, 99):.1f} ms"
            )


if __name__ == "__main__":
    main()
