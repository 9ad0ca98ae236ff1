"""The SQLite rating store: studies, seeded assignments, validated revisions, migrations,
export/import, and the crash and concurrency guarantees."""

from __future__ import annotations

import os
import signal
import sqlite3
import subprocess
import sys
import textwrap
import time
from collections import Counter
from pathlib import Path

import pytest

from motionscope.engine.rating.judges.base import Assessment, motion_content_hash
from motionscope.engine.rating.store import MIGRATIONS, SCHEMA_VERSION, RatingError, Store, StoreError
from motionscope.engine.rating.study import plan_assignments
from rating_fixtures import complete_rating, small_spec

TESTS = Path(__file__).resolve().parent


@pytest.fixture()
def store(tmp_path):
    s = Store(tmp_path / "ratings.db", create=True)
    s.create_study(small_spec())
    yield s
    s.close()


def test_wal_mode_and_schema_version(store):
    assert store.db.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    assert store.schema_version == SCHEMA_VERSION


def test_assignments_are_balanced_seeded_and_blind_to_method_order(tmp_path):
    spec = small_spec(n_items=6, raters=("a", "b", "c", "d"), raters_per_item=2, seed=3)
    trials = plan_assignments(spec)
    assert trials == plan_assignments(small_spec(n_items=6, raters=("a", "b", "c", "d"), raters_per_item=2, seed=3))
    assert trials != plan_assignments(small_spec(n_items=6, raters=("a", "b", "c", "d"), raters_per_item=2, seed=4))
    per_item = Counter()
    for t in trials:
        per_item[(t.item_key, t.rater)] += 1
    raters_of_item = Counter(k for k, _ in per_item)
    assert set(raters_of_item.values()) == {2}  # each item: exactly 2 raters
    load = Counter(t.rater for t in trials)
    assert max(load.values()) - min(load.values()) <= 2  # 3 methods -> 2 trials per item
    # every rater who sees an item rates each of its 3 methods exactly once
    for key, rater in per_item:
        shown = [m for t in trials if t.item_key == key and t.rater == rater for m in (t.left, t.right) if m]
        assert sorted(shown) == ["a", "b", "c"]
    # left/right placement is random: method "a" is not always on the left
    assert {t.left for t in trials} == {"a", "b", "c"}
    with Store(tmp_path / "x.db", create=True) as s:
        info = s.create_study(spec)
        stored = [(x.rater, x.position, x.item_key) for r in spec.raters for x in s.assignments(info.id, r)]
        assert sorted(stored) == sorted((t.rater, t.position, t.item_key) for t in trials)
        assert info.seed == 3 and info.raters_per_item == 2


def test_motions_round_trip_and_dedupe(store):
    info = store.study()
    seqs = store.sequences(info.id)
    assert len(seqs) == 12
    m = store.sequence_motion(seqs[0]["id"])
    assert m.fps == 30 and m.joints.shape == (40, 22, 3)
    spec = small_spec()
    assert motion_content_hash(m) == motion_content_hash(spec.items[0].motions["a"])
    assert store.put_motion(spec.items[0].motions["a"]) == seqs[0]["motion_id"]


def test_submit_revisions_never_overwrite(store):
    info = store.study()
    a = store.assignments(info.id, "r1")[0]
    assert a.revision == 0
    assert (
        store.submit(
            a.id,
            complete_rating(a, 4),
            app_version="t",
            time_spent_s=3.5,
            preference="left" if len(a.sides) == 2 else None,
        )
        == 1
    )
    assert store.submit(a.id, complete_rating(a, 9), app_version="t", time_spent_s=1.0) == 2
    assert store.assignment(a.id).revision == 2
    first, latest = store.submission(a.id, 1), store.submission(a.id)
    assert first["ratings"]["left"]["score"] == 4 and latest["ratings"]["left"]["score"] == 9
    assert first["time_spent_s"] == 3.5 and first["app_version"] == "t" and first["submitted_at"]
    rows = store.rating_rows(info.id)
    assert {r["revision"] for r in rows} == {2} and {r["score"] for r in rows} == {9}
    assert len(store.rating_rows(info.id, latest_only=False)) == 2 * len(a.sides)


def test_raters_by_id_and_the_stored_submissions_are_read_through_the_store(store, tmp_path):
    info = store.study()
    other = store.create_study(small_spec(name="other", raters=("zed",)))
    ids = {name: i for i, name in enumerate(("r1", "r2", "r3", "zed"), 1)}  # rater ids follow enrolment
    assert store.rater_name(info.id, ids["r2"]) == "r2"
    assert store.rater_name(info.id, ids["zed"]) is None  # another study's rater
    assert store.rater_name(other.id, ids["zed"]) == "zed" and store.rater_name(info.id, 999) is None
    assert store.submission_count() == 0 and store.submission_keys() == []
    a = store.assignments(info.id, "r2")[0]
    store.submit(a.id, complete_rating(a), app_version="t")
    store.submit(a.id, complete_rating(a, 8), app_version="t")
    assert store.submission_count() == 2
    assert store.submission_keys() == [("r2", a.id, 1), ("r2", a.id, 2)]


@pytest.mark.parametrize(
    "mutate, message",
    [
        (lambda r, a: r.pop("left"), "the left motion is not rated"),
        (lambda r, a: r["left"].update(score=11), r"score: must be an integer 1-10, got 11"),
        (lambda r, a: r["left"].update(score=7.5), "score: must be an integer"),
        (lambda r, a: r["left"].pop("score"), "score: missing"),
        (lambda r, a: r["left"]["labels"].update(physical="meh"), "unknown label 'meh'"),
        (lambda r, a: r["left"]["labels"].pop("correct"), "dimension 'correct' is missing"),
        (lambda r, a: r.update(middle={}), "side 'middle' is not shown"),
    ],
)
def test_incomplete_or_invalid_rating_is_refused_and_nothing_stored(store, mutate, message):
    info = store.study()
    a = store.assignments(info.id, "r1")[0]
    rating = complete_rating(a)
    mutate(rating, a)
    with pytest.raises(RatingError, match=message):
        store.submit(a.id, rating, app_version="t")
    assert store.rating_rows(info.id, latest_only=False) == []


def test_other_raters_assignment_and_bad_preference_refused(store):
    info = store.study()
    a = store.assignments(info.id, "r1")[0]
    with pytest.raises(RatingError, match="another rater"):
        store.submit(a.id, complete_rating(a), app_version="t", rater="r2")
    with pytest.raises(RatingError, match="preference"):
        store.submit(a.id, complete_rating(a), app_version="t", preference="both")
    with pytest.raises(StoreError, match="no rater 'zed'"):
        store.assignments(info.id, "zed")


def test_add_rater_late_gets_every_item(store):
    info = store.study()
    store.add_rater(info.id, "late")
    mine = store.assignments(info.id, "late")
    assert len(mine) == 4 * 2 and {x.item_key for x in mine} == {f"item{i}" for i in range(4)}
    with pytest.raises(StoreError, match="already has a rater 'late'"):
        store.add_rater(info.id, "late")


def test_assessments_latest_per_judge(store):
    info = store.study()
    seq = store.sequences(info.id)[0]["id"]
    for score in (3.0, 8.0):
        store.add_assessment(seq, Assessment("j", "1", "paper@1", {"physical": "good"}, score, ("correct",)))
    got = store.assessments(info.id, "j")
    assert len(got) == 1 and got[0]["score"] == 8.0 and got[0]["not_judged"] == ["correct"]
    assert store.judges(info.id) == ["j"]


def test_migration_from_v1_keeps_data(tmp_path):
    path = tmp_path / "old.db"
    db = sqlite3.connect(path)
    db.executescript(MIGRATIONS[0] + "PRAGMA user_version = 1;")
    db.execute(
        "INSERT INTO studies (name, rubric_json, rubric_id, seed, created_at) VALUES ('old', ?, 'paper@1', 1, 'now')",
        (__import__("motionscope.engine.rating", fromlist=["Rubric"]).Rubric.default().to_json(),),
    )
    db.commit()
    db.close()
    with Store(path) as s:
        assert s.schema_version == SCHEMA_VERSION
        assert s.study().name == "old"
        cols = [r[1] for r in s.db.execute("PRAGMA table_info(submissions)")]
        assert "client" in cols


def test_newer_or_foreign_database_refused(tmp_path):
    path = tmp_path / "new.db"
    sqlite3.connect(path).execute(f"PRAGMA user_version = {SCHEMA_VERSION + 1}").connection.close()
    with pytest.raises(StoreError, match="newer than this motionscope"):
        Store(path)
    other = tmp_path / "other.db"
    c = sqlite3.connect(other)
    c.execute("CREATE TABLE t (x)")
    c.commit()
    c.close()
    with pytest.raises(StoreError, match="not a motionscope rating store"):
        Store(other)
    (tmp_path / "junk.db").write_bytes(b"this is not sqlite at all" * 100)
    with pytest.raises(StoreError, match="junk.db"):
        Store(tmp_path / "junk.db")
    with pytest.raises(StoreError, match="no such rating store"):
        Store(tmp_path / "missing.db")


# ------------------------------------------------------------------ processes
WORKER = textwrap.dedent("""
    import sys
    sys.path.insert(0, {tests!r})
    from motionscope.engine.rating.store import Store
    from rating_fixtures import complete_rating
    path, rater, rounds = sys.argv[1], sys.argv[2], int(sys.argv[3])
    s = Store(path, timeout_s=120)
    study = s.study()
    for r in range(rounds):
        for a in s.assignments(study.id, rater):
            rev = s.submit(a.id, complete_rating(a, 1 + (a.position + r) % 10), app_version="worker",
                           time_spent_s=0.1)
            print("saved", a.id, rev, flush=True)
    print("done", flush=True)
""")


def _worker(tmp_path, store_path, rater, rounds):
    script = tmp_path / "worker.py"
    script.write_text(WORKER.format(tests=str(TESTS)))
    env = dict(os.environ, OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
    return subprocess.Popen(
        [sys.executable, str(script), str(store_path), rater, str(rounds)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )


def test_concurrent_rater_processes_lose_nothing(tmp_path):
    path = tmp_path / "shared.db"
    raters = ("r1", "r2", "r3", "r4")
    with Store(path, create=True) as s:
        s.create_study(small_spec(n_items=6, raters=raters))
    procs = [_worker(tmp_path, path, r, rounds=3) for r in raters]
    saved, outputs = [], {}
    for rater, p in zip(raters, procs, strict=True):
        out, err = p.communicate(timeout=240)
        assert p.returncode == 0, err
        outputs[rater] = (out[-500:], err[-500:])
        saved += [tuple(map(int, line.split()[1:])) for line in out.splitlines() if line.startswith("saved")]
    with Store(path) as s:
        assert s.integrity_check() == "ok"
        stored = {(r[0], r[1]) for r in s.db.execute("SELECT assignment_id, revision FROM submissions")}
        n_assign = s.db.execute("SELECT count(*) FROM assignments").fetchone()[0]
    assert len(saved) == n_assign * 3 == len(stored), (len(saved), n_assign, len(stored), outputs)
    assert set(saved) == stored
    assert {rev for _, rev in stored} == {1, 2, 3}


def test_sigkill_mid_session_loses_no_submitted_rating(tmp_path):
    path = tmp_path / "crash.db"
    with Store(path, create=True) as s:
        s.create_study(small_spec(n_items=6, raters=("r1",)))
    p = _worker(tmp_path, path, "r1", rounds=1000)
    acknowledged = []
    deadline = time.time() + 120
    while len(acknowledged) < 25 and time.time() < deadline:
        line = p.stdout.readline()
        if line.startswith("saved"):
            acknowledged.append(tuple(map(int, line.split()[1:])))
    os.kill(p.pid, signal.SIGKILL)  # mid-loop: most likely inside a submit of the next rating
    p.wait(timeout=30)
    acknowledged += [tuple(map(int, l.split()[1:])) for l in p.stdout.read().splitlines() if l.startswith("saved")]
    assert p.returncode == -signal.SIGKILL and len(acknowledged) >= 25
    with Store(path) as s:
        assert s.integrity_check() == "ok"
        stored = {(r[0], r[1]) for r in s.db.execute("SELECT assignment_id, revision FROM submissions")}
        # every acknowledged rating is there, with all its sides; at most one unacknowledged extra
        assert set(acknowledged) <= stored and len(stored) - len(acknowledged) <= 1
        orphans = s.db.execute(
            "SELECT count(*) FROM submissions sub WHERE NOT EXISTS"
            " (SELECT 1 FROM ratings r WHERE r.submission_id = sub.id)"
        ).fetchone()[0]
        assert orphans == 0
        assert s.db.execute("PRAGMA foreign_key_check").fetchall() == []
        a = s.assignments(s.study().id, "r1")[0]
        assert s.submit(a.id, complete_rating(a), app_version="after") >= 1  # still writable


def test_a_failed_commit_leaves_no_transaction_behind(store):
    """A group whose COMMIT fails (here a deferred constraint) is rolled back whole, and the
    connection's next rating is its own transaction, not a savepoint of the failed one."""
    a = store.assignments(store.study().id, "r1")[0]
    request = dict(assignment_id=a.id, ratings=complete_rating(a, 5), app_version="t")
    assert store.stage_many([request, request]) == [1, 2]
    store.db.execute("PRAGMA defer_foreign_keys = ON")
    store.db.execute(
        "INSERT INTO ratings (submission_id, sequence_id, side, score, labels_json) VALUES (999999, 1, 'left', 5, '{}')"
    )
    with pytest.raises(sqlite3.IntegrityError):
        store.commit_staged()
    assert not store.db.in_transaction
    assert store.submission(a.id) is None
    assert store.submit(a.id, complete_rating(a, 5), app_version="t") == 1
    with pytest.raises(StoreError, match="no staged"):
        store.commit_staged()
