"""Procedural motion library: believable SMPL-X parameter clips of a dozen actions, and
"A then B" compositions, for the viewer, the tokenizer, the fitting benchmark and the demo
rating study (no dataset can be downloaded).

    from motionscope.assets_procedural.motions import generate_clip, ACTION_NAMES
    motion = generate_clip("walk", seed=0)          # a Motion at 30 fps, meta["prompt"]...

See ``library.py`` for the meta keys and ``locomotion.py`` / ``feet.py`` for how feet stay
planted.
"""

from motionscope.assets_procedural.motions.actions import ACTION_NAMES, ACTIONS, CATEGORIES
from motionscope.assets_procedural.motions.library import (
    FPS,
    GENERATOR,
    generate_clip,
    generate_composition,
    generate_dataset,
    sample_betas,
)

__all__ = [
    "ACTION_NAMES",
    "ACTIONS",
    "CATEGORIES",
    "FPS",
    "GENERATOR",
    "generate_clip",
    "generate_composition",
    "generate_dataset",
    "sample_betas",
]
