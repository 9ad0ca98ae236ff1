"""The fit debugger in the app on the headless platform: a fit written by `motionscope fit
--history`, the iteration slider, the error strip, two recipes side by side, a live fit that
can be stopped, and a CMU clip."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ui_helpers import require_gl, walking_joints

from motionscope.engine.io import load_motion, save_motion
from motionscope.viewer.testing import check_reference
from motionscope.viewer.ui.driver import Driver
from motionscope.viewer.ui.platform_headless import HeadlessPlatform
from motionscope.viewer.ui.screens.fit_debugger import FitDebugger, FitRun
from motionscope.viewer.ui.screens.registry import open_app

REFERENCE = Path(__file__).parent / "reference"
FRAMES = 30
SPIKE = 17


def spiky_walk():
    """A 30-frame walk whose frame 17 has its arm joints thrown 25 cm off: a fit cannot
    follow them, so that frame's error is a spike."""
    m = walking_joints(frames=FRAMES)
    joints = m.joints.copy()
    joints[SPIKE, 16:22] += (0.0, 0.25, 0.1)
    return type(m)(fps=m.fps, joints=joints, joint_ids=m.joint_ids, meta={"source": "spiky walk"})


@pytest.fixture(scope="module")
def fits(tmp_path_factory, default_body):
    """{recipe: result path}: the default recipe through the CLI, the paper recipe (short
    budget) through the API, both with histories."""
    from motionscope.cli import main
    from motionscope.engine.fitting import fit_joints, history_path

    root = tmp_path_factory.mktemp("fits")
    src = root / "walk.npz"
    save_motion(spiky_walk(), src)
    assert main(["fit", str(src), "--out", str(root / "default"), "--history"]) == 0
    m = load_motion(src)
    result = fit_joints(m.joints, m.joint_ids, m.fps, default_body, recipe="paper", history=True, iterations=20)
    out = root / "paper" / "walk.npz"
    out.parent.mkdir()
    result.history.save(history_path(out))
    save_motion(result.to_motion(), out)
    return {"default": root / "default" / "walk.npz", "paper": out}


def make_app(debugger, size=(1280, 800)):
    require_gl()
    app = open_app("fit-debugger", debugger, HeadlessPlatform(size, delta_time=0.05), persist=False)
    Driver(app).frames(3)
    return app


def mean_distance(debugger, view=0, frame=None) -> float:
    v = debugger.views[view]
    pred, target = v.predicted.data, v.run.target
    if frame is not None:
        pred, target = pred[frame], target[frame]
    return float(np.nanmean(np.linalg.norm(pred - target, axis=-1)))


def test_iteration_slider_moves_predicted_joints_toward_target(fits):
    debugger = FitDebugger.from_files([str(fits["paper"])])
    app = make_app(debugger)
    drive = Driver(app)
    try:
        run = debugger.runs[0]
        assert run.recipe == "paper" and run.num_records == 21 and run.loss_names[0] == "total"
        assert [it.name for it in app.state.items] == ["walk (paper)"] and debugger.overlay(0)
        drive.click("fit.iteration.0", fx=0.005)
        drive.frames(1)
        assert debugger.views[0].record == 0 and drive.widget("fit.iteration.0").text == "0"
        first = mean_distance(debugger)
        version = debugger.views[0].predicted.version
        drive.click("fit.iteration.0", fx=0.5)
        drive.frames(1)
        middle_record = debugger.views[0].record
        middle = mean_distance(debugger)
        drive.click("fit.iteration.0", fx=0.995)
        drive.frames(1)
        assert debugger.views[0].record == run.num_records - 1
        last = mean_distance(debugger)
        assert 0 < middle_record < run.num_records - 1
        assert first > middle > last  # the drawn joints converge on the target
        assert debugger.views[0].predicted.version > version  # and were re-uploaded
        np.testing.assert_allclose(debugger.views[0].predicted.data, run.joints[-1])
        # the error vectors follow: their lengths are the recorded errors
        lines = debugger.views[0].errors.data.reshape(FRAMES, -1, 2, 3)
        np.testing.assert_allclose(np.linalg.norm(lines[:, :, 1] - lines[:, :, 0], axis=-1), run.error[-1], atol=1e-5)
        # play through the iterations from the start
        drive.click("fit.first_iteration")
        drive.click("fit.play_iterations")
        drive.frames(4)
        assert 0 < debugger.views[0].record < run.num_records - 1 and debugger.playing_iterations
        drive.frames(60)
        assert debugger.views[0].record == run.num_records - 1 and not debugger.playing_iterations
    finally:
        app.close()


def test_click_the_spike_in_the_error_strip(fits):
    debugger = FitDebugger.from_files([str(fits["default"])])
    app = make_app(debugger)
    drive = Driver(app)
    try:
        run = debugger.runs[0]
        per_frame = run.frame_error(run.num_records - 1)
        assert int(np.nanargmax(per_frame)) == SPIKE and per_frame[SPIKE] > 3 * np.nanmedian(per_frame)
        assert app.state.playback.frame == 0
        drive.click("fit.error_strip.0", fx=SPIKE / (FRAMES - 1))
        drive.frames(1)
        assert app.state.playback.frame == SPIKE
        assert drive.widget("status.frame").text == str(SPIKE)
        drive.click("fit.error_strip.0", fx=3 / (FRAMES - 1))
        assert app.state.playback.frame == 3
    finally:
        app.close()


def test_hovering_a_joint_names_it(fits):
    debugger = FitDebugger.from_files([str(fits["default"])])
    app = make_app(debugger)
    drive = Driver(app)
    try:
        rect, cam = app.viewports.rects[0], app.viewports.cameras[0]
        head = debugger.runs[0].joint_names().index("head")
        p = cam.project(debugger.views[0].predicted.data[0, head], (rect.w, rect.h))
        drive.move(rect.x + p[0], rect.y + p[1], frames=2)
        assert debugger.hovered == "head"
        drive.move(rect.x + 5, rect.y + rect.h - 5, frames=2)
        assert debugger.hovered is None
    finally:
        app.close()


def test_two_recipes_side_by_side_with_linked_cameras(fits):
    debugger = FitDebugger.from_files([str(fits["paper"]), str(fits["default"])])
    app = make_app(debugger)
    drive = Driver(app)
    try:
        assert app.state.layout == "side-by-side" and app.state.link_cameras
        assert [(it.name, it.viewport) for it in app.state.items] == [("walk (paper)", 0), ("walk (default)", 1)]
        assert debugger.overlay(0)[1] is debugger.views[0].predicted
        assert debugger.overlay(1)[1] is debugger.views[1].predicted
        drive.click("fit.last_iteration")
        # the default recipe ends closer than 20 iterations of the paper's Adam
        assert mean_distance(debugger, 1) < mean_distance(debugger, 0)
        a, b = app.viewports.cameras
        rect = app.viewports.rects[0]
        drive.drag_between((rect.x + 200, rect.y + 200), (rect.x + 260, rect.y + 210))
        assert a.yaw == pytest.approx(b.yaw) and a.distance == pytest.approx(b.distance)
        drive.widget("fit.error_strip.1")
        image = app.capture()
        check_reference(image[::2, ::2], REFERENCE / "screen_fit_debugger.png", max_changed=0.02, max_mean=4.0)
    finally:
        app.close()


def test_live_fit_runs_off_the_ui_thread_and_stops(default_body):
    motion = spiky_walk()
    debugger = FitDebugger.start(motion, default_body, ["paper"], iterations=2000)
    app = make_app(debugger)
    drive = Driver(app)
    run = debugger.runs[0]
    try:
        frames = 0
        while run.num_records < 3 and run.running and frames < 4000:
            drive.frames(1)  # the UI keeps drawing while the fit runs
            frames += 1
        assert run.running and run.num_records >= 3
        assert "fit.stop" in app.widgets
        drive.click("fit.stop")
        run.wait(60)
        assert not run.running and not run.error_message
        drive.frames(2)
        assert 3 <= run.num_records and run.iterations[-1] < 2000  # stopped early, records kept
        assert run.result is None  # no result for a stopped fit
        assert debugger.views[0].record == run.num_records - 1  # the view follows the fit
        np.testing.assert_allclose(debugger.views[0].predicted.data, run.joints[-1])
    finally:
        debugger.stop()
        app.close()


def test_live_fit_with_lowpass_shows_and_fits_the_filtered_targets(default_body):
    from motionscope.engine.fitting.targets import prepare_targets
    from motionscope.engine.skeleton import FIT_JOINTS_28

    motion = spiky_walk()
    debugger = FitDebugger.start(motion, default_body, ["default"], lowpass_hz=4)
    try:
        run = debugger.runs[0]
        run.wait(60)
        assert not run.error_message and run.result.meta["fit"]["lowpass_hz"] == 4.0
        filtered = prepare_targets(motion.joints, motion.joint_ids, None, FIT_JOINTS_28, lowpass_hz=4, fps=motion.fps)
        expected = np.where(filtered.mask.numpy()[..., None], filtered.joints.numpy(), np.nan)
        np.testing.assert_allclose(run.target, expected, atol=1e-6)
        raw = np.asarray(motion.joints)[:, [list(motion.joint_ids).index(j) for j in run.joint_ids]]
        assert np.nanmax(np.abs(run.target - raw)) > 0.01  # the spike is what the filter takes out
        assert np.nanmean(run.error[-1]) < 0.01  # and the fit follows what is shown
    finally:
        debugger.stop()


def test_fit_a_joints_file_from_inside_the_app(tmp_path, default_body):
    path = tmp_path / "spiky.npz"
    save_motion(spiky_walk(), path)
    debugger = FitDebugger()
    require_gl()
    app = open_app(
        "fit-debugger", debugger, HeadlessPlatform((1280, 800), delta_time=0.05), body_model=default_body, persist=False
    )
    drive = Driver(app)
    try:
        drive.frames(3)
        assert not app.state.items and "fit.path" in app.widgets
        drive.click("fit.path")
        drive.type_text(str(path))
        drive.click("fit.recipe.default")
        drive.click("fit.start")
        drive.frames(1)
        assert [it.name for it in app.state.items] == ["spiky (default)"] and len(debugger.runs) == 1
        debugger.runs[0].wait(60)
        drive.frames(3)
        run = debugger.runs[0]
        assert run.result is not None and run.num_records >= 2
        assert debugger.views[0].record == run.num_records - 1 and "fit.error_strip.0" in app.widgets
        assert "fit.path" not in app.widgets  # the form folds away once a fit shows
        drive.click("fit.form")
        drive.click("fit.path")  # a missing file: a message, no crash
        drive.type_text("-nope")
        drive.click("fit.start")
        drive.frames(1)
        assert app.state.pending_error and "no such file" in app.state.pending_error
        assert len(app.state.items) == 1
    finally:
        debugger.stop()
        app.close()


def test_bad_files_are_reported(tmp_path, fits):
    lonely = tmp_path / "x.npz"
    save_motion(walking_joints(frames=5), lonely)
    with pytest.raises(ValueError, match="no fit history beside it"):
        FitRun.from_file(str(lonely))
    from motionscope.cli import main

    assert main(["debug-fit", str(lonely), "--headless", "--screenshot", str(tmp_path / "s.png")]) == 2
    assert main(["debug-fit", str(lonely), "--joints", str(lonely)]) == 2
    assert main(["debug-fit", str(lonely), "--lowpass", "6"]) == 2  # only for a fit made now (--joints)


def test_cmu_clip_live_fit_and_cli_capture(cmu_dir, default_body, tmp_path):
    from motionscope.cli import main

    walk = load_motion(cmu_dir / "12_01.bvh")
    clip = walk.slice(1, 49)  # 0.4 s after the T-pose frame
    path = tmp_path / "cmu_walk.npz"
    save_motion(clip, path)
    debugger = FitDebugger.start(clip, default_body, ["default"])
    debugger.runs[0].wait(120)
    run = debugger.runs[0]
    assert not run.error_message and run.result is not None
    errors = [float(np.nanmean(run.error[r])) for r in range(run.num_records)]
    assert errors[-1] < errors[0] and errors[-1] < 0.05  # CMU bones differ from SMPL-X
    boned = FitDebugger.start(clip, default_body, ["paper", "default"], fit_bones=True, iterations=3)
    try:
        paper, bones = boned.runs
        paper.wait(120), bones.wait(120)
        assert "bones" in bones.name and "bones" not in paper.name  # the paper recipe has none
        assert bones.result.meta["fit"]["fit_bones"] and not paper.result.meta["fit"]["fit_bones"]
        assert np.nanmean(bones.error[-1]) < 0.6 * errors[-1]  # CMU's bone lengths, fitted
    finally:
        boned.stop()
    shot = tmp_path / "cmu.png"
    assert (
        main(
            [
                "debug-fit",
                "--joints",
                str(path),
                "--recipe",
                "default",
                "--fit-bones",
                "--headless",
                "--screenshot",
                str(shot),
                "--size",
                "800x500",
            ]
        )
        == 0
    )
    assert shot.stat().st_size > 10_000
    assert main(["debug-fit", "--joints", str(path), "--recipe", "paper", "--fit-bones"]) == 2


def test_each_recipe_has_its_own_loss_axes_that_hold_every_curve(fits):
    debugger = FitDebugger.from_files([str(fits["paper"]), str(fits["default"])])
    app = make_app(debugger)
    try:
        Driver(app).frames(2)
        for i, view in enumerate(debugger.views):
            run = view.run
            lo, hi, x0, x1 = (float(v) for v in app.widgets[f"fit.loss_plot.{i}"].text.split())
            losses = run.losses[np.isfinite(run.losses) & (run.losses > 0)]
            assert lo <= losses.min() and hi >= losses.max(), run.recipe  # every curve inside
            assert x0 == 0 and x1 == run.iterations[-1]  # its own iterations span the axis
        names = [view.run.loss_names for view in debugger.views]
        assert any(n.endswith("_mse") for n in names[0]) and any(n.endswith("_sse") for n in names[1])
    finally:
        app.close()


def test_a_live_fit_that_ends_before_it_is_drawn_shows_its_last_iteration(default_body):
    debugger = FitDebugger.start(spiky_walk(), default_body, ("default",))
    for run in debugger.runs:
        run.live.wait()  # finished before the screen first looks
    app = make_app(debugger)
    try:
        Driver(app).frames(3)
        view = debugger.views[0]
        assert not view.run.running and view.run.num_records > 1
        assert view.record == view.run.num_records - 1
        assert app.widgets["fit.iteration.0"].text == str(view.run.iterations[-1])
        debugger.set_record(0, 0)  # the user moves the slider: it stays there
        Driver(app).frames(2)
        assert view.record == 0
    finally:
        debugger.stop()
        app.close()
