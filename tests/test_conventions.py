"""CLI conventions: bad input exits 2 everywhere (also a headless capture of a file that could
not be read), files are written with the user's umask, ``export --out x.npy`` writes the
bare array."""

from __future__ import annotations

import json
import os
import stat

import numpy as np
import pytest

from motionscope.cli import main
from motionscope.engine.io import load_motion, save_motion
from motionscope.engine.motion import Motion
from ui_helpers import walking_joints


@pytest.fixture
def umask_022():
    old = os.umask(0o022)
    yield
    os.umask(old)


def mode(path) -> int:
    return stat.S_IMODE(os.stat(path).st_mode)


def test_view_headless_screenshot_after_a_load_error_exits_2(tmp_path, capsys):
    bad = tmp_path / "broken.bvh"
    bad.write_text("HIERARCHY\nROOT hips {\n")
    shot = tmp_path / "shot.png"
    code = main(
        ["view", str(bad), "--headless", "--screenshot", str(shot), "--frames", "2", "--size", "320x240", "--json"]
    )
    out, err = capsys.readouterr()
    assert code == 2
    assert str(bad) in err and "error" in err
    assert json.loads(out)["errors"] and shot.exists()  # the capture (with the error shown) is still written


def test_outputs_are_written_with_the_users_umask(tmp_path, capsys, umask_022):
    from motionscope.engine.tokenizer.codec import TokenSequence, save_tokens

    clip = tmp_path / "walk.npz"
    save_motion(walking_joints(frames=20), clip)
    assert mode(clip) == 0o644
    assert main(["export", str(clip), "--to", "joints", "--out", str(tmp_path / "j.npz")]) == 0
    assert mode(tmp_path / "j.npz") == 0o644
    tokens = TokenSequence(np.zeros(3, np.int64), 30.0, "id", (8, 8, 8, 6, 5), np.zeros(3, np.float32))
    save_tokens(tmp_path / "edited.tokens.npz", tokens)  # token files and checkpoints: engine.io.atomic_output
    assert mode(tmp_path / "edited.tokens.npz") == 0o644
    assert main(["procedural", "--out", str(tmp_path / "proc"), "--n", "2", "--seed", "0"]) == 0
    assert main(["stats", str(tmp_path / "proc"), "--report", str(tmp_path / "stats.html"), "--tsne-sample", "0"]) == 0
    capsys.readouterr()
    written = [tmp_path / "stats.html"] + [p for p in (tmp_path / "proc").iterdir()]
    assert written and {p.name: mode(p) for p in written} == {p.name: 0o644 for p in written}


def test_export_joints_to_npy_writes_the_bare_array(tmp_path, capsys, default_body):
    from motionscope.cli.demo import simple_walk

    joints_clip = tmp_path / "walk.npz"
    walk = walking_joints(frames=20)
    save_motion(walk, joints_clip)
    assert main(["export", str(joints_clip), "--to", "joints", "--out", str(tmp_path / "x.npy")]) == 0
    err = capsys.readouterr().err
    array = np.load(tmp_path / "x.npy")
    assert array.shape == (20, 22, 3) and array.dtype == np.float32
    np.testing.assert_allclose(array, walk.joints, atol=1e-6)
    assert "bare" in err and "fps" in err
    params = tmp_path / "params.npz"
    save_motion(simple_walk(seconds=1.0), params)
    assert main(["export", str(params), "--to", "joints", "--out", str(tmp_path / "p.npy")]) == 0
    assert np.load(tmp_path / "p.npy").shape == (30, 55, 3)
    assert main(["export", str(params), "--to", "smplx85", "--out", str(tmp_path / "s.npy")]) == 0
    assert np.load(tmp_path / "s.npy").shape == (30, 85)
    assert main(["export", str(params), "--to", "params", "--out", str(tmp_path / "q.npy")]) == 2
    assert "a .npy holds one" in capsys.readouterr().err
    assert not (tmp_path / "q.npy").exists()
    assert isinstance(load_motion(params), Motion)
