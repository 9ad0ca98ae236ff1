"""Dataset statistics and filtering measures (appendix F): mean jerk, foot skating, length
distribution, per-action counts, pose diversity (t-SNE). Each measure is one module of
``metrics/``, whose docstring gives its exact definition."""

from motionscope.engine.stats.dataset import (
    DatasetStats,
    compute_dataset_stats,
    motion_files,
    pose_features,
    stream_dataset,
    tsne_embedding,
)
from motionscope.engine.stats.measures import ClipStats, clip_stats, foot_skating_counts, foot_skating_ratio, mean_jerk

__all__ = [
    "ClipStats",
    "DatasetStats",
    "clip_stats",
    "compute_dataset_stats",
    "foot_skating_counts",
    "foot_skating_ratio",
    "mean_jerk",
    "motion_files",
    "pose_features",
    "stream_dataset",
    "tsne_embedding",
]
