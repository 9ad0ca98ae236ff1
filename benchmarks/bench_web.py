"""The web rating server on loopback: many raters submitting at once, and how fast a
20-second clip reaches the page.

    .venv/bin/python benchmarks/bench_web.py [--raters 50] [--ratings 4] [--repeats 5] [--items 5] [--browser]

1. Starts ``motionscope serve`` (its own process, bound to 127.0.0.1) over a fresh store with
   ``--raters`` raters, each with their own link. The raters are simulated in *this* process
   by a lean client: one asyncio task per rater, each on its own keep-alive HTTP/1.1
   connection (raw asyncio streams, a few lines, ~0.1 ms of CPU per request), so the
   figures are the server's, not a client library's. The server's and the client's CPU time
   are printed next to the latencies.
2. Burst (the goal's scenario): all raters released together, each sending ``--ratings`` x
   (session read, rating), every request as soon as its previous one is answered: ~50
   requests always waiting at the server. Run ``--repeats`` times (each repeat rates the same
   items again: revisions 1, 2, ...); prints submit latency p50 / p99 / max over all of them
   (goal: p99 < 50 ms), the p99 of each repeat, and checks that the store holds every
   rating, each with the right rater and consecutive revisions: "no rating lost". Next to it,
   the machine's own pauses during the bursts (``pause_probe.PauseProbe``: a real-time 1 ms
   sleeper on each core): how many ratings were in flight during one, and the p99 of the
   others. On the 2-core dev VM the host pauses the whole machine for 10-120 ms one to five
   times a second, idle or not; fifty ratings in flight through a 60 ms pause are 5% of a
   burst's ratings, so one pause during the ~0.7 s of bursts sets the p99 of all of them.
3. Paced (a realistic load, reported next to it): the same raters rating their items with a
   random think time (0.2-1.0 s here, ~60 requests/s in all; real raters take ~30 s an item)
   and doing what the page does after each rating: fetch the next trial and its motions.
4. Motion delivery: the binary form of a 20-second 30 fps clip, first request (decoded from
   the store and encoded) and repeated (cached), and its size against the JSON-array form.
5. With ``--browser`` (needs Debian's chromium and Playwright): time from asking for an item
   to the browser compositing the frame that shows both motions: an item that was not
   prefetched (the page's caches emptied first), the next ones (prefetched), and the first
   item after the page opens (``bench_web_page.py`` times bodies too, and another checkout's
   page side by side).

Bounded: at most a few thousand requests, a 120 s timeout on each phase, loopback only.
Figures depend on what else the machine runs: re-measure on a quiet machine.
"""

from __future__ import annotations

import argparse
import asyncio
import gc
import json
import os
import random
import socket
import subprocess
import sys
import tempfile
import time
import uuid
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
from web_fixtures import make_store  # noqa: E402

import httpx  # noqa: E402

from motionscope.engine.rating.store import Store  # noqa: E402
from pause_probe import PauseProbe  # noqa: E402

COMPLETE = {
    True: {"correct": "all_correct", "order": "yes", "transition": "seamless", "physical": "good"},
    False: {"correct": "all_correct", "physical": "good"},
}
THINK_S = (0.2, 1.0)  # the paced raters' think time per item, uniform


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start_server(store: Path, port: int) -> subprocess.Popen:
    proc = subprocess.Popen(
        [sys.executable, "-m", "motionscope", "serve", str(store), "--port", str(port), "--quiet"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        try:
            httpx.get(f"http://127.0.0.1:{port}/", timeout=1.0)
            return proc
        except httpx.HTTPError:
            if proc.poll() is not None:
                raise SystemExit(f"server exited: {proc.stderr.read().decode()}") from None
            time.sleep(0.1)
    proc.kill()
    raise SystemExit("server did not start within 60 s")


def cpu_seconds(pid: int | None = None) -> float:
    """User + system CPU time of process ``pid`` (this one with None), all its threads."""
    if pid is None:
        t = os.times()
        return t.user + t.system
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except OSError:  # no /proc (not Linux): not reported
        return float("nan")


class RawClient:
    """A minimal HTTP/1.1 keep-alive client on asyncio streams: far less CPU per request than
    a full client library, so the figures are the server's, not the load generator's."""

    def __init__(self, port: int, token: str):
        self.port, self.token = port, token
        self.reader = self.writer = None

    async def request(self, method: str, path: str, body: bytes = b"", extra: str = "") -> tuple[int, bytes]:
        if self.writer is None:
            self.reader, self.writer = await asyncio.open_connection("127.0.0.1", self.port)
        head = (
            f"{method} {path} HTTP/1.1\r\nHost: 127.0.0.1\r\nAuthorization: Bearer {self.token}\r\n{extra}"
            f"Content-Type: application/json\r\nContent-Length: {len(body)}\r\n\r\n"
        )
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

    async def json(self, path: str):
        status, data = await self.request("GET", path)
        if status != 200:
            raise RuntimeError(f"GET {path}: {status} {data[:200]!r}")
        return json.loads(data)

    async def rate(self, trial: dict) -> tuple[float, float]:
        """Submit a complete rating of ``trial``; returns when it was sent and answered
        (``time.monotonic``, the clock ``PauseProbe`` reports on)."""
        body = {
            "ratings": {s: {"labels": COMPLETE[trial["multi_action"]], "score": 5} for s in trial["sides"]},
            "preference": "tie" if len(trial["sides"]) == 2 else None,
            "time_spent_s": 10.0,
        }
        key = f"Idempotency-Key: {uuid.uuid4().hex}\r\n"  # as the page sends (its outbox entry's key)
        t0 = time.monotonic()
        status, data = await self.request("POST", f"/api/trials/{trial['id']}/rating", json.dumps(body).encode(), key)
        t1 = time.monotonic()
        if status != 200:
            raise RuntimeError(f"submit refused: {status} {data[:200]!r}")
        return t0, t1

    async def close(self) -> None:
        if self.writer is not None:
            self.writer.close()


async def signed_in(port: int, tokens: dict[str, str], n: int) -> list[tuple[RawClient, list[dict]]]:
    """Every rater's connection, signed in, with its first ``n`` trials loaded (as the page does)."""

    async def one(token):
        client = RawClient(port, token)
        session = await client.json("/api/session")
        return client, [await client.json(f"/api/trials/{t['id']}") for t in session["trials"][:n]]

    return await asyncio.wait_for(asyncio.gather(*(one(tok) for tok in tokens.values())), timeout=120)


async def burst(raters: list[tuple[RawClient, list[dict]]], server_pid: int) -> dict:
    """All raters at once, each sending (session read, rating) per trial back to back."""
    go = asyncio.Event()
    latencies: dict[str, list[float]] = {"session": [], "submit": []}
    spans: list[tuple[float, float]] = []  # each rating's (sent, answered)

    async def one(client: RawClient, trials: list[dict]) -> int:
        await go.wait()
        for trial in trials:
            # a trivial authenticated read first (the HTTP stack's own latency at this load), then the rating
            t0 = time.perf_counter()
            await client.json("/api/session")
            latencies["session"].append(time.perf_counter() - t0)
            spans.append(await client.rate(trial))
            latencies["submit"].append(spans[-1][1] - spans[-1][0])
        return len(trials)

    tasks = [asyncio.create_task(one(c, trials)) for c, trials in raters]
    await asyncio.sleep(0.05)  # every task waiting at the barrier
    cpu0, mine0, t0 = cpu_seconds(server_pid), cpu_seconds(), time.monotonic()
    go.set()
    sent = sum(await asyncio.wait_for(asyncio.gather(*tasks), timeout=120))
    t1 = time.monotonic()
    return dict(
        latencies,
        spans=spans,
        sent=sent,
        window=(t0, t1),
        wall=t1 - t0,
        server_cpu=cpu_seconds(server_pid) - cpu0,
        client_cpu=cpu_seconds() - mine0,
    )


async def paced(raters: list[tuple[RawClient, list[dict]]], seed: int = 0) -> dict:
    """Each rater: think, rate, then fetch the next trial and its motions (what the page does)."""
    latencies: dict[str, list[float]] = {"submit": [], "next": []}
    rng = random.Random(seed)
    thinks = [[rng.uniform(*THINK_S) for _ in trials] for _, trials in raters]

    async def one(client: RawClient, trials: list[dict], think: list[float]) -> int:
        for k, trial in enumerate(trials):
            await asyncio.sleep(think[k])
            sent_at, answered_at = await client.rate(trial)
            latencies["submit"].append(answered_at - sent_at)
            nxt = trials[(k + 1) % len(trials)]
            t0 = time.perf_counter()
            await client.json(f"/api/trials/{nxt['id']}")
            for side in nxt["sides"]:
                status, _ = await client.request("GET", f"/api/trials/{nxt['id']}/motion/{side}")
                assert status == 200
            latencies["next"].append(time.perf_counter() - t0)
        return len(trials)

    t0 = time.perf_counter()
    sent = sum(
        await asyncio.wait_for(
            asyncio.gather(*(one(c, t, th) for (c, t), th in zip(raters, thinks, strict=True))), timeout=120
        )
    )
    return dict(latencies, sent=sent, wall=time.perf_counter() - t0)


async def load(port: int, tokens: dict[str, str], n: int, repeats: int, server_pid: int) -> tuple[list[dict], dict]:
    raters = await signed_in(port, tokens, n)
    try:
        bursts = [await burst(raters, server_pid) for _ in range(repeats)]
        return bursts, await paced(raters)
    finally:
        for client, _ in raters:
            await client.close()


def fsync_ms(folder: Path, n: int = 300) -> np.ndarray:
    """Latencies of ``n`` 8 kB write + fsync pairs in ``folder``: what each commit of the
    store (``synchronous = FULL``) waits for at least once."""
    path = folder / "fsync.probe"
    fd = os.open(path, os.O_WRONLY | os.O_CREAT)
    out = []
    try:
        for _ in range(n):
            os.write(fd, b"\0" * 8192)
            t0 = time.perf_counter()
            os.fsync(fd)
            out.append(time.perf_counter() - t0)
    finally:
        os.close(fd)
        path.unlink()
    return np.asarray(out) * 1000.0


def ms(values, q: float) -> float:
    return float(np.percentile(np.asarray(values) * 1000.0, q))


def stored_ratings(store: Path) -> dict[str, list[tuple[int, int]]]:
    """rater -> sorted (assignment id, revision) of every stored submission."""
    with Store(store) as s:
        rows = s.submission_keys()
    out: dict[str, list[tuple[int, int]]] = {}
    for name, assignment_id, revision in rows:
        out.setdefault(name, []).append((assignment_id, revision))
    return {k: sorted(v) for k, v in out.items()}


def pause_line(probe: PauseProbe, bursts: list[dict]) -> str:
    """The machine's pauses during the bursts, and the submit p99 of the ratings no pause touched."""
    pauses = sorted({p for b in bursts for p in probe.within(*b["window"])})
    spans = [s for b in bursts for s in b["spans"]]
    untouched = [t1 - t0 for t0, t1 in spans if not probe.within(t0, t1)]
    longest = max((b - a for a, b, _ in pauses), default=0.0) * 1000.0
    who = "a real-time 1 ms sleeper" if probe.realtime else "a 1 ms sleeper at normal priority (not allowed real-time)"
    line = (
        f"machine pauses during the bursts (benchmarks/pause_probe.py: {who} on each core, in its own process): "
        f"{len(pauses)} of >= {probe.min_ms:g} ms, longest {longest:.0f} ms; "
        f"{len(spans) - len(untouched)} of {len(spans)} ratings were in flight during one"
    )
    if untouched:
        line += f"; the other {len(untouched)}: p99 {ms(untouched, 99):.1f} ms"
    return line


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--raters", type=int, default=50)
    ap.add_argument("--ratings", type=int, default=4, help="ratings each rater submits per repeat (at most the items)")
    ap.add_argument("--repeats", type=int, default=5, help="bursts run one after the other")
    ap.add_argument("--items", type=int, default=5, help="items in the study (every rater sees each)")
    ap.add_argument("--browser", action="store_true", help="also time the page in Debian's chromium")
    args = ap.parse_args()
    raters = [f"rater{i:02d}" for i in range(args.raters)]
    with tempfile.TemporaryDirectory() as tmp:
        store, tokens = make_store(
            Path(tmp) / "bench.db", n_items=max(args.items, args.ratings, 2), raters=raters + ["browser"]
        )
        browser_token = tokens.pop("browser")  # rates nothing in the load test: its items are all unrated
        port = free_port()
        url = f"http://127.0.0.1:{port}"
        proc = start_server(store, port)
        try:
            # this process holds ~170k objects (numpy, torch via the store's imports): a full
            # collection takes ~65 ms and would be counted in every rating in flight. Frozen out
            # of the collector's sight, as the server does with its own.
            gc.collect()
            gc.freeze()
            with PauseProbe() as probe:  # the machine's own pauses, set against the latencies below
                bursts, calm = asyncio.run(load(port, tokens, args.ratings, args.repeats, proc.pid))
            gc.unfreeze()
            sub = [x for b in bursts for x in b["submit"]]
            ses = [x for b in bursts for x in b["session"]]
            requests = sum(len(b["submit"]) + len(b["session"]) for b in bursts)
            server_cpu = sum(b["server_cpu"] for b in bursts)
            client_cpu = sum(b["client_cpu"] for b in bursts)
            each_p99 = ", ".join(f"{ms(b['submit'], 99):.0f}" for b in bursts)
            print(
                f"load, burst: {args.raters} raters of a {max(args.items, args.ratings, 2)}-item study on loopback "
                f"released together, each sending {args.ratings} x "
                f"(session read, rating) back to back, {args.repeats} times: {len(sub)} ratings in "
                f"{sum(b['wall'] for b in bursts):.2f} s"
            )
            print(
                f"  submit latency p50 {ms(sub, 50):.1f} ms, p99 {ms(sub, 99):.1f} ms, max {max(sub) * 1000:.1f} ms "
                f"(goal p99 < 50 ms); p99 of each burst: {each_p99} ms"
            )
            print("  " + pause_line(probe, bursts))
            print(f"  same load, session read: p50 {ms(ses, 50):.1f} ms, p99 {ms(ses, 99):.1f} ms")
            print(
                f"  CPU: server {server_cpu / requests * 1000:.2f} ms per request (one process, one event loop), "
                f"client {client_cpu / requests * 1000:.2f} ms per request (this process, asyncio streams, "
                f"one keep-alive connection per rater); {os.cpu_count()} cores"
            )
            got = stored_ratings(store)
            expected_ratings = args.ratings * (args.repeats + 1)  # the bursts, then the paced pass
            lost = sum(max(0, expected_ratings - len(got.get(r, []))) for r in raters)
            consecutive = all(
                sorted(rev for a, rev in got.get(r, []) if a == a_id) == list(range(1, args.repeats + 2))
                for r in raters
                for a_id in {a for a, _ in got.get(r, [])}
            )
            print(
                f"load, paced: the same raters, think time {THINK_S[0]}-{THINK_S[1]} s per item, each rating followed "
                f"by the next trial and its motions: {calm['sent']} ratings in {calm['wall']:.1f} s"
            )
            print(
                f"  submit latency p50 {ms(calm['submit'], 50):.1f} ms, p99 {ms(calm['submit'], 99):.1f} ms; "
                f"next trial + motions p50 {ms(calm['next'], 50):.1f} ms, p99 {ms(calm['next'], 99):.1f} ms"
            )
            print(
                f"  stored: {sum(len(v) for v in got.values())} submissions, lost: {lost}, every rater's own with "
                f"revisions 1..{args.repeats + 1}: {consecutive and all(len(got.get(r, [])) == expected_ratings for r in raters)}"
            )
            sync = fsync_ms(Path(tmp))
            print(
                f"disk: fsync in the store's folder p50 {np.percentile(sync, 50):.2f} ms, p99 {np.percentile(sync, 99):.1f} ms, "
                f"max {sync.max():.1f} ms over {len(sync)} (each group commit waits for one; a slow one delays "
                f"every rating of its burst)"
            )

            headers = {"Authorization": f"Bearer {browser_token}"}
            with httpx.Client(base_url=url, headers=headers, timeout=60) as c:
                session = c.get("/api/session").json()
                last = session["trials"][-1]
                t0 = time.perf_counter()
                response = c.get(f"/api/trials/{last['id']}/motion/left")
                cold = time.perf_counter() - t0
                data, wire = response.content, response.num_bytes_downloaded  # httpx unpacks the gzip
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
            print(
                f"motion: 20 s clip ({joints.shape[0]} frames x {joints.shape[1]} joints) is {len(data) / 1000:.1f} kB "
                f"binary ({wire / 1000:.1f} kB gzipped on the wire) vs {as_json / 1000:.0f} kB as a JSON array "
                f"({as_json / len(data):.1f}x); "
                f"first request {cold * 1000:.1f} ms, cached p50 {ms(warm, 50):.1f} ms; "
                f"trial JSON p50 {ms(trial_ms, 50):.1f} ms"
            )
            if args.browser:
                browser_timing(url, browser_token, Path(tmp))
        finally:
            proc.terminate()
            proc.wait(timeout=30)
    print("(figures from a shared, busy machine: re-measure on a quiet one)")


def browser_timing(url: str, token: str, tmp: Path) -> None:
    """The page in Debian's chromium over this server (``bench_web_page.page_timing``)."""
    if not os.path.exists("/usr/bin/chromium"):
        print("browser: skipped (no /usr/bin/chromium)")
        return
    from bench_web_page import page_timing

    t = page_timing(url, token, tmp / "profile")
    parts = ", ".join(f"{k} {v:.0f}" for k, v in t["cold_parts"].items())
    print(
        f"browser: a 20 s item (two skeletons) on the screen, from asking for it to the browser compositing the frame "
        f"that shows it (software WebGL and compositing here): not prefetched, in a running page {t['cold']:.0f} ms "
        f"({parts}) (goal < 200 ms); prefetched {t['prefetched']:.0f} ms; the first item after the page opens "
        f"{t['first']:.0f} ms (goal < 300 ms), {t['first_since_open']:.0f} ms after the page was opened "
        f"(bench_web_page.py: bodies, and another checkout side by side)"
    )


if __name__ == "__main__":
    main()
