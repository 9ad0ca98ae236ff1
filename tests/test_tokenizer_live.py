"""Live decoding: an edit recomputes only the frames it can reach, equals a full decode that
uses the frozen GroupNorm statistics, and stays close to a true full decode."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from motionscope.engine.tokenizer.autoencoder import FSQAE, PRESETS
from motionscope.engine.tokenizer.blocks import SequenceGroupNorm
from motionscope.engine.tokenizer.checkpoint import TokenizerCheckpoint
from motionscope.engine.tokenizer.codec import MotionTokenizer, TokenSequence
from motionscope.engine.tokenizer.live import LiveDecoder
from motionscope.engine.tokenizer.representation import Normalizer


def _tokenizer(root: str) -> MotionTokenizer:
    torch.manual_seed(0)
    model = FSQAE(PRESETS["tiny"]).eval()
    ckpt = TokenizerCheckpoint(model, Normalizer.identity(), 30.0, "tiny", "test", root=root)
    return MotionTokenizer(ckpt)


@pytest.fixture()
def tokenizer():
    return _tokenizer(root="absolute")


def _tokens(n, seed=0):
    ids = np.random.default_rng(seed).integers(0, 15360, n)
    return TokenSequence(ids, 30.0, "test", (8, 8, 8, 6, 5), np.zeros(3, np.float32))


def test_edit_is_exact_for_frozen_statistics_and_local(tokenizer):
    tokens = _tokens(200)
    live = LiveDecoder(tokenizer, tokens)
    before = live.features.copy()
    np.testing.assert_allclose(before, tokenizer.decode_features(tokens.ids), atol=1e-5)
    stats = [tuple(s) for s in live.stats]
    new = np.array([5, 15000, 77])
    feats, (lo, hi) = live.edit(100, new)
    r = tokenizer.model.decoder_receptive_radius
    assert (lo, hi) == (100 - r, 103 + r) and live.stale
    assert np.array_equal(feats[:lo], before[:lo]) and np.array_equal(feats[hi:], before[hi:])
    # reference: the whole edited sequence decoded with the *old* statistics
    ids = tokens.ids.copy()
    ids[100:103] = new
    norms = [m for m in tokenizer.model.decoder.modules() if isinstance(m, SequenceGroupNorm)]
    for n, s in zip(norms, stats, strict=False):
        n.frozen = s
    with torch.no_grad():
        ref = tokenizer.model.decode_ids(torch.as_tensor(ids)[None])[0].numpy()
    for n in norms:
        n.frozen = None
    np.testing.assert_allclose(feats, ref, atol=1e-5)
    assert np.abs(feats[lo:hi] - before[lo:hi]).max() > 1e-3  # the edit did change them
    # against a true full decode the only difference is the statistics' drift: small
    true_full = tokenizer.decode_features(ids)
    assert live.deviation()["max_feature"] == pytest.approx(np.abs(true_full - feats).max())
    assert live.deviation()["max_feature"] < 0.1 * np.abs(true_full - before).max()
    live.refresh()
    assert not live.stale and live.deviation()["max_feature"] < 1e-5


def test_edits_at_the_ends_and_wide_edits(tokenizer):
    tokens = _tokens(80, seed=1)
    live = LiveDecoder(tokenizer, tokens, full_fraction=0.5)
    feats, (lo, hi) = live.edit(0, [1, 2])
    assert lo == 0 and hi == 2 + tokenizer.model.decoder_receptive_radius
    feats, (lo, hi) = live.edit(79, [3])
    assert hi == 80
    feats, window = live.edit(10, np.arange(50))
    assert window == (0, 80) and not live.stale  # wide edit: full decode
    assert live.motion().num_frames == 80
    with pytest.raises(ValueError, match="outside"):
        live.edit(79, [1, 2])
    with pytest.raises(ValueError, match=r"\[0, 15360\)"):
        live.edit(5, [15360])


@pytest.mark.parametrize("root", ["rot6d", "velocity", "heading"])
def test_root_displacement_edit_moves_later_frames_rigidly(root):
    """Later frames keep their pose; the summed root displacements (and, with ``heading``,
    the summed heading changes) move them as one rigid body on the ground plane (with
    ``rot6d`` the displacements are turned by each frame's own decoded heading, which an edit
    elsewhere does not change)."""
    from motionscope.engine.tokenizer.representation import heading_of

    tok = _tokenizer(root)
    tokens = _tokens(120, seed=2)
    live = LiveDecoder(tok, tokens)
    before = live.features.copy()
    _, (lo, hi) = live.edit(50, [123, 456])
    after = live.features
    assert np.array_equal(after[:lo], before[:lo])
    np.testing.assert_allclose(after[hi:, 3:72], before[hi:, 3:72], atol=1e-6)  # pose unchanged
    turn = np.array([heading_of(a) - heading_of(b) for a, b in zip(after[hi:, :3], before[hi:, :3], strict=False)])
    turn = np.angle(np.exp(1j * turn))
    np.testing.assert_allclose(turn, turn[0], atol=1e-4)  # one yaw for all later frames
    if root != "heading":  # the orientation is not summed: an edit turns nothing after it
        assert abs(turn[0]) < 1e-6
    c, s_ = np.cos(turn[0]), np.sin(turn[0])
    rel_b = before[hi:, [72, 74]] - before[hi, [72, 74]]
    rel_a = after[hi:, [72, 74]] - after[hi, [72, 74]]
    turned = np.stack([c * rel_b[:, 0] + s_ * rel_b[:, 1], -s_ * rel_b[:, 0] + c * rel_b[:, 1]], axis=1)
    np.testing.assert_allclose(rel_a, turned, atol=1e-4)
    np.testing.assert_allclose(after[hi:, 73], before[hi:, 73], atol=1e-6)  # height unchanged
    ids = tokens.ids.copy()
    ids[50:52] = [123, 456]
    dev = live.deviation()
    assert (
        dev["max_feature"] < 0.1 * np.abs(tok.decode_model_features(ids) - tok.decode_model_features(tokens.ids)).max()
    )
    # with random weights the statistics' drift, summed over the frames after the edit,
    # moves the root by more: that is why the viewer refreshes when an edit is released
    assert dev["max_root_m"] >= dev["max_feature"]
    live.refresh()
    assert live.deviation()["max_root_m"] < 1e-5


@pytest.mark.parametrize("root", ["rot6d", "velocity", "heading", "absolute"])
def test_edited_features_are_the_model_space_inverse_of_the_decoded_ones(root):
    """An edit turns only its own frames' displacements back into world axes: the result is
    still exactly ``from_model_space`` of the decoded model-space features, also after the
    features were put back from outside (the scrubber's undo)."""
    from motionscope.engine.tokenizer.representation import from_model_space

    live = LiveDecoder(_tokenizer(root), _tokens(150, seed=3))
    saved = live.snapshot()
    live.edit(40, [7, 8, 9])
    np.testing.assert_allclose(live.features, from_model_space(live.model_features, root), atol=1e-5)
    live.restore(saved)  # undo, as TokenSession does
    live.edit(100, [11])
    np.testing.assert_allclose(live.features, from_model_space(live.model_features, root), atol=1e-5)
    assert np.array_equal(live.features[:40], saved.features[:40])  # the undone edit left no trace before it
