"""Krippendorff's alpha with bootstrap intervals: this project's vectorised computation against
calling the ``krippendorff`` package once per resample, side by side in one run.

    .venv/bin/python benchmarks/bench_agreement.py [--raters 4] [--units 120] [--resamples 2000] [--runs 3]

The paper's study size by default (4 raters, 120 sequences, 1-10 scores). For each run: the
seconds for alpha at the four levels with ``resamples`` unit-resampling bootstrap intervals
(``engine/rating/agreement.py``), and the same resampling through ``krippendorff.alpha`` (timed
on ``resamples // 10`` resamples and scaled, since it takes ~10x longer), their ratio, and the
largest difference between the two point estimates. Absolute times depend on the machine's
load; the ratio is the figure to quote.
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--raters", type=int, default=4)
    parser.add_argument("--units", type=int, default=120)
    parser.add_argument("--resamples", type=int, default=2000)
    parser.add_argument("--runs", type=int, default=3)
    args = parser.parse_args()

    import krippendorff

    from motionscope.engine.rating.agreement import LEVELS, reliability

    rng = np.random.default_rng(0)
    truth = rng.normal(5.5, 2.0, args.units)
    data = np.clip(np.round(truth + rng.normal(0, 1.0, (args.raters, args.units))), 1, 10)
    data[rng.random(data.shape) < 0.1] = np.nan
    worst = max(
        abs(reliability(data, lv, 0).alpha - krippendorff.alpha(reliability_data=data, level_of_measurement=lv))
        for lv in LEVELS
    )
    sample = max(1, args.resamples // 10)
    for run in range(args.runs):
        t = time.perf_counter()
        for lv in LEVELS:
            reliability(data, lv, args.resamples)
        ours = time.perf_counter() - t
        t = time.perf_counter()
        for lv in LEVELS:
            for _ in range(sample):
                krippendorff.alpha(
                    reliability_data=data[:, rng.integers(0, args.units, args.units)], level_of_measurement=lv
                )
        package = (time.perf_counter() - t) * args.resamples / sample
        print(
            f"run {run + 1}: 4 levels x {args.resamples} resamples, {args.raters}x{args.units}: "
            f"vectorised {ours:.2f} s, package per resample {package:.1f} s ({package / ours:.0f}x)"
        )
    print(f"largest |alpha - krippendorff.alpha| over the 4 levels: {worst:.1e}")


if __name__ == "__main__":
    main()
