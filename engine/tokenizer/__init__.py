"""The FSQ motion tokenizer of the paper's appendix A.2 (one token per frame).

Modules, one idea each:

- ``fsq``: finite scalar quantisation, levels [8, 8, 8, 6, 5] (15,360 ids)
- ``blocks``: the residual block and its GroupNorm (with frozen statistics for live decoding)
- ``autoencoder``: ``FSQAE`` and its presets (``paper`` 21.6 M parameters, ``demo``, ``tiny``)
- ``representation``: smplx_85 features, canonical placement (origin, heading), root displacements,
  resampling, normalisation
- ``losses``: ``global`` / ``local`` / ``local+global`` (Table A2)
- ``metrics``: Table A2's five numbers, codebook usage and perplexity
- ``data``: folders (and shard folders) of parameter files, hold-out, deterministic crops
- ``train``: the resumable, deterministic training loop; ``distributed``: torchrun / DDP
- ``checkpoint``: checkpoint files and ids; ``codec``: encode/decode and token files
- ``live``: fast re-decoding of an edited token sequence (for the viewer)

Typical use::

    from motionscope.engine.tokenizer import load_checkpoint, MotionTokenizer, LiveDecoder
    tok = MotionTokenizer(load_checkpoint(path))
    tokens = tok.encode(motion)            # TokenSequence: ids (T,), fps, origin, heading, checkpoint id
    live = LiveDecoder(tok, tokens)
    features, (lo, hi) = live.edit(120, [4242, 4242])   # frames lo..hi were recomputed
    motion = live.motion()
"""

from motionscope.engine.tokenizer.autoencoder import FSQAE, PRESETS, FSQAEConfig
from motionscope.engine.tokenizer.checkpoint import (
    CheckpointError,
    TokenizerCheckpoint,
    load_checkpoint,
    save_checkpoint,
)
from motionscope.engine.tokenizer.codec import MotionTokenizer, TokenFileError, TokenSequence, load_tokens, save_tokens
from motionscope.engine.tokenizer.fsq import FSQ, PAPER_LEVELS
from motionscope.engine.tokenizer.live import LiveDecoder

__all__ = [
    "FSQ",
    "PAPER_LEVELS",
    "FSQAE",
    "FSQAEConfig",
    "PRESETS",
    "CheckpointError",
    "TokenizerCheckpoint",
    "load_checkpoint",
    "save_checkpoint",
    "MotionTokenizer",
    "TokenFileError",
    "TokenSequence",
    "load_tokens",
    "save_tokens",
    "LiveDecoder",
]
