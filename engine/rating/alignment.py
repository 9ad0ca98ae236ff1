"""Judge-human alignment (paper C.3): correlation of the judge's scores with the mean human
score, per category, per action family and per evaluator, and inter-rater reliability.

For each sequence i (one item x method motion), H_i is the mean of the human scores h_ij
(the latest revision of each rater's 1-10 score) and G_i the judge's score. Reported:

- Pearson r (scipy.stats.pearsonr) with t = r sqrt((n-2)/(1-r^2)) on n-2 degrees of freedom
  and its two-sided p-value, and a 95% confidence interval from Fisher's z (z = atanh r,
  standard error 1/sqrt(n-3));
- Spearman's rho and Kendall's tau-b with their p-values (scipy.stats);
- Krippendorff's alpha among the raters, interval level, missing ratings allowed (the
  ``krippendorff`` package).

Degenerate input is reported with a ``status`` and a ``reason`` instead of NaN: fewer than 3
pairs (``too_few``), a constant score on either side (``constant``: "rater bob gave every
item the same score (7)"), fewer than 2 raters or no sequence rated by two raters
(``no_overlap``), every rating the same (``no_variation``). A perfect correlation has no
finite t: ``t`` is None, p is 0, and the reason says so.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any, Sequence

import krippendorff
import numpy as np
from scipy import stats

CONFIDENCE = 0.95


@dataclass
class Correlation:
    n: int
    status: str = "ok"           #: ok | too_few | constant
    reason: str = ""
    pearson_r: float | None = None
    t: float | None = None
    df: int | None = None
    p: float | None = None
    ci_low: float | None = None
    ci_high: float | None = None
    spearman_rho: float | None = None
    spearman_p: float | None = None
    kendall_tau: float | None = None
    kendall_p: float | None = None

    @property
    def ok(self) -> bool:
        return self.status == "ok"


def _finite(v) -> float | None:
    v = float(v)
    return v if math.isfinite(v) else None


def correlate(x: Sequence[float], y: Sequence[float], x_name: str = "judge", y_name: str = "humans") -> Correlation:
    """Pearson (with t, p and Fisher-z CI), Spearman and Kendall between paired scores."""
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    if x.shape != y.shape:
        raise ValueError(f"paired scores differ in length: {x.shape} vs {y.shape}")
    n = int(x.size)
    if n < 3:
        return Correlation(n, "too_few", f"{n} paired score(s); a correlation needs at least 3")
    for values, name in ((x, x_name), (y, y_name)):
        if np.ptp(values) == 0:
            return Correlation(n, "constant", f"{name} gave every item the same score ({values[0]:g}); "
                                              "correlation is undefined")
    r = float(np.clip(stats.pearsonr(x, y).statistic, -1.0, 1.0))
    df = n - 2
    out = Correlation(n, df=df, pearson_r=r)
    if abs(r) >= 1.0 - 1e-12:
        out.t, out.p = None, 0.0
        out.reason = "perfect correlation: t is infinite"
    else:
        out.t = r * math.sqrt(df / (1.0 - r * r))
        out.p = float(2.0 * stats.t.sf(abs(out.t), df))
    if n > 3 and abs(r) < 1.0:
        z, se = math.atanh(r), 1.0 / math.sqrt(n - 3)
        q = stats.norm.ppf(0.5 + CONFIDENCE / 2)
        out.ci_low, out.ci_high = math.tanh(z - q * se), math.tanh(z + q * se)
    elif n <= 3:
        out.reason = (out.reason + "; " if out.reason else "") + "n = 3: no confidence interval (needs n > 3)"
    rho = stats.spearmanr(x, y)
    tau = stats.kendalltau(x, y)
    out.spearman_rho, out.spearman_p = _finite(rho.statistic), _finite(rho.pvalue)
    out.kendall_tau, out.kendall_p = _finite(tau.statistic), _finite(tau.pvalue)
    return out


@dataclass
class Reliability:
    alpha: float | None
    status: str            #: ok | no_overlap | no_variation
    reason: str
    raters: int
    units: int             #: sequences with at least one rating
    pairable_units: int    #: sequences rated by two or more raters


def krippendorff_interval(ratings: np.ndarray) -> Reliability:
    """Krippendorff's alpha, interval level, for ``ratings`` (raters, units) with NaN = missing."""
    data = np.asarray(ratings, dtype=np.float64)
    if data.ndim != 2:
        raise ValueError(f"ratings must be (raters, units), got shape {data.shape}")
    counts = np.isfinite(data).sum(axis=0)
    units, pairable = int((counts > 0).sum()), int((counts >= 2).sum())
    raters = int(np.isfinite(data).any(axis=1).sum())
    if raters < 2 or pairable == 0:
        why = f"{raters} rater(s)" if raters < 2 else "no sequence was rated by two raters"
        return Reliability(None, "no_overlap", f"{why}: agreement cannot be measured", raters, units, pairable)
    values = data[:, counts >= 2]
    values = values[np.isfinite(values)]
    if np.ptp(values) == 0:
        return Reliability(None, "no_variation", f"every rating is {values[0]:g}: alpha is undefined",
                           raters, units, pairable)
    alpha = krippendorff.alpha(reliability_data=data[:, counts >= 2], level_of_measurement="interval")
    return Reliability(_finite(alpha), "ok", "", raters, units, pairable)


# ---------------------------------------------------------------------------- the analysis
@dataclass
class Point:
    """One sequence: its judge score and every rater's latest score."""

    sequence_id: int
    item: str
    method: str
    prompt: str
    category: str
    family: str
    judge: float | None
    humans: dict[str, float] = field(default_factory=dict)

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
    reliability: Reliability
    skipped: dict[str, int]

    def paired(self) -> list[Point]:
        return [p for p in self.points if p.judge is not None and p.humans]

    def disagreements(self) -> list[Point]:
        """Paired points sorted by |judge - mean human|, largest first."""
        return sorted(self.paired(), key=lambda p: -abs(p.judge - p.human_mean))

    def to_dict(self) -> dict[str, Any]:
        return {
            "study": self.study, "judge": self.judge,
            "n_sequences": len(self.points), "n_paired": len(self.paired()), "skipped": self.skipped,
            "overall": asdict(self.overall),
            "per_category": {k: asdict(v) for k, v in self.per_category.items()},
            "per_family": {k: asdict(v) for k, v in self.per_family.items()},
            "per_evaluator": {k: asdict(v) for k, v in self.per_evaluator.items()},
            "krippendorff_alpha": asdict(self.reliability),
            "points": [asdict(p) | {"human_mean": p.human_mean} for p in self.points],
        }


def _group(points: list[Point], key) -> dict[str, Correlation]:
    groups: dict[str, list[Point]] = {}
    for p in points:
        if key(p):
            groups.setdefault(key(p), []).append(p)
    return {g: correlate([p.judge for p in ps], [p.human_mean for p in ps], "the judge", "the humans")
            for g, ps in sorted(groups.items())}


def analyse(points: list[Point], study: str = "", judge: str = "") -> Alignment:
    paired = [p for p in points if p.judge is not None and p.humans]
    raters = sorted({r for p in points for r in p.humans})
    per_evaluator = {}
    for r in raters:
        mine = [p for p in points if p.judge is not None and r in p.humans]
        per_evaluator[r] = correlate([p.judge for p in mine], [p.humans[r] for p in mine], "the judge", f"rater {r}")
    matrix = np.full((len(raters), len(points)), np.nan)
    for j, p in enumerate(points):
        for i, r in enumerate(raters):
            if r in p.humans:
                matrix[i, j] = p.humans[r]
    return Alignment(
        study=study, judge=judge, points=points,
        overall=correlate([p.judge for p in paired], [p.human_mean for p in paired], "the judge", "the humans"),
        per_category=_group(paired, lambda p: p.category),
        per_family=_group(paired, lambda p: p.family),
        per_evaluator=per_evaluator,
        reliability=krippendorff_interval(matrix),
        skipped={"no_judge_score": sum(p.judge is None and bool(p.humans) for p in points),
                 "no_human_score": sum(p.judge is not None and not p.humans for p in points),
                 "neither": sum(p.judge is None and not p.humans for p in points)},
    )


def collect(store, study_id: int, judge: str | None) -> list[Point]:
    """Points for a study from a ``Store``: latest human scores and the judge's latest scores
    (none with ``judge`` None)."""
    points = {s["id"]: Point(s["id"], s["key"], s["method"], s["prompt"], s["category"], s["family"], None)
              for s in store.sequences(study_id)}
    for a in (store.assessments(study_id, judge) if judge is not None else []):
        points[a["sequence_id"]].judge = float(a["score"])
    for row in store.rating_rows(study_id, latest_only=True):
        points[row["sequence_id"]].humans[row["rater"]] = float(row["score"])
    return list(points.values())


def align_store(store, study_name: str | None = None, judge: str | None = None) -> Alignment:
    """The whole analysis for one study of a store. ``judge`` may be left out when the study
    has assessments from exactly one judge; with none at all the result has ``judge`` None and
    only the agreement among raters (``reliability``)."""
    from motionscope.engine.rating.store import StoreError

    study = store.study(study_name)
    judges = store.judges(study.id)
    if judge is None and not judges:
        return analyse(collect(store, study.id, None), study.name, None)
    if judge is None:
        if len(judges) != 1:
            raise StoreError(f"{store.path}: study '{study.name}' has assessments from "
                             f"{len(judges)} judges ({', '.join(judges) or 'none'}); name one with --judge")
        judge = judges[0]
    elif judge not in judges:
        raise StoreError(f"{store.path}: study '{study.name}' has no assessments by judge '{judge}' "
                         f"(has: {', '.join(judges) or 'none'}; run `motionscope judge` first)")
    return analyse(collect(store, study.id, judge), study.name, judge)
