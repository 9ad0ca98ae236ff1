"""``motionscope info`` and ``motionscope export``: output, conversions, exit code 2 on bad input."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from motionscope.cli import main
from motionscope.engine.io import load_motion, save_motion
from motionscope.engine.skeleton import NUM_JOINTS

from test_io_npz import random_params_motion, tiny_body_data


@pytest.fixture()
def params_file(tmp_path):
    path = tmp_path / "clip.npz"
    save_motion(random_params_motion(frames=12, meta={"prompt": "a person waves"}), path)
    return path


@pytest.fixture()
def tiny_body_file(tmp_path):
    path = tmp_path / "SMPLX_TINY.npz"
    np.savez(path, **tiny_body_data())
    return path


def run_cli(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_info_json_on_parameters(capsys, params_file):
    code, out, err = run_cli(capsys, "info", params_file, "--json")
    assert code == 0
    info = json.loads(out)
    assert info["format"] == "params" and info["frames"] == 12 and info["fps"] == 30.0
    assert info["duration_s"] == pytest.approx(0.4)
    assert info["params"]["body_pose"]["shape"] == [12, 63]
    m = load_motion(params_file)
    assert info["params"]["transl"]["range"] == pytest.approx([m.transl.min(), m.transl.max()], abs=1e-5)
    assert info["meta"]["prompt"] == "a person waves"
    assert "joints" not in info


def test_info_text_on_cmu(capsys, cmu_dir):
    code, out, _ = run_cli(capsys, "info", cmu_dir / "131_03.bvh")
    assert code == 0
    rows = dict(line.split(None, 1) for line in out.strip().splitlines())
    assert rows["format"] == "bvh" and rows["frames"] == "1102" and rows["fps"] == "120"
    assert rows["duration"] == "9.183 s"
    assert rows["joints"].startswith("23: 0 pelvis (Hips), 1 left_hip (LeftHip)")
    assert rows["extent"].endswith(" m") and rows["skeleton"] == "cmu"


def test_info_json_joint_extents(capsys, tmp_path):
    joints = np.zeros((4, 22, 3))
    joints[:, :, 1] = np.linspace(0, 1.7, 22)
    joints[2, 3, 0] = -0.5
    np.save(tmp_path / "h.npy", joints)
    code, out, _ = run_cli(capsys, "info", tmp_path / "h.npy", "--json")
    info = json.loads(out)
    assert info["format"] == "humanml22" and info["fps"] == 20.0
    assert info["joints"]["count"] == 22 and info["joints"]["names"][:2] == ["pelvis", "left_hip"]
    assert info["joints"]["extent_m"] == {"x": [-0.5, 0.0], "y": [0.0, 1.7], "z": [0.0, 0.0]}
    code, out, _ = run_cli(capsys, "info", tmp_path / "h.npy", "--json", "--fps", "50")
    assert json.loads(out)["fps"] == 50.0


def test_bvh_scale_flag(capsys, cmu_dir):
    extent = lambda argv: json.loads(run_cli(capsys, "info", cmu_dir / "12_01.bvh", "--json", *argv)[1])["joints"][
        "extent_m"
    ]["y"]
    default, doubled = extent([]), extent(["--bvh-scale", str(2 * 0.056444)])
    assert doubled == pytest.approx([2 * default[0], 2 * default[1]], rel=1e-4)
    code, _, err = run_cli(capsys, "info", cmu_dir / "12_01.bvh", "--bvh-scale", "0")
    assert code == 2 and "BVH scale must be a positive number" in err


def test_export_joints_with_named_body_model(capsys, params_file, tiny_body_file, tmp_path):
    from motionscope.defaults import load_body_model

    out = tmp_path / "joints.npz"
    code, stdout, err = run_cli(
        capsys, "export", params_file, "--to", "joints", "--out", out, "--body-model", tiny_body_file, "--json"
    )
    assert code == 0, err
    assert json.loads(stdout) == {
        "file": str(params_file),
        "to": "joints",
        "out": str(out),
        "frames": 12,
        "fps": 30.0,
        "joints": NUM_JOINTS,
    }
    back = load_motion(out)
    assert back.meta["format"] == "smplx55" and back.meta["prompt"] == "a person waves"
    expected = load_motion(params_file).compute_joints(load_body_model(tiny_body_file))
    np.testing.assert_allclose(back.joints, expected, atol=1e-6)


def test_export_joints_with_default_body(capsys, params_file, tmp_path, default_body):
    out = tmp_path / "j.npz"
    assert run_cli(capsys, "export", params_file, "--to", "joints", "--out", out)[0] == 0
    np.testing.assert_allclose(
        load_motion(out).joints, load_motion(params_file).compute_joints(default_body), atol=1e-5
    )


def test_export_params_and_smplx85(capsys, params_file, tmp_path):
    code, stdout, _ = run_cli(capsys, "export", params_file, "--to", "params", "--out", tmp_path / "p.npz")
    assert code == 0 and stdout.strip() == str(tmp_path / "p.npz")
    src, back = load_motion(params_file), load_motion(tmp_path / "p.npz")
    np.testing.assert_array_equal(back.body_pose, src.body_pose)
    assert run_cli(capsys, "export", params_file, "--to", "smplx85", "--out", tmp_path / "s.npz")[0] == 0
    with np.load(tmp_path / "s.npz") as npz:
        np.testing.assert_allclose(npz["smplx85"], src.to_smplx85())
        assert float(npz["fps"]) == 30.0


def test_export_bvh_to_joints_keeps_its_joints(capsys, cmu_dir, tmp_path):
    out = tmp_path / "cmu.npz"
    assert run_cli(capsys, "export", cmu_dir / "12_01.bvh", "--to", "joints", "--out", out)[0] == 0
    src, back = load_motion(cmu_dir / "12_01.bvh"), load_motion(out)
    assert back.joint_ids == src.joint_ids and back.fps == 120.0
    assert back.meta["bvh_joint_names"] == src.meta["bvh_joint_names"]
    np.testing.assert_allclose(back.joints, src.joints)


@pytest.mark.parametrize(
    "argv, fragment",
    [
        (["info", "{tmp}/missing.npz"], "{tmp}/missing.npz: cannot read file"),
        (["info", "{tmp}/bad.bvh"], "{tmp}/bad.bvh: truncated BVH"),
        (["info", "{tmp}/joints.npy"], "{tmp}/joints.npy: joint file has no frame rate; pass one (--fps N)"),
        (["info", "{tmp}/joints.npy", "--fps", "0"], "{tmp}/joints.npy: fps must be a positive frame rate, got 0.0"),
        (["info", "{tmp}/joints.npy", "--fps", "-5"], "{tmp}/joints.npy: fps must be a positive frame rate"),
        (
            ["export", "{tmp}/joints.npy", "--fps", "30", "--to", "params", "--out", "{tmp}/o.npz"],
            "{tmp}/joints.npy: holds joints only, no SMPL-X parameters; to get params fit them first: motionscope fit",
        ),
        (["export", "{tmp}/joints.npy", "--fps", "30", "--to", "smplx85", "--out", "{tmp}/o.npz"], "motionscope fit"),
        (
            ["export", "{tmp}/clip.npz", "--to", "params", "--out", "{tmp}/o.txt"],
            "{tmp}/o.txt: motionscope writes motions as .npz",
        ),
        (
            ["export", "{tmp}/clip.npz", "--to", "joints", "--out", "{tmp}/o.npz", "--body-model", "{tmp}/nope.npz"],
            "{tmp}/nope.npz",
        ),
    ],
)
def test_bad_input_exits_2_with_one_line(capsys, tmp_path, argv, fragment):
    save_motion(random_params_motion(), tmp_path / "clip.npz")
    np.save(tmp_path / "joints.npy", np.zeros((3, 55, 3)))
    (tmp_path / "bad.bvh").write_text("HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n")
    code, out, err = run_cli(capsys, *[a.format(tmp=tmp_path) for a in argv])
    assert code == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    assert fragment.format(tmp=tmp_path) in lines[0]
    assert not (tmp_path / "o.npz").exists()


def test_subprocess_exit_code(tmp_path):
    (tmp_path / "x.bvh").write_bytes(b"\x00\x01\x02")
    proc = subprocess.run(
        [sys.executable, "-m", "motionscope", "info", str(tmp_path / "x.bvh")],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 2 and proc.stdout == ""
    assert (
        proc.stderr.strip() == f"error: {tmp_path / 'x.bvh'}: not a motion file: the content is neither "
        "a NumPy .npz/.npy archive nor BVH text (starts with b'\\x00\\x01\\x02')"
    )


@pytest.mark.parametrize("sub", ["info", "export"])
def test_help(capsys, sub):
    """``--help`` prints the subcommand's usage on stdout (so it pages and greps), nothing on
    stderr, and exits 0 without reading anything."""
    with pytest.raises(SystemExit) as info:
        main([sub, "--help"])
    assert info.value.code == 0
    out, err = capsys.readouterr()
    assert out.startswith(f"usage: motionscope {sub} ") and err == ""


def test_closed_stdout_pipe_ends_quietly(cmu_dir):
    """``motionscope info --json | head``: when the reader has gone, no traceback, exit 141."""
    import os
    import subprocess
    import sys

    read_end, write_end = os.pipe()
    os.close(read_end)  # every write by the child now fails with EPIPE
    try:
        done = subprocess.run(
            [sys.executable, "-m", "motionscope", "info", str(cmu_dir / "12_01.bvh"), "--json"],
            stdout=write_end,
            stderr=subprocess.PIPE,
            text=True,
            timeout=120,
        )
    finally:
        os.close(write_end)
    assert done.returncode == 141, done.stderr
    assert "Traceback" not in done.stderr
