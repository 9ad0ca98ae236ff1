"""Alignment statistics against published reference values and the `krippendorff` package,
bootstrap intervals, degenerate input, and the report."""

from __future__ import annotations

import base64
import itertools
import json
import re

import numpy as np
import pytest

import krippendorff
from hypothesis import given, settings
from hypothesis import strategies as st

from motionscope.engine.rating.agreement import LEVELS, correlation_intervals, regression_band, reliability
from motionscope.engine.rating.alignment import Point, analyse, correlate
from motionscope.engine.rating.report import figures, fit_label, render_html, write_report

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


# Krippendorff (2011), "Computing Krippendorff's Alpha-Reliability" (Annenberg School for
# Communication, University of Pennsylvania, https://repository.upenn.edu/asc_papers/43),
# section C: 4 observers, 12 units, values 1-5, missing data. Published there: nominal .743,
# ordinal .815, interval .849, ratio .797.
NAN = np.nan
KRIPPENDORFF_2011 = np.array(
    [
        [1, 2, 3, 3, 2, 1, 4, 1, 2, NAN, NAN, NAN],
        [1, 2, 3, 3, 2, 2, 4, 1, 2, 5, NAN, 3],
        [NAN, 3, 3, 3, 2, 3, 4, 2, 2, 5, 1, NAN],
        [1, 2, 3, 3, 2, 4, 4, 1, 2, 5, 1, NAN],
    ]
)
PUBLISHED_2011 = {"nominal": 0.743, "ordinal": 0.815, "interval": 0.849, "ratio": 0.797}
# The same paper, section A: two observers, ten units, binary values; published alpha = 0.095.
KRIPPENDORFF_2011_BINARY = np.array([[0, 1, 0, 0, 0, 0, 0, 0, 1, 0], [1, 1, 1, 0, 0, 1, 0, 0, 0, 0]], float)


@pytest.mark.parametrize("level", LEVELS)
def test_alpha_at_every_level_matches_the_published_values_and_the_package(level):
    rel = reliability(KRIPPENDORFF_2011, level)
    assert rel.status == "ok" and rel.level == level
    assert rel.alpha == pytest.approx(PUBLISHED_2011[level], abs=5e-4)
    assert rel.alpha == pytest.approx(
        krippendorff.alpha(reliability_data=KRIPPENDORFF_2011, level_of_measurement=level), abs=1e-12
    )
    assert (rel.raters, rel.raters_with_ratings, rel.units, rel.pairable_units) == (4, 4, 12, 11)
    assert rel.ci is not None and rel.ci.low <= rel.alpha <= rel.ci.high <= 1.0
    assert rel.ci.method == "percentile bootstrap over units" and rel.ci.resamples == 2000


def test_perfect_agreement_alpha_is_one():
    data = np.array([[1, 5, 3, NAN], [1, 5, 3, 2], [NAN, 5, 3, 2]], float)
    for level in LEVELS:
        rel = reliability(data, level)
        assert rel.alpha == pytest.approx(1.0) and rel.ci.low == rel.ci.high == pytest.approx(1.0)


def test_alpha_of_the_binary_example():
    assert reliability(KRIPPENDORFF_2011_BINARY, "nominal").alpha == pytest.approx(0.095, abs=5e-4)


@pytest.mark.filterwarnings("ignore:invalid value:RuntimeWarning")  # the package's 0/0 on data without variation
@settings(max_examples=60, deadline=None)
@given(st.integers(0, 10_000), st.integers(2, 5), st.integers(2, 25), st.integers(2, 9), st.floats(0.0, 0.5))
def test_alpha_equals_the_package_on_random_data_with_missing_values(seed, raters, units, values, missing):
    rng = np.random.default_rng(seed)
    data = rng.integers(1, values + 1, (raters, units)).astype(float)
    data[rng.random(data.shape) < missing] = np.nan
    for level in LEVELS:
        ours = reliability(data, level, resamples=0)
        try:
            theirs = float(krippendorff.alpha(reliability_data=data, level_of_measurement=level))
        except ValueError:  # the package refuses data without a pairable unit or with one value
            theirs = np.nan
        if ours.alpha is None:
            assert not np.isfinite(theirs), (level, ours)
        else:
            assert ours.alpha == pytest.approx(theirs, abs=1e-9), level


def test_alpha_interval_is_seeded_and_narrows_with_more_units():
    rng = np.random.default_rng(0)
    truth = rng.normal(5, 2, 400)
    data = np.clip(np.round(truth + rng.normal(0, 1, (4, 400))), 1, 10)
    small, large = reliability(data[:, :40]), reliability(data)
    assert small.ci == reliability(data[:, :40]).ci  # same data, same interval
    assert small.ci.low < small.alpha < small.ci.high and large.ci.low < large.alpha < large.ci.high
    assert (large.ci.high - large.ci.low) < 0.6 * (small.ci.high - small.ci.low)


def test_bootstrap_correlation_intervals_cover_the_estimate_and_sit_near_fisher():
    rng = np.random.default_rng(1)
    x = rng.normal(size=120)
    y = 0.8 * x + 0.6 * rng.normal(size=120)
    c = correlate(x, y)
    assert c.pearson_boot.low < c.pearson_r < c.pearson_boot.high
    assert c.spearman_boot.low < c.spearman_rho < c.spearman_boot.high
    # for a bivariate normal sample the two kinds of interval nearly agree
    assert abs(c.pearson_boot.low - c.ci_low) < 0.05 and abs(c.pearson_boot.high - c.ci_high) < 0.05
    assert correlation_intervals(x, y) == (c.pearson_boot, c.spearman_boot)
    assert correlate(x, y, resamples=0).pearson_boot is None


def test_a_perfect_correlation_is_one_case_with_one_answer():
    for y in ([2, 4, 6, 8, 10], [10, 8, 6, 4, 2], [2.0, 4.0, 6.0, 8.0, 10.0 + 1e-13]):
        c = correlate([1, 2, 3, 4, 5], y)
        r = c.pearson_r
        assert abs(r) == 1.0 and c.perfect and c.t is None and c.p == 0.0 and "perfect" in c.reason
        assert c.ci_low == c.ci_high == r  # Fisher's z at its limit
        assert c.pearson_boot.low == c.pearson_boot.high == r  # every resample is perfect too
        json.dumps(c.__dict__ | {"pearson_boot": None, "spearman_boot": None}, allow_nan=False)


def test_fit_label_has_one_sign_per_term_and_no_negative_zero():
    assert fit_label(1.234, 0.871) == "H = 1.23 + 0.87 G"
    assert fit_label(1.2, -0.13) == "H = 1.20 − 0.13 G"
    assert fit_label(-0.001, -0.001) == "H = 0.00 + 0.00 G"
    assert fit_label(-2.5, 0.004) == "H = -2.50 + 0.00 G"
    assert "+ -" not in fit_label(3, -5) and "-0.00" not in fit_label(-0.004, -0.004)


def test_regression_band_is_narrowest_at_the_mean_and_contains_the_line():
    rng = np.random.default_rng(2)
    x = rng.uniform(0, 10, 50)
    y = 1 + 0.8 * x + rng.normal(0, 1, 50)
    grid = np.linspace(0, 10, 21)
    intercept, slope, low, high = regression_band(x, y, grid)
    fit = intercept + slope * grid
    assert np.all(low < fit) and np.all(fit < high)
    assert np.argmin(high - low) == np.argmin(np.abs(grid - x.mean()))
    assert regression_band([1, 1, 1], [1, 2, 3], grid) is None


@pytest.mark.parametrize(
    "x, y, status, words",
    [
        ([1, 2], [3, 4], "too_few", "2 paired"),
        ([], [], "too_few", "0 paired"),
        ([1, 2, 3, 4], [7, 7, 7, 7], "constant", "the same score (7)"),
        ([5, 5, 5], [1, 2, 3], "constant", "judge gave every item"),
    ],
)
def test_degenerate_correlation_reported_not_nan(x, y, status, words):
    c = correlate(x, y)
    assert c.status == status and words in c.reason
    assert c.pearson_r is None and c.p is None
    json.dumps(c.__dict__, allow_nan=False)


def test_n3_correlation_has_no_fisher_interval_and_no_nan():
    c3 = correlate([1, 2, 3], [1, 3, 2], resamples=0)
    assert c3.status == "ok" and c3.ci_low is None and "n = 3" in c3.reason
    json.dumps(c3.__dict__, allow_nan=False)


@pytest.mark.parametrize(
    "data, status",
    [
        (np.array([[1, 2, NAN], [NAN, NAN, 3]]), "no_overlap"),
        (np.array([[1, 2, 3]]), "no_overlap"),
        (np.array([[4, 4, NAN], [4, 4, 4]]), "no_variation"),
    ],
)
def test_degenerate_reliability(data, status):
    for level in LEVELS:
        rel = reliability(data, level)
        assert rel.status == status and rel.alpha is None and rel.reason and rel.ci is None and rel.level == level


def _synthetic_points(n=40, seed=0, constant_rater=False):
    rng = np.random.default_rng(seed)
    points = []
    for i in range(n):
        g = float(rng.integers(0, 11))
        cat = "single" if i % 3 else "multi"
        fam = ("locomotion", "gesture", "full-body")[i % 3]
        humans = {
            r: float(np.clip(round(g * 0.9 + 1 + rng.normal(0, 0.8 + (cat == "multi"))), 1, 10))
            for r in ("ann", "bob", "cy")
        }
        if constant_rater:
            humans["dee"] = 6.0
        if i % 5 == 0:
            humans.pop("cy")  # missing ratings
        points.append(Point(i, f"it{i}", "m", f"prompt {i}", cat, fam, g, humans))
    points.append(Point(999, "unjudged", "m", "p", "single", "gesture", None, {"ann": 3.0}))
    return points


def test_analysis_groups_and_degenerate_rater():
    al = analyse(_synthetic_points(constant_rater=True), "s", "j", raters=["ann", "bob", "cy", "dee", "eve"])
    assert al.overall.status == "ok" and al.overall.pearson_r > 0.8 and al.overall.n == 40
    assert set(al.per_category) == {"single", "multi"}
    assert al.per_category["single"].pearson_r > al.per_category["multi"].pearson_r
    assert set(al.per_family) == {"locomotion", "gesture", "full-body"}
    assert al.per_evaluator["dee"].status == "constant" and "rater dee" in al.per_evaluator["dee"].reason
    assert al.per_evaluator["cy"].n == 32
    assert al.reliability.status == "ok" and 0.3 < al.reliability.alpha < 1 and al.reliability.level == "interval"
    assert set(al.reliability_levels) == set(LEVELS)
    assert al.reliability.ci.low < al.reliability.alpha < al.reliability.ci.high
    # eve is enrolled and has rated nothing: listed as such, not dropped
    assert al.raters == {
        "enrolled": ["ann", "bob", "cy", "dee", "eve"],
        "with_ratings": ["ann", "bob", "cy", "dee"],
        "without_ratings": ["eve"],
    }
    assert al.per_evaluator["eve"].status == "no_ratings" and al.per_rater_vs_others["eve"].status == "no_ratings"
    assert (al.reliability.raters, al.reliability.raters_with_ratings) == (5, 4)
    # against the others' mean: the honest raters agree, the constant one has no correlation
    assert al.per_rater_vs_others["ann"].pearson_r > 0.7 and al.per_rater_vs_others["dee"].status == "constant"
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
    assert "Fisher z" in text and "bootstrap" in text and "leave one out" in text
    for level in LEVELS:
        assert f"<th>{level}</th>" in text
    assert "physics only" in text and "it" in text
    assert not list(tmp_path.glob(".report.html.*"))  # no temp file left behind


def test_report_survives_degenerate_study(tmp_path):
    pts = [Point(1, "a", "m", "p", "single", "x", 5.0, {"r": 5.0}), Point(2, "b", "m", "p", "multi", "y", 6.0, {})]
    al = analyse(pts, "tiny", "j")
    assert al.overall.status == "too_few" and al.reliability.status == "no_overlap"
    html = render_html(al)
    assert "too_few" in html and "agreement cannot be measured" in html
