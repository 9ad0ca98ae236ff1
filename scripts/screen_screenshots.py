"""Regenerate the README screenshots (headless): the viewer, the fit debugger, the token
scrubber and the rating screen.

    .venv/bin/python scripts/screen_screenshots.py [--out docs]

Viewer: the procedural demo walk (a SMPL-X npz) next to CMU 12_01 (from $MOTIONSCOPE_CMU_DIR or
../shared/data/cmu; skipped without it), opened by relative paths from a temporary folder so
no path of this machine shows. Rating screen: the demo study at 1280x720, the screen's target.

Fit debugger: the procedural demo walk's joints fitted by the paper recipe (60 Adam iterations,
a short budget so it is still converging) and the default recipe, side by side, at an
intermediate iteration, a joint hovered. Token scrubber: the demo walk under the shipped demo
checkpoint with a jump's tokens spliced in and one FSQ digit nudged.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np
import torch

SIZE = (1600, 900)


def fit_debugger(body, out: Path, work: Path) -> None:
    from motionscope.cli.demo import demo_motion
    from motionscope.engine.fitting import fit_joints, history_path
    from motionscope.engine.io import save_motion
    from motionscope.viewer.ui.driver import Driver
    from motionscope.viewer.ui.platform_headless import HeadlessPlatform
    from motionscope.viewer.ui.screens.fit_debugger import FitDebugger
    from motionscope.viewer.ui.screens.registry import open_app

    walk = demo_motion(body, "walk").slice(0, 90).with_joints(body)
    paths = []
    for recipe, overrides in (("paper", {"iterations": 60}), ("default", {})):
        result = fit_joints(walk.joints, walk.joint_ids, walk.fps, body, recipe=recipe, history=True, **overrides)
        path = work / recipe / "walk.npz"
        path.parent.mkdir(parents=True, exist_ok=True)
        result.history.save(history_path(path))
        save_motion(result.to_motion(), path)
        paths.append(str(path))
    debugger = FitDebugger.from_files(paths)
    app = open_app("fit-debugger", debugger, HeadlessPlatform(SIZE, delta_time=1 / 30), persist=False)
    try:
        drive = Driver(app)
        drive.frames(4)
        app.state.playback.seek_frame(40)
        debugger.set_progress(0.25)
        drive.frames(2)
        rect, cam = app.viewports.rects[0], app.viewports.cameras[0]
        wrist = debugger.runs[0].joint_names().index("right_wrist")
        p = cam.project(debugger.views[0].predicted.data[40, wrist], (rect.w, rect.h))
        drive.move(rect.x + p[0], rect.y + p[1], frames=3)
        save(app.capture(), out / "screenshot_fit_debugger.png")
    finally:
        app.close()


def viewer(body, out: Path, work: Path) -> None:
    import os
    import shutil

    from motionscope.cli.demo import demo_motion
    from motionscope.engine.io import save_motion
    from motionscope.viewer.ui.app import App
    from motionscope.viewer.ui.driver import Driver
    from motionscope.viewer.ui.platform_headless import HeadlessPlatform

    cmu = Path(os.environ.get("MOTIONSCOPE_CMU_DIR", Path(__file__).resolve().parents[1].parent / "shared/data/cmu"))
    if not (cmu / "12_01.bvh").is_file():
        print(f"viewer screenshot skipped: no {cmu / '12_01.bvh'} (set MOTIONSCOPE_CMU_DIR)")
        return
    save_motion(demo_motion(body, "walk"), work / "walk.npz")
    shutil.copyfile(cmu / "12_01.bvh", work / "12_01.bvh")
    here = os.getcwd()
    os.chdir(work)
    app = App(HeadlessPlatform(SIZE, delta_time=1 / 30), body_model=body, layout="side-by-side", persist=False)
    try:
        app.open_paths(["walk.npz", "12_01.bvh"])
        drive = Driver(app)
        drive.frames(4)
        app.state.playback.seek_frame(app.state.playback.num_frames // 2)
        drive.frames(3)
        save(app.capture(), Path(here) / out / "screenshot_viewer.png")
    finally:
        app.close()
        os.chdir(here)


def rating_screen(body, out: Path, work: Path) -> None:
    from motionscope.cli import main

    store = work / "ratings.db"
    assert main(["study", "create", str(store), "--demo", "--raters", "ann,bob"]) == 0
    from motionscope.engine.rating.session import RatingSession
    from motionscope.engine.rating.store import Store
    from motionscope.viewer.ui.driver import Driver
    from motionscope.viewer.ui.platform_headless import HeadlessPlatform
    from motionscope.viewer.ui.screens.registry import open_app

    with Store(store) as s:
        session = RatingSession(s, rater="ann")
        app = open_app(
            "rating", session, HeadlessPlatform((1280, 720), delta_time=1 / 30), body_model=body, persist=False
        )
        try:
            drive = Driver(app)
            drive.frames(6)
            session.set_label("left", "correct", "all_correct")
            session.set_score("left", 7)
            drive.frames(20)
            save(app.capture(), out / "screenshot_rating.png")
        finally:
            app.close()


def token_scrubber(body, out: Path) -> None:
    from motionscope.cli.demo import demo_motion
    from motionscope.cli.tokenizer import DEMO_CHECKPOINT
    from motionscope.engine.tokenizer import MotionTokenizer, load_checkpoint
    from motionscope.engine.token_session import TokenSession
    from motionscope.viewer.ui.driver import Driver
    from motionscope.viewer.ui.platform_headless import HeadlessPlatform
    from motionscope.viewer.ui.screens.registry import open_app

    tokenizer = MotionTokenizer(load_checkpoint(DEMO_CHECKPOINT))
    walk, jump = demo_motion(body, "walk"), demo_motion(body, "jump")
    session = TokenSession(tokenizer, body, motion=walk, second=jump, name="walk", source="walk.npz")
    app = open_app("token-scrubber", session, HeadlessPlatform(SIZE, delta_time=1 / 30), body_model=body, persist=False)
    try:
        drive = Driver(app)
        drive.frames(4)
        session.splice(10, 40, 70)
        session.nudge(70, 100, 1, 2)
        drive.frames(3)
        screen = app.panels[-1].draw.__self__
        screen.selection = (70, 100)
        app.state.playback.seek_frame(88)
        drive.frames(3)
        save(app.capture(), out / "screenshot_token_scrubber.png")
    finally:
        app.close()


def save(image: np.ndarray, path: Path) -> None:
    from PIL import Image

    path.parent.mkdir(parents=True, exist_ok=True)
    # 256 colours keep a UI capture sharp and well under 300 KB (the README's budget)
    Image.fromarray(image).quantize(256, method=Image.Quantize.FASTOCTREE, dither=Image.Dither.NONE).save(
        path, optimize=True
    )
    print(f"wrote {path} ({path.stat().st_size // 1024} KB)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="docs", help="folder for the PNGs (default docs)")
    args = parser.parse_args()
    from motionscope.defaults import load_body_model

    torch.set_num_threads(1)  # the status bar's latency without thread oversubscription on a shared CPU
    body = load_body_model()
    with tempfile.TemporaryDirectory() as work:
        viewer(body, Path(args.out), Path(work))
        fit_debugger(body, Path(args.out), Path(work))
        rating_screen(body, Path(args.out), Path(work))
    token_scrubber(body, Path(args.out))


if __name__ == "__main__":
    main()
