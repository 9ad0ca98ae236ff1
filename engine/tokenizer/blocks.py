"""Building blocks of the FSQ autoencoder: the residual block and its GroupNorm.

Tensors are channels-first sequences, (B, C, T), as ``torch.nn.Conv1d`` expects.

GroupNorm normalises each sequence over (C / groups, T): its statistics span the whole
clip, which is the one thing that makes the otherwise local decoder global. ``SequenceGroupNorm``
can therefore record the statistics of one pass and reuse them frozen in a later pass over a
window of the same clip (``live.py``).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor, nn


def num_groups(channels: int, max_groups: int = 8) -> int:
    """The paper's rule: 8 groups, or fewer when ``channels`` is not divisible by 8
    (the largest group count <= ``max_groups`` that divides ``channels``)."""
    for g in range(min(max_groups, channels), 0, -1):
        if channels % g == 0:
            return g
    return 1


class SequenceGroupNorm(nn.GroupNorm):
    """``nn.GroupNorm`` on (B, C, T) with two extra modes used by live decoding.

    - ``record = True``: compute statistics as usual and keep them in ``last_stats``
      (mean, var), each (B, groups).
    - ``frozen = (mean, var)``: normalise with those statistics instead of the input's own.
    """

    def __init__(self, num_groups: int, num_channels: int, eps: float = 1e-5):
        super().__init__(num_groups, num_channels, eps=eps)
        self.record = False
        self.frozen: tuple[Tensor, Tensor] | None = None
        self.last_stats: tuple[Tensor, Tensor] | None = None

    def forward(self, x: Tensor) -> Tensor:
        if self.frozen is None and not self.record:
            return F.group_norm(x, self.num_groups, self.weight, self.bias, self.eps)
        b, c, t = x.shape
        g = x.reshape(b, self.num_groups, -1)
        if self.frozen is not None:
            mean, var = self.frozen
        else:
            var, mean = torch.var_mean(g, dim=-1, unbiased=False)
            self.last_stats = (mean.detach(), var.detach())
        y = (g - mean.unsqueeze(-1)) * torch.rsqrt(var.unsqueeze(-1) + self.eps)
        return y.reshape(b, c, t) * self.weight.view(1, c, 1) + self.bias.view(1, c, 1)


class ResidualBlock(nn.Module):
    """conv k3 p1 -> GroupNorm -> GELU (residual), then LayerNorm -> Linear(C, e*C) -> GELU
    -> Linear(e*C, C) at each frame (residual). (B, C, T) -> (B, C, T); receptive field ±1 frame.

    Args:
        channels: C.
        expansion: MLP width factor (the paper uses 1).
    """

    receptive_radius = 1

    def __init__(self, channels: int, expansion: int = 1):
        super().__init__()
        self.conv = nn.Conv1d(channels, channels, kernel_size=3, padding=1)
        self.norm = SequenceGroupNorm(num_groups(channels), channels)
        self.act = nn.GELU()
        self.mlp = nn.Sequential(
            nn.LayerNorm(channels),
            nn.Linear(channels, channels * expansion),
            nn.GELU(),
            nn.Linear(channels * expansion, channels),
        )

    def forward(self, x: Tensor) -> Tensor:
        x = x + self.act(self.norm(self.conv(x)))
        h = x.transpose(1, 2)  # (B, T, C): the MLP acts per frame
        h = h + self.mlp(h)
        return h.transpose(1, 2)
