"""The web rating server on loopback: many raters submitting at once, and how fast a
20-second clip reaches the page.

    .venv/bin/python benchmarks/bench_web.py [--raters 50] [--ratings 4] [--browser]

1. Starts ``motionscope serve`` (a separate process, bound to 127.0.0.1) over a fresh store
   with ``--raters`` raters, each with their own link.
2. Load: every rater submits ``--ratings`` ratings, all raters at once (one asyncio client per
   rater, released together by a barrier, each rating sent as soon as the previous one is
   answered). Prints submit latency p50 / p99 / max (goal: p99 < 50 ms) and checks that the
   store holds every rating, each with the right rater: "no rating lost".
3. Motion delivery: the binary form of a 20-second 30 fps clip, first request (decoded from
   the store and encoded) and repeated (cached), and its size against the JSON-array form.
4. With ``--browser`` (needs Debian's chromium and Playwright): time from opening an item to
   both motions drawn on the page, first item (cold) and the next ones (prefetched).

Bounded: at most ``--raters`` x ``--ratings`` requests, a 120 s timeout on everything, loopback
only. Figures depend on what else the machine runs: re-measure on a quiet machine.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
from web_fixtures import make_store  # noqa: E402

import httpx  # noqa: E402

from motionscope.engine.rating.store import Store  # noqa: E402

COMPLETE = {True: {"correct": "all_correct", "order": "yes", "transition": "seamless", "physical": "good"},
            False: {"correct": "all_correct", "physical": "good"}}


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start_server(store: Path, port: int) -> subprocess.Popen:
    proc = subprocess.Popen([sys.executable, "-m", "motionscope", "serve", str(store), "--port", str(port), "--quiet"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        try:
            httpx.get(f"http://127.0.0.1:{port}/", timeout=1.0)
            return proc
        except httpx.HTTPError:
            if proc.poll() is not None:
                raise SystemExit(f"server exited: {proc.stderr.read().decode()}")
            time.sleep(0.1)
    proc.kill()
    raise SystemExit("server did not start within 60 s")


class RawClient:
    """A minimal HTTP/1.1 keep-alive client on asyncio streams: far less CPU per request than
    a full client library, so the figures are the server's, not the load generator's."""

    def __init__(self, port: int, token: str):
        self.port, self.token = port, token
        self.reader = self.writer = None

    async def request(self, method: str, path: str, body: bytes = b"") -> tuple[int, bytes]:
        if self.writer is None:
            self.reader, self.writer = await asyncio.open_connection("127.0.0.1", self.port)
        head = (f"{method} {path} HTTP/1.1\r\nHost: 127.0.0.1\r\nAuthorization: Bearer {self.token}\r\n"
                f"Content-Type: application/json\r\nContent-Length: {len(body)}\r\n\r\n")
        self.writer.write(head.encode() + body)
        status_line = await self.reader.readline()
        length = 0
        while True:
            line = await self.reader.readline()
            if line in (b"\r\n", b""):
                break
            name, _, value = line.decode().partition(":")
            if name.lower() == "content-length":
                length = int(value)
        data = await self.reader.readexactly(length)
        return int(status_line.split()[1]), data

    async def close(self) -> None:
        if self.writer is not None:
            self.writer.close()


async def rater_session(port: int, token: str, n: int, ready: list, go: asyncio.Event,
                        latencies: dict[str, list[float]]) -> int:
    client = RawClient(port, token)
    try:
        session = json.loads((await client.request("GET", "/api/session"))[1])
        trials = [json.loads((await client.request("GET", f"/api/trials/{t['id']}"))[1]) for t in session["trials"][:n]]
        ready.append(1)
        await go.wait()
        sent = 0
        for trial in trials:
            # a trivial authenticated request first (the HTTP stack's own latency at this load), then the rating
            t0 = time.perf_counter()
            status, _ = await client.request("GET", "/api/session")
            latencies["session"].append(time.perf_counter() - t0)
            body = {"ratings": {s: {"labels": COMPLETE[trial["multi_action"]], "score": 5} for s in trial["sides"]},
                    "preference": "tie" if len(trial["sides"]) == 2 else None, "time_spent_s": 10.0}
            t0 = time.perf_counter()
            status, data = await client.request("POST", f"/api/trials/{trial['id']}/rating", json.dumps(body).encode())
            latencies["submit"].append(time.perf_counter() - t0)
            if status != 200:
                raise RuntimeError(f"submit refused: {status} {data[:200]!r}")
            sent += 1
        return sent
    finally:
        await client.close()


async def load(port: int, tokens: dict[str, str], n: int) -> tuple[dict[str, list[float]], int, float]:
    """Every rater signs in and loads its trials; then all of them, released together, send
    ``n`` rounds of (session read, rating)."""
    ready: list = []
    go = asyncio.Event()
    latencies: dict[str, list[float]] = {"session": [], "submit": []}
    tasks = [asyncio.create_task(rater_session(port, tok, n, ready, go, latencies)) for tok in tokens.values()]
    deadline = time.monotonic() + 120
    while len(ready) < len(tasks):
        if time.monotonic() > deadline or any(t.done() for t in tasks):
            break
        await asyncio.sleep(0.01)
    t0 = time.perf_counter()
    go.set()
    sent = sum(await asyncio.wait_for(asyncio.gather(*tasks), timeout=120))
    return latencies, sent, time.perf_counter() - t0


def percentile_ms(values: list[float], q: float) -> float:
    return float(np.percentile(np.asarray(values) * 1000.0, q))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--raters", type=int, default=50)
    ap.add_argument("--ratings", type=int, default=4, help="ratings each rater submits (at most the items)")
    ap.add_argument("--browser", action="store_true", help="also time the page in Debian's chromium")
    args = ap.parse_args()
    raters = [f"rater{i:02d}" for i in range(args.raters)]
    n_items = max(args.ratings, 2)
    with tempfile.TemporaryDirectory() as tmp:
        store, tokens = make_store(Path(tmp) / "bench.db", n_items=max(n_items, 5), raters=raters + ["browser"])
        browser_token = tokens.pop("browser")  # rates nothing in the load test: its items are all unrated
        port = free_port()
        url = f"http://127.0.0.1:{port}"
        proc = start_server(store, port)
        try:
            latencies, sent, wall = asyncio.run(load(port, tokens, args.ratings))
            with Store(store) as s:
                rows = s.db.execute("SELECT r.name, count(*) FROM submissions sub JOIN assignments a ON a.id = sub.assignment_id"
                                    " JOIN raters r ON r.id = a.rater_id GROUP BY r.name").fetchall()
            per_rater = dict(rows)
            lost = sum(args.ratings - per_rater.get(r, 0) for r in raters)
            sub, ses = latencies["submit"], latencies["session"]
            print(f"load: {args.raters} raters on loopback, released together, each sending {args.ratings} x "
                  f"(session read, rating): {sent} ratings answered in {wall:.2f} s")
            print(f"  submit latency p50 {percentile_ms(sub, 50):.1f} ms, p99 {percentile_ms(sub, 99):.1f} ms, "
                  f"max {max(sub) * 1000:.1f} ms (goal p99 < 50 ms)")
            print(f"  same load, session read (no store write): p50 {percentile_ms(ses, 50):.1f} ms, "
                  f"p99 {percentile_ms(ses, 99):.1f} ms; submit / read p99 ratio "
                  f"{percentile_ms(sub, 99) / percentile_ms(ses, 99):.2f}")
            print(f"  stored: {sum(per_rater.values())} submissions, lost: {lost}, every rater's own: "
                  f"{all(per_rater.get(r) == args.ratings for r in raters)}")

            headers = {"Authorization": f"Bearer {tokens[raters[0]]}"}
            with httpx.Client(base_url=url, headers=headers, timeout=60) as c:
                session = c.get("/api/session").json()
                last = session["trials"][-1]
                t0 = time.perf_counter()
                data = c.get(f"/api/trials/{last['id']}/motion/left").content
                cold = time.perf_counter() - t0
                warm = []
                for _ in range(20):
                    t0 = time.perf_counter()
                    c.get(f"/api/trials/{last['id']}/motion/left")
                    warm.append(time.perf_counter() - t0)
                trial_ms = []
                for _ in range(20):
                    t0 = time.perf_counter()
                    c.get(f"/api/trials/{last['id']}")
                    trial_ms.append(time.perf_counter() - t0)
            from motionscope.viewer.web.motion_codec import decode

            joints = decode(data).joints
            as_json = len(json.dumps(np.round(joints, 4).tolist()))
            print(f"motion: 20 s clip ({joints.shape[0]} frames x {joints.shape[1]} joints) is {len(data) / 1000:.1f} kB "
                  f"binary vs {as_json / 1000:.0f} kB as a JSON array ({as_json / len(data):.1f}x); "
                  f"first request {cold * 1000:.1f} ms, cached p50 {percentile_ms(warm, 50):.1f} ms; "
                  f"trial JSON p50 {percentile_ms(trial_ms, 50):.1f} ms")
            if args.browser:
                browser_timing(url, browser_token, Path(tmp))
        finally:
            proc.terminate()
            proc.wait(timeout=30)
    print("(figures from a shared, busy machine: re-measure on a quiet one)")


def browser_timing(url: str, token: str, tmp: Path) -> None:
    chromium = "/usr/bin/chromium"
    if not os.path.exists(chromium):
        print("browser: skipped (no /usr/bin/chromium)")
        return
    from playwright.sync_api import sync_playwright

    args = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
            "--disable-background-networking", "--disable-component-update", "--disable-sync"]
    with sync_playwright() as pw:
        ctx = pw.chromium.launch_persistent_context(str(tmp / "profile"), executable_path=chromium, args=args,
                                                    viewport={"width": 1440, "height": 1000}, bypass_csp=True)
        page = ctx.pages[0] if ctx.pages else ctx.new_page()
        page.goto(f"{url}/#t={token}")
        page.wait_for_function("window.motionscope && window.motionscope.metrics.trialLoadMs.length >= 1", timeout=60000)
        for k in range(2, 5):
            page.wait_for_timeout(500)  # the prefetch of the next item has time to land
            page.keyboard.press("PageDown")
            page.wait_for_function(f"window.motionscope.metrics.trialLoadMs.length >= {k}", timeout=60000)
        loads = page.evaluate("window.motionscope.metrics.trialLoad")
        ctx.close()
    total = [sum(d.values()) for d in loads]
    print(f"browser: item on screen (both 20 s motions fetched, decoded, uploaded, drawn): first {total[0]:.0f} ms, "
          f"next (prefetched) {', '.join(f'{t:.0f}' for t in total[1:])} ms (goal < 200 ms); "
          f"first: fetch {loads[0]['fetch']:.0f}, decode {loads[0]['decode']:.0f}, upload+draw {loads[0]['uploadDraw']:.0f} ms")


if __name__ == "__main__":
    main()
