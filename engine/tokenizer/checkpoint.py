"""Tokenizer checkpoints: one ``torch.save`` file, loadable with ``weights_only=True``.

Contents (a dict):

- ``format``: ``"motionscope-fsqae"``, ``version``: 2 (1: before the ``rot6d`` root; both load)
- ``config``: the architecture (``FSQAEConfig.to_dict()``), ``preset``: its name
- ``fps``: the token rate (frames per second the model was trained at)
- ``root``: how the root enters the network: ``rot6d``, ``heading``, ``velocity`` or
  ``absolute`` (``representation.ROOT_MODES``; files from before it have ``root_velocity``,
  True meaning ``velocity``, and files with neither are ``absolute``)
- ``normalizer``: per-channel ``mean`` and ``std`` (85,) of the training features
- ``model``: the ``state_dict`` (float32)
- ``info``: how it was trained (data folders, loss, steps, seed, batch, crop, learning rate,
  the loss curve and the last evaluation)

A checkpoint's **id** is the first 16 hex digits of the SHA-256 of its architecture and
weights, so it names the function the weights compute (not the file, not its ``info``);
token files record it, and decoding warns when it differs.

The resumable training state (weights, optimiser, step) lives next to the checkpoint in
``<checkpoint>.resume.pt`` (see ``train.py``); the checkpoint itself holds no optimiser state,
which keeps the shipped demo checkpoint small.
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from motionscope.engine.tokenizer.autoencoder import FSQAE, FSQAEConfig
from motionscope.engine.tokenizer.representation import ROOT_MODES, Normalizer

FORMAT = "motionscope-fsqae"
VERSION = 2


class CheckpointError(ValueError):
    """A checkpoint file is missing, unreadable or not a tokenizer checkpoint."""


def atomic_torch_save(obj: object, path: str | os.PathLike) -> None:
    """``torch.save`` through ``engine.io.atomic_output`` (readers never see a half-written file;
    the file gets the user's umask, like any file they write); creates the folder."""
    from motionscope.engine.io import atomic_output

    Path(path).parent.mkdir(parents=True, exist_ok=True)
    with atomic_output(path) as fh:
        torch.save(obj, fh)


def weights_id(config: FSQAEConfig, state_dict: dict) -> str:
    h = hashlib.sha256(json.dumps(config.to_dict(), sort_keys=True).encode())
    for key in sorted(state_dict):
        h.update(key.encode())
        h.update(state_dict[key].detach().cpu().contiguous().to(torch.float32).numpy().tobytes())
    return h.hexdigest()[:16]


@dataclass
class TokenizerCheckpoint:
    """A loaded checkpoint: the model (eval mode) and what is needed around it."""

    model: FSQAE
    normalizer: Normalizer
    fps: float
    preset: str
    id: str
    info: dict = field(default_factory=dict)
    path: str | None = None
    root: str = "rot6d"


def save_checkpoint(
    path: str | os.PathLike,
    model: FSQAE,
    normalizer: Normalizer,
    fps: float,
    preset: str,
    info: dict | None = None,
    root: str = "rot6d",
) -> str:
    """Write an inference checkpoint atomically; returns its id."""
    state = {k: v.detach().cpu().to(torch.float32).clone() for k, v in model.state_dict().items()}
    atomic_torch_save(
        {
            "format": FORMAT,
            "version": VERSION,
            "config": model.config.to_dict(),
            "preset": preset,
            "fps": float(fps),
            "root": str(root),
            "normalizer": normalizer.to_dict(),
            "model": state,
            "info": info or {},
        },
        path,
    )
    return weights_id(model.config, state)


def load_checkpoint(path: str | os.PathLike, device: str | torch.device = "cpu") -> TokenizerCheckpoint:
    """Read a checkpoint written by ``save_checkpoint``. Errors name the file and the problem."""
    path = os.fspath(path)
    if not os.path.exists(path):
        raise CheckpointError(f"{path}: tokenizer checkpoint not found")
    try:
        raw = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # pickle/zip errors
        raise CheckpointError(f"{path}: not a readable tokenizer checkpoint ({type(err).__name__}: {err})") from None
    if not isinstance(raw, dict) or raw.get("format") != FORMAT:
        raise CheckpointError(f"{path}: not a motionscope tokenizer checkpoint (no format '{FORMAT}')")
    if int(raw.get("version", 0)) > VERSION:
        raise CheckpointError(
            f"{path}: checkpoint version {raw['version']} is newer than this motionscope reads ({VERSION})"
        )
    try:
        config = FSQAEConfig.from_dict(raw["config"])
        model = FSQAE(config)
        model.load_state_dict(raw["model"])
        normalizer = Normalizer.from_dict(raw["normalizer"])
        fps = float(raw["fps"])
    except (KeyError, RuntimeError, TypeError, ValueError) as err:
        raise CheckpointError(f"{path}: damaged tokenizer checkpoint ({err})") from None
    if normalizer.mean.shape != (config.in_dim,) or not np.all(normalizer.std > 0):
        raise CheckpointError(f"{path}: normalisation statistics do not match {config.in_dim} channels")
    root = str(raw.get("root", "velocity" if raw.get("root_velocity") else "absolute"))
    if root not in ROOT_MODES:
        raise CheckpointError(f"{path}: unknown root representation {root!r} (known: {', '.join(ROOT_MODES)})")
    model.eval().to(device)
    return TokenizerCheckpoint(
        model,
        normalizer,
        fps,
        str(raw.get("preset", "custom")),
        weights_id(config, raw["model"]),
        dict(raw.get("info", {})),
        path,
        root,
    )
