"""Scripted UI tests: the whole app on the headless platform, driven by mouse and keys."""

from __future__ import annotations

import json

import numpy as np
import pytest
from imgui_bundle import imgui
from ui_helpers import walking_joints

from motionscope.engine.io import save_motion
from motionscope.viewer.ui.app import App
from motionscope.viewer.ui.driver import Driver
from motionscope.viewer.ui.platform_headless import HeadlessPlatform

SIZE = (960, 600)


@pytest.fixture
def app():
    application = App(HeadlessPlatform(SIZE), persist=False)
    application.add_motion(walking_joints(frames=120, fps=30.0), "walk")
    Driver(application).frames(3)  # first frames lay out the dock space
    yield application
    application.close()


def viewport_pixels(app: App, index: int = 0) -> np.ndarray:
    r = app.viewports.rects[index]
    image = app.platform.screenshot()
    return image[int(r.y) + 30 : int(r.y + r.h) - 4, int(r.x) + 4 : int(r.x + r.w) - 4].astype(np.int16)


def test_play_button_advances_frame_and_redraws_the_body(app):
    drive = Driver(app)
    assert app.state.playback.frame == 0
    before = viewport_pixels(app)
    app.platform.delta_time = 1 / 30
    drive.click("timeline.play")
    assert app.state.playback.playing
    drive.frames(20)  # 20 frames of 1/30 s at 30 fps: about 20 motion frames
    frame = app.state.playback.frame
    assert 17 <= frame <= 22
    assert app.widgets["status.frame"].text == str(frame)
    # The viewport shows the new pose: the body walked forward, so many pixels changed.
    changed = np.abs(viewport_pixels(app) - before).max(axis=2) > 30
    assert changed.mean() > 0.002
    drive.click("timeline.play")
    assert not app.state.playback.playing
    paused_at = app.state.playback.frame
    drive.frames(10)
    assert app.state.playback.frame == paused_at


def test_dragging_the_timeline_scrubs(app):
    drive = Driver(app)
    drive.drag("timeline.scrub", (0.05, 0.7), (0.75, 0.7))
    last = app.state.playback.num_frames - 1
    assert abs(app.state.playback.frame - round(0.75 * last)) <= 2
    drive.drag("timeline.scrub", (0.75, 0.7), (0.25, 0.7))
    assert abs(app.state.playback.frame - round(0.25 * last)) <= 2
    assert not app.state.playback.playing


def test_keyboard_transport(app):
    drive = Driver(app)
    drive.press(imgui.Key.right_arrow)
    drive.press(imgui.Key.right_arrow)
    assert app.state.playback.frame == 2
    drive.press(imgui.Key.left_arrow)
    assert app.state.playback.frame == 1
    drive.press(imgui.Key.end)
    assert app.state.playback.frame == 119
    drive.press(imgui.Key.home)
    assert app.state.playback.frame == 0
    drive.press(imgui.Key.space)
    assert app.state.playback.playing
    drive.press(imgui.Key.space)
    assert not app.state.playback.playing


def test_frame_number_entry(app):
    drive = Driver(app)
    drive.click("timeline.frame_input", fx=0.3)
    drive.press(imgui.Key.a, ctrl=True)
    drive.type_text("42")
    assert app.state.playback.frame == 0  # typing into the box does not trigger shortcuts
    drive.press(imgui.Key.enter)
    assert app.state.playback.frame == 42


def test_speed_and_loop(app):
    drive = Driver(app)
    drive.click("timeline.loop")
    assert not app.state.playback.loop
    # Speed slider: Ctrl+click turns it into a text field.
    drive.input.key(imgui.Key.mod_ctrl, True)
    drive.click("timeline.speed")
    drive.input.key(imgui.Key.mod_ctrl, False)
    drive.press(imgui.Key.a, ctrl=True)
    drive.type_text("2")
    drive.press(imgui.Key.enter)
    assert app.state.playback.speed == pytest.approx(2.0)
    # Without loop, playing runs to the last frame and stops there.
    app.platform.delta_time = 0.1  # 6 motion frames per app frame at 2x
    drive.press(imgui.Key.space)
    drive.frames(16)  # 1.7 s x 2 x 30 fps = 102 motion frames
    assert app.state.playback.playing and 90 <= app.state.playback.frame < 119
    drive.frames(5)
    assert app.state.playback.frame == 119 and not app.state.playback.playing


def test_camera_presets_from_keys_and_menu(app):
    drive = Driver(app)
    cam = app.viewports.cameras[0]
    drive.press(imgui.Key._1)
    assert app.viewports.preset_names[0] == "front" and cam.yaw == pytest.approx(0.0)
    front = viewport_pixels(app)
    drive.press(imgui.Key._2)
    assert app.viewports.preset_names[0] == "side" and cam.yaw == pytest.approx(90.0)
    side = viewport_pixels(app)
    assert (np.abs(front - side).max(axis=2) > 30).mean() > 0.002
    drive.press(imgui.Key._3)
    assert cam.pitch > 80
    # The same through the View menu.
    drive.click("menu.view")
    drive.click("menu.view.camera_follow")
    assert app.viewports.preset_names[0] == "follow" and cam.follow
    distance = cam.distance
    cam.zoom(3.0)
    drive.press(imgui.Key.f)
    assert cam.distance == pytest.approx(distance, rel=0.3)


def test_mouse_orbits_pans_and_zooms_only_over_the_viewport(app):
    drive = Driver(app)
    cam = app.viewports.cameras[0]
    r = app.viewports.rects[0]
    yaw, distance = cam.yaw, cam.distance
    drive.drag_between((r.x + 0.5 * r.w, r.y + 0.5 * r.h), (r.x + 0.7 * r.w, r.y + 0.5 * r.h))
    assert abs(cam.yaw - yaw) > 10
    target = np.array(cam.target)
    drive.drag_between((r.x + 0.5 * r.w, r.y + 0.5 * r.h), (r.x + 0.6 * r.w, r.y + 0.4 * r.h), button=1)
    assert np.linalg.norm(np.array(cam.target) - target) > 0.05
    drive.scroll(r.x + 0.5 * r.w, r.y + 0.5 * r.h, 2.0)
    assert cam.distance < distance
    # Dragging on the timeline must not move the camera.
    yaw = cam.yaw
    drive.drag("timeline.scrub", (0.1, 0.5), (0.9, 0.5))
    assert cam.yaw == yaw


def test_bad_file_shows_the_error_and_the_app_keeps_running(app, tmp_path):
    bad = tmp_path / "broken.bvh"
    bad.write_text("HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0\n")
    drive = Driver(app)
    drive.press(imgui.Key.o, ctrl=True)
    assert "open.path" in app.widgets
    drive.click("open.path")
    drive.press(imgui.Key.a, ctrl=True)
    drive.type_text(str(bad))
    drive.press(imgui.Key.enter)
    drive.wait()  # files opened from the UI load on a worker thread
    drive.frames(1)
    message = app.widgets["error.message"].text
    assert str(bad) in message and len(message) > len(str(bad)) + 5
    assert str(bad) in app.widgets["status.message"].text
    assert len(app.state.items) == 1  # the good motion is still there
    # Still running: dismiss the error, then playback and loading work.
    drive.click("error.ok")
    drive.frames(1)
    assert "error.message" not in app.widgets
    drive.press(imgui.Key.space)
    drive.frames(10)
    assert app.state.playback.frame > 0
    good = tmp_path / "good.npz"
    save_motion(walking_joints(frames=30), good)
    app.platform.drop_files([str(good)])
    drive.frames(1)
    drive.wait()
    assert [it.name for it in app.state.items] == ["walk", "good.npz"]


def test_side_by_side_layout_and_scene_panel(app):
    drive = Driver(app)
    app.add_motion(walking_joints(frames=60, speed=0.3), "slow")
    drive.click("menu.view")
    drive.click("menu.view.side-by-side")
    drive.frames(2)
    assert app.state.layout == "side-by-side" and len(app.viewports.rects) == 2
    assert [it.viewport for it in app.state.items] == [0, 1]
    left, right = viewport_pixels(app, 0), viewport_pixels(app, 1)
    # Each side shows its own body in its own colour (blue-ish left, orange-ish right).
    for image, item in ((left, app.state.items[0]), (right, app.state.items[1])):
        colour = np.array(item.colour) * 255
        close = np.abs(image - colour[None, None]).max(axis=2) < 60
        assert close.mean() > 0.0015, item.name
    # Hide the right one from the scene panel: its view is empty ground afterwards.
    uid = app.state.items[1].uid
    drive.click(f"scene.{uid}.visible")
    assert not app.state.items[1].visible
    hidden = viewport_pixels(app, 1)
    colour = np.array(app.state.items[1].colour) * 255
    assert (np.abs(hidden - colour[None, None]).max(axis=2) < 60).mean() < 0.0005


def test_recent_files_are_remembered(tmp_path, monkeypatch):
    monkeypatch.setenv("MOTIONSCOPE_CONFIG_DIR", str(tmp_path / "config"))
    path = tmp_path / "clip.npz"
    save_motion(walking_joints(frames=20), path)
    first = App(HeadlessPlatform(SIZE), persist=True)
    try:
        first.open_paths([str(path)])
    finally:
        first.close()
    stored = json.loads((tmp_path / "config" / "recent.json").read_text())
    assert stored["recent"] == [str(path.resolve())]
    second = App(HeadlessPlatform(SIZE), persist=True)
    try:
        drive = Driver(second)
        drive.frames(2)
        drive.click("menu.file")
        drive.move(*drive.widget("menu.file.open").center)
        # Hover "Open Recent" (just below "Open...") to open the submenu, then pick the file.
        open_item = drive.widget("menu.file.open")
        drive.move(open_item.center[0], open_item.y1 + (open_item.y1 - open_item.y0) / 2 + 2, frames=3)
        drive.click("menu.file.recent.0")
        drive.wait()
        assert [it.path for it in second.state.items] == [str(path.resolve())]
    finally:
        second.close()


def test_high_dpi_framebuffer(tmp_path):
    platform = HeadlessPlatform((640, 400), framebuffer_scale=2.0)
    app = App(platform, persist=False)
    try:
        app.add_motion(walking_joints(frames=30), "walk")
        drive = Driver(app)
        drive.frames(3)
        image = app.capture()
        assert image.shape == (800, 1280, 3)
        # Clicks are in display units; the play button still works.
        drive.click("timeline.play")
        assert app.state.playback.playing
        # The viewport (display units) maps to twice as many pixels: its centre shows the scene,
        # not the dark clear colour.
        r = app.viewports.rects[0]
        cx, cy = int(2 * (r.x + r.w / 2)), int(2 * (r.y + r.h * 0.8))
        assert image[cy, cx].mean() > 60
    finally:
        app.close()


def test_panels_can_be_closed_and_the_layout_reset(app):
    drive = Driver(app)
    timeline_y = drive.widget("timeline.play").y0
    drive.click("menu.view")
    drive.click("menu.view.panel.Timeline")
    drive.frames(1)
    assert "timeline.play" not in app.widgets
    drive.click("menu.view")
    drive.click("menu.view.reset_layout")
    drive.frames(2)
    assert drive.widget("timeline.play").y0 == pytest.approx(timeline_y, abs=2)


def test_files_load_in_the_background_while_the_ui_keeps_drawing(app, tmp_path, monkeypatch):
    import threading

    path = tmp_path / "slow.npz"
    save_motion(walking_joints(frames=30), path)
    release = threading.Event()
    real_load = app._load

    def slow_load(p):
        assert release.wait(30), "test never released the load"
        return real_load(p)

    monkeypatch.setattr(app, "_load", slow_load)
    drive = Driver(app)
    app.platform.drop_files([str(path)])
    drive.frames(5)  # the UI runs while the file is being read
    assert app.widgets["status.loading"].text == "slow.npz"
    drive.press(imgui.Key.right_arrow)
    assert app.state.playback.frame == 1
    release.set()
    drive.wait()
    assert [it.name for it in app.state.items] == ["walk", "slow.npz"]
    assert "status.loading" not in app.widgets


def test_an_idle_app_asks_the_platform_to_wait_for_input(app, monkeypatch):
    waits = []
    real = app.platform.begin_frame
    monkeypatch.setattr(app.platform, "begin_frame", lambda io, wait=False: (waits.append(wait), real(io, wait))[1])
    drive = Driver(app)
    drive.frames(6)
    assert waits[-1] is True  # paused, no input: block in the event loop
    drive.move(100, 100)
    assert waits[-1] is True and app.platform.input.last_flush_count == 1
    drive.frames(1)
    assert waits[-1] is False  # input arrived: draw a few frames for its effects
    drive.press(imgui.Key.space)  # playing: draw every frame
    drive.frames(6)
    assert not any(waits[-6:])


def test_joint_names_on_demand(app):
    drive = Driver(app)
    uid = app.state.items[0].uid
    before = viewport_pixels(app)
    drive.click(f"scene.{uid}.labels")
    drive.frames(1)
    assert app.state.items[0].show_labels
    labelled = viewport_pixels(app)
    assert (np.abs(labelled - before).max(axis=2) > 60).mean() > 0.001  # text appeared
    drive.click(f"scene.{uid}.labels")
    drive.frames(1)
    assert (np.abs(viewport_pixels(app) - before).max(axis=2) > 60).mean() < 0.0005


def test_a_panel_new_to_a_saved_layout_docks_where_it_asks(tmp_path, monkeypatch):
    from motionscope.viewer.ui.panel import Panel
    from motionscope.viewer.ui.probe import mark

    monkeypatch.setenv("MOTIONSCOPE_CONFIG_DIR", str(tmp_path))
    first = App(HeadlessPlatform(SIZE), persist=True)
    Driver(first).frames(3)
    imgui.save_ini_settings_to_disk(str(tmp_path / "imgui.ini"))  # what the app saves every few seconds
    first.close()

    def draw(state):
        imgui.text("new screen")
        mark("new.text")

    second = App(HeadlessPlatform(SIZE), persist=True, panels=[Panel("New screen", draw, dock="right")])
    try:
        Driver(second).frames(4)
        find = imgui.internal.find_window_by_name
        # The restored layout is kept, and the new panel is tabbed with the scene panel
        # instead of floating over the viewport.
        assert find("Scene").dock_id and find("New screen").dock_id == find("Scene").dock_id
        assert find("Timeline").dock_id != find("Scene").dock_id
    finally:
        second.close()


def test_motions_at_different_frame_rates_stay_in_sync(app):
    drive = Driver(app)
    app.add_motion(walking_joints(frames=600, fps=120.0, speed=0.5), "mocap120")
    app.state.playback.seek_frame(60)  # reference clock: the longest clip (5 s at 120 fps)
    drive.frames(1)
    assert app.state.playback.fps == 120.0 and app.state.playback.time == pytest.approx(0.5)
    passes = app._scene_passes(0)
    frames = sorted(frame for _, frame in passes)
    assert len(passes) == 2 and frames == [15, 60]  # 0.5 s into each clip
    assert sum(scene.ground for scene, _ in passes) == 1  # one floor, drawn once


def test_linked_cameras_stay_identical_side_by_side(app):
    drive = Driver(app)
    app.add_motion(walking_joints(frames=60, speed=0.2), "slow")
    app.set_layout("side-by-side")
    drive.frames(2)
    assert app.state.link_cameras
    left, right = app.viewports.cameras[:2]
    for key in (imgui.Key._1, imgui.Key._3, imgui.Key.f):
        drive.press(key)
        assert (left.yaw, left.pitch, left.distance) == (right.yaw, right.pitch, right.distance)
    r = app.viewports.rects[1]
    drive.drag_between((r.x + 0.5 * r.w, r.y + 0.5 * r.h), (r.x + 0.6 * r.w, r.y + 0.6 * r.h))
    assert (left.yaw, left.pitch) == (right.yaw, right.pitch)
    app.state.link_cameras = False
    drive.drag_between((r.x + 0.5 * r.w, r.y + 0.5 * r.h), (r.x + 0.7 * r.w, r.y + 0.5 * r.h))
    assert left.yaw != right.yaw


def test_save_screenshot_from_the_keyboard(app, tmp_path, monkeypatch):
    import imageio.v3 as iio

    monkeypatch.chdir(tmp_path)
    drive = Driver(app)
    drive.press(imgui.Key.p, ctrl=True)
    shots = list(tmp_path.glob("motionscope-*.png"))
    assert len(shots) == 1
    image = iio.imread(shots[0])
    assert image.shape == (SIZE[1], SIZE[0], 3) and image.std() > 20
    assert app.state.messages[-1] == (f"saved {shots[0]}", False)


def test_body_mesh_with_its_skeleton_shown_through_it(default_body):
    from motionscope.cli.demo import simple_walk

    app = App(HeadlessPlatform((640, 420)), body_model=default_body, persist=False)
    try:
        app.add_motion(simple_walk(seconds=1.0), "walk")
        drive = Driver(app)
        drive.frames(3)

        mesh_only = viewport_pixels(app)
        app.state.items[0].show_skeleton = True
        drive.frames(2)
        xray = viewport_pixels(app)
        changed = np.abs(xray - mesh_only).max(axis=2) > 12
        assert changed.mean() > 0.01  # the mesh turned see-through, the bones show inside it
        scene = app._scene_passes(0)[0][0]
        kinds = [type(n).__name__ for n in scene.nodes]
        assert kinds == ["SkeletonNode", "BodyMeshNode"]  # bones first, so blending shows them
        app.state.items[0].show_skeleton = False
        drive.frames(2)
        assert np.abs(viewport_pixels(app) - mesh_only).max() <= 2  # opaque again
    finally:
        app.close()


def test_a_quick_ctrl_o_inside_one_frame_opens_the_dialog_and_esc_closes_every_modal(app):
    drive = Driver(app)
    K = imgui.Key
    # Ctrl down, O down and up, Ctrl up, all before the next frame (a 5 fps frame, a quick hand).
    for key, down in (
        (K.mod_ctrl, True),
        (K.left_ctrl, True),
        (K.o, True),
        (K.o, False),
        (K.left_ctrl, False),
        (K.mod_ctrl, False),
    ):
        app.platform.input.key(key, down)
    drive.frames(2)
    assert app.shell.open_dialog.visible
    drive.press(K.escape)
    drive.frames(1)
    assert not app.shell.open_dialog.visible
    # Two quick presses of Right inside one frame step two frames.
    for down in (True, False, True, False):
        app.platform.input.key(K.right_arrow, down)
    drive.frames(1)
    assert app.state.playback.frame == 2
    # The error modal and the shortcuts window close with Esc too.
    app.state.error("something failed", title="Test")
    drive.frames(2)
    assert imgui.is_popup_open("", imgui.PopupFlags_.any_popup_id) or app.state.pending_error is not None
    drive.press(K.escape)
    drive.frames(1)
    assert app.state.pending_error is None
    app.shell._show_shortcuts = True
    drive.frames(1)
    assert "Keyboard shortcuts" in {w for w in app.widgets} or app.shell._show_shortcuts
    drive.press(K.escape)
    assert not app.shell._show_shortcuts
    # A quick Ctrl+Q inside one frame quits.
    for key, down in ((K.mod_ctrl, True), (K.q, True), (K.q, False), (K.mod_ctrl, False)):
        app.platform.input.key(key, down)
    drive.frames(1)
    assert app.state.quit_requested
