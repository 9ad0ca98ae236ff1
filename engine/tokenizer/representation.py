"""What the tokenizer sees: a motion as (T, 85) ``smplx_85`` features, canonicalised and
normalised.

1. ``Motion.to_smplx85`` gives the MotionMillion layout (docs/architecture.md): ``[0:3]``
   global_orient, ``[3:66]`` body_pose, ``[66:72]`` zeros, ``[72:75]`` transl, ``[75:85]`` betas.
   Every file (motions, checkpoints' statistics, token files) keeps this layout.
2. The clip is placed canonically: moved on the ground plane so that its first frame's
   root sits above the origin (``transl[:, x and z] -= transl[0, x and z]``; Y up, height
   kept), then turned about the vertical axis so that the first frame faces +Z
   (``global_orient <- Ry(-heading) global_orient``, ``transl <- Ry(-heading) transl``, with
   heading = atan2(f_x, f_z) of the root's forward axis f = R_root[:, 2]). ``origin`` (3,)
   and ``heading`` (radians) travel with the tokens and ``place`` undoes both exactly, so
   decoding returns the motion where and as it was. (Turning ``transl`` about the origin
   turns the body about a vertical axis through the rest pelvis' offset from the model
   origin, a centimetre or two away; the inverse uses the same axis, so this is exact.)
   ``canonicalize_batch`` does the same to a batch of training crops in one go and can add a
   turn: with ``TrainSettings.random_heading`` every crop is turned to a uniformly random
   heading after it is placed, so the network sees every heading it will meet in a whole
   clip (a person who turns around) or in a window of one.
3. Clips are resampled to the tokenizer's frame rate (``fps`` in the checkpoint): one token
   is one frame at that rate. Rotations are interpolated on SO(3), translation linearly.
4. Root motion (``root``, stored in the checkpoint): how the root enters the network. The
   network always reads and writes 85 channels; only what some of them mean changes.
   - ``"absolute"``: the layout taken literally (the paper's representation as written). The
     decoder has to guess where a walk that has covered metres now is from ~20 frames of
     pose: the error grows with distance.
   - ``"velocity"``: per-frame x/z displacements in the canonical (first-frame) axes, frame
     0 keeping its value (0 after step 2); summed back after decoding. The root rotation
     stays axis-angle in world axes, which flips near pi (a person who has turned around).
   - ``"heading"``: HumanML3D's root, inside the 85 channels. With h_t the root's heading
     (``heading_of``) at frame t: ``[0:3]`` hold the root rotation with its heading taken
     out (``R_y(-h_t) R_t``), ``[66]`` (an always-zero hand-root slot) the heading change
     h_t - h_{t-1} (wrapped to (-pi, pi]; frame 0: h_0), and x/z the displacement in the
     root's own heading frame (``R_y(-h_t) d_t``). Decoding sums the heading changes, so an
     error in one of them turns the rest of the clip: the summed heading drifts.
   - ``"rot6d"`` (the default): the root rotation as a continuous 6D rotation (the first two
     columns of R_t, ``rotations.matrix_to_6d``: ``(c0x, c1x, c0y)`` in ``[0:3]``,
     ``(c1y, c0z, c1z)`` in the hand-root slots ``[66:69]``), *absolute* in the clip's
     canonical frame, so nothing about the orientation is integrated and nothing drifts; no
     flip at pi, because 6D is continuous on SO(3). x/z hold the displacement in that
     frame's own heading frame, ``R_y(-h_t) d_t`` with h_t the heading of R_t (frame 0:
     ``R_y(-h_0) p_0``, 0 after step 2): "a step forward" is the same two numbers whichever
     way the body faces, so a random heading changes only the 6D channels. Decoding turns
     the 6D back into a rotation (Gram-Schmidt), reads the heading from it, turns the
     displacements back with it and sums them. y stays the absolute height. The heading of
     a root whose forward axis points straight up or down is ill-defined; procedural
     motion (a cartwheel turns about the forward axis) and CMU's takes do not go there for
     more than a frame or two.
   Body joints stay axis-angle in every mode: their rotations stay far from pi.
5. ``Normalizer``: per-channel (x - mean) / std with statistics of the training set (in
   model space), stored in the checkpoint. Channels that never vary (the hand-root zeros,
   constant betas) get std 1 so that they are left as offsets, not blown up. Rotation
   channels (``rotation_channels``) get a floor on their std (``TrainSettings.rot_std_floor``,
   radians or 6D units): procedural knees and elbows barely rotate off their main axis (std
   0.005-0.03 rad), and with the old floor of 1e-4 a real take's off-axis rotation landed
   57 standard deviations out, far outside anything the network had seen.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TypeVar, cast

import numpy as np
import torch

from motionscope.engine.motion import SMPLX85_DIM, SMPLX85_SLICES, Motion
from motionscope.engine.rotations import (
    axis_angle_to_matrix,
    matrix_to_6d,
    matrix_to_axis_angle,
    rotation_6d_to_matrix,
)

GROUND_AXES = (0, 2)  # x and z: Y is up
TRANSL = SMPLX85_SLICES["transl"]
#: A channel whose std is below this never varies: it gets std 1 (left as an offset).
MIN_STD = 1e-4
ROOT_MODES = ("rot6d", "velocity", "heading", "absolute")

Features = TypeVar("Features", np.ndarray, torch.Tensor)


def _yaw(angle: torch.Tensor) -> torch.Tensor:
    """(...,) radians -> (..., 3, 3) rotations about +Y (batched, differentiable)."""
    c, s = torch.cos(angle), torch.sin(angle)
    o, i = torch.zeros_like(angle), torch.ones_like(angle)
    return torch.stack([c, o, s, o, i, o, -s, o, c], dim=-1).reshape(*angle.shape, 3, 3)


def _heading(rotmats: torch.Tensor) -> torch.Tensor:
    """(..., 3, 3) root rotations -> (...,) heading, radians: yaw of the forward (+Z) axis."""
    return torch.atan2(rotmats[..., 0, 2], rotmats[..., 2, 2])


def heading_of(global_orient: np.ndarray) -> float:
    """Heading (radians) of one (3,) root rotation (``_heading``)."""
    with torch.no_grad():
        return float(_heading(axis_angle_to_matrix(torch.from_numpy(np.asarray(global_orient, np.float64)))))


def turn_features(features: torch.Tensor, angle: torch.Tensor) -> torch.Tensor:
    """(..., T, 85) smplx_85 features turned by ``angle`` (...,) radians about the world Y
    axis through the origin: root orientation and transl (float64 inside, dtype kept)."""
    q = _yaw(angle.to(torch.float64))[..., None, :, :]  # (..., 1, 3, 3): one turn per sequence
    out = features.clone()
    root = axis_angle_to_matrix(features[..., 0:3].to(torch.float64))
    out[..., 0:3] = matrix_to_axis_angle(q @ root).to(features.dtype)
    out[..., TRANSL] = (q @ features[..., TRANSL].to(torch.float64)[..., None])[..., 0].to(features.dtype)
    return out


def canonicalize_batch(
    features: torch.Tensor, turn: torch.Tensor | None = None
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """(B, T, 85) sequences -> (canonical features, origins (B, 3), headings (B,)): each placed
    at its own first frame (step 2), then turned by ``turn`` (B,) radians if given."""
    origin = torch.zeros(features.shape[0], 3, dtype=features.dtype, device=features.device)
    origin[:, list(GROUND_AXES)] = features[:, 0, TRANSL][:, list(GROUND_AXES)]
    moved = features.clone()
    moved[..., TRANSL] = moved[..., TRANSL] - origin[:, None]
    heading = _heading(axis_angle_to_matrix(features[:, 0, 0:3].to(torch.float64)))
    angle = -heading if turn is None else turn.to(torch.float64) - heading
    return turn_features(moved, angle), origin, heading.to(features.dtype)


def _turn(feats: np.ndarray, angle: float) -> np.ndarray:
    """Turn (T, 85) numpy features by ``angle`` about the world Y axis (``turn_features``)."""
    with torch.no_grad():
        out = turn_features(torch.from_numpy(np.asarray(feats, np.float32)), torch.tensor(float(angle)))
    return out.numpy()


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


def _turn_ground(dx: torch.Tensor, dz: torch.Tensor, angle: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(x, z) turned by ``angle`` about +Y, as ``_yaw`` turns a vector."""
    c, s = torch.cos(angle), torch.sin(angle)
    return c * dx + s * dz, -s * dx + c * dz


def _check_root(root: str) -> None:
    if root not in ROOT_MODES:
        raise ValueError(f"unknown root mode {root!r}; choose one of {', '.join(ROOT_MODES)}")


HAND_ROOT = SMPLX85_SLICES["hand_root_zeros"].start  # 66: always zero in smplx_85
HEADING_CHANNEL = HAND_ROOT  # "heading": the heading change
ROT6D_SECOND = slice(HAND_ROOT, HAND_ROOT + 3)  # "rot6d": the last three 6D numbers
GROUND_COLUMNS = (TRANSL.start + GROUND_AXES[0], TRANSL.start + GROUND_AXES[1])  # transl x, z


def rotation_channels(root: str) -> list[int]:
    """Model-space channels that hold rotations (axis-angle radians or 6D components)."""
    _check_root(root)
    extra = list(range(ROT6D_SECOND.start, ROT6D_SECOND.stop)) if root == "rot6d" else []
    return list(range(0, SMPLX85_SLICES["body_pose"].stop)) + extra


def _as_tensor(features: np.ndarray | torch.Tensor) -> tuple[torch.Tensor, bool]:
    """``features`` as a tensor, and whether they came as numpy (to hand numpy back)."""
    if isinstance(features, torch.Tensor):
        return features, False
    return torch.as_tensor(np.asarray(features)), True


def _displacements(f: torch.Tensor, column: int) -> torch.Tensor:
    """Per-frame change of one transl column; frame 0 keeps its value."""
    return torch.cat([f[..., :1, column], f[..., 1:, column] - f[..., :-1, column]], dim=-1)


def to_model_space(features: Features, root: str = "rot6d") -> Features:
    """(..., T, 85) canonical features (numpy or torch) -> what the network sees (step 4)."""
    _check_root(root)
    if root == "absolute":
        return features
    f, is_np = _as_tensor(features)
    x, z = GROUND_COLUMNS
    dx, dz = _displacements(f, x), _displacements(f, z)
    out = f.clone()
    if root in ("heading", "rot6d"):
        rot = axis_angle_to_matrix(f[..., 0:3].to(torch.float64))
        h = _heading(rot)
        if root == "heading":
            dh = torch.remainder(h[..., 1:] - h[..., :-1] + math.pi, 2 * math.pi) - math.pi
            out[..., 0:3] = matrix_to_axis_angle(_yaw(-h) @ rot).to(f.dtype)
            out[..., HEADING_CHANNEL] = torch.cat([h[..., :1], dh], dim=-1).to(f.dtype)
        else:
            d6 = matrix_to_6d(rot).to(f.dtype)
            out[..., 0:3], out[..., ROT6D_SECOND] = d6[..., :3], d6[..., 3:]
        dx, dz = _turn_ground(dx, dz, -h.to(f.dtype))
    out[..., x], out[..., z] = dx, dz
    return cast(Features, out.numpy() if is_np else out)


#: Root modes whose ``frame_steps`` are per-frame (frame t needs only frame t's channels).
FRAME_LOCAL_ROOTS = ("rot6d", "velocity", "absolute")


def frame_steps(features: Features, root: str = "rot6d") -> Features:
    """First half of ``from_model_space``: canonical features whose transl x/z still hold the
    per-frame ground displacement in world (canonical) axes, not yet summed. For the
    ``FRAME_LOCAL_ROOTS`` every output frame depends on its own input frame only, so a live
    edit recomputes just the frames it changed (``live.py``)."""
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
    elif root == "rot6d":
        d6 = torch.cat([f[..., 0:3], f[..., ROT6D_SECOND]], dim=-1).to(torch.float64)
        rot = rotation_6d_to_matrix(d6)
        out[..., 0:3] = matrix_to_axis_angle(rot).to(f.dtype)
        out[..., ROT6D_SECOND] = 0.0
        dx, dz = _turn_ground(dx, dz, _heading(rot).to(f.dtype))
    out[..., x], out[..., z] = dx, dz
    return cast(Features, out.numpy() if is_np else out)


def sum_steps(steps: Features, root: str = "rot6d") -> Features:
    """Second half of ``from_model_space``: the ground displacements of ``frame_steps`` summed
    into positions (a new array / tensor; nothing to do for ``absolute``)."""
    _check_root(root)
    if root == "absolute":
        return steps
    f, is_np = _as_tensor(steps)
    x, z = GROUND_COLUMNS
    out = f.clone()
    out[..., x], out[..., z] = torch.cumsum(f[..., x], dim=-1), torch.cumsum(f[..., z], dim=-1)
    return cast(Features, out.numpy() if is_np else out)


def from_model_space(features: Features, root: str = "rot6d") -> Features:
    """Inverse of ``to_model_space`` (differentiable for tensors)."""
    return sum_steps(frame_steps(features, root), root)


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
    def from_moments(
        cls, moments: np.ndarray, rotation_channels: list[int] | None = None, rot_std_floor: float = MIN_STD
    ) -> "Normalizer":
        """Statistics from ``moments``. Channels that never vary get std 1; the
        ``rotation_channels`` that do vary get a std of at least ``rot_std_floor`` (step 5)."""
        n, s, ss = np.asarray(moments, np.float64)
        if n[0] < 1:
            raise ValueError("cannot compute normalisation statistics from zero frames")
        mean = s / n
        std = np.sqrt(np.maximum(ss / n - mean * mean, 0.0))
        if rotation_channels:
            rot = np.zeros(std.shape, bool)
            rot[rotation_channels] = True
            std = np.where(rot & (std >= MIN_STD), np.maximum(std, rot_std_floor), std)
        std = np.where(std < MIN_STD, 1.0, std)
        return cls(mean.astype(np.float32), std.astype(np.float32))

    @classmethod
    def fit(
        cls, clips: list[np.ndarray], rotation_channels: list[int] | None = None, rot_std_floor: float = MIN_STD
    ) -> "Normalizer":
        """Statistics over all frames of ``clips`` (each (T, 85)), in float64."""
        return cls.from_moments(cls.moments(clips), rotation_channels, rot_std_floor)

    @classmethod
    def identity(cls, dim: int = SMPLX85_DIM) -> "Normalizer":
        return cls(np.zeros(dim, np.float32), np.ones(dim, np.float32))

    def normalize(self, x: Features) -> Features:
        """numpy array or tensor (..., 85) -> same type, normalised."""
        mean, std = self._like(x)
        return (x - mean) / std

    def denormalize(self, x: Features) -> Features:
        mean, std = self._like(x)
        return x * std + mean

    def _like(self, x: np.ndarray | torch.Tensor) -> tuple:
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
