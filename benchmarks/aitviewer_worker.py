"""Run by ``bench_aitviewer.py`` in the aitviewer environment (not imported by motionscope):
render a per-frame vertex sequence with aitviewer's HeadlessRenderer and print per-frame ms.

    python aitviewer_worker.py WORK_DIR   (vertices.npy (T, V, 3), faces.npy, camera.json, out: times.json)
"""

import json
import sys
import time
from pathlib import Path

import numpy as np


def main() -> int:
    work = Path(sys.argv[1])
    vertices, faces = np.load(work / "vertices.npy"), np.load(work / "faces.npy")
    setup = json.loads((work / "camera.json").read_text())
    from aitviewer.configuration import CONFIG as C

    C.update_conf({"window_type": "headless", "window_width": setup["size"][0], "window_height": setup["size"][1]})
    from aitviewer.headless import HeadlessRenderer
    from aitviewer.renderables.meshes import Meshes

    viewer = HeadlessRenderer(size=tuple(setup["size"]))
    viewer.scene.add(Meshes(vertices, faces, name="body", color=(0.62, 0.70, 0.84, 1.0)))
    viewer.scene.camera.position = setup["eye"]
    viewer.scene.camera.target = setup["target"]
    viewer.auto_set_camera_target = False
    viewer.get_frame()  # first frame: shader compilation, uploads
    times = []
    for frame in range(vertices.shape[0]):
        viewer.scene.current_frame_id = frame
        start = time.perf_counter()
        image = np.asarray(viewer.get_frame())  # render + read back, as motionscope's side does
        times.append((time.perf_counter() - start) * 1e3)
    viewer.get_frame().save(work / "aitviewer_last.png")
    (work / "times.json").write_text(
        json.dumps({"ms": times, "image_shape": list(image.shape), "gl": viewer.ctx.info["GL_RENDERER"]})
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
