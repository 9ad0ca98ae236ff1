"""Finite scalar quantisation (Mentzer et al. 2023), the tokenizer's codebook.

Each of the D latent channels is squashed into a bounded interval and rounded to one of
``levels[d]`` integers; a frame's token id is the mixed-radix number formed by its D
per-channel codes, **first channel least significant**:

    id = c_0 + L_0 * (c_1 + L_1 * (c_2 + ...)),   c_d in [0, L_d)

With the paper's levels ``[8, 8, 8, 6, 5]`` there are 8*8*8*6*5 = 15,360 ids.

Details that bite (docs/architecture.md):

- The bound is ``tanh(z + shift) * half_l - offset`` with ``half_l = (L - 1)(1 + eps) / 2``.
  For an even L the integer grid is shifted by half a step (offset 0.5) so that L integers
  fit, e.g. {-4, ..., 3} for L = 8. ``shift = atanh(offset / half_l)`` makes z = 0 land on
  0 after the offset; using ``tan`` there (a common slip) gives a slightly wrong centre.
- Rounding uses a straight-through estimator: forward rounds, backward is the identity.
- Quantisation runs in float32 even under autocast/bfloat16: the grid spacing of the
  normalised codes (1/4 for L = 8) is exact in float32, and rounding a bfloat16 value near
  a half-integer can land on the wrong level.

Shapes: ``z`` is (..., D) with D = len(levels); codes are returned in [-1, 1] as
``integer / (L // 2)``; ids are int64 of shape (...).
"""

from __future__ import annotations

from typing import Sequence

import torch
from torch import Tensor, nn

PAPER_LEVELS: tuple[int, ...] = (8, 8, 8, 6, 5)


def round_ste(x: Tensor) -> Tensor:
    """Round to the nearest integer; gradient passes through unchanged."""
    return x + (x.round() - x).detach()


class FSQ(nn.Module):
    """Bound, round and index D scalar channels.

    Args:
        levels: number of levels per latent channel (each >= 2).
        eps: widens the tanh range a little so that the extreme levels are reachable.
    """

    levels: Tensor
    basis: Tensor
    half_width: Tensor

    def __init__(self, levels: Sequence[int] = PAPER_LEVELS, eps: float = 1e-3):
        super().__init__()
        levels = tuple(int(l) for l in levels)
        if not levels or min(levels) < 2:
            raise ValueError(f"FSQ levels must all be >= 2, got {levels}")
        self.levels_tuple = levels
        self.eps = float(eps)
        lv = torch.tensor(levels, dtype=torch.int64)
        basis = torch.cumprod(torch.tensor((1,) + levels[:-1], dtype=torch.int64), dim=0)
        self.register_buffer("levels", lv, persistent=False)
        self.register_buffer("basis", basis, persistent=False)  # first channel least significant
        self.register_buffer("half_width", (lv // 2).to(torch.float32), persistent=False)

    @property
    def dim(self) -> int:
        return len(self.levels_tuple)

    @property
    def codebook_size(self) -> int:
        n = 1
        for l in self.levels_tuple:
            n *= l
        return n

    # ------------------------------------------------------------------ continuous -> integer
    def bound(self, z: Tensor) -> Tensor:
        """(..., D) float32 -> (..., D) in (-L/2 - eps', L/2 + eps'), so rounding gives L integers."""
        levels = self.levels.to(torch.float32)
        half_l = (levels - 1) * (1 + self.eps) / 2
        offset = torch.where(self.levels % 2 == 0, 0.5, 0.0)
        shift = torch.atanh(offset / half_l)
        return torch.tanh(z + shift) * half_l - offset

    def quantize(self, z: Tensor) -> Tensor:
        """(..., D) latents -> (..., D) normalised codes in [-1, 1] (straight-through)."""
        with torch.autocast(device_type=z.device.type, enabled=False):
            z = z.float()
            return round_ste(self.bound(z)) / self.half_width

    # ------------------------------------------------------------------ codes <-> ids
    def codes_to_indices(self, codes: Tensor) -> Tensor:
        """(..., D) normalised codes -> (...) int64 ids in [0, codebook_size)."""
        if codes.shape[-1] != self.dim:
            raise ValueError(f"codes must end in {self.dim} channels, got shape {tuple(codes.shape)}")
        digits = (codes.float() * self.half_width + self.half_width).round().to(torch.int64)
        return (digits * self.basis).sum(dim=-1)

    def indices_to_codes(self, indices: Tensor) -> Tensor:
        """(...) integer ids -> (..., D) float32 normalised codes. Raises on out-of-range ids."""
        indices = torch.as_tensor(indices).to(torch.int64)
        if indices.numel() and (int(indices.min()) < 0 or int(indices.max()) >= self.codebook_size):
            raise ValueError(
                f"token ids must lie in [0, {self.codebook_size}), got [{int(indices.min())}, {int(indices.max())}]"
            )
        digits = (indices.unsqueeze(-1) // self.basis.to(indices.device)) % self.levels.to(indices.device)
        hw = self.half_width.to(indices.device)
        return (digits.to(torch.float32) - hw) / hw

    def forward(self, z: Tensor) -> tuple[Tensor, Tensor]:
        """(..., D) latents -> (codes (..., D) float32 in [-1, 1], ids (...) int64)."""
        codes = self.quantize(z)
        return codes, self.codes_to_indices(codes.detach())

    def extra_repr(self) -> str:
        return f"levels={list(self.levels_tuple)}, codebook_size={self.codebook_size}"
