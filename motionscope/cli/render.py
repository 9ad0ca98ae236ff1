"""``motionscope render FILE... --out OUT.png|OUT.mp4``: the viewer's renderer, headless.

One frame to a PNG (``--frame K``) or the clip to an MP4 (imageio + imageio-ffmpeg, a
progress bar on stderr). Motions with SMPL-X parameters show as a skinned body, joint files
as a skeleton (``--show``). Several files are overlaid (``--layout single``) or drawn in
columns (``--layout side-by-side``), framed together as the viewer's linked cameras frame
them: one angle and distance, each view keeping its own motion in frame. Runs with no display (EGL; Mesa's
llvmpipe on a machine without a GPU). Prints the written path on stdout (``--json``: a
JSON object with path, frames, size, fps).
"""

from __future__ import annotations

import argparse
import os
import time

from motionscope.cli.common import (
    UserError,
    add_body_model_argument,
    add_bvh_arguments,
    body_model_from_args,
    bvh_options,
    log,
    parse_size,
    print_json,
)
from motionscope.engine.io.formats import INPUT_FORMATS
from motionscope.viewer.options import CAMERA_CHOICES, LAYOUTS, SHOW_CHOICES


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "render",
        help="render motion files to a PNG or an MP4, headless",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("files", nargs="+", metavar="FILE", help="motion files (anything `motionscope info` reads)")
    parser.add_argument("--out", required=True, help="output .png (one frame) or .mp4 (the clip)")
    parser.add_argument("--frame", type=int, default=None, help="frame to render to a PNG (default: the middle frame)")
    parser.add_argument("--start", type=int, default=0, help="first frame of a video (default 0)")
    parser.add_argument("--end", type=int, default=None, help="frame after the last of a video (default: all)")
    parser.add_argument("--size", default="1280x720", help="image size WxH in pixels (default 1280x720)")
    parser.add_argument(
        "--camera",
        choices=("auto",) + CAMERA_CHOICES,
        default="auto",
        help="camera preset; the fixed ones frame the whole motion, follow tracks "
        "the body's root (default auto: follow for clips that travel more "
        "than 2.5 m, else three_quarter)",
    )
    parser.add_argument(
        "--layout",
        choices=LAYOUTS,
        default="single",
        help="several files: overlaid in one view, or side by side (default single)",
    )
    parser.add_argument(
        "--show",
        choices=SHOW_CHOICES,
        default="auto",
        help="body mesh, skeleton or both (default auto: mesh for SMPL-X parameters, skeleton for joint files)",
    )
    parser.add_argument("--labels", action="store_true", help="label the main joints with their names")
    add_body_model_argument(parser)
    parser.add_argument("--fps", type=float, default=None, help="frame rate of the input files (overrides theirs)")
    parser.add_argument("--input-format", choices=INPUT_FORMATS, default="auto", help="input format (default auto)")
    add_bvh_arguments(parser)
    parser.add_argument(
        "--video-fps",
        type=float,
        default=None,
        help="frame rate of the MP4 (default: the motion's, at most 60; frames are skipped evenly to get there)",
    )
    parser.add_argument("--samples", type=int, default=4, help="MSAA samples (0 = off; default 4)")
    parser.add_argument("--json", action="store_true", help="print a JSON object instead of the path")
    parser.set_defaults(func=run)


def _load(args) -> tuple[list, object]:
    from motionscope.engine.io import load_motion
    from motionscope.engine.motion import MotionError

    body_model = None
    motions = []
    options = bvh_options(args)
    for path in args.files:
        try:
            motions.append(load_motion(path, fps=args.fps, input_format=args.input_format, **options))
        except MotionError as err:
            raise UserError(str(err)) from None
    if any(m.has_params for m in motions) or args.show in ("mesh", "both") or args.body_model:
        body_model = body_model_from_args(args)
    return motions, body_model


def build_views(motions, body_model, layout: str, show: str, camera: str, size, labels: bool = False):
    """[(scene, camera, viewport)] for ``layout`` in a target of ``size``."""
    from motionscope.viewer.camera import frame_camera
    from motionscope.viewer.motion_scene import motion_scene
    from motionscope.viewer.renderer import layout_viewports

    try:
        if layout == "side-by-side":
            scenes = [motion_scene([m], body_model, show, labels) for m in motions]
        else:
            scenes = [motion_scene(motions, body_model, show, labels)]
    except ValueError as err:
        raise UserError(str(err)) from None
    viewports = layout_viewports(layout, size, len(scenes))
    # Side by side, the views are framed together, as the viewer's linked cameras are: one
    # angle and distance for all, each following its own motion.
    extents = [s.extent() for s in scenes]
    return [(s, frame_camera(extents, vp[2] / vp[3], camera), vp) for s, vp in zip(scenes, viewports, strict=True)]


def temp_path(out: str) -> str:
    """A hidden temporary file beside ``out`` (same folder, so the final rename is atomic)."""
    folder, name = os.path.split(os.path.abspath(out))
    stem, ext = os.path.splitext(name)
    return os.path.join(folder, f".{stem}.tmp{os.getpid()}{ext}")


def run(args) -> int:
    out = args.out
    ext = os.path.splitext(out)[1].lower()
    if ext not in (".png", ".mp4"):
        raise UserError(f"{out}: output must end in .png (one frame) or .mp4 (a video)")
    folder = os.path.dirname(os.path.abspath(out))
    if not os.path.isdir(folder):
        raise UserError(f"{out}: folder {folder} does not exist")
    size = parse_size(args.size)
    if ext == ".mp4" and (size[0] % 2 or size[1] % 2):  # H.264 in yuv420p needs even sizes
        size = (size[0] + size[0] % 2, size[1] + size[1] % 2)
        log(f"render: video size rounded up to even: {size[0]}x{size[1]}")
    motions, body_model = _load(args)
    views = build_views(motions, body_model, args.layout, args.show, args.camera, size, args.labels)
    num_frames = max(m.num_frames for m in motions)
    camera_name = views[0][1].preset_name
    fps = float(motions[0].fps)

    from motionscope.viewer.context import ContextError, OffscreenTarget, create_headless_context
    from motionscope.viewer.renderer import Renderer

    try:
        ctx = create_headless_context()
    except ContextError as err:
        raise UserError(str(err)) from None
    renderer = Renderer(ctx)
    target = OffscreenTarget(ctx, size, samples=max(0, args.samples))

    def draw(frame: int):
        for scene, camera, viewport in views:
            camera.update(scene.root(frame))
            renderer.render(scene, camera, frame, viewport=viewport, target=target.fbo)
        for _, _, (x, y, _w, h) in views[1:]:  # a thin divider between side-by-side views
            target.fbo.clear(0.55, 0.57, 0.62, 1.0, viewport=(x - 1, y, 2, h))
        return target.read()

    tmp = temp_path(out)
    started = time.perf_counter()
    try:
        if ext == ".png":
            frame = num_frames // 2 if args.frame is None else args.frame
            if not 0 <= frame < num_frames:
                raise UserError(f"{args.files[0]}: --frame {frame} is out of range (0..{num_frames - 1})")
            frames = [frame]
            import imageio.v3 as iio

            iio.imwrite(tmp, draw(frame), extension=".png")
            video_fps = None
        else:
            frames, video_fps = _video_frames(args, num_frames, fps)
            write_video(tmp, frames, video_fps, draw)
        os.replace(tmp, out)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)
        target.release()
        renderer.release()
        ctx.release()
    seconds = time.perf_counter() - started
    if args.json:
        print_json(
            {
                "path": os.path.abspath(out),
                "frames": len(frames),
                "first_frame": frames[0],
                "size": list(size),
                "fps": video_fps,
                "seconds": round(seconds, 3),
                "layout": args.layout,
                "camera": camera_name,
            }
        )
    else:
        print(os.path.abspath(out))
    return 0


def _video_frames(args, num_frames: int, fps: float) -> tuple[list[int], float]:
    start = args.start
    end = num_frames if args.end is None else args.end
    if not 0 <= start < num_frames or not start < end <= num_frames:
        raise UserError(f"{args.files[0]}: frames [{start}, {end}) are not inside the clip's 0..{num_frames}")
    wanted = args.video_fps if args.video_fps else min(fps, 60.0)
    if wanted <= 0:
        raise UserError(f"--video-fps must be positive, got {wanted}")
    step = max(1, round(fps / wanted))
    return list(range(start, end, step)), fps / step


def write_video(path: str, frames: list[int], fps: float, draw) -> None:
    """Write ``draw(frame)`` for each of ``frames`` to an H.264 MP4 at ``fps``, with a progress bar."""
    import imageio.v2 as imageio
    from tqdm import tqdm

    writer = imageio.get_writer(
        path, fps=fps, codec="libx264", quality=8, pixelformat="yuv420p", macro_block_size=2, ffmpeg_log_level="error"
    )
    try:
        for frame in tqdm(frames, desc="render", unit="frame", leave=False):
            writer.append_data(draw(frame))
    finally:
        writer.close()
