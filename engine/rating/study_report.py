"""The study report (``motionscope study report STORE``): the page a study lead opens every day
while a study runs -- progress per rater, how much to trust each one (gold accuracy, repeat
consistency, side bias, time per item, agreement with the others, flags), and the final
Krippendorff's alpha and judge-human r with their intervals.

``study_quality(store, ...)`` computes everything (``StudyQuality``, ``to_dict()`` for
``--json``); ``render_html`` lays it out as one self-contained HTML file (matplotlib plots
embedded as PNG). What counts where: agreement (alpha, r, each rater against the others)
uses each sequence's first showing and leaves gold items out; gold items give gold accuracy,
repeat trials give test-retest consistency; side bias and time per item use every trial.
"""

from __future__ import annotations

import base64
import html
from dataclasses import asdict, dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, TYPE_CHECKING

import numpy as np

from motionscope.engine.rating import quality as Q
from motionscope.engine.rating.agreement import RESAMPLES, SEED, Reliability
from motionscope.engine.rating.alignment import Alignment, Correlation, align_store, collect, human_agreement
from motionscope.engine.rating.report import (
    ALPHA_NOTE,
    STYLE,
    _corr_table,
    _number,
    _png,
    _scatter,
    _signed,
    alpha_table,
    ci_text,
    gold_table,
    interval_text,
    write_text_atomic,
)

if TYPE_CHECKING:
    from motionscope.engine.rating.quality import Flag, Share
    from motionscope.engine.rating.store import Store

FLAG_TEXT = {
    "click_through": "clicking through?",
    "fast": "fast",
    "low_gold_accuracy": "low gold accuracy",
    "side_bias": "side bias",
    "inconsistent": "inconsistent on repeats",
    "low_agreement": "disagrees with others",
    "no_ratings": "no ratings yet",
}


@dataclass
class RaterQuality:
    rater: str
    done: int
    total: int
    repeats_done: int
    repeats_total: int
    gold_done: int
    gold_total: int
    last_rating: str | None
    clients: list[str]
    time: Q.TimeStats
    gold: dict | None
    retest: Q.RetestStats
    side: Q.SideBias
    agreement: Correlation  #: against the mean of the other raters
    flags: list[Q.Flag]


@dataclass
class StudyQuality:
    study: str
    rubric: str
    dimensions: list[str]
    design: dict[str, Any]
    generated_at: str
    thresholds: Q.QualityThresholds
    raters: list[RaterQuality]
    alpha_levels: dict[str, Reliability]
    alpha_dimensions: dict[str, dict[str, Reliability]]
    retest: Reliability
    excluded: dict[str, int]
    judge: str | None = None
    judges: list[str] = field(default_factory=list)
    alignment: Alignment | None = None
    judge_gold: dict | None = None
    resamples: int = RESAMPLES

    @property
    def flagged(self) -> list[RaterQuality]:
        """Raters with a quality flag (not counting "no ratings yet")."""
        return [r for r in self.raters if any(f.code != "no_ratings" for f in r.flags)]

    @property
    def not_started(self) -> list[RaterQuality]:
        return [r for r in self.raters if r.done == 0]

    def to_dict(self) -> dict[str, Any]:
        out = {
            "study": self.study,
            "rubric": self.rubric,
            "design": self.design,
            "generated_at": self.generated_at,
            "thresholds": asdict(self.thresholds),
            "excluded": self.excluded,
            "progress": {"done": sum(r.done for r in self.raters), "total": sum(r.total for r in self.raters)},
            "raters": {r.rater: _plain(asdict(r)) for r in self.raters},
            "flags": {r.rater: [asdict(f) for f in r.flags] for r in self.raters if r.flags},
            "krippendorff_alpha_levels": {k: asdict(v) for k, v in self.alpha_levels.items()},
            "krippendorff_alpha_dimensions": {
                d: {k: asdict(v) for k, v in lv.items()} for d, lv in self.alpha_dimensions.items()
            },
            "test_retest_alpha": asdict(self.retest),
            "judge": self.judge,
            "judges": self.judges,
            "judge_gold": self.judge_gold,
        }
        if self.alignment is not None:
            a = self.alignment
            out["alignment"] = {
                "n_paired": len(a.paired()),
                "overall": asdict(a.overall),
                "per_category": {k: asdict(v) for k, v in a.per_category.items()},
                "per_evaluator": {k: asdict(v) for k, v in a.per_evaluator.items()},
            }
        return out


def _plain(v: Any):
    if isinstance(v, dict):
        return {k: _plain(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    return v


def study_quality(
    store: Store,
    study_name: str | None = None,
    judge: str | None = None,
    thresholds: Q.QualityThresholds | None = None,
    resamples: int = RESAMPLES,
    seed: int = SEED,
    alignment: Alignment | None = None,
) -> StudyQuality:
    """Everything the study report shows. ``judge``: whose scores to align with the humans
    (default: the study's only judge; none when it has none or several); ``alignment``: that
    judge's ``align_store`` result when the caller has it already."""
    from motionscope.engine.rating.store import StoreError

    thresholds = thresholds or Q.QualityThresholds()
    study = store.study(study_name)
    design = store.study_design(study.id)
    raters = store.raters(study.id)
    records = Q.trial_records(store, study.id)
    judges = store.judges(study.id)
    if judge is not None and judge not in judges:
        raise StoreError(
            f"{store.path}: study '{study.name}' has no assessments by judge '{judge}' "
            f"(has: {', '.join(judges) or 'none'})"
        )
    if judge is None and len(judges) == 1:
        judge = judges[0]
    if judge and (alignment is None or alignment.judge != judge):
        alignment = align_store(store, study.name, judge, resamples, seed)
    elif not judge:
        alignment = None
    if alignment is not None:
        levels, dims, loo, excluded = (
            alignment.reliability_levels,
            alignment.reliability_dimensions,
            alignment.per_rater_vs_others,
            alignment.excluded,
        )
    else:
        points, excluded = collect(store, study.id, None)
        levels, dims, loo = human_agreement(points, raters, study.rubric, resamples, seed)
    gold = Q.gold_accuracy(records, design.gold, study.rubric) if design.gold else {}
    retest = Q.repeat_consistency(records)
    side = Q.side_bias(records)
    times = Q.time_per_item(records)
    out = []
    for r in raters:
        mine = [t for t in records if t.rater == r]
        rated = [t for t in mine if t.rated]
        reps = [t for t in mine if t.repeat_of is not None]
        golds = [t for t in mine if t.item in design.gold_items]
        flags = Q.rater_flags(r, len(rated), times[r], gold.get(r), side[r], retest[r], loo.get(r), thresholds)
        out.append(
            RaterQuality(
                r,
                len(rated),
                len(mine),
                sum(t.rated for t in reps),
                len(reps),
                sum(t.rated for t in golds),
                len(golds),
                max((t.submitted_at for t in rated), default=None),
                sorted({t.client for t in rated if t.client}),
                times[r],
                gold.get(r),
                retest[r],
                side[r],
                loo[r],
                flags,
            )
        )
    judge_gold = None
    if judge and design.gold:
        judge_gold = Q.judge_gold_accuracy(store.assessments(study.id, judge), design.gold)
    plan = {
        "items": len(store.items(study.id)),
        "gold_items": len(design.gold_items),
        "core_items": design.core_items,
        "raters_per_item": design.raters_per_item,
        "repeats_per_rater": design.repeats,
        "repeat_gap": design.repeat_gap,
        "seed": study.seed,
        "raters": raters,
    }
    return StudyQuality(
        study.name,
        study.rubric.identity,
        list(study.rubric.keys),
        plan,
        datetime.now(timezone.utc).isoformat(timespec="seconds"),
        thresholds,
        out,
        levels,
        dims,
        Q.retest_reliability(records, resamples, seed),
        excluded,
        judge,
        judges,
        alignment,
        judge_gold,
        resamples,
    )


# ---------------------------------------------------------------------------- figures
def figures(q: StudyQuality) -> dict[str, bytes]:
    """PNG bytes: ``raters`` (time per item and left share per rater), and
    ``scatter`` (judge vs humans with the fit's band) when a judge is aligned."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    out: dict[str, bytes] = {}
    if not any(r.done for r in q.raters):
        return out
    names = [r.rater for r in q.raters]
    colours = ["#d62728" if r in q.flagged else "#4c72b0" for r in q.raters]
    fig, axes = plt.subplots(1, 2, figsize=(10.5, 3.3))
    ax = axes[0]
    medians = [r.time.median_s for r in q.raters]
    y = np.arange(len(names))
    for i, r in enumerate(q.raters):
        if r.time.median_s is None:
            continue
        ax.plot([r.time.q1_s, r.time.q3_s], [i, i], color=colours[i], lw=5, alpha=0.35, solid_capstyle="butt")
        ax.plot([r.time.median_s], [i], "o", color=colours[i])
    rated = [m for m in medians if m is not None]
    if rated:
        study_median = float(np.median(rated))
        ax.axvline(
            study_median, color="#777", ls="--", lw=0.8, label=f"median of the raters' medians ({study_median:.0f} s)"
        )
        ax.axvline(
            q.thresholds.fast_ratio * study_median,
            color="#d62728",
            ls=":",
            lw=0.8,
            label=f"{q.thresholds.fast_ratio:g} of it: fast",
        )
        ax.set_xscale("log")
        from matplotlib.ticker import FixedLocator, NullFormatter, ScalarFormatter

        lo = min(r.time.q1_s for r in q.raters if r.time.q1_s is not None)
        hi = max(r.time.q3_s for r in q.raters if r.time.q3_s is not None)
        ticks = [v for v in (0.5, 1, 2, 5, 10, 20, 50, 100, 200, 500, 1000, 2000) if lo / 2.5 <= v <= hi * 2.5]
        ax.xaxis.set_major_locator(FixedLocator(ticks))
        ax.xaxis.set_major_formatter(ScalarFormatter())
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_xlim(min(lo, q.thresholds.fast_ratio * study_median) / 1.5, hi * 1.5)
        ax.legend(fontsize=7, frameon=False, loc="lower right")
    ax.set_yticks(y, names, fontsize=8)
    ax.invert_yaxis()
    ax.set_xlabel("seconds per item (median, quartiles; log scale)")
    ax.set_title("time per item", fontsize=10)
    ax.grid(axis="x", alpha=0.25, which="both")

    ax = axes[1]
    for i, r in enumerate(q.raters):
        if r.side.left_share is None:
            continue
        lo, hi = r.side.left_share_ci
        ax.plot([lo, hi], [i, i], color=colours[i], lw=2)
        ax.plot([r.side.left_share], [i], "o", color=colours[i])
    ax.axvline(0.5, color="#777", ls="--", lw=0.8)
    ax.set_xlim(-0.03, 1.03)
    ax.set_yticks(y, names, fontsize=8)
    ax.invert_yaxis()
    ax.set_xlabel("share of preferences for the left motion (95% Wilson CI)")
    ax.set_title("side bias", fontsize=10)
    ax.grid(axis="x", alpha=0.25)
    fig.tight_layout()
    out["raters"] = _png(fig)

    if q.alignment is not None and q.alignment.paired():
        fig, ax = plt.subplots(figsize=(5.2, 4.4))
        _scatter(ax, q.alignment.paired(), f"{q.judge} vs humans", q.alignment.overall)
        out["scatter"] = _png(fig)
    return out


# ---------------------------------------------------------------------------- HTML
def _esc(v: Any) -> str:
    return html.escape(str(v))


def _card(title: str, value: str, sub: str = "", tone: str = "") -> str:
    return (
        f"<div class='card {tone}'><div class='card-title'>{_esc(title)}</div><div class='card-value'>{value}</div>"
        f"<div class='card-sub'>{sub}</div></div>"
    )


def _alpha_headline(rel: Reliability) -> tuple[str, str]:
    if rel.alpha is None:
        return _esc(rel.status), _esc(rel.reason)
    return _number(rel.alpha, 3), f"95% CI {interval_text(rel.ci)} · {rel.pairable_units} sequences rated by 2+"


def _pct(share: Share | None) -> str:
    if share is None or not share.n:
        return "–"
    return f"{share.share:.0%} <span class='ci'>({share.correct}/{share.n})</span>"


def _rater_rows(q: StudyQuality) -> str:
    rows = []
    for r in q.raters:
        bar = (r.done / r.total) if r.total else 0.0
        g = r.gold["overall"] if r.gold else None
        ret = r.retest
        side = r.side
        agree = r.agreement
        agree_text = (
            f"{_number(agree.pearson_r)} <span class='ci'>{interval_text(agree.pearson_boot)}</span>"
            if agree.ok
            else f"<span class='ci'>{_esc(agree.status)}</span>"
        )
        flags = "".join(_chip(f) for f in r.flags) or "<span class='ok'>none</span>"
        last = _esc(r.last_rating[5:16].replace("T", " ")) if r.last_rating else "–"
        side_text = (
            f"{side.left_share:.0%}<span class='ci'> ({side.p_preference:.2g})</span>"
            if side.left_share is not None
            else "–"
        )
        clients = f"<br><span class='ci'>{_esc(', '.join(r.clients))}</span>" if r.clients else ""
        rows.append(
            f"<tr class='{'flagged' if r in q.flagged else ''}'><td><b>{_esc(r.rater)}</b></td>"
            f"<td><div class='bar'><div style='width:{100 * bar:.0f}%'></div></div> {r.done}/{r.total}"
            f"<br><span class='ci'>gold {r.gold_done}/{r.gold_total} · repeats {r.repeats_done}/{r.repeats_total}</span></td>"
            f"<td>{last}{clients}</td>"
            f"<td>{_number(r.time.median_s, 1) if r.time.median_s is not None else '–'}</td>"
            f"<td>{_pct(g)}</td>"
            f"<td>{_number(ret.mean_abs_diff, 1) if ret.mean_abs_diff is not None else '–'}"
            f"<span class='ci'> ({ret.pairs})</span><br>{_pct(ret.preference)}</td>"
            f"<td>{side_text}<br>{_signed(side.score_diff, 1) if side.score_diff is not None else '–'}</td>"
            f"<td>{agree_text}</td><td>{flags}</td></tr>"
        )
    head = (
        "<tr><th>rater</th><th>rated</th><th>last rating<br>(UTC) · client</th><th>median s<br>per item</th>"
        "<th>gold<br>accuracy</th><th>repeats: mean |Δscore|<br>preference kept</th>"
        "<th>left preferred (p)<br>left − right score<br>beyond the others'</th>"
        "<th>r vs others<br>[95% CI]</th><th>flags</th></tr>"
    )
    return f"<table class='raters'>{head}{''.join(rows)}</table>"


def _flag_list(q: StudyQuality) -> str:
    waiting = f"<p>Not started yet: {_esc(', '.join(r.rater for r in q.not_started))}.</p>" if q.not_started else ""
    if not q.flagged:
        return "<p class='good'>No rater is flagged.</p>" + waiting
    items = "".join(
        f"<li><b>{_esc(r.rater)}</b>: "
        + "; ".join(f"{_chip(f, title=False)} {_esc(f.message)}" for f in r.flags)
        + "</li>"
        for r in q.flagged
    )
    return f"<ul class='flags'>{items}</ul>{waiting}"


def _chip(flag: Flag, title: bool = True) -> str:
    kind = "flag idle" if flag.code == "no_ratings" else "flag"
    hover = f" title='{_esc(flag.message)}'" if title else ""
    return f"<span class='{kind}'{hover}>{_esc(FLAG_TEXT.get(flag.code, flag.code))}</span>"


def _retest_table(q: StudyQuality) -> str:
    dims = q.dimensions
    head = (
        "<tr><th>rater</th><th>repeat pairs</th><th>motions</th><th>mean |Δscore|</th><th>identical</th>"
        "<th>within 1</th>" + "".join(f"<th>{_esc(d)} same</th>" for d in dims) + "<th>preference kept</th></tr>"
    )
    rows = []
    for r in q.raters:
        t = r.retest
        pct = lambda v: f"{v:.0%}" if v is not None else "–"  # noqa: E731
        rows.append(
            f"<tr><td>{_esc(r.rater)}</td><td>{t.pairs}</td><td>{t.scores}</td>"
            f"<td>{_number(t.mean_abs_diff, 2) if t.mean_abs_diff is not None else '–'}</td>"
            f"<td>{pct(t.identical)}</td><td>{pct(t.within_one)}</td>"
            + "".join(f"<td>{pct(t.labels.get(d))}</td>" for d in dims)
            + f"<td>{_pct(t.preference)}</td></tr>"
        )
    return f"<table>{head}{''.join(rows)}</table>"


REPORT_CSS = """
.cards { display: flex; gap: 12px; flex-wrap: wrap; margin: 1em 0; }
.card { border: 1px solid #ddd; border-radius: 6px; padding: 10px 14px; min-width: 200px; flex: 1; background: #fafafa; }
.card.warn { border-color: #e0a000; background: #fff8e6; } .card.bad { border-color: #d62728; background: #fdecec; }
.card-title { font-size: 0.82em; color: #555; font-weight: 600; }
.card-value { font-size: 1.7em; font-weight: 600; margin: 2px 0; } .card-sub { font-size: 0.82em; color: #555; }
.bar { display: inline-block; width: 70px; height: 8px; background: #e6e6e6; vertical-align: middle; border-radius: 4px; }
.bar div { height: 8px; background: #4c72b0; border-radius: 4px; }
.flag { display: inline-block; background: #d62728; color: white; border-radius: 3px; padding: 0 5px; margin: 1px 2px;
        font-size: 0.85em; white-space: nowrap; }
.flag.idle { background: #999; } .ok, .good { color: #2a7a2a; } tr.flagged td:first-child { border-left: 4px solid #d62728; }
ul.flags li { margin: 0.3em 0; } h2 { margin-top: 1.6em; border-bottom: 1px solid #eee; padding-bottom: 3px; }
table.raters td { white-space: nowrap; } table.raters td:last-child { white-space: normal; text-align: left; }
table.raters th { font-size: 0.92em; } table.raters td:last-child { min-width: 9em; }
"""


def render_html(q: StudyQuality, align_report: str | None = None) -> str:
    figs = {k: base64.b64encode(v).decode() for k, v in figures(q).items()}
    done = sum(r.done for r in q.raters)
    total = sum(r.total for r in q.raters)
    alpha_value, alpha_sub = _alpha_headline(q.alpha_levels["interval"])
    cards = [
        _card("progress", f"{done}/{total}", f"{100 * done / total:.0f}% of the trials rated" if total else ""),
        _card("Krippendorff's α — score, interval", alpha_value, alpha_sub),
    ]
    if q.alignment is not None:
        c = q.alignment.overall
        value = _number(c.pearson_r, 3) if c.ok else _esc(c.status)
        sub = (
            f"95% CI {ci_text(c.ci_low, c.ci_high)} (Fisher z), {interval_text(c.pearson_boot)} (bootstrap) · n = {c.n}"
            if c.ok and c.ci_low is not None
            else _esc(c.reason)
        )
        cards.append(_card(f"r — judge '{q.judge}' vs mean human", value, sub))
    n_flagged = len(q.flagged)
    waiting = f" · not started: {_esc(', '.join(r.rater for r in q.not_started))}" if q.not_started else ""
    cards.append(
        _card(
            "raters flagged",
            f"{n_flagged} of {len(q.raters)}",
            (", ".join(_esc(r.rater) for r in q.flagged) or "none") + waiting,
            "bad" if n_flagged else "",
        )
    )
    d = q.design
    if d["core_items"]:
        overlap = (
            f"planned overlap: {d['core_items']} core items every rater sees, the rest to "
            f"{d['raters_per_item']} rater(s) each"
        )
    elif d["raters_per_item"]:
        overlap = f"each item to {d['raters_per_item']} rater(s), gold items to every rater"
    else:
        overlap = "every rater sees every item"
    repeats = (
        f"{d['repeats_per_rater']} repeat trials per rater (sides swapped, ≥ {d['repeat_gap']} trials later)"
        if d["repeats_per_rater"]
        else "no repeat trials"
    )
    design = (
        f"{d['items']} items ({d['gold_items']} gold), {len(d['raters'])} raters; {overlap}; {repeats}; "
        f"seed {d['seed']}; rubric {_esc(q.rubric)}."
    )
    excluded = ", ".join(f"{v} {k.replace('_', ' ')}" for k, v in q.excluded.items() if v) or "nothing"
    judge_note = ""
    if q.alignment is None:
        judge_note = (
            "<p>No judge scores yet (<code>motionscope judge STORE --judge heuristic</code>)."
            if not q.judges
            else f"<p>{len(q.judges)} judges ({_esc(', '.join(q.judges))}): name one with <code>--judge</code>."
        )
        judge_note += "</p>"
    link = f" · <a href='{_esc(align_report)}'>the alignment report</a>" if align_report else ""
    retest = q.retest
    retest_text = (
        f"{_number(retest.alpha, 3)} {interval_text(retest.ci)} over {retest.pairable_units} repeated motions"
        if retest.alpha is not None
        else _esc(retest.reason)
    )
    alignment_html = ""
    if q.alignment is not None:
        a = q.alignment
        scatter = f"<img alt='scatter' src='data:image/png;base64,{figs['scatter']}'>" if "scatter" in figs else ""
        alignment_html = (
            f"<h2>Judge vs humans</h2>{scatter}"
            f"{_corr_table({'all sequences': a.overall} | a.per_category, 'set')}"
            "<p class='method'>Fisher z: atanh r ± 1.96/√(n−3). Bootstrap: 95% percentile intervals over "
            f"sequences ({q.resamples} resamples). Band: the 95% confidence band of the least-squares line.</p>"
        )
    t = q.thresholds
    raters_figure = (
        f"<img alt='time per item and side bias' src='data:image/png;base64,{figs['raters']}'>"
        if "raters" in figs
        else ""
    )
    return f"""<!doctype html>
<html><head><meta charset="utf-8"><title>Study report — {_esc(q.study)}</title>
<style>{STYLE}{REPORT_CSS}</style></head><body>
<h1>Study report — {_esc(q.study)}</h1>
<p class="method">Generated {_esc(q.generated_at.replace("T", " "))} UTC · {design}{link}</p>
<div class="cards">{"".join(cards)}</div>
<h2>Raters to look at</h2>
{_flag_list(q)}
<h2>Raters</h2>
{_rater_rows(q)}
{raters_figure}
<p class="method">Flags: <b>clicking through?</b> median time per item below {t.fast_ratio:g} × the other raters'
median and gold accuracy below {t.low_gold:.0%} (at least {t.min_gold} gold labels); <b>side bias</b> binomial test of
left vs right preferences, or Wilcoxon test of the left − right score difference beyond the other raters' on the same
motions, p &lt; {t.side_bias_p:g} (at least {t.min_trials}
trials); <b>inconsistent on repeats</b> mean |Δscore| above {t.max_retest_diff:g} over 2+ repeats, or the preference
kept in fewer than half of 3+; <b>disagrees with others</b> r below {t.min_agreement:g} against the mean of the other
raters (at least {t.min_trials} motions). Hover a flag for its numbers.</p>
<h2>Gold accuracy per rubric dimension</h2>
{
        gold_table(
            {
                "raters": {r.rater: _plain(Q._plain(r.gold)) for r in q.raters if r.gold},
                "judge": Q._plain(q.judge_gold) if q.judge_gold else None,
            },
            q.dimensions,
        )
    }
<p class="method">The share of the known labels of gold motions each rater gave (95% Wilson interval), and on gold
pairs whose known labels rank the two motions, how often the better one was preferred.</p>
<h2>Repeat consistency (test–retest)</h2>
<p>Krippendorff's α (interval) between the first and the second score of every repeated motion, all raters pooled:
{retest_text}.</p>
{_retest_table(q)}
<h2>Agreement among raters</h2>
{alpha_table(q.alpha_levels, q.alpha_dimensions)}
<p class="method">{ALPHA_NOTE} Left out: {excluded}.</p>
{alignment_html}{judge_note}
</body></html>
"""


def write_study_report(q: StudyQuality, path: str | Path, align_report: str | None = None) -> Path:
    """Write the HTML report atomically; ``align_report``: an alignment report's href to link to."""
    return write_text_atomic(path, render_html(q, align_report))
