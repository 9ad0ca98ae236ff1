"""The rating page draws bodies as the desktop does (Debian's Chromium, headless, software
WebGL2, driven by Playwright), on the demo study's "punches, followed by kicks" item:

- each view's pixels against the desktop renderer's headless render of the same frame from the
  same camera: the body's silhouette (drawn without the ground) overlaps to IoU > 0.95 and its
  shading matches inside; the whole view (ground and contact shadow too) matches closely;
- the page's cameras are the desktop's framing (``camera.frame_camera``) of each view's own
  motion, and both bodies are framed: at every frame each is inside its view, and their screen
  heights are within a factor of 2 of each other;
- the x-ray skeleton toggle; the body model reaches the browser once and is then cached.
"""

from __future__ import annotations

import dataclasses
import logging
import os
from pathlib import Path

import numpy as np
import pytest

from web_fixtures import CHROMIUM, CHROMIUM_ARGS, snapshot

sync_api = pytest.importorskip("playwright.sync_api")
if not os.path.exists(CHROMIUM):
    pytest.skip("Debian's chromium is not installed (scripts/setup.sh installs it)", allow_module_level=True)

from motionscope.engine.rating.store import Store  # noqa: E402
from motionscope.viewer.web.server import BackgroundServer, create_app  # noqa: E402

#: where the body page's screenshot goes (to look at); default: the test's tmp folder
SCREENSHOT_ENV = "MOTIONSCOPE_WEB_BODY_SCREENSHOT"


@pytest.fixture(scope="module")
def punch_store(tmp_path_factory, default_body) -> Path:
    """The demo study's punch/kick item alone (its clean clip and degraded versions), one rater."""
    from motionscope.assets_procedural.demo_study import demo_study

    spec = demo_study(num_prompts=8, raters=["ann"], body=default_body)
    # that item alone, as a plain study: the demo's repeats and gold items need its other items
    spec = dataclasses.replace(spec, items=[it for it in spec.items if it.actions == ("punch", "kick")], repeats=0)
    path = tmp_path_factory.mktemp("punch") / "demo.db"
    with Store(path, create=True) as store:
        store.create_study(spec)
    return path


@pytest.fixture()
def body_page(punch_store, tmp_path, default_body, caplog):
    with Store(punch_store) as store:
        token = store.create_invite(store.study().id, "ann")
    errors: list[str] = []
    caplog.set_level(logging.INFO, logger="motionscope.web")
    with BackgroundServer(create_app(punch_store, body_model=default_body)) as url, sync_api.sync_playwright() as pw:
        context = pw.chromium.launch_persistent_context(
            str(tmp_path / "profile"),
            executable_path=CHROMIUM,
            args=CHROMIUM_ARGS,
            viewport={"width": 1440, "height": 1000},
            bypass_csp=True,
        )
        page = context.pages[0] if context.pages else context.new_page()
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
        try:
            page.goto(f"{url}/#t={token}")
            show(page, 0)
            yield page, errors, caplog
        finally:
            context.close()


def show(page, index: int) -> dict:
    """Go to item ``index`` (by PgUp / PgDn, as a rater would), paused; returns the trial."""
    current = page.evaluate("window.motionscope.index")
    for _ in range(abs(index - current)):
        page.keyboard.press("PageDown" if index > current else "PageUp")
    page.wait_for_function(
        f"window.motionscope && window.motionscope.trial && window.motionscope.index === {index}"
        f" && window.motionscope.trial.id === window.motionscope.session.trials[{index}].id",
        timeout=60000,
    )
    page.evaluate("window.motionscope.playing = false")
    return page.evaluate("window.motionscope.trial")


def desktop_scene(motion, body, index: int, ground: bool):
    """The desktop rating screen's scene of one motion (``viewer.ui.app``): its body in the
    side's colour, the floor placed under body and x-ray skeleton."""
    from motionscope.viewer.body import body_mesh_node, skeleton_node
    from motionscope.viewer.motion_scene import place_ground
    from motionscope.viewer.scene import BODY_COLORS, Scene

    mesh = body_mesh_node(body, motion, color=BODY_COLORS[index])
    posed = dataclasses.replace(motion, joints=mesh.joints, joint_ids=tuple(range(mesh.joints.shape[1])))
    height = place_ground(Scene(nodes=[mesh, skeleton_node(posed, body_joints_only=True)]))
    return Scene(nodes=[mesh], fps=motion.fps, ground=ground, ground_height=height)


def desktop_render(
    scene, camera: dict, frame: int, size: tuple[int, int], samples: int, shadows: bool = True
) -> np.ndarray:
    """The desktop renderer's image of ``scene``; ``samples``: MSAA, as the page's context has it
    (none on a software rasterizer such as this machine's)."""
    from motionscope.viewer.camera import Camera
    from motionscope.viewer.context import OffscreenTarget, create_headless_context
    from motionscope.viewer.renderer import Renderer

    ctx = create_headless_context()
    try:
        cam = Camera(
            target=np.array(camera["target"], np.float64),
            yaw=camera["yaw"],
            pitch=camera["pitch"],
            distance=camera["distance"],
            fov_y=camera["fovY"],
        )
        target = OffscreenTarget(ctx, size, samples=samples)
        renderer = Renderer(ctx, shadows=shadows)
        renderer.render(scene, cam, frame, target=target.fbo)
        image = target.read().astype(int)
        renderer.release()
        target.release()
        return image
    finally:
        ctx.release()


def silhouette(image: np.ndarray) -> np.ndarray:
    """Pixels that are not the background (views drawn without the ground: the body alone)."""
    from motionscope.viewer.scene import Scene

    return np.abs(image - np.array(Scene.background) * 255).max(axis=2) > 12


def stored_motions(path, trial_id: int) -> dict:
    with Store(path) as store:
        a = store.assignment(trial_id)
        return {side: store.sequence_motion(a.sequence_id(side)) for side in a.sides}


def test_the_page_draws_each_body_as_the_desktop_renders_it(body_page, punch_store, default_body, tmp_path):
    page, errors, _ = body_page
    trial = show(page, 0)
    motions = stored_motions(punch_store, trial["id"])
    bare, full = snapshot(page, ground=False, time_s=1.5), snapshot(page, ground=True, time_s=1.5)
    samples = 4 if page.evaluate("window.motionscope.stage.gl.getContextAttributes().antialias") else 0
    for i, side in enumerate(("left", "right")):
        web = bare["views"][side]
        h, w = web.shape[:2]
        frame = bare["frames"][i]
        camera = bare["cameras"][side]
        desk = desktop_render(
            desktop_scene(motions[side], default_body, i, ground=False), camera, frame, (w, h), samples
        )
        a, b = silhouette(web), silhouette(desk)
        iou = (a & b).sum() / (a | b).sum()
        assert a.sum() > 2000, side  # a body, not a speck
        print(f"{side}: silhouette IoU {iou:.4f}")
        assert iou > 0.95, (side, iou)
        inside = a & b
        assert np.abs(web - desk)[inside].mean() < 3.0, side  # lit the same (0-255)
        scene = desktop_scene(motions[side], default_body, i, ground=True)
        desk_full = desktop_render(scene, camera, frame, (w, h), samples)
        diff = np.abs(full["views"][side] - desk_full)
        assert diff.mean() < 1.5 and (diff.max(axis=2) > 32).mean() < 0.01, (side, diff.mean())
        # the contact shadow is the desktop's: where the desktop's shadow darkens the ground,
        # the page matches the shadowed render, not the one without shadows
        unshadowed = desktop_render(scene, camera, frame, (w, h), samples, shadows=False)
        shadow = np.abs(desk_full - unshadowed).max(axis=2) > 8
        assert shadow.sum() > 200, side
        assert diff[shadow].mean() < 3.0, side
        assert np.abs(full["views"][side] - unshadowed)[shadow].mean() > 8.0, side
    shot = Path(os.environ.get(SCREENSHOT_ENV) or tmp_path / "rating-page-bodies.png")
    page.screenshot(path=str(shot))
    print(f"screenshot: {shot}")
    assert not errors, errors


def test_each_view_frames_its_own_motion_with_the_desktops_framing(body_page, punch_store, default_body):
    """Every trial of the item: the cameras are ``frame_camera`` of each view's own motion, and
    at frames over the whole clip both bodies are inside their views, at screen heights within
    a factor of 2 of each other."""
    from motionscope.viewer.camera import frame_camera

    page, errors, _ = body_page
    total = page.evaluate("window.motionscope.session.total")
    for index in range(total):
        trial = show(page, index)
        motions = stored_motions(punch_store, trial["id"])
        duration = page.evaluate("window.motionscope.duration")
        for time_s in np.linspace(0.0, duration, 6):
            snap = snapshot(page, ground=False, time_s=float(time_s))
            heights = {}
            for side in ("left", "right"):
                mask = silhouette(snap["views"][side])
                ys, xs = np.nonzero(mask)
                h, w = mask.shape
                assert len(ys) > 500, (index, side, time_s)
                assert ys.min() > 0 and xs.min() > 0 and ys.max() < h - 1 and xs.max() < w - 1, (index, side, time_s)
                heights[side] = ys.max() - ys.min()
            ratio = heights["left"] / heights["right"]
            assert 0.5 < ratio < 2.0, (index, time_s, heights)
        aspect = snap["rects"]["left"][2] / snap["rects"]["left"][3]
        for i, side in enumerate(("left", "right")):
            want = frame_camera([desktop_scene(motions[side], default_body, i, ground=True).extent()], aspect, "auto")
            got = page.evaluate(f"window.motionscope.views.{side}.camera")
            assert (
                got["follow"] == want.follow
                and page.evaluate(f"window.motionscope.viewpoint.{side}") == want.preset_name
            )
            assert abs(got["distance"] - want.distance) < 0.02 * want.distance  # the page's aspect is rounded
            assert (got["yaw"], got["pitch"]) == (want.yaw, want.pitch)
    assert not errors, errors


def test_the_skeleton_toggle_shows_the_skeleton_inside_the_body(body_page):
    page, errors, _ = body_page
    show(page, 0)

    def side_colours(snap):  # the skeleton's left (orange) and right (blue) bones
        out = []
        for side in ("left", "right"):
            img = snap["views"][side]
            r, g, b = img[..., 0], img[..., 1], img[..., 2]
            out.append(((r > 170) & (r - b > 90) & (g < 150)).sum() + ((b > 150) & (b - r > 90)).sum())
        return out

    assert all(n < 30 for n in side_colours(snapshot(page, time_s=1.0)))
    page.keyboard.press("x")
    assert page.is_checked("#skeleton")
    assert all(n > 100 for n in side_colours(snapshot(page, time_s=1.0)))
    page.click("#skeleton")
    assert all(n < 30 for n in side_colours(snapshot(page, time_s=1.0)))
    assert not errors, errors


def test_the_body_model_reaches_the_browser_once_and_is_cached(body_page):
    page, errors, caplog = body_page

    def body_requests():
        records = caplog.get_records("setup") + caplog.records  # the page opened in the fixture
        return [r.getMessage() for r in records if r.name == "motionscope.web" and "/api/body/" in r.getMessage()]

    assert len(body_requests()) == 1 and " 200 " in body_requests()[0]
    show(page, 1)
    page.reload()
    show(page, 0)
    assert len(body_requests()) == 1, body_requests()  # the reload took it from the browser's cache
    assert not errors, errors
