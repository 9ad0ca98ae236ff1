"""Renderer benchmark: frame time at 1280x720 headless (EGL; llvmpipe without a GPU).

Measures, in one run so ratios compare like with like:
  - one body: skinned mesh + ground grid + contact shadow;
  - side by side: two viewports, each its own scene with a body mesh (the rating layout;
    the UI's cost is measured by the UI's own benchmark);
  - the CPU time per frame spent in Python (the renderer's own code, without the time
    inside moderngl/GL calls), from cProfile;
  - a 20,000-frame motion: load (forward kinematics once + one upload), then play through
    every frame, with the process's resident memory sampled as it goes (it must stay flat)
    and frame-time percentiles at 1280x720 over frames spread across the clip.

Usage:  .venv/bin/python benchmarks/bench_render.py [--frames 120] [--samples 0] [--json]

Figures depend on the machine and its load: re-measure on a quiet machine before quoting.
"""

from __future__ import annotations

import argparse
import cProfile
import json
import os
import pstats
import sys
import time

import numpy as np

SIZE = (1280, 720)


def rss_mb() -> float:
    """Resident set size of this process, MiB (Linux /proc)."""
    with open("/proc/self/statm") as f:
        pages = int(f.read().split()[1])
    return pages * os.sysconf("SC_PAGE_SIZE") / 2**20


def walk_motion(frames: int, fps: float = 30.0, speed: float = 1.2, phase0: float = 0.0):
    """A long sinusoidal walk in SMPL-X parameters (no dependency on the procedural library)."""
    from motionscope.engine.motion import Motion

    t = np.arange(frames) / fps
    ph = 2 * np.pi * t * speed / 1.3 + phase0
    pose = np.zeros((frames, 21, 3), np.float32)
    pose[:, 0, 0], pose[:, 1, 0] = -0.45 * np.sin(ph), 0.45 * np.sin(ph)
    pose[:, 3, 0] = 0.9 * np.clip(np.sin(ph - 1.2), 0, None)
    pose[:, 4, 0] = 0.9 * np.clip(-np.sin(ph - 1.2), 0, None)
    pose[:, 15, 2], pose[:, 16, 2] = -1.25, 1.25
    # Walk in a 4 m circle so a long clip stays near the origin.
    heading = speed * t / 4.0
    transl = np.stack([4.0 * np.sin(heading), np.zeros_like(t), 4.0 * (1 - np.cos(heading))], axis=1)
    orient = np.stack([np.zeros_like(t), heading, np.zeros_like(t)], axis=1)
    return Motion(fps=fps, global_orient=orient, body_pose=pose.reshape(frames, 63), transl=transl)


def time_frames(ctx, draw, frames: list[int]) -> np.ndarray:
    """Wall time per frame (s), GL work included (ctx.finish)."""
    out = []
    for f in frames:
        start = time.perf_counter()
        draw(f)
        ctx.finish()
        out.append(time.perf_counter() - start)
    return np.asarray(out)


def cpu_per_frame(ctx, draw, frames: list[int]) -> float:
    """CPU seconds per frame of the whole process (all llvmpipe threads included): less
    sensitive to other processes than wall time; on an idle machine with N cores the wall
    time is roughly this / N when the rasteriser keeps them busy."""
    start = time.process_time()
    for f in frames:
        draw(f)
    ctx.finish()
    return (time.process_time() - start) / len(frames)


def python_time_per_frame(draw, frames: list[int]) -> float:
    """Seconds per frame spent in Python code (total minus time inside C functions:
    moderngl's GL calls, numpy kernels), measured with cProfile on this thread's CPU clock
    (so time the process spends descheduled on a busy machine is not counted)."""
    profiler = cProfile.Profile(time.thread_time)
    profiler.enable()
    for f in frames:
        draw(f)
    profiler.disable()
    stats = pstats.Stats(profiler)
    total = c_time = 0.0
    for (filename, _, _name), (_, _, tottime, _, _) in stats.stats.items():
        total += tottime
        if filename == "~":  # built-ins and C extension methods
            c_time += tottime
    return (total - c_time) / len(frames)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--frames", type=int, default=120, help="frames timed per layout (default 120)")
    parser.add_argument("--samples", type=int, default=0, help="MSAA samples of the target (default 0, as the app)")
    parser.add_argument("--long-frames", type=int, default=20000, help="length of the long clip (default 20000)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args(argv)

    from motionscope.defaults import load_body_model
    from motionscope.viewer.context import OffscreenTarget, create_headless_context
    from motionscope.viewer.camera import frame_camera
    from motionscope.viewer.motion_scene import motion_scene
    from motionscope.viewer.renderer import Renderer, layout_viewports

    ctx = create_headless_context()
    renderer = Renderer(ctx)
    target = OffscreenTarget(ctx, SIZE, samples=args.samples)
    body = load_body_model()
    clip_len = 300
    single = motion_scene([walk_motion(clip_len)], body)
    pair = [motion_scene([walk_motion(clip_len, phase0=p)], body) for p in (0.0, 1.3)]
    cam_single = frame_camera(single.extent(), SIZE[0] / SIZE[1], "follow")
    viewports = layout_viewports("side-by-side", SIZE, 2)
    cams_pair = [frame_camera(s.extent(), vp[2] / vp[3], "follow") for s, vp in zip(pair, viewports, strict=True)]

    def draw_single(f):
        cam_single.update(single.root(f))
        renderer.render(single, cam_single, f, target=target.fbo)

    def draw_pair(f):
        # As the app draws its views: one whole-target clear (nearly free on llvmpipe), no
        # scissored clear per view (a drawn quad there).
        target.fbo.use()
        target.fbo.clear(*pair[0].background, 0.0, depth=1.0)
        for scene, cam, vp in zip(pair, cams_pair, viewports, strict=True):
            cam.update(scene.root(f))
            renderer.render(scene, cam, f, viewport=vp, target=target.fbo, clear=False)

    frames = [i % clip_len for i in range(args.frames)]
    results = {
        "size": list(SIZE),
        "samples": target.samples,
        "renderer": ctx.info["GL_RENDERER"],
        "vertices_per_body": int(body.num_vertices),
        "triangles_per_body": int(len(body.faces)),
    }
    for name, draw in (("one_body", draw_single), ("side_by_side", draw_pair)):
        time_frames(ctx, draw, frames[:10])  # warm-up: uploads, shader compiles
        t = time_frames(ctx, draw, frames)
        results[name] = {
            "frame_ms_mean": round(1e3 * t.mean(), 2),
            "frame_ms_p95": round(1e3 * np.percentile(t, 95), 2),
            "fps": round(1.0 / t.mean(), 1),
            "cpu_ms_per_frame_all_threads": round(1e3 * cpu_per_frame(ctx, draw, frames), 2),
            "python_ms_per_frame": round(1e3 * python_time_per_frame(draw, frames[:60]), 3),
        }

    # ---- the long clip: load once, then play every frame with memory sampled
    long_t0 = time.perf_counter()
    long_motion = walk_motion(args.long_frames)
    rss_before = rss_mb()
    load_start = time.perf_counter()
    long_scene = motion_scene([long_motion], body)
    build_s = time.perf_counter() - load_start
    cam_long = frame_camera(long_scene.extent(), SIZE[0] / SIZE[1], "follow")
    small = OffscreenTarget(ctx, (64, 36), samples=0)  # playing every frame: vertex work, not fill

    def draw_long(f, fbo=small.fbo, vp=None):
        cam_long.update(long_scene.root(f))
        renderer.render(long_scene, cam_long, f, viewport=vp, target=fbo)

    upload_start = time.perf_counter()
    draw_long(0)
    ctx.finish()
    upload_s = time.perf_counter() - upload_start
    rss_loaded = rss_mb()
    samples_rss = []
    play_start = time.perf_counter()
    for f in range(args.long_frames):
        draw_long(f)
        if f % 1000 == 0:
            ctx.finish()
            samples_rss.append(rss_mb())
    ctx.finish()
    play_s = time.perf_counter() - play_start
    rss_after = rss_mb()
    spread = np.linspace(0, args.long_frames - 1, 200).astype(int).tolist()
    t_long = time_frames(ctx, lambda f: draw_long(f, target.fbo), spread)
    results["long_clip"] = {
        "frames": args.long_frames,
        "build_s": round(build_s, 2),
        "first_draw_upload_s": round(upload_s, 3),
        "rss_mb_before_load": round(rss_before, 1),
        "rss_mb_loaded": round(rss_loaded, 1),
        "rss_mb_after_playing_all_frames": round(rss_after, 1),
        "rss_mb_growth_while_playing": round(max(samples_rss) - samples_rss[0], 1),
        "play_all_frames_64x36_s": round(play_s, 1),
        "frame_ms_1280x720_p50": round(1e3 * np.percentile(t_long, 50), 2),
        "frame_ms_1280x720_p99": round(1e3 * np.percentile(t_long, 99), 2),
        "frame_ms_1280x720_max": round(1e3 * t_long.max(), 2),
        "total_s": round(time.perf_counter() - long_t0, 1),
    }
    small.release()
    target.release()
    renderer.release()
    ctx.release()

    if args.json:
        print(json.dumps(results))
        return 0
    print(
        f"renderer: {results['renderer']}  {SIZE[0]}x{SIZE[1]}  MSAA {results['samples']}  "
        f"body {results['vertices_per_body']} vertices / {results['triangles_per_body']} triangles"
    )
    for name in ("one_body", "side_by_side"):
        r = results[name]
        print(
            f"{name:13s} {r['frame_ms_mean']:7.2f} ms/frame (p95 {r['frame_ms_p95']:.2f})  {r['fps']:6.1f} fps   "
            f"CPU {r['cpu_ms_per_frame_all_threads']:.2f} ms/frame (all threads)   "
            f"Python {r['python_ms_per_frame']:.3f} ms/frame"
        )
    lc = results["long_clip"]
    print(
        f"{lc['frames']}-frame clip: scene built in {lc['build_s']} s (FK once), uploaded on first draw in "
        f"{lc['first_draw_upload_s']} s; RSS {lc['rss_mb_before_load']} -> {lc['rss_mb_loaded']} MiB loaded, "
        f"{lc['rss_mb_after_playing_all_frames']} MiB after playing all frames "
        f"(growth while playing {lc['rss_mb_growth_while_playing']} MiB)"
    )
    print(
        f"  played all frames at 64x36 in {lc['play_all_frames_64x36_s']} s; at 1280x720 over the clip: "
        f"p50 {lc['frame_ms_1280x720_p50']} ms, p99 {lc['frame_ms_1280x720_p99']} ms, max {lc['frame_ms_1280x720_max']} ms"
    )
    print("(figures depend on machine load: re-measure on a quiet machine)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
