"""Judge-human alignment (paper C.3): correlation of the judge's scores with the mean human
score, per category, per action family and per evaluator, and inter-rater reliability.

For each sequence i (one item x method motion), H_i is the mean of the human scores h_ij
(the latest revision of each rater's 1-10 score at the sequence's first showing) and G_i the
judge's score. Gold items (quality control) and repeat trials (test-retest) are left out of
every number here; ``excluded`` counts them, and the study report (``quality.py``) uses them.
Reported:

- Pearson r (scipy.stats.pearsonr) with t = r sqrt((n-2)/(1-r^2)) on n-2 degrees of freedom
  and its two-sided p-value, and a 95% confidence interval from Fisher's z (z = atanh r,
  standard error 1/sqrt(n-3)); beside it, percentile bootstrap intervals over sequences for
  Pearson's r and Spearman's rho (``agreement.correlation_intervals``);
- Spearman's rho and Kendall's tau-b with their p-values (scipy.stats);
- each rater against the judge, and each rater against the leave-one-out mean of the other
  raters on the sequences both have rated (``per_rater_vs_others``: needs no judge);
- Krippendorff's alpha among the raters, missing ratings allowed, at the nominal, ordinal,
  interval and ratio levels with a unit-resampling bootstrap interval (``agreement.py``):
  for the 1-10 score and for each rubric dimension (labels coded by their points). The
  headline ``reliability`` is the score at the interval level, as the paper reports it.

Degenerate input is reported with a ``status`` and a ``reason`` instead of NaN: fewer than 3
pairs (``too_few``), a constant score on either side (``constant``: "rater bob gave every
item the same score (7)"), a rater enrolled who has rated nothing (``no_ratings``), fewer
than 2 raters or no sequence rated by two raters (``no_overlap``), every rating the same
(``no_variation``). A perfect correlation (|r| = 1) is one case with one answer: t is
infinite (null in JSON), p = 0, and every interval (Fisher-z and bootstrap) is the point r.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any, Callable, Sequence, TYPE_CHECKING

import numpy as np
from scipy import stats

from motionscope.engine.rating.agreement import (
    LEVELS,
    PERFECT,
    RESAMPLES,
    SEED,
    Interval,
    Reliability,
    correlation_intervals,
    reliability,
)

if TYPE_CHECKING:
    from motionscope.engine.rating.rubric import Rubric
    from motionscope.engine.rating.store import Store

CONFIDENCE = 0.95
HEADLINE_LEVEL = "interval"


@dataclass
class Correlation:
    n: int
    status: str = "ok"  #: ok | too_few | constant | no_ratings
    reason: str = ""
    pearson_r: float | None = None
    t: float | None = None  #: None when infinite (a perfect correlation)
    df: int | None = None
    p: float | None = None
    ci_low: float | None = None  #: Fisher-z 95% interval of r
    ci_high: float | None = None
    spearman_rho: float | None = None
    spearman_p: float | None = None
    kendall_tau: float | None = None
    kendall_p: float | None = None
    pearson_boot: Interval | None = None  #: percentile bootstrap over pairs
    spearman_boot: Interval | None = None

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    @property
    def perfect(self) -> bool:
        return self.pearson_r is not None and abs(self.pearson_r) == 1.0


def _finite(v: Any) -> float | None:
    v = float(v)
    return v if math.isfinite(v) else None


def correlate(
    x: Sequence[float],
    y: Sequence[float],
    x_name: str = "judge",
    y_name: str = "humans",
    resamples: int = RESAMPLES,
    seed: int = SEED,
) -> Correlation:
    """Pearson (with t, p, Fisher-z and bootstrap CIs), Spearman (with a bootstrap CI) and
    Kendall between paired scores. ``resamples`` = 0 leaves the bootstrap out."""
    xs, ys = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
    if xs.shape != ys.shape:
        raise ValueError(f"paired scores differ in length: {xs.shape} vs {ys.shape}")
    n = int(xs.size)
    if n < 3:
        return Correlation(n, "too_few", f"{n} paired score(s); a correlation needs at least 3")
    for values, name in ((xs, x_name), (ys, y_name)):
        if np.ptp(values) == 0:
            return Correlation(
                n, "constant", f"{name} gave every item the same score ({values[0]:g}); correlation is undefined"
            )
    r = float(np.clip(stats.pearsonr(xs, ys).statistic, -1.0, 1.0))
    df = n - 2
    perfect = abs(r) >= PERFECT
    if perfect:
        r = math.copysign(1.0, r)
    out = Correlation(n, df=df, pearson_r=r)
    reasons = []
    if perfect:
        out.t, out.p = None, 0.0
        reasons.append("perfect correlation: t is infinite, p = 0 and the intervals are the point r")
    else:
        out.t = r * math.sqrt(df / (1.0 - r * r))
        out.p = float(2.0 * stats.t.sf(abs(out.t), df))
    if n > 3:
        if perfect:
            out.ci_low = out.ci_high = r
        else:
            z, se = math.atanh(r), 1.0 / math.sqrt(n - 3)
            q = stats.norm.ppf(0.5 + CONFIDENCE / 2)
            out.ci_low, out.ci_high = math.tanh(z - q * se), math.tanh(z + q * se)
    else:
        reasons.append("n = 3: no Fisher-z interval (needs n > 3)")
    out.reason = "; ".join(reasons)
    rho = stats.spearmanr(xs, ys)
    tau = stats.kendalltau(xs, ys)
    out.spearman_rho, out.spearman_p = _finite(rho.statistic), _finite(rho.pvalue)
    out.kendall_tau, out.kendall_p = _finite(tau.statistic), _finite(tau.pvalue)
    out.pearson_boot, out.spearman_boot = correlation_intervals(xs, ys, resamples, seed)
    return out


def no_ratings(rater: str) -> Correlation:
    return Correlation(0, "no_ratings", f"rater {rater} has not rated any motion yet")


# ---------------------------------------------------------------------------- the analysis
@dataclass
class Point:
    """One sequence: its judge score and every rater's latest score (and rubric labels)."""

    sequence_id: int
    item: str
    method: str
    prompt: str
    category: str
    family: str
    judge: float | None
    humans: dict[str, float] = field(default_factory=dict)
    labels: dict[str, dict[str, str]] = field(default_factory=dict)  #: rater -> {dimension: label}

    @property
    def human_mean(self) -> float | None:
        return float(np.mean(list(self.humans.values()))) if self.humans else None


@dataclass
class Alignment:
    study: str
    judge: str
    points: list[Point]
    overall: Correlation
    per_category: dict[str, Correlation]
    per_family: dict[str, Correlation]
    per_evaluator: dict[str, Correlation]
    reliability: Reliability  #: the score, interval level (the paper's alpha)
    skipped: dict[str, int]
    raters: dict[str, list[str]] = field(default_factory=dict)  #: enrolled / with_ratings / without_ratings
    per_rater_vs_others: dict[str, Correlation] = field(default_factory=dict)
    reliability_levels: dict[str, Reliability] = field(default_factory=dict)  #: score, each level
    reliability_dimensions: dict[str, dict[str, Reliability]] = field(default_factory=dict)  #: dim -> level
    excluded: dict[str, int] = field(default_factory=dict)  #: gold sequences, repeat ratings left out
    gold: dict[str, Any] = field(default_factory=dict)  #: rater -> gold accuracy (quality.py), "judge" too

    def paired(self) -> list[Point]:
        return [p for p in self.points if p.judge is not None and p.humans]

    def disagreements(self) -> list[Point]:
        """Paired points sorted by |judge - mean human|, largest first."""
        return sorted(self.paired(), key=lambda p: -abs(p.judge - p.human_mean))

    def to_dict(self) -> dict[str, Any]:
        return {
            "study": self.study,
            "judge": self.judge,
            "n_sequences": len(self.points),
            "n_paired": len(self.paired()),
            "skipped": self.skipped,
            "excluded": self.excluded,
            "raters": self.raters,
            "overall": asdict(self.overall),
            "per_category": {k: asdict(v) for k, v in self.per_category.items()},
            "per_family": {k: asdict(v) for k, v in self.per_family.items()},
            "per_evaluator": {k: asdict(v) for k, v in self.per_evaluator.items()},
            "per_rater_vs_others": {k: asdict(v) for k, v in self.per_rater_vs_others.items()},
            "krippendorff_alpha": asdict(self.reliability),
            "krippendorff_alpha_levels": {k: asdict(v) for k, v in self.reliability_levels.items()},
            "krippendorff_alpha_dimensions": {
                d: {k: asdict(v) for k, v in levels.items()} for d, levels in self.reliability_dimensions.items()
            },
            "gold": self.gold,
            "points": [asdict(p) | {"human_mean": p.human_mean} for p in self.points],
        }


def _group(points: list[Point], key: Callable[[Point], str], resamples: int, seed: int) -> dict[str, Correlation]:
    groups: dict[str, list[Point]] = {}
    for p in points:
        if key(p):
            groups.setdefault(key(p), []).append(p)
    return {
        g: correlate([p.judge for p in ps], [p.human_mean for p in ps], "the judge", "the humans", resamples, seed)
        for g, ps in sorted(groups.items())
    }


def rater_matrix(points: Sequence[Point], raters: Sequence[str]) -> np.ndarray:
    """(raters, sequences) scores, NaN where a rater has not rated a sequence."""
    matrix = np.full((len(raters), len(points)), np.nan)
    row = {r: i for i, r in enumerate(raters)}
    for j, p in enumerate(points):
        for r, s in p.humans.items():
            if r in row:
                matrix[row[r], j] = s
    return matrix


def dimension_matrices(
    points: Sequence[Point], raters: Sequence[str], rubric: Rubric
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """dimension -> (label ranks, label points), each (raters, sequences the dimension applies
    to) with NaN = missing. Ranks order a dimension's labels by their points (nominal and
    ordinal alpha); points are the rubric's (interval and ratio)."""
    out = {}
    row = {r: i for i, r in enumerate(raters)}
    for d in rubric.dimensions:
        ordered = sorted(range(len(d.labels)), key=lambda i: (d.labels[i].points, i))
        rank = {d.labels[i].key: float(k) for k, i in enumerate(ordered)}
        pts = [p for p in points if d.applies(p.category == "multi")]
        ranks, points_m = np.full((len(raters), len(pts)), np.nan), np.full((len(raters), len(pts)), np.nan)
        for j, p in enumerate(pts):
            for r, labels in p.labels.items():
                label = labels.get(d.key)
                if r in row and label in rank:
                    ranks[row[r], j] = rank[label]
                    points_m[row[r], j] = d.points(label)
        out[d.key] = (ranks, points_m)
    return out


def leave_one_out(
    points: Sequence[Point], raters: Sequence[str], resamples: int = RESAMPLES, seed: int = SEED
) -> dict[str, Correlation]:
    """Each rater's scores against the mean of the other raters' scores, over the sequences
    the rater and at least one other rater have rated."""
    out = {}
    for r in raters:
        mine = [p for p in points if r in p.humans and len(p.humans) >= 2]
        if not any(r in p.humans for p in points):
            out[r] = no_ratings(r)
            continue
        others = [float(np.mean([s for q, s in p.humans.items() if q != r])) for p in mine]
        out[r] = correlate([p.humans[r] for p in mine], others, f"rater {r}", "the other raters", resamples, seed)
    return out


def human_agreement(
    points: Sequence[Point],
    raters: Sequence[str],
    rubric: Rubric | None = None,
    resamples: int = RESAMPLES,
    seed: int = SEED,
) -> tuple[dict[str, Reliability], dict[str, dict[str, Reliability]], dict[str, Correlation]]:
    """What needs no judge: alpha of the score at every level, alpha of each rubric dimension
    at every level (with a rubric), and each rater against the others."""
    levels = {lv: reliability(rater_matrix(points, raters), lv, resamples, seed) for lv in LEVELS}
    dims = {}
    if rubric is not None:
        for key, (ranks, pts) in dimension_matrices(points, raters, rubric).items():
            dims[key] = {
                lv: reliability(ranks if lv in ("nominal", "ordinal") else pts, lv, resamples, seed) for lv in LEVELS
            }
    return levels, dims, leave_one_out(points, raters, resamples, seed)


def analyse(
    points: list[Point],
    study: str = "",
    judge: str = "",
    raters: Sequence[str] | None = None,
    rubric: Rubric | None = None,
    resamples: int = RESAMPLES,
    seed: int = SEED,
) -> Alignment:
    """The alignment numbers for ``points``. ``raters``: every enrolled rater (default: the
    ones with a rating); those with none are listed as such. ``rubric``: for alpha per
    dimension. ``resamples``: bootstrap resamples of every interval (0: none)."""
    rated = sorted({r for p in points for r in p.humans})
    enrolled = list(raters) if raters is not None else rated
    enrolled += [r for r in rated if r not in enrolled]
    paired = [p for p in points if p.judge is not None and p.humans]
    per_evaluator = {}
    for r in enrolled:
        if r not in rated:
            per_evaluator[r] = no_ratings(r)
            continue
        mine = [p for p in points if p.judge is not None and r in p.humans]
        per_evaluator[r] = correlate(
            [p.judge for p in mine], [p.humans[r] for p in mine], "the judge", f"rater {r}", resamples, seed
        )
    levels, dims, loo = human_agreement(points, enrolled, rubric, resamples, seed)
    return Alignment(
        study=study,
        judge=judge,
        points=points,
        overall=correlate(
            [p.judge for p in paired], [p.human_mean for p in paired], "the judge", "the humans", resamples, seed
        ),
        per_category=_group(paired, lambda p: p.category, resamples, seed),
        per_family=_group(paired, lambda p: p.family, resamples, seed),
        per_evaluator=per_evaluator,
        reliability=levels[HEADLINE_LEVEL],
        skipped={
            "no_judge_score": sum(p.judge is None and bool(p.humans) for p in points),
            "no_human_score": sum(p.judge is not None and not p.humans for p in points),
            "neither": sum(p.judge is None and not p.humans for p in points),
        },
        raters={
            "enrolled": enrolled,
            "with_ratings": [r for r in enrolled if r in rated],
            "without_ratings": [r for r in enrolled if r not in rated],
        },
        per_rater_vs_others=loo,
        reliability_levels=levels,
        reliability_dimensions=dims,
    )


def collect(store: Store, study_id: int, judge: str | None) -> tuple[list[Point], dict[str, int]]:
    """Points for a study from a ``Store`` -- latest human scores and labels at each
    sequence's first showing, the judge's latest scores (none with ``judge`` None) -- and the
    counts of what was left out: gold sequences and ratings from repeat trials."""
    design = store.study_design(study_id)
    points = {
        s["id"]: Point(s["id"], s["key"], s["method"], s["prompt"], s["category"], s["family"], None)
        for s in store.sequences(study_id)
        if s["key"] not in design.gold_items
    }
    if judge is not None:
        for a in store.assessments(study_id, judge):
            if a["sequence_id"] in points:
                points[a["sequence_id"]].judge = float(a["score"])
    repeat_ratings = 0
    for row in store.rating_rows(study_id, latest_only=True):
        if row["repeat_of"] is not None:
            repeat_ratings += 1
            continue
        p = points.get(row["sequence_id"])
        if p is not None:
            p.humans[row["rater"]] = float(row["score"])
            p.labels[row["rater"]] = dict(row["labels"])
    excluded = {"gold_sequences": len(design.gold), "repeat_ratings": repeat_ratings}
    return list(points.values()), excluded


def align_store(
    store: Store, study_name: str | None = None, judge: str | None = None, resamples: int = RESAMPLES, seed: int = SEED
) -> Alignment:
    """The whole analysis for one study of a store. ``judge`` may be left out when the study
    has assessments from exactly one judge; with none at all the result has ``judge`` None and
    only the agreement among raters (``reliability``)."""
    from motionscope.engine.rating import quality
    from motionscope.engine.rating.store import StoreError

    study = store.study(study_name)
    judges = store.judges(study.id)
    if judge is None and not judges:
        points, excluded = collect(store, study.id, None)
        out = analyse(points, study.name, None, store.raters(study.id), study.rubric, resamples, seed)
        out.excluded = excluded
        out.gold = quality.gold_summary(store, study.id, None)
        return out
    if judge is None:
        if len(judges) != 1:
            raise StoreError(
                f"{store.path}: study '{study.name}' has assessments from "
                f"{len(judges)} judges ({', '.join(judges) or 'none'}); name one with --judge"
            )
        judge = judges[0]
    elif judge not in judges:
        raise StoreError(
            f"{store.path}: study '{study.name}' has no assessments by judge '{judge}' "
            f"(has: {', '.join(judges) or 'none'}; run `motionscope judge` first)"
        )
    points, excluded = collect(store, study.id, judge)
    out = analyse(points, study.name, judge, store.raters(study.id), study.rubric, resamples, seed)
    out.excluded = excluded
    out.gold = quality.gold_summary(store, study.id, judge)
    return out
