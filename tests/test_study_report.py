"""The study report: a simulated study with raters of known behaviour is read as such by the
flags; the numbers behind them; the HTML and JSON; `study report` and `align --report`."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from motionscope.cli import main
from motionscope.engine.rating import quality as Q
from motionscope.engine.rating.judges.base import Assessment
from motionscope.engine.rating.store import Store
from motionscope.engine.rating.study_report import render_html, study_quality
from study_simulation import CONSISTENT, simulated_store


@pytest.fixture(scope="module")
def simulated(tmp_path_factory):
    path = tmp_path_factory.mktemp("sim") / "sim.db"
    simulated_store(path, seed=0).close()
    return path


def flags_of(q) -> dict[str, set[str]]:
    return {r.rater: {f.code for f in r.flags} for r in q.raters}


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_flags_recognise_the_random_the_left_biased_and_the_consistent_raters(tmp_path, seed):
    with simulated_store(tmp_path / "s.db", seed) as store:
        q = study_quality(store, resamples=200)
    flags = flags_of(q)
    assert "click_through" in flags["rand"]  # fast and wrong on gold
    assert "side_bias" in flags["lefty"] and "side_bias" not in flags["rand"]
    for rater in CONSISTENT:
        assert flags[rater] == set(), (rater, [f.message for r in q.raters if r.rater == rater for f in r.flags])
    assert flags["zoe"] == {"no_ratings"}


def test_the_numbers_behind_the_flags(simulated):
    with Store(simulated) as store:
        q = study_quality(store, resamples=500)
    r = {x.rater: x for x in q.raters}
    # gold: 4 gold pairs, 3 known labels each
    assert r["cara"].gold["overall"].n == 12 and r["cara"].gold["overall"].share >= 0.75
    assert r["rand"].gold["overall"].share < 0.6
    assert set(r["cara"].gold["dimensions"]) == {"correct", "physical"}
    # time: the random rater answers in ~2.5 s, the others in 20-40 s
    assert r["rand"].time.median_s < 5 < 15 < r["cara"].time.median_s
    # repeats: 4 per rater, same motions; the consistent raters keep their preference
    assert all(x.repeats_total == 4 for x in q.raters)
    assert r["cara"].retest.pairs == 4 and r["cara"].retest.mean_abs_diff < 1.5
    assert r["cara"].retest.preference.share == 1.0
    assert r["lefty"].retest.preference.share == 0.0  # always left: never the same motion twice
    assert r["rand"].retest.mean_abs_diff > 2
    # side bias: lefty always left, with +2 on the left motion
    assert r["lefty"].side.left_share == 1.0 and r["lefty"].side.p_preference < 1e-4
    assert r["lefty"].side.score_diff > 1.0 > abs(r["cara"].side.score_diff)
    # agreement with the others
    assert r["cara"].agreement.pearson_r > 0.6 > 0.3 > r["rand"].agreement.pearson_r
    assert r["zoe"].agreement.status == "no_ratings" and r["zoe"].done == 0 and r["zoe"].total > 0
    # alpha: every level, with an interval; the score's interval level is the headline
    for rel in q.alpha_levels.values():
        assert rel.ci is not None and rel.ci.low <= rel.alpha <= rel.ci.high
    assert set(q.alpha_dimensions) == {"correct", "order", "transition", "physical"}
    assert (
        q.alpha_dimensions["order"]["nominal"].pairable_units < q.alpha_dimensions["physical"]["nominal"].pairable_units
    )
    assert q.retest.level == "interval" and q.retest.pairable_units == 5 * 4 * 2
    assert q.excluded == {"gold_sequences": 8, "repeat_ratings": 5 * 4 * 2}
    json.dumps(q.to_dict(), allow_nan=False)


def test_dropping_the_random_rater_raises_alpha(simulated):
    """Sanity of the statistics end to end: the noise the flags point at is what lowers alpha."""
    from motionscope.engine.rating.agreement import reliability
    from motionscope.engine.rating.alignment import collect, rater_matrix

    with Store(simulated) as store:
        points, _ = collect(store, store.study().id, None)
    all_raters = ["cara", "dev", "eli", "rand", "lefty"]
    with_rand = reliability(rater_matrix(points, all_raters), "interval", 0).alpha
    without = reliability(rater_matrix(points, [x for x in all_raters if x != "rand"]), "interval", 0).alpha
    assert without > with_rand + 0.1


def test_retest_and_side_bias_on_hand_made_records():
    def rec(i, rater, left, right, scores, pref, repeat_of=None, time_s=10.0):
        return Q.TrialRecord(
            i,
            rater,
            i,
            "it",
            False,
            {"left": left, "right": right},
            repeat_of,
            scores={"left": scores[0], "right": scores[1]},
            labels={"left": {"physical": "good"}, "right": {"physical": "major_issues"}},
            preference=pref,
            time_s=time_s,
            revisions=1,
        )

    records = [
        rec(1, "a", 10, 11, (8, 3), "left"),
        rec(2, "a", 12, 13, (7, 7), "tie"),
        rec(3, "a", 11, 10, (4, 7), "right", repeat_of=1),  # same motions, sides swapped: consistent
        rec(4, "b", 10, 11, (8, 3), "left"),
        rec(5, "b", 11, 10, (3, 9), "left", repeat_of=4),
    ]
    retest = Q.repeat_consistency(records)
    assert retest["a"].pairs == 1 and retest["a"].mean_abs_diff == pytest.approx(1.0)  # |8-7|, |3-4|
    assert retest["a"].preference.share == 1.0 and retest["a"].labels == {"physical": 0.0}
    assert retest["b"].preference.share == 0.0 and retest["b"].mean_abs_diff == pytest.approx(0.5)  # |8-9|, |3-3|
    side = Q.side_bias(records)
    assert (side["b"].left, side["b"].right, side["b"].left_share) == (2, 0, 1.0)
    assert side["a"].tie == 1 and side["a"].trials == 3
    # against b's first showing of 10 and 11 (8, 3): a's trial 1 is (8 - 3) - (8 - 3) = 0, trial 3
    # (4 - 7) - (3 - 8) = 2; trial 2's motions b never saw
    assert side["a"].score_trials == 2 and side["a"].score_diff == pytest.approx(1.0)
    gold = {10: {"physical": "good"}, 11: {"physical": "major_issues"}}
    acc = Q.gold_accuracy(
        records, gold, __import__("motionscope.engine.rating.rubric", fromlist=["Rubric"]).Rubric.default()
    )
    # trial 3 shows 11 on the left, labelled good: wrong; preferred the right one (10): right
    assert acc["a"]["dimensions"]["physical"].correct == 2 and acc["a"]["dimensions"]["physical"].n == 4
    assert (acc["a"]["preference"].correct, acc["a"]["preference"].n) == (2, 2)
    assert (acc["b"]["preference"].correct, acc["b"]["preference"].n) == (1, 2)


def test_report_html_shows_what_a_study_lead_needs(simulated):
    with Store(simulated) as store:
        q = study_quality(store, resamples=200)
    text = render_html(q)
    for heading in (
        "Raters to look at",
        "Raters",
        "Gold accuracy per rubric dimension",
        "Repeat consistency (test–retest)",
        "Agreement among raters",
    ):
        assert f">{heading}<" in text, heading
    for level in ("nominal", "ordinal", "interval", "ratio"):
        assert f"<th>{level}</th>" in text
    assert "clicking through?" in text and "side bias" in text and "no ratings yet" in text
    assert "unit-resampling percentile bootstrap" in text
    assert len(re.findall(r'src="data:image/png;base64,|src=\'data:image/png;base64,', text)) >= 1
    words = re.sub(r"data:image/png;base64,[^'\"]+", "", text)
    assert not re.search(r"\bnan\b|-0\.00\b|\+ -", words, re.IGNORECASE)


def test_study_report_cli_html_json_and_errors(simulated, tmp_path, capsys):
    out = tmp_path / "report.html"
    assert main(["study", "report", str(simulated), "--out", str(out), "--resamples", "100"]) == 0
    printed = capsys.readouterr().out
    assert out.exists() and str(out.resolve()) in printed and "rand" in printed and "click_through" in printed
    assert main(["study", "report", str(simulated), "--json", "--resamples", "100"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["flags"]["rand"][0]["code"] == "click_through" and "report" not in data
    assert data["raters"]["zoe"]["done"] == 0 and data["krippendorff_alpha_levels"]["ratio"]["level"] == "ratio"
    assert main(["study", "report", str(simulated), "--out", str(tmp_path / "report.txt")]) == 2
    assert "report.txt: the report must end in .html" in capsys.readouterr().err
    assert main(["study", "report", str(tmp_path / "missing.db")]) == 2
    assert "missing.db: no such rating store" in capsys.readouterr().err
    assert main(["study", "report", str(simulated), "--judge", "oracle", "--json"]) == 2
    assert "no assessments by judge 'oracle'" in capsys.readouterr().err


def test_align_report_links_the_study_report_and_reports_gold(simulated, tmp_path, capsys):
    path = tmp_path / "judged.db"
    path.write_bytes(simulated.read_bytes())
    rng = np.random.default_rng(0)
    with Store(path) as store:
        study = store.study()
        for s in store.sequences(study.id):
            good = s["method"] == "clean"
            store.add_assessment(
                s["id"],
                Assessment(
                    "fake",
                    "1",
                    "paper@1",
                    {"physical": "good" if good else "major_issues"},
                    float(np.clip((8 if good else 3) + rng.normal(0, 1), 0, 10)),
                ),
            )
    report = tmp_path / "align.html"
    assert main(["align", str(path), "--report", str(report), "--json", "--resamples", "200"]) == 0
    data = json.loads(capsys.readouterr().out)
    study_report = tmp_path / "align.study.html"
    assert data["study_report"] == str(study_report.resolve()) and study_report.exists()
    assert "href='align.study.html'" in report.read_text() and "href='align.html'" in study_report.read_text()
    assert data["excluded"] == {"gold_sequences": 8, "repeat_ratings": 40}
    assert data["gold"]["judge"]["dimensions"]["physical"]["share"] == 1.0
    assert data["gold"]["raters"]["cara"]["overall"]["n"] == 12
    assert data["raters"]["without_ratings"] == ["zoe"] and data["per_evaluator"]["zoe"]["status"] == "no_ratings"
    assert data["overall"]["pearson_boot"]["method"] == "percentile bootstrap over pairs"
    assert set(data["krippendorff_alpha_levels"]) == {"nominal", "ordinal", "interval", "ratio"}
    assert "Judge vs humans" in study_report.read_text()


def test_report_of_a_study_nobody_has_rated_yet(tmp_path, capsys):
    from rating_fixtures import small_spec

    path = tmp_path / "empty.db"
    with Store(path, create=True) as store:
        store.create_study(small_spec())
    assert main(["study", "report", str(path)]) == 0
    out = capsys.readouterr().out
    assert "0/" in out and "no_ratings" in out
    html_text = (tmp_path / "empty.report.html").read_text()
    assert "agreement cannot be measured" in html_text or "no_overlap" in html_text


def _judged_copy(simulated, tmp_path):
    """The simulated study with a judge that sees the true quality through noise."""
    from study_simulation import simulated_spec

    path = tmp_path / "judged.db"
    path.write_bytes(simulated.read_bytes())
    _, truth = simulated_spec(0)
    rng = np.random.default_rng(0)
    with Store(path) as store:
        for s in store.sequences(store.study().id):
            quality, _ = truth[(s["key"], s["method"])]
            store.add_assessment(
                s["id"],
                Assessment(
                    "heuristic",
                    "1",
                    "paper@1",
                    {"physical": "good" if s["method"] == "clean" else "major_issues"},
                    float(np.clip(quality + rng.normal(0, 1.2), 0, 10)),
                ),
            )
    return path


SCREENSHOT_ENV = "MOTIONSCOPE_STUDY_REPORT_SCREENSHOT"


def test_the_report_renders_in_a_browser_and_fits_the_page(simulated, tmp_path):
    """Chromium opens the report: every plot decodes, nothing is wider than a 1280 px window,
    and the flagged raters stand out. The screenshot is the one in docs/ (with the env var)."""
    import os
    import shutil
    from pathlib import Path

    sync_api = pytest.importorskip("playwright.sync_api")
    chromium = shutil.which("chromium") or "/usr/bin/chromium"
    if not os.path.exists(chromium):
        pytest.skip("Debian's chromium is not installed (scripts/setup.sh installs it)")
    path = _judged_copy(simulated, tmp_path)
    report = tmp_path / "report.html"
    assert main(["study", "report", str(path), "--out", str(report), "--resamples", "500"]) == 0
    errors = []
    with sync_api.sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=chromium, args=["--headless", "--no-sandbox", "--disable-gpu"])
        try:
            page = browser.new_page(viewport={"width": 1280, "height": 900})
            page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
            page.goto(report.as_uri())
            sizes = page.eval_on_selector_all("img", "imgs => imgs.map(i => [i.complete, i.naturalWidth])")
            assert len(sizes) == 2 and all(done and width > 300 for done, width in sizes)
            assert page.evaluate("document.documentElement.scrollWidth") <= 1280
            flagged = page.eval_on_selector_all(
                "table.raters tr.flagged td:first-child", "cells => cells.map(c => c.innerText)"
            )
            assert flagged == ["rand", "lefty"]  # zoe has not started: no red mark
            assert "Judge vs humans" in page.inner_text("body")
            shot = Path(os.environ.get(SCREENSHOT_ENV) or tmp_path / "study-report.png")
            page.screenshot(path=str(shot), full_page=True)
        finally:
            browser.close()
    assert not errors
