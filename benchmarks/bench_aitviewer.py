"""The same body motion rendered headless by motionscope and by aitviewer, per-frame ms, in one run.

The demo walk (SMPL-X parameters, the procedural default body: no SMPL model files exist
here) is drawn by motionscope as it draws any body (a skinned mesh, skinned on the GPU from
per-frame joint transforms) and handed to aitviewer as what it can take without SMPL files: a
plain mesh sequence (``Meshes``) of the same faces and per-frame vertices, skinned on the CPU
by motionscope's body model beforehand (not timed). Both render 1280x720 with 4x MSAA from the
same eye and target and read the frame back to host memory; the time per frame is render +
read-back, after one warm-up frame.

aitviewer is a benchmark-only dependency with pins of its own (moderngl-window, pyimgui, PyQt),
so it lives in its own environment, made once:

    python3 -m venv .venv-aitviewer && .venv-aitviewer/bin/pip install /opt/wheels/torch-*.whl aitviewer

Its headless window needs an X display: without $DISPLAY the worker runs under ``xvfb-run``.

    .venv/bin/python benchmarks/bench_aitviewer.py [--frames 120] [--aitviewer-python .venv-aitviewer/bin/python]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

SIZE = (1280, 720)
ROOT = Path(__file__).resolve().parents[1]


def summary(ms: list[float]) -> str:
    ms_sorted = sorted(ms)
    p95 = ms_sorted[int(0.95 * (len(ms_sorted) - 1))]
    return f"median {statistics.median(ms):6.1f} ms, mean {statistics.mean(ms):6.1f}, p95 {p95:6.1f} (n={len(ms)})"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=120)
    parser.add_argument("--aitviewer-python", default=str(ROOT / ".venv-aitviewer" / "bin" / "python"))
    args = parser.parse_args()
    if not Path(args.aitviewer_python).exists():
        raise SystemExit(f"{args.aitviewer_python}: no aitviewer environment (see this file's docstring)")
    import torch

    torch.set_num_threads(1)
    from motionscope.cli.demo import demo_motion
    from motionscope.defaults import load_body_model
    from motionscope.viewer.camera import frame_camera
    from motionscope.viewer.context import OffscreenTarget, create_headless_context
    from motionscope.viewer.motion_scene import motion_scene
    from motionscope.viewer.renderer import Renderer

    body = load_body_model()
    motion = demo_motion(body, "walk").slice(0, args.frames)
    scene = motion_scene([motion], body)
    cam = frame_camera(scene.extent(), SIZE[0] / SIZE[1], "three_quarter")  # a fixed camera for both
    with torch.no_grad():
        params = {k: torch.as_tensor(v) for k, v in motion.params_dict().items() if k != "betas"}
        betas = None if motion.betas is None else torch.as_tensor(motion.betas)
        vertices = body(betas=betas, return_verts=True, **params).vertices.numpy().astype(np.float32)

    ctx = create_headless_context()
    renderer, target = Renderer(ctx), OffscreenTarget(ctx, SIZE, samples=4)
    renderer.render(scene, cam, 0, viewport=(0, 0, *SIZE), target=target.fbo)
    target.read()
    ours = []
    for frame in range(motion.num_frames):
        start = time.perf_counter()
        renderer.render(scene, cam, frame, viewport=(0, 0, *SIZE), target=target.fbo)
        image = target.read()
        ours.append((time.perf_counter() - start) * 1e3)
    gl = ctx.info["GL_RENDERER"]
    target.release()
    renderer.release()
    ctx.release()

    with tempfile.TemporaryDirectory() as work:
        work = Path(work)
        np.save(work / "vertices.npy", vertices)
        np.save(work / "faces.npy", np.asarray(body.faces, np.int32))
        (work / "camera.json").write_text(
            json.dumps(
                {"size": list(SIZE), "eye": [float(v) for v in cam.eye], "target": [float(v) for v in cam.target]}
            )
        )
        command = [args.aitviewer_python, str(Path(__file__).with_name("aitviewer_worker.py")), str(work)]
        if not os.environ.get("DISPLAY"):
            if shutil.which("xvfb-run") is None:
                raise SystemExit("aitviewer needs an X display: install xvfb (xvfb-run) or set DISPLAY")
            command = ["xvfb-run", "-a", "-s", f"-screen 0 {SIZE[0]}x{SIZE[1]}x24"] + command
        res = subprocess.run(command, capture_output=True, text=True, timeout=1800)
        if res.returncode != 0:
            raise SystemExit(f"aitviewer worker failed ({res.returncode}):\n{res.stderr[-3000:]}")
        theirs = json.loads((work / "times.json").read_text())
        shutil.copyfile(work / "aitviewer_last.png", Path(tempfile.gettempdir()) / "bench_aitviewer_last.png")

    print(
        f"{motion.num_frames} frames of the demo walk ({vertices.shape[1]} vertices), {SIZE[0]}x{SIZE[1]}, 4x MSAA, "
        f"render + read-back per frame; load average {os.getloadavg()[0]:.2f}"
    )
    print(f"  motionscope ({gl}, GPU skinning): {summary(ours)}   image {list(image.shape)}")
    print(
        f"  aitviewer   ({theirs['gl']}, per-frame vertices): {summary(theirs['ms'])}   image {theirs['image_shape']}"
    )
    print(f"  aitviewer / motionscope, medians: {statistics.median(theirs['ms']) / statistics.median(ours):.2f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
