"""Public API of the procedural motion library.

``generate_clip(action, seed)``, ``generate_composition(a, b, seed)`` and
``generate_dataset(n, seed)`` return ``Motion`` values in SMPL-X parameter form at 30 fps:
``global_orient`` (T,3), ``transl`` (T,3), ``body_pose`` (T,63), ``betas`` (10,), with meta:

- ``prompt``: text describing the clip (varied phrasing);
- ``labels``: the actions in order; ``category``: the action family (locomotion,
  manipulation, gesture, full-body; ``mixed`` for a composition across families) and
  ``categories`` per action; ``multi_action``: bool;
- ``segments``: [[start, end, label], ...] frame ranges (end exclusive);
  ``transition``: [start, end] of the blend window of a composition;
- ``contacts``: {"left_foot": [[start, end], ...], ...} frames where a foot or hand is
  planted (the synthesiser's own plan — ground truth for foot-skating checks);
- ``params``: what was drawn (speed, side, counts...), ``seed``, ``generator``.

Everything is a pure function of the seed (and the body model): the same seed gives the same
arrays. Bodies: the default procedural body unless a ``BodyModel`` is passed; feet are placed
on the floor of the body the clip is made for.
"""

from __future__ import annotations

import contextlib
import zlib
from typing import Iterator, Sequence

import numpy as np
import torch

from motionscope.assets_procedural.motions.actions import ACTION_NAMES, ACTIONS, composition_prompt, single_prompt
from motionscope.assets_procedural.motions.compose import join
from motionscope.assets_procedural.motions.poses import Scene
from motionscope.assets_procedural.motions.rig import NUM_BETAS, Rig
from motionscope.engine.motion import Motion

GENERATOR = "motionscope.procedural/1"
FPS = 30.0
#: Blend window of a composition, seconds.
TRANSITION_SECONDS = 0.5
#: Spread of the random body shapes (betas ~ N(0, BETA_STD), clipped to +-2).
BETA_STD = 0.7


@contextlib.contextmanager
def _single_thread():
    """The synthesiser's tensors are small: one thread is faster than contended threads."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(before)


def _default_body(body):
    if body is not None:
        return body
    from motionscope.defaults import load_body_model

    return load_body_model()


def _rng(seed: int, *salt: str) -> np.random.Generator:
    words = [int(seed) & 0xFFFFFFFF] + [zlib.crc32(s.encode()) for s in salt]
    return np.random.default_rng(np.random.SeedSequence(words))


def sample_betas(rng: np.random.Generator, std: float = BETA_STD) -> np.ndarray:
    """(10,) float32 body-shape coefficients, N(0, std) clipped to [-2, 2]."""
    return np.clip(rng.normal(0.0, std, NUM_BETAS), -2.0, 2.0).astype(np.float32)


def _check_action(action: str) -> None:
    if action not in ACTIONS:
        raise ValueError(f"unknown action {action!r}; choose from {', '.join(ACTION_NAMES)}")


def _scene(rig: Rig, rng: np.random.Generator, heading: float | None) -> Scene:
    h = float(rng.uniform(-np.pi, np.pi)) if heading is None else float(heading)
    return Scene(rig, rng, center_xz=(0.0, 0.0), heading=h, fps=FPS)


def generate_clip(
    action: str, seed: int, body=None, betas: np.ndarray | None = None, heading: float | None = None
) -> Motion:
    """One clip of ``action`` (see ``ACTION_NAMES``), randomised by ``seed``: speed, size,
    counts, side, style, heading (unless given) and body shape (unless ``betas`` given)."""
    _check_action(action)
    body = _default_body(body)
    with _single_thread():
        rng = _rng(seed, "clip", action)
        shape = sample_betas(rng) if betas is None else np.asarray(betas, np.float32)
        rig = Rig(body, shape)
        b = ACTIONS[action].synthesise(_scene(rig, rng, heading))
        meta = {
            "prompt": single_prompt(action, b.words, rng),
            "labels": [action],
            "category": ACTIONS[action].category,
            "categories": [ACTIONS[action].category],
            "multi_action": False,
            "segments": [[0, b.frames, action]],
            "params": [b.words],
            "seed": int(seed),
            "generator": GENERATOR,
        }
        return b.to_motion(meta)


def generate_composition(
    first: str, second: str, seed: int, body=None, betas: np.ndarray | None = None, heading: float | None = None
) -> Motion:
    """ "``first`` then ``second``": the second action starts where the first ends, joined by a
    ``TRANSITION_SECONDS`` blend with continuous root and pose."""
    _check_action(first)
    _check_action(second)
    body = _default_body(body)
    with _single_thread():
        rng = _rng(seed, "composition", first, second)
        shape = sample_betas(rng) if betas is None else np.asarray(betas, np.float32)
        rig = Rig(body, shape)
        sc_a = _scene(rig, rng, heading)
        a = ACTIONS[first].synthesise(sc_a)
        sc_b = Scene(
            rig,
            rng,
            center_xz=a.end_center,
            heading=a.end_heading,
            half_width=sc_a.half_width,
            toe_out=sc_a.toe_out,
            fps=FPS,
        )
        b = ACTIONS[second].synthesise(sc_b)
        overlap = int(round(TRANSITION_SECONDS * FPS))
        joined = join(a, b, overlap)
        start, end = joined.transition
        seam = (start + end) // 2
        cats = [ACTIONS[first].category, ACTIONS[second].category]
        meta = {
            "prompt": composition_prompt([first, second], [a.words, b.words], rng),
            "labels": [first, second],
            "category": cats[0] if cats[0] == cats[1] else "mixed",
            "categories": cats,
            "multi_action": True,
            "segments": [[0, int(seam), first], [int(seam), joined.frames, second]],
            "transition": [int(start), int(end)],
            "params": [a.words, b.words],
            "seed": int(seed),
            "generator": GENERATOR,
        }
        return joined.to_motion(meta)


def generate_dataset(
    n: int, seed: int, actions: Sequence[str] | None = None, multi_fraction: float = 0.3, body=None
) -> Iterator[Motion]:
    """``n`` clips, lazily: each single (one action) or, with probability ``multi_fraction``,
    a composition of two different actions; clip i depends only on (seed, i)."""
    names = list(actions) if actions else list(ACTION_NAMES)
    for name in names:
        _check_action(name)
    if not 0.0 <= multi_fraction <= 1.0:
        raise ValueError(f"multi_fraction must be in [0, 1], got {multi_fraction}")
    body = _default_body(body)
    for i in range(int(n)):
        rng = _rng(seed, "dataset", str(i))
        clip_seed = int(rng.integers(0, 2**31 - 1))
        if len(names) > 1 and rng.random() < multi_fraction:
            a, b = rng.choice(len(names), size=2, replace=False)
            motion = generate_composition(names[a], names[b], clip_seed, body=body)
        else:
            motion = generate_clip(names[int(rng.integers(len(names)))], clip_seed, body=body)
        motion.meta["index"] = i
        yield motion
