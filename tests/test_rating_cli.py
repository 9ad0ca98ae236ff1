"""`motionscope study`, `judge` and `align` end to end on small joint-only studies."""

from __future__ import annotations

import json

import numpy as np
import pytest

from motionscope.cli import main
from motionscope.engine.io import save_motion
from motionscope.engine.motion import Motion
from motionscope.engine.rating.store import Store
from motionscope.engine.rating.study import StudyItem, StudySpec
from rating_fixtures import complete_rating, small_spec, standing_joints


def jitter_spec(name="cli") -> StudySpec:
    """Clean standing clips and jittered copies: the heuristic judge scores them apart."""
    rng = np.random.default_rng(0)
    items = []
    for i in range(6):
        actions = ("stand",) if i % 2 else ("stand", "sway")
        clean = standing_joints(frames=45, seed=i)
        noisy = clean + rng.normal(0, 0.01 + 0.01 * i, clean.shape).astype(np.float32)
        items.append(
            StudyItem(
                f"it{i}",
                " then ".join(actions),
                actions,
                {"clean": Motion(30.0, joints=clean), "jitter": Motion(30.0, joints=noisy)},
                family=("locomotion", "gesture")[i % 2],
            )
        )
    return StudySpec(name, items, raters=["ann", "bob", "cy"], seed=1)


def rate_all(store: Store, noise: float = 1.0, seed: int = 0) -> None:
    """Raters who like clean motions: 8 +- noise for clean, 3 +- noise for jitter."""
    rng = np.random.default_rng(seed)
    study = store.study()
    method = {s["id"]: s["method"] for s in store.sequences(study.id)}
    for rater in store.raters(study.id):
        for a in store.assignments(study.id, rater):
            r = complete_rating(a)
            for side in a.sides:
                base = 8 if method[a.sequence_id(side)] == "clean" else 3
                r[side]["score"] = int(np.clip(round(base + rng.normal(0, noise)), 1, 10))
            store.submit(a.id, r, app_version="test", time_spent_s=2.0, preference="left")


def run_cli(capsys, *argv) -> tuple[int, str, str]:
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture()
def rated_store(tmp_path):
    path = tmp_path / "study.db"
    with Store(path, create=True) as s:
        s.create_study(jitter_spec())
        rate_all(s)
    return path


def test_heuristic_judge_then_align_report(rated_store, tmp_path, capsys):
    code, out, _ = run_cli(capsys, "judge", rated_store, "--judge", "heuristic", "--json")
    assert code == 0 and json.loads(out)["assessed"] == 12
    code, out, _ = run_cli(capsys, "judge", rated_store, "--judge", "heuristic", "--json")
    assert json.loads(out)["skipped_already_assessed"] == 12 and json.loads(out)["assessed"] == 0
    with Store(rated_store) as s:
        a = {x["method"]: x for x in s.assessments(s.study().id, "heuristic") if x["item"] == "it4"}
        assert a["clean"]["labels"]["physical"] == "good" and a["jitter"]["labels"]["physical"] == "major_issues"
    report = tmp_path / "align.html"
    code, out, _ = run_cli(capsys, "align", rated_store, "--json", "--report", report)
    result = json.loads(out)
    assert code == 0 and result["judge"] == "heuristic" and result["n_paired"] == 12
    assert result["overall"]["status"] == "ok" and result["overall"]["pearson_r"] > 0.7
    assert set(result["per_category"]) == {"single", "multi"} and set(result["per_evaluator"]) == {"ann", "bob", "cy"}
    assert result["krippendorff_alpha"]["status"] == "ok"
    assert any("does not judge correct, order" in n for n in result["notes"])
    html = report.read_text()
    assert html.count("data:image/png;base64,") == 3 and "does not judge" in html
    code, out, _ = run_cli(capsys, "align", rated_store)
    assert code == 0 and "overall" in out and "Krippendorff" in out and "rater bob" in out


def test_import_judge_and_bad_lines(rated_store, tmp_path, capsys):
    good = tmp_path / "a.jsonl"
    lines = [
        {"item": f"it{i}", "method": m, "judge": "vlm", "score": 9.0 if m == "clean" else 2.0}
        for i in range(6)
        for m in ("clean", "jitter")
    ]
    lines[0] = {
        "item": "it0",
        "method": "clean",
        "judge": "vlm",
        "labels": {"correct": "all_correct", "order": "yes", "transition": "abrupt", "physical": "good"},
    }
    good.write_text("\n".join(json.dumps(x) for x in lines) + "\n")
    code, out, _ = run_cli(capsys, "judge", rated_store, "--judge", "import", good, "--json")
    assert code == 0 and json.loads(out)["assessed"] == 12
    with Store(rated_store) as s:
        got = {(x["item"], x["method"]): x["score"] for x in s.assessments(s.study().id, "vlm")}
    assert got[("it0", "clean")] == 8.0 and got[("it1", "jitter")] == 2.0
    bad = tmp_path / "bad.jsonl"
    bad.write_text(
        json.dumps(lines[1])
        + "\n"
        + json.dumps({"item": "it0", "method": "clean", "judge": "vlm", "labels": {"correct": "nope"}})
        + "\n"
    )
    code, _, err = run_cli(capsys, "judge", rated_store, "--judge", "import", bad)
    assert code == 2 and f"{bad}:2" in err and "unknown label 'nope'" in err and len(err.strip().splitlines()) == 1
    code, out, _ = run_cli(capsys, "align", rated_store, "--json")
    assert code == 0 and json.loads(out)["judge"] == "vlm"  # the only judge
    second = tmp_path / "b.jsonl"
    second.write_text(json.dumps(lines[1] | {"judge": "other"}) + "\n")
    assert run_cli(capsys, "judge", rated_store, "--judge", "import", second)[0] == 0
    code, _, err = run_cli(capsys, "align", rated_store)
    assert code == 2 and "2 judges (other, vlm); name one with --judge" in err
    code, out, _ = run_cli(capsys, "align", rated_store, "--judge", "vlm", "--json")
    assert json.loads(out)["overall"]["pearson_r"] > 0.7


def test_export_import_round_trip(rated_store, tmp_path, capsys):
    with Store(rated_store) as s:
        a = s.assignments(s.study().id, "ann")[0]
        s.submit(a.id, complete_rating(a, 10), app_version="test", time_spent_s=1.0)  # a revision
        before = s.rating_rows(s.study().id, latest_only=False)
    for ext in ("csv", "jsonl"):
        out_file = tmp_path / f"ratings.{ext}"
        code, out, _ = run_cli(capsys, "study", "export", rated_store, "--out", out_file)
        assert code == 0 and out.strip().endswith(f"ratings.{ext}")
        fresh = tmp_path / f"fresh_{ext}.db"
        with Store(fresh, create=True) as s:
            s.create_study(jitter_spec())
        code, out, _ = run_cli(capsys, "study", "import", fresh, out_file)
        assert code == 0 and f"{len(before) // 2} ratings added" in out
        with Store(fresh) as s:
            after = s.rating_rows(s.study().id, latest_only=False)
        strip = lambda rows: [{k: v for k, v in r.items() if k not in ("client", "sequence_id")} for r in rows]
        assert strip(after) == strip(before)
        code, out, _ = run_cli(capsys, "study", "import", fresh, out_file)
        assert code == 0 and "0 ratings added" in out
    header = (tmp_path / "ratings.csv").read_text().splitlines()[0].split(",")
    for col in (
        "rater",
        "item",
        "method",
        "side",
        "position",
        "revision",
        "score",
        "label_physical",
        "preference",
        "time_spent_s",
        "submitted_at",
        "app_version",
    ):
        assert col in header
    other = tmp_path / "other.db"
    with Store(other, create=True) as s:
        s.create_study(small_spec(name="cli"))  # same name, different items
    code, _, err = run_cli(capsys, "study", "import", other, tmp_path / "ratings.csv")
    assert code == 2 and "ratings.csv:" in err
    # unreadable files: the messages of every JSON file a user writes (engine/io/json_files.py)
    broken = tmp_path / "broken.jsonl"
    broken.write_text((tmp_path / "ratings.jsonl").read_text().splitlines()[0] + "\n{not json\n")
    binary = tmp_path / "binary.csv"
    binary.write_bytes(b"\xff\xfe rater,item")
    for path, message in (
        (broken, f"{broken}:2: not valid JSON"),
        (binary, f"{binary}: not a UTF-8 text file"),
        (tmp_path / "missing.csv", "missing.csv: cannot read"),
    ):
        code, _, err = run_cli(capsys, "study", "import", rated_store, path)
        assert code == 2 and message in err and len(err.strip().splitlines()) == 1, err


def test_create_from_spec_list_and_errors(tmp_path, capsys):
    for i, m in enumerate(("a", "b")):
        save_motion(Motion(30.0, joints=standing_joints(frames=30, seed=i)), tmp_path / f"{m}.npz")
    spec = {
        "name": "mine",
        "raters": ["x", "y"],
        "seed": 5,
        "items": [
            {
                "key": "k1",
                "prompt": "wave",
                "actions": ["wave"],
                "family": "gesture",
                "motions": {"m1": "a.npz", "m2": "b.npz"},
            }
        ],
    }
    (tmp_path / "spec.json").write_text(json.dumps(spec))
    store = tmp_path / "s.db"
    code, out, _ = run_cli(capsys, "study", "create", store, "--spec", tmp_path / "spec.json", "--json")
    assert code == 0 and json.loads(out)["sequences"] == 2
    code, out, _ = run_cli(capsys, "study", "list", store, "--json")
    (s,) = json.loads(out)["studies"]
    assert s["study"] == "mine" and s["progress"] == {"x": {"done": 0, "total": 1}, "y": {"done": 0, "total": 1}}
    code, _, err = run_cli(capsys, "study", "create", store, "--spec", tmp_path / "spec.json")
    assert code == 2 and "already exists" in err
    code, _, err = run_cli(capsys, "align", tmp_path / "none.db")
    assert code == 2 and "none.db: no such rating store" in err
    code, _, err = run_cli(capsys, "judge", store, "--judge", "oracle")
    assert code == 2 and "unknown judge 'oracle'" in err
    code, out, err = run_cli(capsys, "align", store)  # no judge scores, no ratings: says what to run
    assert code == 0 and "run `motionscope judge" in err and "undefined" in out


def test_gemini_without_key_fails_cleanly(rated_store, capsys, monkeypatch):
    monkeypatch.delenv("GEMINI_API_KEY", raising=False)
    code, _, err = run_cli(capsys, "judge", rated_store, "--judge", "gemini")
    assert code == 2 and "GEMINI_API_KEY" in err


def test_align_without_judge_scores_says_run_judge_and_reports_rater_agreement(rated_store, tmp_path, capsys):
    code, out, err = run_cli(capsys, "align", rated_store)
    assert code == 0
    assert "motionscope judge" in err and "motionscope judge" in out
    assert "Krippendorff's alpha (score, interval): 0." in out or "Krippendorff's alpha (score, interval): -" in out
    code, out, _ = run_cli(capsys, "align", rated_store, "--json", "--report", tmp_path / "a.html")
    result = json.loads(out)
    assert code == 0 and result["judge"] is None and result["n_paired"] == 0
    assert result["krippendorff_alpha"]["status"] == "ok" and result["krippendorff_alpha"]["alpha"] > 0.5
    assert any("motionscope judge" in n for n in result["notes"])
    assert "motionscope judge" in (tmp_path / "a.html").read_text()
