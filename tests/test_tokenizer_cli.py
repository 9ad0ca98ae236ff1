"""``motionscope tokenizer`` end to end: train (a few steps), eval --json with Table A2's keys,
encode -> documented token file -> decode, and one-line errors that name the file."""

from __future__ import annotations

import json

import numpy as np
import pytest

from motionscope.cli import main
from motionscope.cli.tokenizer import DEMO_CHECKPOINT
from motionscope.engine.io import load_motion, save_motion
from motionscope.engine.motion import Motion
from motionscope.engine.tokenizer.checkpoint import load_checkpoint
from test_tokenizer_support import write_clips

# Bounds for the shipped checkpoint: a little above what it reaches, below what the previous
# one did, so a regression fails. On the first 8 clips of procedural seed 11: 19.4 cm whole /
# 7.3 cm windowed global position, 6.0 deg local rotation, 6.2 cm local position, perplexity
# 47.9 (previous checkpoint: 31.2 / 9.0 cm, 15.2 deg, 8.6 cm, 15.1). On CMU 131_01 fitted with
# --fit-bones: 71.1 cm whole / 27.4 cm windowed, 18.4 deg, 15.1 cm (previous: 113.9 / 67.0 cm,
# 20.7 deg, 18.8 cm).
PROC_CLIPS = 8
PROC_GLOBAL_POS_BOUND_CM = 24.0
PROC_LOCAL_ROT_BOUND_DEG = 7.5
PROC_LOCAL_POS_BOUND_CM = 7.0
PROC_WINDOWED_GLOBAL_POS_BOUND_CM = 8.2
PROC_PERPLEXITY_BOUND = 35.0
CMU_GLOBAL_POS_BOUND_CM = 90.0
CMU_WINDOWED_BOUND_CM = 35.0
CMU_LOCAL_ROT_BOUND_DEG = 19.5
CMU_LOCAL_POS_BOUND_CM = 16.5
KEYS = ("local_rot_deg", "local_pos_cm", "global_rot_deg", "global_pos_cm", "vel_cm_s", "codebook_usage", "perplexity")


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    root = tmp_path_factory.mktemp("cli")
    data = write_clips(root / "data", 6, frames=50, seed=5)
    ckpt = root / "tiny.pt"
    assert (
        main(
            [
                "tokenizer",
                "train",
                "--data",
                str(data),
                "--out",
                str(ckpt),
                "--preset",
                "tiny",
                "--steps",
                "3",
                "--batch",
                "4",
                "--crop",
                "16",
                "--no-progress",
                "--device",
                "cpu",
            ]
        )
        == 0
    )
    return data, ckpt


def test_eval_json_has_table_a2_keys(trained, capsys):
    data, ckpt = trained
    capsys.readouterr()
    assert main(["tokenizer", "eval", str(ckpt), "--data", str(data), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert all(k in out and np.isfinite(out[k]) for k in KEYS)
    assert out["clips"] == 6 and out["frames"] == 300 and 0 < out["codebook_usage"] <= 1
    assert out["checkpoint_id"] == load_checkpoint(ckpt).id
    windowed = out["windowed"]  # the second protocol: 64-frame windows, each put back where it was
    assert windowed["window"] == 64 and all(np.isfinite(windowed[k]) for k in KEYS[:5])
    assert main(["tokenizer", "eval", str(ckpt), "--data", str(data), "--json", "--window", "0"]) == 0
    assert "windowed" not in json.loads(capsys.readouterr().out)
    assert main(["tokenizer", "eval", str(ckpt), "--data", str(data), "--window", "-1"]) == 2
    assert "--window must be >= 0" in capsys.readouterr().err


def test_encode_decode_round_trip(trained, tmp_path, capsys):
    data, ckpt = trained
    src = data / "clip002.npz"
    tokens = tmp_path / "clip.tokens.npz"
    assert main(["tokenizer", "encode", str(src), "--out", str(tokens), "--checkpoint", str(ckpt)]) == 0
    with np.load(tokens) as z:
        assert str(z["format"]) == "motionscope-tokens"
        assert z["ids"].shape == (50,) and z["ids"].dtype == np.int32
        assert float(z["fps"]) == 30.0 and str(z["checkpoint_id"]) == load_checkpoint(ckpt).id
        assert z["levels"].tolist() == [8, 8, 8, 6, 5]
        original = load_motion(src)
        np.testing.assert_allclose(z["origin"][[0, 2]], original.transl[0, [0, 2]], atol=1e-6)
    out = tmp_path / "decoded.npz"
    assert main(["tokenizer", "decode", str(tokens), "--out", str(out), "--checkpoint", str(ckpt), "--json"]) == 0
    decoded = load_motion(out)
    assert decoded.num_frames == 50 and decoded.fps == 30.0 and decoded.has_params


def test_errors_name_the_file(trained, tmp_path, capsys):
    data, ckpt = trained
    assert main(["tokenizer", "eval", str(tmp_path / "nope.pt"), "--data", str(data)]) == 2
    assert "nope.pt: tokenizer checkpoint not found" in capsys.readouterr().err
    bogus = tmp_path / "bogus.npz"
    np.savez(bogus, ids=np.zeros(3))
    assert main(["tokenizer", "decode", str(bogus), "--out", str(tmp_path / "o.npz"), "--checkpoint", str(ckpt)]) == 2
    assert "bogus.npz: not a motionscope token file" in capsys.readouterr().err
    joints_only = tmp_path / "joints.npz"
    save_motion(Motion(fps=30, joints=np.zeros((10, 22, 3), np.float32)), str(joints_only))
    assert (
        main(["tokenizer", "encode", str(joints_only), "--out", str(tmp_path / "t.npz"), "--checkpoint", str(ckpt)])
        == 2
    )
    assert "joints.npz" in capsys.readouterr().err
    assert (
        main(
            [
                "tokenizer",
                "train",
                "--data",
                str(tmp_path / "missing"),
                "--out",
                str(tmp_path / "x.pt"),
                "--preset",
                "tiny",
                "--steps",
                "1",
            ]
        )
        == 2
    )
    assert "missing: data folder not found" in capsys.readouterr().err


@pytest.mark.skipif(not DEMO_CHECKPOINT.exists(), reason="demo checkpoint not built")
def test_shipped_demo_checkpoint_reconstructs_held_out_procedural_clips(default_body):
    """The shipped checkpoint is small, says how it was trained, and reconstructs procedural
    clips it never saw, under both protocols (seed 11: held out of its training, and of
    every choice made for its recipe)."""
    from motionscope.assets_procedural.motions.library import generate_dataset
    from motionscope.engine.tokenizer.data import motion_to_clip
    from motionscope.engine.tokenizer.train import evaluate

    assert DEMO_CHECKPOINT.stat().st_size <= 10 * 1024 * 1024
    ckpt = load_checkpoint(DEMO_CHECKPOINT)
    assert ckpt.preset == "demo" and ckpt.model.config.levels == (8, 8, 8, 6, 5) and ckpt.root == "rot6d"
    settings = ckpt.info["settings"]
    assert settings["recipe"] == "motionscope" and settings["random_heading"] and ckpt.info["step"] == settings["steps"]
    clips = [motion_to_clip(m, ckpt.fps) for m in generate_dataset(PROC_CLIPS, seed=11, body=default_body)]
    res = evaluate(ckpt.model, ckpt.normalizer, clips, default_body, ckpt.root)
    win = res["windowed"]
    assert res["global_pos_cm"] < PROC_GLOBAL_POS_BOUND_CM and res["local_rot_deg"] < PROC_LOCAL_ROT_BOUND_DEG
    assert win["global_pos_cm"] < PROC_WINDOWED_GLOBAL_POS_BOUND_CM and win["local_pos_cm"] < PROC_LOCAL_POS_BOUND_CM
    assert res["perplexity"] > PROC_PERPLEXITY_BOUND


@pytest.mark.skipif(not DEMO_CHECKPOINT.exists(), reason="demo checkpoint not built")
def test_shipped_demo_checkpoint_reconstructs_a_held_out_cmu_take(default_body, cmu_dir):
    """Real mocap the checkpoint never saw (131_01 is one of its held-out CMU takes), fitted
    the way its training takes were (``fit --fit-bones --pose-prior 1e-3``)."""
    from motionscope.engine.fitting import fit_joints
    from motionscope.engine.tokenizer.data import motion_to_clip
    from motionscope.engine.tokenizer.train import evaluate

    ckpt = load_checkpoint(DEMO_CHECKPOINT)
    assert any(src.endswith("131_01.npz") for src in ckpt.info["heldout_clips"])
    assert not any("131_01" in f for f in ckpt.info.get("train_files", []))
    bvh = load_motion(cmu_dir / "131_01.bvh")
    fitted = fit_joints(bvh.joints, bvh.joint_ids, bvh.fps, default_body, fit_bones=True, pose_prior=1e-3).to_motion()
    res = evaluate(ckpt.model, ckpt.normalizer, [motion_to_clip(fitted, ckpt.fps)], default_body, ckpt.root)
    assert res["global_pos_cm"] < CMU_GLOBAL_POS_BOUND_CM and res["windowed"]["global_pos_cm"] < CMU_WINDOWED_BOUND_CM
    assert res["local_rot_deg"] < CMU_LOCAL_ROT_BOUND_DEG and res["local_pos_cm"] < CMU_LOCAL_POS_BOUND_CM
