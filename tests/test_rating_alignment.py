"""Alignment statistics against published reference values, degenerate input, and the report."""

from __future__ import annotations

import base64
import itertools
import json
import re

import numpy as np
import pytest

from motionscope.engine.rating.alignment import Point, analyse, correlate, krippendorff_interval
from motionscope.engine.rating.report import figures, render_html, write_report

# Anscombe (1973), "Graphs in statistical analysis", data set I.
ANSCOMBE_X = [10, 8, 13, 9, 11, 14, 6, 4, 12, 7, 5]
ANSCOMBE_Y1 = [8.04, 6.95, 7.58, 8.81, 8.33, 9.96, 7.24, 4.26, 10.84, 4.82, 5.68]


def test_pearson_matches_anscombe_published_values():
    # Anscombe: r = 0.816 for every set; the regression y = 3.00 + 0.500 x has t = 4.24,
    # p = 0.00217 on 9 df (R: cor.test(anscombe$x1, anscombe$y1) -> t = 4.2415, df = 9,
    # p-value = 0.00217, 95% CI 0.4243912 0.9506933).
    c = correlate(ANSCOMBE_X, ANSCOMBE_Y1)
    assert c.status == "ok" and c.n == 11 and c.df == 9
    assert c.pearson_r == pytest.approx(0.816, abs=5e-4)
    assert c.t == pytest.approx(4.2415, abs=5e-4)
    assert c.p == pytest.approx(0.00217, abs=5e-6)
    assert c.ci_low == pytest.approx(0.4243912, abs=1e-6)
    assert c.ci_high == pytest.approx(0.9506933, abs=1e-6)


def test_spearman_matches_textbook_example():
    # The classic IQ vs hours of TV example (10 people): rho = -29/165 = -0.1758, p = 0.6272.
    iq = [106, 100, 86, 101, 99, 103, 97, 113, 112, 110]
    tv = [7, 27, 2, 50, 28, 29, 20, 12, 6, 17]
    c = correlate(iq, tv)
    assert c.spearman_rho == pytest.approx(-29 / 165, abs=1e-12)
    assert c.spearman_p == pytest.approx(0.627188, abs=1e-5)


def test_kendall_matches_hand_count():
    # tau = (concordant - discordant) / (n (n - 1) / 2), counted pair by pair (no ties).
    pairs = list(itertools.combinations(range(11), 2))
    s = sum(np.sign(ANSCOMBE_X[i] - ANSCOMBE_X[j]) * np.sign(ANSCOMBE_Y1[i] - ANSCOMBE_Y1[j]) for i, j in pairs)
    assert s == 35  # 45 concordant, 10 discordant
    assert correlate(ANSCOMBE_X, ANSCOMBE_Y1).kendall_tau == pytest.approx(s / len(pairs), abs=1e-12)
    assert s / len(pairs) == pytest.approx(0.6364, abs=1e-4)


# Krippendorff (2011), "Computing Krippendorff's Alpha-Reliability", section C: 4 observers,
# 12 units, values 1-5, missing data. Published: nominal .743, ordinal .815, interval .849.
NAN = np.nan
KRIPPENDORFF_2011 = np.array([
    [1, 2, 3, 3, 2, 1, 4, 1, 2, NAN, NAN, NAN],
    [1, 2, 3, 3, 2, 2, 4, 1, 2, 5, NAN, 3],
    [NAN, 3, 3, 3, 2, 3, 4, 2, 2, 5, 1, NAN],
    [1, 2, 3, 3, 2, 4, 4, 1, 2, 5, 1, NAN],
])


def test_krippendorff_interval_matches_published_example():
    rel = krippendorff_interval(KRIPPENDORFF_2011)
    assert rel.status == "ok"
    assert rel.alpha == pytest.approx(0.849, abs=5e-4)
    assert (rel.raters, rel.units, rel.pairable_units) == (4, 12, 11)


def test_perfect_agreement_alpha_is_one():
    data = np.array([[1, 5, 3, NAN], [1, 5, 3, 2], [NAN, 5, 3, 2]], float)
    assert krippendorff_interval(data).alpha == pytest.approx(1.0)


@pytest.mark.parametrize("x, y, status, words", [
    ([1, 2], [3, 4], "too_few", "2 paired"),
    ([], [], "too_few", "0 paired"),
    ([1, 2, 3, 4], [7, 7, 7, 7], "constant", "the same score (7)"),
    ([5, 5, 5], [1, 2, 3], "constant", "judge gave every item"),
])
def test_degenerate_correlation_reported_not_nan(x, y, status, words):
    c = correlate(x, y)
    assert c.status == status and words in c.reason
    assert c.pearson_r is None and c.p is None
    json.dumps(c.__dict__, allow_nan=False)


def test_perfect_and_n3_correlations_have_no_nan():
    c = correlate([1, 2, 3, 4, 5], [2, 4, 6, 8, 10])
    assert c.pearson_r == pytest.approx(1.0) and c.t is None and c.p == 0.0 and "perfect" in c.reason
    c3 = correlate([1, 2, 3], [1, 3, 2])
    assert c3.status == "ok" and c3.ci_low is None and "n = 3" in c3.reason
    json.dumps([c.__dict__, c3.__dict__], allow_nan=False)


@pytest.mark.parametrize("data, status", [
    (np.array([[1, 2, NAN], [NAN, NAN, 3]]), "no_overlap"),
    (np.array([[1, 2, 3]]), "no_overlap"),
    (np.array([[4, 4, NAN], [4, 4, 4]]), "no_variation"),
])
def test_degenerate_reliability(data, status):
    rel = krippendorff_interval(data)
    assert rel.status == status and rel.alpha is None and rel.reason


def _synthetic_points(n=40, seed=0, constant_rater=False):
    rng = np.random.default_rng(seed)
    points = []
    for i in range(n):
        g = float(rng.integers(0, 11))
        cat = "single" if i % 3 else "multi"
        fam = ("locomotion", "gesture", "full-body")[i % 3]
        humans = {r: float(np.clip(round(g * 0.9 + 1 + rng.normal(0, 0.8 + (cat == "multi"))), 1, 10))
                  for r in ("ann", "bob", "cy")}
        if constant_rater:
            humans["dee"] = 6.0
        if i % 5 == 0:
            humans.pop("cy")  # missing ratings
        points.append(Point(i, f"it{i}", "m", f"prompt {i}", cat, fam, g, humans))
    points.append(Point(999, "unjudged", "m", "p", "single", "gesture", None, {"ann": 3.0}))
    return points


def test_analysis_groups_and_degenerate_rater():
    al = analyse(_synthetic_points(constant_rater=True), "s", "j")
    assert al.overall.status == "ok" and al.overall.pearson_r > 0.8 and al.overall.n == 40
    assert set(al.per_category) == {"single", "multi"}
    assert al.per_category["single"].pearson_r > al.per_category["multi"].pearson_r
    assert set(al.per_family) == {"locomotion", "gesture", "full-body"}
    assert al.per_evaluator["dee"].status == "constant" and "rater dee" in al.per_evaluator["dee"].reason
    assert al.per_evaluator["cy"].n == 32
    assert al.reliability.status == "ok" and 0.3 < al.reliability.alpha < 1
    assert al.skipped["no_judge_score"] == 1
    top = al.disagreements()[0]
    assert abs(top.judge - top.human_mean) == max(abs(p.judge - p.human_mean) for p in al.paired())
    json.dumps(al.to_dict(), allow_nan=False)


def test_report_has_plots_and_tables(tmp_path):
    al = analyse(_synthetic_points(constant_rater=True), "demo", "heuristic")
    figs = figures(al)
    for name, png in figs.items():
        assert png[:8] == b"\x89PNG\r\n\x1a\n", name
        (tmp_path / f"{name}.png").write_bytes(png)
    out = write_report(al, tmp_path / "report.html", notes=["physics only"])
    text = out.read_text()
    imgs = re.findall(r'src="data:image/png;base64,([^"]+)"', text)
    assert len(imgs) == 3 and base64.b64decode(imgs[0]) == figs["scatter"]
    assert f"{al.overall.pearson_r:.3f}" in text and "Krippendorff" in text and "rater dee" in text
    assert "physics only" in text and "it" in text
    assert not list(tmp_path.glob(".report.html.*"))  # no temp file left behind


def test_report_survives_degenerate_study(tmp_path):
    pts = [Point(1, "a", "m", "p", "single", "x", 5.0, {"r": 5.0}), Point(2, "b", "m", "p", "multi", "y", 6.0, {})]
    al = analyse(pts, "tiny", "j")
    assert al.overall.status == "too_few" and al.reliability.status == "no_overlap"
    html = render_html(al)
    assert "too_few" in html and "agreement cannot be measured" in html
