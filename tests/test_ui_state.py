"""App state without the UI: the playback clock, actions, recent files; and panels by others."""

from __future__ import annotations

import json
from dataclasses import dataclass

import pytest
from imgui_bundle import imgui
from ui_helpers import walking_joints

from motionscope.viewer.ui import actions as A
from motionscope.viewer.ui.panel import Panel
from motionscope.viewer.ui.recent import MAX_RECENT, RecentFiles
from motionscope.viewer.ui.state import Playback, SceneItem


def test_playback_loops_onto_frame_zero_and_stops_without_loop():
    pb = Playback(fps=30.0, num_frames=31, playing=True, loop=True)  # 1 s of motion
    pb.advance(0.5)
    assert pb.frame == 15
    pb.advance(0.5)
    assert pb.frame == 30  # the last frame is shown, not skipped
    pb.advance(1 / 30)
    assert pb.frame == 0 and pb.playing
    pb = Playback(fps=30.0, num_frames=31, playing=True, loop=False, speed=2.0)
    pb.advance(0.6)  # 1.2 s of motion at 2x
    assert pb.frame == 30 and not pb.playing


def test_seek_clamps_and_items_keep_their_own_rate():
    pb = Playback(fps=30.0, num_frames=100)
    pb.seek_frame(250)
    assert pb.frame == 99
    pb.seek_frame(-5)
    assert pb.frame == 0
    fast = SceneItem(uid=1, name="mocap", motion=walking_joints(frames=480, fps=120.0))
    slow = SceneItem(uid=2, name="fit", motion=walking_joints(frames=120, fps=30.0))
    assert fast.frame_at(2.0) == 240 and slow.frame_at(2.0) == 60
    assert slow.frame_at(100.0) == 119


@dataclass
class FakeApp:
    state: object


def test_actions_clamp_and_wrap():
    from motionscope.viewer.ui.state import AppState

    state = AppState()
    state.playback = Playback(fps=30.0, num_frames=10)
    app = FakeApp(state)
    A.SetSpeed(10.0).apply(app)
    assert state.playback.speed == 4.0
    A.SetSpeed(0.0).apply(app)
    assert state.playback.speed == 0.1
    A.StepFrames(-1).apply(app)  # looping: back from 0 wraps to the end
    assert state.playback.frame == 9
    A.SetLoop(False).apply(app)
    A.StepFrames(5).apply(app)
    assert state.playback.frame == 9
    A.SetPlaying(True).apply(app)  # at the end without loop: play restarts from 0
    assert state.playback.playing and state.playback.frame == 0
    with pytest.raises(ValueError, match="unknown field"):
        A.EditItem(1, {"colour_typo": (1, 0, 0)}).apply(FakeApp(_state_with_item()))


def _state_with_item():
    from motionscope.viewer.ui.state import AppState

    state = AppState()
    state.items.append(SceneItem(uid=1, name="x", motion=walking_joints(frames=5)))
    return state


def test_recent_files_dedupe_cap_and_survive_corruption(tmp_path):
    store = tmp_path / "recent.json"
    recent = RecentFiles(store)
    for i in range(MAX_RECENT + 3):
        recent.add(str(tmp_path / f"clip{i}.bvh"))
    recent.add(str(tmp_path / "clip5.bvh"))
    reread = RecentFiles(store)
    assert len(reread.paths) == MAX_RECENT
    assert reread.paths[0] == str(tmp_path / "clip5.bvh")
    assert reread.paths.count(str(tmp_path / "clip5.bvh")) == 1
    store.write_text("{not json")
    assert RecentFiles(store).paths == []
    store.write_text(json.dumps({"recent": [3, "a.bvh"]}))
    assert RecentFiles(store).paths == ["a.bvh"]
    unwritable = RecentFiles(tmp_path / "file.txt" / "recent.json")  # parent is not a folder
    (tmp_path / "file.txt").write_text("")
    unwritable.add("x.bvh")  # must not raise
    assert unwritable.paths[0].endswith("x.bvh")


def test_a_panel_from_another_module_docks_draws_and_its_failures_do_not_crash():
    from motionscope.viewer.ui.app import App
    from motionscope.viewer.ui.driver import Driver
    from motionscope.viewer.ui.platform_headless import HeadlessPlatform
    from motionscope.viewer.ui.probe import mark

    @dataclass(frozen=True)
    class Explode:
        def apply(self, app):
            raise RuntimeError("this screen has a bug")

    def draw(state):
        out = []
        if imgui.button("Jump to 7"):
            out.append(A.SeekFrame(7))
        mark("custom.jump")
        if imgui.button("Break"):
            out.append(Explode())
        mark("custom.break")
        return out

    app = App(HeadlessPlatform((900, 560)), panels=[Panel("Custom", draw, dock="left")], persist=False)
    try:
        app.add_motion(walking_joints(frames=30), "walk")
        drive = Driver(app)
        drive.frames(3)
        jump = drive.widget("custom.jump")
        assert jump.x1 < app.viewports.rects[0].x + 1  # docked on the left of the viewport
        drive.click("custom.jump")
        assert app.state.playback.frame == 7
        drive.click("custom.break")
        drive.frames(2)
        assert "this screen has a bug" in app.widgets["error.message"].text
        drive.click("error.ok")
        drive.click("menu.view")
        assert app.step()  # still running
    finally:
        app.close()


def test_an_unwritable_config_folder_does_not_stop_the_app(tmp_path, monkeypatch):
    from motionscope.viewer.ui.app import App
    from motionscope.viewer.ui.platform_headless import HeadlessPlatform

    blocker = tmp_path / "not-a-folder"
    blocker.write_text("")
    monkeypatch.setenv("MOTIONSCOPE_CONFIG_DIR", str(blocker / "motionscope"))
    app = App(HeadlessPlatform((320, 240)), persist=True)
    try:
        app.add_motion(walking_joints(frames=5), "walk")
        assert app.step()
    finally:
        app.close()
