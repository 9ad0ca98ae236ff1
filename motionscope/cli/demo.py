"""``motionscope demo [--out DIR]``: the main job on a built-in procedural motion.

With a display, opens the viewer (``motionscope view``) on a generated walk, playing. With no
display (or ``--headless``), renders it headless instead: a PNG of one frame and an MP4 of
the clip, in ``--out`` (default ``./motionscope-demo``), and prints their paths on stdout.
"""

from __future__ import annotations

import argparse
import os

from motionscope.cli.common import UserError, add_body_model_argument, body_model_from_args, log, print_json


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "demo",
        help="open the viewer on a built-in motion (or, headless, render it to PNG + MP4)",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "--out",
        default="motionscope-demo",
        metavar="DIR",
        help="folder for the headless PNG and MP4 (default ./motionscope-demo)",
    )
    parser.add_argument("--action", default="walk", help="procedural action to show (default walk)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the procedural motion (default 0)")
    parser.add_argument("--headless", action="store_true", help="render files even when a display exists")
    parser.add_argument("--size", default="1280x720", help="headless image size WxH (default 1280x720)")
    parser.add_argument(
        "--frames",
        type=int,
        default=None,
        metavar="N",
        help="headless: put only the first N frames in the MP4 (default: the whole clip)",
    )
    add_body_model_argument(parser)
    parser.add_argument("--json", action="store_true", help="print the written paths as JSON")
    parser.set_defaults(func=run)


def demo_motion(body_model, action: str = "walk", seed: int = 0):
    """The demo clip: ``assets_procedural``'s generator, placed on the ground."""
    generate = _procedural_generator()
    if generate is None:
        log("demo: the procedural motion library has no generate_clip; using a simple walk cycle")
        return simple_walk()
    try:
        motion = generate(action, seed=seed, body=body_model)
    except (KeyError, ValueError) as err:
        raise UserError(f"--action {action}: {err}") from None
    motion.meta.setdefault("source", f"procedural:{action}:{seed}")
    return motion


def simple_walk(seconds: float = 4.0, fps: float = 30.0, speed: float = 1.2):
    """A plain sinusoidal walk in SMPL-X parameters, for when assets_procedural cannot make
    one: hips and shoulders swing in opposition, knees bend in the swing phase, the arms hang.
    Feet are not pinned (they slide a little); the procedural library does that properly."""
    import numpy as np

    from motionscope.engine.motion import Motion

    t = np.arange(int(seconds * fps)) / fps
    phase = 2 * np.pi * t * speed / 1.3  # one stride (two steps) per 1.3 m
    pose = np.zeros((len(t), 21, 3), np.float32)
    swing = np.sin(phase)
    pose[:, 0, 0] = -0.45 * swing  # left hip flex (joint 1)
    pose[:, 1, 0] = 0.45 * swing  # right hip (joint 2)
    pose[:, 3, 0] = 0.9 * np.clip(np.sin(phase - 1.2), 0, None)  # left knee, bends in swing
    pose[:, 4, 0] = 0.9 * np.clip(-np.sin(phase - 1.2), 0, None)  # right knee
    pose[:, 15, 2] = -1.25  # left shoulder down from the T-pose
    pose[:, 16, 2] = 1.25  # right shoulder down
    pose[:, 15, 0] = 0.35 * swing  # arms swing against the legs
    pose[:, 16, 0] = -0.35 * swing
    pose[:, 17, 1] = -0.35  # elbows a little bent
    pose[:, 18, 1] = 0.35
    transl = np.stack([np.zeros_like(t), 0.012 * np.cos(2 * phase), speed * t], axis=1)
    motion = Motion(
        fps=fps,
        global_orient=np.zeros((len(t), 3)),
        body_pose=pose.reshape(len(t), 63),
        transl=transl,
        meta={"prompt": "a person walks forward", "labels": ["walk"], "source": "built-in walk cycle"},
    )
    return motion


def _procedural_generator():
    """``generate_clip(action, seed=...) -> Motion`` from assets_procedural, if it exists."""
    import importlib

    for module in ("motionscope.assets_procedural.motions", "motionscope.assets_procedural"):
        try:
            generate = getattr(importlib.import_module(module), "generate_clip", None)
        except ImportError:
            continue
        if generate is not None:
            return generate
    return None


def _can_open_window() -> bool:
    from motionscope.viewer.context import display_available

    if not display_available():
        return False
    try:
        import motionscope.cli.view  # noqa: F401  the app (viewer/ui) may not be installed

        return True
    except ImportError:
        return False


def run(args) -> int:
    body_model = body_model_from_args(args)
    motion = demo_motion(body_model, args.action, args.seed)
    name = f"{args.action} (seed {args.seed})"
    if not args.headless and _can_open_window():
        from motionscope.cli.view import view

        log(f"demo: opening the viewer on a procedural {name}")
        return view([], body_model=body_model, play=True, motions=[(motion, name)])
    if args.frames is not None and args.frames < 1:
        raise UserError(f"--frames: must be at least 1, got {args.frames}")
    return render_headless(motion, body_model, args.out, args.size, args.json, args.frames)


def render_headless(
    motion, body_model, out_dir: str, size_text: str, as_json: bool, max_frames: int | None = None
) -> int:
    """Write ``demo.png`` (middle frame) and ``demo.mp4`` (the clip, or its first
    ``max_frames`` frames) into ``out_dir``; print the paths."""
    from motionscope.cli.common import parse_size
    from motionscope.cli.render import build_views, temp_path, write_video
    from motionscope.viewer.context import ContextError, OffscreenTarget, create_headless_context
    from motionscope.viewer.renderer import Renderer

    size = parse_size(size_text)
    size = (size[0] + size[0] % 2, size[1] + size[1] % 2)
    try:
        os.makedirs(out_dir, exist_ok=True)
    except OSError as err:
        raise UserError(f"{out_dir}: cannot create the output folder ({err.strerror or err})") from None
    log("demo: no display, rendering headless" if not os.environ.get("DISPLAY") else "demo: rendering headless")
    try:
        ctx = create_headless_context()
    except ContextError as err:
        raise UserError(str(err)) from None
    renderer = Renderer(ctx)
    target = OffscreenTarget(ctx, size)
    views = build_views([motion], body_model, "single", "auto", "follow", size)

    def draw(frame: int):
        for scene, camera, viewport in views:
            camera.update(scene.root(frame))
            renderer.render(scene, camera, frame, viewport=viewport, target=target.fbo)
        return target.read()

    import imageio.v3 as iio

    png, mp4 = os.path.join(out_dir, "demo.png"), os.path.join(out_dir, "demo.mp4")
    video_frames = list(range(motion.num_frames if max_frames is None else min(max_frames, motion.num_frames)))
    try:
        for path, write in (
            (png, lambda tmp: iio.imwrite(tmp, draw(motion.num_frames // 2), extension=".png")),
            (mp4, lambda tmp: write_video(tmp, video_frames, motion.fps, draw)),
        ):
            tmp = temp_path(path)
            try:
                write(tmp)
                os.replace(tmp, path)
            finally:
                if os.path.exists(tmp):
                    os.remove(tmp)
    finally:
        target.release()
        renderer.release()
        ctx.release()
    paths = [os.path.abspath(png), os.path.abspath(mp4)]
    if as_json:
        print_json(
            {
                "png": paths[0],
                "mp4": paths[1],
                "frames": len(video_frames),
                "fps": motion.fps,
                "prompt": motion.meta.get("prompt"),
            }
        )
    else:
        print("\n".join(paths))
    return 0
