"""A travelling CMU clip side by side with a procedural body that stays in place: each stays
inside its view at its first, middle and last frame, drawn by ``motionscope render`` and by the
app (``view``, cameras linked), at 1280x720 and at a tall 1000x900. And the rating screen on
the demo's punch/kick item, one of whose motions travels ~5 m: both bodies framed, at screen
heights within a factor of 2 of each other."""

from __future__ import annotations

import numpy as np
import pytest

from motionscope.engine.io import load_motion
from motionscope.viewer.scene import BodyMeshNode

SIZES = [(1280, 720), (1000, 900)]


@pytest.fixture(scope="module")
def motions(cmu_dir, default_body):
    from motionscope.cli.demo import demo_motion

    cmu = load_motion(cmu_dir / "12_01.bvh")
    lo, hi = np.nanmin(cmu.joints[:, 0], axis=0), np.nanmax(cmu.joints[:, 0], axis=0)
    assert np.hypot(hi[0] - lo[0], hi[2] - lo[2]) > 3.0  # it does travel: the case this is about
    wave = demo_motion(default_body, "wave")  # stays in place: alone it gets the three-quarter view
    return [wave, cmu]


def skinned_vertices(node: BodyMeshNode, frame: int) -> np.ndarray:
    """(V, 3) the mesh as the GPU skins it at ``frame``."""
    transforms = node.transforms[node.frame_index(frame)]  # (55, 3, 4)
    rest = np.concatenate([node.rest_vertices, np.ones((len(node.rest_vertices), 1), np.float32)], axis=1)
    out = np.zeros((len(rest), 3))
    for k in range(node.skin_joints.shape[1]):
        out += node.skin_weights[:, k : k + 1] * np.einsum("vij,vj->vi", transforms[node.skin_joints[:, k]], rest)
    return out


@pytest.mark.parametrize("size", SIZES)
def test_render_side_by_side_keeps_each_body_inside_its_view(motions, default_body, size):
    from motionscope.cli.render import build_views
    from motionscope.viewer.context import OffscreenTarget, create_headless_context
    from motionscope.viewer.renderer import Renderer

    views = build_views(motions, default_body, "side-by-side", "auto", "auto", size)
    assert [cam.preset_name for _, cam, _ in views] == ["follow", "follow"]
    ctx = create_headless_context()
    renderer, target = Renderer(ctx), OffscreenTarget(ctx, size, samples=0)
    try:
        for scene, _, _ in views:
            scene.ground = False  # only the body differs from the background
        last = max(m.num_frames for m in motions) - 1
        for frame in (0, last // 2, last):
            target.fbo.clear(0.0, 0.0, 0.0, 1.0)
            for scene, camera, viewport in views:
                camera.update(scene.root(frame))
                renderer.render(scene, camera, frame, viewport=viewport, target=target.fbo)
            image = target.read().astype(np.int16)
            for index, (scene, _, (x, y, w, h)) in enumerate(views):
                top = size[1] - (y + h)
                view = image[top : top + h, x : x + w]
                body = np.abs(view - np.array(scene.background) * 255).max(axis=2) > 24
                what = f"view {index} at {size[0]}x{size[1]}, frame {frame}"
                assert body.sum() > 800, f"{what}: no body drawn"
                border = np.concatenate(
                    [body[:3].ravel(), body[-3:].ravel(), body[:, :3].ravel(), body[:, -3:].ravel()]
                )
                assert not border.any(), f"{what}: the body touches the view's edge"
                rows = np.flatnonzero(body.any(axis=1))
                assert rows[-1] - rows[0] > 0.2 * min(h, 2 * w), f"{what}: the body is tiny"
    finally:
        target.release()
        renderer.release()
        ctx.release()


@pytest.mark.parametrize("size", SIZES)
def test_view_side_by_side_keeps_each_body_inside_its_view(motions, default_body, size):
    from motionscope.viewer.ui.app import App
    from motionscope.viewer.ui.driver import Driver
    from motionscope.viewer.ui.platform_headless import HeadlessPlatform

    app = App(HeadlessPlatform(size), persist=False, body_model=default_body)
    try:
        app.add_motion(motions[0], "walk")
        app.add_motion(motions[1], "12_01.bvh")
        app.set_layout("side-by-side")
        drive = Driver(app)
        drive.frames(3)
        assert app.state.link_cameras and [c.follow for c in app.viewports.cameras] == [True, True]
        last = app.state.playback.num_frames - 1
        for frame in (0, last // 2, last):
            app.state.playback.seek_frame(frame)
            drive.frames(1)  # drawn: each camera has followed its view's root to this frame
            for index, rect in enumerate(app.viewports.rects):
                scene, scene_frame = app._scene_passes(index)[0]
                points = []
                for node in scene.nodes:
                    if isinstance(node, BodyMeshNode):
                        points.append(skinned_vertices(node, scene_frame))
                    elif node.points() is not None:
                        joints = node.points()[node.frame_index(scene_frame)]
                        points.append(joints[np.all(np.isfinite(joints), axis=1)])
                px = app.viewports.cameras[index].project(np.concatenate(points), (rect.w, rect.h))
                what = f"view {index} at {size[0]}x{size[1]}, frame {frame}"
                assert (px >= 0).all() and (px[:, 0] <= rect.w).all() and (px[:, 1] <= rect.h).all(), (
                    f"{what}: body outside the view ({px.min(axis=0)}, {px.max(axis=0)} in {rect.w}x{rect.h})"
                )
                assert np.ptp(px[:, 1]) > 0.2 * rect.h, f"{what}: the body is tiny"
    finally:
        app.close()


def test_f_frames_the_view_under_the_mouse_and_linked_views_frame_their_union():
    from ui_helpers import walking_joints

    from motionscope.viewer.ui.app import App
    from motionscope.viewer.ui.driver import Driver
    from imgui_bundle import imgui

    from motionscope.viewer.ui.platform_headless import HeadlessPlatform

    app = App(HeadlessPlatform((1000, 900)), persist=False)
    try:
        app.add_motion(walking_joints(frames=60, speed=0.0, name="still"), "still")
        far = walking_joints(frames=60, speed=0.0, name="far")
        far.joints[:] += (6.0, 0.0, -3.0)  # elsewhere on the floor
        app.add_motion(far, "far")
        app.set_layout("side-by-side")
        drive = Driver(app)
        drive.frames(3)
        left, right = app.viewports.cameras[:2]
        # Linked (the default): one camera for both, and each body is in its own view.
        assert app.state.link_cameras
        assert (left.yaw, left.distance) == (right.yaw, right.distance)

        def centre_px(index: int) -> np.ndarray:
            rect = app.viewports.rects[index]
            joints = app.state.items[index].motion.joints[0]
            return app.viewports.cameras[index].project(joints, (rect.w, rect.h)).mean(axis=0) / (rect.w, rect.h)

        for index in (0, 1):
            assert np.all((centre_px(index) > 0.05) & (centre_px(index) < 0.95)), index
        # Unlinked: F over the right view frames the right view only, tightly around its body.
        app.state.link_cameras = False
        left.zoom(4.0)
        right.zoom(4.0)
        before_left = left.distance
        r = app.viewports.rects[1]
        drive.move(r.x + 0.5 * r.w, r.y + 0.5 * r.h, frames=2)
        drive.press(imgui.Key.f)
        assert left.distance == before_left  # untouched
        assert right.distance < before_left / 2
        assert np.allclose(centre_px(1), 0.5, atol=0.2)
    finally:
        app.close()


def test_a_resized_window_frames_its_views_again_until_the_user_moves_the_camera():
    from ui_helpers import walking_joints

    from motionscope.viewer.ui.app import App
    from motionscope.viewer.ui.driver import Driver
    from motionscope.viewer.ui.platform_headless import HeadlessPlatform

    app = App(HeadlessPlatform((1280, 720)), persist=False)
    try:
        app.add_motion(walking_joints(frames=60, speed=0.0), "still")
        drive = Driver(app)
        drive.frames(3)
        cam = app.viewports.cameras[0]
        wide = cam.distance
        app.platform.resize((500, 900))  # tall and narrow: the body needs more distance
        drive.frames(2)
        tall = cam.distance
        assert tall > 1.3 * wide
        rect = app.viewports.rects[0]
        px = cam.project(app.state.items[0].motion.joints[0], (rect.w, rect.h))
        assert (px[:, 0] > 0).all() and (px[:, 0] < rect.w).all()
        drive.scroll(rect.x + rect.w / 2, rect.y + rect.h / 2, 2.0)  # the user zooms in: kept through a resize
        zoomed = cam.distance
        assert zoomed < 0.9 * tall
        app.platform.resize((1280, 720))
        drive.frames(2)
        assert cam.distance == zoomed
    finally:
        app.close()


@pytest.fixture(scope="module")
def punch_kick_study(tmp_path_factory, default_body):
    """The demo study's "punches, followed by kicks" item alone (its clean clip, its degraded
    versions and another prompt's clip, a cartwheel that travels ~5 m), one rater."""
    import dataclasses

    from motionscope.assets_procedural.demo_study import demo_study
    from motionscope.engine.rating.store import Store

    spec = demo_study(num_prompts=8, raters=["ann"], body=default_body)
    spec = dataclasses.replace(spec, items=[it for it in spec.items if it.actions == ("punch", "kick")], repeats=0)
    path = tmp_path_factory.mktemp("punch_kick") / "demo.db"
    with Store(path, create=True) as store:
        store.create_study(spec)
    return path


def test_the_rating_screen_frames_both_bodies_of_every_trial(punch_kick_study, default_body):
    """The desktop rating screen at its target size (1280x720), on every trial of the punch/kick
    item, the cartwheel's 5 m of travel among them: at frames over the whole clip each body (its
    skinned mesh) is inside its view and at least a quarter of its height, and the two bodies'
    screen heights are within a factor of 2 of each other (issue 15's check on the web page)."""
    from ui_helpers import require_gl

    from motionscope.engine.rating.session import RatingSession
    from motionscope.engine.rating.store import Store
    from motionscope.viewer.ui.driver import Driver
    from motionscope.viewer.ui.platform_headless import HeadlessPlatform
    from motionscope.viewer.ui.screens.registry import open_app

    require_gl()
    with Store(punch_kick_study) as store:
        session = RatingSession(store, rater="ann")
        app = open_app(
            "rating", session, HeadlessPlatform((1280, 720), delta_time=1 / 30), body_model=default_body, persist=False
        )
        drive = Driver(app)
        travels = []
        try:
            drive.frames(3)
            for index in range(len(session.assignments)):
                session.go_to(index)
                drive.frames(3)  # the trial shown and framed
                extents = [app._view_extent(v) for v in (0, 1)]
                travels.append(max(e.travel() for e in extents))
                last = app.state.playback.num_frames - 1
                for frame in np.linspace(0, last, 6).astype(int):
                    app.state.playback.playing = False
                    app.state.playback.seek_frame(int(frame))
                    drive.frames(1)  # drawn: each follow camera is at its view's root at this frame
                    heights = []
                    for view, rect in enumerate(app.viewports.rects):
                        scene, scene_frame = app._scene_passes(view)[0]
                        mesh = next(node for node in scene.nodes if isinstance(node, BodyMeshNode))
                        px = app.viewports.cameras[view].project(skinned_vertices(mesh, scene_frame), (rect.w, rect.h))
                        what = f"trial {index + 1} ({session.current.prompt}), view {'AB'[view]}, frame {frame}"
                        assert (px >= 0).all() and (px[:, 0] <= rect.w).all() and (px[:, 1] <= rect.h).all(), (
                            f"{what}: the body leaves the view ({px.min(axis=0)}, {px.max(axis=0)} in {rect.w}x{rect.h})"
                        )
                        heights.append(float(np.ptp(px[:, 1]) / rect.h))
                        assert heights[-1] > 0.25, f"{what}: the body is {heights[-1]:.2f} of the view's height"
                    assert 0.5 < heights[0] / heights[1] < 2.0, f"trial {index + 1}, frame {frame}: heights {heights}"
        finally:
            app.close()
    assert max(travels) > 4.0  # the case this is about: one of the trials shows a motion that travels
