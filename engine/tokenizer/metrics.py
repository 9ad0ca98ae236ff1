"""The reconstruction metrics of Table A2, plus codebook usage and perplexity.

A reference clip and its reconstruction (decode(encode(clip))) are compared after forward
kinematics through the same body model, over the 22 body joints (SMPL-X ids 0-21; hands,
jaw and eyes are not modelled by the 85 channels). Every number is a mean over all frames
of all evaluated clips pooled together (long clips weigh more), and over joints:

- ``local_rot_deg``: geodesic angle (degrees) between the reference and reconstructed
  *local* rotation (relative to the parent) of body joints 1-21.
- ``local_pos_cm``: distance (cm) between root-relative joint positions
  (joint minus pelvis) of joints 1-21.
- ``global_rot_deg``: geodesic angle (degrees) between the *world* rotations of joints 0-21
  (the chain's accumulated rotation, root orientation included).
- ``global_pos_cm``: distance (cm) between world joint positions of joints 0-21.
- ``vel_cm_s``: distance (cm/s) between world joint velocities of joints 0-21, velocities by
  forward difference x fps (T-1 per clip).
- ``codebook_usage``: fraction of the codebook (15,360 ids for the paper's levels) used at
  least once over the evaluated frames (``codes_used`` gives the count).
- ``perplexity``: exp of the entropy (nats) of the empirical id distribution over the
  evaluated frames: the effective number of codes in use.

The paper does not spell out its definitions; these are the usual ones for each name.
``evaluation.py`` runs them under two protocols: whole clips, and 64-frame windows each put
back at its true start position and heading.
"""

from __future__ import annotations

import math

import numpy as np
import torch

from typing import TYPE_CHECKING

from motionscope.engine.rotations import geodesic_angle
from motionscope.engine.tokenizer.losses import _kinematics

if TYPE_CHECKING:
    from motionscope.engine.body_model import BodyModel

BODY = slice(0, 22)
#: Table A2's five errors.
ERROR_KEYS = ("local_rot_deg", "local_pos_cm", "global_rot_deg", "global_pos_cm", "vel_cm_s")
METRIC_KEYS = (*ERROR_KEYS, "codebook_usage", "perplexity")


class ReconstructionMeter:
    """Accumulates per-frame errors over clips; ``result()`` gives the pooled means."""

    def __init__(self, codebook_size: int):
        self.codebook_size = int(codebook_size)
        self.sums = dict(local_rot=0.0, local_pos=0.0, global_rot=0.0, global_pos=0.0, vel=0.0)
        self.counts = dict(local_rot=0, local_pos=0, global_rot=0, global_pos=0, vel=0)
        self.histogram = np.zeros(self.codebook_size, np.int64)

    @torch.no_grad()
    def add(
        self,
        target: np.ndarray | torch.Tensor,
        recon: np.ndarray | torch.Tensor,
        fps: float,
        body_model: BodyModel,
        ids: np.ndarray | torch.Tensor | None = None,
    ) -> None:
        """One clip: (T, 85) de-normalised features of the reference and reconstruction, and
        optionally its (T,) token ids."""
        tgt = torch.as_tensor(np.asarray(target), dtype=torch.float32)[None]
        rec = torch.as_tensor(np.asarray(recon), dtype=torch.float32)[None]
        t_rot, t_j, t_glob = _kinematics(tgt, body_model)
        r_rot, r_j, r_glob = _kinematics(rec, body_model)
        t_glob, r_glob = t_glob[:, BODY], r_glob[:, BODY]
        t_j, r_j = t_j[:, BODY].double(), r_j[:, BODY].double()
        local_rot = torch.rad2deg(geodesic_angle(t_rot[:, 1:].double(), r_rot[:, 1:].double()))
        global_rot = torch.rad2deg(geodesic_angle(t_glob.double(), r_glob.double()))
        local_pos = 100 * ((t_j[:, 1:] - t_j[:, :1]) - (r_j[:, 1:] - r_j[:, :1])).norm(dim=-1)
        global_pos = 100 * (t_j - r_j).norm(dim=-1)
        self._acc("local_rot", local_rot)
        self._acc("global_rot", global_rot)
        self._acc("local_pos", local_pos)
        self._acc("global_pos", global_pos)
        if t_j.shape[0] > 1:
            vel = 100 * fps * (t_j.diff(dim=0) - r_j.diff(dim=0)).norm(dim=-1)
            self._acc("vel", vel)
        if ids is not None:
            ids = np.asarray(ids, np.int64).reshape(-1)
            self.histogram += np.bincount(ids, minlength=self.codebook_size)

    def _acc(self, key: str, values: torch.Tensor) -> None:
        self.sums[key] += float(values.sum())
        self.counts[key] += int(values.numel())

    def result(self) -> dict[str, float]:
        mean = lambda k: self.sums[k] / self.counts[k] if self.counts[k] else float("nan")
        total = int(self.histogram.sum())
        if total:
            p = self.histogram[self.histogram > 0] / total
            perplexity = float(math.exp(-(p * np.log(p)).sum()))
            usage = float((self.histogram > 0).sum() / self.codebook_size)
        else:
            perplexity = usage = float("nan")
        return {
            "local_rot_deg": mean("local_rot"),
            "local_pos_cm": mean("local_pos"),
            "global_rot_deg": mean("global_rot"),
            "global_pos_cm": mean("global_pos"),
            "vel_cm_s": mean("vel"),
            "codebook_usage": usage,
            "perplexity": perplexity,
            "codes_used": int((self.histogram > 0).sum()),
            "frames": total,
        }
