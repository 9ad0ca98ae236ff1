"""Agreement statistics with confidence intervals: Krippendorff's alpha at the four levels of
measurement, and bootstrap intervals for Pearson's r and Spearman's rho.

**Krippendorff's alpha** (Krippendorff, *Content Analysis*, 2004, ch. 11; "Computing
Krippendorff's Alpha-Reliability", 2011): ratings are a (raters, units) matrix with NaN for
a missing rating. Each unit with m >= 2 ratings adds to the coincidence matrix
``o[c, k] += (number of c-k pairs of its ratings) / (m - 1)``; with the value totals
``n_c = sum_k o[c, k]`` and ``n = sum_c n_c``, ``alpha = 1 - sum(o * d) / sum(e * d)``, where
``e[c, k] = (n_c n_k - [c == k] n_c) / (n - 1)`` are the coincidences expected by chance and
``d`` is the level's squared distance:

- ``nominal``: 1 when the values differ, else 0;
- ``ordinal``: ``(sum_{g=c..k} n_g - (n_c + n_k) / 2) ** 2`` (ranks, through the values' totals);
- ``interval``: ``(c - k) ** 2``;
- ``ratio``: ``((c - k) / (c + k)) ** 2``.

This module computes it itself (the ``krippendorff`` package is its test oracle, at all four
levels) because the interval needs alpha for thousands of resamples: the coincidence
matrix of a resample of units is the count-weighted sum of the units' own coincidence
matrices, so every resample costs one matrix product.

**The interval** is a *unit-resampling percentile bootstrap* (the bootstrap over subjects of
Zapf et al. 2016, BMC Med. Res. Methodol. 16:93): the pairable units (rated by two or more
raters) are drawn with replacement ``resamples`` times, alpha is computed on each, and the
2.5 and 97.5 percentiles of the defined values form the 95 % interval. It is not Hayes &
Krippendorff's (2007) KALPHA bootstrap, which resamples pairs of values from the coincidence
matrix and so treats pairs, not units, as independent. Seeded: the same data give the same
interval.

**Correlations**: the same percentile bootstrap over paired observations (sequences), for
Pearson's r and Spearman's rho; a resample whose scores are constant on one side has no
correlation and is left out (``used`` says how many were not).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np
from scipy import stats

LEVELS = ("nominal", "ordinal", "interval", "ratio")
CONFIDENCE = 0.95
RESAMPLES = 2000
SEED = 0
PERFECT = 1.0 - 1e-12  #: |r| at or above this is a perfect correlation (taken as exactly +-1)


@dataclass
class Interval:
    """A bootstrap confidence interval: its bounds, how it was made, how many resamples had
    a defined statistic."""

    low: float
    high: float
    method: str
    resamples: int
    used: int
    confidence: float = CONFIDENCE


def _percentiles(values: np.ndarray, resamples: int, what: str, confidence: float) -> Interval | None:
    ok = values[np.isfinite(values)]
    if ok.size < max(10, resamples // 2):  # most resamples undefined: no honest interval
        return None
    q = (1 - confidence) / 2
    low, high = np.quantile(ok, [q, 1 - q])
    return Interval(float(low), float(high), f"percentile bootstrap over {what}", resamples, int(ok.size), confidence)


def resample_weights(n: int, resamples: int, seed: int) -> np.ndarray:
    """(resamples, n) how often each of n observations is drawn in each bootstrap resample."""
    rng = np.random.default_rng([seed, n])
    idx = rng.integers(0, n, (resamples, n))
    weights = np.zeros((resamples, n), np.float64)
    np.add.at(weights, (np.arange(resamples)[:, None], idx), 1.0)
    return weights


# ---------------------------------------------------------------------------- Krippendorff's alpha
def value_counts(ratings: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(values, counts): the sorted distinct values and (units, values) how many raters gave
    each value to each unit."""
    data = np.asarray(ratings, dtype=np.float64)
    if data.ndim != 2:
        raise ValueError(f"ratings must be (raters, units), got shape {data.shape}")
    values = np.unique(data[np.isfinite(data)])
    counts = (data.T[:, :, None] == values[None, None, :]).sum(axis=1).astype(np.float64)
    return values, counts


def unit_coincidences(counts: np.ndarray) -> np.ndarray:
    """(units, V, V) each unit's contribution to the coincidence matrix (zero for a unit
    with fewer than two ratings)."""
    m = counts.sum(axis=1)
    pair = counts[:, :, None] * counts[:, None, :] - counts[:, :, None] * np.eye(counts.shape[1])[None]
    scale = np.where(m >= 2, 1.0 / np.maximum(m - 1, 1), 0.0)
    return pair * scale[:, None, None]


def _distances(values: np.ndarray, totals: np.ndarray, level: str) -> np.ndarray:
    """(..., V, V) squared distances for ``level``; ``totals`` (..., V) are the n_c (ordinal)."""
    v = values
    if level == "nominal":
        d = 1.0 - np.eye(v.size)
    elif level == "interval":
        d = (v[:, None] - v[None, :]) ** 2
    elif level == "ratio":
        s = v[:, None] + v[None, :]
        d = np.divide(v[:, None] - v[None, :], s, out=np.zeros_like(s), where=s != 0) ** 2
    elif level == "ordinal":
        cum = np.concatenate([np.zeros(totals.shape[:-1] + (1,)), np.cumsum(totals, axis=-1)], axis=-1)
        i = np.arange(v.size)
        lo, hi = np.minimum(i[:, None], i[None, :]), np.maximum(i[:, None], i[None, :])
        between = cum[..., hi + 1] - cum[..., lo]
        return (between - (totals[..., :, None] + totals[..., None, :]) / 2) ** 2
    else:
        raise ValueError(f"level must be one of {', '.join(LEVELS)}, got {level!r}")
    return np.broadcast_to(d, totals.shape[:-1] + d.shape)


def alpha_from_coincidences(o: np.ndarray, values: np.ndarray, level: str) -> np.ndarray:
    """Alpha for coincidence matrices ``o`` (..., V, V); NaN where it is undefined (no
    variation, or fewer than two pairable values)."""
    totals = o.sum(axis=-1)
    n = totals.sum(axis=-1)
    d = _distances(values, totals, level)
    observed = (o * d).sum(axis=(-2, -1))
    expected_pairs = totals[..., :, None] * totals[..., None, :] - totals[..., :, None] * np.eye(values.size)
    with np.errstate(divide="ignore", invalid="ignore"):
        expected = (expected_pairs * d).sum(axis=(-2, -1)) / (n - 1)
        out = 1.0 - observed / expected
    return np.where((expected > 0) & (n > 1), out, np.nan)


@dataclass
class Reliability:
    """Krippendorff's alpha of one variable at one level, with its bootstrap interval.

    ``raters``: rows of the matrix (the raters enrolled); ``raters_with_ratings``: those with
    at least one rating in it; ``units``: units with a rating; ``pairable_units``: units with
    two or more (the ones alpha uses).
    """

    level: str
    alpha: float | None
    status: str  #: ok | no_overlap | no_variation
    reason: str
    raters: int
    raters_with_ratings: int
    units: int
    pairable_units: int
    ci: Interval | None = None


def reliability(
    ratings: np.ndarray,
    level: str = "interval",
    resamples: int = RESAMPLES,
    seed: int = SEED,
    confidence: float = CONFIDENCE,
) -> Reliability:
    """Krippendorff's alpha of ``ratings`` (raters, units; NaN = missing) at ``level``, with a
    unit-resampling percentile bootstrap interval (``resamples`` = 0: no interval)."""
    if level not in LEVELS:
        raise ValueError(f"level must be one of {', '.join(LEVELS)}, got {level!r}")
    data = np.asarray(ratings, dtype=np.float64)
    if data.ndim != 2:
        raise ValueError(f"ratings must be (raters, units), got shape {data.shape}")
    counts_per_unit = np.isfinite(data).sum(axis=0)
    units, pairable = int((counts_per_unit > 0).sum()), int((counts_per_unit >= 2).sum())
    with_ratings = int(np.isfinite(data).any(axis=1).sum())
    base: dict[str, Any] = dict(
        level=level, raters=int(data.shape[0]), raters_with_ratings=with_ratings, units=units, pairable_units=pairable
    )
    if with_ratings < 2 or pairable == 0:
        why = f"{with_ratings} rater(s) with ratings" if with_ratings < 2 else "no unit was rated by two raters"
        return Reliability(alpha=None, status="no_overlap", reason=f"{why}: agreement cannot be measured", **base)
    values, counts = value_counts(data[:, counts_per_unit >= 2])
    if values.size < 2:
        return Reliability(
            alpha=None, status="no_variation", reason=f"every rating is {values[0]:g}: alpha is undefined", **base
        )
    per_unit = unit_coincidences(counts)
    point = float(alpha_from_coincidences(per_unit.sum(axis=0), values, level))
    ci = None
    if resamples > 0 and pairable >= 2:
        w = resample_weights(pairable, resamples, seed)
        o = (w @ per_unit.reshape(pairable, -1)).reshape(resamples, values.size, values.size)
        ci = _percentiles(alpha_from_coincidences(o, values, level), resamples, "units", confidence)
    return Reliability(alpha=point, status="ok", reason="", ci=ci, **base)


def reliability_levels(
    ratings: np.ndarray, levels: Sequence[str] = LEVELS, resamples: int = RESAMPLES, seed: int = SEED
) -> dict[str, Reliability]:
    return {level: reliability(ratings, level, resamples, seed) for level in levels}


# ---------------------------------------------------------------------------- correlations
def _rowwise_pearson(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    xc = x - x.mean(axis=-1, keepdims=True)
    yc = y - y.mean(axis=-1, keepdims=True)
    den = np.sqrt((xc * xc).sum(axis=-1) * (yc * yc).sum(axis=-1))
    with np.errstate(divide="ignore", invalid="ignore"):
        r = (xc * yc).sum(axis=-1) / den
    r = np.where(np.abs(r) >= PERFECT, np.sign(r), np.clip(r, -1, 1))  # as ``alignment.correlate`` does
    return np.where(den > 1e-12 * max(1.0, float(np.abs(den).max(initial=0.0))), r, np.nan)


def correlation_intervals(
    x: np.ndarray, y: np.ndarray, resamples: int = RESAMPLES, seed: int = SEED, confidence: float = CONFIDENCE
) -> tuple[Interval | None, Interval | None]:
    """(Pearson, Spearman) percentile bootstrap intervals over the (x, y) pairs."""
    x = np.asarray(x, np.float64)
    y = np.asarray(y, np.float64)
    n = x.size
    if resamples <= 0 or n < 3:
        return None, None
    idx = np.random.default_rng([seed, n, 0xC0]).integers(0, n, (resamples, n))
    xs, ys = x[idx], y[idx]
    pearson = _percentiles(_rowwise_pearson(xs, ys), resamples, "pairs", confidence)
    spearman = _percentiles(
        _rowwise_pearson(stats.rankdata(xs, axis=1), stats.rankdata(ys, axis=1)), resamples, "pairs", confidence
    )
    return pearson, spearman


def wilson_interval(successes: int, n: int, confidence: float = CONFIDENCE) -> tuple[float, float] | None:
    """Wilson score interval of a proportion (for gold accuracy and side shares)."""
    if n <= 0:
        return None
    ci = stats.binomtest(int(successes), int(n)).proportion_ci(confidence_level=confidence, method="wilson")
    return float(ci.low), float(ci.high)


def regression_band(
    x: np.ndarray, y: np.ndarray, grid: np.ndarray, confidence: float = CONFIDENCE
) -> tuple[float, float, np.ndarray, np.ndarray] | None:
    """Least-squares line of y on x and the pointwise confidence band of its mean at ``grid``:
    ``(intercept, slope, low, high)`` with ``yhat +- t(n-2) s sqrt(1/n + (g - xbar)^2 / Sxx)``.
    None for fewer than 3 points or a constant x."""
    x = np.asarray(x, np.float64)
    y = np.asarray(y, np.float64)
    grid = np.asarray(grid, np.float64)
    n = x.size
    if n < 3:
        return None
    sxx = float(((x - x.mean()) ** 2).sum())
    if sxx <= 0:
        return None
    slope = float(((x - x.mean()) * (y - y.mean())).sum() / sxx)
    intercept = float(y.mean() - slope * x.mean())
    resid = y - (intercept + slope * x)
    s = float(np.sqrt((resid**2).sum() / (n - 2)))
    half = stats.t.ppf(0.5 + confidence / 2, n - 2) * s * np.sqrt(1.0 / n + (grid - x.mean()) ** 2 / sxx)
    fit = intercept + slope * grid
    return intercept, slope, fit - half, fit + half
