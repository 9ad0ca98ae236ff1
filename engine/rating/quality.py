"""How much to trust each rater: gold accuracy, test-retest consistency on repeat trials, side
bias, time per item, and the flags a study lead acts on.

Measures, per rater, from the latest revision of each trial (``trial_records``):

- **gold accuracy** per rubric dimension: on gold motions (``StudyItem.gold``), the share of
  known labels the rater gave, with a Wilson 95 % interval; and on gold trials whose two
  motions' known labels rank them (more points over the dimensions known for both), whether
  the preference named the better one (``preference``). The judge gets the same check.
- **repeat consistency** (test-retest): each repeat trial shows a trial's two motions again,
  sides swapped; per motion, the two scores (mean |difference|, share identical, share within
  1) and labels (share identical per dimension), and whether the preference followed the
  motion (A preferred, then A preferred on the other side). Pooled over raters, Krippendorff's
  alpha (interval) between first and second scores (``retest_reliability``).
- **side bias**: of the preferences for a side, the share for the left one (two-sided
  binomial test against 1/2), and how much more the rater scored the left motion than the
  right one beyond what the other raters gave the same two motions (per trial
  ``(left - right) - (others' left - others' right)``, Wilcoxon signed-rank test against 0;
  the raw difference would mostly measure which motion the random sides put on the left).
  An unbiased rater sits near 1/2 and 0.
- **time per item**: the seconds a rater spent on a trial (summed over its revisions, as the
  desktop screen and the web page record them): median and quartiles.

Flags (``QualityThresholds``; each flag says its numbers):

- ``click_through``: median time per item below ``fast_ratio`` (0.4) of the other raters'
  median **and** gold accuracy below ``low_gold`` (0.6) -- the pattern of clicking through;
  each half alone is flagged ``fast`` or ``low_gold_accuracy``;
- ``side_bias``: binomial p < ``side_bias_p`` (0.01) over at least ``min_trials`` (8)
  preferences, or Wilcoxon p < 0.01 on the left-minus-right score differences of as many trials;
- ``inconsistent``: over at least 2 repeat pairs, a mean |score difference| above
  ``max_retest_diff`` (2 points of 10), or, over at least 3 repeat preferences, fewer than
  half following the motion;
- ``low_agreement``: against the mean of the other raters, Pearson r below ``min_agreement``
  (0.4) over at least ``min_trials`` motions, or one constant score;
- ``no_ratings``: enrolled and nothing rated yet.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any, Mapping, Sequence, TYPE_CHECKING

import numpy as np
from scipy import stats

from motionscope.engine.rating.agreement import RESAMPLES, SEED, Reliability, reliability, wilson_interval

if TYPE_CHECKING:
    from motionscope.engine.rating.rubric import Rubric
    from motionscope.engine.rating.store import Store


@dataclass(frozen=True)
class QualityThresholds:
    fast_ratio: float = 0.4  #: median time below this share of the other raters' median: fast
    low_gold: float = 0.6  #: gold accuracy (every known label pooled) below this: low
    min_gold: int = 5  #: gold checks needed before accuracy is judged
    side_bias_p: float = 0.01  #: binomial / Wilcoxon p below this: side bias
    min_trials: int = 8  #: trials needed to judge side bias or agreement, 5 for speed
    max_retest_diff: float = 2.0  #: mean |score difference| on repeats above this: inconsistent
    min_agreement: float = 0.4  #: Pearson r against the other raters' mean below this: low


# ---------------------------------------------------------------------------- what was rated
@dataclass
class TrialRecord:
    """One trial of one rater, with the latest revision of its rating (if any)."""

    assignment_id: int
    rater: str
    position: int
    item: str
    multi_action: bool
    sequences: dict[str, int]  #: side -> sequence id
    repeat_of: int | None  #: the assignment a repeat trial shows again
    scores: dict[str, int] = field(default_factory=dict)
    labels: dict[str, dict[str, str]] = field(default_factory=dict)
    preference: str | None = None
    time_s: float = 0.0  #: seconds over all revisions
    revisions: int = 0
    client: str | None = None
    submitted_at: str | None = None

    @property
    def rated(self) -> bool:
        return self.revisions > 0


def trial_records(store: Store, study_id: int) -> list[TrialRecord]:
    """Every rater's trials, rated or not, in presentation order."""
    design = store.study_design(study_id)
    records: dict[int, TrialRecord] = {}
    for rater in store.raters(study_id):
        for a in store.assignments(study_id, rater):
            sides = {side: a.sequence_id(side) for side in a.sides}
            records[a.id] = TrialRecord(
                a.id, rater, a.position, a.item_key, a.multi_action, sides, design.repeat_of.get(a.id)
            )
    seen_revisions: set[tuple[int, int]] = set()
    for row in store.rating_rows(study_id, latest_only=False):
        t = records[row["assignment_id"]]
        if (t.assignment_id, row["revision"]) not in seen_revisions:
            seen_revisions.add((t.assignment_id, row["revision"]))
            t.time_s += float(row["time_spent_s"] or 0.0)
        if row["revision"] >= t.revisions:  # rows come in revision order: the last one wins
            t.revisions = row["revision"]
            t.scores[row["side"]] = int(row["score"])
            t.labels[row["side"]] = dict(row["labels"])
            t.preference, t.client, t.submitted_at = row["preference"], row["client"], row["submitted_at"]
    return sorted(records.values(), key=lambda t: (t.rater, t.position))


# ---------------------------------------------------------------------------- gold
@dataclass
class Share:
    """``correct`` of ``n`` checks, the share and its Wilson 95 % interval."""

    n: int
    correct: int
    share: float | None
    ci: tuple[float, float] | None

    @classmethod
    def of(cls, correct: int, n: int) -> "Share":
        return cls(n, correct, correct / n if n else None, wilson_interval(correct, n))


def _gold_preference(t: TrialRecord, gold: Mapping[int, Mapping[str, str]], rubric: Rubric) -> str | None:
    """The side whose gold labels give more points over the dimensions known for both."""
    if len(t.sequences) < 2 or not all(s in gold for s in t.sequences.values()):
        return None
    left, right = gold[t.sequences["left"]], gold[t.sequences["right"]]
    common = set(left) & set(right)
    if not common:
        return None
    pts = {
        side: sum(rubric.dimension(d).points(g[d]) for d in common) for side, g in (("left", left), ("right", right))
    }
    if pts["left"] == pts["right"]:
        return None
    return "left" if pts["left"] > pts["right"] else "right"


def gold_accuracy(
    records: Sequence[TrialRecord], gold: Mapping[int, Mapping[str, str]], rubric: Rubric
) -> dict[str, dict]:
    """rater -> {"overall": Share, "dimensions": {dim: Share}, "preference": Share} over the
    rater's rated gold motions (raters with no gold rating get empty shares)."""
    out: dict[str, dict] = {}
    for rater in sorted({t.rater for t in records}):
        hits: dict[str, list[int]] = {d: [0, 0] for d in rubric.keys}
        pref = [0, 0]
        for t in records:
            if t.rater != rater or not t.rated:
                continue
            for side, seq in t.sequences.items():
                for dim, label in gold.get(seq, {}).items():
                    hits[dim][1] += 1
                    hits[dim][0] += int(t.labels.get(side, {}).get(dim) == label)
            better = _gold_preference(t, gold, rubric)
            if better is not None and t.preference is not None:
                pref[1] += 1
                pref[0] += int(t.preference == better)
        dims = {d: Share.of(c, n) for d, (c, n) in hits.items() if n}
        out[rater] = {
            "overall": Share.of(sum(c for c, _ in hits.values()), sum(n for _, n in hits.values())),
            "dimensions": dims,
            "preference": Share.of(*pref),
        }
    return out


def judge_gold_accuracy(assessments: Sequence[Mapping], gold: Mapping[int, Mapping[str, str]]) -> dict:
    """The judge's labels against gold, over the dimensions it judged."""
    hits: dict[str, list[int]] = {}
    for a in assessments:
        for dim, label in gold.get(a["sequence_id"], {}).items():
            if dim in a["labels"]:
                h = hits.setdefault(dim, [0, 0])
                h[1] += 1
                h[0] += int(a["labels"][dim] == label)
    return {
        "overall": Share.of(sum(c for c, _ in hits.values()), sum(n for _, n in hits.values())),
        "dimensions": {d: Share.of(c, n) for d, (c, n) in sorted(hits.items())},
    }


def gold_summary(store: Store, study_id: int, judge: str | None = None) -> dict[str, Any]:
    """JSON-ready gold accuracy of every rater (and of ``judge``) for ``align``."""
    design = store.study_design(study_id)
    if not design.gold:
        return {}
    rubric = store.study(next(s.name for s in store.studies() if s.id == study_id)).rubric
    raters = gold_accuracy(trial_records(store, study_id), design.gold, rubric)
    out: dict[str, Any] = {"raters": {r: _plain(v) for r, v in raters.items()}}
    if judge is not None:
        out["judge"] = _plain(judge_gold_accuracy(store.assessments(study_id, judge), design.gold))
    return out


def _plain(v: Any):
    if isinstance(v, Share):
        return asdict(v)
    if isinstance(v, dict):
        return {k: _plain(x) for k, x in v.items()}
    return v


# ---------------------------------------------------------------------------- repeats
@dataclass
class RetestStats:
    pairs: int  #: repeat trials rated together with their original
    scores: int  #: motions compared (two per pair)
    mean_abs_diff: float | None
    identical: float | None  #: share of motions given the same score both times
    within_one: float | None
    labels: dict[str, float]  #: dimension -> share of identical labels
    preference: Share  #: preference followed the motion


def repeat_pairs(records: Sequence[TrialRecord]) -> list[tuple[TrialRecord, TrialRecord]]:
    """(original, repeat) pairs of rated trials."""
    by_id = {t.assignment_id: t for t in records}
    return [
        (by_id[t.repeat_of], t)
        for t in records
        if t.repeat_of is not None and t.rated and t.repeat_of in by_id and by_id[t.repeat_of].rated
    ]


SWAPPED = {"left": "right", "right": "left", "tie": "tie"}


def repeat_consistency(records: Sequence[TrialRecord]) -> dict[str, RetestStats]:
    out = {}
    pairs = repeat_pairs(records)
    for rater in sorted({t.rater for t in records}):
        mine = [(o, r) for o, r in pairs if o.rater == rater]
        diffs, same_labels, pref = [], {}, [0, 0]  # type: list[float], dict[str, list[bool]], list[int]
        for o, r in mine:
            for side, seq in o.sequences.items():
                other = next(s for s, q in r.sequences.items() if q == seq)
                diffs.append(abs(o.scores[side] - r.scores[other]))
                for dim, label in o.labels.get(side, {}).items():
                    if dim in r.labels.get(other, {}):
                        same_labels.setdefault(dim, []).append(label == r.labels[other][dim])
            if o.preference is not None and r.preference is not None:
                pref[1] += 1
                pref[0] += int(SWAPPED[o.preference] == r.preference)
        d = np.asarray(diffs, float)
        out[rater] = RetestStats(
            len(mine),
            int(d.size),
            float(d.mean()) if d.size else None,
            float((d == 0).mean()) if d.size else None,
            float((d <= 1).mean()) if d.size else None,
            {k: float(np.mean(v)) for k, v in sorted(same_labels.items())},
            Share.of(*pref),
        )
    return out


def retest_reliability(records: Sequence[TrialRecord], resamples: int = RESAMPLES, seed: int = SEED) -> Reliability:
    """Krippendorff's alpha (interval) between first and second scores of every repeated
    motion, all raters pooled: units are (rater, motion), the two showings its two values."""
    first, second = [], []
    for o, r in repeat_pairs(records):
        for side, seq in o.sequences.items():
            other = next(s for s, q in r.sequences.items() if q == seq)
            first.append(o.scores[side])
            second.append(r.scores[other])
    data = np.array([first, second], float) if first else np.full((2, 0), np.nan)
    return reliability(data, "interval", resamples, seed)


# ---------------------------------------------------------------------------- side bias and time
@dataclass
class SideBias:
    trials: int  #: rated two-motion trials
    left: int
    right: int
    tie: int
    left_share: float | None  #: left / (left + right)
    left_share_ci: tuple[float, float] | None
    p_preference: float | None  #: two-sided binomial test of left vs right against 1/2
    score_trials: int  #: trials whose two motions the other raters scored too
    score_diff: float | None  #: mean of (left - right) - (the others' left - right)
    p_score: float | None  #: Wilcoxon signed-rank test of those differences against 0


def _others_mean(records: Sequence[TrialRecord]) -> dict[tuple[int, str], float]:
    """(sequence id, rater) -> the mean score the *other* raters gave that sequence (first showings)."""
    scores: dict[int, dict[str, int]] = {}
    for t in records:
        if t.rated and t.repeat_of is None:
            for side, seq in t.sequences.items():
                scores.setdefault(seq, {})[t.rater] = t.scores[side]
    out = {}
    for seq, by_rater in scores.items():
        for rater in {t.rater for t in records}:
            others = [v for r, v in by_rater.items() if r != rater]
            if others:
                out[(seq, rater)] = float(np.mean(others))
    return out


def side_bias(records: Sequence[TrialRecord]) -> dict[str, SideBias]:
    """Preferences for the left side, and scores of the left motion beyond what the other
    raters gave the same two motions (so the motions' own quality, which the random sides
    spread over left and right, does not count as bias)."""
    others = _others_mean(records)
    out = {}
    for rater in sorted({t.rater for t in records}):
        two = [t for t in records if t.rater == rater and t.rated and len(t.sequences) == 2]
        prefs = [t.preference for t in two]
        left, right, tie = prefs.count("left"), prefs.count("right"), prefs.count("tie")
        decided = left + right
        p_pref = float(stats.binomtest(left, decided, 0.5).pvalue) if decided else None
        diffs = []
        for t in two:
            lk, rk = (t.sequences["left"], rater), (t.sequences["right"], rater)
            if lk in others and rk in others:
                diffs.append((t.scores["left"] - t.scores["right"]) - (others[lk] - others[rk]))
        d = np.asarray(diffs, float)
        p_score = None
        if d.size and np.any(np.abs(d) > 1e-9):
            p_score = float(stats.wilcoxon(d, zero_method="wilcox").pvalue)
        elif d.size:
            p_score = 1.0
        out[rater] = SideBias(
            len(two),
            left,
            right,
            tie,
            left / decided if decided else None,
            wilson_interval(left, decided),
            p_pref,
            int(d.size),
            float(d.mean()) if d.size else None,
            p_score,
        )
    return out


@dataclass
class TimeStats:
    trials: int
    median_s: float | None
    q1_s: float | None
    q3_s: float | None
    others_median_s: float | None  #: median over every other rater's trials


def time_per_item(records: Sequence[TrialRecord]) -> dict[str, TimeStats]:
    rated = [t for t in records if t.rated]
    out = {}
    for rater in sorted({t.rater for t in records}):
        mine = np.array([t.time_s for t in rated if t.rater == rater], float)
        others = np.array([t.time_s for t in rated if t.rater != rater], float)
        q = np.quantile(mine, [0.25, 0.5, 0.75]) if mine.size else [None] * 3
        out[rater] = TimeStats(
            int(mine.size), _f(q[1]), _f(q[0]), _f(q[2]), float(np.median(others)) if others.size else None
        )
    return out


def _f(v: Any) -> float | None:
    return None if v is None else float(v)


# ---------------------------------------------------------------------------- flags
@dataclass
class Flag:
    code: str
    message: str


def rater_flags(
    rater: str,
    rated: int,
    time: TimeStats,
    gold: dict | None,
    bias: SideBias,
    retest: RetestStats,
    agreement: Any,
    limits: QualityThresholds | None = None,
) -> list[Flag]:
    """The flags of one rater (see the module docstring); ``agreement`` is the rater's
    ``Correlation`` against the other raters' mean."""
    limits = limits or QualityThresholds()
    if rated == 0:
        return [Flag("no_ratings", f"{rater} has not rated anything yet")]
    flags = []
    fast = (
        time.median_s is not None
        and time.others_median_s
        and time.trials >= 5
        and time.median_s < limits.fast_ratio * time.others_median_s
    )
    g = gold["overall"] if gold else None
    low_gold = g is not None and g.n >= limits.min_gold and g.share < limits.low_gold
    speed = f"median {time.median_s:.1f} s per item against {time.others_median_s:.1f} s for the others" if fast else ""
    accuracy = f"gold accuracy {g.correct}/{g.n} = {g.share:.0%}" if low_gold else ""
    if fast and low_gold:
        flags.append(Flag("click_through", f"{speed}, and {accuracy}: likely clicking through"))
    elif fast:
        flags.append(Flag("fast", f"{speed} (gold accuracy is not low)"))
    elif low_gold:
        flags.append(Flag("low_gold_accuracy", f"{accuracy} (below {limits.low_gold:.0%})"))
    side = []
    if (
        bias.left + bias.right >= limits.min_trials
        and bias.p_preference is not None
        and bias.p_preference < limits.side_bias_p
    ):
        side.append(
            f"preferred the left motion {bias.left} times of {bias.left + bias.right} "
            f"(binomial p = {bias.p_preference:.2g})"
        )
    if bias.score_trials >= limits.min_trials and bias.p_score is not None and bias.p_score < limits.side_bias_p:
        side.append(
            f"scored the left motion {abs(bias.score_diff):.1f} points "
            f"{'higher' if bias.score_diff > 0 else 'lower'} against the right than the other raters did "
            f"(Wilcoxon p = {bias.p_score:.2g}, {bias.score_trials} trials)"
        )
    if side:
        flags.append(Flag("side_bias", "; ".join(side)))
    retest_bits = []
    if retest.pairs >= 2 and retest.mean_abs_diff is not None and retest.mean_abs_diff > limits.max_retest_diff:
        retest_bits.append(
            f"scores of the same motion differ by {retest.mean_abs_diff:.1f} points on average "
            f"over {retest.pairs} repeats"
        )
    p = retest.preference
    if p.n >= 3 and p.share < 0.5:
        retest_bits.append(f"the preference followed the motion in {p.correct} of {p.n} repeats")
    if retest_bits:
        flags.append(Flag("inconsistent", "; ".join(retest_bits)))
    if agreement is not None:
        if agreement.status == "constant" and agreement.n >= limits.min_trials:
            flags.append(Flag("low_agreement", agreement.reason))
        elif agreement.ok and agreement.n >= limits.min_trials and agreement.pearson_r < limits.min_agreement:
            flags.append(
                Flag(
                    "low_agreement",
                    f"r = {agreement.pearson_r:.2f} against the other raters' mean over {agreement.n} motions",
                )
            )
    return flags
