"""Live decoding for the viewer: change some token ids, get the decoded motion back fast.

The decoder is fully convolutional with stride 1, so decoded frame t depends only on the
codes of frames [t - r, t + r], r = ``FSQAE.decoder_receptive_radius`` (10 for every preset)
— except through GroupNorm, whose mean and variance are taken over the whole sequence: an
edit anywhere moves every frame a little.

``LiveDecoder`` handles that by *freezing* the GroupNorm statistics:

1. ``refresh()`` decodes the whole sequence once, recording each GroupNorm's statistics.
2. ``edit(start, ids)`` writes the new ids, then decodes only input frames
   [start - 2r, stop + 2r) with those recorded statistics, layer by layer, each layer
   trimmed to the frames whose receptive field lies inside the window, ending with output
   frames [start - r, stop + r) (the frames an edit can reach; at the clip's ends the zero
   padding is the same as in a full decode). Every other frame is left as it was.
3. The result equals a full decode that uses the pre-edit statistics (to float rounding;
   tested). It differs from a true full decode of the edited tokens only by how much the
   edit moved the statistics — ``deviation()`` measures it, ``benchmarks/bench_tokenizer.py``
   reports it, and ``refresh()`` (e.g. when the user releases the slider) removes it.
   Edits wider than ``full_fraction`` of the clip decode in full straight away.
"""

from __future__ import annotations

from collections.abc import Sequence
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np
import torch

from motionscope.engine.motion import Motion
from motionscope.engine.tokenizer.autoencoder import conv_receptive_radius
from motionscope.engine.tokenizer.blocks import SequenceGroupNorm
from motionscope.engine.tokenizer.codec import MotionTokenizer, TokenSequence
from motionscope.engine.tokenizer.representation import (
    FRAME_LOCAL_ROOTS,
    features_to_motion,
    frame_steps,
    from_model_space,
    sum_steps,
)


@contextmanager
def _norm_mode(norms: list[SequenceGroupNorm], record: bool = False, frozen: list | None = None):
    try:
        for i, n in enumerate(norms):
            n.record = record
            n.frozen = None if frozen is None else frozen[i]
        yield
    finally:
        for n in norms:
            n.record = False
            n.frozen = None


@dataclass
class DecoderState:
    """What an edit changes in a ``LiveDecoder`` (copies): ``snapshot`` and ``restore`` put it
    back bit for bit, for the token scrubber's undo."""

    ids: np.ndarray
    model_features: np.ndarray
    features: np.ndarray
    stats: list
    stale: bool


class LiveDecoder:
    """Decoded features of a token sequence, kept up to date under edits.

    Args:
        tokenizer: a ``MotionTokenizer`` (checkpoint loaded).
        tokens: the ``TokenSequence`` to start from (copied).
        full_fraction: edits whose window covers more than this fraction of the clip are
            decoded in full.

    ``features``: (T, 85) de-normalised canonical features of the current ids (absolute
    transl: with root displacements an edit also moves every later frame rigidly, which the
    running sum over the displacements, O(T) and cheap, takes care of; ``steps`` holds them
    before that sum, so an edit turns only its own frames' displacements back into world axes);
    ``stale``: True while frozen statistics of an earlier id sequence are in use.
    """

    def __init__(self, tokenizer: MotionTokenizer, tokens: TokenSequence, full_fraction: float = 0.5):
        self.tokenizer = tokenizer
        self.model = tokenizer.model
        self.tokens = tokens
        self.ids = np.array(tokens.ids, dtype=np.int64, copy=True)
        self.full_fraction = float(full_fraction)
        self.radius = self.model.decoder_receptive_radius
        self.norms = [m for m in self.model.decoder.modules() if isinstance(m, SequenceGroupNorm)]
        self.device = tokenizer.device
        self._codes = self.model.fsq.indices_to_codes(torch.as_tensor(self.ids)).to(self.device)
        self.stats: list = []
        self.features = np.zeros((len(self.ids), self.model.config.in_dim), np.float32)
        self.stale = False
        self.refresh()

    @property
    def num_frames(self) -> int:
        return len(self.ids)

    @torch.no_grad()
    def refresh(self) -> np.ndarray:
        """Full decode of the current ids; records fresh GroupNorm statistics."""
        with _norm_mode(self.norms, record=True):
            out = self.model.decode_codes(self._codes[None])[0]
            self.stats = [n.last_stats for n in self.norms]
        self.model_features = self.tokenizer.ckpt.normalizer.denormalize(out.float().cpu().numpy())
        self._set_steps()
        self.features = sum_steps(self.steps, self.tokenizer.ckpt.root)
        self.stale = False
        return self.features

    @torch.no_grad()
    def edit(self, start: int, new_ids: Sequence[int] | np.ndarray) -> tuple[np.ndarray, tuple[int, int]]:
        """Set ids[start:start + len(new_ids)] = new_ids and update the decoded features.

        Returns (features (T, 85), (lo, hi)): the frames [lo, hi) that were recomputed.
        Raises ValueError for a range outside the clip or ids outside the codebook.
        """
        new = np.asarray(new_ids, dtype=np.int64).reshape(-1)
        stop = start + len(new)
        if start < 0 or stop > self.num_frames or len(new) == 0:
            raise ValueError(f"edit [{start}, {stop}) is outside the clip's {self.num_frames} frames")
        codes = self.model.fsq.indices_to_codes(torch.as_tensor(new)).to(self.device)  # range-checked
        self.ids[start:stop] = new
        self._codes[start:stop] = codes
        r = self.radius
        lo, hi = max(0, start - r), min(self.num_frames, stop + r)
        if (hi - lo) > self.full_fraction * self.num_frames:
            self.refresh()
            return self.features, (0, self.num_frames)
        in_lo, in_hi = max(0, lo - r), min(self.num_frames, hi + r)
        with _norm_mode(self.norms, frozen=self.stats):
            out, out_lo = self._decode_window(in_lo, in_hi)
        # A window at a clip end is not trimmed there: keep just the frames [lo, hi).
        out = out[lo - out_lo : hi - out_lo]
        assert out.shape[0] == hi - lo, (out.shape, lo, hi)
        self.model_features[lo:hi] = self.tokenizer.ckpt.normalizer.denormalize(out.float().cpu().numpy())
        root = self.tokenizer.ckpt.root
        if root in FRAME_LOCAL_ROOTS:
            self.steps[lo:hi] = frame_steps(self.model_features[lo:hi], root)  # only these changed
        else:  # ``heading``: a summed heading change turns every later frame
            self._set_steps()
        self.features = sum_steps(self.steps, root)  # summed displacements: later frames move too
        self.stale = True
        return self.features, (lo, hi)

    def snapshot(self) -> DecoderState:
        """The decoder's state after the last edit or refresh, copied."""
        return DecoderState(
            self.ids.copy(), self.model_features.copy(), self.features.copy(), list(self.stats), self.stale
        )

    def restore(self, state: DecoderState) -> None:
        """Put back a ``snapshot`` exactly (ids, decoded features, frozen statistics)."""
        self.ids = state.ids.copy()
        self._codes = self.model.fsq.indices_to_codes(torch.as_tensor(self.ids)).to(self.device)
        self.model_features, self.features = state.model_features.copy(), state.features.copy()
        self.stats, self.stale = list(state.stats), state.stale
        self._set_steps()

    def _set_steps(self) -> None:
        """``steps`` of all of ``model_features``."""
        self.steps = frame_steps(self.model_features, self.tokenizer.ckpt.root)

    def _decode_window(self, in_lo: int, in_hi: int) -> tuple[torch.Tensor, int]:
        """Decoder layers over input frames [in_lo, in_hi), each layer's output trimmed to the
        frames whose whole receptive field lies inside the window (or at the clip's true
        ends, where the zero padding matches a full decode). Returns ((frames, in_dim), the
        clip frame of its first row)."""
        x = self._codes[None, in_lo:in_hi].transpose(1, 2).to(self.model.decoder_dtype)
        cur_lo, cur_hi = in_lo, in_hi
        for layer in self.model.decoder:
            x = layer(x)
            r = conv_receptive_radius(layer)
            if r:
                cut_lo = r if cur_lo > 0 else 0
                cut_hi = r if cur_hi < self.num_frames else 0
                x = x[:, :, cut_lo : x.shape[-1] - cut_hi]
                cur_lo, cur_hi = cur_lo + cut_lo, cur_hi - cut_hi
        return x[0].transpose(0, 1), cur_lo

    def motion(self) -> Motion:
        """The current decoded clip as a ``Motion`` (origin and fps of the tokens)."""
        return features_to_motion(
            self.features,
            self.tokens.fps,
            self.tokens.origin,
            self.tokens.heading,
            meta={"tokenizer_checkpoint": self.tokenizer.ckpt.id},
        )

    @torch.no_grad()
    def deviation(self) -> dict[str, float]:
        """How far the current features are from a true full decode of the current ids.

        ``max_feature``: largest absolute difference over the network's 85 outputs
        (radians for rotations, metres for transl / per-frame root displacement);
        ``max_root_m``: largest ground-plane root position difference in metres (with root
        displacements, a per-frame difference accumulates over the following frames)."""
        model_full = self.tokenizer.decode_model_features(self.ids)
        full = from_model_space(model_full, self.tokenizer.ckpt.root)
        cols = [72, 74]
        return {
            "max_feature": float(np.abs(model_full - self.model_features).max()),
            "max_root_m": float(np.abs(full[:, cols] - self.features[:, cols]).max()),
        }
