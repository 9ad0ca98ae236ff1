"""Motion <-> tokens with a loaded checkpoint, and the token file format.

Token file (``.npz``, written atomically):

- ``format``: ``"motionscope-tokens"``, ``version``: 1
- ``ids``: (T,) int32, one FSQ token id per frame, in [0, codebook_size)
- ``fps``: () float, frames per second of the token sequence (the checkpoint's rate; the
  input motion is resampled to it)
- ``checkpoint_id``: () str, the ``id`` of the checkpoint that wrote it
- ``levels``: (D,) int32 FSQ levels (how to read an id's digits)
- ``origin``: (3,) float32 metres, the ground-plane offset of the first frame's root that the
  tokenizer removes, and ``heading``: () float radians, the first frame's facing direction it
  turns away (both put back by decoding, so a decoded clip stays where and as it was;
  ``representation.canonicalize``)
- ``source``: () str, the motion file it came from (may be empty)
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from motionscope.engine.io import atomic_output
from motionscope.engine.io.formats import TOKEN_FILE_FORMAT
from motionscope.engine.io.tagged_npz import read_tagged_npz
from motionscope.engine.motion import Motion
from motionscope.engine.tokenizer.checkpoint import TokenizerCheckpoint
from motionscope.engine.tokenizer.data import motion_to_clip
from motionscope.engine.tokenizer.representation import features_to_motion, from_model_space, to_model_space

TOKENS_FORMAT = TOKEN_FILE_FORMAT
TOKENS_VERSION = 1


class TokenFileError(ValueError):
    """A token file is unreadable, malformed or has ids out of range."""


@dataclass
class TokenSequence:
    """``ids`` (T,) int64; ``fps``; ``checkpoint_id``; ``levels`` (D,); ``origin`` (3,) metres;
    ``heading`` radians."""

    ids: np.ndarray
    fps: float
    checkpoint_id: str
    levels: tuple[int, ...]
    origin: np.ndarray
    source: str = ""
    heading: float = 0.0

    @property
    def num_frames(self) -> int:
        return int(self.ids.shape[0])


def save_tokens(path: str | os.PathLike, tokens: TokenSequence) -> None:
    arrays: dict[str, Any] = dict(
        format=np.array(TOKENS_FORMAT),
        version=np.array(TOKENS_VERSION),
        ids=tokens.ids.astype(np.int32),
        fps=np.array(float(tokens.fps)),
        checkpoint_id=np.array(tokens.checkpoint_id),
        levels=np.array(tokens.levels, np.int32),
        origin=np.asarray(tokens.origin, np.float32),
        heading=np.array(float(tokens.heading)),
        source=np.array(tokens.source),
    )
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    with atomic_output(path) as fh:
        np.savez(fh, **arrays)


def load_tokens(path: str | os.PathLike) -> TokenSequence:
    """Read a token file (format above). Errors (``TokenFileError``) start with the path."""
    path = os.fspath(path)
    data = read_tagged_npz(path, TOKENS_FORMAT, TOKENS_VERSION, TokenFileError, "token file")
    for key in ("ids", "fps", "checkpoint_id", "levels", "origin", "heading"):
        if key not in data:
            raise TokenFileError(f"{path}: missing '{key}'")
    ids = np.asarray(data["ids"])
    levels = tuple(int(l) for l in np.asarray(data["levels"]).reshape(-1))
    size = int(np.prod(levels)) if levels else 0
    if ids.ndim != 1 or ids.size == 0 or not np.issubdtype(ids.dtype, np.integer):
        raise TokenFileError(f"{path}: 'ids' must be a non-empty 1-D integer array, got {ids.dtype} {ids.shape}")
    if ids.min() < 0 or ids.max() >= size:
        raise TokenFileError(f"{path}: token ids must lie in [0, {size}), got [{ids.min()}, {ids.max()}]")
    fps = float(data["fps"])
    if not np.isfinite(fps) or fps <= 0:
        raise TokenFileError(f"{path}: fps must be positive, got {fps}")
    return TokenSequence(
        ids.astype(np.int64),
        fps,
        str(data["checkpoint_id"]),
        levels,
        np.asarray(data["origin"], np.float32).reshape(3),
        str(data.get("source", "")),
        float(data["heading"]),
    )


class MotionTokenizer:
    """Encode motions to token sequences and back with one checkpoint."""

    def __init__(self, checkpoint: TokenizerCheckpoint):
        self.ckpt = checkpoint
        self.model = checkpoint.model
        self.device = next(self.model.parameters()).device

    @torch.no_grad()
    def encode(self, motion: Motion, source: str = "") -> TokenSequence:
        clip = motion_to_clip(motion, self.ckpt.fps, source or motion.meta.get("source", "motion"))
        feats = to_model_space(clip.features, self.ckpt.root)
        x = torch.from_numpy(self.ckpt.normalizer.normalize(feats)).to(self.device)[None]
        ids = self.model.tokenize(x)[0].cpu().numpy()
        return TokenSequence(
            ids, self.ckpt.fps, self.ckpt.id, self.model.config.levels, clip.origin, source, clip.heading
        )

    @torch.no_grad()
    def decode_model_features(self, ids: np.ndarray) -> np.ndarray:
        """(T,) ids -> (T, 85) de-normalised features in model space (root displacements)."""
        ids_t = torch.as_tensor(np.asarray(ids, np.int64), device=self.device)[None]
        out = self.model.decode_ids(ids_t)[0].float().cpu().numpy()
        return self.ckpt.normalizer.denormalize(out)

    def decode_features(self, ids: np.ndarray) -> np.ndarray:
        """(T,) ids -> (T, 85) de-normalised canonical features (absolute transl)."""
        return from_model_space(self.decode_model_features(ids), self.ckpt.root)

    def decode(self, tokens: TokenSequence) -> Motion:
        if tuple(tokens.levels) != tuple(self.model.config.levels):
            raise TokenFileError(
                f"{tokens.source or 'tokens'}: levels {list(tokens.levels)} do not match "
                f"the checkpoint's {list(self.model.config.levels)}"
            )
        feats = self.decode_features(tokens.ids)
        return features_to_motion(
            feats, tokens.fps, tokens.origin, tokens.heading, meta={"tokenizer_checkpoint": self.ckpt.id}
        )
