"""What the network sees: every root representation round-trips exactly (numpy and torch, at
every heading, near pi too), random-heading crops are the same motion turned, the sampler is a
function of its seed, the rotation std floor, the extra loss terms, both evaluation protocols,
and checkpoints that say which representation they use (old ones still load)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from torch import nn

from motionscope.engine.rotations import axis_angle_to_matrix
from motionscope.engine.tokenizer.autoencoder import FSQAE, PRESETS
from motionscope.engine.tokenizer.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from motionscope.engine.tokenizer.data import Clip, CropSampler
from motionscope.engine.tokenizer.evaluation import evaluate, window_starts
from motionscope.engine.tokenizer.losses import latent_range_penalty, reconstruction_loss
from motionscope.engine.tokenizer.representation import (
    ROOT_MODES,
    Normalizer,
    canonical_features,
    canonicalize,
    from_model_space,
    heading_of,
    rotation_channels,
    to_model_space,
    turn_features,
)
from test_tokenizer_support import smooth_clip

HEADINGS = (0.0, 0.7, math.pi / 2, -2.0, math.pi - 1e-4, -(math.pi - 1e-4), math.pi)


def _walk(frames: int = 50, seed: int = 0) -> np.ndarray:
    """Canonical (T, 85) features of a turning, travelling clip."""
    return canonical_features(smooth_clip(np.random.default_rng(seed), frames))[0]


def _same_features(a: np.ndarray, b: np.ndarray, atol: float = 2e-5) -> None:
    """Equal as motions: root and body rotations as matrices (axis-angle has two names for a
    half turn), every other channel as numbers."""
    ra = axis_angle_to_matrix(torch.from_numpy(np.asarray(a[:, :66], np.float64)).reshape(-1, 22, 3))
    rb = axis_angle_to_matrix(torch.from_numpy(np.asarray(b[:, :66], np.float64)).reshape(-1, 22, 3))
    np.testing.assert_allclose(ra.numpy(), rb.numpy(), atol=atol)
    np.testing.assert_allclose(a[:, 66:], b[:, 66:], atol=atol)


@pytest.mark.parametrize("root", ROOT_MODES)
@pytest.mark.parametrize("heading", HEADINGS)
def test_model_space_round_trip_is_exact_at_every_heading(root, heading):
    feats = turn_features(torch.from_numpy(_walk()), torch.tensor(heading)).numpy()
    assert abs(np.angle(np.exp(1j * (heading_of(feats[0, :3]) - heading)))) < 1e-4  # turned as asked
    model = to_model_space(feats, root)
    assert isinstance(model, np.ndarray) and model.shape == feats.shape
    _same_features(from_model_space(model, root), feats)
    t = torch.from_numpy(feats)[None].repeat(2, 1, 1)  # batched tensors too
    back = from_model_space(to_model_space(t, root), root)
    assert isinstance(back, torch.Tensor) and back.shape == t.shape
    _same_features(back[1].numpy(), feats)


def test_rot6d_root_is_continuous_through_a_half_turn_and_steps_are_heading_free():
    """Turning on the spot through pi: the 6D channels move smoothly (axis-angle jumps), and a
    step forward is the same numbers at every heading."""
    frames = 90
    yaw = np.linspace(0, 2 * np.pi, frames)
    feats = np.zeros((frames, 85), np.float32)
    feats[:, 1] = np.angle(np.exp(1j * yaw))  # wrapped to (-pi, pi]: the axis-angle jumps at pi
    feats[:, 72] = np.cumsum(0.02 * np.sin(yaw))
    feats[:, 74] = np.cumsum(0.02 * np.cos(yaw))
    six = to_model_space(feats, "rot6d")
    assert np.abs(np.diff(feats[:, 1])).max() > 6  # the raw root jumps by 2 pi
    channels = [0, 1, 2, 66, 67, 68]
    assert np.abs(np.diff(six[:, channels], axis=0)).max() < 0.1  # rot6d does not
    np.testing.assert_allclose(six[1:, 72], 0.0, atol=1e-5)  # no sideways step
    np.testing.assert_allclose(six[1:, 74], 0.02, atol=1e-5)  # always 2 cm forward
    assert rotation_channels("rot6d")[-3:] == [66, 67, 68] and 66 not in rotation_channels("velocity")


def _joints(features: np.ndarray, body) -> np.ndarray:
    from motionscope.engine.motion import Motion

    return Motion.from_smplx85(features, 30).compute_joints(body)[:, :22]


def test_random_heading_crops_are_the_same_motion_turned(default_body):
    clips = [Clip(_walk(80, seed), np.zeros(3, np.float32), 30.0, f"c{seed}") for seed in range(3)]
    fixed = CropSampler(clips, crop=32, batch=6, seed=1)
    turned = CropSampler(clips, crop=32, batch=6, seed=1, random_heading=True)
    assert fixed.picks(5) == turned.picks(5)  # the turn does not change which crops
    _, _, turns = turned.draw(5)
    assert np.all(np.abs(turns) <= np.pi) and np.ptp(turns) > 0.5
    a, b = fixed.batch_at(5).numpy(), turned.batch_at(5).numpy()
    for k, (ci, start) in enumerate(fixed.picks(5)):
        np.testing.assert_allclose(a[k], canonicalize(clips[ci].features[start : start + 32])[0], atol=1e-5)
        assert abs(np.angle(np.exp(1j * (heading_of(b[k, 0, :3]) - turns[k])))) < 1e-4
        np.testing.assert_allclose(b[k, 0, [72, 74]], 0.0, atol=1e-6)  # still placed at the origin
        # joints: the un-turned crop's, rotated about the vertical axis (plus one constant
        # offset: the body turns about the model origin, not the pelvis)
        ja, jb = _joints(a[k], default_body), _joints(b[k], default_body)
        c, s = np.cos(turns[k]), np.sin(turns[k])
        q = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
        rotated = ja @ q.T
        offset = (jb - rotated).reshape(-1, 3).mean(0)
        assert np.abs(jb - rotated - offset).max() < 1e-4 and abs(offset[1]) < 1e-5


def test_sampler_is_a_function_of_seed_and_step_and_splits_over_ranks():
    clips = [Clip(_walk(70, seed), np.zeros(3, np.float32), 30.0, f"c{seed}") for seed in range(4)]
    one = CropSampler(clips, crop=24, batch=8, seed=3, random_heading=True)
    again = CropSampler(clips, crop=24, batch=8, seed=3, random_heading=True)
    other = CropSampler(clips, crop=24, batch=8, seed=4, random_heading=True)
    assert torch.equal(one.batch_at(7), again.batch_at(7))
    assert not torch.equal(one.batch_at(7), other.batch_at(7)) and not torch.equal(one.batch_at(7), one.batch_at(8))
    whole = one.batch_at(7)
    assert torch.equal(one.batch_at(7, rank=1, world=2), whole[1::2])
    for ci, start in one.picks(7):
        assert 0 <= start <= clips[ci].num_frames - 24


def test_rotation_std_floor_keeps_rare_rotations_in_range():
    rng = np.random.default_rng(0)
    clips = [to_model_space(_walk(40, s), "rot6d") for s in range(3)]
    for c in clips:
        c[:, 3 + 3 * 4] = rng.normal(0, 0.003, len(c))  # a knee that barely rotates off its axis
    plain = Normalizer.fit(clips)
    floored = Normalizer.fit(clips, rotation_channels("rot6d"), 0.1)
    knee = 3 + 3 * 4
    assert plain.std[knee] < 0.01 and floored.std[knee] == pytest.approx(0.1)
    real = np.zeros((1, 85), np.float32)
    real[0, knee] = 0.3  # a real take's 0.3 rad lands at 3 sigma, not 100
    assert abs(floored.normalize(real)[0, knee]) < 4 < 50 < abs(plain.normalize(real)[0, knee])
    assert floored.std[69:72].tolist() == [1.0] * 3  # the constant slots are still left alone
    assert floored.std[72] == plain.std[72]  # the floor is for rotations only


def test_latent_range_penalty_and_its_gradient():
    z = torch.tensor([[0.5, -1.9, 2.5, -3.0, 2.0]], requires_grad=True)
    p = latent_range_penalty(z, bound=2.0)
    assert float(p.detach()) == pytest.approx((0.5**2 + 1.0**2) / 5)
    p.backward()
    np.testing.assert_allclose(z.grad.numpy(), [[0, 0, 2 * 0.5 / 5, -2 * 1.0 / 5, 0]], atol=1e-7)


def test_root_velocity_term_sees_a_per_frame_bias(default_body):
    target = torch.from_numpy(_walk(30))[None]
    pred = target.clone()
    pred[0, :, 72] += 0.005 * torch.arange(30)  # 5 mm a frame of drift along x
    terms = reconstruction_loss(pred, target, default_body, "global", root_vel_weight=2.0, fps=30.0)
    assert float(terms["root_vel"]) == pytest.approx(2.0 * 30 * 0.005 / 3, rel=1e-3)  # m/s, x of x/y/z
    assert float(terms["loss"]) == pytest.approx(float(terms["global_pos"] + terms["root_vel"]))
    assert "root_vel" not in reconstruction_loss(pred, target, default_body, "global")


class _Perfect(nn.Module):
    """A decoder that returns its input: a perfect reconstruction in model space."""

    codebook_size = 15360

    def __init__(self) -> None:
        super().__init__()
        self.unused = nn.Parameter(torch.zeros(1))

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return x, torch.zeros(x.shape[:2], dtype=torch.int64)


class _NoRootMotion(_Perfect):
    """Perfect, except that the root never moves on the ground (model-space x/z displacements 0)."""

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        out = x.clone()
        out[..., [72, 74]] = 0.0
        return out, torch.zeros(x.shape[:2], dtype=torch.int64)


def test_window_starts_cover_every_frame_once():
    assert window_starts(40, 64) == [(0, 0)]
    assert window_starts(128, 64) == [(0, 0), (64, 64)]
    assert window_starts(150, 64) == [(0, 0), (64, 64), (86, 128)]
    for frames in (1, 63, 64, 65, 200, 257):
        scored = [f for s, first in window_starts(frames, 64) for f in range(first, min(s + 64, frames))]
        assert scored == list(range(frames))


@pytest.mark.parametrize("root", ["rot6d", "velocity"])
def test_both_protocols_score_a_perfect_decoder_zero(default_body, root):
    """Every window is decoded in its own canonical frame: a perfect decoder scores 0 only if
    each is put back at its true start position and heading (the clips turn and travel)."""
    clips = [Clip(_walk(frames, seed), np.zeros(3, np.float32), 30.0, "c") for frames, seed in ((150, 1), (40, 2))]
    res = evaluate(_Perfect(), Normalizer.identity(), clips, default_body, root, window=64)
    for key in ("global_pos_cm", "local_pos_cm", "global_rot_deg", "local_rot_deg", "vel_cm_s"):
        assert res[key] < 0.01 and res["windowed"][key] < 0.01, key
    assert res["windowed"]["window"] == 64 and res["windowed"]["windows"] == 3 + 1 and res["frames"] == 190
    # a decoder that loses the root's ground motion: the whole clip drifts by all of it, a
    # window by at most 64 frames of it
    lost = evaluate(_NoRootMotion(), Normalizer.identity(), clips, default_body, root, window=64)
    assert lost["windowed"]["global_pos_cm"] < 0.8 * lost["global_pos_cm"]
    assert lost["windowed"]["local_pos_cm"] < 0.01  # poses are perfect
    assert "windowed" not in evaluate(_Perfect(), Normalizer.identity(), clips, default_body, root, window=None)


def test_checkpoint_stores_its_representation_and_old_files_load(tmp_path):
    torch.manual_seed(0)
    model = FSQAE(PRESETS["tiny"])
    save_checkpoint(tmp_path / "new.pt", model, Normalizer.identity(), 30.0, "tiny", {}, "rot6d")
    assert load_checkpoint(tmp_path / "new.pt").root == "rot6d"
    raw = torch.load(tmp_path / "new.pt", weights_only=True)
    assert raw["version"] == 2
    old = {k: v for k, v in raw.items() if k != "root"} | {"version": 1}
    torch.save(old | {"root_velocity": True}, tmp_path / "v1_velocity.pt")
    torch.save(old, tmp_path / "v1_absolute.pt")
    assert load_checkpoint(tmp_path / "v1_velocity.pt").root == "velocity"
    assert load_checkpoint(tmp_path / "v1_absolute.pt").root == "absolute"
    torch.save(raw | {"root": "sideways"}, tmp_path / "bad.pt")
    with pytest.raises(CheckpointError, match="bad.pt: unknown root representation 'sideways'"):
        load_checkpoint(tmp_path / "bad.pt")


def test_normalisation_statistics_are_those_of_the_random_heading_crops():
    """With random headings the 6D root's x / z components spread over the whole circle; the
    statistics must say so (clips that all face +Z at frame 0 would not)."""
    from motionscope.engine.tokenizer.train import training_moments

    clips = [Clip(_walk(200, seed), np.zeros(3, np.float32), 30.0, f"c{seed}") for seed in range(6)]
    norm = Normalizer.from_moments(training_moments(clips, "rot6d", random_heading=True))
    sampler = CropSampler(clips, crop=200, batch=64, seed=0, random_heading=True)
    seen = torch.cat([to_model_space(sampler.batch_at(k), "rot6d") for k in range(40)]).reshape(-1, 85).numpy()
    channels = [0, 1, 2, 66, 67, 68, 72, 73, 74]
    np.testing.assert_allclose(norm.mean[channels], seen.mean(0)[channels], atol=0.03)
    varying = [c for c in channels if seen[:, c].std() > 1e-3]
    assert 0 in varying and 67 in varying  # c0x and c0z: the turned ones
    np.testing.assert_allclose(norm.std[varying], seen.std(0)[varying], rtol=0.05)
    facing = Normalizer.from_moments(training_moments(clips, "rot6d", random_heading=False))
    assert facing.std[67] < 0.5 * norm.std[67]  # unturned clips barely vary there
