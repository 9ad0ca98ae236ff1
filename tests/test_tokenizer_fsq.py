"""FSQ: every id round-trips, rounding passes gradients, ids never leave the codebook,
the even-level offset is centred, quantisation stays float32 under reduced precision."""

import math

import pytest
import torch

from motionscope.engine.tokenizer.fsq import FSQ, PAPER_LEVELS, round_ste


def test_codebook_size_is_15360():
    assert FSQ(PAPER_LEVELS).codebook_size == 8 * 8 * 8 * 6 * 5 == 15360


def test_every_id_round_trips():
    fsq = FSQ()
    ids = torch.arange(fsq.codebook_size)
    codes = fsq.indices_to_codes(ids)
    assert codes.shape == (15360, 5) and codes.dtype == torch.float32
    assert torch.equal(fsq.codes_to_indices(codes), ids)
    # the codes are distinct grid points, each a fixed point of quantisation
    assert torch.unique(codes, dim=0).shape[0] == 15360
    z = torch.atanh(
        (
            (codes * fsq.half_width + torch.where(fsq.levels % 2 == 0, 0.5, 0.0))
            / ((fsq.levels - 1) * (1 + fsq.eps) / 2)
        ).clamp(-0.999999, 0.999999)
    )
    z = z - torch.atanh(torch.where(fsq.levels % 2 == 0, 0.5, 0.0) / ((fsq.levels - 1) * (1 + fsq.eps) / 2))
    out_codes, out_ids = fsq(z)
    assert torch.equal(out_ids, ids)


def test_first_dimension_is_least_significant():
    fsq = FSQ()
    codes = fsq.indices_to_codes(torch.tensor([0, 1, 8, 64, 512, 3072]))
    digits = (codes * fsq.half_width + fsq.half_width).round().long()
    assert digits.tolist() == [
        [0, 0, 0, 0, 0],
        [1, 0, 0, 0, 0],
        [0, 1, 0, 0, 0],
        [0, 0, 1, 0, 0],
        [0, 0, 0, 1, 0],
        [0, 0, 0, 0, 1],
    ]


def test_levels_reachable_and_centred():
    fsq = FSQ()
    z = torch.linspace(-20, 20, 20001)[:, None].expand(-1, 5)
    digits = (fsq.quantize(z) * fsq.half_width).round().long()
    for d, level in enumerate(PAPER_LEVELS):
        values = sorted(set(digits[:, d].tolist()))
        assert values == list(range(-(level // 2), -(level // 2) + level)), (level, values)
    # z = 0 maps exactly to 0 in every channel: the atanh shift undoes the even-level
    # offset (tan in its place leaves the L = 8 centre 1.4e-5 off, which this catches)
    assert torch.equal(fsq.bound(torch.zeros(1, 5)), torch.zeros(1, 5))
    half_l = 7 * (1 + fsq.eps) / 2
    assert abs(math.tanh(math.tan(0.5 / half_l)) * half_l - 0.5) > 1e-6


def test_ids_never_out_of_range():
    fsq = FSQ()
    gen = torch.Generator().manual_seed(0)
    z = torch.cat(
        [torch.randn(5000, 5, generator=gen) * s for s in (0.1, 1, 10, 1e4)]
        + [torch.full((1, 5), float("inf")), torch.full((1, 5), -float("inf"))]
    )
    _, ids = fsq(z)
    assert ids.min() >= 0 and ids.max() < fsq.codebook_size
    with pytest.raises(ValueError, match=r"\[0, 15360\)"):
        fsq.indices_to_codes(torch.tensor([15360]))
    with pytest.raises(ValueError):
        fsq.indices_to_codes(torch.tensor([-1]))


def test_gradient_flows_through_rounding():
    x = torch.tensor([0.2, 1.7, -2.4], requires_grad=True)
    round_ste(x).sum().backward()
    assert torch.equal(x.grad, torch.ones(3))
    fsq = FSQ()
    z = torch.randn(16, 5, requires_grad=True)
    codes, _ = fsq(z)
    (codes * torch.arange(1.0, 6.0)).sum().backward()
    assert z.grad is not None and torch.all(z.grad.abs() > 0)  # tanh' > 0 everywhere finite


def test_quantisation_is_float32_under_bfloat16():
    fsq = FSQ()
    z = torch.randn(64, 5).to(torch.bfloat16)
    with torch.autocast("cpu", dtype=torch.bfloat16):
        codes, ids = fsq(z)
    assert codes.dtype == torch.float32
    ref_codes, ref_ids = fsq(z.float())
    assert torch.equal(ids, ref_ids) and torch.equal(codes, ref_codes)
