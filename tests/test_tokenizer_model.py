"""FSQAE architecture: the exact layer shapes and parameter count of the paper preset,
per-frame tokens for any T >= 1, and the decoder's receptive field."""

import pytest
import torch
from torch import nn

from motionscope.engine.tokenizer.autoencoder import FSQAE, PRESETS
from motionscope.engine.tokenizer.blocks import ResidualBlock, num_groups


def _shapes(module):
    return [(name, tuple(p.shape)) for name, p in module.named_parameters()]


def test_paper_preset_parameter_count():
    model = FSQAE(PRESETS["paper"])
    # 21,616,730 = encoder 9,909,765 + decoder 11,706,965 ("about 21.6 M" in the paper)
    assert sum(p.numel() for p in model.encoder.parameters()) == 9_909_765
    assert sum(p.numel() for p in model.decoder.parameters()) == 11_706_965
    assert sum(p.numel() for p in model.parameters()) == 21_616_730


def test_paper_preset_layer_shapes():
    model = FSQAE()  # the paper preset is the default
    enc = [(type(m).__name__, tuple(m.weight.shape)) for m in model.encoder if isinstance(m, nn.Conv1d)]
    assert enc == [
        ("Conv1d", (256, 85, 3)),
        ("Conv1d", (512, 256, 7)),
        ("Conv1d", (1024, 512, 7)),
        ("Conv1d", (5, 1024, 1)),
    ]
    dec = [
        (type(m).__name__, tuple(m.weight.shape))
        for m in model.decoder
        if isinstance(m, (nn.Conv1d, nn.ConvTranspose1d))
    ]
    # ConvTranspose1d weights are (in, out, k)
    assert dec == [
        ("Conv1d", (1024, 5, 1)),
        ("ConvTranspose1d", (1024, 512, 7)),
        ("ConvTranspose1d", (512, 256, 7)),
        ("Conv1d", (256, 256, 3)),
        ("Conv1d", (85, 256, 1)),
    ]
    for m in model.decoder:
        if isinstance(m, (nn.Conv1d, nn.ConvTranspose1d)):
            assert m.stride == (1,) and m.padding == ((m.kernel_size[0] - 1) // 2,)
    blocks = [m for m in model.modules() if isinstance(m, ResidualBlock)]
    assert [b.conv.in_channels for b in blocks] == [1024, 1024, 512, 256]
    b = blocks[0]
    assert _shapes(b) == [
        ("conv.weight", (1024, 1024, 3)),
        ("conv.bias", (1024,)),
        ("norm.weight", (1024,)),
        ("norm.bias", (1024,)),
        ("mlp.0.weight", (1024,)),
        ("mlp.0.bias", (1024,)),
        ("mlp.1.weight", (1024, 1024)),
        ("mlp.1.bias", (1024,)),
        ("mlp.3.weight", (1024, 1024)),
        ("mlp.3.bias", (1024,)),
    ]
    assert b.norm.num_groups == 8 and isinstance(b.mlp[0], nn.LayerNorm)
    assert model.fsq.levels_tuple == (8, 8, 8, 6, 5)


def test_group_count_rule():
    assert num_groups(1024) == 8 and num_groups(85) == 5 and num_groups(12) == 6 and num_groups(7) == 7
    assert num_groups(11) == 1


@pytest.mark.parametrize("frames", [1, 2, 3, 17, 64])
def test_any_length_in_same_length_out(frames):
    model = FSQAE(PRESETS["tiny"]).eval()
    x = torch.randn(2, frames, 85)
    with torch.no_grad():
        y, ids = model(x)
    assert y.shape == (2, frames, 85) and ids.shape == (2, frames)
    assert ids.dtype == torch.int64 and ids.min() >= 0 and ids.max() < 15360


def test_bad_input_shape_is_refused():
    model = FSQAE(PRESETS["tiny"])
    with pytest.raises(ValueError, match=r"\(B, T>=1, 85\)"):
        model.encode(torch.randn(2, 10, 84))
    with pytest.raises(ValueError):
        model.encode(torch.randn(2, 0, 85))


def test_decoder_receptive_field_is_ten_frames():
    """Perturbing the codes of one frame changes only decoded frames within the radius
    (GroupNorm disabled by putting the model's norms in frozen mode with fixed stats)."""
    torch.manual_seed(0)
    model = FSQAE(PRESETS["tiny"]).eval()
    assert model.decoder_receptive_radius == 10
    codes = model.fsq.indices_to_codes(torch.randint(0, 15360, (1, 60)))
    from motionscope.engine.tokenizer.blocks import SequenceGroupNorm

    norms = [m for m in model.decoder.modules() if isinstance(m, SequenceGroupNorm)]
    for n in norms:
        n.frozen = (torch.zeros(1, n.num_groups), torch.ones(1, n.num_groups))
    with torch.no_grad():
        a = model.decode_codes(codes)
        codes2 = codes.clone()
        codes2[0, 30] = -codes2[0, 30] + 0.25
        b = model.decode_codes(codes2)
    changed = torch.nonzero((a - b).abs().amax(dim=-1)[0] > 0).flatten()
    assert changed.min() >= 20 and changed.max() <= 40
    assert changed.min() <= 22 and changed.max() >= 38  # the radius is used, not smaller
