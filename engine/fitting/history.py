"""Fit histories for the viewer's fit debugger: what the optimiser predicted, iteration by
iteration, and how wrong each joint was in each frame.

File format (``<output stem>.history.npz`` beside the fit result, numpy npz, no pickles):

=============  ===================  ==========================================================
key            shape, dtype         meaning
=============  ===================  ==========================================================
format         () str               ``"motionscope-fit-history"``
version        () int               1
recipe         () str               recipe name (``default`` / ``paper``)
fps            () float             frames per second of the sequence
stride         () int               iterations between records
iterations     (R,) int32           iteration of each record; 0 = the initialisation, the
                                    last record is always the final state
joint_ids      (F,) int32           SMPL-X ids of the fitting joints (columns below)
target         (T, F, 3) float32    target joints, metres, NaN where missing
joints         (R, T, F, 3) float32 predicted fitting joints at each record, metres
error          (R, T, F) float32    Euclidean error per frame and joint, metres, NaN = missing
loss_names     (L,) str             names of the recipe's loss terms (``total`` first)
losses         (R, L) float64       their values at each record
mpjpe          (R,) float64         mean joint error at each record, metres
=============  ===================  ==========================================================

Memory is bounded: one record costs ``T * F * 16`` bytes (float32 joints and errors). For
600 frames x 28 joints that is 268,800 bytes, so all 300 iterations of the paper recipe
would take 80.9 MB. The stride is chosen as the smallest that keeps the history under
``max_bytes`` (default 16 MiB): for 600 frames x 300 iterations that is stride 5, 61 records,
16.4 MB (15.6 MiB); the default recipe's <= 10 iterations are all kept (stride 1, 11 records,
3.0 MB). A sequence so long that two records exceed the budget keeps just the first and the
last (``choose_stride``).
"""

from __future__ import annotations

from typing import Any
import os
from dataclasses import dataclass, field

import numpy as np

from motionscope.engine.io._atomic import atomic_output
from motionscope.engine.io.tagged_npz import read_tagged_npz

FORMAT = "motionscope-fit-history"
VERSION = 1
DEFAULT_MAX_BYTES = 16 * 1024 * 1024


def record_bytes(num_frames: int, num_joints: int) -> int:
    """Bytes of one record: float32 joints (T, F, 3) and errors (T, F)."""
    return num_frames * num_joints * 16


def num_records(iterations: int, stride: int) -> int:
    """Records kept with ``stride``: iteration 0, every stride-th, and the final one."""
    return iterations // stride + 1 + (1 if iterations % stride else 0)


def choose_stride(iterations: int, num_frames: int, num_joints: int, max_bytes: int = DEFAULT_MAX_BYTES) -> int:
    """Smallest stride whose records fit in ``max_bytes`` (at least 1; at most ``iterations``,
    which keeps only the initial and final states)."""
    per = record_bytes(num_frames, num_joints)
    for stride in range(1, max(iterations, 1) + 1):
        if num_records(iterations, stride) * per <= max_bytes:
            return stride
    return max(iterations, 1)


@dataclass
class FitHistory:
    """Collects records during a fit. Create it with the recipe's iteration budget; the
    fitter calls ``maybe_record`` every iteration and ``finish`` at the end."""

    num_frames: int
    joint_ids: tuple[int, ...]
    max_iterations: int
    fps: float
    recipe: str = ""
    stride: int | None = None
    max_bytes: int = DEFAULT_MAX_BYTES
    target: np.ndarray | None = None
    iterations: list[int] = field(default_factory=list)
    joints: list[np.ndarray] = field(default_factory=list)
    error: list[np.ndarray] = field(default_factory=list)
    losses: list[dict[str, float]] = field(default_factory=list)

    def __post_init__(self) -> None:
        if self.stride is None:
            self.stride = choose_stride(self.max_iterations, self.num_frames, len(self.joint_ids), self.max_bytes)
        self._pending: tuple | None = None

    def wants(self, iteration: int) -> bool:
        return iteration % self.stride == 0

    def maybe_record(self, iteration: int, joints: Any, error: Any, losses: dict[str, float]) -> None:
        """Record when ``iteration`` is on the stride; otherwise remember it as the latest
        state, so ``finish`` can add the final one. joints (T, F, 3), error (T, F) metres."""
        entry = (iteration, joints, error, losses)
        if self.wants(iteration):
            self._append(*entry)
            self._pending = None
        else:
            self._pending = entry

    def finish(self) -> None:
        if self._pending is not None:
            self._append(*self._pending)
            self._pending = None

    def _append(self, iteration: int, joints: Any, error: Any, losses: dict[str, float]) -> None:
        self.iterations.append(int(iteration))
        self.joints.append(np.asarray(_numpy(joints), dtype=np.float32))
        self.error.append(np.asarray(_numpy(error), dtype=np.float32))
        self.losses.append({k: float(v) for k, v in losses.items()})

    @property
    def nbytes(self) -> int:
        return sum(a.nbytes for a in self.joints) + sum(a.nbytes for a in self.error)

    def arrays(self) -> dict[str, np.ndarray]:
        """The npz content described in the module docstring."""
        names = list(self.losses[0]) if self.losses else []
        err = np.stack(self.error) if self.error else np.zeros((0, self.num_frames, len(self.joint_ids)), np.float32)
        return {
            "format": np.asarray(FORMAT),
            "version": np.asarray(VERSION),
            "recipe": np.asarray(self.recipe),
            "fps": np.asarray(float(self.fps)),
            "stride": np.asarray(int(self.stride)),
            "iterations": np.asarray(self.iterations, dtype=np.int32),
            "joint_ids": np.asarray(self.joint_ids, dtype=np.int32),
            "target": np.asarray(self.target, dtype=np.float32),
            "joints": np.stack(self.joints) if self.joints else np.zeros((0,) + err.shape[1:] + (3,), np.float32),
            "error": err,
            "loss_names": np.asarray(names, dtype=str),
            "losses": np.asarray([[d[n] for n in names] for d in self.losses], dtype=np.float64).reshape(
                len(self.losses), len(names)
            ),
            "mpjpe": np.asarray([np.nanmean(e) for e in self.error], dtype=np.float64),
        }

    def save(self, path: str | os.PathLike) -> None:
        """Write atomically and with the user's umask (``engine.io.atomic_output``)."""
        with atomic_output(path) as handle:
            np.savez_compressed(handle, **self.arrays())  # type: ignore[arg-type]  # as in npz_formats


class HistoryFormatError(ValueError):
    """A file that is not a readable motionscope fit history."""


def load_history(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """Read a history file back as a dict of arrays (see the module docstring), validated."""
    path = os.fspath(path)
    data = read_tagged_npz(path, FORMAT, VERSION, HistoryFormatError, "fit history")
    missing = [k for k in ("error", "joints", "target", "iterations", "joint_ids") if k not in data]
    if missing:
        raise HistoryFormatError(f"{path}: missing {', '.join(missing)}")
    r, t, f = data["error"].shape
    if (
        data["joints"].shape != (r, t, f, 3)
        or data["target"].shape != (t, f, 3)
        or data["iterations"].shape != (r,)
        or data["joint_ids"].shape != (f,)
    ):
        raise HistoryFormatError(f"{path}: inconsistent array shapes")
    return data


def _numpy(x: Any):
    return x.detach().cpu().numpy() if hasattr(x, "detach") else x


def history_path(result_path: str | os.PathLike) -> str:
    """Where the history of a result ``DIR/<stem>.npz`` goes: ``DIR/<stem>.history.npz``."""
    root, _ = os.path.splitext(os.fspath(result_path))
    return root + ".history.npz"
