"""Target joints as the fitters see them: SMPL-X ids, a validity mask, the tree around them.

Input joints arrive as ``(T, J, 3)`` with ``joint_ids`` naming the SMPL-X joint of each column
(HumanML3D's 22, the 28 fitting joints, all 55, or a mapped mocap skeleton). NaN marks a
missing joint in a frame. ``FitTargets`` keeps the columns that enter the loss (the
recipe's fitting joints that the input has), a boolean mask, and a NaN-free copy filled by
interpolation over time that only the initialisation reads.

``prepare_targets(..., lowpass_hz=6, fps=fps)`` low-passes the joints over time first
(``lowpass``): noisy joints (from video or markers) are otherwise fitted noise and all.
"""

from __future__ import annotations

from typing import Sequence
from dataclasses import dataclass

import numpy as np
import torch
from scipy.signal import butter, sosfiltfilt

from motionscope.engine.skeleton import BODY_JOINTS_22, FIT_JOINTS_28, NUM_JOINTS, SMPLX_PARENTS

Tensor = torch.Tensor

#: Joints whose rotation the fitters solve: the pelvis (global_orient) and body_pose's 21.
POSED_JOINTS: tuple[int, ...] = BODY_JOINTS_22


class FitInputError(ValueError):
    """Target joints the fitters cannot use (wrong shape, no fitting joint, unknown ids)."""


def ancestors_or_self(joint: int) -> list[int]:
    """The chain from ``joint`` up to the pelvis, ``joint`` first."""
    chain = [joint]
    while SMPLX_PARENTS[chain[-1]] >= 0:
        chain.append(SMPLX_PARENTS[chain[-1]])
    return chain


def descendant_mask(fit_ids: tuple[int, ...], posed: tuple[int, ...] = POSED_JOINTS) -> np.ndarray:
    """(F, P) bool: ``mask[k, j]`` when fitting joint ``fit_ids[k]`` lies strictly below posed
    joint ``posed[j]`` (so rotating j moves k)."""
    out = np.zeros((len(fit_ids), len(posed)), dtype=bool)
    for k, joint in enumerate(fit_ids):
        chain = ancestors_or_self(joint)[1:]
        for j, p in enumerate(posed):
            out[k, j] = p in chain
    return out


def fill_missing(joints: np.ndarray, valid: np.ndarray, joint_ids: Sequence[int] | None = None) -> np.ndarray:
    """Fill missing entries by linear interpolation over time (nearest value past the ends).

    joints (T, J, 3), valid (T, J) bool -> (T, J, 3) with every joint that is valid in at
    least one frame filled; columns never valid stay NaN. With ``joint_ids`` (SMPL-X ids of
    the columns), a joint whose nearest ancestor among the columns is known is filled as that
    ancestor plus its interpolated offset: a bone turns far less than a hand travels.
    """
    out = joints.copy()
    frames = np.arange(joints.shape[0])
    ids = list(joint_ids) if joint_ids is not None else None
    order = np.argsort(ids) if ids is not None else range(joints.shape[1])  # parents first
    for j in order:
        ok = valid[:, j]
        if ok.all() or not ok.any():
            continue
        base = np.zeros_like(joints[:, j])
        if ids is not None:
            up = [a for a in ancestors_or_self(ids[j])[1:] if a in ids]
            if up:
                base = out[:, ids.index(up[0])]  # already filled: parents come first
        rel = joints[:, j] - base
        for c in range(3):
            out[~ok, j, c] = base[~ok, c] + np.interp(frames[~ok], frames[ok], rel[ok, c])
    return out


def lowpass(x: np.ndarray, fps: float, cutoff_hz: float) -> np.ndarray:
    """Zero-phase low-pass over time (axis 0): a 2nd-order Butterworth run forwards and
    backwards, the biomechanics convention for marker and joint trajectories (no lag; 4th-order
    roll-off, -6 dB at ``cutoff_hz``). x (T, ...) NaN-free; returns the same shape. Ends are
    padded by odd reflection, which keeps trends but pins the end samples: the first and last
    few frames keep more of their noise. A clip too short for the default padding uses what
    it has.
    """
    nyquist = fps / 2
    if not (np.isfinite(cutoff_hz) and 0 < cutoff_hz < nyquist):
        raise FitInputError(
            f"low-pass cut-off must be between 0 and half the frame rate "
            f"({nyquist:g} Hz at {fps:g} fps), got {cutoff_hz:g} Hz"
        )
    if x.shape[0] < 2:
        return x.copy()
    sos = butter(2, cutoff_hz / nyquist, output="sos")
    return np.ascontiguousarray(sosfiltfilt(sos, x, axis=0, padlen=min(9, x.shape[0] - 1)))


@dataclass
class FitTargets:
    """The loss-relevant part of the target joints, on the fitting device.

    joints:  (T, F, 3) metres, zeros where missing (use ``mask``).
    mask:    (T, F) bool, True where the joint is observed.
    filled:  (T, F, 3) NaN-free (interpolated over time) for the initialisation.
    fit_ids: (F,) SMPL-X ids of the F columns, a subset of the recipe's fitting joints.
    """

    joints: Tensor
    mask: Tensor
    filled: Tensor
    fit_ids: tuple[int, ...]

    @property
    def num_frames(self) -> int:
        return int(self.joints.shape[0])

    def column(self, joint: int) -> int | None:
        """Column of SMPL-X joint ``joint`` or None when the input lacks it."""
        return self.fit_ids.index(joint) if joint in self.fit_ids else None


def prepare_targets(
    target_joints: np.ndarray,
    joint_ids: Sequence[int],
    mask: np.ndarray | None = None,
    fit_joint_ids: Sequence[int] = FIT_JOINTS_28,
    device: torch.device | str = "cpu",
    dtype: torch.dtype = torch.float32,
    lowpass_hz: float | None = None,
    fps: float | None = None,
) -> FitTargets:
    """Select the fitting joints present in the input, build the mask, fill gaps for init.

    Args:
        target_joints: (T, J, 3) array-like, metres; NaN = missing.
        joint_ids: (J,) SMPL-X ids of the columns.
        mask: optional (T, J) bool, False = ignore (combined with the NaN test).
        fit_joint_ids: which SMPL-X joints enter the loss (default: Table A1's 28).
        lowpass_hz, fps: low-pass the joints over time at this cut-off (``lowpass``); gaps
            are filtered through their interpolation and stay missing.
    """
    joints = np.asarray(target_joints, dtype=np.float64)
    if joints.ndim != 3 or joints.shape[2] != 3:
        raise FitInputError(f"target joints must have shape (T, J, 3), got {joints.shape}")
    ids = [int(i) for i in joint_ids]
    if len(ids) != joints.shape[1]:
        raise FitInputError(f"joint_ids names {len(ids)} joints, the array has {joints.shape[1]}")
    if any(i < 0 or i >= NUM_JOINTS for i in ids) or len(set(ids)) != len(ids):
        raise FitInputError("joint_ids must be distinct SMPL-X joint ids in [0, 55)")
    if joints.shape[0] < 1:
        raise FitInputError("target joints have zero frames")
    valid = np.all(np.isfinite(joints), axis=-1)
    if mask is not None:
        mask = np.asarray(mask, dtype=bool)
        if mask.shape != valid.shape:
            raise FitInputError(f"mask must have shape {valid.shape}, got {mask.shape}")
        valid &= mask
    fit_ids = tuple(j for j in fit_joint_ids if j in ids and valid[:, ids.index(j)].any())
    if 0 not in fit_ids:
        raise FitInputError("the pelvis (joint 0) is never observed; it anchors the fit")
    if len(fit_ids) < 4:
        raise FitInputError(f"only {len(fit_ids)} fitting joints are observed; need at least 4")
    cols = [ids.index(j) for j in fit_ids]
    joints, valid = joints[:, cols], valid[:, cols]
    filled = fill_missing(joints, valid, fit_ids)
    if lowpass_hz is not None:
        filled = lowpass(filled, fps, lowpass_hz)
        joints = filled
    as_t = lambda a: torch.as_tensor(a, dtype=dtype, device=device)
    return FitTargets(
        joints=as_t(np.where(valid[..., None], joints, 0.0)),
        mask=torch.as_tensor(valid, device=device),
        filled=as_t(filled),
        fit_ids=fit_ids,
    )
