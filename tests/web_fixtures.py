"""A small study for the web page's tests: distinctive method names and motion paths (so a
test can scan every response for them), 20-second joint-only clips, two raters with links."""

from __future__ import annotations

import base64
import io
import shutil
from pathlib import Path

from motionscope.engine.motion import Motion
from motionscope.engine.rating.store import Store
from motionscope.engine.rating.study import StudyItem, StudySpec
from rating_fixtures import standing_joints

METHODS = ("methodalpha7", "methodbeta9")
SECRET_DIR = "/secret-motions/do-not-leak"
FRAMES = 600  # 20 s at 30 fps: the clip length the page must show within 200 ms


def web_spec(n_items: int = 3, frames: int = FRAMES, raters=("ann", "bob")) -> StudySpec:
    items = []
    for i in range(n_items):
        actions = ("walk", "wave") if i % 2 == 0 else ("jump",)
        motions = {
            m: Motion(
                fps=30.0,
                joints=standing_joints(frames=frames, seed=10 * i + k),
                meta={"source": f"{SECRET_DIR}/{m}/clip{i}.npz", "method": m},
            )
            for k, m in enumerate(METHODS)
        }
        items.append(
            StudyItem(
                key=f"key-{i}-hidden", prompt=f"prompt {i}: " + " then ".join(actions), actions=actions, motions=motions
            )
        )
    # an organiser's description may well name the methods: the page must never show it
    return StudySpec(
        name="webstudy", items=items, raters=list(raters), seed=3, description=f"{METHODS[0]} against {METHODS[1]}"
    )


def make_store(path: Path, **kwargs) -> tuple[Path, dict[str, str]]:
    """A store at ``path`` holding ``web_spec(**kwargs)``; returns it and a token per rater."""
    with Store(path, create=True) as store:
        info = store.create_study(web_spec(**kwargs))
        tokens = {r: store.create_invite(info.id, r) for r in store.raters(info.id)}
    return path, tokens


def secrets_of(store_path: Path) -> list[str]:
    """Strings no response to a rater may contain: method names, motion paths, item keys,
    content hashes, the store's path."""
    with Store(store_path) as store:
        out = list(METHODS) + [SECRET_DIR, "key-0-hidden", str(store_path), store_path.name]
        out += [r[0] for r in store.db.execute("SELECT content_hash FROM motions")]
    return out


# ---------------------------------------------------------------------------- the browser
#: Debian's Chromium, run headless with software WebGL by the browser tests and benchmarks.
CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]


def snapshot(page, ground: bool = True, time_s: float | None = None) -> dict:
    """The page's one canvas, drawn and read in one task (``window.motionscope.snapshot``),
    at ``time_s`` (default: now): its image and, per side, the view's pixels, camera, frame."""
    import imageio.v3 as iio

    seek = "" if time_s is None else f"window.motionscope.time = {float(time_s)}; "
    snap = page.evaluate(
        f"(() => {{ {seek}return window.motionscope.snapshot({{ground: {'true' if ground else 'false'}}}); }})()"
    )
    image = iio.imread(io.BytesIO(base64.b64decode(snap["url"].split(",", 1)[1])))[..., :3].astype(int)
    snap["views"] = {}
    for side, rect in snap["rects"].items():
        x, y, w, h = (int(round(v * snap["scale"])) for v in rect)
        snap["views"][side] = image[y : y + h, x : x + w]
    return snap
