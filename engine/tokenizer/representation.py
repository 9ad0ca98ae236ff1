"""What the tokenizer sees: a motion as (T, 85) ``smplx_85`` features, canonicalised and
normalised.

1. ``Motion.to_smplx85`` gives the MotionMillion layout (DESIGN.md): ``[0:3]`` global_orient,
   ``[3:66]`` body_pose, ``[66:72]`` zeros, ``[72:75]`` transl, ``[75:85]`` betas.
2. The clip is placed canonically: moved on the ground plane so that its first frame's
   root sits above the origin (``transl[:, x and z] -= transl[0, x and z]``; Y up, height
   kept), then turned about the vertical axis so that the first frame faces +Z
   (``global_orient <- Ry(-heading) global_orient``, ``transl <- Ry(-heading) transl``, with
   heading = atan2(f_x, f_z) of the root's forward axis f = R_root[:, 2]). ``origin`` (3,)
   and ``heading`` (radians) travel with the tokens and ``place`` undoes both exactly, so
   decoding returns the motion where and as it was. (Turning ``transl`` about the origin
   turns the body about a vertical axis through the rest pelvis' offset from the model
   origin, a centimetre or two away; the inverse uses the same axis, so this is exact.)
3. Clips are resampled to the tokenizer's frame rate (``fps`` in the checkpoint): one token
   is one frame at that rate. Rotations are interpolated on SO(3), translation linearly.
4. Root motion (``root``, stored in the checkpoint): how the root enters the network; the
   85 channels and their order never change.
   - ``"absolute"``: the layout taken literally. The decoder has to guess where a walk that
     has covered metres now is from ~20 frames of pose: the error grows with distance.
   - ``"velocity"`` (the default): per-frame x/z displacements in the canonical
     (first-frame) axes, frame 0 keeping its value (0 after step 2); summed back after
     decoding.
   - ``"heading"``: HumanML3D's root, inside the 85 channels. With h_t the root's heading
     (``heading_of``) at frame t: ``[0:3]`` hold the root rotation with its heading taken
     out (``R_y(-h_t) R_t``: tilt and roll, near the identity for an upright body, far
     from axis-angle's flip at pi), ``[66]`` (an always-zero hand-root slot) holds the
     heading change h_t - h_{t-1} (wrapped to (-pi, pi]; frame 0: h_0), and x/z the
     displacement in the root's own heading frame (``R_y(-h_t) d_t``: "one step forward"
     is the same number whichever way the person faces). Decoding sums the heading
     changes, turns rotations and displacements back and sums those. A person who turns
     around (CMU 01_01) would otherwise need world-axis rotations near pi, where the
     network's axis-angle outputs flip. At demo scale (3,000 steps, procedural + 3 CMU
     clips) it did *not* help: the summed heading misses the rare fast turns, and the
     held-out errors came out higher than with ``velocity`` (README, tokenizer section).
5. ``Normalizer``: per-channel (x - mean) / std with statistics of the training set, stored
   in the checkpoint. Channels that never vary (the hand-root zeros, constant betas) get
   std 1 so that they are left as offsets, not blown up.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

from motionscope.engine.motion import SMPLX85_DIM, SMPLX85_SLICES, Motion
from motionscope.engine.rotations import axis_angle_to_matrix, matrix_to_axis_angle

GROUND_AXES = (0, 2)  # x and z: Y is up
TRANSL = SMPLX85_SLICES["transl"]
MIN_STD = 1e-4


def _yaw_matrix(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _turn(feats: np.ndarray, angle: float) -> np.ndarray:
    """Turn (T, 85) features by ``angle`` about the world Y axis (root orientation and transl)."""
    q = _yaw_matrix(angle)
    out = np.array(feats, dtype=np.float32, copy=True)
    with torch.no_grad():
        root = axis_angle_to_matrix(torch.from_numpy(np.asarray(feats[:, 0:3], np.float64)))
        out[:, 0:3] = matrix_to_axis_angle(torch.from_numpy(q) @ root).numpy()
    out[:, TRANSL] = np.asarray(feats[:, TRANSL], np.float64) @ q.T
    return out


def _heading(rotmats: torch.Tensor) -> torch.Tensor:
    """(..., 3, 3) root rotations -> (...,) heading, radians: yaw of the forward (+Z) axis."""
    return torch.atan2(rotmats[..., 0, 2], rotmats[..., 2, 2])


def heading_of(global_orient: np.ndarray) -> float:
    """Heading (radians) of one (3,) root rotation (``_heading``)."""
    with torch.no_grad():
        return float(_heading(axis_angle_to_matrix(torch.from_numpy(np.asarray(global_orient, np.float64)))))


def canonicalize(features: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """(T, 85) smplx_85 -> (canonical features, origin (3,), heading) (step 2)."""
    feats = np.array(features, dtype=np.float32, copy=True)
    origin = np.zeros(3, np.float32)
    origin[list(GROUND_AXES)] = feats[0, TRANSL][list(GROUND_AXES)]
    feats[:, TRANSL] -= origin
    heading = heading_of(feats[0, 0:3])
    return _turn(feats, -heading), origin, heading


def place(features: np.ndarray, origin: np.ndarray | None = None, heading: float = 0.0) -> np.ndarray:
    """Inverse of ``canonicalize``: turn by ``heading``, then add ``origin`` to transl."""
    feats = _turn(features, heading) if heading else np.array(features, dtype=np.float32, copy=True)
    if origin is not None:
        feats[:, TRANSL] += np.asarray(origin, np.float32)
    return feats


def canonical_features(motion: Motion) -> tuple[np.ndarray, np.ndarray, float]:
    """Motion -> ((T, 85) float32 canonical features, origin (3,), heading (radians))."""
    return canonicalize(motion.to_smplx85())


ROOT_MODES = ("velocity", "heading", "absolute")


def _yaw(angle: torch.Tensor) -> torch.Tensor:
    """(...,) radians -> (..., 3, 3) rotations about +Y (``_yaw_matrix``, batched, differentiable)."""
    c, s = torch.cos(angle), torch.sin(angle)
    o, i = torch.zeros_like(angle), torch.ones_like(angle)
    return torch.stack([c, o, s, o, i, o, -s, o, c], dim=-1).reshape(*angle.shape, 3, 3)


def _turn_ground(dx: torch.Tensor, dz: torch.Tensor, angle: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(x, z) turned by ``angle`` about +Y, as ``_yaw_matrix`` turns a vector."""
    c, s = torch.cos(angle), torch.sin(angle)
    return c * dx + s * dz, -s * dx + c * dz


def _check_root(root: str) -> None:
    if root not in ROOT_MODES:
        raise ValueError(f"unknown root mode {root!r}; choose one of {', '.join(ROOT_MODES)}")


HEADING_CHANNEL = SMPLX85_SLICES["hand_root_zeros"].start  # 66: the heading change ("heading")
GROUND_COLUMNS = (TRANSL.start + GROUND_AXES[0], TRANSL.start + GROUND_AXES[1])  # transl x, z


def _as_tensor(features) -> tuple[torch.Tensor, bool]:
    """``features`` as a tensor, and whether they came as numpy (to hand numpy back)."""
    is_np = not isinstance(features, torch.Tensor)
    return (torch.as_tensor(np.asarray(features)) if is_np else features), is_np


def to_model_space(features, root: str = "velocity"):
    """(..., T, 85) canonical features (numpy or torch) -> what the network sees (step 4)."""
    _check_root(root)
    if root == "absolute":
        return features
    f, is_np = _as_tensor(features)
    x, z = GROUND_COLUMNS
    dx = torch.cat([f[..., :1, x], f[..., 1:, x] - f[..., :-1, x]], dim=-1)
    dz = torch.cat([f[..., :1, z], f[..., 1:, z] - f[..., :-1, z]], dim=-1)
    out = f.clone()
    if root == "heading":
        rot = axis_angle_to_matrix(f[..., 0:3].to(torch.float64))
        h = _heading(rot)
        dh = torch.cat([h[..., :1], torch.remainder(h[..., 1:] - h[..., :-1] + math.pi, 2 * math.pi) - math.pi], dim=-1)
        out[..., 0:3] = matrix_to_axis_angle(_yaw(-h) @ rot).to(f.dtype)
        out[..., HEADING_CHANNEL] = dh.to(f.dtype)
        dx, dz = _turn_ground(dx, dz, -h.to(f.dtype))
    out[..., x], out[..., z] = dx, dz
    return out.numpy() if is_np else out


def from_model_space(features, root: str = "velocity"):
    """Inverse of ``to_model_space`` (differentiable for tensors)."""
    _check_root(root)
    if root == "absolute":
        return features
    f, is_np = _as_tensor(features)
    x, z = GROUND_COLUMNS
    dx, dz = f[..., x], f[..., z]
    out = f.clone()
    if root == "heading":
        h = torch.cumsum(f[..., HEADING_CHANNEL].to(torch.float64), dim=-1)
        tilt = axis_angle_to_matrix(f[..., 0:3].to(torch.float64))
        out[..., 0:3] = matrix_to_axis_angle(_yaw(h) @ tilt).to(f.dtype)
        out[..., HEADING_CHANNEL] = 0.0
        dx, dz = _turn_ground(dx, dz, h.to(f.dtype))
    out[..., x], out[..., z] = torch.cumsum(dx, dim=-1), torch.cumsum(dz, dim=-1)
    return out.numpy() if is_np else out


def features_to_motion(
    features: np.ndarray, fps: float, origin: np.ndarray | None = None, heading: float = 0.0, meta: dict | None = None
) -> Motion:
    """(T, 85) canonical features -> Motion placed back by ``origin`` (3,) and ``heading``."""
    return Motion.from_smplx85(place(features, origin, heading), fps=fps, meta=meta)


def resample_features(features: np.ndarray, fps_in: float, fps_out: float) -> np.ndarray:
    """(T, 85) smplx_85 features at ``fps_in`` -> (T', 85) at ``fps_out`` covering the same time
    span (T' = round((T - 1) * fps_out / fps_in) + 1). Rotations (global_orient, body_pose)
    are interpolated along the geodesic between neighbouring frames; other channels linearly."""
    features = np.asarray(features, np.float32)
    t_in = features.shape[0]
    if abs(fps_in - fps_out) < 1e-6 * fps_out or t_in == 1:
        return features.copy()
    t_out = int(round((t_in - 1) * fps_out / fps_in)) + 1
    pos = np.arange(t_out) * (fps_in / fps_out)
    lo = np.clip(np.floor(pos).astype(np.int64), 0, t_in - 1)
    hi = np.clip(lo + 1, 0, t_in - 1)
    w = (pos - lo).astype(np.float32)
    out = features[lo] * (1 - w)[:, None] + features[hi] * w[:, None]
    n_rot = 22  # global_orient + 21 body joints, the first 66 channels
    with torch.no_grad():
        r0 = axis_angle_to_matrix(torch.from_numpy(features[lo, : n_rot * 3].reshape(-1, n_rot, 3)))
        r1 = axis_angle_to_matrix(torch.from_numpy(features[hi, : n_rot * 3].reshape(-1, n_rot, 3)))
        step = matrix_to_axis_angle(r0.transpose(-1, -2) @ r1) * torch.from_numpy(w)[:, None, None]
        rot = matrix_to_axis_angle(r0 @ axis_angle_to_matrix(step))
    out[:, : n_rot * 3] = rot.reshape(t_out, -1).numpy()
    return out.astype(np.float32)


@dataclass
class Normalizer:
    """Per-channel affine normalisation of (..., 85) features. ``mean``, ``std``: (85,)."""

    mean: np.ndarray
    std: np.ndarray

    @staticmethod
    def moments(clips: list[np.ndarray]) -> np.ndarray:
        """(3, 85) float64: frame count, sum and sum of squares over all frames of ``clips``
        (each (T, 85)); moments from several processes add up."""
        out = np.zeros((3, SMPLX85_DIM), np.float64)
        for c in clips:
            c = np.asarray(c, np.float64)
            out += (np.full(c.shape[1], c.shape[0]), c.sum(0), (c * c).sum(0))
        return out

    @classmethod
    def from_moments(cls, moments: np.ndarray) -> "Normalizer":
        n, s, ss = np.asarray(moments, np.float64)
        if n[0] < 1:
            raise ValueError("cannot compute normalisation statistics from zero frames")
        mean = s / n
        std = np.sqrt(np.maximum(ss / n - mean * mean, 0.0))
        std = np.where(std < MIN_STD, 1.0, std)
        return cls(mean.astype(np.float32), std.astype(np.float32))

    @classmethod
    def fit(cls, clips: list[np.ndarray]) -> "Normalizer":
        """Statistics over all frames of ``clips`` (each (T, 85)), in float64."""
        return cls.from_moments(cls.moments(clips))

    @classmethod
    def identity(cls, dim: int = SMPLX85_DIM) -> "Normalizer":
        return cls(np.zeros(dim, np.float32), np.ones(dim, np.float32))

    def normalize(self, x):
        """numpy array or tensor (..., 85) -> same type, normalised."""
        mean, std = self._like(x)
        return (x - mean) / std

    def denormalize(self, x):
        mean, std = self._like(x)
        return x * std + mean

    def _like(self, x):
        if isinstance(x, torch.Tensor):
            return (
                torch.as_tensor(self.mean, dtype=x.dtype, device=x.device),
                torch.as_tensor(self.std, dtype=x.dtype, device=x.device),
            )
        return self.mean, self.std

    def to_dict(self) -> dict:
        return {"mean": torch.from_numpy(self.mean.copy()), "std": torch.from_numpy(self.std.copy())}

    @classmethod
    def from_dict(cls, d: dict) -> "Normalizer":
        return cls(np.asarray(d["mean"], np.float32), np.asarray(d["std"], np.float32))
