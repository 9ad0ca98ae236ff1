"""``motionscope fit``: JSON rows, outputs with a fit report, skipping up-to-date outputs,
shards that partition the inputs, bad files reported while the others are still written."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

from motionscope.cli import main
from motionscope.engine.fitting import load_history
from motionscope.engine.io import load_motion, save_motion
from motionscope.engine.motion import Motion
from tests.test_fit import smooth_motion


@pytest.fixture(scope="module")
def clip_joints(default_body):
    _, joints = smooth_motion(default_body, 24, 30, seed=11)
    return joints


def write_clips(folder, joints, names=("a", "b", "c")) -> list[str]:
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for i, name in enumerate(names):
        path = folder / f"{name}.npz"
        save_motion(Motion(fps=30, joints=joints + 0.01 * i), path)
        paths.append(str(path))
    return paths


def run_fit(capsys, *argv) -> tuple[int, list[dict], str]:
    code = main(["fit", *map(str, argv), "--json"])
    out, err = capsys.readouterr()
    return code, [json.loads(line) for line in out.splitlines() if line.strip()], err


def test_fit_writes_parameters_with_a_report_and_json_rows(tmp_path, capsys, clip_joints, default_body):
    inputs = write_clips(tmp_path / "in", clip_joints, names=("walk",))
    code, rows, _ = run_fit(capsys, *inputs, "--out", tmp_path / "out", "--history")
    assert code == 0 and len(rows) == 1
    row = rows[0]
    assert {"file", "frames", "recipe", "mpjpe_mm", "seconds"} <= set(row)
    assert row["frames"] == 24 and row["recipe"] == "default" and row["status"] == "fitted"
    assert row["mpjpe_mm"] < 5.0
    motion = load_motion(tmp_path / "out" / "walk.npz")
    assert motion.has_params and motion.fps == 30 and motion.body_pose.shape == (24, 63)
    report = motion.meta["fit"]
    assert report["recipe"] == "default" and report["settings"]["iterations"] == get_default_iterations()
    assert len(report["per_joint_error_mm"]) == 28 and report["mpjpe_mm"] == row["mpjpe_mm"]
    np.testing.assert_allclose(motion.compute_joints(default_body)[:, 0], clip_joints[:, 0], atol=5e-3)
    history = load_history(tmp_path / "out" / "walk.history.npz")
    assert history["joints"].shape[1:] == (24, 28, 3)


def get_default_iterations() -> int:
    from motionscope.engine.fitting import DefaultRecipe

    return DefaultRecipe().iterations


def test_rerun_skips_up_to_date_outputs_and_refits_changed_ones(tmp_path, capsys, clip_joints):
    inputs = write_clips(tmp_path / "in", clip_joints, names=("a", "b"))
    out = tmp_path / "out"
    assert run_fit(capsys, *inputs, "--out", out)[0] == 0
    code, rows, _ = run_fit(capsys, *inputs, "--out", out)
    assert code == 0 and [r["status"] for r in rows] == ["skipped", "skipped"]
    assert all(r["mpjpe_mm"] is not None and r["frames"] == 24 for r in rows)
    # A newer input, a different recipe, or a truncated output each force a refit.
    later = os.stat(out / "a.npz").st_mtime + 10
    os.utime(inputs[0], (later, later))
    (out / "b.npz").write_bytes(b"PK\x03\x04 truncated")
    code, rows, _ = run_fit(capsys, *inputs, "--out", out)
    assert [r["status"] for r in rows] == ["fitted", "fitted"]
    code, rows, _ = run_fit(capsys, inputs[0], "--out", out, "--recipe", "paper")
    assert rows[0]["status"] == "fitted" and rows[0]["recipe"] == "paper"


def test_shards_partition_the_inputs(tmp_path, capsys, clip_joints):
    inputs = write_clips(tmp_path / "in", clip_joints, names=("a", "b", "c", "d", "e"))
    seen = []
    for k in range(3):
        code, rows, _ = run_fit(capsys, tmp_path / "in", "--out", tmp_path / "out", "--shard", f"{k}/3")
        assert code == 0
        seen.append({r["file"] for r in rows})
    assert sum(len(s) for s in seen) == 5 and set().union(*seen) == set(inputs)
    assert sorted(p.name for p in (tmp_path / "out").glob("*.npz")) == ["a.npz", "b.npz", "c.npz", "d.npz", "e.npz"]
    assert main(["fit", inputs[0], "--out", str(tmp_path / "out"), "--shard", "3/3"]) == 2
    assert "0 <= K < N" in capsys.readouterr().err


def test_a_bad_file_is_reported_and_the_rest_still_written(tmp_path, capsys, clip_joints):
    inputs = write_clips(tmp_path / "in", clip_joints, names=("a", "c"))
    bad = tmp_path / "in" / "b.npz"
    bad.write_bytes(b"not a motion")
    missing = tmp_path / "in" / "gone.bvh"
    code, rows, err = run_fit(capsys, *inputs, bad, missing, "--out", tmp_path / "out")
    assert code == 1
    status = {os.path.basename(r["file"]): r["status"] for r in rows}
    assert status == {"a.npz": "fitted", "b.npz": "failed", "c.npz": "fitted", "gone.bvh": "failed"}
    assert (tmp_path / "out" / "a.npz").exists() and (tmp_path / "out" / "c.npz").exists()
    assert not (tmp_path / "out" / "b.npz").exists()
    assert "2 fitted, 0 up to date, 2 failed" in err and str(bad) in err
    assert not list((tmp_path / "out").glob("*.tmp*"))  # no temp files left behind


def test_humanml22_input_and_bad_usage(tmp_path, capsys, clip_joints):
    path = tmp_path / "h.npy"
    np.save(path, clip_joints[:, :22])
    code, rows, _ = run_fit(capsys, path, "--out", tmp_path / "out", "--input-format", "humanml22", "--fps", "30")
    assert code == 0 and rows[0]["mpjpe_mm"] < 5.0
    assert load_motion(tmp_path / "out" / "h.npz").meta["fit"]["fit_joint_ids"] == list(range(22))
    assert main(["fit", str(path), "--out", str(tmp_path / "out"), "--shard", "two/3"]) == 2
    assert "--shard" in capsys.readouterr().err


@pytest.mark.skipif(__import__("torch").cuda.is_available(), reason="checks the no-CUDA message")
def test_cuda_device_without_cuda_is_a_clear_error(tmp_path, capsys, clip_joints):
    inputs = write_clips(tmp_path / "in", clip_joints, names=("a",))
    assert main(["fit", *inputs, "--out", str(tmp_path / "out"), "--device", "cuda"]) == 2
    assert "CUDA is not available" in capsys.readouterr().err


def test_fit_shape_on_a_cmu_clip(tmp_path, capsys, cmu_dir):
    code, rows, _ = run_fit(capsys, cmu_dir / "12_01.bvh", "--out", tmp_path, "--fit-shape")
    assert code == 0 and rows[0]["frames"] == 523  # the added T-pose (frame 0) dropped on read
    motion = load_motion(tmp_path / "12_01.npz")
    assert motion.betas is not None and motion.meta["fit"]["fit_shape"] is True
    assert rows[0]["mpjpe_mm"] < 40.0  # a different skeleton: joint centres differ, not just lengths


def test_bvh_fit_hints_at_the_foreign_skeleton_settings_and_takes_them(tmp_path, capsys, cmu_dir):
    code, rows, err = run_fit(capsys, cmu_dir / "12_01.bvh", "--out", tmp_path / "a")
    assert code == 0 and "hint" in err and "--fit-bones --pose-prior 1e-3" in err
    plain_mm = rows[0]["mpjpe_mm"]
    code, rows, err = run_fit(
        capsys, cmu_dir / "12_01.bvh", "--out", tmp_path / "b", "--fit-bones", "--pose-prior", "1e-3"
    )
    assert code == 0 and "hint" not in err
    report = load_motion(tmp_path / "b" / "12_01.npz").meta["fit"]
    assert report["settings"]["pose_prior"] == 1e-3 and report["fit_bones"] is True
    # CMU's bones, not SMPL-X's: the fitted skeleton is far closer (measured 13 mm against 48);
    # the body's own skeleton, posed, is further off than either
    assert rows[0]["mpjpe_mm"] < 0.5 * plain_mm and rows[0]["body_mpjpe_mm"] > rows[0]["mpjpe_mm"]
    # CMU's torso is ~40 cm from hip to head, SMPL-X's ~65 (measured: 27 cm shorter)
    changes = report["bone_length_change_cm"]
    torso = ("pelvis-spine1", "spine1-spine2", "spine2-spine3", "spine3-neck", "neck-head")
    assert sum(changes[bone] for bone in torso) < -15.0
    assert main(["info", str(tmp_path / "b" / "12_01.npz")]) == 0
    assert "bone lengths fitted (largest: " in capsys.readouterr().out


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--pose-prior", "-1"], "must be >= 0"),
        (["--recipe", "paper", "--pose-prior", "1e-3"], "only the default recipe"),
        (["--recipe", "paper", "--fit-bones"], "only the default recipe"),
    ],
)
def test_bad_pose_prior_is_a_clear_error(tmp_path, capsys, clip_joints, extra, message):
    inputs = write_clips(tmp_path / "in", clip_joints, names=("a",))
    assert main(["fit", *inputs, "--out", str(tmp_path / "out"), *extra]) == 2
    assert message in capsys.readouterr().err


def test_lowpass_is_recorded_and_a_changed_cut_off_refits(tmp_path, capsys, clip_joints):
    noisy = clip_joints + np.random.default_rng(0).normal(0, 0.01, clip_joints.shape)
    inputs = write_clips(tmp_path / "in", noisy, names=("a",))
    out = tmp_path / "out"
    code, rows, _ = run_fit(capsys, *inputs, "--out", out, "--lowpass", "6")
    assert code == 0 and rows[0]["input_mpjpe_mm"] > rows[0]["mpjpe_mm"]
    assert load_motion(out / "a.npz").meta["fit"]["lowpass_hz"] == 6.0
    assert main(["info", str(out / "a.npz")]) == 0  # the file says how it was made
    fit_line = [line for line in capsys.readouterr().out.splitlines() if line.startswith("fit ")]
    assert fit_line and "low-pass 6 Hz" in fit_line[0] and f"{rows[0]['mpjpe_mm']:.2f} mm" in fit_line[0]
    assert run_fit(capsys, *inputs, "--out", out, "--lowpass", "6")[1][0]["status"] == "skipped"
    assert run_fit(capsys, *inputs, "--out", out)[1][0]["status"] == "fitted"
    assert main(["fit", *inputs, "--out", str(out), "--lowpass", "0"]) == 2
    assert "--lowpass: must be a positive frequency" in capsys.readouterr().err
    code, rows, err = run_fit(capsys, *inputs, "--out", out, "--lowpass", "20", "--force")  # 30 fps input
    assert code == 1 and rows[0]["status"] == "failed"
    assert inputs[0] in rows[0]["error"] and "half the frame rate (15 Hz at 30 fps)" in rows[0]["error"]


def test_batched_run_writes_every_output(tmp_path, capsys, clip_joints):
    write_clips(tmp_path / "in", clip_joints, names=("a", "b", "c"))
    bad = tmp_path / "in" / "bad.npy"
    bad.write_bytes(b"\x93NUMPY broken")
    code, rows, err = run_fit(capsys, tmp_path / "in", "--out", tmp_path / "out", "--batch-frames", "40")
    assert code == 1 and "3 fitted, 0 up to date, 1 failed" in err
    fitted = {os.path.basename(r["file"]): r for r in rows if r["status"] == "fitted"}
    assert sorted(fitted) == ["a.npz", "b.npz", "c.npz"]
    assert all(r["frames"] == 24 and r["mpjpe_mm"] < 5.0 for r in fitted.values())
    for name in fitted:
        assert load_motion(tmp_path / "out" / name).body_pose.shape == (24, 63)


def test_inputs_with_the_same_stem_are_refused(tmp_path, capsys, clip_joints):
    write_clips(tmp_path / "x", clip_joints, names=("walk",))
    write_clips(tmp_path / "y", clip_joints, names=("walk",))
    code = main(["fit", str(tmp_path / "x"), str(tmp_path / "y"), "--out", str(tmp_path / "out"), "--shard", "0/2"])
    assert code == 2 and "same stem" in capsys.readouterr().err


def test_a_changed_body_model_fps_or_input_format_refits(tmp_path, capsys, clip_joints, default_body):
    from motionscope.defaults import default_body_path

    inputs = write_clips(tmp_path / "in", clip_joints, names=("a",))
    out = tmp_path / "out"
    assert run_fit(capsys, *inputs, "--out", out)[0] == 0
    report = load_motion(out / "a.npz").meta["fit"]
    assert report["body_model_sha256"] == default_body.content_hash()
    assert report["fps_option"] is None and report["input_format"] == "auto"
    # The same body under another name is the same body: still up to date.
    copy = tmp_path / "SMPLX_COPY.npz"
    copy.write_bytes(default_body_path().read_bytes())
    assert run_fit(capsys, *inputs, "--out", out, "--body-model", copy)[1][0]["status"] == "skipped"
    # A bigger body (another file content) refits, and so do another fps or input format.
    with np.load(default_body_path()) as npz:
        data = {k: npz[k] for k in npz.files}
    data["v_template"] = data["v_template"] * 1.1
    bigger = tmp_path / "SMPLX_BIGGER.npz"
    np.savez(bigger, **data)
    code, rows, _ = run_fit(capsys, *inputs, "--out", out, "--body-model", bigger)
    assert rows[0]["status"] == "fitted"
    assert load_motion(out / "a.npz").meta["fit"]["body_model"] == str(bigger)
    assert run_fit(capsys, *inputs, "--out", out, "--body-model", bigger)[1][0]["status"] == "skipped"
    code, rows, _ = run_fit(capsys, *inputs, "--out", out, "--body-model", bigger, "--fps", "60")
    assert rows[0]["status"] == "fitted" and rows[0]["fps"] == 60
    code, rows, _ = run_fit(
        capsys, *inputs, "--out", out, "--body-model", bigger, "--fps", "60", "--input-format", "joints"
    )
    assert rows[0]["status"] == "fitted"


def test_frames_with_every_joint_missing_are_counted_and_named(tmp_path, capsys, clip_joints):
    joints = clip_joints.copy()
    joints[5:9] = np.nan
    joints[15] = np.nan
    path = tmp_path / "gaps.npz"
    save_motion(Motion(fps=30, joints=joints), path)
    code, rows, err = run_fit(capsys, path, "--out", tmp_path / "out")
    assert code == 0
    report = load_motion(tmp_path / "out" / "gaps.npz").meta["fit"]
    assert report["frames_without_joints"] == 5
    assert report["frames_without_joints_ranges"] == [[5, 8], [15, 15]]
    assert "5 frames have no joint at all (frames 5-8, 15)" in err
    assert main(["info", str(tmp_path / "out" / "gaps.npz")]) == 0
    assert "5 frames without joints, interpolated (5-8, 15)" in capsys.readouterr().out


def test_threads_default_to_one_for_small_inputs_and_obey_the_option(tmp_path, capsys, clip_joints, monkeypatch):
    import torch

    from motionscope.cli.common import LARGE_INPUT_FRAMES, default_threads

    assert default_threads(None) == 1 and default_threads(600) == 1
    monkeypatch.setattr(os, "getloadavg", lambda: (0.0, 0.0, 0.0))
    assert default_threads(LARGE_INPUT_FRAMES) == (os.cpu_count() or 1)  # a quiet machine: every core
    monkeypatch.setattr(os, "getloadavg", lambda: (float(os.cpu_count() or 1), 0.0, 0.0))
    assert default_threads(LARGE_INPUT_FRAMES) == 1  # every core busy: one thread
    before = torch.get_num_threads()
    try:
        inputs = write_clips(tmp_path / "in", clip_joints, names=("a",))
        assert run_fit(capsys, *inputs, "--out", tmp_path / "out")[0] == 0
        assert torch.get_num_threads() == 1  # 24 frames
        assert run_fit(capsys, *inputs, "--out", tmp_path / "out2", "--threads", "2")[0] == 0
        assert torch.get_num_threads() == 2
        assert main(["fit", inputs[0], "--out", str(tmp_path / "o3"), "--threads", "0"]) == 2
        assert "--threads: must be at least 1" in capsys.readouterr().err
    finally:
        torch.set_num_threads(before)
