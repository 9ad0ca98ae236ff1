"""Study design: gold items, the planned overlap, repeat trials (never back to back, sides
swapped), their storage and migration, and that no rater is ever shown which trials they are."""

from __future__ import annotations

import dataclasses
import json
import sqlite3
from collections import Counter

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from motionscope.engine.rating.store import MIGRATIONS, SCHEMA_VERSION, Store, StoreError
from motionscope.engine.rating.study import StudyError, check_repeats, plan_assignments
from rating_fixtures import complete_rating, small_spec

GOLD = {"a": {"physical": "good"}, "b": {"physical": "major_issues"}}


def designed_spec(
    n_items=8,
    raters=("r1", "r2", "r3", "r4"),
    gold_items=2,
    core_items=2,
    repeats=3,
    raters_per_item=None,
    repeat_gap=4,
    seed=5,
    methods=("a", "b", "c", "d"),
):
    spec = small_spec(
        n_items=n_items + gold_items, methods=methods, raters=raters, raters_per_item=raters_per_item, seed=seed
    )
    for it in spec.items[n_items:]:
        it.gold = {m: dict(labels) for m, labels in GOLD.items()}
    spec.core_items, spec.repeats, spec.repeat_gap = core_items, repeats, repeat_gap
    return spec


def by_rater(trials):
    out = {}
    for t in trials:
        out.setdefault(t.rater, []).append(t)
    return {r: sorted(ts, key=lambda t: t.position) for r, ts in out.items()}


def test_gold_and_core_items_go_to_every_rater_and_the_rest_is_split():
    spec = designed_spec(n_items=10, core_items=3, gold_items=2)
    trials = plan_assignments(spec)
    seen = Counter()
    for t in trials:
        if t.repeat_of is None:
            seen[(t.item_key, t.rater)] += 1
    raters_of = Counter(item for item, _ in seen)
    gold = {it.key for it in spec.items if it.is_gold}
    core = {k for k, n in raters_of.items() if n == 4} - gold
    assert len(core) == 3 and all(raters_of[k] == 4 for k in gold)
    split = set(raters_of) - core - gold
    assert len(split) == 7 and all(raters_of[k] == 1 for k in split)  # "the rest split": one rater each
    load = Counter(r for (k, r) in seen if k in split)
    assert max(load.values()) - min(load.values()) <= 1
    spec.raters_per_item = 2  # or split two ways
    two = Counter(t.item_key for t in plan_assignments(spec) if t.repeat_of is None and t.item_key in split)
    assert set(two.values()) == {4}  # 2 raters x 2 trials (4 methods)


def test_repeats_swap_sides_come_later_never_back_to_back_and_never_repeat_gold():
    spec = designed_spec(repeats=3, repeat_gap=4)
    trials = plan_assignments(spec)
    assert trials == plan_assignments(designed_spec(repeats=3, repeat_gap=4))  # seeded
    gold = {it.key for it in spec.items if it.is_gold}
    for mine in by_rater(trials).values():
        assert [t.position for t in mine] == list(range(len(mine)))
        repeats = [t for t in mine if t.repeat_of is not None]
        assert len(repeats) == 3
        for t in repeats:
            o = mine[t.repeat_of]
            assert o.repeat_of is None and t.position - o.position >= 4
            assert (t.item_key, t.left, t.right) == (o.item_key, o.right, o.left) and t.item_key not in gold
        for a, b in zip(mine, mine[1:], strict=False):  # no trial is followed by its own repeat
            assert b.repeat_of != a.position


@settings(max_examples=80, deadline=None)
@given(st.integers(0, 10_000), st.integers(1, 12), st.integers(0, 4), st.integers(2, 6), st.integers(1, 4))
def test_repeats_are_never_back_to_back_for_any_seed_or_size(seed, n_items, repeats, gap, n_raters):
    spec = designed_spec(
        n_items=n_items,
        raters=[f"r{i}" for i in range(n_raters)],
        gold_items=1,
        core_items=min(1, n_items),
        repeats=repeats,
        repeat_gap=gap,
        seed=seed,
        methods=("a", "b", "c"),
    )
    try:
        trials = plan_assignments(spec)
    except StudyError as err:  # too few early two-motion trials for the repeats asked for
        assert "repeat" in str(err)
        return
    for mine in by_rater(trials).values():
        check_repeats(mine, gap)
        assert sum(t.repeat_of is not None for t in mine) == repeats
        assert all(b.repeat_of != a.position for a, b in zip(mine, mine[1:], strict=False))


def _v4_plan(spec):
    """The planner as schema-4 stores were planned (no gold, core or repeats), kept here
    verbatim so a change to the planner cannot silently re-plan old studies: ``study import``
    and ``add-rater`` rely on a seed giving the same trials."""
    import numpy as np

    raters, k = spec.raters, spec.raters_per_item
    if k is None or k >= len(raters):
        who = [list(raters) for _ in spec.items]
    else:
        order = np.random.default_rng([spec.seed, 0x5EED]).permutation(len(raters))
        who = [[raters[order[(i * k + j) % len(raters)]] for j in range(k)] for i in range(len(spec.items))]
    out = []
    for r_index, rater in enumerate(raters):
        rng = np.random.default_rng([spec.seed, 1 + r_index])
        pairs = []
        for it, rs in zip(spec.items, who, strict=True):
            if rater not in rs:
                continue
            methods = sorted(it.motions)
            shuffled = [methods[i] for i in rng.permutation(len(methods))]
            for s in range(0, len(shuffled), 2):
                chunk = shuffled[s : s + 2]
                pairs.append((it.key, chunk[0], chunk[1] if len(chunk) > 1 else None))
        order = rng.permutation(len(pairs))
        out += [(rater, pos, *pairs[i]) for pos, i in enumerate(order)]
    return out


@pytest.mark.parametrize("per_item, seed", [(None, 0), (2, 3), (1, 11)])
def test_a_study_without_design_is_planned_exactly_as_schema_4_planned_it(per_item, seed):
    plain = small_spec(n_items=6, raters=("a", "b", "c", "d"), raters_per_item=per_item, seed=seed)
    trials = plan_assignments(plain)
    assert all(t.repeat_of is None for t in trials)
    assert [(t.rater, t.position, t.item_key, t.left, t.right) for t in trials] == _v4_plan(plain)


@pytest.mark.parametrize(
    "change, words",
    [
        (lambda s: setattr(s.items[-1], "gold", {"zzz": {"physical": "good"}}), "method 'zzz'"),
        (lambda s: setattr(s.items[-1], "gold", {"a": {"physics": "good"}}), "unknown dimension 'physics'"),
        (lambda s: setattr(s.items[-1], "gold", {"a": {"physical": "fine"}}), "unknown label 'fine'"),
        (lambda s: setattr(s.items[0], "gold", {"a": {"order": "yes"}}), "does not apply to a single-action"),
        (lambda s: setattr(s, "core_items", 99), "core_items must be between 0 and 8"),
        (lambda s: setattr(s, "repeat_gap", 1), "repeat_gap must be at least 2"),
        (lambda s: setattr(s, "repeats", 40), "repeat(s) at least"),
    ],
)
def test_bad_designs_are_refused_with_the_reason(change, words):
    spec = designed_spec()
    change(spec)
    with pytest.raises(StudyError, match=words.replace("(", r"\(").replace(")", r"\)")):
        plan_assignments(spec)


# ---------------------------------------------------------------------------- the store
@pytest.fixture()
def designed_store(tmp_path):
    s = Store(tmp_path / "design.db", create=True)
    s.create_study(designed_spec())
    yield s
    s.close()


def test_the_store_keeps_the_design(designed_store):
    s = designed_store
    study = s.study()
    design = s.study_design(study.id)
    spec = designed_spec()
    assert (design.core_items, design.repeats, design.repeat_gap) == (2, 3, 4)
    assert design.gold_items == {it.key for it in spec.items if it.is_gold} and len(design.core) == 2
    seqs = {x["id"]: x for x in s.sequences(study.id)}
    assert {seqs[i]["method"] for i in design.gold} == {"a", "b"}
    assert all(design.gold[i] == GOLD[seqs[i]["method"]] for i in design.gold)
    planned = by_rater(plan_assignments(spec))
    for rater in s.raters(study.id):
        mine = s.assignments(study.id, rater)
        assert [(a.position, a.item_key) for a in mine] == [(t.position, t.item_key) for t in planned[rater]]
        ids = [a.id for a in mine]
        assert ids == sorted(ids)  # ids follow the presentation order
        rep = {a.id: design.repeat_of[a.id] for a in mine if a.id in design.repeat_of}
        assert len(rep) == 3
        by_id = {a.id: a for a in mine}
        for r, o in rep.items():
            assert (by_id[r].left_sequence_id, by_id[r].right_sequence_id) == (
                by_id[o].right_sequence_id,
                by_id[o].left_sequence_id,
            )
            assert by_id[r].position - by_id[o].position >= 4


def test_the_export_says_which_ratings_are_gold_and_which_trial_a_repeat_shows_again(designed_store, tmp_path):
    import csv

    from motionscope.engine.rating.exchange import export_ratings

    s = designed_store
    study = s.study()
    design = s.study_design(study.id)
    method = {x["id"]: x["method"] for x in s.sequences(study.id)}
    for a in s.assignments(study.id, "r1"):
        s.submit(a.id, complete_rating(a, 5), app_version="test", time_spent_s=2.0)
    out = tmp_path / "ratings.csv"
    export_ratings(s, None, out)
    rows = list(csv.DictReader(out.open()))
    trials = {(r["position"], r["side"]): r for r in rows}
    by_pos = {a.position: a for a in s.assignments(study.id, "r1")}
    repeats = [r for r in rows if r["repeat_of_position"]]
    assert len(repeats) == 2 * 3  # 3 repeats of r1's, two sides each
    for r in repeats:
        first = trials[(r["repeat_of_position"], "right" if r["side"] == "left" else "left")]
        assert (first["item"], first["method"]) == (r["item"], r["method"])  # same pair, sides swapped
        assert int(r["position"]) - int(r["repeat_of_position"]) >= 4
    for r in rows:
        seq = by_pos[int(r["position"])].sequence_id(r["side"])
        assert r["gold"] == ("1" if seq in design.gold else "0")
        assert method[seq] == r["method"]
    assert {r["gold"] for r in rows} == {"0", "1"}


def test_a_rater_enrolled_later_gets_the_repeats_too(designed_store):
    s = designed_store
    study = s.study()
    s.add_rater(study.id, "late")
    design = s.study_design(study.id)
    mine = s.assignments(study.id, "late")
    assert sum(a.id in design.repeat_of for a in mine) == 3
    gold_trials = [a for a in mine if a.item_key in design.gold_items]
    assert gold_trials and not any(a.id in design.repeat_of for a in gold_trials)


def test_migration_from_v4_keeps_ratings_and_reads_as_a_plain_design(tmp_path):
    """A store written before study design (schema 4) opens, migrates in place, keeps every
    rating, and reads as a study without gold, core or repeats."""
    path = tmp_path / "v4.db"
    db = sqlite3.connect(path)
    for v in range(4):
        db.executescript(MIGRATIONS[v])
    db.execute("PRAGMA user_version = 4")
    db.commit()
    db.close()
    # fill it the way the v4 code did: plain SQL of that schema
    spec = small_spec(n_items=2, raters=("ann", "bob"))
    trials = plan_assignments(spec)
    db = sqlite3.connect(path)
    db.execute(
        "INSERT INTO studies (name, rubric_json, rubric_id, seed, created_at) VALUES ('old', ?, 'paper@1', ?, 'then')",
        (spec.rubric.to_json(), spec.seed),
    )
    seq = {}
    for i, it in enumerate(spec.items, 1):
        db.execute(
            "INSERT INTO items (id, study_id, key, prompt, category, actions_json) VALUES (?, 1, ?, ?, ?, ?)",
            (i, it.key, it.prompt, it.category, json.dumps(list(it.actions))),
        )
        for m in sorted(it.motions):
            db.execute(
                "INSERT INTO motions (content_hash, fps, num_frames, data) VALUES (?, 30, 40, x'00')",
                (f"{it.key}-{m}",),
            )
            mid = db.execute("SELECT max(id) FROM motions").fetchone()[0]
            seq[(it.key, m)] = db.execute(
                "INSERT INTO sequences (item_id, method, motion_id) VALUES (?, ?, ?)", (i, m, mid)
            ).lastrowid
    raters = {
        r: db.execute("INSERT INTO raters (study_id, name, created_at) VALUES (1, ?, 'then')", (r,)).lastrowid
        for r in spec.raters
    }
    for t in trials:
        db.execute(
            "INSERT INTO assignments (rater_id, position, item_id, left_sequence_id, right_sequence_id)"
            " VALUES (?, ?, ?, ?, ?)",
            (
                raters[t.rater],
                t.position,
                1 + [it.key for it in spec.items].index(t.item_key),
                seq[(t.item_key, t.left)],
                seq[(t.item_key, t.right)] if t.right else None,
            ),
        )
    db.commit()
    db.close()
    with Store(path) as s:
        assert s.schema_version == SCHEMA_VERSION == 5
        study = s.study()
        design = s.study_design(study.id)
        assert (design.core_items, design.repeats, design.gold, design.repeat_of, design.core) == (
            0,
            0,
            {},
            {},
            frozenset(),
        )
        a = s.assignments(study.id, "ann")[0]
        assert s.submit(a.id, complete_rating(a, 6), app_version="after-migration", time_spent_s=3.0) == 1
        assert [r["score"] for r in s.rating_rows(study.id)] == [6] * len(a.sides)
        assert all(r["repeat_of"] is None for r in s.rating_rows(study.id))
    with Store(path) as s:  # a second open finds it migrated
        assert s.schema_version == 5


def test_enrolling_a_rater_who_cannot_fit_the_repeats_is_refused(tmp_path):
    spec = designed_spec(n_items=1, gold_items=0, core_items=1, repeats=1, repeat_gap=2, methods=("a", "b", "c", "d"))
    with Store(tmp_path / "x.db", create=True) as s:
        info = s.create_study(spec)  # 2 trials each: one repeat 2 positions later fits
        assert len(s.assignments(info.id, "r1")) == 3
        s.db.execute(
            "UPDATE studies SET design_json = ? WHERE id = ?",
            (json.dumps({"core_items": 1, "repeats": 3, "repeat_gap": 2}), info.id),
        )
        with pytest.raises(StoreError, match="repeat"):
            s.add_rater(info.id, "late")
        assert "late" not in s.raters(info.id)


# ---------------------------------------------------------------------------- blind to the design
HIDDEN = ("repeat", "gold", "overlap", "is_core", "core_items", "design")


def _keys(value) -> set[str]:
    if isinstance(value, dict):
        return set(value) | {k for v in value.values() for k in _keys(v)}
    if isinstance(value, list):
        return {k for v in value for k in _keys(v)}
    return set()


def test_the_web_page_is_never_told_which_trials_are_repeats_or_gold(tmp_path):
    pytest.importorskip("httpx")
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        from starlette.testclient import TestClient

    from motionscope.viewer.web.server import create_app

    path = tmp_path / "web.db"
    with Store(path, create=True) as s:
        info = s.create_study(designed_spec(raters=("ann", "bob")))
        token = s.create_invite(info.id, "ann")
        design = s.study_design(info.id)
        mine = s.assignments(info.id, "ann")
    with TestClient(create_app(path)) as client:
        h = {"Authorization": f"Bearer {token}"}
        session = client.get("/api/session", headers=h)
        texts = [session.text]
        listed = session.json()["trials"]
        assert len({frozenset(t) for t in listed}) == 1  # every trial listed with the same fields
        assert [t["id"] for t in listed] == [a.id for a in mine]
        trials, motions = {}, {}
        for a in mine:
            r = client.get(f"/api/trials/{a.id}", headers=h)
            texts.append(r.text)
            trials[a.id] = r.json()
            for side in a.sides:
                motions[(a.id, side)] = client.get(f"/api/trials/{a.id}/motion/{side}", headers=h).content
        assert len({frozenset(_keys(t)) for t in trials.values()}) == 1  # repeat, gold, core: the same fields
        for word in HIDDEN:
            assert not any(word in t.lower() for t in texts), word
        for a in mine:
            if a.id not in design.repeat_of:
                continue
            o = design.repeat_of[a.id]
            same = {k: v for k, v in trials[a.id].items() if k not in ("id", "position")}
            assert same == {k: v for k, v in trials[o].items() if k not in ("id", "position")}
            # the same two motions, sides swapped
            assert motions[(a.id, "left")] == motions[(o, "right")] and motions[(a.id, "right")] == motions[(o, "left")]
            assert trials[a.id]["position"] - trials[o]["position"] >= 2
        # rate every trial through the page's API: the study report reads the repeats and the times
        labels = {
            True: {"correct": "all_correct", "order": "yes", "transition": "seamless", "physical": "good"},
            False: {"correct": "all_correct", "physical": "good"},
        }
        for a in mine:
            t = trials[a.id]
            body = {
                "ratings": {side: {"labels": labels[t["multi_action"]], "score": 7} for side in t["sides"]},
                "preference": "tie" if len(t["sides"]) == 2 else None,
                "time_spent_s": 11.5,
            }
            assert client.post(f"/api/trials/{a.id}/rating", headers=h, json=body).status_code == 200
    from motionscope.engine.rating.study_report import study_quality

    with Store(path) as s:
        ann = next(r for r in study_quality(s, resamples=0).raters if r.rater == "ann")
    assert (ann.done, ann.repeats_done, ann.gold_done, ann.clients) == (
        len(mine),
        3,
        4,
        ["web"],
    )  # 2 gold items x 2 trials
    assert ann.retest.pairs == 3 and ann.retest.mean_abs_diff == 0 and ann.retest.preference.share == 1.0
    assert ann.time.median_s == 11.5


def test_the_desktop_screen_shows_a_repeat_exactly_like_any_trial(tmp_path):
    from ui_helpers import require_gl

    from motionscope.engine.rating.session import RatingSession
    from motionscope.viewer.ui.driver import Driver
    from motionscope.viewer.ui.platform_headless import HeadlessPlatform
    from motionscope.viewer.ui.screens.registry import open_app

    with Store(tmp_path / "desk.db", create=True) as s:
        info = s.create_study(
            designed_spec(raters=("ann", "bob"), n_items=3, core_items=3, gold_items=1, repeats=1, repeat_gap=2)
        )
        design = s.study_design(info.id)
        session = RatingSession(s, rater="ann")
        require_gl()
        app = open_app("rating", session, HeadlessPlatform((1100, 1000), delta_time=0.05), persist=False)
        drive = Driver(app)
        shown = {}
        try:
            for index in range(len(session.assignments)):
                session.go_to(index)
                drive.frames(3)
                marks = app.probe.last
                shown[session.current.id] = {
                    "marks": {k: m.text for k, m in marks.items() if k != "rating.progress"},
                    "items": sorted(
                        (it.name, it.viewport, it.motion.num_frames, float(it.motion.joints[5, 3, 0]))
                        for it in app.state.items
                    ),
                    "meta": [it.motion.meta for it in app.state.items],
                    "held": dataclasses.asdict(session.current),
                }
                for m in marks.values():
                    assert not any(word in (m.text or "").lower() for word in HIDDEN)
        finally:
            app.close()
        [(repeat, original)] = [(a, o) for a, o in design.repeat_of.items() if a in shown]
        assert shown[repeat]["marks"] == shown[original]["marks"]  # same prompt, same form, same buttons
        # what the screen holds of the repeat is the original's trial with the sides swapped: nothing in it could tell
        held, first = dict(shown[repeat]["held"]), shown[original]["held"]
        held["left_sequence_id"], held["right_sequence_id"] = held["right_sequence_id"], held["left_sequence_id"]
        assert {k: v for k, v in held.items() if k not in ("id", "position")} == {
            k: v for k, v in first.items() if k not in ("id", "position")
        }
        assert all(meta == {} for v in shown.values() for meta in v["meta"])
        swapped = sorted(("B" if n == "A" else "A", 1 - vp, f, x) for n, vp, f, x in shown[original]["items"])
        assert shown[repeat]["items"] == swapped  # the same two motions, sides swapped
        # rate them all on the desktop screen: the report sees the repeat and the time it took
        for index in range(len(session.assignments)):
            session.go_to(index)
            for side in session.current.sides:
                for d in session.dimensions():
                    session.set_label(side, d.key, d.labels[0].key)
                session.set_score(side, 8 if side == "left" else 4)
            session.time_spent = 9.0
            assert session.submit() == 1
        from motionscope.engine.rating.study_report import study_quality

        ann = next(r for r in study_quality(s, resamples=0).raters if r.rater == "ann")
        assert (ann.repeats_done, ann.clients, ann.time.median_s) == (1, ["desktop"], 9.0)
        assert ann.retest.pairs == 1 and ann.retest.mean_abs_diff == 4.0  # 8 on the left, 4 on the right, twice


def test_designed_study_keeps_the_crash_and_concurrency_guarantees(tmp_path):
    """Two raters' processes at once, one killed with SIGKILL mid-session, on a study with
    gold items, a core and repeats: every acknowledged rating is stored, whole."""
    import os
    import signal
    import time

    from test_rating_store import _worker

    path = tmp_path / "designed.db"
    with Store(path, create=True) as s:
        s.create_study(designed_spec(raters=("r1", "r2")))
    steady = _worker(tmp_path, path, "r1", rounds=2)
    doomed = _worker(tmp_path, path, "r2", rounds=1000)
    acknowledged = []
    deadline = time.time() + 120
    while len(acknowledged) < 30 and time.time() < deadline:
        line = doomed.stdout.readline()
        if line.startswith("saved"):
            acknowledged.append(tuple(map(int, line.split()[1:])))
    os.kill(doomed.pid, signal.SIGKILL)
    doomed.wait(timeout=30)
    acknowledged += [tuple(map(int, x.split()[1:])) for x in doomed.stdout.read().splitlines() if x.startswith("saved")]
    out, err = steady.communicate(timeout=240)
    assert steady.returncode == 0, err
    acknowledged += [tuple(map(int, x.split()[1:])) for x in out.splitlines() if x.startswith("saved")]
    with Store(path) as s:
        assert s.integrity_check() == "ok" and s.db.execute("PRAGMA foreign_key_check").fetchall() == []
        stored = {(r[0], r[1]) for r in s.db.execute("SELECT assignment_id, revision FROM submissions")}
        assert set(acknowledged) <= stored and len(stored) - len(acknowledged) <= 1
        orphans = s.db.execute(
            "SELECT count(*) FROM submissions sub WHERE NOT EXISTS"
            " (SELECT 1 FROM ratings r WHERE r.submission_id = sub.id)"
        ).fetchone()[0]
        assert orphans == 0
        design = s.study_design(s.study().id)
        assert len(design.repeat_of) == 6 and len(design.gold) == 4  # the design survives untouched


def test_a_spec_file_designs_the_study(tmp_path, capsys):
    from motionscope.cli import main
    from motionscope.engine.io import save_motion

    spec = designed_spec(n_items=4, gold_items=1, core_items=0, repeats=0)
    items = []
    for it in spec.items:
        files = {}
        for m, motion in it.motions.items():
            save_motion(motion, tmp_path / f"{it.key}-{m}.npz")
            files[m] = f"{it.key}-{m}.npz"
        items.append(
            {"key": it.key, "prompt": it.prompt, "actions": list(it.actions), "motions": files}
            | ({"gold": it.gold} if it.gold else {})
        )
    doc = {
        "name": "fromfile",
        "raters": ["ann", "bob", "cy"],
        "seed": 2,
        "core_items": 2,
        "repeats": 1,
        "repeat_gap": 3,
        "items": items,
    }
    (tmp_path / "study.json").write_text(json.dumps(doc))
    store = tmp_path / "f.db"
    assert main(["study", "create", str(store), "--spec", str(tmp_path / "study.json"), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["design"] == {"gold_items": 1, "core_items": 2, "repeats": 1, "repeat_gap": 3}
    assert out["raters_per_item"] == 1  # a core and no raters_per_item: the rest split one way
    doc["items"][-1]["gold"] = {"a": {"physical": "perfect"}}
    (tmp_path / "bad.json").write_text(json.dumps(doc))
    assert main(["study", "create", str(tmp_path / "g.db"), "--spec", str(tmp_path / "bad.json")]) == 2
    assert "unknown label 'perfect'" in capsys.readouterr().err and not (tmp_path / "g.db").exists()
    assert (
        main(["study", "create", str(tmp_path / "h.db"), "--spec", str(tmp_path / "study.json"), "--repeat-gap", "1"])
        == 2
    )
    assert "repeat_gap must be at least 2" in capsys.readouterr().err and not (tmp_path / "h.db").exists()
