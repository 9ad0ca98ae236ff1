"""The alignment report: one self-contained HTML file, matplotlib plots embedded as PNG.

``figures(alignment)`` returns the plots as PNG bytes (name -> bytes) and ``render_html``
places them with the tables: overall, per category, per action family, per evaluator (against
the judge and against the other raters), Krippendorff's alpha at every level with its
interval, gold accuracy, and the largest judge-human disagreements. The scatter's line is the
least-squares fit with its 95 % confidence band (``agreement.regression_band``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Mapping, Sequence
import base64
import html
import io
from pathlib import Path

import numpy as np

from motionscope.engine.rating.agreement import LEVELS, regression_band
from motionscope.engine.rating.alignment import Alignment, Correlation

if TYPE_CHECKING:
    from motionscope.engine.rating.agreement import Interval, Reliability
    from motionscope.engine.rating.alignment import Point

CATEGORY_COLOURS = {"single": "#1f77b4", "multi": "#d62728"}


def _fmt(v: Any, digits: int = 3) -> str:
    if v is None:
        return "–"
    if isinstance(v, float):
        if v != 0 and abs(v) < 10**-digits:
            return f"{v:.2e}"
        return f"{v + 0.0:.{digits}f}"  # + 0.0: never "-0.000"
    return html.escape(str(v))


def _png(fig: Any) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    import matplotlib.pyplot as plt

    plt.close(fig)
    return buf.getvalue()


def _number(v: float, digits: int = 2) -> str:
    """``v`` rounded, never "-0.00"."""
    v = round(float(v), digits)
    return f"{v + 0.0:.{digits}f}"  # + 0.0 turns -0.0 into 0.0


def _signed(v: float, digits: int = 2) -> str:
    text = _number(v, digits)
    return text if text.startswith("-") or float(text) == 0 else "+" + text


def fit_label(intercept: float, slope: float, y: str = "H", x: str = "G") -> str:
    """``H = 1.23 + 0.87 G`` / ``H = 1.23 − 0.13 G``: one sign per term, no "-0.00"."""
    b = round(float(slope), 2) + 0.0
    return f"{y} = {_number(intercept)} {'−' if b < 0 else '+'} {_number(abs(b))} {x}"


def _scatter(ax: Any, points: Sequence[Point], title_prefix: str, corr: Correlation) -> None:
    g = np.array([p.judge for p in points], float)
    h = np.array([p.human_mean for p in points], float)
    colours = [CATEGORY_COLOURS.get(p.category, "#555555") for p in points]
    # small deterministic jitter: scores are on a grid, identical points would hide each other
    rng = np.random.default_rng(0)
    ax.scatter(g + rng.uniform(-0.08, 0.08, g.size), h, c=colours, s=28, alpha=0.75, edgecolors="none")
    band = regression_band(g, h, np.linspace(0.0, 10.0, 101)) if corr.ok else None
    if band is not None:
        intercept, slope, low, high = band
        xs = np.linspace(0.0, 10.0, 101)
        ax.fill_between(xs, low, high, color="black", alpha=0.12, lw=0, label="95% CI of the fit")
        ax.plot(xs, intercept + slope * xs, color="black", lw=1.2, label=f"fit: {fit_label(intercept, slope)}")
        ax.legend(loc="upper left", fontsize=8, frameon=False)
        title = f"{title_prefix}: r = {_number(corr.pearson_r)} (n = {corr.n})"
    else:
        title = f"{title_prefix}: {corr.status} (n = {corr.n})"
    ax.plot([0, 10], [0, 10], color="#bbbbbb", lw=0.8, ls="--", zorder=0)
    ax.set_xlim(-0.5, 10.5)
    ax.set_ylim(0.5, 10.5)
    ax.set_xlabel("judge score G")
    ax.set_ylabel("mean human score H")
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.25)


def _bars(ax: Any, groups: dict[str, Correlation], title: str) -> None:
    names = list(groups)
    r = [groups[n].pearson_r if groups[n].ok else 0.0 for n in names]
    lo = [
        groups[n].pearson_r - groups[n].ci_low if groups[n].ok and groups[n].ci_low is not None else 0.0 for n in names
    ]
    hi = [
        groups[n].ci_high - groups[n].pearson_r if groups[n].ok and groups[n].ci_high is not None else 0.0
        for n in names
    ]
    x = np.arange(len(names))
    ax.bar(x, r, color=["#4c72b0" if groups[n].ok else "#cccccc" for n in names], yerr=[lo, hi], capsize=4)
    for i, n in enumerate(names):
        label = _number(groups[n].pearson_r) if groups[n].ok else groups[n].status
        top = 0.02 if not groups[n].ok or r[i] < 0 else r[i] + hi[i] + 0.02
        ax.text(i, top, f"{label}\nn={groups[n].n}", ha="center", va="bottom", fontsize=7)
    ax.set_xticks(x, names, rotation=20, ha="right", fontsize=8)
    lows = [groups[n].ci_low for n in names if groups[n].ok and groups[n].ci_low is not None]
    ax.set_ylim(max(-1.05, min([-0.1] + [v - 0.05 for v in lows + r])), 1.25)
    ax.axhline(0, color="black", lw=0.6)
    ax.set_ylabel("Pearson r (95% CI)")
    ax.set_title(title, fontsize=10)
    ax.grid(axis="y", alpha=0.25)


def figures(alignment: Alignment) -> dict[str, bytes]:
    """PNG bytes of the report's plots: ``scatter``, ``categories``, ``evaluators``."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    paired = alignment.paired()
    out = {}
    fig, ax = plt.subplots(figsize=(5.2, 4.6))
    _scatter(ax, paired, f"{alignment.judge} vs humans", alignment.overall)
    handles = [plt.Line2D([], [], marker="o", ls="", color=c, label=k) for k, c in CATEGORY_COLOURS.items()]
    ax.legend(handles=handles + ax.get_legend_handles_labels()[0][:2], loc="lower right", fontsize=8, frameon=False)
    out["scatter"] = _png(fig)

    cats = sorted({p.category for p in paired})
    fig, axes = plt.subplots(1, len(cats) + 1, figsize=(4.2 * (len(cats) + 1), 3.8), squeeze=False)
    for ax, cat in zip(axes[0], cats, strict=False):  # the last axes hold the per-family bars
        _scatter(ax, [p for p in paired if p.category == cat], cat, alignment.per_category[cat])
    _bars(axes[0][-1], alignment.per_family, "per action family")
    fig.tight_layout()
    out["categories"] = _png(fig)

    fig, axes = plt.subplots(1, 2, figsize=(9.5, 3.8))
    _bars(axes[0], alignment.per_evaluator, "each rater vs the judge")
    raters = list(alignment.per_evaluator)
    for i, r in enumerate(raters):
        mine = [p for p in paired if r in p.humans]
        axes[1].scatter(
            [p.judge + 0.1 * (i - len(raters) / 2) for p in mine], [p.humans[r] for p in mine], s=14, alpha=0.7, label=r
        )
    axes[1].set_xlabel("judge score G")
    axes[1].set_ylabel("rater's score")
    axes[1].set_title("per-rater scores", fontsize=10)
    axes[1].legend(fontsize=7, frameon=False, ncol=2)
    axes[1].grid(alpha=0.25)
    fig.tight_layout()
    out["evaluators"] = _png(fig)
    return out


def ci_text(low: float | None, high: float | None, digits: int = 2) -> str:
    return f"[{_number(low, digits)}, {_number(high, digits)}]" if low is not None and high is not None else "–"


def interval_text(interval: Interval | None, digits: int = 2) -> str:
    """A bootstrap ``Interval`` as "[lo, hi]" ("–" when there is none)."""
    return ci_text(interval.low, interval.high, digits) if interval is not None else "–"


def _corr_table(groups: dict[str, Correlation], first: str) -> str:
    head = (
        "<tr><th>{}</th><th>n</th><th>Pearson r</th><th>t</th><th>df</th><th>p</th><th>95% CI (Fisher z)</th>"
        "<th>95% CI (bootstrap)</th><th>Spearman ρ</th><th>ρ 95% CI (bootstrap)</th><th>Kendall τ</th>"
        "<th>status</th></tr>"
    ).format(html.escape(first))
    rows = []
    for name, c in groups.items():
        status = c.status + (f": {html.escape(c.reason)}" if c.reason else "")
        t = "∞" if c.perfect else _fmt(c.t)
        rows.append(
            f"<tr><td>{html.escape(name)}</td><td>{c.n}</td><td>{_fmt(c.pearson_r)}</td><td>{t}</td>"
            f"<td>{_fmt(c.df)}</td><td>{_fmt(c.p)}</td><td>{ci_text(c.ci_low, c.ci_high, 3)}</td>"
            f"<td>{interval_text(c.pearson_boot, 3)}</td><td>{_fmt(c.spearman_rho)}</td>"
            f"<td>{interval_text(c.spearman_boot, 3)}</td><td>{_fmt(c.kendall_tau)}</td><td>{status}</td></tr>"
        )
    return f"<table>{head}{''.join(rows)}</table>"


def alpha_cell(rel: Reliability) -> str:
    if rel.alpha is None:
        return f"<span title='{html.escape(rel.reason)}'>{html.escape(rel.status)}</span>"
    return f"{_number(rel.alpha, 3)} <span class='ci'>{interval_text(rel.ci)}</span>"


def alpha_table(score_levels: dict, dimensions: dict) -> str:
    """Krippendorff's alpha with its 95 % interval: rows the score and each rubric dimension,
    columns the four levels of measurement."""
    head = "<tr><th>variable</th>" + "".join(f"<th>{lv}</th>" for lv in LEVELS) + "<th>units rated by 2+</th></tr>"
    rows = []
    for name, levels in [("score (1–10)", score_levels)] + [(f"{d} (rubric points)", v) for d, v in dimensions.items()]:
        if not levels:
            continue
        any_level = next(iter(levels.values()))
        rows.append(
            f"<tr><td>{html.escape(name)}</td>"
            + "".join(f"<td>{alpha_cell(levels[lv])}</td>" for lv in LEVELS)
            + f"<td>{any_level.pairable_units}</td></tr>"
        )
    return f"<table>{head}{''.join(rows)}</table>"


ALPHA_NOTE = (
    "Krippendorff's α, missing ratings allowed; in brackets a 95% unit-resampling percentile bootstrap "
    "interval (sequences drawn with replacement, 2000 resamples; not Hayes &amp; Krippendorff's "
    "bootstrap over coincidences). Rubric dimensions: nominal and ordinal α on the labels ordered by "
    "their points, interval and ratio α on the points."
)


def gold_table(gold: dict, dims: Sequence[str]) -> str:
    """Gold accuracy per rater (and the judge) per rubric dimension: correct/n and the share."""
    if not gold:
        return "<p>This study has no gold items.</p>"
    rows = dict(gold.get("raters", {}))
    if gold.get("judge"):
        rows["(judge)"] = gold["judge"]
    head = (
        "<tr><th>rater</th><th>all known labels</th>"
        + "".join(f"<th>{html.escape(d)}</th>" for d in dims)
        + "<th>preferred the better motion</th></tr>"
    )

    def cell(share: Mapping[str, Any] | None) -> str:
        if not share or not share["n"]:
            return "–"
        lo, hi = share["ci"]
        return f"{share['correct']}/{share['n']} = {share['share']:.0%} <span class='ci'>[{lo:.0%}, {hi:.0%}]</span>"

    body = "".join(
        f"<tr><td>{html.escape(r)}</td><td>{cell(g['overall'])}</td>"
        + "".join(f"<td>{cell(g['dimensions'].get(d))}</td>" for d in dims)
        + f"<td>{cell(g.get('preference'))}</td></tr>"
        for r, g in rows.items()
    )
    return f"<table>{head}{body}</table>"


STYLE = """
body { font-family: system-ui, sans-serif; margin: 2em auto; max-width: 1150px; color: #222; padding: 0 1em; }
table { border-collapse: collapse; margin: 0.5em 0 1.5em; font-size: 0.88em; }
th, td { border: 1px solid #ccc; padding: 3px 8px; text-align: right; }
th { background: #f3f3f3; } td:first-child, th:first-child { text-align: left; }
img { max-width: 100%; } .note { background: #fff6dd; padding: 0.5em; border-left: 4px solid #e0b000; }
.ci { color: #666; font-size: 0.92em; } .method { color: #555; font-size: 0.88em; }
"""


def render_html(alignment: Alignment, notes: list[str] | None = None, study_report: str | None = None) -> str:
    """The report's HTML; ``study_report``: the href of the study report to link to."""
    figs = {k: base64.b64encode(v).decode() for k, v in figures(alignment).items()}
    rel = alignment.reliability
    alpha = (
        f"α = {_number(rel.alpha, 3)} {interval_text(rel.ci, 3)}"
        if rel.alpha is not None
        else f"undefined ({html.escape(rel.reason)})"
    )
    dis = "".join(
        f"<tr><td>{html.escape(p.item)}</td><td>{html.escape(p.method)}</td><td>{html.escape(p.prompt)}</td>"
        f"<td>{p.judge:.2f}</td><td>{p.human_mean:.2f}</td><td>{_signed(p.judge - p.human_mean)}</td>"
        f"<td>{html.escape(', '.join(f'{r}: {s:g}' for r, s in sorted(p.humans.items())))}</td></tr>"
        for p in alignment.disagreements()[:15]
    )
    skipped = ", ".join(f"{k.replace('_', ' ')}: {v}" for k, v in alignment.skipped.items() if v) or "none"
    excluded = ", ".join(f"{v} {k.replace('_', ' ')}" for k, v in alignment.excluded.items() if v)
    note_html = "".join(f"<p class='note'>{html.escape(n)}</p>" for n in notes or [])
    raters = alignment.raters
    without = raters.get("without_ratings") or []
    rater_line = (
        (
            f"{len(raters.get('enrolled', []))} raters enrolled, {len(raters.get('with_ratings', []))} with ratings"
            + (f"; no ratings yet: {html.escape(', '.join(without))}" if without else "")
        )
        if raters
        else ""
    )
    link = (
        (
            f"<p class='note'>How much to trust each rater (gold accuracy, repeat consistency, side bias, time per "
            f"item, flags): <a href='{html.escape(study_report)}'>the study report</a>.</p>"
        )
        if study_report
        else ""
    )
    dims = [d for d in alignment.reliability_dimensions]
    return f"""<!doctype html>
<html><head><meta charset="utf-8"><title>Alignment: {html.escape(alignment.judge or "no judge yet")} vs humans — {html.escape(alignment.study)}</title>
<style>{STYLE}</style></head><body>
<h1>Judge–human alignment</h1>
<p>Study <b>{html.escape(alignment.study)}</b>, judge <b>{html.escape(alignment.judge or "no judge yet")}</b>:
{len(alignment.paired())} sequences with both a judge score and human scores (skipped — {skipped}).
H<sub>i</sub> is the mean of the raters' latest 1–10 scores, G<sub>i</sub> the judge's rubric score (0–10).
{rater_line}.{" Left out: " + excluded + " (gold items are quality checks; repeats measure test–retest)." if excluded else ""}</p>
{link}{note_html}
<h2>Overall</h2>
<img alt="scatter" src="data:image/png;base64,{figs["scatter"]}">
{_corr_table({"all sequences": alignment.overall}, "set")}
<p class="method">Fisher z: atanh r ± 1.96/√(n−3). Bootstrap: 95% percentile intervals over sequences (pairs drawn
with replacement, 2000 resamples). The band around the fit is the 95% confidence band of the least-squares line.</p>
<h2>Inter-rater reliability</h2>
<p>Krippendorff's alpha (score, interval level — the paper's): {alpha};
{rel.raters_with_ratings} of {rel.raters} raters with ratings, {rel.units} rated sequences, {rel.pairable_units} rated by two or more.</p>
{alpha_table(alignment.reliability_levels, alignment.reliability_dimensions)}
<p class="method">{ALPHA_NOTE}</p>
<h2>Per category and action family</h2>
<img alt="categories" src="data:image/png;base64,{figs["categories"]}">
{_corr_table(alignment.per_category, "category")}
{_corr_table(alignment.per_family, "action family")}
<h2>Per evaluator</h2>
<img alt="evaluators" src="data:image/png;base64,{figs["evaluators"]}">
<h3>Each rater against the judge</h3>
{_corr_table(alignment.per_evaluator, "rater")}
<h3>Each rater against the mean of the other raters (leave one out)</h3>
{_corr_table(alignment.per_rater_vs_others, "rater")}
<h3>Gold accuracy</h3>
{gold_table(alignment.gold, dims)}
<h2>Largest disagreements</h2>
<table><tr><th>item</th><th>method</th><th>prompt</th><th>judge G</th><th>humans H</th><th>G − H</th><th>raters</th></tr>{dis}</table>
</body></html>
"""


def write_text_atomic(path: str | Path, text: str) -> Path:
    """Write ``text`` to ``path`` atomically (temp file in the same folder, then rename)."""
    path = Path(path)
    from motionscope.engine.io import atomic_output

    with atomic_output(path) as handle:  # with the user's umask, like any file they write
        handle.write(text.encode("utf-8"))
    return path


def write_report(
    alignment: Alignment, path: str | Path, notes: list[str] | None = None, study_report: str | None = None
) -> Path:
    """Write the HTML report atomically; ``study_report``: the study report's href to link to."""
    return write_text_atomic(path, render_html(alignment, notes, study_report))
