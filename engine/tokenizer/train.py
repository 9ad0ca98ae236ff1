"""Training loop of the FSQ tokenizer: deterministic, resumable, optionally distributed.

``train(settings, data_dirs, out, body_model)``:

1. lists the motion files under ``data_dirs``, holds out ``holdout`` of them for evaluation
   (``data.split_holdout``; or evaluates on ``eval_dirs`` and trains on every file), loads
   the rest at ``fps``;
2. computes the normalisation statistics of the training frames in model space (summed over
   processes), with the rotation std floor (``representation`` step 5);
3. builds ``FSQAE(PRESETS[preset])`` from ``torch.manual_seed(seed)``;
4. runs ``steps`` AdamW steps on fixed-length crops (``data.CropSampler``: batch k is a
   function of (seed, k); with ``random_heading`` each crop turned to a random heading),
   learning rate with linear warm-up (``warmup_steps``) then cosine decay to a tenth,
   gradient norm clipped at 1. The loss is the Table A2 kind (``losses.py``) plus the
   root-velocity term and the latent-range penalty at their weights;
5. every ``eval_every`` steps evaluates Table A2's metrics on the held-out clips (whole
   clips and 64-frame windows, ``evaluation.py``), every ``ckpt_every`` steps writes
   ``<out>.resume.pt`` (weights, optimiser, step) and ``out`` (the inference checkpoint,
   ``checkpoint.py``).

``RECIPES`` fill in what is left unset: ``paper`` is the appendix as written, ``motionscope``
(the default) the recipe of the shipped demo checkpoint.

Started again with the same ``out`` and the same settings, it resumes from
``<out>.resume.pt``; the run is a deterministic function of its settings and data (on the same
machine and thread count: bit-for-bit, which the tests check), so an interrupted and resumed
run ends with the weights of an uninterrupted one.
"""

from __future__ import annotations

import math
import sys
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Callable

import numpy as np
import torch

from motionscope.engine.tokenizer import distributed
from motionscope.engine.tokenizer.autoencoder import FSQAE, PRESETS
from motionscope.engine.tokenizer.checkpoint import CheckpointError, atomic_torch_save, save_checkpoint
from motionscope.engine.tokenizer.data import (
    Clip,
    CropSampler,
    DataError,
    find_motion_files,
    load_clips,
    shard_files,
    split_holdout,
)
from motionscope.engine.tokenizer.evaluation import evaluate  # Table A2 under both protocols
from motionscope.engine.tokenizer.losses import LOSSES, latent_range_penalty, reconstruction_loss
from motionscope.engine.tokenizer.representation import (
    MIN_STD,
    ROOT_MODES,
    Normalizer,
    from_model_space,
    rotation_channels,
    to_model_space,
    turn_features,
)

if TYPE_CHECKING:
    from motionscope.engine.body_model import BodyModel

#: Per-preset defaults of the settings left unset (``None``). The demo row is the recipe of
#: the shipped demo checkpoint (README, tokenizer section, for its steps and batch).
PRESET_DEFAULTS = {
    "paper": {"steps": 20000, "batch": 32, "lr": 2e-4},
    "demo": {"steps": 3000, "batch": 16, "lr": 1e-3},
    "tiny": {"steps": 100, "batch": 4, "lr": 1e-3},
}

#: What each recipe fills in for the settings left unset. ``paper``: the appendix as written
#: (the smplx_85 layout taken literally, global loss, crops facing +Z at their first frame,
#: nothing else). ``motionscope`` (the default): the root as an absolute 6D rotation with
#: heading-frame displacements, crops at random headings, a std floor for rotations, the
#: local terms beside the global one, the root-velocity term and the latent-range penalty.
RECIPES = {
    "paper": {
        "loss": "global",
        "root": "absolute",
        "random_heading": False,
        "rot_std_floor": MIN_STD,
        "root_vel_weight": 0.0,
        "latent_weight": 0.0,
    },
    "motionscope": {
        "loss": "local+global",
        "root": "rot6d",
        "random_heading": True,
        "rot_std_floor": 0.1,
        "root_vel_weight": 0.25,
        "latent_weight": 0.1,
    },
}


@dataclass
class TrainSettings:
    """Everything that determines a run (saved in the checkpoint's ``info``)."""

    preset: str = "paper"
    recipe: str = "motionscope"  # fills the settings below left at None (RECIPES)
    loss: str | None = None
    steps: int | None = None  # None: PRESET_DEFAULTS[preset]
    batch: int | None = None  # global batch: crops per step over all processes
    crop: int = 64  # frames per crop
    lr: float | None = None  # peak learning rate
    weight_decay: float = 0.0
    seed: int = 0
    fps: float = 30.0
    holdout: float = 0.1
    eval_every: int = 500
    ckpt_every: int = 250
    shard_by_rank: bool = False
    root: str | None = None  # how the root enters the network (representation.ROOT_MODES)
    random_heading: bool | None = None  # turn each crop to a random heading
    rot_std_floor: float | None = None  # smallest std of a rotation channel (representation step 5)
    root_vel_weight: float | None = None  # weight of the root-velocity loss term (losses.py)
    latent_weight: float | None = None  # weight of the latent-range penalty (losses.py)
    latent_bound: float = 2.0  # |z| past which the penalty starts
    #: share of each crop batch per data folder (in --data order); None: in proportion to frames
    data_weights: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        if self.preset not in PRESETS:
            raise ValueError(f"unknown preset {self.preset!r}; choose one of {', '.join(PRESETS)}")
        if self.recipe not in RECIPES:
            raise ValueError(f"unknown recipe {self.recipe!r}; choose one of {', '.join(RECIPES)}")
        for defaults in (RECIPES[self.recipe], PRESET_DEFAULTS[self.preset]):
            for name, value in defaults.items():
                if getattr(self, name) is None:
                    setattr(self, name, value)
        if self.loss not in LOSSES:
            raise ValueError(f"unknown loss {self.loss!r}; choose one of {', '.join(LOSSES)}")
        if self.root not in ROOT_MODES:
            raise ValueError(f"unknown root mode {self.root!r}; choose one of {', '.join(ROOT_MODES)}")
        for name in ("steps", "batch", "crop", "eval_every", "ckpt_every"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        for name in ("rot_std_floor", "root_vel_weight", "latent_weight", "latent_bound"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")
        if self.data_weights is not None:
            self.data_weights = tuple(float(w) for w in self.data_weights)
            if not all(w >= 0 for w in self.data_weights) or not sum(self.data_weights) > 0:
                raise ValueError(f"data weights must be >= 0 with a positive sum, got {list(self.data_weights)}")

    def resume_key(self) -> dict:
        """Settings a resumed run must share with the one it continues."""
        d = asdict(self)
        for k in ("steps", "eval_every", "ckpt_every"):
            d.pop(k)
        return d


def warmup_steps(total: int) -> int:
    """Linear warm-up length: a tenth of the run, between 1 and 200 steps."""
    return max(1, min(200, total // 10))


def lr_at(step: int, total: int, base: float) -> float:
    """Learning rate of ``step`` (0-based) of ``total``: warm-up to ``base``, then a cosine to ``base / 10``."""
    warm = warmup_steps(total)
    if step < warm:
        return base * (step + 1) / warm
    progress = (step - warm) / max(1, total - warm)
    return base * (0.1 + 0.9 * 0.5 * (1 + math.cos(math.pi * min(1.0, progress))))


def training_moments(clips: list[Clip], root: str, random_heading: bool) -> np.ndarray:
    """``Normalizer.moments`` of what training feeds the network, in model space. With random
    headings every clip counts at four headings a quarter turn apart: the channels a turn
    changes (the 6D root's x and z components, world-axis displacements) are cos / sin mixes
    of the unturned ones, whose means and second moments over four such turns equal those
    over a uniformly random turn (for an axis-angle root this is an approximation). Without
    it the statistics would be those of clips that all face +Z at their first frame."""
    turns = (0.0, 0.5 * math.pi, math.pi, 1.5 * math.pi) if random_heading else (0.0,)
    feats = []
    for clip in clips:
        f = torch.from_numpy(clip.features)
        for turn in turns:
            turned = turn_features(f, torch.tensor(turn)) if turn else f
            feats.append(to_model_space(turned, root).numpy())
    return Normalizer.moments(feats)


def _resume_path(out: Path) -> Path:
    return out.with_name(out.name + ".resume.pt")


def train(
    settings: TrainSettings,
    data_dirs: list[str],
    out: str | Path,
    body_model: BodyModel,
    device: str = "auto",
    fresh: bool = False,
    progress: bool = True,
    log: Callable[[str], None] | None = None,
    eval_clips: int = 64,
    stop_after: int | None = None,
    eval_dirs: list[str] | None = None,
) -> dict:
    """Run (or resume) training; returns ``{"checkpoint_id", "eval", "history"}`` (main process).

    ``body_model``: a ``BodyModel`` (forward kinematics for the loss and metrics).
    ``stop_after``: stop once this many steps are done, as an interrupted run would (the
    state is saved first); the settings, hence the schedule, stay those of the full run.
    ``eval_dirs``: folders (or files) of held-out clips to evaluate on instead of the
    hold-out share of ``data_dirs`` (every file of ``data_dirs`` then trains).
    """
    log = log or (lambda m: print(m, file=sys.stderr, flush=True))
    out = Path(out)
    dist = distributed.setup(device)
    say = log if dist.is_main else (lambda m: None)
    if settings.batch % dist.world:
        raise ValueError(f"--batch {settings.batch} must be divisible by the {dist.world} processes")

    if settings.data_weights is not None and len(settings.data_weights) != len(data_dirs):
        raise ValueError(
            f"{len(settings.data_weights)} data weights for {len(data_dirs)} data folders: "
            "give one weight per --data folder"
        )
    files = find_motion_files(data_dirs)
    if eval_dirs:
        train_files, val_files = files, find_motion_files(eval_dirs)
    else:
        train_files, val_files = split_holdout(files, settings.holdout)
    if settings.shard_by_rank and dist.enabled:
        train_files = shard_files(train_files, dist.rank, dist.world)
    if not train_files:
        raise DataError(f"{', '.join(map(str, data_dirs))}: no training files left after the hold-out")
    clips = load_clips(train_files, settings.fps)
    val = load_clips(val_files[:eval_clips], settings.fps) if dist.is_main else []
    rv = settings.root
    moments = torch.from_numpy(training_moments(clips, rv, bool(settings.random_heading)))
    if settings.shard_by_rank:
        moments = distributed.all_reduce_sum(moments, dist)
    normalizer = Normalizer.from_moments(moments.numpy(), rotation_channels(rv), float(settings.rot_std_floor))
    groups = [
        next(i for i, d in enumerate(map(Path, data_dirs)) if f == d or d in f.parents) for _, f in train_files
    ]  # which --data entry each clip came from
    sampler = CropSampler(
        clips,
        settings.crop,
        settings.batch,
        settings.seed,
        groups,
        list(settings.data_weights) if settings.data_weights else None,
        bool(settings.random_heading),
    )
    say(
        f"tokenizer: {len(clips)} training clips ({sum(c.num_frames for c in clips)} frames at "
        f"{settings.fps:g} fps), {len(val)} held out; preset {settings.preset}, recipe {settings.recipe} "
        f"(loss {settings.loss}, root {rv}), "
        f"{dist.world} process(es) on {dist.device}"
    )

    torch.manual_seed(settings.seed)
    model = FSQAE(PRESETS[settings.preset]).to(dist.device)
    body_model = body_model.to(dist.device)
    opt = torch.optim.AdamW(model.parameters(), lr=settings.lr, betas=(0.9, 0.99), weight_decay=settings.weight_decay)
    start, history, last_eval = 0, [], {}
    resume = _resume_path(out)
    if resume.exists() and not fresh:
        state = torch.load(resume, map_location="cpu", weights_only=True)
        if state.get("settings") != settings.resume_key():
            raise CheckpointError(
                f"{resume}: was written by a run with other settings "
                f"({state.get('settings')}); pass --fresh to start over"
            )
        model.load_state_dict(state["model"])
        opt.load_state_dict(state["optimizer"])
        normalizer = Normalizer.from_dict(state["normalizer"])
        start, history, last_eval = int(state["step"]), list(state["history"]), dict(state.get("eval", {}))
        say(f"tokenizer: resuming {resume} at step {start}")
    net = distributed.wrap(model, dist)

    def info() -> dict:
        return {
            "settings": asdict(settings),
            "data": [str(d) for d in data_dirs],
            "step": step_done,
            "processes": dist.world,
            "history": history,
            "eval": last_eval,
            "train_clips": len(clips),
            "train_files": [c.source for c in clips],
            "heldout_clips": [c.source for c in val],
            "eval_data": [str(d) for d in eval_dirs or []],
        }

    def save() -> None:
        if not dist.is_main:
            return
        atomic_torch_save(
            {
                "model": model.state_dict(),
                "optimizer": opt.state_dict(),
                "step": step_done,
                "settings": settings.resume_key(),
                "history": history,
                "eval": last_eval,
                "normalizer": normalizer.to_dict(),
            },
            resume,
        )
        save_checkpoint(out, model, normalizer, settings.fps, settings.preset, info(), rv)

    bar = None
    if progress and dist.is_main and start < settings.steps:
        from tqdm import tqdm

        bar = tqdm(total=settings.steps, initial=start, desc="train", file=sys.stderr, dynamic_ncols=True)
    step_done = start
    model.train()
    for step in range(start, settings.steps):
        for group in opt.param_groups:
            group["lr"] = lr_at(step, settings.steps, settings.lr)
        target = sampler.batch_at(step, dist.rank, dist.world).to(dist.device)
        recon, _, latents = net(normalizer.normalize(to_model_space(target, rv)), with_latents=True)
        pred = from_model_space(normalizer.denormalize(recon), rv)
        terms = reconstruction_loss(pred, target, body_model, settings.loss, settings.root_vel_weight, settings.fps)
        if settings.latent_weight:
            terms["latent_range"] = settings.latent_weight * latent_range_penalty(latents, settings.latent_bound)
            terms["loss"] = terms["loss"] + terms["latent_range"]
        opt.zero_grad(set_to_none=True)
        terms["loss"].backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), 1.0)
        opt.step()
        loss = float(distributed.all_reduce_mean(terms["loss"].detach(), dist))
        history.append(loss)
        step_done = step + 1
        if bar is not None:
            bar.update(1)
            bar.set_postfix(loss=f"{loss:.4f}")
        if dist.is_main and val and (step_done % settings.eval_every == 0 or step_done == settings.steps):
            last_eval = evaluate(model, normalizer, val, body_model, rv)
            message = f"eval @ {step_done}: " + ", ".join(
                f"{k} {v:.3g}" for k, v in last_eval.items() if isinstance(v, float)
            )
            message += " | windowed: " + ", ".join(f"{k} {v:.3g}" for k, v in last_eval["windowed"].items())
            bar.write(message, file=sys.stderr) if bar is not None else say(message)
        interrupted = stop_after is not None and step_done >= stop_after
        if step_done % settings.ckpt_every == 0 or step_done == settings.steps or interrupted:
            save()
        if interrupted:
            break
    if bar is not None:
        bar.close()
    if start >= settings.steps:
        say(f"tokenizer: {resume} already holds all {settings.steps} steps; rewriting {out}")
        step_done = start
        save()
    distributed.barrier(dist)
    result = {"checkpoint_id": None, "eval": last_eval, "history": history}
    if dist.is_main:
        from motionscope.engine.tokenizer.checkpoint import weights_id

        result["checkpoint_id"] = weights_id(model.config, model.state_dict())
    distributed.teardown(dist)
    return result
