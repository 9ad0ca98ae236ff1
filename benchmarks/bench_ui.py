"""UI frame time: the whole app (menu, dock space, scene + timeline panels, status bar, 3D
viewports) rendered headless at 1280x720 on this machine's GL (llvmpipe without a GPU).

Scenarios, measured in one run so the ratios are fair:
  one body           single layout, one skinned body mesh, full UI
  side-by-side       the rating layout: two bodies in two viewports, full UI
  side-by-side, 3D   the same two viewports drawn by the Renderer alone (no UI): the UI's cost
                     is the difference
  20k frames         one body playing a 20,000-frame motion: load time, frame-time spread and
                     memory growth over the run

Per frame: wall time (GPU work included: glFinish each frame), main-thread CPU time
(Python + driver calls on the main thread; llvmpipe's raster threads excluded), CPU time of
all threads (the raster threads included: on a loaded machine the steadiest figure of the
work a frame takes) and the part spent building the UI in Python/imgui. Playback runs with a
fixed 1/60 s step.

    .venv/bin/python benchmarks/bench_ui.py [--frames 120] [--size 1280x720]
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import time

import numpy as np


def walk(frames: int, speed: float):
    """The demo's walk cycle, tiled to ``frames`` frames (it walks on in a straight line)."""
    from motionscope.cli.demo import simple_walk
    from motionscope.engine.motion import Motion

    base = simple_walk(seconds=4.0, speed=speed)
    reps = -(-frames // base.num_frames)
    step = base.transl[-1] - base.transl[0] + (base.transl[1] - base.transl[0])
    transl = np.concatenate([base.transl + i * step * np.array([0, 0, 1]) for i in range(reps)])[:frames]
    return Motion(
        fps=base.fps,
        global_orient=np.tile(base.global_orient, (reps, 1))[:frames],
        body_pose=np.tile(base.body_pose, (reps, 1))[:frames],
        transl=transl,
        meta={"source": f"walk x{frames}"},
    )


def rss_mb() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def measure(step, ctx, frames: int, app=None) -> dict:
    for _ in range(10):  # warm-up: uploads, shader compiles, dock layout
        step()
    ctx.finish()
    walls, cpus, totals, uis = [], [], [], []
    for _ in range(frames):
        w0, c0, p0 = time.perf_counter(), time.thread_time(), time.process_time()
        step()
        ctx.finish()
        walls.append(time.perf_counter() - w0)
        cpus.append(time.thread_time() - c0)
        totals.append(time.process_time() - p0)
        if app is not None:
            uis.append(app.timings["ui"])
    out = {
        "wall_ms": 1e3 * statistics.median(walls),
        "wall_p95_ms": 1e3 * float(np.percentile(walls, 95)),
        "wall_max_ms": 1e3 * max(walls),
        "cpu_ms": 1e3 * statistics.median(cpus),
        "all_cpu_ms": 1e3 * statistics.median(totals),
    }
    out["ui_ms"] = 1e3 * statistics.median(uis) if uis else float("nan")
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--frames", type=int, default=120)
    parser.add_argument("--size", default="1280x720")
    parser.add_argument("--long-frames", type=int, default=20000)
    args = parser.parse_args()
    size = tuple(int(v) for v in args.size.split("x"))

    from motionscope.defaults import load_body_model
    from motionscope.viewer.context import create_headless_context
    from motionscope.viewer.motion_scene import motion_nodes
    from motionscope.viewer.renderer import Renderer
    from motionscope.viewer.scene import Scene
    from motionscope.viewer.ui.app import App
    from motionscope.viewer.ui.platform_headless import HeadlessPlatform

    body = load_body_model()
    ctx = create_headless_context()
    print(
        f"GL: {ctx.info['GL_RENDERER']}; {size[0]}x{size[1]}; {args.frames} frames per scenario; "
        f"{os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f}"
    )
    results = {}

    def run_app(name, motions, layout):
        app = App(HeadlessPlatform(size, ctx=ctx), body_model=body, layout=layout, persist=False)
        for i, m in enumerate(motions):
            app.add_motion(m, f"body {i}")
        app.state.playback.playing = True
        results[name] = measure(app.step, ctx, args.frames, app)
        app.close()

    run_app("one body + UI", [walk(240, 1.2)], "single")
    run_app("side-by-side, two bodies + UI", [walk(240, 1.2), walk(240, 0.9)], "side-by-side")

    # The same two viewports without the UI: Renderer straight into an offscreen target.
    from motionscope.viewer.context import OffscreenTarget
    from motionscope.viewer.ui.viewports import Viewports, Rect

    renderer = Renderer(ctx)
    target = OffscreenTarget(ctx, size, samples=0)
    scenes = [Scene(nodes=motion_nodes(m, body, show="both")[:1]) for m in (walk(240, 1.2), walk(240, 0.9))]
    views = Viewports()
    views.layout(Rect(0, 24, size[0] * 0.74, size[1] - 24 - 150), 2)  # the app's central area
    # The app's linked cameras: two walks open with the follow camera, each view following
    # its own body (a view whose body fills less of it would understate the UI's cost).
    views.frame([0, 1], [scene.extent() for scene in scenes], 0, preset="auto")
    frame = [0]

    background = tuple(scenes[0].background)

    def step3d():
        # As the app draws its views: one whole-target clear to their background, no clear per view.
        target.fbo.use()
        target.fbo.clear(*background, 0.0, depth=1.0)
        views.draw(
            renderer, [[(s, frame[0] % 240)] for s in scenes], target.fbo, (1.0, 1.0), size[1], cleared=background
        )
        frame[0] += 1

    results["side-by-side, two bodies, 3D only"] = measure(step3d, ctx, args.frames)
    renderer.release()
    target.release()

    # A 20,000-frame motion: load (forward kinematics for every frame, one GPU upload), then play.
    long = walk(args.long_frames, 1.2)
    app = App(HeadlessPlatform(size, ctx=ctx), body_model=body, persist=False)
    t0 = time.perf_counter()
    app.add_motion(long, "long walk")
    app.step()
    ctx.finish()
    load_s = time.perf_counter() - t0
    app.state.playback.playing = True
    app.state.playback.speed = 4.0  # cover more of the clip
    rss0 = rss_mb()
    long_result = measure(app.step, ctx, args.frames * 2, app)
    rss1 = rss_mb()
    app.close()
    results[f"{args.long_frames}-frame motion + UI"] = long_result
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024

    print(
        f"\n{'scenario':40s} {'wall ms':>8s} {'p95':>7s} {'max':>7s} {'fps':>6s} {'main-thread CPU ms':>19s} "
        f"{'all-threads CPU ms':>19s} {'UI build ms':>12s}"
    )
    for name, r in results.items():
        print(
            f"{name:40s} {r['wall_ms']:8.1f} {r['wall_p95_ms']:7.1f} {r['wall_max_ms']:7.1f} "
            f"{1e3 / r['wall_ms']:6.1f} {r['cpu_ms']:19.1f} {r['all_cpu_ms']:19.1f} {r['ui_ms']:12.1f}"
        )
    sbs, only3d = results["side-by-side, two bodies + UI"], results["side-by-side, two bodies, 3D only"]
    print(
        f"\nUI cost in the side-by-side layout: {sbs['wall_ms'] - only3d['wall_ms']:.1f} ms per frame "
        f"({sbs['wall_ms'] / only3d['wall_ms']:.2f}x the 3D-only frame)"
    )
    print(
        f"{args.long_frames}-frame motion: loaded and first frame drawn in {load_s:.1f} s; "
        f"memory {rss0:.0f} -> {rss1:.0f} MB over {args.frames * 2} frames played (peak RSS {peak:.0f} MB)"
    )
    print("Figures depend on machine load: re-measure on a quiet machine.")


if __name__ == "__main__":
    main()
