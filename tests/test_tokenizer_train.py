"""Training: a few steps lower the loss, runs are deterministic for a seed, an interrupted
run resumes to the same weights, all three losses train, the metrics mean what they say."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from motionscope.engine.tokenizer.checkpoint import CheckpointError, load_checkpoint
from motionscope.engine.tokenizer.data import CropSampler, DataError, find_motion_files, load_clips, split_holdout
from motionscope.engine.tokenizer.losses import reconstruction_loss
from motionscope.engine.tokenizer.metrics import ReconstructionMeter
from motionscope.engine.tokenizer.representation import Normalizer, canonical_features, resample_features
from motionscope.engine.tokenizer.train import TrainSettings, train
from test_tokenizer_support import smooth_clip, write_clips

TINY = dict(preset="tiny", batch=4, crop=24, eval_every=4, ckpt_every=3, lr=3e-3)


@pytest.fixture(scope="module")
def data_dir(tmp_path_factory):
    return write_clips(tmp_path_factory.mktemp("clips"), 10, frames=60)


def _run(data_dir, out, steps, body, stop_after=None, **kw):
    settings = TrainSettings(steps=steps, **{**TINY, **kw})
    return train(
        settings, [str(data_dir)], out, body, device="cpu", progress=False, log=lambda m: None, stop_after=stop_after
    )


def test_short_run_lowers_loss_and_writes_checkpoint(data_dir, tmp_path, default_body):
    result = _run(data_dir, tmp_path / "t.pt", 12, default_body)
    hist = result["history"]
    assert len(hist) == 12 and np.mean(hist[-3:]) < np.mean(hist[:3])
    ckpt = load_checkpoint(tmp_path / "t.pt")
    assert ckpt.id == result["checkpoint_id"] and ckpt.preset == "tiny" and ckpt.fps == 30
    assert ckpt.info["settings"]["steps"] == 12 and len(ckpt.info["history"]) == 12
    assert set(result["eval"]) >= {"local_rot_deg", "global_pos_cm", "vel_cm_s", "codebook_usage", "perplexity"}
    assert (tmp_path / "t.pt.resume.pt").exists()


def test_same_seed_same_weights_and_resume_matches(data_dir, tmp_path, default_body):
    a = _run(data_dir, tmp_path / "a.pt", 6, default_body, seed=3)
    b = _run(data_dir, tmp_path / "b.pt", 6, default_body, seed=3)
    assert a["history"] == b["history"] and a["checkpoint_id"] == b["checkpoint_id"]
    c = _run(data_dir, tmp_path / "c.pt", 6, default_body, seed=4)
    assert c["checkpoint_id"] != a["checkpoint_id"]
    # interrupted after 4 steps (between checkpoints: the state is saved on the way out),
    # then resumed: the same run
    _run(data_dir, tmp_path / "r.pt", 6, default_body, seed=3, stop_after=4)
    assert load_checkpoint(tmp_path / "r.pt").info["step"] == 4
    r = _run(data_dir, tmp_path / "r.pt", 6, default_body, seed=3)
    assert r["history"] == a["history"] and r["checkpoint_id"] == a["checkpoint_id"]
    with pytest.raises(CheckpointError, match="other settings"):
        _run(data_dir, tmp_path / "r.pt", 8, default_body, seed=5)


@pytest.mark.parametrize("loss", ["local", "local+global"])
def test_other_losses_train(data_dir, tmp_path, default_body, loss):
    result = _run(data_dir, tmp_path / f"{loss}.pt", 6, default_body, loss=loss)
    assert np.isfinite(result["history"]).all()
    assert load_checkpoint(tmp_path / f"{loss}.pt").info["settings"]["loss"] == loss


def test_loss_terms_and_gradient(default_body):
    rng = np.random.default_rng(0)
    target = torch.from_numpy(canonical_features(smooth_clip(rng, 20))[0])[None]
    terms = reconstruction_loss(target.clone(), target, default_body, "local+global")
    assert set(terms) == {"global_pos", "local_pos", "local_rot", "root_transl", "loss"}
    assert float(terms["loss"]) < 1e-5
    pred = target.clone()
    pred[..., 72] += 0.1  # 10 cm of root x: the global term sees it, the local positions do not
    pred.requires_grad_(True)
    g = reconstruction_loss(pred, target, default_body, "global")
    loc = reconstruction_loss(pred, target, default_body, "local")
    assert abs(float(g["global_pos"].detach()) - 0.1 / 3) < 1e-4
    assert float(loc["local_pos"].detach()) < 1e-5 and abs(float(loc["root_transl"].detach()) - 0.1 / 3) < 1e-4
    g["loss"].backward()
    assert pred.grad[..., 72].abs().min() > 0
    with pytest.raises(ValueError, match="unknown loss"):
        reconstruction_loss(pred, target, default_body, "mse")


def test_metrics_definitions(default_body):
    rng = np.random.default_rng(1)
    ref = canonical_features(smooth_clip(rng, 30))[0]
    meter = ReconstructionMeter(15360)
    meter.add(ref, ref, 30.0, default_body, ids=np.zeros(30, np.int64))
    res = meter.result()
    assert res["global_pos_cm"] < 1e-4 and res["local_rot_deg"] < 1e-2 and res["vel_cm_s"] < 1e-2
    assert res["codebook_usage"] == 1 / 15360 and res["perplexity"] == pytest.approx(1.0)
    shifted = ref.copy()
    shifted[:, 73] += 0.05  # the whole clip 5 cm higher: global position only
    m2 = ReconstructionMeter(15360)
    m2.add(ref, shifted, 30.0, default_body, ids=np.arange(30) % 5)
    res = m2.result()
    assert res["global_pos_cm"] == pytest.approx(5.0, abs=1e-3)
    assert res["local_pos_cm"] < 1e-3 and res["vel_cm_s"] < 1e-2 and res["global_rot_deg"] < 1e-2
    assert res["perplexity"] == pytest.approx(5.0) and res["codes_used"] == 5
    turned = ref.copy()
    turned[:, 3 * 18 + 1] += np.deg2rad(10)  # left elbow (joint 18) in body_pose: +10 deg about y
    m3 = ReconstructionMeter(15360)
    m3.add(ref, turned, 30.0, default_body)
    res = m3.result()
    # one of 21 local rotations is 10 degrees off (about; axis-angle sums are not exactly additive)
    assert 10 / 21 * 0.8 < res["local_rot_deg"] < 10 / 21 * 1.2
    assert res["global_rot_deg"] > res["local_rot_deg"]  # the elbow's children inherit it


def test_resampling_keeps_time_span_and_rotations():
    rng = np.random.default_rng(2)
    clip = smooth_clip(rng, 121, fps=60.0)
    feats = canonical_features(clip)[0]
    half = resample_features(feats, 60.0, 30.0)
    assert half.shape == (61, 85)
    np.testing.assert_allclose(half, feats[::2], atol=1e-5)


def test_data_errors(tmp_path):
    with pytest.raises(DataError, match="not found"):
        find_motion_files([tmp_path / "missing"])
    (tmp_path / "empty").mkdir()
    with pytest.raises(DataError, match="no motion files"):
        find_motion_files([tmp_path / "empty"])
    folder = write_clips(tmp_path / "short", 3, frames=10)
    clips = load_clips(find_motion_files([folder]), 30.0)
    with pytest.raises(DataError, match="--crop"):
        CropSampler(clips, crop=64, batch=2, seed=0)


def test_data_weights_set_each_folders_share_of_the_batch(tmp_path, default_body):
    big = write_clips(tmp_path / "big", 9, frames=200, seed=1)
    small = write_clips(tmp_path / "small", 1, frames=40, seed=2)
    files = find_motion_files([big, small])
    clips = load_clips(files, 30.0)
    groups = [0 if root == big else 1 for root, _ in files]

    def small_share(sampler):
        picks = [ci for step in range(50) for ci, _ in sampler.picks(step)]
        return np.mean([groups[ci] == 1 for ci in picks])

    by_frames = CropSampler(clips, crop=24, batch=40, seed=0)
    mixed = CropSampler(clips, crop=24, batch=40, seed=0, groups=groups, group_weights=[3, 1])
    assert small_share(by_frames) < 0.03  # 17 of 1601 possible crops
    assert abs(small_share(mixed) - 0.25) < 0.03
    with pytest.raises(ValueError, match="one weight per --data folder"):
        _run(big, tmp_path / "w.pt", 1, default_body, data_weights=(1.0,) * 3)
    with pytest.raises(ValueError, match=">= 0"):
        TrainSettings(preset="tiny", data_weights=(1.0, -1.0))


def test_holdout_is_stable_and_disjoint(tmp_path):
    folder = write_clips(tmp_path / "many", 30, frames=8)
    files = find_motion_files([folder])
    train_files, held = split_holdout(files, 0.2)
    assert held and set(train_files).isdisjoint(held) and len(train_files) + len(held) == 30
    moved = tmp_path / "moved"
    folder.rename(moved)
    train2, held2 = split_holdout(find_motion_files([moved]), 0.2)
    assert [f.name for _, f in held2] == [f.name for _, f in held]


def test_normalizer_round_trip():
    rng = np.random.default_rng(3)
    clips = [canonical_features(smooth_clip(rng, 20))[0] for _ in range(3)]
    norm = Normalizer.fit(clips)
    assert norm.std[66:72].tolist() == [1.0] * 6  # the constant hand-root zeros are left alone
    np.testing.assert_allclose(norm.denormalize(norm.normalize(clips[0])), clips[0], atol=1e-5)
    z = norm.normalize(np.concatenate(clips))
    assert np.abs(z.mean(0)).max() < 1e-3


@pytest.mark.parametrize("root", ["heading", "velocity"])
def test_root_displacements_round_trip(root):
    from motionscope.engine.tokenizer.representation import from_model_space, to_model_space

    rng = np.random.default_rng(4)
    feats = canonical_features(smooth_clip(rng, 40))[0]
    model_space = to_model_space(feats, root)
    assert np.abs(model_space[1:, 72]).max() < np.abs(feats[:, 72]).max()  # displacements are small
    np.testing.assert_allclose(from_model_space(model_space, root), feats, atol=1e-5)
    t = torch.from_numpy(model_space).requires_grad_(True)
    back = from_model_space(t, root)
    np.testing.assert_allclose(back.detach().numpy(), feats, atol=1e-5)
    back[-1, 72].backward()
    assert torch.all(t.grad[1:, 72] != 0)  # the last position depends on every displacement
    assert np.array_equal(to_model_space(feats, "absolute"), feats)


def test_heading_displacements_are_the_same_step_whichever_way_the_person_faces():
    from motionscope.engine.tokenizer.representation import to_model_space

    t = np.arange(60)
    yaw = np.linspace(0, 2 * np.pi, 60)  # turning on the spot while stepping forward
    feats = np.zeros((60, 85), np.float32)
    feats[:, 1] = yaw  # global_orient about +Y
    feats[:, 72] = np.cumsum(0.02 * np.sin(yaw))  # 2 cm a frame along the facing direction
    feats[:, 74] = np.cumsum(0.02 * np.cos(yaw))
    local = to_model_space(feats, "heading")
    world = to_model_space(feats, "velocity")
    np.testing.assert_allclose(local[1:, 72], 0.0, atol=1e-5)  # no sideways step
    np.testing.assert_allclose(local[1:, 74], 0.02, atol=1e-5)  # always 2 cm forward
    assert np.ptp(world[1:, 74]) > 0.03 and t.size == 60  # in world axes the step turns
    with pytest.raises(ValueError, match="root mode"):
        to_model_space(feats, "sideways")


def test_canonical_placement_round_trips(default_body):
    from motionscope.engine.tokenizer.representation import canonicalize, heading_of, place

    rng = np.random.default_rng(6)
    clip = smooth_clip(rng, 30)
    feats = clip.to_smplx85()
    canon, origin, heading = canonicalize(feats)
    assert abs(heading_of(canon[0, 0:3])) < 1e-5 and np.abs(canon[0, [72, 74]]).max() < 1e-6
    np.testing.assert_allclose(place(canon, origin, heading), feats, atol=1e-5)
    # the canonical clip is the same motion turned and moved: joint distances are kept
    from motionscope.engine.motion import Motion

    a = Motion.from_smplx85(feats, 30).compute_joints(default_body)
    b = Motion.from_smplx85(canon, 30).compute_joints(default_body)
    da = np.linalg.norm(a[:, :, None] - a[:, None], axis=-1)
    db = np.linalg.norm(b[:, :, None] - b[:, None], axis=-1)
    assert np.abs(da - db).max() < 1e-4
    assert np.abs(np.diff(a[:, 0, 1]) - np.diff(b[:, 0, 1])).max() < 1e-5  # heights move alike
