"""FSQAE: the per-frame convolutional FSQ autoencoder of the paper's appendix A.2.

Sequences enter and leave as (B, T, 85) (the paper's (B, N, D_in)); inside, tensors are
channels-first (B, C, T). Every layer keeps T (stride 1, "same" padding), so any T >= 1 in
gives the same T out and one token per frame. With widths (w0, w1, w2) = (256, 512, 1024):

    encoder  85 -conv k3 p1-> w0 -conv k7 p3-> w1 -conv k7 p3-> w2 -> ResidualBlock(w2)
             -conv 1x1-> 5 latents -> FSQ [8, 8, 8, 6, 5]
    decoder  5 -conv 1x1-> w2 -> ResidualBlock(w2) -convT k7 p3-> w1 -> ResidualBlock(w1)
             -convT k7 p3-> w0 -> ResidualBlock(w0) -conv k3 p1-> w0 -> GELU -conv 1x1-> 85

The appendix does not name activations between the widening/narrowing convolutions; a
stack of bare convolutions would collapse into one linear map, so each of those stages is
followed by a GELU (no parameters, so the parameter count is unaffected). The last "conv +
GELU at 256" uses kernel 3: with it the paper preset has 21,616,730 parameters, the
"about 21.6 M" the paper states (kernel 7 there would give 21.88 M). ``tests/test_tokenizer_model.py``
pins the count and every layer shape.

Presets (``PRESETS``): ``paper`` (the default architecture), ``demo`` (narrow widths for the
shipped CPU-trained checkpoint), ``tiny`` (for tests).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import torch
from torch import Tensor, nn

from motionscope.engine.tokenizer.blocks import ResidualBlock
from motionscope.engine.tokenizer.fsq import FSQ, PAPER_LEVELS


@dataclass(frozen=True)
class FSQAEConfig:
    """Architecture hyper-parameters (stored in every checkpoint)."""

    in_dim: int = 85
    widths: tuple[int, int, int] = (256, 512, 1024)
    levels: tuple[int, ...] = PAPER_LEVELS
    expansion: int = 1

    def to_dict(self) -> dict:
        d = asdict(self)
        d["widths"] = list(self.widths)
        d["levels"] = list(self.levels)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "FSQAEConfig":
        w0, w1, w2 = (int(w) for w in d["widths"])
        return cls(
            in_dim=int(d["in_dim"]),
            widths=(w0, w1, w2),
            levels=tuple(int(l) for l in d["levels"]),
            expansion=int(d.get("expansion", 1)),
        )


PRESETS: dict[str, FSQAEConfig] = {
    "paper": FSQAEConfig(widths=(256, 512, 1024)),
    "demo": FSQAEConfig(widths=(64, 128, 256)),
    "tiny": FSQAEConfig(widths=(16, 32, 64)),
}


def conv_receptive_radius(module: nn.Module) -> int:
    """Frames of context on each side that one output frame of ``module`` depends on
    (stride-1 convolutions and residual blocks only)."""
    if isinstance(module, (nn.Conv1d, nn.ConvTranspose1d)):
        return (module.kernel_size[0] - 1) // 2 * module.dilation[0]
    if isinstance(module, ResidualBlock):
        return module.receptive_radius
    if isinstance(module, nn.Sequential):
        return sum(conv_receptive_radius(m) for m in module)
    return 0


class FSQAE(nn.Module):
    """Encoder, FSQ and decoder.

    Args:
        config: an ``FSQAEConfig`` (see ``PRESETS``).
    """

    def __init__(self, config: FSQAEConfig = PRESETS["paper"]):
        super().__init__()
        self.config = config
        w0, w1, w2 = config.widths
        self.fsq = FSQ(config.levels)
        d = self.fsq.dim
        self.encoder = nn.Sequential(
            nn.Conv1d(config.in_dim, w0, kernel_size=3, padding=1),
            nn.GELU(),
            nn.Conv1d(w0, w1, kernel_size=7, padding=3),
            nn.GELU(),
            nn.Conv1d(w1, w2, kernel_size=7, padding=3),
            nn.GELU(),
            ResidualBlock(w2, config.expansion),
            nn.Conv1d(w2, d, kernel_size=1),
        )
        self.decoder = nn.Sequential(
            nn.Conv1d(d, w2, kernel_size=1),
            ResidualBlock(w2, config.expansion),
            nn.ConvTranspose1d(w2, w1, kernel_size=7, stride=1, padding=3),
            nn.GELU(),
            ResidualBlock(w1, config.expansion),
            nn.ConvTranspose1d(w1, w0, kernel_size=7, stride=1, padding=3),
            nn.GELU(),
            ResidualBlock(w0, config.expansion),
            nn.Conv1d(w0, w0, kernel_size=3, padding=1),
            nn.GELU(),
            nn.Conv1d(w0, config.in_dim, kernel_size=1),
        )

    @property
    def codebook_size(self) -> int:
        return self.fsq.codebook_size

    @property
    def decoder_dtype(self) -> torch.dtype:
        """The decoder's weights' dtype (codes are cast to it)."""
        return next(self.decoder.parameters()).dtype

    @property
    def decoder_receptive_radius(self) -> int:
        """An edit of frame t's token changes decoded frames [t - r, t + r] (GroupNorm aside)."""
        return conv_receptive_radius(self.decoder)

    def _check(self, x: Tensor, channels: int, what: str) -> None:
        if x.ndim != 3 or x.shape[-1] != channels or x.shape[1] < 1:
            raise ValueError(f"{what} must have shape (B, T>=1, {channels}), got {tuple(x.shape)}")

    def encode(self, x: Tensor) -> Tensor:
        """(B, T, in_dim) normalised features -> (B, T, D) continuous latents (before FSQ)."""
        self._check(x, self.config.in_dim, "encoder input")
        return self.encoder(x.transpose(1, 2)).transpose(1, 2)

    def quantize(self, z: Tensor) -> tuple[Tensor, Tensor]:
        """(B, T, D) latents -> (codes (B, T, D) in [-1, 1], ids (B, T) int64)."""
        return self.fsq(z)

    def decode_codes(self, codes: Tensor) -> Tensor:
        """(B, T, D) FSQ codes -> (B, T, in_dim) normalised features."""
        self._check(codes, self.fsq.dim, "decoder input")
        return self.decoder(codes.transpose(1, 2).to(self.decoder_dtype)).transpose(1, 2)

    def decode_ids(self, ids: Tensor) -> Tensor:
        """(B, T) token ids -> (B, T, in_dim) normalised features."""
        return self.decode_codes(self.fsq.indices_to_codes(ids).to(next(self.decoder.parameters()).device))

    def tokenize(self, x: Tensor) -> Tensor:
        """(B, T, in_dim) -> (B, T) int64 token ids."""
        return self.quantize(self.encode(x))[1]

    def forward(self, x: Tensor, with_latents: bool = False) -> tuple[Tensor, ...]:
        """(B, T, in_dim) -> (reconstruction (B, T, in_dim), ids (B, T)), and with
        ``with_latents`` the (B, T, D) latents before FSQ (for ``losses.latent_range_penalty``)."""
        z = self.encode(x)
        codes, ids = self.quantize(z)
        return (self.decode_codes(codes), ids, z) if with_latents else (self.decode_codes(codes), ids)
