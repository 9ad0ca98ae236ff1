"""Training and evaluation data: folders of SMPL-X parameter files, cut into fixed-length crops.

A data folder holds motion files in the parameter form that ``motionscope fit`` writes and
``motionscope procedural`` generates (``.npz``, read with ``engine.io.load_motion``), found
recursively, so a large dataset may be split into shard sub-folders (``shard-0000/``, ...).
Files are sorted by path, so every process sees the same list.

- ``split_holdout``: a fixed fraction of clips is held out for evaluation, chosen by a hash of
  the file's path relative to its data folder (stable when files are added or folders move).
- ``CropSampler``: batch ``step`` of a run is drawn from a generator seeded with
  ``(seed, step)``, so a resumed run sees exactly the batches it would have seen, and the
  global batch does not depend on how many processes share it (rank r of W takes crops
  r, r + W, ...). With ``shard_by_rank`` each process instead loads only the shard folders
  r, r + W, ... (for datasets too large for every node to read), which changes the global
  batch's composition but not its size.
- Each crop is re-canonicalised at its own first frame (``representation.canonicalize_batch``):
  position and heading, as a whole clip is when it is encoded, then, with ``random_heading``,
  turned to a uniformly random heading (drawn with the crop), so that training sees every
  heading a whole clip's later frames (or a window of one) can have.
- The sampler does not bound the step time: the clips' canonical features are concatenated
  once into one (frames, 85) tensor, a batch is gathered with one indexing operation, and
  placing and turning it is one batched rotation (``benchmarks/bench_tokenizer.py --sampler``).
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from motionscope.engine.motion import Motion
from motionscope.engine.tokenizer.representation import canonical_features, canonicalize_batch, resample_features

MOTION_SUFFIXES = (".npz",)
#: Side files that live next to motions and are not motions: ``fit --history`` output and
#: token files (``tokenizer encode``; name them ``*.tokens.npz``).
SKIPPED_SUFFIXES = (".history.npz", ".tokens.npz")


class DataError(ValueError):
    """A data folder or file cannot be used (message names it)."""


@dataclass
class Clip:
    """One motion at the tokenizer's frame rate. ``features``: (T, 85) canonical smplx_85;
    ``origin``: (3,) ground-plane offset removed from transl; ``heading``: radians turned
    away (``representation.canonicalize``); ``source``: file path."""

    features: np.ndarray
    origin: np.ndarray
    fps: float
    source: str
    heading: float = 0.0

    @property
    def num_frames(self) -> int:
        return int(self.features.shape[0])


def find_motion_files(dirs: Sequence[str | os.PathLike]) -> list[tuple[Path, Path]]:
    """(root, file) pairs for every ``.npz`` under the given folders (or files), sorted;
    ``SKIPPED_SUFFIXES`` are left out."""
    found: list[tuple[Path, Path]] = []
    for d in dirs:
        d = Path(d)
        if d.is_file():
            found.append((d.parent, d))
            continue
        if not d.is_dir():
            raise DataError(f"{d}: data folder not found")
        files = sorted(
            p
            for p in d.rglob("*")
            if p.suffix in MOTION_SUFFIXES and p.is_file() and not p.name.endswith(SKIPPED_SUFFIXES)
        )
        if not files:
            raise DataError(f"{d}: no motion files (.npz) found")
        found.extend((d, f) for f in files)
    return found


def _read_motion(path: Path) -> Motion:
    from motionscope.engine.io import load_motion  # the one reader of motion files

    return load_motion(str(path))


def motion_to_clip(motion: Motion, fps: float, source: str = "motion") -> Clip:
    """A parameter-form ``Motion`` -> ``Clip`` at ``fps``. Raises ``DataError`` naming ``source``."""
    if not motion.has_params:
        raise DataError(f"{source}: has joints but no SMPL-X parameters (run `motionscope fit` first)")
    feats, origin, heading = canonical_features(motion)
    feats = resample_features(feats, motion.fps, fps)
    return Clip(feats, origin, float(fps), source, heading)


def load_clips(files: list[tuple[Path, Path]], fps: float) -> list[Clip]:
    clips = []
    for _, f in files:
        try:
            motion = _read_motion(f)
        except (OSError, ValueError) as err:
            raise DataError(f"{f}: cannot read motion ({err})") from None
        clips.append(motion_to_clip(motion, fps, str(f)))
    return clips


def is_holdout(root: Path, path: Path, fraction: float) -> bool:
    rel = path.relative_to(root).as_posix() if path.is_relative_to(root) else path.name
    h = int(hashlib.sha1(rel.encode()).hexdigest()[:8], 16) / 0xFFFFFFFF
    return h < fraction


def split_holdout(
    files: list[tuple[Path, Path]], fraction: float = 0.1
) -> tuple[list[tuple[Path, Path]], list[tuple[Path, Path]]]:
    """(train, held-out) by path hash; at least one of each when there are >= 2 files."""
    held = [f for f in files if is_holdout(*f, fraction)]
    train = [f for f in files if not is_holdout(*f, fraction)]
    if fraction > 0 and not held and len(train) >= 2:
        held, train = train[-1:], train[:-1]
    if not train and len(held) >= 2:
        train, held = held[:-1], held[-1:]
    return train, held


def shard_files(files: list[tuple[Path, Path]], rank: int, world: int) -> list[tuple[Path, Path]]:
    """Files of the shard folders rank, rank + world, ... (folders sorted by path)."""
    folders = sorted({f.parent for _, f in files})
    mine = {d for i, d in enumerate(folders) if i % world == rank}
    picked = [f for f in files if f[1].parent in mine]
    if not picked:
        raise DataError(f"rank {rank}: no shard folder left for it ({len(folders)} folders, {world} processes)")
    return picked


class CropSampler:
    """Fixed-length random crops, a deterministic function of (seed, step).

    Args:
        clips: training clips.
        crop: frames per crop (clips shorter than that are not sampled).
        batch: global batch size (crops per step, summed over processes).
        seed: run seed.
        groups: optional group of each clip (e.g. its data folder) and ``group_weights``,
            the share of the batch each group gets (normalised over the groups that have
            usable clips): a small real dataset can be mixed with a large procedural one at
            a chosen ratio instead of in proportion to its frames.
        random_heading: turn each crop to a uniformly random heading after placing it at
            its first frame (otherwise every crop faces +Z at its first frame).
    """

    def __init__(
        self,
        clips: list[Clip],
        crop: int,
        batch: int,
        seed: int,
        groups: list[int] | None = None,
        group_weights: list[float] | None = None,
        random_heading: bool = False,
    ):
        self.clips = clips
        self.crop = int(crop)
        self.batch = int(batch)
        self.seed = int(seed)
        self.random_heading = bool(random_heading)
        self.usable = [i for i, c in enumerate(clips) if c.num_frames >= self.crop]
        if not self.usable:
            longest = max((c.num_frames for c in clips), default=0)
            raise DataError(f"no training clip has {self.crop} frames (longest: {longest}); use a shorter --crop")
        # Pick clips in proportion to how many distinct crops they hold (within their group).
        self.starts = np.array([clips[i].num_frames - self.crop + 1 for i in self.usable], np.int64)
        weights = self.starts.astype(np.float64)
        if groups is not None and group_weights is not None:
            of = np.array([groups[i] for i in self.usable])
            share = np.zeros_like(weights)
            for g in np.unique(of):
                share[of == g] = group_weights[g] * weights[of == g] / weights[of == g].sum()
            weights = share
        self.probs = weights / weights.sum()
        # every usable clip's frames, end to end, and where each clip begins
        self.frames = torch.from_numpy(np.concatenate([clips[i].features for i in self.usable]).astype(np.float32))
        self.offsets = np.concatenate([[0], np.cumsum([clips[i].num_frames for i in self.usable])[:-1]])

    def draw(self, step: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The global batch of step ``step``: (B,) clip indices, (B,) start frames and (B,)
        turns (radians; zeros without ``random_heading``)."""
        rng = np.random.default_rng([self.seed, int(step)])
        which = rng.choice(len(self.usable), size=self.batch, p=self.probs)
        start = np.minimum((rng.random(self.batch) * self.starts[which]).astype(np.int64), self.starts[which] - 1)
        turn = rng.uniform(-np.pi, np.pi, self.batch) if self.random_heading else np.zeros(self.batch)
        return np.asarray(self.usable, np.int64)[which], start, turn

    def picks(self, step: int) -> list[tuple[int, int]]:
        """The global batch of step ``step``: (clip index, start frame) pairs."""
        clip, start, _ = self.draw(step)
        return [(int(c), int(s)) for c, s in zip(clip, start, strict=True)]

    def batch_at(self, step: int, rank: int = 0, world: int = 1) -> torch.Tensor:
        """(batch / world, crop, 85) float32 canonical features for this process."""
        clip, start, turn = self.draw(step)
        position = {c: k for k, c in enumerate(self.usable)}
        first = np.array([self.offsets[position[int(c)]] for c in clip]) + start
        mine = slice(rank, None, world)
        index = torch.from_numpy(first[mine][:, None] + np.arange(self.crop)[None])
        crops = self.frames[index]  # (B / world, crop, 85): one gather
        return canonicalize_batch(crops, torch.from_numpy(turn[mine]))[0]
