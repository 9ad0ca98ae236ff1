"""The token scrubber in the app on the headless platform: select frames on the token strip,
edit them, check the decoded motion changed only near them, undo / redo exactly, save; a
token file and a CMU clip; the shipped demo checkpoint through the CLI."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from motionscope.engine.io import load_motion, save_motion
from motionscope.engine.tokenizer import MotionTokenizer, load_tokens, save_tokens
from motionscope.engine.tokenizer.checkpoint import load_checkpoint, save_checkpoint
from imgui_bundle import imgui
from ui_helpers import require_gl

from motionscope.engine.token_session import TokenSession, default_save_paths
from motionscope.viewer.testing import check_reference
from motionscope.viewer.ui.driver import Driver
from motionscope.viewer.ui.platform_headless import HeadlessPlatform
from motionscope.viewer.ui.screens.registry import open_app

REFERENCE = Path(__file__).parent / "reference"
FRAMES = 60


@pytest.fixture(scope="module")
def walk(default_body):
    from motionscope.cli.demo import demo_motion

    return demo_motion(default_body, "walk").slice(0, FRAMES)


def make_app(session, size=(1280, 800)):
    require_gl()
    app = open_app(
        "token-scrubber", session, HeadlessPlatform(size, delta_time=0.05), body_model=session.body, persist=False
    )
    Driver(app).frames(3)
    return app


def decoded(app):
    return next(it.motion for it in app.state.items if it.name.endswith("(decoded)"))


def frame_fx(frame: int, num_frames: int) -> float:
    return frame / (num_frames - 1)


def assert_same_motion(a, b):
    for key in ("global_orient", "body_pose", "transl"):
        assert np.array_equal(getattr(a, key), getattr(b, key)), key


def test_edit_a_range_changes_only_nearby_frames_and_undo_restores_exactly(tiny_tokenizer, default_body, walk):
    session = TokenSession(tiny_tokenizer, default_body, motion=walk, name="walk")
    app = make_app(session)
    drive = Driver(app)
    try:
        n = session.num_frames
        assert n == FRAMES and [it.viewport for it in app.state.items] == [0, 1]
        before_ids = session.ids.copy()
        before = decoded(app)
        before_error = session.error.copy()
        ground_before = app._nodes[app.state.items[1].uid].ground_height
        skin_before = app._nodes[app.state.items[1].uid].mesh.skin_weights
        drive.drag("tokens.strip", (frame_fx(30, n), 0.5), (frame_fx(34, n), 0.5))
        screen_sel = drive.widget("tokens.selection")
        assert screen_sel is not None
        dim = 2
        digit = session.digits()[30:35, dim]
        up = bool((digit < session.levels[dim] - 1).all())
        drive.click(f"tokens.nudge_dim.{dim}")
        drive.click("tokens.nudge_up" if up else "tokens.nudge_down")
        drive.frames(2)
        changed = np.flatnonzero(session.ids != before_ids)
        assert changed.tolist() == list(range(30, 35))  # the selection, nothing else
        r = tiny_tokenizer.model.decoder_receptive_radius
        assert session.affected == (30 - r, 35 + r)
        after = decoded(app)
        lo, hi = session.affected
        for key in ("body_pose", "global_orient"):  # poses: only near the edit
            a, b = getattr(before, key), getattr(after, key)
            assert np.array_equal(a[:lo], b[:lo]) and np.array_equal(a[hi:], b[hi:]), key
        assert not np.allclose(before.body_pose[lo:hi], after.body_pose[lo:hi])
        assert np.array_equal(before.transl[:lo], after.transl[:lo])  # later frames may move rigidly
        # the decoded body is the edited clip: its floor stays put, and the mesh's skin data
        # is reused (only the per-frame transforms are rebuilt after each edit)
        nodes = app._nodes[app.state.items[1].uid]
        assert nodes.ground_height == ground_before and nodes.mesh.skin_weights is skin_before
        np.testing.assert_allclose(nodes.mesh.joints, after.compute_joints(default_body), atol=1e-5)
        message = drive.widget("status.message").text
        assert message.startswith("nudge dim 2") and "decode" in message and " ms" in message
        assert float(drive.widget("tokens.latency").text) == pytest.approx(session.last.decode_ms, abs=1e-3)

        drive.press(imgui.Key.z, ctrl=True)  # undo
        drive.frames(2)
        assert np.array_equal(session.ids, before_ids)
        assert_same_motion(decoded(app), before)
        assert np.array_equal(session.error, before_error)
        drive.press(imgui.Key.y, ctrl=True)  # redo
        drive.frames(2)
        assert changed.tolist() == np.flatnonzero(session.ids != before_ids).tolist()
        assert_same_motion(decoded(app), after)
        # a click on the strip goes to that frame
        drive.click("tokens.strip", fx=frame_fx(50, n))
        drive.frames(1)
        assert app.state.playback.frame == 50 and session.ids[50] == int(drive.widget("tokens.current").text)
        image = app.capture()
        check_reference(image[::2, ::2], REFERENCE / "screen_token_scrubber.png", max_changed=0.02, max_mean=4.0)
        drive.click("tokens.ghost")  # both in one view
        drive.frames(1)
        assert app.state.layout == "single" and len(app.state.items_in(0)) == 2
        drive.click("tokens.ghost")
        drive.frames(2)
        assert app.state.layout == "side-by-side" and len(app.state.items_in(0)) == 1
    finally:
        app.close()


def test_set_copy_paste_splice_undo_and_save(tiny_tokenizer, default_body, walk, tmp_path):
    from motionscope.cli.demo import demo_motion

    jump = demo_motion(default_body, "jump").slice(0, 40)
    session = TokenSession(tiny_tokenizer, default_body, motion=walk, second=jump, name="walk")
    original = session.ids.copy()
    session.set_id(10, 13, 777)
    assert session.ids[10:13].tolist() == [777] * 3
    session.copy(0, 5)
    session.paste(50)
    assert np.array_equal(session.ids[50:55], session.ids[0:5])
    session.splice(0, 10, 20)
    assert np.array_equal(session.ids[20:30], session.second.ids[0:10])
    session.paste(58)  # clipped at the clip's end
    assert np.array_equal(session.ids[58:], session.ids[0:2])
    with pytest.raises(ValueError, match="outside the clip"):
        session.set_id(55, 70, 1)
    with pytest.raises(ValueError, match="must lie in"):
        session.set_id(0, 2, 10**6)
    with pytest.raises(ValueError, match="second motion"):
        session.splice(30, 60, 0)
    edited = session.ids.copy()
    tok_path, motion_path = tmp_path / "out" / "walk.tokens.npz", tmp_path / "out" / "walk.decoded.npz"
    assert session.save(str(tok_path), str(motion_path)) == [str(tok_path), str(motion_path)]
    assert np.array_equal(load_tokens(tok_path).ids, edited)
    saved = load_motion(motion_path)
    assert saved.num_frames == FRAMES and np.allclose(saved.body_pose, session.motion().body_pose, atol=1e-6)
    assert not list(tok_path.parent.glob("*.tmp"))
    while session.undo():
        pass
    assert np.array_equal(session.ids, original) and not session.undo()
    # the token file opens as the original of a new session
    reopened = TokenSession(tiny_tokenizer, default_body, tokens=load_tokens(tok_path), name="edited")
    assert reopened.original_is_decode and np.nanmax(reopened.error) < 1e-5


def test_cmu_clip(cmu_dir, tiny_tokenizer, default_body):
    from motionscope.engine.fitting import fit_joints

    bvh = load_motion(cmu_dir / "12_01.bvh").slice(1, 181)  # 1.5 s at 120 fps
    fit = fit_joints(bvh.joints, bvh.joint_ids, bvh.fps, default_body).to_motion()
    session = TokenSession(tiny_tokenizer, default_body, motion=fit, name="12_01")
    assert session.num_frames == 46  # 1.49 s at 30 fps
    app = make_app(session)
    drive = Driver(app)
    try:
        before = decoded(app)
        session.set_id(20, 22, 4242)
        drive.frames(2)
        r = tiny_tokenizer.model.decoder_receptive_radius
        after = decoded(app)
        assert np.array_equal(before.body_pose[: 20 - r], after.body_pose[: 20 - r])
        assert np.array_equal(before.body_pose[22 + r :], after.body_pose[22 + r :])
        assert np.isfinite(session.error).all()
        drive.click("tokens.undo")
        drive.frames(2)
        assert_same_motion(decoded(app), before)
    finally:
        app.close()


def test_cli_with_a_token_file_and_the_shipped_checkpoint(tmp_path, default_body, walk):
    from motionscope.cli import main
    from motionscope.cli.tokenizer import DEMO_CHECKPOINT

    if not DEMO_CHECKPOINT.exists():
        pytest.skip("the shipped demo checkpoint is not in this checkout")
    tok = MotionTokenizer(load_checkpoint(DEMO_CHECKPOINT))
    tokens_path = tmp_path / "walk.tokens.npz"
    save_tokens(tokens_path, tok.encode(walk, source="walk"))
    shot = tmp_path / "s.png"
    assert main(["scrub-tokens", str(tokens_path), "--headless", "--screenshot", str(shot), "--size", "800x500"]) == 0
    assert shot.stat().st_size > 10_000
    motion_path = tmp_path / "walk.npz"
    save_motion(walk, motion_path)
    assert main(["scrub-tokens", str(motion_path), "--splice", str(tokens_path), "--headless", "--frames", "3"]) == 0
    assert main(["scrub-tokens", str(tmp_path / "missing.npz"), "--headless", "--frames", "1"]) == 2


def test_cli_checkpoint_argument(tmp_path, tiny_tokenizer, walk):
    from motionscope.cli import main

    ckpt = tmp_path / "tiny.pt"
    save_checkpoint(ckpt, tiny_tokenizer.model, tiny_tokenizer.ckpt.normalizer, 30.0, "tiny", root="velocity")
    motion_path = tmp_path / "walk.npz"
    save_motion(walk, motion_path)
    shot = tmp_path / "t.png"
    assert (
        main(
            [
                "scrub-tokens",
                str(motion_path),
                "--checkpoint",
                str(ckpt),
                "--headless",
                "--screenshot",
                str(shot),
                "--size",
                "640x400",
            ]
        )
        == 0
    )
    assert shot.exists()
    assert (
        main(
            ["scrub-tokens", str(motion_path), "--checkpoint", str(tmp_path / "none.pt"), "--headless", "--frames", "1"]
        )
        == 2
    )


def test_save_offers_paths_beside_the_input_and_info_says_what_a_token_file_is(
    tmp_path, tiny_tokenizer, default_body, walk, capsys
):
    from motionscope.cli import main

    source = tmp_path / "clips" / "walk.npz"
    tokens_default, motion_default = default_save_paths(str(source))
    assert tokens_default == str(tmp_path / "clips" / "walk.edited.tokens.npz")
    assert motion_default == str(tmp_path / "clips" / "walk.edited.npz")
    assert default_save_paths(None) == ("", "")
    session = TokenSession(tiny_tokenizer, default_body, motion=walk, name="walk")
    session.set_id(10, 13, 777)
    source.parent.mkdir()
    session.save(tokens_default, motion_default)
    assert main(["info", tokens_default]) == 0
    out = capsys.readouterr().out
    assert "motionscope token file" in out and f"{FRAMES} at 30 fps" in out and "no 'joints'" not in out
    assert main(["info", tokens_default, "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["format"] == "tokens" and info["tokens"] == FRAMES
    assert (
        main(
            [
                "view",
                tokens_default,
                "--headless",
                "--screenshot",
                str(tmp_path / "v.png"),
                "--frames",
                "1",
                "--size",
                "320x240",
            ]
        )
        == 2
    )
    assert "a motionscope token file, not a motion" in capsys.readouterr().err


def test_the_error_strip_of_a_reopened_edited_file_is_flat(tmp_path, tiny_tokenizer, default_body, walk):
    session = TokenSession(tiny_tokenizer, default_body, motion=walk, name="walk")
    session.set_id(10, 13, 777)
    session.save(str(tmp_path / "e.tokens.npz"))
    reopened = TokenSession(tiny_tokenizer, default_body, tokens=load_tokens(tmp_path / "e.tokens.npz"), name="e")
    assert reopened.original_is_decode and np.nanmax(reopened.error) < 1e-4  # compared with itself
    app = make_app(reopened)
    try:
        Driver(app).frames(3)
        m = app.widgets["tokens.error_strip"]
        image = app.platform.screenshot()[int(m.y0) + 14 : int(m.y1) - 1, int(m.x0) + 2 : int(m.x1) - 2].astype(int)
        background = np.array([0.1, 0.105, 0.12]) * 255
        bars = np.abs(image - background).max(axis=2) > 40
        assert bars.mean() < 0.05, f"{bars.mean():.2f} of the strip is bars for a ~0 mm error"
    finally:
        app.close()
