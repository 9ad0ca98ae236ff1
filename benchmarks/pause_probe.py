"""How long this machine stops running programs: a 1 ms sleeper that records every late wake-up.

    .venv/bin/python benchmarks/pause_probe.py [--seconds 15] [--min-ms 10] [--json]

One process per core, pinned to it, sleeping 1 ms at a time at real-time priority
(``SCHED_FIFO``, when allowed: as root or with CAP_SYS_NICE), so no ordinary program can delay
its wake-up. When a wake-up still comes tens of ms late, that core ran nothing: the virtual
machine's core was paused by its host (on the 2-core dev VM: ~1-2 pauses a second of 10-120
ms, mostly both cores at once, even when the machine is idle). A program whose thread sits on
a paused core stands still with it, and every latency measured across the pause includes it.

Standalone, it prints a summary of the pauses over ``--seconds``. The benchmarks start it
next to their load (``PauseProbe``) and set the latencies they measured against the pauses
it saw; without real-time priority it says so, since its gaps then also include ordinary
scheduling delays.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import time

SLEEP_S = 0.001


def probe(seconds: float, min_ms: float, cpu: int | None = None) -> dict:
    """Sleep 1 ms at a time for ``seconds`` (until SIGTERM with 0) on core ``cpu`` (any with
    None); returns the pauses: ``{"realtime": bool, "pauses": [[end, length_ms], ...]}`` with
    ``end`` on ``time.monotonic``."""
    if cpu is not None:
        os.sched_setaffinity(0, {cpu})
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))
        realtime = True
    except (PermissionError, AttributeError, OSError):
        realtime = False
    stop = [False]
    signal.signal(signal.SIGTERM, lambda *_: stop.__setitem__(0, True))
    end = time.monotonic() + seconds if seconds > 0 else float("inf")
    pauses = []
    last = time.monotonic()
    while not stop[0] and last < end:
        time.sleep(SLEEP_S)
        now = time.monotonic()
        late_ms = (now - last - SLEEP_S) * 1000.0
        if late_ms >= min_ms:
            pauses.append([now, round(late_ms, 2)])
        last = now
    return {"realtime": realtime, "pauses": pauses}


class PauseProbe:
    """``with PauseProbe() as p: ...`` runs a probe on every core, each in its own process;
    afterwards ``p.pauses`` is a sorted list of (start, end, core) on ``time.monotonic`` and
    ``p.realtime`` says whether they ran at real-time priority."""

    def __init__(self, min_ms: float = 10.0, cores: list[int] | None = None):
        self.min_ms = min_ms
        self.cores = sorted(os.sched_getaffinity(0)) if cores is None else cores
        self.pauses: list[tuple[float, float, int]] = []
        self.realtime = False

    def __enter__(self) -> "PauseProbe":
        self.procs = {
            cpu: subprocess.Popen(
                [sys.executable, __file__, "--seconds", "0", "--min-ms", str(self.min_ms), "--cpu", str(cpu), "--raw"],
                stdout=subprocess.PIPE,
                text=True,
            )
            for cpu in self.cores
        }
        time.sleep(0.3)  # started and sleeping before the load begins
        return self

    def __exit__(self, *exc) -> None:
        found = {}
        for cpu, proc in self.procs.items():
            proc.terminate()
            found[cpu] = json.loads(proc.communicate(timeout=30)[0])
        self.realtime = all(f["realtime"] for f in found.values())
        self.pauses = sorted((end - ms / 1000.0, end, cpu) for cpu, f in found.items() for end, ms in f["pauses"])

    def within(self, t0: float, t1: float) -> list[tuple[float, float, int]]:
        """The pauses, of any core, overlapping [t0, t1] (``time.monotonic``)."""
        return [p for p in self.pauses if p[0] < t1 and p[1] > t0]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=15.0, help="how long to watch (0: until SIGTERM)")
    ap.add_argument("--min-ms", type=float, default=10.0, help="report wake-ups at least this late")
    ap.add_argument("--cpu", type=int, default=None, help="the core to watch (default: one process per core)")
    ap.add_argument("--json", action="store_true", help="the summary as JSON")
    ap.add_argument("--raw", action="store_true", help=argparse.SUPPRESS)  # PauseProbe's wire format
    args = ap.parse_args()
    if args.raw:  # one core, for PauseProbe
        print(json.dumps(probe(args.seconds, args.min_ms, args.cpu)))
        return
    cores = [args.cpu] if args.cpu is not None else sorted(os.sched_getaffinity(0))
    with PauseProbe(args.min_ms, cores) as found:
        time.sleep(args.seconds)
    lengths = sorted((b - a) * 1000.0 for a, b, _ in found.pauses)
    shared = sum(1 for a, b, c in found.pauses if any(c2 != c and a2 < b and b2 > a for a2, b2, c2 in found.pauses))
    summary = {
        "seconds": args.seconds,
        "cores": cores,
        "realtime": found.realtime,
        "min_ms": args.min_ms,
        "pauses": len(lengths),
        "per_second": round(len(lengths) / args.seconds, 2),
        "at_least_20_ms": sum(ms >= 20 for ms in lengths),
        "at_least_50_ms": sum(ms >= 50 for ms in lengths),
        "longest_ms": round(lengths[-1], 1) if lengths else 0.0,
        "paused_share": round(sum(lengths) / 1000.0 / args.seconds / len(cores), 4),
        "overlapping_another_core": shared,
    }
    if args.json:
        print(json.dumps(summary))
        return
    mode = (
        "real-time priority"
        if found.realtime
        else "normal priority (not allowed real-time: gaps include ordinary scheduling)"
    )
    print(
        f"pauses of {len(cores)} core(s) over {args.seconds:g} s ({mode}): {len(lengths)} of >= {args.min_ms:g} ms "
        f"({summary['per_second']}/s), {summary['at_least_20_ms']} >= 20 ms, {summary['at_least_50_ms']} >= 50 ms, "
        f"longest {summary['longest_ms']:.1f} ms; each core stood still {summary['paused_share'] * 100:.1f}% of the time; "
        f"{shared} of the pauses overlap one of another core"
    )


if __name__ == "__main__":
    main()
