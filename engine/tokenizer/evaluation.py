"""Table A2's evaluation of a tokenizer, under two protocols (``metrics.py`` has the metrics).

- **whole clips** (the flat keys of ``tokenizer eval --json``): each clip is placed at its
  first frame (``representation.canonicalize``), encoded and decoded in one piece, and
  compared with the original frame by frame. Root displacements are summed over the whole
  clip, so a long walk's global position error includes every millimetre of drift.
- **windowed** (``"windowed"``, ``WINDOW`` = 64 frames, the training crop length): the clip is
  cut into consecutive windows, each window is placed at its own first frame, encoded and
  decoded on its own and put back at its true start position and heading (``place``), then
  compared with the original. This is what a model that sees 64-frame windows is asked to do
  (and how tokenizers are usually scored); drift can build up over 64 frames at most. A
  clip shorter than the window is one window; when the length is not a multiple of it, the
  last window is the clip's last ``WINDOW`` frames and only its frames not already scored
  count. Token ids of every window feed codebook usage and perplexity of this protocol.

Both report the five errors of Table A2 pooled over all frames (``ReconstructionMeter``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import torch

from motionscope.engine.tokenizer.metrics import ERROR_KEYS, ReconstructionMeter
from motionscope.engine.tokenizer.representation import (
    Normalizer,
    canonicalize,
    from_model_space,
    place,
    to_model_space,
)

if TYPE_CHECKING:
    from motionscope.engine.body_model import BodyModel
    from motionscope.engine.tokenizer.autoencoder import FSQAE
    from motionscope.engine.tokenizer.data import Clip

WINDOW = 64


@torch.no_grad()
def reconstruct(model: FSQAE, normalizer: Normalizer, features: np.ndarray, root: str) -> tuple[np.ndarray, np.ndarray]:
    """(B, T, 85) or (T, 85) canonical features -> (reconstruction of the same shape, ids (B, T) or (T,))."""
    single = features.ndim == 2
    feats = features[None] if single else features
    device = next(model.parameters()).device
    x = torch.from_numpy(np.ascontiguousarray(normalizer.normalize(to_model_space(feats, root)), np.float32))
    recon, ids = model(x.to(device))
    rec = from_model_space(normalizer.denormalize(recon.float().cpu().numpy()), root)
    ids_np = ids.cpu().numpy()
    return (rec[0], ids_np[0]) if single else (rec, ids_np)


def window_starts(frames: int, window: int = WINDOW) -> list[tuple[int, int]]:
    """(start, first frame it scores) of each window over a clip of ``frames`` frames."""
    if frames <= window:
        return [(0, 0)]
    out = [(s, s) for s in range(0, frames - window + 1, window)]
    covered = out[-1][0] + window
    if covered < frames:
        out.append((frames - window, covered))
    return out


def evaluate(
    model: FSQAE,
    normalizer: Normalizer,
    clips: list[Clip],
    body_model: BodyModel,
    root: str = "rot6d",
    window: int | None = WINDOW,
) -> dict:
    """Both protocols: the whole-clip metrics as flat keys (``ReconstructionMeter.result``),
    and with ``window`` a ``"windowed"`` dict of the five errors, ``window``, ``windows``,
    ``codes_used`` and ``perplexity``."""
    was_training = model.training
    model.eval()
    whole = ReconstructionMeter(model.codebook_size)
    windowed = ReconstructionMeter(model.codebook_size)
    n_windows = 0
    for clip in clips:
        rec, ids = reconstruct(model, normalizer, clip.features, root)
        whole.add(clip.features, rec, clip.fps, body_model, ids)
        if not window:
            continue
        starts = window_starts(clip.num_frames, window)
        n = min(window, clip.num_frames)
        placed = [canonicalize(clip.features[s : s + n]) for s, _ in starts]
        recs, win_ids = reconstruct(model, normalizer, np.stack([p[0] for p in placed]), root)
        for (s, first), (_, origin, heading), r, i in zip(starts, placed, recs, win_ids, strict=True):
            back = place(r, origin, heading)
            skip = first - s
            windowed.add(clip.features[first : s + n], back[skip:], clip.fps, body_model, i[skip:])
        n_windows += len(starts)
    model.train(was_training)
    result: dict = whole.result()
    if window:
        w = windowed.result()
        result["windowed"] = {k: w[k] for k in ERROR_KEYS} | {
            "window": int(window),
            "windows": n_windows,
            "codes_used": w["codes_used"],
            "perplexity": w["perplexity"],
        }
    return result
