"""The metric registry: a per-clip measure of motion quality is one module that defines
``METRIC = Metric(...)``.

``motionscope stats`` (each clip's ``ClipStats``, the dataset summary, the HTML report) and
``motionscope filter`` (``--max NAME=X``) read every metric found among

- the modules of this package (``engine/stats/metrics/*.py``) that define ``METRIC``, and
- the ``motionscope.metrics`` entry points of installed packages (each names a ``Metric``),

so adding a metric is adding one file (``docs/architecture.md``, "Adding a metric"). An entry
says what the measure needs (which SMPL-X joints), how a clip's value is computed from them,
how a dataset pools the clips' values, and how the report shows it.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Callable, Iterable, Sequence

import numpy as np

from motionscope.engine.registries import entry_point_objects, package_modules

ENTRY_POINT_GROUP = "motionscope.metrics"
_NOT_METRICS = {"registry"}


class MetricError(ValueError):
    """A metric that cannot be registered (a broken plugin, two metrics under one name)."""


@dataclass(frozen=True)
class Measurement:
    """One clip's value of a metric and its weight when a dataset pools the clips: e.g. mean
    jerk weighs a clip by its T - 3 difference frames, foot skating by its low foot samples,
    so the dataset's value is that of all its samples pooled. NaN value, 0 weight: the clip
    has none (too short, no foot joints)."""

    value: float
    weight: float = 1.0


def weighted_mean(values: np.ndarray, weights: np.ndarray) -> float:
    """The clips' values pooled: their mean weighted by ``weights`` over the finite values of
    positive weight; NaN when there are none."""
    ok = np.isfinite(values) & (weights > 0)
    return float(np.sum(values[ok] * weights[ok]) / weights[ok].sum()) if ok.any() else float("nan")


@dataclass(frozen=True)
class Metric:
    """A registered per-clip measure.

    Attributes:
        key: its JSON key, per clip and per dataset, unit in the name (``mean_jerk_m_s3``).
        name: what the report and the messages call it ("mean jerk").
        unit: its unit as printed ("m/s³"; "" for a ratio).
        short: a short name ``motionscope filter --max SHORT=X`` takes besides ``key`` ("jerk").
        definition: one sentence for the report: how it is measured.
        measure: ``(joints (T, J, 3) metres, Y up, NaN = missing; fps) -> Measurement``, given
            the clip's ``joints`` (below) that it has, in that order (J may be 0).
        joints: the SMPL-X ids it is measured on (``engine/skeleton.py``); None: all the clip has.
        pool: how a dataset pools its clips: ``(values (N,), weights (N,)) -> float``.
        extra: more dataset numbers from the same ``(values, weights)``: key -> value.
        digits: decimals in the report, the text output and the filter's reasons.
        chart: the title of a bar chart of its dataset values in the report (None: no chart).
        order: where it comes among the metrics (columns, keys): lower first.
    """

    key: str
    name: str
    unit: str
    short: str
    definition: str
    measure: Callable[[np.ndarray, float], Measurement]
    joints: tuple[int, ...] | None = None
    pool: Callable[[np.ndarray, np.ndarray], float] = weighted_mean
    extra: Callable[[np.ndarray, np.ndarray], dict[str, float]] | None = None
    digits: int = 3
    chart: str | None = None
    order: int = 100

    def of(self, joints: np.ndarray, fps: float, joint_ids: Sequence[int]) -> Measurement:
        """The metric of one clip: ``joints`` (T, J, 3) with their SMPL-X ids."""
        if self.joints is not None:
            ids = list(joint_ids)
            joints = joints[:, [ids.index(j) for j in self.joints if j in ids]]
        return self.measure(joints, fps)

    def pooled(self, values: np.ndarray, weights: np.ndarray) -> dict[str, float]:
        """The dataset's numbers of this metric (its ``key`` first) from its clips'."""
        values, weights = np.asarray(values, np.float64), np.asarray(weights, np.float64)
        out = {self.key: self.pool(values, weights)}
        if self.extra is not None:
            out.update(self.extra(values, weights))
        return out

    def text(self, value: float | None) -> str:
        """``value`` as the text output and the filter's reasons print it, with the unit."""
        if value is None or not np.isfinite(value):
            return "n/a"
        return f"{value:.{self.digits}f}" + (f" {self.unit}" if self.unit else "")


def _package_metrics() -> Iterable[Metric]:
    for name, module in package_modules("motionscope.engine.stats.metrics", _NOT_METRICS):
        metric = getattr(module, "METRIC", None)
        if not isinstance(metric, Metric):
            raise MetricError(f"engine/stats/metrics/{name}.py defines no METRIC = Metric(...)")
        yield metric


@functools.cache
def available() -> dict[str, Metric]:
    """Every registered metric by key, in their ``order`` (found once per process)."""
    out: dict[str, Metric] = {}
    names: set[str] = set()
    for metric in sorted(
        [*_package_metrics(), *entry_point_objects(ENTRY_POINT_GROUP, Metric, MetricError, "metric")],
        key=lambda m: (m.order, m.key),
    ):
        if metric.key in out or {metric.key, metric.short} & names:
            raise MetricError(f"two metrics are called '{metric.key}' or '{metric.short}'")
        out[metric.key] = metric
        names |= {metric.key, metric.short}
    return out


def get(name: str) -> Metric:
    """The metric whose ``key`` or ``short`` name is ``name``."""
    metrics = available()
    for metric in metrics.values():
        if name in (metric.key, metric.short):
            return metric
    known = ", ".join(f"{m.short} ({m.key})" for m in metrics.values())
    raise MetricError(f"unknown metric '{name}' (choose from {known})")
