"""Token-edit latency as the token scrubber shows it, next to the tokenizer benchmark's
measurement (``LiveDecoder.edit`` alone) on the same clip, interleaved in one run; and the
app's frame time with each screen open.

    python benchmarks/bench_screens.py [--threads 1] [--repeats 15] [--json]

Edits are made by clicking the panel's "Nudge up" button on the headless app; the UI's figure
is read back from the panel (the number the status bar shows). Uses the shipped demo
checkpoint and the procedural demo walk (160 frames at 30 fps). Numbers on a shared machine
are inflated: compare the two columns, measured side by side.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np
import torch


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--repeats", type=int, default=15)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)

    from motionscope.cli.demo import demo_motion
    from motionscope.cli.tokenizer import DEMO_CHECKPOINT
    from motionscope.defaults import load_body_model
    from motionscope.engine.tokenizer import LiveDecoder, MotionTokenizer, load_checkpoint
    from motionscope.engine.token_session import TokenSession
    from motionscope.viewer.ui.driver import Driver
    from motionscope.viewer.ui.platform_headless import HeadlessPlatform
    from motionscope.viewer.ui.screens.registry import open_app

    body = load_body_model()
    tok = MotionTokenizer(load_checkpoint(DEMO_CHECKPOINT))
    walk = demo_motion(body, "walk")
    session = TokenSession(tok, body, motion=walk, name="walk")
    raw = LiveDecoder(tok, session.tokens)
    raw.edit(80, session.ids[80:81].copy())  # warm-up, as the session does
    app = open_app(
        "token-scrubber", session, HeadlessPlatform((1280, 720), delta_time=1 / 30), body_model=body, persist=False
    )
    drive = Driver(app)
    drive.frames(4)
    screen = app.panels[-1].draw.__self__
    rng = np.random.default_rng(0)
    ui_ms, raw_ms, frame_ms, edit_ms = [], [], [], []
    for _ in range(args.repeats):
        start = int(rng.integers(20, session.num_frames - 30))
        screen.selection = (start, start + 1)
        screen.nudge_dim = int(rng.integers(0, 5))
        t = time.perf_counter()  # the click's frames: decode, rebuild the decoded body, draw
        drive.click("tokens.nudge_up" if session.digits()[start, screen.nudge_dim] < 4 else "tokens.nudge_down")
        drive.frames(1)
        edit_ms.append(1e3 * (time.perf_counter() - t))
        ui_ms.append(float(drive.widget("tokens.latency").text))
        t = time.perf_counter()
        raw.edit(start, session.ids[start : start + 1].copy())
        raw_ms.append(1e3 * (time.perf_counter() - t))
        t = time.perf_counter()
        drive.frames(1)
        frame_ms.append(1e3 * (time.perf_counter() - t))
    app.close()
    out = {
        "frames": session.num_frames,
        "threads": args.threads,
        "repeats": args.repeats,
        "ui_decode_ms": statistics.median(ui_ms),
        "live_decoder_ms": statistics.median(raw_ms),
        "joints_ms": session.last.joints_ms,
        "frame_ms_after_edit": statistics.median(frame_ms),
        "edit_frames_ms": statistics.median(edit_ms),
    }
    if args.json:
        print(json.dumps(out))
        return
    print(
        f"{out['frames']}-frame clip, demo checkpoint, {args.threads} thread(s), median of {args.repeats} one-token edits"
    )
    print(f"  decode latency shown in the token scrubber: {out['ui_decode_ms']:6.1f} ms")
    print(f"  LiveDecoder.edit alone (bench_tokenizer):   {out['live_decoder_ms']:6.1f} ms")
    print(f"  app frame after an edit (idle UI):          {out['frame_ms_after_edit']:6.1f} ms")
    print(f"  click to edited body drawn (3 app frames):  {out['edit_frames_ms']:6.1f} ms")


if __name__ == "__main__":
    main()
