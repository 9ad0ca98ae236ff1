"""Dataset statistics, streamed one clip at a time: counts, durations, every registered metric
(``engine/stats/metrics/``: mean jerk, foot skating, ...) pooled over the clips, a length
histogram with its cumulative curve, per-action counts, and a fixed-size reservoir sample of
body-part pose features for a t-SNE.

A dataset is a folder of motion files in any format ``engine.io.load_motion`` reads
(searched recursively: .npz, .npy, .bvh). SMPL-X parameter files are turned into joints by
the body model the caller passes; frames a loader marks as added T-poses (CMU BVH frame 0,
``meta['tpose_frames']``) are left out. Labels come from ``meta['labels']`` where present.
"""

from __future__ import annotations

import os
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Callable, Iterable, Iterator, Sequence

import numpy as np

from motionscope.engine.motion import Motion, MotionError
from motionscope.engine.skeleton import JOINT_ID
from motionscope.engine.stats import metrics
from motionscope.engine.stats.measures import ClipStats, clip_stats, finite_or_none, resample_joints

if TYPE_CHECKING:
    from motionscope.engine.body_model import BodyModel

MOTION_SUFFIXES = (".npz", ".npy", ".bvh")
#: Body parts of the pose features, as (from, to) joint segments present in SMPL-X and in the
#: CMU mapping: thighs, shins, upper arms, forearms, trunk, neck-to-head.
POSE_SEGMENTS: tuple[tuple[int, int], ...] = tuple(
    (JOINT_ID[a], JOINT_ID[b])
    for a, b in (
        ("left_hip", "left_knee"),
        ("right_hip", "right_knee"),
        ("left_knee", "left_ankle"),
        ("right_knee", "right_ankle"),
        ("left_shoulder", "left_elbow"),
        ("right_shoulder", "right_elbow"),
        ("left_elbow", "left_wrist"),
        ("right_elbow", "right_wrist"),
        ("pelvis", "neck"),
        ("neck", "head"),
    )
)
#: Default t-SNE sample: pose frames per dataset.
TSNE_SAMPLE = 1000
#: Pose frames per second of motion offered to the t-SNE reservoir.
POSES_PER_SECOND = 6.0
#: Length histogram bin width, seconds.
LENGTH_BIN = 1.0


def motion_files(folder: str | os.PathLike) -> list[Path]:
    """Motion files under ``folder`` (recursive, sorted)."""
    folder = Path(folder)
    return sorted(p for p in folder.rglob("*") if p.is_file() and p.suffix.lower() in MOTION_SUFFIXES)


def clip_joints(motion: Motion, body_model: BodyModel | None = None) -> tuple[np.ndarray, tuple[int, ...]]:
    """(T, J, 3) joints and their SMPL-X ids, without added T-pose frames."""
    if motion.has_joints:
        joints, ids = motion.joints, motion.joint_ids
    else:
        if body_model is None:
            raise MotionError(f"{motion.meta.get('source', 'motion')}: SMPL-X parameters need a body model for joints")
        joints, ids = motion.compute_joints(body_model), tuple(range(55))
    drop = [int(f) for f in motion.meta.get("tpose_frames", []) if 0 <= int(f) < len(joints)]
    if drop:
        joints = np.delete(joints, drop, axis=0)
    return np.asarray(joints, np.float64), tuple(ids)


def pose_features(joints: np.ndarray, joint_ids: Sequence[int]) -> np.ndarray | None:
    """(T, 30) body-part pose features: the unit direction of each ``POSE_SEGMENTS`` body part,
    turned so the hips face +Z (heading removed). Directions, not positions, so skeletons
    with other proportions or joint placements (CMU vs SMPL-X) compare. None when a needed
    joint is missing."""
    ids = list(joint_ids)
    need = sorted({j for seg in POSE_SEGMENTS for j in seg} | {JOINT_ID["left_hip"], JOINT_ID["right_hip"]})
    if any(j not in ids for j in need):
        return None
    col = {j: ids.index(j) for j in need}
    across = joints[:, col[JOINT_ID["left_hip"]]] - joints[:, col[JOINT_ID["right_hip"]]]
    yaw = np.arctan2(-across[:, 2], across[:, 0])  # the angle that brings 'across' onto +X
    c, s = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
    segs = np.stack([joints[:, col[b]] - joints[:, col[a]] for a, b in POSE_SEGMENTS], 1)  # (T, S, 3)
    segs = segs / np.maximum(np.linalg.norm(segs, axis=-1, keepdims=True), 1e-9)
    turned = np.stack([c * segs[..., 0] - s * segs[..., 2], segs[..., 1], s * segs[..., 0] + c * segs[..., 2]], -1)
    feats = turned.reshape(len(joints), -1)
    return feats[np.all(np.isfinite(feats), axis=1)]


class Reservoir:
    """Uniform sample of up to ``size`` rows from a stream (Vitter's algorithm R)."""

    def __init__(self, size: int, seed: int = 0):
        self.size = int(size)
        self.rng = np.random.default_rng(seed)
        self.rows: list[np.ndarray] = []
        self.seen = 0

    def add(self, rows: np.ndarray) -> None:
        for row in rows:
            self.seen += 1
            if len(self.rows) < self.size:
                self.rows.append(row)
            else:
                k = int(self.rng.integers(0, self.seen))
                if k < self.size:
                    self.rows[k] = row

    def array(self) -> np.ndarray:
        return np.asarray(self.rows)


@dataclass
class DatasetStats:
    """Running statistics of one dataset (``add`` one clip at a time)."""

    name: str
    folder: str
    tsne_sample: int = TSNE_SAMPLE
    clips: list[ClipStats] = field(default_factory=list)
    failed: list[dict] = field(default_factory=list)
    reservoir: Reservoir | None = None

    def __post_init__(self) -> None:
        if self.reservoir is None:
            self.reservoir = Reservoir(self.tsne_sample, seed=0)

    def add(self, stats: ClipStats, features: np.ndarray | None = None) -> None:
        self.clips.append(stats)
        if features is not None and len(features):
            self.reservoir.add(features)

    def summary(self) -> dict:
        """Every number, JSON-ready."""
        clips = self.clips
        seconds = np.array([c.seconds for c in clips]) if clips else np.zeros(0)
        pooled: dict[str, float | None] = {}
        for key, metric in metrics.available().items():
            values = np.array([c.measurements[key].value for c in clips], np.float64)
            weights = np.array([c.measurements[key].weight for c in clips], np.float64)
            pooled |= {k: finite_or_none(v) for k, v in metric.pooled(values, weights).items()}
        top = max(20.0, float(np.ceil(seconds.max() / LENGTH_BIN) * LENGTH_BIN)) if len(seconds) else 20.0
        edges = np.arange(0.0, top + LENGTH_BIN / 2, LENGTH_BIN)
        counts, _ = np.histogram(seconds, bins=edges)
        cumulative = np.cumsum(counts) / max(len(seconds), 1)
        actions = Counter(label for c in clips for label in c.labels)
        labelled = [c for c in clips if c.labels]
        return {
            "name": self.name,
            "folder": self.folder,
            "clips": len(clips),
            "failed": self.failed,
            "total_seconds": round(float(seconds.sum()), 3),
            "frames": int(sum(c.frames for c in clips)),
            **pooled,  # each metric's dataset numbers (engine/stats/metrics/)
            "seconds": {
                "min": finite_or_none(seconds.min() if len(seconds) else float("nan")),
                "mean": finite_or_none(seconds.mean() if len(seconds) else float("nan")),
                "max": finite_or_none(seconds.max() if len(seconds) else float("nan")),
            },
            "length_histogram": {
                "bin_edges_s": edges.tolist(),
                "counts": counts.tolist(),
                "cumulative_fraction": [round(float(v), 6) for v in cumulative],
            },
            "actions": dict(sorted(actions.items(), key=lambda kv: (-kv[1], kv[0]))),
            "labelled_clips": len(labelled),
            "multi_action_clips": sum(1 for c in labelled if len(c.labels) > 1),
            "tsne_sample": {
                "requested": self.tsne_sample,
                "taken": len(self.reservoir.rows),
                "frames_seen": self.reservoir.seen,
            },
            "per_clip": [c.as_dict() for c in clips],
        }


def stream_dataset(
    folder: str | os.PathLike,
    body_model: BodyModel | None = None,
    fps: float | None = None,
    files: list[Path] | None = None,
    measure_fps: float | None = None,
) -> Iterator[tuple[Path, ClipStats | None, np.ndarray | None, str | None]]:
    """(path, stats, pose features, error) for each motion file, one at a time: a file that
    cannot be read yields its one-line error instead of stopping the run. ``measure_fps``:
    measure every clip at this rate (``measures.resample_joints``) instead of its own."""
    from motionscope.engine.io import load_motion

    folder = Path(folder)
    for path in files if files is not None else motion_files(folder):
        rel = str(path.relative_to(folder)) if path.is_relative_to(folder) else str(path)
        try:
            motion = load_motion(path, fps=fps)
            joints, ids = clip_joints(motion, body_model)
        except (MotionError, ValueError) as err:
            yield path, None, None, str(err)
            continue
        labels = motion.meta.get("labels") or []
        rate = motion.fps
        if measure_fps is not None:
            joints, rate = resample_joints(joints, motion.fps, measure_fps), float(measure_fps)
        stats = clip_stats(rel, joints, ids, rate, labels=[str(x) for x in labels])
        # ~6 poses per second feed the t-SNE sample: neighbouring frames are near-duplicates
        stride = max(1, int(round(rate / POSES_PER_SECOND)))
        yield path, stats, pose_features(joints[::stride], ids), None


def compute_dataset_stats(
    folder: str | os.PathLike,
    name: str | None = None,
    body_model: BodyModel | None = None,
    fps: float | None = None,
    tsne_sample: int = TSNE_SAMPLE,
    progress: Callable[..., Iterable] | None = None,
    measure_fps: float | None = None,
) -> DatasetStats:
    """Stream every clip of ``folder`` into a ``DatasetStats``. ``progress`` wraps the file
    iterator (e.g. tqdm) when given; ``measure_fps`` as in ``stream_dataset``."""
    folder = Path(folder)
    ds = DatasetStats(name=name or folder.name, folder=str(folder), tsne_sample=tsne_sample)
    files = motion_files(folder)
    items: Iterable = stream_dataset(folder, body_model, fps, files, measure_fps)
    if progress is not None:
        items = progress(items, total=len(files), desc=ds.name)
    for path, stats, feats, error in items:
        if error is not None:
            ds.failed.append({"file": str(path), "error": error})
        else:
            ds.add(stats, feats)
    return ds


def tsne_embedding(datasets: list[DatasetStats], seed: int = 0, perplexity: float = 30.0) -> dict[str, np.ndarray]:
    """2-D t-SNE (scikit-learn) of the datasets' pose samples, fitted jointly so the
    clouds share one map. name -> (N, 2)."""
    from sklearn.manifold import TSNE

    parts = [(d.name, d.reservoir.array()) for d in datasets if len(d.reservoir.rows)]
    if not parts:
        return {}
    data = np.concatenate([a for _, a in parts])
    if len(data) < 5:
        return {}
    perplexity = min(perplexity, (len(data) - 1) / 3)
    emb = TSNE(n_components=2, perplexity=perplexity, init="pca", random_state=seed).fit_transform(data)
    out, start = {}, 0
    for name, arr in parts:
        out[name] = emb[start : start + len(arr)]
        start += len(arr)
    return out
