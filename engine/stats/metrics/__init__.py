"""Per-clip measures of motion quality, one module each (``mean_jerk.py``, ``foot_skating.py``),
found by the registry (``registry.py``): what ``motionscope stats`` and ``motionscope filter``
measure."""

from motionscope.engine.stats.metrics.registry import Measurement, Metric, MetricError, available, get

__all__ = ["Measurement", "Metric", "MetricError", "available", "get"]
