"""The alignment report: one self-contained HTML file, matplotlib plots embedded as PNG.

``figures(alignment)`` returns the plots as PNG bytes (name -> bytes) and ``render_html``
places them with the tables: overall, per category, per action family, per evaluator,
Krippendorff's alpha, and the largest judge-human disagreements.
"""

from __future__ import annotations

import base64
import html
import io
from pathlib import Path

import numpy as np

from motionscope.engine.rating.alignment import Alignment, Correlation

CATEGORY_COLOURS = {"single": "#1f77b4", "multi": "#d62728"}


def _fmt(v, digits: int = 3) -> str:
    if v is None:
        return "–"
    if isinstance(v, float):
        if v != 0 and abs(v) < 10 ** -digits:
            return f"{v:.2e}"
        return f"{v:.{digits}f}"
    return html.escape(str(v))


def _png(fig) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    import matplotlib.pyplot as plt

    plt.close(fig)
    return buf.getvalue()


def _scatter(ax, points, title_prefix: str, corr: Correlation) -> None:
    g = np.array([p.judge for p in points], float)
    h = np.array([p.human_mean for p in points], float)
    colours = [CATEGORY_COLOURS.get(p.category, "#555555") for p in points]
    # small deterministic jitter: scores are on a grid, identical points would hide each other
    rng = np.random.default_rng(0)
    ax.scatter(g + rng.uniform(-0.08, 0.08, g.size), h, c=colours, s=28, alpha=0.75, edgecolors="none")
    if corr.ok and g.size >= 2:
        slope, intercept = np.polyfit(g, h, 1)
        xs = np.array([0.0, 10.0])
        ax.plot(xs, intercept + slope * xs, color="black", lw=1.2, label=f"fit: H = {intercept:.2f} + {slope:.2f} G")
        ax.legend(loc="upper left", fontsize=8, frameon=False)
        title = f"{title_prefix}: r = {corr.pearson_r:.2f} (n = {corr.n})"
    else:
        title = f"{title_prefix}: {corr.status} (n = {corr.n})"
    ax.plot([0, 10], [0, 10], color="#bbbbbb", lw=0.8, ls="--", zorder=0)
    ax.set_xlim(-0.5, 10.5)
    ax.set_ylim(0.5, 10.5)
    ax.set_xlabel("judge score G")
    ax.set_ylabel("mean human score H")
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.25)


def _bars(ax, groups: dict[str, Correlation], title: str) -> None:
    names = list(groups)
    r = [groups[n].pearson_r if groups[n].ok else 0.0 for n in names]
    lo = [groups[n].pearson_r - groups[n].ci_low if groups[n].ok and groups[n].ci_low is not None else 0.0 for n in names]
    hi = [groups[n].ci_high - groups[n].pearson_r if groups[n].ok and groups[n].ci_high is not None else 0.0 for n in names]
    x = np.arange(len(names))
    ax.bar(x, r, color=["#4c72b0" if groups[n].ok else "#cccccc" for n in names], yerr=[lo, hi], capsize=4)
    for i, n in enumerate(names):
        label = f"{groups[n].pearson_r:.2f}" if groups[n].ok else groups[n].status
        top = 0.02 if not groups[n].ok or r[i] < 0 else r[i] + hi[i] + 0.02
        ax.text(i, top, f"{label}\nn={groups[n].n}",
                ha="center", va="bottom", fontsize=7)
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
    ax.legend(handles=handles + ax.get_legend_handles_labels()[0][:1], loc="lower right", fontsize=8, frameon=False)
    out["scatter"] = _png(fig)

    cats = sorted({p.category for p in paired})
    fig, axes = plt.subplots(1, len(cats) + 1, figsize=(4.2 * (len(cats) + 1), 3.8), squeeze=False)
    for ax, cat in zip(axes[0], cats):
        _scatter(ax, [p for p in paired if p.category == cat], cat, alignment.per_category[cat])
    _bars(axes[0][-1], alignment.per_family, "per action family")
    fig.tight_layout()
    out["categories"] = _png(fig)

    fig, axes = plt.subplots(1, 2, figsize=(9.5, 3.8))
    _bars(axes[0], alignment.per_evaluator, "each rater vs the judge")
    raters = list(alignment.per_evaluator)
    for i, r in enumerate(raters):
        mine = [p for p in paired if r in p.humans]
        axes[1].scatter([p.judge + 0.1 * (i - len(raters) / 2) for p in mine], [p.humans[r] for p in mine],
                        s=14, alpha=0.7, label=r)
    axes[1].set_xlabel("judge score G")
    axes[1].set_ylabel("rater's score")
    axes[1].set_title("per-rater scores", fontsize=10)
    axes[1].legend(fontsize=7, frameon=False, ncol=2)
    axes[1].grid(alpha=0.25)
    fig.tight_layout()
    out["evaluators"] = _png(fig)
    return out


def _corr_table(groups: dict[str, Correlation], first: str) -> str:
    head = ("<tr><th>{}</th><th>n</th><th>Pearson r</th><th>t</th><th>df</th><th>p</th><th>95% CI</th>"
            "<th>Spearman ρ</th><th>Kendall τ</th><th>status</th></tr>").format(html.escape(first))
    rows = []
    for name, c in groups.items():
        ci = f"[{_fmt(c.ci_low)}, {_fmt(c.ci_high)}]" if c.ci_low is not None else "–"
        status = c.status + (f": {html.escape(c.reason)}" if c.reason else "")
        rows.append(f"<tr><td>{html.escape(name)}</td><td>{c.n}</td><td>{_fmt(c.pearson_r)}</td><td>{_fmt(c.t)}</td>"
                    f"<td>{_fmt(c.df)}</td><td>{_fmt(c.p)}</td><td>{ci}</td><td>{_fmt(c.spearman_rho)}</td>"
                    f"<td>{_fmt(c.kendall_tau)}</td><td>{status}</td></tr>")
    return f"<table>{head}{''.join(rows)}</table>"


def render_html(alignment: Alignment, notes: list[str] | None = None) -> str:
    figs = {k: base64.b64encode(v).decode() for k, v in figures(alignment).items()}
    rel = alignment.reliability
    alpha = (f"α = {rel.alpha:.3f}" if rel.alpha is not None else f"undefined ({html.escape(rel.reason)})")
    dis = "".join(
        f"<tr><td>{html.escape(p.item)}</td><td>{html.escape(p.method)}</td><td>{html.escape(p.prompt)}</td>"
        f"<td>{p.judge:.2f}</td><td>{p.human_mean:.2f}</td><td>{p.judge - p.human_mean:+.2f}</td>"
        f"<td>{html.escape(', '.join(f'{r}: {s:g}' for r, s in sorted(p.humans.items())))}</td></tr>"
        for p in alignment.disagreements()[:15])
    skipped = ", ".join(f"{k.replace('_', ' ')}: {v}" for k, v in alignment.skipped.items() if v) or "none"
    note_html = "".join(f"<p class='note'>{html.escape(n)}</p>" for n in notes or [])
    return f"""<!doctype html>
<html><head><meta charset="utf-8"><title>Alignment: {html.escape(alignment.judge or 'no judge yet')} vs humans — {html.escape(alignment.study)}</title>
<style>
body {{ font-family: system-ui, sans-serif; margin: 2em auto; max-width: 1100px; color: #222; }}
table {{ border-collapse: collapse; margin: 0.5em 0 1.5em; font-size: 0.9em; }}
th, td {{ border: 1px solid #ccc; padding: 3px 8px; text-align: right; }}
th {{ background: #f3f3f3; }} td:first-child, th:first-child {{ text-align: left; }}
img {{ max-width: 100%; }} .note {{ background: #fff6dd; padding: 0.5em; border-left: 4px solid #e0b000; }}
</style></head><body>
<h1>Judge–human alignment</h1>
<p>Study <b>{html.escape(alignment.study)}</b>, judge <b>{html.escape(alignment.judge or 'no judge yet')}</b>:
{len(alignment.paired())} sequences with both a judge score and human scores (skipped — {skipped}).
H<sub>i</sub> is the mean of the raters' latest 1–10 scores, G<sub>i</sub> the judge's rubric score (0–10).</p>
{note_html}
<h2>Overall</h2>
<img alt="scatter" src="data:image/png;base64,{figs['scatter']}">
{_corr_table({'all sequences': alignment.overall}, 'set')}
<h2>Inter-rater reliability</h2>
<p>Krippendorff's alpha (interval, missing ratings allowed): {alpha};
{rel.raters} raters, {rel.units} rated sequences, {rel.pairable_units} rated by two or more.</p>
<h2>Per category and action family</h2>
<img alt="categories" src="data:image/png;base64,{figs['categories']}">
{_corr_table(alignment.per_category, 'category')}
{_corr_table(alignment.per_family, 'action family')}
<h2>Per evaluator</h2>
<img alt="evaluators" src="data:image/png;base64,{figs['evaluators']}">
{_corr_table(alignment.per_evaluator, 'rater')}
<h2>Largest disagreements</h2>
<table><tr><th>item</th><th>method</th><th>prompt</th><th>judge G</th><th>humans H</th><th>G − H</th><th>raters</th></tr>{dis}</table>
</body></html>
"""


def write_report(alignment: Alignment, path: str | Path, notes: list[str] | None = None) -> Path:
    """Write the HTML report atomically (temp file in the same folder, then rename)."""
    path = Path(path)
    text = render_html(alignment, notes)
    from motionscope.engine.io import atomic_output

    with atomic_output(path) as handle:  # with the user's umask, like any file they write
        handle.write(text.encode("utf-8"))
    return path
