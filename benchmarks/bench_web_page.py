"""How fast the rating page puts an item on the screen, in Debian's Chromium (headless,
software WebGL and compositing), timed to the frame the browser composites:

    .venv/bin/python benchmarks/bench_web_page.py [--repeats 3] [--old-tree DIR]

For each store -- ``skeletons`` (the web tests' study: 20-second joint clips, drawn as
skeletons) and ``bodies`` (the demo study's SMPL-X parameter clips, drawn as skinned bodies) --
``motionscope serve`` runs in its own process and a fresh browser profile (nothing cached)
opens a rater's link once the server has prepared the first items (as it does when it
starts, before raters come). Three figures per run, each from asking for the item to the browser
compositing the frame that shows both motions (two ``requestAnimationFrame``s after drawing):

- first: the first item after the page opens (the page's start-up, WebGL's included, before it);
- cold: an item in a running page that was not prefetched (the page's caches emptied first);
- prefetched: the next items, fetched while the one before was shown (median of three).

``--old-tree DIR`` also runs the page of another checkout (e.g. ``git archive main``
unpacked: its two WebGL contexts, skeletons only) over the same stores, interleaved run by run
with this one, so the figures are side by side under the same load.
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

import httpx

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
from web_fixtures import CHROMIUM, CHROMIUM_ARGS, make_store  # noqa: E402

from motionscope.engine.rating.store import Store  # noqa: E402

#: The package folders of a checkout, mapped under ``motionscope`` (pyproject.toml's package-dir).
PACKAGE_DIRS = ("engine", "viewer", "shaders", "assets_procedural")


def old_package(tree: Path, into: Path) -> Path:
    """A folder to put on PYTHONPATH that imports ``motionscope`` from checkout ``tree``."""
    pkg = into / "motionscope"
    pkg.mkdir(parents=True)
    for entry in (tree / "motionscope").iterdir():
        (pkg / entry.name).symlink_to(entry.resolve())
    for name in PACKAGE_DIRS:
        (pkg / name).symlink_to((tree / name).resolve())
    return into


def free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def serve(store: Path, pythonpath: Path | None) -> tuple[subprocess.Popen, str]:
    port = free_port()
    env = dict(os.environ)
    if pythonpath is not None:
        env["PYTHONPATH"] = str(pythonpath)
    # run from the store's folder: ``-m`` puts the working directory first on sys.path, and a
    # checkout's own motionscope/ folder there would shadow the PYTHONPATH one
    proc = subprocess.Popen(
        [sys.executable, "-m", "motionscope", "serve", str(store), "--port", str(port), "--quiet"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        env=env,
        cwd=store.parent,
    )
    url = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        try:
            httpx.get(url + "/", timeout=1.0)
            code = pythonpath / "motionscope" if pythonpath is not None else Path(__file__).resolve().parent.parent
            print(f"serving {store.name} with the code in {code}", file=sys.stderr)
            return proc, url
        except httpx.HTTPError:
            if proc.poll() is not None:
                raise SystemExit(f"server exited: {proc.stderr.read().decode()}") from None
            time.sleep(0.2)
    proc.kill()
    raise SystemExit("server did not start within 120 s")


def warm(url: str, token: str) -> None:
    """Wait for what a server does when it starts, before any rater comes: its body model
    loaded and the first items' motions prepared (a long-running server has them ready)."""
    with httpx.Client(base_url=url, headers={"Authorization": f"Bearer {token}"}, timeout=300) as c:
        trials = c.get("/api/session").json()["trials"]
        for t in trials[:2]:
            for side in t["sides"]:
                c.get(f"/api/trials/{t['id']}/motion/{side}").raise_for_status()


def body_store(path: Path) -> Path:
    """The demo study's first prompts (parameter clips: skinned bodies on the page), one rater."""
    from motionscope.assets_procedural.demo_study import demo_study

    spec = demo_study(num_prompts=3, raters=["browser"])
    with Store(path, create=True) as store:
        store.create_study(spec)
    return path


def page_timing(url: str, token: str, profile: Path) -> dict:
    """One fresh browser: the first item, three prefetched ones, then one not prefetched (ms)."""
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        ctx = pw.chromium.launch_persistent_context(
            str(profile),
            executable_path=CHROMIUM,
            args=CHROMIUM_ARGS,
            viewport={"width": 1440, "height": 1000},
            bypass_csp=True,
        )
        page = ctx.pages[0] if ctx.pages else ctx.new_page()
        page.goto(f"{url}/#t={token}")
        shown = (
            "window.motionscope && window.motionscope.metrics.trialLoad.length >= {k} && "
            "window.motionscope.metrics.trialLoad[{k} - 1].shown !== undefined"
        )
        page.wait_for_function(shown.format(k=1), timeout=120000)
        for k in range(2, 5):
            page.wait_for_timeout(800)  # the prefetch of the next item has time to land
            page.keyboard.press("PageDown")
            page.wait_for_function(shown.format(k=k), timeout=120000)
        page.wait_for_timeout(800)
        page.evaluate(
            "window.motionscope.motionCache.clear(); window.motionscope.trialCache.clear();"
            " if (window.motionscope.cameraCache) window.motionscope.cameraCache.clear()"
        )  # nothing prefetched
        page.keyboard.press("PageDown")
        page.wait_for_function(shown.format(k=5), timeout=120000)
        loads = page.evaluate("window.motionscope.metrics.trialLoad")
        ctx.close()
    return {
        "first": loads[0]["shown"],
        "first_since_open": loads[0]["sinceOpen"],
        "prefetched": statistics.median(d["shown"] for d in loads[1:4]),
        "cold": loads[4]["shown"],
        "cold_parts": {k: loads[4][k] for k in ("fetch", "decode", "uploadDraw")},
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3, help="runs per page and store (interleaved)")
    ap.add_argument("--old-tree", type=Path, default=None, help="a checkout whose page to time side by side")
    args = ap.parse_args()
    if not os.path.exists(CHROMIUM):
        raise SystemExit("needs Debian's chromium (scripts/setup.sh installs it)")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        stores = {
            "skeletons": make_store(tmp / "skeletons.db", n_items=6, raters=["browser"])[0],
            "bodies": body_store(tmp / "bodies.db"),
        }
        pages = {"this": None}
        if args.old_tree is not None:
            pages["old"] = old_package(args.old_tree.resolve(), tmp / "old")
        results: dict[tuple[str, str], list[dict]] = {}
        load = []
        for store_name, store in stores.items():
            for run in range(args.repeats):
                for page_name, pythonpath in pages.items():
                    copy = tmp / f"{store_name}-{page_name}-{run}.db"
                    copy.write_bytes(store.read_bytes())  # nothing rated, nothing encoded yet
                    with Store(copy) as s:
                        token = s.create_invite(s.study().id, "browser")
                    proc, url = serve(copy, pythonpath)
                    try:
                        warm(url, token)
                        load.append(os.getloadavg()[0])
                        results.setdefault((store_name, page_name), []).append(
                            page_timing(url, token, tmp / f"profile-{store_name}-{page_name}-{run}")
                        )
                    finally:
                        proc.terminate()
                        proc.wait(timeout=30)
        print(
            f"page: time from asking for an item to the browser compositing the frame that shows it, ms "
            f"(median [min-max] of {args.repeats} fresh browsers; Chromium {CHROMIUM}, software WebGL; "
            f"load average {min(load):.1f}-{max(load):.1f} on {os.cpu_count()} cores)"
        )
        for (store_name, page_name), runs in results.items():

            def fig(key, runs=runs):
                values = [r[key] for r in runs]
                return f"{statistics.median(values):.0f} [{min(values):.0f}-{max(values):.0f}]"

            label = "this page (one WebGL context)" if page_name == "this" else f"{args.old_tree} (two contexts)"
            print(
                f"  {store_name:9s} {label}: first item {fig('first')} (goal < 300), not prefetched {fig('cold')} "
                f"(goal < 200), prefetched {fig('prefetched')}; first item on screen {fig('first_since_open')} "
                f"after the page was opened"
            )


if __name__ == "__main__":
    main()
