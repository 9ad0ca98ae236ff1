"""The HTML report of ``motionscope stats --report``: a summary table (a column per registered
metric, ``engine/stats/metrics/``) and matplotlib plots (each dataset's value of each metric
that asks for a chart, mean jerk; the length histogram with its cumulative curve, per-action
counts, a t-SNE of body-part poses with the datasets overlaid), embedded as PNG images in one
file."""

from __future__ import annotations

from typing import Any
import base64
import html
import io
import os
from pathlib import Path

import numpy as np

from motionscope.engine.stats import metrics

_COLOURS = ("#d62728", "#1f77b4", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f")


def _png(fig: Any) -> str:
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100, bbox_inches="tight")
    plt.close(fig)
    return base64.b64encode(buf.getvalue()).decode()


def figures(summaries: list[dict], tsne: dict[str, np.ndarray]) -> dict[str, str]:
    """name -> base64 PNG."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    names = [s["name"] for s in summaries]
    colour = {n: _COLOURS[i % len(_COLOURS)] for i, n in enumerate(names)}
    out = {}
    for key, metric in metrics.available().items():
        if metric.chart is None:
            continue
        fig, ax = plt.subplots(figsize=(1.6 + 1.3 * len(names), 3.2))
        values = [s[key] or 0.0 for s in summaries]
        bars = ax.bar(names, values, color=[colour[n] for n in names])
        for bar, v in zip(bars, values, strict=True):
            ax.annotate(
                f"{v:.{metric.digits}f}", (bar.get_x() + bar.get_width() / 2, v), ha="center", va="bottom", fontsize=9
            )
        ax.set_ylabel(_heading(metric))
        ax.set_title(metric.chart)
        out[key] = _png(fig)

    fig, ax = plt.subplots(figsize=(7, 3.6))
    ax2 = ax.twinx()
    width = 0.8 / max(len(summaries), 1)
    for i, s in enumerate(summaries):
        h = s["length_histogram"]
        edges = np.asarray(h["bin_edges_s"])
        left = edges[:-1] + (i + 0.1) * width * (edges[1] - edges[0])
        ax.bar(
            left,
            h["counts"],
            width=width * (edges[1] - edges[0]),
            align="edge",
            color=colour[s["name"]],
            alpha=0.75,
            label=f"{s['name']} (clips)",
        )
        ax2.plot(edges[1:], h["cumulative_fraction"], color=colour[s["name"]], lw=2, label=f"{s['name']} (cumulative)")
    ax.set_xlabel("clip length (s)")
    ax.set_ylabel("clips")
    ax2.set_ylabel("cumulative fraction")
    ax2.set_ylim(0, 1.02)
    lines = ax.get_legend_handles_labels()
    lines2 = ax2.get_legend_handles_labels()
    ax.legend(lines[0] + lines2[0], lines[1] + lines2[1], fontsize=8, loc="center right")
    ax.set_title("Length distribution")
    out["lengths"] = _png(fig)

    labelled = [s for s in summaries if s["actions"]]
    if labelled:
        actions = sorted({a for s in labelled for a in s["actions"]})
        fig, ax = plt.subplots(figsize=(max(5, 0.6 * len(actions) + 2), 3.4))
        width = 0.8 / len(labelled)
        x = np.arange(len(actions))
        for i, s in enumerate(labelled):
            ax.bar(
                x + i * width,
                [s["actions"].get(a, 0) for a in actions],
                width=width,
                color=colour[s["name"]],
                label=s["name"],
            )
        ax.set_xticks(x + 0.4 - width / 2, actions, rotation=35, ha="right")
        ax.set_ylabel("clips with the label")
        ax.legend(fontsize=8)
        ax.set_title("Actions")
        out["actions"] = _png(fig)

    if tsne:
        fig, ax = plt.subplots(figsize=(5.5, 5))
        for name, pts in tsne.items():
            ax.scatter(pts[:, 0], pts[:, 1], s=5, alpha=0.6, color=colour.get(name, "k"), label=f"{name} ({len(pts)})")
        ax.legend(fontsize=8, markerscale=3)
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_title("t-SNE of body-part poses")
        out["tsne"] = _png(fig)
    return out


def _fmt(v: Any, digits: int = 3) -> str:
    if v is None:
        return "–"
    if isinstance(v, float):
        return f"{v:.{digits}f}"
    return html.escape(str(v))


def _heading(metric: metrics.Metric) -> str:
    return f"{metric.name} ({metric.unit})" if metric.unit else metric.name


def render_html(summaries: list[dict], tsne: dict[str, np.ndarray]) -> str:
    figs = figures(summaries, tsne)
    shown = metrics.available()
    rows = "\n".join(
        f"<tr><td>{html.escape(s['name'])}</td><td>{s['clips']}</td><td>{len(s['failed'])}</td>"
        f"<td>{_fmt(s['total_seconds'] / 60, 2)}</td><td>{_fmt(s['seconds']['mean'], 2)}</td>"
        f"<td>{_fmt(s['seconds']['max'], 2)}</td>"
        + "".join(f"<td>{_fmt(s[key], m.digits)}</td>" for key, m in shown.items())
        + f"<td>{s['tsne_sample']['taken']}</td></tr>"
        for s in summaries
    )
    headings = "".join(f"<th>{html.escape(_heading(m))}</th>" for m in shown.values())
    definitions = " ".join(
        f"{html.escape(m.name.capitalize(), False)}: {html.escape(m.definition, False)}." for m in shown.values()
    )
    img = lambda key, alt: f'<p><img alt="{alt}" src="data:image/png;base64,{figs[key]}"></p>' if key in figs else ""
    charts = "\n".join(img(key, html.escape(m.name)) for key, m in shown.items())
    return f"""<!doctype html>
<html><head><meta charset="utf-8"><title>motionscope dataset statistics</title>
<style>body{{font-family:sans-serif;max-width:1000px;margin:2em auto}} td,th{{padding:3px 10px;text-align:right}}
table{{border-collapse:collapse}} tr:nth-child(even){{background:#f3f3f3}} th:first-child,td:first-child{{text-align:left}}</style>
</head><body>
<h1>Dataset statistics</h1>
<table><tr><th>dataset</th><th>clips</th><th>unreadable</th><th>minutes</th><th>mean s</th><th>max s</th>
{headings}<th>t-SNE sample</th></tr>
{rows}</table>
<p>{definitions} The t-SNE uses a uniform sample of pose frames per dataset
(unit directions of thighs, shins, upper arms, forearms, trunk and neck, heading removed).</p>
{charts}
{img("lengths", "length distribution")}
{img("actions", "actions")}
{img("tsne", "t-SNE")}
</body></html>
"""


def write_report(summaries: list[dict], tsne: dict[str, np.ndarray], path: str | os.PathLike) -> Path:
    """Write the report atomically (temp file in the same folder, then ``os.replace``)."""
    path = Path(path)
    text = render_html(summaries, tsne)
    from motionscope.engine.io import atomic_output

    with atomic_output(path) as handle:  # with the user's umask, like any file they write
        handle.write(text.encode("utf-8"))
    return path
